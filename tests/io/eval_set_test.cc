#include "core/io/eval_set.h"

#include <filesystem>
#include <fstream>

#include "core/base/files.h"
#include "core/io/image_io.h"
#include "core/io/mesh_io.h"
#include "tests/io/test_meshes.h"
#include "tests/testing/status_matchers.h"

namespace nfdt {
namespace {

using ::nfdt::testing::QuadTestMesh;
using ::nfdt::testing::StatusIs;
using ::nfdt::testing::TempDir;
using ::testing::HasSubstr;

TEST(EvalSetTest, ManifestAndCaseRoundTrip) {
  const std::string dir = TempDir("eval");
  EvalCaseData data;
  data.target_neutral = QuadTestMesh();
  const Positions p = data.target_neutral.positions;
  data.template_frames = {p, p * 1.5};
  data.ground_truth = {p * 2.0, p * 3.0};
  ASSERT_OK(WriteEvalCase(dir + "/eval/smile", data));
  EvalSet set;
  set.folder = dir + "/eval";
  set.template_rig_path = dir + "/template/rig.glb";
  set.cases.push_back({"smile", "sequence", "s01", dir + "/eval/smile"});
  ASSERT_OK(WriteEvalSetManifest(set));
  ASSERT_OK_AND_ASSIGN(std::string json,
                       ReadFileToString(dir + "/eval/manifest.json"));
  EXPECT_THAT(json, HasSubstr("\"../template/rig.glb\""));
  EXPECT_THAT(json, HasSubstr("\"frames\": 2"));

  ASSERT_OK_AND_ASSIGN(EvalSet back, ReadEvalSet(dir + "/eval"));
  EXPECT_EQ(back.template_rig_path, dir + "/template/rig.glb");
  ASSERT_EQ(back.cases.size(), 1u);
  EXPECT_EQ(back.cases[0].kind, "sequence");
  EXPECT_EQ(back.cases[0].subject, "s01");
  ASSERT_OK_AND_ASSIGN(EvalCaseData read, ReadEvalCase(back.cases[0]));
  EXPECT_TRUE(read.target_neutral == data.target_neutral);
  ASSERT_EQ(read.ground_truth.size(), 2u);
  EXPECT_EQ(read.ground_truth[1],
            ::nfdt::testing::ToFloat(data.ground_truth[1]));

  std::ofstream(dir + "/eval/manifest.json") << R"({"template": "x.glb",
      "cases": [{"name": "a", "kind": "dance"}]})";
  EXPECT_THAT(ReadEvalSet(dir + "/eval"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("kind")));
  std::ofstream(dir + "/eval/manifest.json") << "{ not json";
  EXPECT_THAT(
      ReadEvalSet(dir + "/eval"),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("manifest.json")));
  data.ground_truth.pop_back();
  EXPECT_THAT(WriteEvalCase(dir + "/eval/bad", data),
              StatusIs(absl::StatusCode::kInvalidArgument));
}

