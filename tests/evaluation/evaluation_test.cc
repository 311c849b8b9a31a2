#include "training/evaluation/evaluation.h"

#include <cmath>
#include <filesystem>

#include "core/base/files.h"
#include "core/datagen/dataset.h"
#include "core/io/eval_set.h"
#include "core/io/mesh_io.h"
#include "tests/geometry/test_meshes.h"
#include "tests/testing/status_matchers.h"

namespace nfdt {
namespace {

using ::nfdt::testing::BumpyGrid;
using ::nfdt::testing::RaiseBump;
using ::testing::HasSubstr;

// Template: a bumpy grid. Case "same": a target of the template topology
// whose ground truth is the target plus the template's displacement (delta
// transfer is exact there). Case "irregular": the same surface tessellated
// otherwise, ground truth from the same bump evaluated on it.
struct World {
  Mesh tmpl = BumpyGrid(13);
  std::vector<NamedCase> cases;
};

World MakeWorld(int frames = 3) {
  World w;
  NamedCase same;
  same.info.name = "same";
  same.info.kind = "static";
  same.data.target_neutral = w.tmpl;
  same.data.target_neutral.positions.col(2) *= 1.3;
  NamedCase irregular;
  irregular.info.name = "retess";
  irregular.info.kind = "irregular";
  irregular.data.target_neutral = BumpyGrid(17, 100.0, /*quads=*/false);
  for (int f = 0; f < frames; ++f) {
    const double h = 2.0 + 3.0 * f;
    const Positions frame = RaiseBump(w.tmpl.positions, 50, 50, 30, h);
    same.data.template_frames.push_back(frame);
    same.data.ground_truth.push_back(same.data.target_neutral.positions +
                                     frame - w.tmpl.positions);
    irregular.data.template_frames.push_back(frame);
    irregular.data.ground_truth.push_back(
        RaiseBump(irregular.data.target_neutral.positions, 50, 50, 30, h));
  }
  w.cases = {same, irregular};
  return w;
}

TEST(EvaluationTest, TablePerMethodAndKind) {
  const World w = MakeWorld();
  Method missing;
  missing.name = "nfdt";
  missing.unavailable = "no model at models/default.nfdt";
  ASSERT_OK_AND_ASSIGN(
      EvalReport r,
      EvaluateCases(w.tmpl, w.cases,
                    {DeltaMethod(), DeformationTransferMethod(), missing}, {}));
  ASSERT_EQ(r.rows.size(), 6u);  // 3 methods x 2 kinds, static first
  EXPECT_EQ(r.rows[0].method, "delta");
  EXPECT_EQ(r.rows[0].kind, "static");
  EXPECT_EQ(r.rows[0].stats.frames, 3);
  EXPECT_LT(r.rows[0].stats.mean_mm, 1e-9);  // exact by construction
  EXPECT_EQ(r.rows[1].kind, "irregular");
  EXPECT_TRUE(r.rows[1].note.empty());
  EXPECT_GT(r.rows[1].stats.mean_mm, 0);
  EXPECT_LT(r.rows[1].stats.mean_mm, 0.3);
  // Deformation transfer: numbers on the same topology, n/a otherwise.
  EXPECT_TRUE(r.rows[2].note.empty());
  EXPECT_GT(r.rows[2].stats.mean_mm, 0);
  EXPECT_EQ(r.rows[3].note, "n/a: topology differs");
  EXPECT_EQ(r.rows[4].note, "n/a: no model at models/default.nfdt");
  const std::string md = r.Markdown();
  EXPECT_THAT(md,
              HasSubstr("| dt | irregular | - | - | n/a: topology differs"));
  EXPECT_THAT(md, HasSubstr("| delta | static | 1 | 3 | 0.000 |"));
  const std::string json = r.Json();
  EXPECT_THAT(json, HasSubstr("\"median_mm\""));
  EXPECT_THAT(json, HasSubstr("no model at models/default.nfdt"));
}

TEST(EvaluationTest, FailedMethodIsReportedNotFatal) {
  World w = MakeWorld(2);
  Method broken;
  broken.name = "broken";
  broken.transfer = [](const Mesh&, const Mesh& target,
                       const std::vector<Positions>& frames,
                       bool) -> absl::StatusOr<std::vector<Positions>> {
    return std::vector<Positions>(frames.size() + 1, target.positions);
  };
  ASSERT_OK_AND_ASSIGN(EvalReport r,
                       EvaluateCases(w.tmpl, w.cases, {broken}, {}));
  EXPECT_THAT(r.cases[0].note, HasSubstr("failed: error metric"));
}

// A face on a body: only the scored vertices count, the method is told the
// target is delivered, a body that moves is named in the case's note (with
// the figures kept), and its heat maps draw the face's errors on the body.
TEST(EvaluationTest, ScoredVerticesAndABodyThatMoves) {
  World w = MakeWorld(2);
  NamedCase& c = w.cases[0];
  c.info.kind = "body";
  const int face = c.data.target_neutral.num_vertices();
  c.data.scored_vertices = face;
  c.data.delivered = true;
  Mesh& target = c.data.target_neutral;
  const Positions body = target.positions.topRows(4).array() + 500.0;
  target.positions.conservativeResize(face + 4, 3);
  target.positions.bottomRows(4) = body;
  target.faces.Add({face, face + 1, face + 2});
  for (Positions& truth : c.data.ground_truth) {
    truth.conservativeResize(face + 4, 3);
    truth.bottomRows(4) = body;
  }
  std::vector<bool> told;
  Method exact;  // the ground truth's face, the body moved by 0.5 mm
  exact.name = "exact";
  exact.transfer =
      [&](const Mesh&, const Mesh& t, const std::vector<Positions>& frames,
          bool delivered) -> absl::StatusOr<std::vector<Positions>> {
    told.push_back(delivered);
    std::vector<Positions> out;
    for (size_t f = 0; f < frames.size(); ++f) {
      Positions p = w.cases[0].data.ground_truth[f];
      if (t.num_vertices() > face) p(face + 1, 0) += 0.5;
      out.push_back(p);
    }
    return out;
  };
  EvalOptions options;
  options.render_dir =
      std::string(NFDT_BINARY_DIR) + "/tests/evaluation/tmp_body_renders";
  options.render.width = 64;
  options.render.height = 64;
  ASSERT_OK_AND_ASSIGN(EvalReport r,
                       EvaluateCases(w.tmpl, {c}, {exact}, options));
  ASSERT_EQ(r.cases.size(), 1u);
  EXPECT_EQ(r.images.size(), 2u);  // worst and median
  for (const std::string& image : r.images) EXPECT_TRUE(FileExists(image));
  EXPECT_EQ(told, std::vector<bool>{true});
  EXPECT_LT(r.cases[0].stats.mean_mm, 1e-9);  // the body is not scored
  EXPECT_EQ(r.cases[0].stats.frames, 2);
  EXPECT_THAT(r.cases[0].note, HasSubstr("the body moved (up to 0.5 mm)"));
  EXPECT_THAT(r.Markdown(), HasSubstr("the body moved"));
}

// A head in its own units (case.json "units"): errors come out in mm, the
// area mean weighs each vertex by its share of the skin, and parts whose
// truth moves (an inner mouth) are not "a body that moved".
TEST(EvaluationTest, ErrorsOfAHeadInCentimetresAreMillimetres) {
  World w = MakeWorld(1);
  NamedCase& c = w.cases[0];
  c.info.kind = "production";
  c.data.unit_mm = 10;
  const int n = c.data.target_neutral.num_vertices();
  c.data.scored_vertices = n;
  Mesh& target = c.data.target_neutral;
  target.positions /= 10;
  target.positions.conservativeResize(n + 3, 3);
  target.positions.bottomRows(3) = target.positions.topRows(3);
  target.faces.Add({n, n + 1, n + 2});
  for (Positions& truth : c.data.ground_truth) {
    truth /= 10;
    truth.conservativeResize(n + 3, 3);
    truth.bottomRows(3) = truth.topRows(3);  // follows the face
  }
  // Off by 0.1 cm along x on vertex 0 only, everything else exact.
  Method off;
  off.name = "off";
  off.transfer = [&](const Mesh&, const Mesh&,
                     const std::vector<Positions>& frames,
                     bool) -> absl::StatusOr<std::vector<Positions>> {
    std::vector<Positions> out;
    for (size_t f = 0; f < frames.size(); ++f) {
      Positions p = c.data.ground_truth[f];
      p(0, 0) += 0.1;
      out.push_back(p);
    }
    return out;
  };
  ASSERT_OK_AND_ASSIGN(EvalReport r, EvaluateCases(w.tmpl, {c}, {off}, {}));
  ASSERT_EQ(r.cases.size(), 1u);
  EXPECT_NEAR(r.cases[0].stats.max_mm, 1.0, 1e-9);
  EXPECT_NEAR(r.cases[0].stats.mean_mm, 1.0 / n, 1e-9);
  const Eigen::VectorXd area = VertexAreas(
      target.positions.topRows(n), w.cases[0].data.target_neutral.faces);
  EXPECT_NEAR(r.cases[0].stats.area_mean_mm, area(0) / area.sum(), 1e-9);
  EXPECT_EQ(r.cases[0].note, "");
  EXPECT_THAT(r.Markdown(), HasSubstr("| area mean |"));
}

TEST(EvaluationTest, TemplateCheckFailsTheWholeEvaluationUpFront) {
  const World w = MakeWorld(2);
  Method strict = DeltaMethod();
  strict.name = "model";
  strict.check_template = [](const Mesh&, const std::string& source) {
    return absl::FailedPreconditionError(source + ": not the model's");
  };
  EXPECT_THAT(
      EvaluateCases(w.tmpl, w.cases, {DeltaMethod(), strict}, {}, "my_rig.glb"),
      ::nfdt::testing::StatusIs(absl::StatusCode::kFailedPrecondition,
                                HasSubstr("my_rig.glb: not the")));
}

TEST(EvaluationTest, WorldsSummaryIsTheMeanAndSpreadOverWorlds) {
  auto report = [](double delta, double dt, double model) {
    EvalReport r;
    r.source = "w";
    for (auto [name, value] : {std::pair<const char*, double>{"delta", delta},
                               {"dt", dt},
                               {"nfdt", model}}) {
      TableRow row;
      row.method = name;
      row.kind = "static";
      row.stats.mean_mm = value;
      r.rows.push_back(row);
    }
    TableRow na;
    na.method = "dt";
    na.kind = "irregular";
    na.note = "n/a: topology differs";
    r.rows.push_back(na);
    return r;
  };
  const WorldsSummary s =
      SummarizeWorlds({report(1.0, 2.0, 0.5), report(2.0, 2.0, 0.7)});
  ASSERT_EQ(s.rows.size(), 4u);
  EXPECT_EQ(s.rows[2].method, "nfdt");
  EXPECT_EQ(s.rows[2].worlds, 2);
  EXPECT_NEAR(s.rows[2].mean_mm, 0.6, 1e-12);
  EXPECT_NEAR(s.rows[2].std_mm, std::sqrt(0.02), 1e-12);
  EXPECT_NEAR(s.rows[2].min_mm, 0.5, 1e-12);
  EXPECT_NEAR(s.rows[2].to_delta, 0.6 / 1.5, 1e-12);
  EXPECT_NEAR(s.rows[2].to_dt, 0.3, 1e-12);
  EXPECT_EQ(s.rows[3].worlds, 0);
  EXPECT_EQ(s.rows[3].note, "n/a: topology differs");
  EXPECT_THAT(s.Markdown(),
              HasSubstr("| nfdt | static | 2 | 0.600 | 0.141 | 0.500 | "
                        "0.700 | 0.400 | 0.300 |"));
}

// Writes `w`'s template as a rig and `cases` as an eval set under `dir`.
EvalSet WriteEvalSetOnDisk(const World& w, const std::vector<NamedCase>& cases,
                           const std::string& dir) {
  std::filesystem::remove_all(dir);
  Rig rig;
  rig.neutral = w.tmpl;
  EXPECT_OK(WriteRig(dir + "/template_rig", rig));
  EvalSet set;
  set.folder = dir + "/eval";
  set.template_rig_path = dir + "/template_rig";
  for (const NamedCase& c : cases) {
    EvalCase info = c.info;
    info.folder = set.folder + "/" + c.info.name;
    EXPECT_OK(WriteEvalCase(info.folder, c.data));
    set.cases.push_back(info);
  }
  EXPECT_OK(WriteEvalSetManifest(set));
  return set;
}

TEST(EvaluationTest, EvalSetOnDiskWithReportAndHeatMaps) {
  const World w = MakeWorld(3);
  const std::string dir =
      std::string(NFDT_BINARY_DIR) + "/tests/evaluation/tmp_eval_set";
  const EvalSet set = WriteEvalSetOnDisk(w, w.cases, dir);
  EvalOptions options;
  options.render_dir = dir + "/renders";
  options.render.width = 96;
  options.render.height = 96;
  ASSERT_OK_AND_ASSIGN(
      EvalReport r,
      EvaluateEvalSet(set.folder, {DeltaMethod(), DeformationTransferMethod()},
                      options));
  ASSERT_EQ(r.rows.size(), 4u);
  // float32 point caches: the exact delta case is exact to float precision.
  EXPECT_LT(r.rows[0].stats.mean_mm, 1e-4);
  EXPECT_EQ(r.images.size(), 4u);  // worst + median for each case
  for (const std::string& image : r.images) EXPECT_TRUE(FileExists(image));
  ASSERT_OK(WriteReport(r, dir + "/out"));
  ASSERT_OK_AND_ASSIGN(std::string md, ReadFileToString(dir + "/out/eval.md"));
  EXPECT_THAT(md, HasSubstr("| dt | static |"));
  EXPECT_TRUE(FileExists(dir + "/out/eval.json"));
}

TEST(EvaluationTest, MaxSubjectsKeepsTheFirstSubjectsAndTheCreature) {
  const World w = MakeWorld(3);
  std::vector<NamedCase> cases;
  for (const auto& [subject, kind] :
       std::vector<std::pair<std::string, std::string>>{
           {"subject_a", "static"},
           {"subject_b", "static"},
           {"creature", "creature"}}) {
    NamedCase c = w.cases[0];
    c.info.name = subject + "_case";
    c.info.subject = subject;
    c.info.kind = kind;
    cases.push_back(c);
  }
  const EvalSet set = WriteEvalSetOnDisk(
      w, cases,
      std::string(NFDT_BINARY_DIR) + "/tests/evaluation/tmp_eval_subjects");
  EvalOptions options;
  options.max_subjects = 1;
  ASSERT_OK_AND_ASSIGN(EvalReport r,
                       EvaluateEvalSet(set.folder, {DeltaMethod()}, options));
  std::vector<std::string> names;
  for (const CaseResult& c : r.cases) names.push_back(c.case_name);
  EXPECT_EQ(names,
            (std::vector<std::string>{"subject_a_case", "creature_case"}));
  options.max_subjects = -2;
  EXPECT_FALSE(EvaluateEvalSet(set.folder, {DeltaMethod()}, options).ok());
}

// A dataset whose pairs have a known delta-transfer error: T* = T0 + D and
// S_P = S0 + D + 0.5 mm along x, so delta transfer is off by exactly 0.5 mm
// at every vertex; a training subject must not enter the table.
TEST(EvaluationTest, DatasetPairsAreTheHeldOutSubjectsSamplesByKind) {
  const Mesh tmpl = BumpyGrid(9);
  const std::string dir = std::string(::testing::TempDir()) + "/eval_pairs";
  std::filesystem::remove_all(dir);
  DatasetWriter writer;
  ASSERT_OK(writer.Open(dir, tmpl));
  for (int s = 0; s < 3; ++s) {
    ShardData shard;
    shard.subject = "subject" + std::to_string(s);
    shard.split = s == 0 ? "train" : "heldout";
    shard.subject_neutral = tmpl;
    shard.subject_neutral.positions.col(2) *= 1.0 + 0.1 * s;
    const char* names[] = {"expressions/a", "expressions/b",
                           "sequences/talk#0000", "sequences/talk#0001",
                           "sequences/talk#0002"};
    for (int e = 0; e < 5; ++e) {
      const Positions d =
          RaiseBump(tmpl.positions, 50, 50, 30, 1.0 + e) - tmpl.positions;
      ShardSample sample;
      sample.name = names[e];
      sample.template_expression = tmpl.positions + d;
      sample.subject_expression = shard.subject_neutral.positions + d;
      sample.subject_expression.col(0).array() += 0.5;
      shard.samples.push_back(sample);
    }
    ASSERT_OK(writer.WriteShard(shard));
  }
  ASSERT_OK(writer.Finish());

  EvalOptions options;
  ASSERT_OK_AND_ASSIGN(EvalReport report,
                       EvaluateDatasetPairs(dir, {DeltaMethod()}, options));
  ASSERT_EQ(report.rows.size(), 2u);
  EXPECT_EQ(report.rows[0].kind, "pairs-static");
  EXPECT_EQ(report.rows[0].cases, 2);
  EXPECT_EQ(report.rows[0].stats.frames, 4);
  EXPECT_EQ(report.rows[1].kind, "pairs-sequence");
  EXPECT_EQ(report.rows[1].stats.frames, 6);
  for (const TableRow& row : report.rows)
    EXPECT_NEAR(row.stats.mean_mm, 0.5, 1e-5) << row.kind;

  options.max_subjects = 1;
  ASSERT_OK_AND_ASSIGN(report,
                       EvaluateDatasetPairs(dir, {DeltaMethod()}, options));
  EXPECT_EQ(report.rows[0].cases, 1);
  EXPECT_THAT(EvaluateDatasetPairs(dir + "/missing", {DeltaMethod()}, {}),
              ::nfdt::testing::StatusIs(absl::StatusCode::kNotFound));
  std::filesystem::remove_all(dir);
}

// With a target database: the held-out subjects' captures on another
// tessellation of the same surface (17 by 17 triangles against the 9 by 9
// quads) give the pairs-*-retopo rows; delta transfer reaches them through
// the correspondence and is off by about the same 0.5 mm. Missing subjects,
// samples and mismatched vertex counts are errors naming the file.
TEST(EvaluationTest, DatasetPairsAgainstCapturesOnAnotherTopology) {
  const Mesh tmpl = BumpyGrid(9);
  const Mesh other = BumpyGrid(17, 100.0, /*quads=*/false);
  const std::string dir = std::string(::testing::TempDir()) + "/eval_retopo";
  const std::string db = dir + "/captures";
  std::filesystem::remove_all(dir);
  DatasetWriter writer;
  ASSERT_OK(writer.Open(dir + "/dataset", tmpl));
  const double heights[] = {2, 4, 3, 5};
  const char* names[] = {"expressions/a", "expressions/b",
                         "sequences/talk#0000", "sequences/talk#0001"};
  for (int s = 1; s <= 2; ++s) {
    ShardData shard;
    shard.subject = "subject" + std::to_string(s);
    shard.split = "heldout";
    shard.subject_neutral = tmpl;
    shard.subject_neutral.positions.col(2) *= 1.0 + 0.1 * s;
    Mesh neutral = other;
    neutral.positions.col(2) *= 1.0 + 0.1 * s;
    const std::string subject_dir = db + "/" + shard.subject;
    ASSERT_OK(MakeDirectories(subject_dir + "/expressions"));
    ASSERT_OK(MakeDirectories(subject_dir + "/sequences"));
    ASSERT_OK(WriteMesh(subject_dir + "/neutral.obj", neutral));
    std::vector<Positions> talk;
    for (int e = 0; e < 4; ++e) {
      const Positions d =
          RaiseBump(tmpl.positions, 50, 50, 30, heights[e]) - tmpl.positions;
      ShardSample sample;
      sample.name = names[e];
      sample.template_expression = tmpl.positions + d;
      sample.subject_expression = shard.subject_neutral.positions + d;
      sample.subject_expression.col(0).array() += 0.5;
      shard.samples.push_back(sample);
      Mesh captured = neutral;
      captured.positions = neutral.positions +
                           (RaiseBump(other.positions, 50, 50, 30, heights[e]) -
                            other.positions);
      captured.positions.col(0).array() += 0.5;
      if (e < 2) {
        ASSERT_OK(WriteMesh(
            subject_dir + "/expressions/" + std::string(names[e] + 12) + ".obj",
            captured));
      } else {
        talk.push_back(captured.positions);
      }
    }
    ASSERT_OK(WritePointCache(subject_dir + "/sequences/talk.pc2", talk));
    ASSERT_OK(writer.WriteShard(shard));
  }
  ASSERT_OK(writer.Finish());

  EvalOptions options;
  options.target_database = db;
  ASSERT_OK_AND_ASSIGN(
      EvalReport report,
      EvaluateDatasetPairs(dir + "/dataset", {DeltaMethod()}, options));
  ASSERT_EQ(report.rows.size(), 4u);
  EXPECT_EQ(report.rows[0].kind, "pairs-static");
  EXPECT_EQ(report.rows[1].kind, "pairs-sequence");
  EXPECT_EQ(report.rows[2].kind, "pairs-static-retopo");
  EXPECT_EQ(report.rows[3].kind, "pairs-sequence-retopo");
  for (const TableRow& row : report.rows) {
    EXPECT_EQ(row.cases, 2) << row.kind;
    EXPECT_EQ(row.stats.frames, 4) << row.kind;
  }
  EXPECT_NEAR(report.rows[0].stats.mean_mm, 0.5, 1e-5);
  for (int r = 2; r < 4; ++r) {
    EXPECT_NEAR(report.rows[r].stats.mean_mm, 0.5, 0.05) << report.rows[r].kind;
    EXPECT_GT(std::abs(report.rows[r].stats.mean_mm - 0.5), 1e-4)
        << "the retopo truth must come from the other tessellation";
  }
  for (const CaseResult& c : report.cases)
    EXPECT_TRUE(c.note.empty()) << c.case_name << ": " << c.note;

  // A capture with another vertex count than its neutral.
  Mesh small = tmpl;
  ASSERT_OK(WriteMesh(db + "/subject2/expressions/b.obj", small));
  EXPECT_THAT(
      EvaluateDatasetPairs(dir + "/dataset", {DeltaMethod()}, options),
      ::nfdt::testing::StatusIs(absl::StatusCode::kFailedPrecondition,
                                HasSubstr("subject2/expressions/b.obj")));
  // A sample with no capture, then a subject with no folder.
  std::filesystem::remove(db + "/subject2/expressions/b.obj");
  EXPECT_THAT(EvaluateDatasetPairs(dir + "/dataset", {DeltaMethod()}, options),
              ::nfdt::testing::StatusIs(absl::StatusCode::kNotFound,
                                        HasSubstr("expressions/b")));
  std::filesystem::remove_all(db + "/subject2");
  EXPECT_THAT(EvaluateDatasetPairs(dir + "/dataset", {DeltaMethod()}, options),
              ::nfdt::testing::StatusIs(absl::StatusCode::kNotFound,
                                        HasSubstr("subject2")));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace nfdt
