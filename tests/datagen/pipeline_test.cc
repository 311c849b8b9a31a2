#include "core/datagen/pipeline.h"

#include <filesystem>

#include "core/base/files.h"
#include "core/datagen/dataset.h"
#include "core/io/mesh_io.h"
#include "gtest/gtest.h"
#include "tests/datagen/test_rig.h"
#include "tests/testing/status_matchers.h"

namespace nfdt {
namespace {

using ::nfdt::testing::StatusIs;
namespace fs = std::filesystem;

// A tiny world on disk in the synth layout: template/rig, database/, truth/.
std::string WriteWorld(const std::string& name, testing::TestRig* rig_out) {
  const fs::path root =
      fs::temp_directory_path() /
      ("nfdt_datagen_world_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(root);
  testing::TestRigOptions o;
  o.nx = 14;
  o.ny = 14;
  o.num_bumps = 4;
  o.mouth = true;
  *rig_out = testing::MakeTestRig(o);
  const testing::TestRig& t = *rig_out;
  EXPECT_OK(WriteRig((root / "template" / "rig").string(), t.rig));
  for (int s = 0; s < 2; ++s) {
    const std::string subject = "subject" + std::to_string(s);
    testing::TestSubject performer = testing::MakeTestSubject(t, 30 + s);
    Mesh neutral = t.rig.neutral;
    neutral.positions = performer.neutral;
    const fs::path db = root / "database" / subject;
    EXPECT_OK(WriteMesh((db / "neutral.obj").string(), neutral));
    EXPECT_OK(WriteFileAtomically((db / "split").string(),
                                  s == 0 ? "train\n" : "heldout\n"));
    for (int e = 0; e < 3; ++e) {
      Eigen::VectorXd a = Eigen::VectorXd::Zero(t.rig.num_shapes());
      a[e] = 0.7;
      a[t.rig.num_shapes() - 2] = 0.3 * e;
      Mesh expr = neutral;
      expr.positions = performer.Perform(a, true);
      const std::string file = "e" + std::to_string(e) + ".obj";
      EXPECT_OK(WriteMesh((db / "expressions" / file).string(), expr));
      Mesh truth = t.rig.neutral;
      truth.positions = testing::TemplateExpression(t.rig, a);
      EXPECT_OK(WriteMesh(
          (root / "truth" / subject / "expressions" / file).string(), truth));
    }
  }
  return root.string();
}

// Datagen of WriteWorld's database into WORLD/dataset with `patches` patches.
DatagenOptions WorldDatagen(const std::string& world, int patches) {
  DatagenOptions o;
  o.template_path = world + "/template/rig";
  o.database_dir = world + "/database";
  o.out_dir = world + "/dataset";
  o.patches.num_patches = patches;
  return o;
}

TEST(PipelineTest, WritesAReadableDatasetReportsTruthAndResumes) {
  testing::TestRig t;
  const std::string world = WriteWorld("run", &t);
  DatagenOptions o = WorldDatagen(world, 12);
  int progress_calls = 0;
  long long expected_total = 6;
  o.progress = [&](const Progress& p) {
    ++progress_calls;
    EXPECT_EQ(p.total, expected_total);
  };
  ASSERT_OK_AND_ASSIGN(DatagenSummary s, RunDatagen(o));
  EXPECT_EQ(s.samples, 6);
  EXPECT_EQ(progress_calls, 6);
  EXPECT_EQ(s.truth_samples, 6);
  EXPECT_LT(s.mean_patch_error_mm, s.mean_delta_error_mm);
  ASSERT_OK_AND_ASSIGN(DatasetReader reader, DatasetReader::Open(o.out_dir));
  EXPECT_EQ(reader.num_samples(), 6);
  EXPECT_EQ(reader.SamplesInSplit("heldout").size(), 3u);
  ASSERT_OK_AND_ASSIGN(DatasetSample sample, reader.LoadSample(4));
  EXPECT_EQ(sample.subject, "subject1");
  EXPECT_EQ(sample.template_expression.rows(), t.rig.neutral.num_vertices());

  // A second run keeps both shards; a damaged one is redone.
  const std::string shard = o.out_dir + "/" + ShardFileName("subject1");
  fs::resize_file(shard, fs::file_size(shard) - 8);
  expected_total = 3;
  ASSERT_OK_AND_ASSIGN(DatagenSummary again, RunDatagen(o));
  EXPECT_EQ(again.subjects_resumed, 1);
  EXPECT_EQ(again.samples, 3);
  EXPECT_EQ(again.samples_total, 6);
  // The report still covers the whole dataset: the kept shard's truth
  // comparison comes from the run that wrote it.
  EXPECT_EQ(again.truth_samples, 6);
  EXPECT_NEAR(again.mean_delta_error_mm, s.mean_delta_error_mm, 1e-9);
  EXPECT_NEAR(again.mean_patch_error_mm, s.mean_patch_error_mm, 1e-9);
  ASSERT_OK_AND_ASSIGN(DatasetReader reread, DatasetReader::Open(o.out_dir));
  EXPECT_EQ(reread.dataset_hash(), reader.dataset_hash());

  // A capture added to subject0's folder: its finished shard is of an
  // earlier database (other sample names), so it is redone, not kept.
  fs::copy_file(world + "/database/subject0/expressions/e0.obj",
                world + "/database/subject0/expressions/e3.obj");
  expected_total = 4;
  ASSERT_OK_AND_ASSIGN(DatagenSummary grown, RunDatagen(o));
  EXPECT_EQ(grown.subjects_resumed, 1);
  EXPECT_EQ(grown.samples, 4);
  EXPECT_EQ(grown.samples_total, 7);
  ASSERT_OK_AND_ASSIGN(DatasetReader bigger, DatasetReader::Open(o.out_dir));
  EXPECT_EQ(bigger.num_samples(), 7);

  // A capture re-exported under the same name (same sample names, other
  // contents: one vertex 1 mm higher): subject1's shard is of the old
  // capture, so it is redone.
  auto stored_e1 = [&]() -> Eigen::RowVector3f {
    absl::StatusOr<DatasetReader> r = DatasetReader::Open(o.out_dir);
    EXPECT_OK(r.status());
    for (int i = 0; r.ok() && i < r->num_samples(); ++i) {
      absl::StatusOr<DatasetSample> x = r->LoadSample(i);
      if (x.ok() && x->subject == "subject1" && x->name == "expressions/e1")
        return x->subject_expression.row(7);
    }
    ADD_FAILURE() << "subject1 expressions/e1 not in the dataset";
    return Eigen::RowVector3f::Zero();
  };
  const Eigen::RowVector3f before = stored_e1();
  const std::string e1 = world + "/database/subject1/expressions/e1.obj";
  ASSERT_OK_AND_ASSIGN(Mesh moved, ReadMesh(e1));
  moved.positions(7, 1) += 1.0;
  ASSERT_OK(WriteMesh(e1, moved));
  expected_total = 3;
  ASSERT_OK_AND_ASSIGN(DatagenSummary reexported, RunDatagen(o));
  EXPECT_EQ(reexported.subjects_resumed, 1);
  EXPECT_EQ(reexported.samples, 3);
  EXPECT_NEAR(stored_e1()(1) - before(1), 1.0, 0.1);

  // Nothing changed: everything is kept. Other projection settings: every
  // shard is of the old settings and is redone; a shard replaced by another
  // file behind the run's back is redone too.
  expected_total = 0;
  ASSERT_OK_AND_ASSIGN(DatagenSummary same, RunDatagen(o));
  EXPECT_EQ(same.subjects_resumed, 2);
  EXPECT_EQ(same.samples, 0);
  DatagenOptions stronger = o;
  stronger.projection.regularization *= 2;
  expected_total = 7;
  ASSERT_OK_AND_ASSIGN(DatagenSummary resettled, RunDatagen(stronger));
  EXPECT_EQ(resettled.subjects_resumed, 0);
  EXPECT_EQ(resettled.samples, 7);
  const std::string shard0 = o.out_dir + "/" + ShardFileName("subject0");
  const fs::path kept = fs::path(world) / "kept.nfdtshard";
  fs::copy_file(shard0, kept);
  expected_total = 7;
  ASSERT_OK_AND_ASSIGN(DatagenSummary back, RunDatagen(o));
  EXPECT_EQ(back.subjects_resumed, 0);
  fs::copy_file(kept, shard0, fs::copy_options::overwrite_existing);
  expected_total = 4;
  ASSERT_OK_AND_ASSIGN(DatagenSummary swapped, RunDatagen(o));
  EXPECT_EQ(swapped.subjects_resumed, 1);
  EXPECT_EQ(swapped.samples, 4);
  fs::remove_all(world);
}

TEST(PipelineTest, SubsetsBySplitOrNameAndAddsToADatasetWithoutDropping) {
  testing::TestRig t;
  const std::string world = WriteWorld("subset", &t);
  DatagenOptions o = WorldDatagen(world, 12);
  o.split = "heldout";
  ASSERT_OK_AND_ASSIGN(DatagenSummary held, RunDatagen(o));
  EXPECT_EQ(held.subjects, 1);
  EXPECT_EQ(held.samples, 3);
  ASSERT_OK_AND_ASSIGN(DatasetReader only, DatasetReader::Open(o.out_dir));
  ASSERT_EQ(only.num_shards(), 1);
  EXPECT_EQ(only.shards()[0].subject, "subject1");

  // The other person by name, into the same folder: both listed after.
  o.split.clear();
  o.subjects = {"subject0"};
  ASSERT_OK_AND_ASSIGN(DatagenSummary added, RunDatagen(o));
  EXPECT_EQ(added.subjects, 1);
  EXPECT_EQ(added.samples, 3);
  ASSERT_OK_AND_ASSIGN(DatasetReader both, DatasetReader::Open(o.out_dir));
  EXPECT_EQ(both.num_shards(), 2);
  EXPECT_EQ(both.num_samples(), 6);

  o.subjects = {"subject0", "subject7"};
  EXPECT_THAT(RunDatagen(o),
              StatusIs(absl::StatusCode::kNotFound,
                       ::testing::HasSubstr("no subject subject7")));
  o.subjects = {"subject0"};
  o.split = "heldout";  // subject0 is a training person
  EXPECT_THAT(RunDatagen(o), StatusIs(absl::StatusCode::kNotFound,
                                      ::testing::HasSubstr("'heldout'")));
  o.split = "test";
  EXPECT_THAT(RunDatagen(o), StatusIs(absl::StatusCode::kInvalidArgument,
                                      ::testing::HasSubstr("--split")));
  fs::remove_all(world);
}

TEST(PipelineTest, RefusesMeshesThatDoNotMatchTheTemplate) {
  testing::TestRig t;
  const std::string world = WriteWorld("refuse", &t);
  Mesh other = t.rig.neutral;
  other.faces = PolygonFaces();
  for (int f = 1; f < t.rig.neutral.num_faces(); ++f) {
    other.faces.Add(t.rig.neutral.faces.face(f), t.rig.neutral.faces.arity(f));
  }
  other.faces.Add(t.rig.neutral.faces.face(0), 4);  // same faces, new order
  const std::string bad = world + "/database/subject1/expressions/e1.obj";
  ASSERT_OK(WriteMesh(bad, other));
  DatagenOptions o = WorldDatagen(world, 8);
  EXPECT_THAT(RunDatagen(o),
              StatusIs(absl::StatusCode::kFailedPrecondition,
                       ::testing::AllOf(::testing::HasSubstr("e1.obj"),
                                        ::testing::HasSubstr("connectivity"))));
  other.positions.conservativeResize(other.positions.rows() - 1, 3);
  other.faces = PolygonFaces();
  other.faces.Add({0, 1, 2});
  ASSERT_OK(WriteMesh(bad, other));
  EXPECT_THAT(RunDatagen(o), StatusIs(absl::StatusCode::kFailedPrecondition,
                                      ::testing::HasSubstr("vertices")));
  fs::remove_all(world);
}

}  // namespace
}  // namespace nfdt