// A face on a body: case.json says which vertices are scored and that the
// target is delivered as a character, in which units; values out of range
// are named.
TEST(EvalSetTest, CaseJsonCarriesScoredVerticesAndDelivered) {
  const std::string dir = TempDir("eval_case_json");
  EvalCaseData data;
  data.target_neutral = QuadTestMesh();
  const Positions p = data.target_neutral.positions;
  data.template_frames = {p};
  data.ground_truth = {p};
  ASSERT_OK(WriteEvalCase(dir + "/plain", data));
  EXPECT_FALSE(std::filesystem::exists(dir + "/plain/case.json"));
  data.scored_vertices = 2;
  data.delivered = true;
  ASSERT_OK(WriteEvalCase(dir + "/body", data));
  ASSERT_OK_AND_ASSIGN(EvalCaseData back,
                       ReadEvalCase({"body", "body", "s", dir + "/body"}));
  EXPECT_EQ(back.scored_vertices, 2);
  EXPECT_TRUE(back.delivered);
  ASSERT_OK_AND_ASSIGN(EvalCaseData plain,
                       ReadEvalCase({"plain", "static", "s", dir + "/plain"}));
  EXPECT_EQ(plain.scored_vertices, -1);
  EXPECT_FALSE(plain.delivered);
  std::ofstream(dir + "/body/case.json") << R"({"scored_vertices": 99})";
  EXPECT_THAT(ReadEvalCase({"body", "body", "s", dir + "/body"}),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("case.json: scored_vertices must be")));
  std::ofstream(dir + "/body/case.json") << R"({"delivered": "yes"})";
  EXPECT_THAT(ReadEvalCase({"body", "body", "s", dir + "/body"}),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("delivered must be true or false")));
  // A production head in its own units: the target and truth in cm.
  data.unit_mm = 10;
  ASSERT_OK(WriteEvalCase(dir + "/head", data));
  ASSERT_OK_AND_ASSIGN(EvalCaseData head, ReadEvalCase({"head", "production",
                                                        "s", dir + "/head"}));
  EXPECT_EQ(head.unit_mm, 10);
  EXPECT_EQ(plain.unit_mm, 1);
  std::ofstream(dir + "/head/case.json") << R"({"units": "furlong"})";
  EXPECT_THAT(ReadEvalCase({"head", "production", "s", dir + "/head"}),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("case.json: units must be one of")));
  data.unit_mm = 3;
  EXPECT_THAT(WriteEvalCase(dir + "/odd", data),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("unit_mm 3 is none of")));
}

TEST(EvalSetTest, ListSubjectsSortedWithSplitsAndChecksNeutral) {
  const std::string dir = TempDir("db");
  const Mesh m = QuadTestMesh();
  ASSERT_OK(WriteMesh(dir + "/db/s02/neutral.obj", m));
  ASSERT_OK(WriteMesh(dir + "/db/s02/expressions/b.obj", m));
  ASSERT_OK(WriteMesh(dir + "/db/s02/expressions/a.obj", m));
  ASSERT_OK(WritePointCache(dir + "/db/s02/sequences/talk.pc2", {m.positions}));
  std::ofstream(dir + "/db/s02/split") << "heldout\n";
  ASSERT_OK(WriteMesh(dir + "/db/s01/neutral.obj", m));
  ASSERT_OK_AND_ASSIGN(auto subjects, ListSubjects(dir + "/db"));
  ASSERT_EQ(subjects.size(), 2u);
  EXPECT_EQ(subjects[0].name, "s01");
  EXPECT_EQ(subjects[0].split, "");
  EXPECT_EQ(subjects[1].split, "heldout");
  ASSERT_EQ(subjects[1].expression_paths.size(), 2u);
  EXPECT_EQ(FileStem(subjects[1].expression_paths[0]), "a");
  EXPECT_EQ(subjects[1].sequence_paths.size(), 1u);
  MakeDirectories(dir + "/db/s03").IgnoreError();
  EXPECT_THAT(ListSubjects(dir + "/db"),
              StatusIs(absl::StatusCode::kNotFound, HasSubstr("'s03'")));
  EXPECT_THAT(ListSubjects(dir + "/none"),
              StatusIs(absl::StatusCode::kNotFound));
}

TEST(ImageTest, WritesPngAndChecksSize) {
  const std::string dir = TempDir("png");
  ImageRgb image;
  image.width = 3;
  image.height = 2;
  image.pixels.assign(18, 200);
  ASSERT_OK(WritePng(dir + "/a.png", image));
  ASSERT_OK_AND_ASSIGN(std::string bytes, ReadFileToString(dir + "/a.png"));
  EXPECT_EQ(bytes.substr(1, 3), "PNG");
  image.pixels.pop_back();
  EXPECT_THAT(WritePng(dir + "/b.png", image),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("b.png")));
}

}  // namespace
}  // namespace nfdt
