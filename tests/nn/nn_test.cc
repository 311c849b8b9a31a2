// Tests of core/nn through its LibTorch-free interfaces: model config and
// file, learner (training step), engine (registration, transfer, errors).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <thread>

#include "core/base/files.h"
#include "core/base/hash.h"
#include "core/base/status_macros.h"
#include "core/geometry/correspondence.h"
#include "core/nn/engine.h"
#include "core/nn/features.h"
#include "core/nn/identity_prior.h"
#include "core/nn/learner.h"
#include "core/nn/model_file.h"
#include "gtest/gtest.h"
#include "tests/geometry/test_meshes.h"
#include "tests/testing/status_matchers.h"
#include "tests/testing/test_meshes.h"

namespace nfdt::nn {
namespace {

using ::nfdt::testing::AppendPart;
using ::nfdt::testing::BumpyGrid;
using ::nfdt::testing::GridPatch;
using ::nfdt::testing::RotationXYZ;
using ::nfdt::testing::Sphere;
using ::nfdt::testing::StatusIs;
using ::testing::HasSubstr;
using ::testing::Not;

// A smooth expression field (mm) evaluated at positions.
Positions Expression(const Positions& p, double amount) {
  Positions d(p.rows(), 3);
  for (int i = 0; i < p.rows(); ++i) {
    const double x = p(i, 0), y = p(i, 1);
    d.row(i) << 0.1 * amount * y, 0, amount * std::sin(x / 25.0);
  }
  return d;
}

Rig TemplateRig(int n) {
  Rig rig;
  rig.neutral = GridPatch(n);
  rig.shapes.push_back({"jawOpen", rig.neutral.positions +
                                       Expression(rig.neutral.positions, 5)});
  rig.shapes.push_back(
      {"smile", rig.neutral.positions + Expression(rig.neutral.positions, -3)});
  return rig;
}

ModelConfig TinyConfig(const std::string& attention = "full") {
  ModelConfig c;
  c.width = 16;
  c.blocks = 2;
  c.heads = 2;
  c.mlp_ratio = 2;
  c.attention = attention;
  c.inducing = 8;
  return c;
}

// A freshly initialised network (deterministic for the seed) as a model file.
absl::StatusOr<ModelFile> UntrainedModel(const ModelConfig& config,
                                         const Rig& rig, uint64_t seed = 3) {
  LearnerOptions lo;
  lo.config = config;
  lo.seed = seed;
  lo.threads = 1;
  auto learner = Learner::Create(lo);
  if (!learner.ok()) return learner.status();
  ModelFile m;
  m.config = config;
  m.template_rig = rig;
  m.template_topology =
      TopologyHash(rig.neutral.num_vertices(), rig.neutral.faces);
  m.provenance.build = "test";
  m.weights = (*learner)->Weights();
  return m;
}

absl::StatusOr<std::string> WriteUntrainedModel(const std::string& path,
                                                const ModelConfig& config,
                                                const Rig& rig,
                                                uint64_t seed = 3) {
  auto m = UntrainedModel(config, rig, seed);
  if (!m.ok()) return m.status();
  absl::Status s = WriteModelFile(path, *m);
  if (!s.ok()) return s;
  return path;
}

std::string TempPath(const std::string& name) {
  return std::string(::testing::TempDir()) + "/nn_test_" + name;
}

// A batch of one sample per (subject, expression): subjects are the grid with
// different bump heights, expressions scaled fields; the truth is a nonlinear
// function of both, so the network has something to learn.
Batch MakeBatch(const ModelConfig& c, const Mesh& tmpl, int samples,
                uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  Batch b;
  b.samples = samples;
  b.vertices = tmpl.num_vertices();
  for (int s = 0; s < samples; ++s) {
    const double bump = 10 + 8 * u(rng), amount = 6 * u(rng);
    Positions s0 =
        GridPatch(static_cast<int>(std::sqrt(b.vertices)), bump).positions;
    Positions tstar = tmpl.positions + Expression(tmpl.positions, amount);
    Positions sp = s0 + Expression(s0, amount) * (bump / 10.0);
    FeaturesF tf = TemplateFeatures(c, tmpl.positions, tstar);
    FeaturesF gf = TargetFeatures(c, s0, tmpl.positions);
    b.template_features.insert(b.template_features.end(), tf.data(),
                               tf.data() + tf.size());
    b.target_features.insert(b.target_features.end(), gf.data(),
                             gf.data() + gf.size());
    for (int i = 0; i < sp.rows(); ++i)
      for (int k = 0; k < 3; ++k)
        b.target_displacement.push_back(static_cast<float>(
            (sp(i, k) - s0(i, k)) / c.displacement_scale_mm));
  }
  return b;
}

TEST(ModelConfigTest, SerializeParseRoundTripAndValidation) {
  ModelConfig c = TinyConfig("induced");
  c.center_mm[1] = 12.5;
  c.delta_skip = true;
  c.correction_gate_mm = 0.25;
  c.position_bands = 5;
  ASSERT_OK_AND_ASSIGN(ModelConfig back, ModelConfig::Parse(c.Serialize()));
  EXPECT_EQ(back.Serialize(), c.Serialize());
  EXPECT_EQ(back.correction_gate_mm, 0.25);
  EXPECT_EQ(back.position_bands, 5);
  // Files written before the gate and the bands existed have no such lines:
  // no gate, raw positions.
  ASSERT_OK_AND_ASSIGN(ModelConfig old,
                       ModelConfig::Parse("width=16\nheads=2\n"));
  EXPECT_EQ(old.correction_gate_mm, 0);
  EXPECT_EQ(old.position_bands, 0);
  EXPECT_FALSE(old.linear_map);
  EXPECT_FALSE(old.identity_code);
  // Off, they are not written, so builds without the keys read the file.
  EXPECT_THAT(c.Serialize(), Not(HasSubstr("linear_map")));
  EXPECT_THAT(c.Serialize(), Not(HasSubstr("identity_code")));
  c.identity_code = true;
  c.linear_map = true;
  ASSERT_OK_AND_ASSIGN(ModelConfig mapped, ModelConfig::Parse(c.Serialize()));
  EXPECT_TRUE(mapped.linear_map);
  EXPECT_TRUE(mapped.identity_code);
  EXPECT_THAT(c.Serialize(), Not(HasSubstr("identity_rank")));
  c.identity_rank = 4;
  ASSERT_OK_AND_ASSIGN(ModelConfig ranked, ModelConfig::Parse(c.Serialize()));
  EXPECT_EQ(ranked.identity_rank, 4);
  EXPECT_EQ(old.identity_rank, 0);
  EXPECT_THAT(c.Serialize(), Not(HasSubstr("vertex_codes")));
  c.vertex_codes = 64;
  ASSERT_OK_AND_ASSIGN(ModelConfig coded, ModelConfig::Parse(c.Serialize()));
  EXPECT_EQ(coded.vertex_codes, 64);
  EXPECT_EQ(old.vertex_codes, 0);
  EXPECT_THAT(
      ModelConfig::Parse("width=16\nheads=2\nvertex_codes=-1\n"),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("vertex_codes")));
  EXPECT_THAT(ModelConfig::Parse("width=16\nheads=2\ndelta_skip=1\n"
                                 "linear_map=1\nidentity_rank=4\n"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("identity_rank needs linear_map and "
                                 "identity_code")));
  EXPECT_THAT(ModelConfig::Parse("width=16\nheads=2\nlinear_map=1\n"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("linear_map needs delta_skip")));
  EXPECT_THAT(ModelConfig::Parse("width=16\nheads=2\nposition_bands=13\n"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("position_bands")));
  EXPECT_EQ(back.AttentionLabel(), "induced(8)");
  c.heads = 3;  // does not divide 16
  EXPECT_THAT(c.Validate(),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("heads")));
  EXPECT_THAT(ModelConfig::Parse("width=16\nbogus=1\n"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("bogus")));
  ModelConfig paper;
  EXPECT_EQ(paper.width, 256);
  EXPECT_EQ(paper.blocks, 4);
  EXPECT_EQ(paper.attention, "full");
}

TEST(ModelFileTest, RoundTripKeepsEverything) {
  const Rig rig = TemplateRig(6);
  const std::string path = TempPath("roundtrip.nfdt");
  ASSERT_OK(WriteUntrainedModel(path, TinyConfig(), rig).status());
  ASSERT_OK_AND_ASSIGN(ModelFile m, ReadModelFile(path));
  EXPECT_EQ(m.config.Serialize(), TinyConfig().Serialize());
  EXPECT_TRUE(m.template_rig.neutral == rig.neutral);
  ASSERT_EQ(m.template_rig.num_shapes(), 2);
  EXPECT_EQ(m.template_rig.shapes[1].name, "smile");
  EXPECT_EQ(m.template_rig.shapes[1].positions, rig.shapes[1].positions);
  EXPECT_EQ(m.provenance.build, "test");
  EXPECT_FALSE(m.weights.empty());
  // Same bytes again for the same content: the format is deterministic.
  ASSERT_OK_AND_ASSIGN(std::string bytes, ReadFileToString(path));
  EXPECT_EQ(SerializeModelFile(m), bytes);
}

TEST(ModelFileTest, RefusesTruncatedCorruptForeignAndOtherTemplate) {
  const Rig rig = TemplateRig(6);
  const std::string path = TempPath("refuse.nfdt");
  ASSERT_OK(WriteUntrainedModel(path, TinyConfig(), rig).status());
  ASSERT_OK_AND_ASSIGN(std::string bytes, ReadFileToString(path));

  ASSERT_OK(
      WriteFileAtomically(path + ".cut", bytes.substr(0, bytes.size() / 2)));
  EXPECT_THAT(ReadModelFile(path + ".cut"),
              StatusIs(absl::StatusCode::kDataLoss, HasSubstr("truncated")));
  std::string corrupt = bytes;
  corrupt[corrupt.size() / 2] ^= 0x40;
  ASSERT_OK(WriteFileAtomically(path + ".bad", corrupt));
  EXPECT_THAT(ReadModelFile(path + ".bad"),
              StatusIs(absl::StatusCode::kDataLoss, HasSubstr("checksum")));
  ASSERT_OK(WriteFileAtomically(path + ".obj", "v 0 0 0\n"));
  EXPECT_THAT(ReadModelFile(path + ".obj"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("magic")));

  const Mesh other = GridPatch(7);
  const uint64_t other_topology =
      TopologyHash(other.num_vertices(), other.faces);
  EXPECT_THAT(ReadModelFile(path, other_topology),
              StatusIs(absl::StatusCode::kFailedPrecondition,
                       HasSubstr("another template")));
  EngineOptions eo;
  eo.expected_template_topology = other_topology;
  EXPECT_THAT(Engine::Load(path, eo),
              StatusIs(absl::StatusCode::kFailedPrecondition));
  EXPECT_THAT(Engine::Load(path + ".cut", {}),
              StatusIs(absl::StatusCode::kDataLoss));
}

// The model file's framing (model_file.h): header, payload, checksum.
std::string WithFraming(const std::string& payload) {
  std::string file = "NFDTMODL";
  const uint32_t version = kModelFormatVersion;
  const uint64_t size = payload.size();
  file.append(reinterpret_cast<const char*>(&version), 4);
  file.append(reinterpret_cast<const char*>(&size), 8);
  file += payload;
  Hasher h;
  h.Add(payload);
  const uint64_t digest = h.digest();
  return file.append(reinterpret_cast<const char*>(&digest), 8);
}

// One payload entry of kind float64 and shape `dims`, holding `data`.
std::string Float64Entry(const std::string& name,
                         const std::vector<int64_t>& dims,
                         const std::string& data) {
  std::string e(1, '\2');
  auto put = [&e](auto v) {
    e.append(reinterpret_cast<const char*>(&v), sizeof(v));
  };
  put(static_cast<uint32_t>(name.size()));
  e += name;
  put(static_cast<uint32_t>(dims.size()));
  for (int64_t d : dims) put(d);
  put(static_cast<uint64_t>(data.size()));
  return e + data;
}

// Sizes a file declares are checked against its bytes before they are used:
// inputs that once crashed the reader or made it allocate for what the file
// only claims (fuzz/regressions/model has them as files).
TEST(ModelFileTest, RefusesSizesTheBytesDoNotHold) {
  const Rig rig = TemplateRig(4);
  const std::string path = TempPath("sizes.nfdt");
  ASSERT_OK(WriteUntrainedModel(path, TinyConfig(), rig).status());
  ASSERT_OK_AND_ASSIGN(std::string bytes, ReadFileToString(path));
  const std::string payload = bytes.substr(20, bytes.size() - 28);
  ASSERT_OK(ParseModelFile(WithFraming(payload), "framed"));

  // A payload size of 2^64 - 8 in a 20-byte file wrapped the size check and
  // the checksum read 2^64 bytes (SEGV).
  std::string header = bytes.substr(0, 12);
  const uint64_t wraps = ~uint64_t{0} - 7;
  header.append(reinterpret_cast<const char*>(&wraps), 8);
  EXPECT_THAT(ParseModelFile(header, "wraps"),
              StatusIs(absl::StatusCode::kDataLoss, HasSubstr("truncated")));
  // 2^60 by 2 float64 UVs in 0 bytes: the element count wrapped to 0 bytes
  // and 2^61 doubles were allocated (bad_alloc).
  EXPECT_THAT(
      ParseModelFile(
          WithFraming(payload +
                      Float64Entry("template/uvs", {int64_t{1} << 60, 2}, "")),
          "uvs"),
      StatusIs(absl::StatusCode::kDataLoss, HasSubstr("does not hold")));
  // A rank of 2^32 - 1: 32 GB of dims were sized before the entry (rank
  // at most 8) was refused.
  std::string ranked(1, '\4');
  const uint32_t name_length = 1, rank = ~uint32_t{0};
  ranked.append(reinterpret_cast<const char*>(&name_length), 4) += "x";
  ranked.append(reinterpret_cast<const char*>(&rank), 4);
  EXPECT_THAT(
      ParseModelFile(WithFraming(ranked + std::string(64, '\0')), "rank"),
      StatusIs(absl::StatusCode::kDataLoss, HasSubstr("malformed")));
  // An entry twice: the second silently replaced the first.
  const std::string neutral = Float64Entry(
      "template/neutral", {rig.neutral.num_vertices(), 3},
      std::string(reinterpret_cast<const char*>(rig.neutral.positions.data()),
                  rig.neutral.positions.size() * sizeof(double)));
  EXPECT_THAT(ParseModelFile(WithFraming(payload + neutral), "twice"),
              StatusIs(absl::StatusCode::kDataLoss,
                       HasSubstr("'template/neutral' appears twice")));
}

TEST(ModelFileTest, EngineRefusesWeightsOfAnotherConfig) {
  const Rig rig = TemplateRig(5);
  ASSERT_OK_AND_ASSIGN(ModelFile m, [&]() -> absl::StatusOr<ModelFile> {
    auto p = WriteUntrainedModel(TempPath("cfg.nfdt"), TinyConfig(), rig);
    if (!p.ok()) return p.status();
    return ReadModelFile(*p);
  }());
  m.config.width = 32;  // weights are for width 16
  m.config.heads = 2;
  const std::string path = TempPath("cfg_mismatch.nfdt");
  ASSERT_OK(WriteModelFile(path, m));
  EXPECT_THAT(Engine::Load(path, {}),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("shape")));
}

TEST(LearnerTest, ChunkedAttentionEqualsUnchunked) {
  const Mesh tmpl = GridPatch(9);  // 81 vertices > chunk 16
  for (const std::string attention : {"full", "induced"}) {
    ModelConfig a = TinyConfig(attention), b = a;
    a.query_chunk = 16;
    b.query_chunk = 4096;
    LearnerOptions la, lb;
    la.config = a;
    lb.config = b;
    ASSERT_OK_AND_ASSIGN(auto x, Learner::Create(la));
    ASSERT_OK_AND_ASSIGN(auto y, Learner::Create(lb));
    const Batch batch = MakeBatch(a, tmpl, 2, 5);
    ASSERT_OK_AND_ASSIGN(double ex, x->MeanErrorMm(batch));
    ASSERT_OK_AND_ASSIGN(double ey, y->MeanErrorMm(batch));
    EXPECT_NEAR(ex, ey, 1e-4 * std::max(1.0, ex)) << attention;
  }
}

TEST(LearnerTest, TrainingIsDeterministicForASeed) {
  const Mesh tmpl = GridPatch(6);
  auto run = [&](uint64_t seed) {
    LearnerOptions lo;
    lo.config = TinyConfig();
    lo.seed = seed;
    lo.threads = 1;
    auto learner = Learner::Create(lo);
    EXPECT_TRUE(learner.ok());
    for (int step = 0; step < 5; ++step)
      EXPECT_TRUE(
          (*learner)->Step(MakeBatch(lo.config, tmpl, 2, step), 1e-3).ok());
    return (*learner)->Weights();
  };
  auto a = run(7), b = run(7), c = run(8);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i)
    EXPECT_EQ(a[i].values, b[i].values) << a[i].name;
  EXPECT_NE(a[0].values, c[0].values);
}

class TinyFitTest : public ::testing::TestWithParam<int> {};

// With raw positions and with Fourier position bands.
TEST_P(TinyFitTest, TinyModelOverfitsTinyDataset) {
  const Mesh tmpl = GridPatch(6);
  LearnerOptions lo;
  lo.config = TinyConfig();
  lo.config.width = 32;
  lo.config.heads = 4;
  lo.config.position_bands = GetParam();
  ASSERT_OK_AND_ASSIGN(auto learner, Learner::Create(lo));
  const Batch batch = MakeBatch(lo.config, tmpl, 4, 11);
  ASSERT_OK_AND_ASSIGN(double before, learner->MeanErrorMm(batch));
  double first_loss = 0, loss = 0;
  for (int step = 0; step < 300; ++step) {
    ASSERT_OK_AND_ASSIGN(loss, learner->Step(batch, 3e-3));
    if (step == 0) first_loss = loss;
  }
  ASSERT_OK_AND_ASSIGN(double after, learner->MeanErrorMm(batch));
  EXPECT_LT(loss, 0.05 * first_loss);
  EXPECT_LT(after, 0.25 * before);
}
INSTANTIATE_TEST_SUITE_P(Bands, TinyFitTest, ::testing::Values(0, 4));

// Banded encoders take 6 more inputs per band; weights of another band count
// are refused by shape, not silently misread.
TEST(LearnerTest, PositionBandsWidenTheEncodersInputs) {
  LearnerOptions raw;
  raw.config = TinyConfig();
  raw.threads = 1;
  LearnerOptions banded = raw;
  banded.config.position_bands = 3;
  ASSERT_OK_AND_ASSIGN(auto a, Learner::Create(raw));
  ASSERT_OK_AND_ASSIGN(auto b, Learner::Create(banded));
  EXPECT_EQ(b->num_parameters() - a->num_parameters(),
            2 * 18 * raw.config.width);
  EXPECT_FALSE(b->SetWeights(a->Weights()).ok());
  EXPECT_GT(ForwardFlops(banded.config, 1000), ForwardFlops(raw.config, 1000));
}

// With the gate a trained correction vanishes where the template does not
// move; the same weights without it move still vertices.
TEST(LearnerTest, CorrectionGateKeepsStillVerticesStill) {
  const Mesh tmpl = GridPatch(6);
  LearnerOptions gated;
  gated.config = TinyConfig();
  gated.config.delta_skip = true;
  gated.config.correction_gate_mm = 0.3;
  gated.threads = 1;
  ASSERT_OK_AND_ASSIGN(auto learner, Learner::Create(gated));
  for (int step = 0; step < 20; ++step)
    ASSERT_OK(
        learner->Step(MakeBatch(gated.config, tmpl, 2, step), 3e-3).status());
  // Template at rest, target at rest: any output is the correction alone.
  Batch still;
  still.samples = 1;
  still.vertices = tmpl.num_vertices();
  const Positions s0 = GridPatch(6, 14).positions;
  const FeaturesF tf =
      TemplateFeatures(gated.config, tmpl.positions, tmpl.positions);
  const FeaturesF gf = TargetFeatures(gated.config, s0, tmpl.positions);
  still.template_features.assign(tf.data(), tf.data() + tf.size());
  still.target_features.assign(gf.data(), gf.data() + gf.size());
  still.target_displacement.assign(3 * still.vertices, 0.0f);
  ASSERT_OK_AND_ASSIGN(double gated_mm, learner->MeanErrorMm(still));
  LearnerOptions open = gated;
  open.config.correction_gate_mm = 0;
  ASSERT_OK_AND_ASSIGN(auto ungated, Learner::Create(open));
  ASSERT_OK(ungated->SetWeights(learner->Weights()));
  ASSERT_OK_AND_ASSIGN(double ungated_mm, ungated->MeanErrorMm(still));
  std::printf("still vertices: %.2g mm with the gate, %.3f mm without\n",
              gated_mm, ungated_mm);
  EXPECT_LT(gated_mm, 1e-6);
  EXPECT_GT(ungated_mm, 1e-3);
  ModelConfig bad = TinyConfig();
  bad.correction_gate_mm = 0.3;  // without delta_skip
  EXPECT_THAT(bad.Validate(), StatusIs(absl::StatusCode::kInvalidArgument,
                                       HasSubstr("correction_gate_mm")));
}

// One sample on the 6 x 6 grid: the template moved by d (#V by 3, mm), the
// target neutral a 14 mm-high grid, the truth scale * d + offset_mm.
Batch MappedDeltaBatch(const ModelConfig& config, const Positions& t0,
                       const Positions& d, double scale,
                       const Eigen::Vector3d& offset_mm) {
  const Positions moved = t0 + d;
  const FeaturesF tf = TemplateFeatures(config, t0, moved);
  const Positions s0 = GridPatch(6, 14).positions;
  const FeaturesF gf = TargetFeatures(config, s0, t0);
  Batch b;
  b.samples = 1;
  b.vertices = static_cast<int>(t0.rows());
  b.template_features.assign(tf.data(), tf.data() + tf.size());
  b.target_features.assign(gf.data(), gf.data() + gf.size());
  for (int i = 0; i < b.vertices; ++i)
    for (int k = 0; k < 3; ++k)
      b.target_displacement.push_back(static_cast<float>(
          (scale * d(i, k) + offset_mm(k)) / config.displacement_scale_mm));
  return b;
}

// The linear-map head: prediction = d + M d + gated correction, with M and
// the correction the output layer's 12 channels. Set by hand through the
// output layer's bias (its weights are zero in an untrained delta-skip model),
// the prediction must be exactly (1 + s) d + c.
TEST(LearnerTest, LinearMapHeadAppliesItsMatrixToTheTemplateDisplacement) {
  const Mesh tmpl = GridPatch(6);
  LearnerOptions lo;
  lo.config = TinyConfig("induced");
  lo.config.delta_skip = true;
  lo.config.linear_map = true;
  lo.threads = 1;
  ASSERT_OK_AND_ASSIGN(auto learner, Learner::Create(lo));
  const Positions d = Expression(tmpl.positions, 4);  // mm
  auto batch_for = [&](double scale, const Eigen::Vector3d& offset_mm) {
    return MappedDeltaBatch(lo.config, tmpl.positions, d, scale, offset_mm);
  };
  const Eigen::Vector3d none = Eigen::Vector3d::Zero();
  // Untrained: delta transfer.
  ASSERT_OK_AND_ASSIGN(double untrained,
                       learner->MeanErrorMm(batch_for(1, none)));
  EXPECT_LT(untrained, 1e-5);
  std::vector<WeightTensor> w = learner->Weights();
  auto bias = std::find_if(w.begin(), w.end(), [](const WeightTensor& t) {
    return t.name == "output_mlp.2.bias";
  });
  ASSERT_NE(bias, w.end());
  ASSERT_EQ(bias->values.size(), 12u);
  const float s = 0.5f, c_mm = 2.0f;
  bias->values[0] = bias->values[4] = bias->values[8] = s;  // M = s I
  bias->values[11] = c_mm / static_cast<float>(lo.config.displacement_scale_mm);
  ASSERT_OK(learner->SetWeights(w));
  ASSERT_OK_AND_ASSIGN(double mapped, learner->MeanErrorMm(batch_for(
                                          1 + s, Eigen::Vector3d(0, 0, c_mm))));
  ASSERT_OK_AND_ASSIGN(double as_delta,
                       learner->MeanErrorMm(batch_for(1, none)));
  std::printf("linear map (1.5 d + 2 mm z): %.2g mm off; %.3f mm from delta\n",
              mapped, as_delta);
  // (TinyConfig has no correction gate, so the correction channel is c.)
  EXPECT_LT(mapped, 1e-4);
  EXPECT_GT(as_delta, 1.0);
}

// The identity-rank part of the map: M += sum_k z_k G_k with z the projected
// identity code and G_k output channels 12 + 9k onwards. With the projection
// set to a constant z = (1, 0.5) through its bias and G_0 = 0.4 I, G_1 =
// -0.2 I through the output bias, the prediction must be (1 + 0.3) d.
TEST(LearnerTest, IdentityRankAddsAMapLinearInTheIdentityCode) {
  const Mesh tmpl = GridPatch(6);
  LearnerOptions lo;
  lo.config = TinyConfig("induced");
  lo.config.delta_skip = true;
  lo.config.linear_map = true;
  lo.config.identity_code = true;
  lo.config.identity_rank = 2;
  lo.threads = 1;
  ASSERT_OK_AND_ASSIGN(auto learner, Learner::Create(lo));
  const Positions d = Expression(tmpl.positions, 4);  // mm
  auto batch_for = [&](double scale) {
    return MappedDeltaBatch(lo.config, tmpl.positions, d, scale,
                            Eigen::Vector3d::Zero());
  };
  ASSERT_OK_AND_ASSIGN(double untrained, learner->MeanErrorMm(batch_for(1)));
  EXPECT_LT(untrained, 1e-5);  // the G_k start at zero: delta transfer
  std::vector<WeightTensor> w = learner->Weights();
  auto find = [&](const std::string& name) {
    return std::find_if(w.begin(), w.end(),
                        [&](const WeightTensor& t) { return t.name == name; });
  };
  auto out_bias = find("output_mlp.2.bias");
  auto z_weight = find("identity_projection.weight");
  auto z_bias = find("identity_projection.bias");
  ASSERT_NE(out_bias, w.end());
  ASSERT_NE(z_weight, w.end());
  ASSERT_NE(z_bias, w.end());
  ASSERT_EQ(out_bias->values.size(), 12u + 18u);
  std::fill(z_weight->values.begin(), z_weight->values.end(), 0.0f);
  z_bias->values = {1.0f, 0.5f};
  for (int k : {0, 4, 8}) {
    out_bias->values[12 + k] = 0.4f;       // G_0 = 0.4 I
    out_bias->values[12 + 9 + k] = -0.2f;  // G_1 = -0.2 I
  }
  ASSERT_OK(learner->SetWeights(w));
  ASSERT_OK_AND_ASSIGN(double mapped, learner->MeanErrorMm(batch_for(1.3)));
  ASSERT_OK_AND_ASSIGN(double as_delta, learner->MeanErrorMm(batch_for(1)));
  std::printf(
      "identity rank (1 + 0.4 - 0.1) d: %.2g mm off; %.3f mm from "
      "delta\n",
      mapped, as_delta);
  EXPECT_LT(mapped, 1e-4);
  EXPECT_GT(as_delta, 0.3);
}

// The weight average after each step: average = d * average + (1 - d) *
// live with d = min(decay, (1 + t) / (10 + t)) at step t, starting from the
// initial weights; validation measures the average.
TEST(LearnerTest, WeightAverageFollowsTheLiveWeights) {
  const Mesh tmpl = GridPatch(6);
  LearnerOptions lo;
  lo.config = TinyConfig();
  lo.threads = 1;
  lo.weight_average_decay = 0.5;
  ASSERT_OK_AND_ASSIGN(auto learner, Learner::Create(lo));
  const Batch b = MakeBatch(lo.config, tmpl, 3, 4);
  std::vector<float> average = learner->AveragedWeights()[0].values;
  EXPECT_EQ(average, learner->Weights()[0].values);
  for (int t = 0; t < 4; ++t) {
    ASSERT_OK(learner->Step(b, 1e-2).status());
    const double d = std::min(0.5, (1.0 + t) / (10.0 + t));
    const std::vector<float> live = learner->Weights()[0].values;
    for (size_t i = 0; i < average.size(); ++i)
      average[i] = static_cast<float>(d * average[i] + (1 - d) * live[i]);
  }
  const std::vector<float> got = learner->AveragedWeights()[0].values;
  ASSERT_EQ(got.size(), average.size());
  double worst = 0;
  for (size_t i = 0; i < got.size(); ++i)
    worst = std::max(worst, std::abs(static_cast<double>(got[i] - average[i])));
  EXPECT_LT(worst, 1e-6);
  EXPECT_NE(got, learner->Weights()[0].values);
  // The validation error is the averaged network's: a learner given the
  // average as its live weights, averaging off, measures the same.
  LearnerOptions plain = lo;
  plain.weight_average_decay = 0;
  ASSERT_OK_AND_ASSIGN(auto copy, Learner::Create(plain));
  ASSERT_OK(copy->SetWeights(learner->AveragedWeights()));
  ASSERT_OK_AND_ASSIGN(double averaged, learner->MeanErrorMm(b));
  ASSERT_OK_AND_ASSIGN(double copied, copy->MeanErrorMm(b));
  EXPECT_NEAR(averaged, copied, 1e-6);
  // Its state round-trips through a checkpoint string.
  ASSERT_OK_AND_ASSIGN(std::string state, learner->AverageState());
  ASSERT_OK_AND_ASSIGN(auto other, Learner::Create(lo));
  ASSERT_OK(other->SetAverageState(state));
  EXPECT_EQ(other->AveragedWeights()[0].values, got);
  EXPECT_THAT(copy->SetAverageState(state),
              StatusIs(absl::StatusCode::kFailedPrecondition));
  LearnerOptions bad = lo;
  bad.weight_average_decay = 1;
  EXPECT_THAT(Learner::Create(bad),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("weight_average_decay")));
}

TEST(LearnerTest, OptimizerStateRoundTrip) {
  LearnerOptions lo;
  lo.config = TinyConfig();
  ASSERT_OK_AND_ASSIGN(auto a, Learner::Create(lo));
  const Batch batch = MakeBatch(lo.config, GridPatch(5), 2, 1);
  ASSERT_OK(a->Step(batch, 1e-3).status());
  ASSERT_OK_AND_ASSIGN(std::string state, a->OptimizerState());
  lo.seed = 99;
  ASSERT_OK_AND_ASSIGN(auto b, Learner::Create(lo));
  ASSERT_OK(b->SetWeights(a->Weights()));
  ASSERT_OK(b->SetOptimizerState(state));
  ASSERT_OK(a->Step(batch, 1e-3).status());
  ASSERT_OK(b->Step(batch, 1e-3).status());
  EXPECT_EQ(a->Weights()[0].values, b->Weights()[0].values);
}

class EngineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    rig_ = TemplateRig(8);
    config_ = TinyConfig();
    config_.delta_skip = true;  // untrained == delta transfer
    path_ = TempPath("engine.nfdt");
    ASSERT_OK(WriteUntrainedModel(path_, config_, rig_).status());
    EngineOptions eo;
    eo.threads = 1;
    ASSERT_OK_AND_ASSIGN(engine_, Engine::Load(path_, eo));
  }
  Rig rig_;
  ModelConfig config_;
  std::string path_;
  std::unique_ptr<Engine> engine_;
};

TEST_F(EngineTest, InfoAndUntrainedDeltaSkipIsDeltaTransfer) {
  const ModelInfo& info = engine_->info();
  EXPECT_EQ(info.template_vertices, 64);
  EXPECT_EQ(info.shape_names, (std::vector<std::string>{"jawOpen", "smile"}));
  EXPECT_EQ(info.width, 16);
  EXPECT_EQ(info.attention, "full");
  EXPECT_EQ(engine_->template_rig().num_shapes(), 2);

  Mesh target = GridPatch(8, 20);  // same topology, another face
  ASSERT_OK_AND_ASSIGN(std::string id, engine_->RegisterTarget(target));
  ASSERT_OK_AND_ASSIGN(std::string again, engine_->RegisterTarget(target));
  EXPECT_EQ(id, again);
  EXPECT_TRUE(engine_->HasTarget(id));
  std::vector<Positions> frames;
  for (const Blendshape& s : rig_.shapes) frames.push_back(s.positions);
  frames.push_back(rig_.neutral.positions);
  ASSERT_OK_AND_ASSIGN(auto out, engine_->Transfer(id, frames));
  ASSERT_EQ(out.size(), 3u);
  for (int f = 0; f < 2; ++f) {
    ASSERT_EQ(out[f].rows(), 64);
    EXPECT_LT(
        (out[f] - (frames[f] - rig_.neutral.positions)).cwiseAbs().maxCoeff(),
        1e-3);
  }
  EXPECT_LT(out[2].cwiseAbs().maxCoeff(), 1e-4);  // neutral in, no motion out
  EXPECT_EQ(info.identity_prior, 0);
  EngineOptions prior_only;
  prior_only.output = EngineOptions::Output::kIdentityPriorOnly;
  EXPECT_THAT(Engine::Load(path_, prior_only),
              StatusIs(absl::StatusCode::kFailedPrecondition,
                       HasSubstr("has no identity prior")));
}

// Max |a - b|; infinity when the shapes differ.
double MaxDiff(const Positions& a, const Positions& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols())
    return std::numeric_limits<double>::infinity();
  return (a - b).cwiseAbs().maxCoeff();
}

// One call carrying frames of targets of the template's topology and of
// another (a different token count each), interleaved as the server's
// batcher interleaves streams: every frame's result has the bits of the
// same frame transferred alone, for full and induced attention; a frame of
// an unknown target or a bad frame fails alone.
TEST_F(EngineTest, BatchesMixingTargetsGiveEachFrameItsSingleFrameBits) {
  for (const std::string attention : {"full", "induced"}) {
    ModelConfig c = TinyConfig(attention);  // delta_skip off: all network
    const std::string path = TempPath("engine_batch_" + attention + ".nfdt");
    ASSERT_OK(WriteUntrainedModel(path, c, rig_).status());
    EngineOptions eo;
    eo.threads = 1;
    ASSERT_OK_AND_ASSIGN(auto engine, Engine::Load(path, eo));
    std::vector<std::string> ids;
    for (const Mesh& target :
         {GridPatch(8, 14), GridPatch(8, 9), GridPatch(11), GridPatch(13, 4)}) {
      ASSERT_OK_AND_ASSIGN(std::string id, engine->RegisterTarget(target));
      ids.push_back(id);
    }
    std::vector<TargetFrame> batch;
    for (int f = 0; f < 12; ++f)
      batch.push_back({ids[f % ids.size()],
                       rig_.neutral.positions +
                           Expression(rig_.neutral.positions, f - 5.5)});
    batch.push_back({"0123456789abcdef", rig_.neutral.positions});
    batch.push_back({ids[0], Positions::Zero(10, 3)});
    const std::vector<absl::StatusOr<Positions>> together =
        engine->TransferBatch(batch);
    ASSERT_EQ(together.size(), batch.size());
    for (int f = 0; f < 12; ++f) {
      ASSERT_OK_AND_ASSIGN(
          auto alone,
          engine->Transfer(batch[f].target_id, {batch[f].template_frame}));
      ASSERT_TRUE(together[f].ok()) << together[f].status();
      EXPECT_EQ(MaxDiff(*together[f], alone[0]), 0.0)
          << attention << " frame " << f;
    }
    EXPECT_THAT(together[12], StatusIs(absl::StatusCode::kNotFound));
    EXPECT_THAT(together[13], StatusIs(absl::StatusCode::kInvalidArgument,
                                       HasSubstr("has 10 vertices")));
    // Several frames of one target in one call: the same bits again.
    std::vector<Positions> frames;
    for (int f = 0; f < 12; f += 4) frames.push_back(batch[f].template_frame);
    ASSERT_OK_AND_ASSIGN(auto one_target, engine->Transfer(ids[0], frames));
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(MaxDiff(one_target[k], *together[4 * k]), 0.0);
    EXPECT_GT(MaxDiff(*together[0], *together[4]), 1e-6);  // frames matter
  }
}

// With no blocks the network is pointwise: a vertex's output sees only its own
// inputs, unless the identity code carries the whole target neutral to it.
// Untrained, the code has no effect (its last layer starts at zero).
TEST_F(EngineTest, IdentityCodeLetsTheWholeTargetShapeEveryVertex) {
  auto vertex0_change = [&](bool identity_code, bool perturb_code) {
    ModelConfig c = TinyConfig();
    c.blocks = 0;
    c.position_bands = 2;
    c.identity_code = identity_code;
    auto m = UntrainedModel(c, rig_);
    EXPECT_TRUE(m.ok()) << m.status();
    for (WeightTensor& w : m->weights)
      if (perturb_code && w.name == "identity_mlp.2.weight")
        for (size_t i = 0; i < w.values.size(); ++i)
          w.values[i] = 0.5f * static_cast<float>(std::sin(1.0 + i));
    const std::string path = TempPath("engine_identity.nfdt");
    EXPECT_TRUE(WriteModelFile(path, *m).ok());
    auto engine = Engine::Load(path, EngineOptions{});
    EXPECT_TRUE(engine.ok()) << engine.status();
    Mesh near = GridPatch(8, 14), far = near;
    far.positions.row(63) += Eigen::RowVector3d(0, 0, 6);  // opposite corner
    const std::vector<Positions> frame{rig_.shapes[0].positions};
    auto a = (*engine)->Transfer(*(*engine)->RegisterTarget(near), frame);
    auto b = (*engine)->Transfer(*(*engine)->RegisterTarget(far), frame);
    EXPECT_TRUE(a.ok() && b.ok());
    return ((*a)[0].row(0) - (*b)[0].row(0)).norm();
  };
  const double pointwise = vertex0_change(false, false);
  const double untrained_code = vertex0_change(true, false);
  const double trained_code = vertex0_change(true, true);
  std::printf(
      "vertex 0 moves %.2g / %.2g / %.3g mm when the far corner of "
      "the target changes (no code / untrained code / code)\n",
      pointwise, untrained_code, trained_code);
  EXPECT_LT(pointwise, 1e-6);
  EXPECT_LT(untrained_code, 1e-6);
  EXPECT_GT(trained_code, 1e-3);
}

// The identity-rank map goes through the engine's cached target code: with
// G_0 = 0.4 I and a projection that reads the pooled code, moving the far
// corner of the target changes vertex 0 of a block-free network, and each
// target's own code reaches its frames in a batch mixing the two.
TEST_F(EngineTest, IdentityRankMapReachesEveryVertexThroughTheCache) {
  ModelConfig c = TinyConfig();
  c.blocks = 0;
  c.position_bands = 2;
  c.delta_skip = true;
  c.linear_map = true;
  c.identity_code = true;
  c.identity_rank = 2;
  ASSERT_OK_AND_ASSIGN(ModelFile m, UntrainedModel(c, rig_));
  for (WeightTensor& w : m.weights) {
    if (w.name == "identity_projection.weight")
      for (size_t i = 0; i < w.values.size(); ++i)
        w.values[i] = 0.5f * static_cast<float>(std::sin(1.0 + i));
    if (w.name == "output_mlp.2.bias")
      for (int k : {0, 4, 8}) w.values[12 + k] = 0.4f;
  }
  const std::string path = TempPath("engine_rank.nfdt");
  ASSERT_OK(WriteModelFile(path, m));
  ASSERT_OK_AND_ASSIGN(auto engine, Engine::Load(path, EngineOptions{}));
  Mesh near = GridPatch(8, 14), far = near;
  far.positions.row(63) += Eigen::RowVector3d(0, 0, 6);  // opposite corner
  ASSERT_OK_AND_ASSIGN(std::string near_id, engine->RegisterTarget(near));
  ASSERT_OK_AND_ASSIGN(std::string far_id, engine->RegisterTarget(far));
  const Positions& frame = rig_.shapes[0].positions;
  ASSERT_OK_AND_ASSIGN(auto a, engine->Transfer(near_id, {frame}));
  ASSERT_OK_AND_ASSIGN(auto b, engine->Transfer(far_id, {frame}));
  const double moved = (a[0].row(0) - b[0].row(0)).norm();
  std::printf("vertex 0 moves %.3g mm when the far corner changes\n", moved);
  EXPECT_GT(moved, 1e-3);
  // Each target's cached code reaches its own frames in a mixed batch.
  const auto mixed = engine->TransferBatch(
      {{far_id, frame}, {near_id, frame}, {far_id, frame}});
  for (int f = 0; f < 3; ++f) ASSERT_TRUE(mixed[f].ok()) << mixed[f].status();
  EXPECT_EQ(MaxDiff(*mixed[0], b[0]), 0.0);
  EXPECT_EQ(MaxDiff(*mixed[1], a[0]), 0.0);
  EXPECT_EQ(MaxDiff(*mixed[2], b[0]), 0.0);
}

// Two untrained block-free models with a vertex table (TinyConfig): one
// as made, at `plain_path`, and one with a code set on template vertex
// `coded_vertex`, at `coded_path` (that one also to `coded`).
absl::Status WriteVertexCodeModels(const Rig& rig, int coded_vertex,
                                   const std::string& plain_path,
                                   const std::string& coded_path,
                                   ModelFile* coded) {
  ModelConfig c = TinyConfig();
  c.blocks = 0;
  c.vertex_codes = rig.neutral.num_vertices();
  NFDT_ASSIGN_OR_RETURN(*coded, UntrainedModel(c, rig));
  NFDT_RETURN_IF_ERROR(WriteModelFile(plain_path, *coded));
  for (WeightTensor& w : coded->weights)
    if (w.name == "vertex_table")
      for (int k = 0; k < 16; ++k)
        w.values[coded_vertex * 16 + k] = std::cos(1.0f + k);
  return WriteModelFile(coded_path, *coded);
}

// The vertex table: a block-free network without the delta skip is
// pointwise, so a code set on template vertex 5 moves the target at that
// vertex only (same topology), and on another topology exactly at the target
// vertices whose corresponding template triangle has vertex 5 as a corner.
TEST_F(EngineTest, VertexCodesMoveTheirOwnVertexAndFollowTheCorrespondence) {
  const int coded_vertex = 5;
  const std::string plain_path = TempPath("engine_codes0.nfdt");
  const std::string path = TempPath("engine_codes.nfdt");
  ModelFile m;
  ASSERT_OK(WriteVertexCodeModels(rig_, coded_vertex, plain_path, path, &m));
  ASSERT_OK_AND_ASSIGN(auto plain, Engine::Load(plain_path, {}));
  ASSERT_OK_AND_ASSIGN(auto coded, Engine::Load(path, {}));
  const std::vector<Positions> frame{rig_.shapes[0].positions};
  // The network's own reading: its output not smoothed over the target
  // (TargetOptions::correction_smoothing_mm), which spreads a change.
  TargetOptions pointwise;
  pointwise.correction_smoothing_mm = 0;
  auto change = [&](const Mesh& target) {
    auto a = plain->Transfer(*plain->RegisterTarget(target, pointwise), frame);
    auto b = coded->Transfer(*coded->RegisterTarget(target, pointwise), frame);
    EXPECT_TRUE(a.ok() && b.ok());
    return Eigen::VectorXd(((*a)[0] - (*b)[0]).rowwise().norm());
  };
  const Eigen::VectorXd same = change(GridPatch(8, 14));
  for (int v = 0; v < 64; ++v) {
    if (v == coded_vertex)
      EXPECT_GT(same(v), 1e-3);
    else
      EXPECT_LT(same(v), 1e-6) << "vertex " << v;
  }
  const Mesh other = GridPatch(13, 14);
  ASSERT_OK_AND_ASSIGN(Correspondence corr,
                       ComputeCorrespondence(rig_.neutral, other, {}));
  const Eigen::VectorXd moved = change(other);
  int touching = 0;
  for (int v = 0; v < other.num_vertices(); ++v) {
    double weight = 0;
    for (int j = 0; j < 3; ++j)
      if (corr.template_triangles(corr.triangle[v], j) == coded_vertex)
        weight = corr.barycentric(v, j);
    if (weight > 1e-3) {
      ++touching;
      EXPECT_GT(moved(v), 1e-5) << "vertex " << v;
    } else if (weight == 0) {
      EXPECT_LT(moved(v), 1e-6) << "vertex " << v;
    }
  }
  std::printf(
      "vertex code at template vertex 5: %.3g mm there; %d of %d "
      "other-topology vertices read it\n",
      same(coded_vertex), touching, other.num_vertices());
  EXPECT_GT(touching, 0);
  // A table that is not one row per template vertex is refused on load.
  m.config.vertex_codes = 63;
  for (WeightTensor& w : m.weights)
    if (w.name == "vertex_table") {
      w.shape[0] = 63;
      w.values.resize(63 * 16);
    }
  ASSERT_OK(WriteModelFile(path, m));
  EXPECT_THAT(Engine::Load(path, {}),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("vertex_codes 63 is not the template's "
                                 "vertex count 64")));
}

// On a target of another topology what the model adds to delta transfer is
// smoothed over the target's surface (TargetOptions::
// correction_smoothing_mm): the pointwise change one vertex code makes
// spreads to more vertices and its peak falls, while the template's own
// topology and the delta transfer output are left as they are.
TEST_F(EngineTest, TheModelsCorrectionIsSmoothedOnAnotherTopologyOnly) {
  const std::string plain_path = TempPath("engine_smooth0.nfdt");
  const std::string path = TempPath("engine_smooth.nfdt");
  ModelFile m;
  ASSERT_OK(WriteVertexCodeModels(rig_, 5, plain_path, path, &m));
  ASSERT_OK_AND_ASSIGN(auto plain, Engine::Load(plain_path, {}));
  ASSERT_OK_AND_ASSIGN(auto coded, Engine::Load(path, {}));
  EngineOptions delta_options;
  delta_options.output = EngineOptions::Output::kDeltaTransfer;
  ASSERT_OK_AND_ASSIGN(auto delta, Engine::Load(path, delta_options));
  const std::vector<Positions> frame{rig_.shapes[0].positions};
  auto run = [&](Engine& e, const Mesh& target, double sigma,
                 const std::vector<Positions>& frames) {
    TargetOptions o;
    o.correction_smoothing_mm = sigma;
    absl::StatusOr<std::string> id = e.RegisterTarget(target, o);
    EXPECT_OK(id.status());
    absl::StatusOr<std::vector<Positions>> d = e.Transfer(*id, frames);
    EXPECT_OK(d.status());
    return d.ok() ? (*d)[0] : Positions();
  };
  auto change = [&](const Mesh& target, double sigma) {
    return Eigen::VectorXd(
        (run(*coded, target, sigma, frame) - run(*plain, target, sigma, frame))
            .rowwise()
            .norm());
  };
  const Mesh other = GridPatch(13, 14);
  const Eigen::VectorXd sharp = change(other, 0), smooth = change(other, 8);
  ASSERT_EQ(sharp.size(), smooth.size());
  auto reached = [](const Eigen::VectorXd& x) {
    return static_cast<int>((x.array() > 1e-3 * x.maxCoeff()).count());
  };
  std::printf(
      "one vertex code's change: peak %.3g mm on %d vertices as the network "
      "gives it, %.3g mm on %d smoothed (8 mm)\n",
      sharp.maxCoeff(), reached(sharp), smooth.maxCoeff(), reached(smooth));
  EXPECT_GT(sharp.maxCoeff(), 1e-3);
  EXPECT_LT(smooth.maxCoeff(), 0.8 * sharp.maxCoeff());
  EXPECT_GT(reached(smooth), reached(sharp));
  // The template's topology (the grid of 8 x 8 is the template's own), and
  // delta transfer, do not change with it.
  const Mesh same = GridPatch(8, 14);
  EXPECT_EQ(MaxDiff(run(*coded, same, 0, frame), run(*coded, same, 8, frame)),
            0.0);
  EXPECT_EQ(MaxDiff(run(*delta, other, 0, frame), run(*delta, other, 8, frame)),
            0.0);
  // Skin the template leaves still stays still: with a frame that moves one
  // template vertex, the smoothed model moves no target vertex that delta
  // transfer leaves where it is (the correction is gated again).
  Positions one = rig_.neutral.positions;
  one.row(20) += Eigen::RowVector3d(0.5, -1, 2);
  const Positions moved_delta = run(*delta, other, 8, {one});
  const Positions moved_model = run(*coded, other, 8, {one});
  int still = 0;
  for (Eigen::Index v = 0; v < moved_delta.rows(); ++v) {
    if (moved_delta.row(v).squaredNorm() > 0) continue;
    ++still;
    EXPECT_EQ(moved_model.row(v).squaredNorm(), 0.0) << "vertex " << v;
  }
  EXPECT_GT(still, 100);
  // A width that is not a finite number >= 0 is refused.
  for (double sigma : {-1.0, std::nan("")}) {
    TargetOptions o;
    o.correction_smoothing_mm = sigma;
    EXPECT_THAT(coded->RegisterTarget(other, o),
                StatusIs(absl::StatusCode::kInvalidArgument,
                         HasSubstr("correction smoothing")));
  }
}

// People on the engine's grid whose motion is the template's scaled by a
// gain that grows with their bump: an identity prior of rank 1 holds that
// exactly.
double BumpGain(double bump) { return 0.6 + 0.05 * bump; }

TEST_F(EngineTest, IdentityPriorIsTheUntrainedPredictionOnAnyTopology) {
  std::vector<PositionsF> neutrals, sides, expressions;
  const std::vector<double> bumps = {4, 8, 12, 16, 20, 24};
  for (double bump : bumps) {
    const Mesh s0 = GridPatch(8, bump);
    neutrals.push_back(s0.positions.cast<float>());
    for (double a : {-4.0, 2.0, 5.0}) {
      sides.push_back(
          (rig_.neutral.positions + Expression(rig_.neutral.positions, a))
              .cast<float>());
      expressions.push_back(
          (s0.positions + Expression(s0.positions, a) * BumpGain(bump))
              .cast<float>());
    }
  }
  IdentityPriorData data;
  data.template_neutral = rig_.neutral.positions.cast<float>();
  for (const PositionsF& n : neutrals) data.neutrals.push_back(&n);
  for (size_t s = 0; s < sides.size(); ++s)
    data.samples.push_back(
        {static_cast<int>(s / 3), &sides[s], &expressions[s]});
  IdentityPriorOptions po;
  po.rank = 1;
  po.ridge_mm2 = 1e-6;
  ASSERT_OK_AND_ASSIGN(IdentityPrior prior,
                       IdentityPrior::Fit(data, po, nullptr));

  ModelConfig c = TinyConfig();
  c.delta_skip = true;
  c.identity_prior = 1;
  ASSERT_OK_AND_ASSIGN(ModelFile m, UntrainedModel(c, rig_));
  const std::string path = TempPath("engine_prior.nfdt");
  EXPECT_THAT(WriteModelFile(path, m),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("identity prior: mean")));
  m.prior = prior;
  ASSERT_OK(WriteModelFile(path, m));
  ASSERT_OK_AND_ASSIGN(ModelFile back, ReadModelFile(path));
  EXPECT_EQ(back.prior.maps, prior.maps);
  EXPECT_EQ(back.prior.directions, prior.directions);
  EXPECT_EQ(back.prior.residual_mm2, prior.residual_mm2);
  ASSERT_OK_AND_ASSIGN(auto engine, Engine::Load(path, {}));

  // A new person between the training bumps, on the template's topology and
  // on a finer grid: the untrained model moves them at their own gain. The
  // finer grid is registered in the template's frame (keep_pose): a bumpy
  // patch gives the alignment little to hold on to, so where it ends moves
  // with the rounding of the input (0.71 mm of the prior's error here as
  // given, 1.66 at float32), and this is about the prior.
  const double bump = 14;
  const Positions frame = rig_.shapes[0].positions;  // Expression(, 5)
  TargetOptions in_place;
  in_place.keep_pose = true;
  for (int n : {8, 13}) {
    const Mesh target = GridPatch(n, bump);
    ASSERT_OK_AND_ASSIGN(std::string id,
                         engine->RegisterTarget(target, in_place));
    ASSERT_OK_AND_ASSIGN(auto out, engine->Transfer(id, {frame}));
    const Positions truth = Expression(target.positions, 5) * BumpGain(bump);
    const double error = (out[0] - truth).rowwise().norm().mean();
    const double delta =
        (Expression(target.positions, 5) - truth).rowwise().norm().mean();
    std::printf("%d x %d grid: prior %.4f mm, delta transfer %.4f mm\n", n, n,
                error, delta);
    EXPECT_LT(error, (n == 8 ? 0.01 : 0.3) * delta);
  }
  // The prior-only output (evaluation rows, guards) is the prior: here,
  // untrained, the same as the model's.
  EngineOptions prior_only;
  prior_only.output = EngineOptions::Output::kIdentityPriorOnly;
  ASSERT_OK_AND_ASSIGN(auto prior_engine, Engine::Load(path, prior_only));
  EXPECT_EQ(prior_engine->info().identity_prior, 1);
  const Mesh target = GridPatch(13, bump);
  ASSERT_OK_AND_ASSIGN(std::string id, engine->RegisterTarget(target));
  ASSERT_OK_AND_ASSIGN(std::string id2, prior_engine->RegisterTarget(target));
  ASSERT_OK_AND_ASSIGN(auto model_out, engine->Transfer(id, {frame}));
  ASSERT_OK_AND_ASSIGN(auto prior_out, prior_engine->Transfer(id2, {frame}));
  EXPECT_LT((model_out[0] - prior_out[0]).cwiseAbs().maxCoeff(), 1e-5);
  // prior_input widens the template MLP by the prior's three channels.
  c.prior_input = true;
  ASSERT_OK_AND_ASSIGN(ModelFile with_input, UntrainedModel(c, rig_));
  with_input.prior = prior;
  const std::string input_path = TempPath("engine_prior_input.nfdt");
  ASSERT_OK(WriteModelFile(input_path, with_input));
  ASSERT_OK_AND_ASSIGN(ModelFile input_back, ReadModelFile(input_path));
  EXPECT_TRUE(input_back.config.prior_input);
  ASSERT_OK_AND_ASSIGN(auto input_engine, Engine::Load(input_path, {}));
  ASSERT_OK_AND_ASSIGN(std::string id3, input_engine->RegisterTarget(target));
  ASSERT_OK_AND_ASSIGN(auto input_out, input_engine->Transfer(id3, {frame}));
  EXPECT_TRUE(input_out[0].allFinite());
  c.prior_input = false;

  c.delta_skip = false;
  EXPECT_THAT(c.Validate(), StatusIs(absl::StatusCode::kInvalidArgument,
                                     HasSubstr("identity_prior needs")));
  c.delta_skip = true;
  c.identity_prior = 0;
  c.prior_input = true;
  EXPECT_THAT(c.Validate(), StatusIs(absl::StatusCode::kInvalidArgument,
                                     HasSubstr("prior_input needs")));
}

TEST(LearnerTest, VertexCodesNeedEachTokensTemplateVertex) {
  const Mesh tmpl = GridPatch(6);
  LearnerOptions lo;
  lo.config = TinyConfig();
  lo.config.vertex_codes = 36;
  lo.threads = 1;
  ASSERT_OK_AND_ASSIGN(auto learner, Learner::Create(lo));
  Batch b = MakeBatch(lo.config, tmpl, 2, 7);
  EXPECT_THAT(learner->Step(b, 1e-3),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("template_vertex is empty")));
  for (int s = 0; s < 2; ++s)
    for (int v = 0; v < 36; ++v) b.template_vertex.push_back(v);
  b.template_vertex[40] = 36;
  EXPECT_THAT(learner->MeanErrorMm(b),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("template_vertex 36 is outside")));
  b.template_vertex[40] = 4;
  b.template_vertex.pop_back();
  EXPECT_THAT(learner->Step(b, 1e-3),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("template_vertex has 71 entries")));
  b.template_vertex.push_back(35);
  ASSERT_OK_AND_ASSIGN(double before, learner->MeanErrorMm(b));
  for (int i = 0; i < 30; ++i) ASSERT_OK(learner->Step(b, 3e-3).status());
  ASSERT_OK_AND_ASSIGN(double after, learner->MeanErrorMm(b));
  EXPECT_LT(after, before);
}

TEST_F(EngineTest, BadFramesAreClearErrors) {
  ASSERT_OK_AND_ASSIGN(std::string id,
                       engine_->RegisterTarget(GridPatch(8, 15)));
  std::vector<Positions> frames(3, rig_.neutral.positions);
  frames[2](5, 1) = std::nan("");
  EXPECT_THAT(
      engine_->Transfer(id, frames),
      StatusIs(absl::StatusCode::kInvalidArgument,
               HasSubstr("frame 2: vertex 5 coordinate y is not finite")));
  frames[2](5, 1) = INFINITY;
  EXPECT_THAT(engine_->Transfer(id, frames),
              StatusIs(absl::StatusCode::kInvalidArgument));
  frames[2] = Positions::Zero(10, 3);
  EXPECT_THAT(
      engine_->Transfer(id, frames),
      StatusIs(absl::StatusCode::kInvalidArgument,
               HasSubstr("frame 2: has 10 vertices, the template has 64")));
  EXPECT_THAT(engine_->Transfer("0123456789abcdef", {rig_.neutral.positions}),
              StatusIs(absl::StatusCode::kNotFound));
  Mesh broken = GridPatch(8);
  broken.positions(0, 0) = NAN;
  EXPECT_THAT(engine_->RegisterTarget(broken),
              StatusIs(absl::StatusCode::kInvalidArgument));
}

TEST_F(EngineTest, AnotherTopologyGoesThroughCorrespondence) {
  // The same surface tessellated at another resolution: the untrained
  // delta-skip model then returns the template displacement interpolated at
  // the target's vertices, close to the smooth field evaluated there.
  const Mesh target = GridPatch(13);
  ASSERT_OK_AND_ASSIGN(std::string id, engine_->RegisterTarget(target));
  const Positions frame = rig_.shapes[0].positions;
  ASSERT_OK_AND_ASSIGN(auto out, engine_->Transfer(id, {frame}));
  ASSERT_EQ(out[0].rows(), 169);
  ASSERT_OK_AND_ASSIGN(Correspondence c,
                       ComputeCorrespondence(rig_.neutral, target, {}));
  ASSERT_OK_AND_ASSIGN(Positions interpolated,
                       c.InterpolatePositions(frame - rig_.neutral.positions));
  ASSERT_OK_AND_ASSIGN(Positions expected,
                       c.ToTargetDisplacements(interpolated));
  EXPECT_LT((out[0] - expected).cwiseAbs().maxCoeff(), 1e-3);
  const Positions field = Expression(target.positions, 5);
  EXPECT_LT((out[0] - field).cwiseAbs().maxCoeff(), 1.0);  // field is ~5 mm
  EXPECT_GT(out[0].cwiseAbs().maxCoeff(), 3.0);
  ASSERT_OK_AND_ASSIGN(Mesh back, engine_->TargetNeutral(id));
  EXPECT_EQ(back.num_vertices(), 169);
}

// The template's own mesh delivered +z up with its face along -y (a Z-up
// DCC's axes) and those axes given: registered as another mesh would be (not
// read in the template's frame, which would take the turn for expression),
// so its displacements are the template's own turned.
TEST_F(EngineTest, TheTemplatesTopologyInOtherAxesIsRegisteredInThem) {
  Mesh turned = rig_.neutral;
  for (int v = 0; v < turned.num_vertices(); ++v) {
    const Eigen::RowVector3d p = rig_.neutral.positions.row(v);
    turned.positions.row(v) << p[0], -p[2], p[1];
  }
  TargetOptions axes;
  axes.up = Eigen::RowVector3d(0, 0, 1);
  axes.front = Eigen::RowVector3d(0, -1, 0);
  ASSERT_OK_AND_ASSIGN(std::string id, engine_->RegisterTarget(turned, axes));
  ASSERT_OK_AND_ASSIGN(std::string report, engine_->TargetReport(id));
  EXPECT_THAT(report, HasSubstr("up +z (given)"));
  ASSERT_OK_AND_ASSIGN(std::string own, engine_->RegisterTarget(rig_.neutral));
  const Positions frame = rig_.shapes[0].positions;
  ASSERT_OK_AND_ASSIGN(auto out, engine_->Transfer(id, {frame}));
  ASSERT_OK_AND_ASSIGN(auto expected, engine_->Transfer(own, {frame}));
  Positions back(out[0].rows(), 3);
  for (int v = 0; v < back.rows(); ++v)
    back.row(v) << out[0](v, 0), out[0](v, 2), -out[0](v, 1);
  EXPECT_GT(expected[0].cwiseAbs().maxCoeff(), 3.0);
  EXPECT_LT((back - expected[0]).rowwise().norm().mean(),
            0.1 * expected[0].rowwise().norm().mean());
}

TEST_F(EngineTest, AStudioHeadInCentimetresMovesItsFaceAsTheBareFace) {
  // An untrained network without the delta skip: its output depends on the
  // target's encoding, so the face only comes out the same if the network
  // sees the delivered head where it sees the bare face (units and pose
  // undone), and the eyeball (not the template's) must not move.
  // The fixture's Gaussian bump is round: ICP cannot tell its turn about z,
  // a face can. A bumpy grid has no such symmetry.
  Rig rig;
  rig.neutral = BumpyGrid(9, 80.0);
  rig.neutral.positions.rowwise() -= Eigen::RowVector3d(40, 40, 0);
  rig.shapes.push_back({"jawOpen", rig.neutral.positions +
                                       Expression(rig.neutral.positions, 5)});
  ModelConfig config = TinyConfig();
  config.delta_skip = false;
  const std::string path = TempPath("engine-random.nfdt");
  ASSERT_OK(WriteUntrainedModel(path, config, rig).status());
  EngineOptions eo;
  eo.threads = 1;
  ASSERT_OK_AND_ASSIGN(auto engine, Engine::Load(path, eo));
  Mesh bare = BumpyGrid(14, 80.0, /*quads=*/false);
  bare.positions.rowwise() -= Eigen::RowVector3d(40, 40, 0);
  Mesh head = bare;
  Mesh eyeball = Sphere(6, 10, 5.0);
  eyeball.positions.rowwise() += Eigen::RowVector3d(0, 0, 2);
  AppendPart(eyeball, &head);
  Similarity pose;  // mm -> centimetres, turned
  pose.scale = 0.1;
  pose.rotation = RotationXYZ(0.1, 0.12, -0.05);
  pose.translation << 2, 14, -3;
  head.positions = pose.Apply(head.positions);
  ASSERT_OK_AND_ASSIGN(std::string bare_id, engine->RegisterTarget(bare));
  ASSERT_OK_AND_ASSIGN(std::string head_id, engine->RegisterTarget(head));
  ASSERT_OK_AND_ASSIGN(std::string report, engine->TargetReport(head_id));
  EXPECT_THAT(report, HasSubstr("units cm"));
  EXPECT_THAT(report, HasSubstr("1 of 2 parts covered"));
  const Positions frame = rig.shapes[0].positions;
  ASSERT_OK_AND_ASSIGN(auto out_bare, engine->Transfer(bare_id, {frame}));
  ASSERT_OK_AND_ASSIGN(auto out_head, engine->Transfer(head_id, {frame}));
  ASSERT_EQ(out_head[0].rows(), head.num_vertices());
  // Back into millimetres and the bare face's orientation.
  const Positions face =
      10.0 * out_head[0].topRows(bare.num_vertices()) * pose.rotation;
  const double size = out_bare[0].cwiseAbs().maxCoeff();
  EXPECT_GT(size, 0.1);
  EXPECT_LT((face - out_bare[0]).cwiseAbs().maxCoeff(), 0.02 * size);
  EXPECT_EQ(
      out_head[0].bottomRows(eyeball.num_vertices()).cwiseAbs().maxCoeff(),
      0.0);
  // The same head declared in centimetres is another registration.
  TargetOptions cm;
  cm.unit_mm = kCentimetre;
  ASSERT_OK_AND_ASSIGN(std::string cm_id, engine->RegisterTarget(head, cm));
  EXPECT_NE(cm_id, head_id);
  EXPECT_EQ(cm_id.size(), 16u);
}

TEST_F(EngineTest, LruEvictsOldTargetsAndConcurrentTransfersAgree) {
  EngineOptions eo;
  eo.target_cache_bytes = 12000;  // room for about one 64-vertex target
  ASSERT_OK_AND_ASSIGN(auto small, Engine::Load(path_, eo));
  ASSERT_OK_AND_ASSIGN(std::string a, small->RegisterTarget(GridPatch(8, 11)));
  ASSERT_OK_AND_ASSIGN(std::string b, small->RegisterTarget(GridPatch(8, 12)));
  ASSERT_OK_AND_ASSIGN(std::string c, small->RegisterTarget(GridPatch(8, 13)));
  EXPECT_FALSE(small->HasTarget(a));
  EXPECT_TRUE(small->HasTarget(c));
  EXPECT_THAT(small->TargetNeutral(a), StatusIs(absl::StatusCode::kNotFound));

  ASSERT_OK_AND_ASSIGN(std::string id,
                       engine_->RegisterTarget(GridPatch(8, 16)));
  const std::vector<Positions> frames = {rig_.shapes[0].positions,
                                         rig_.shapes[1].positions};
  ASSERT_OK_AND_ASSIGN(auto reference, engine_->Transfer(id, frames));
  std::vector<std::thread> threads;
  std::vector<double> worst(4, 1e9);
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      auto out = engine_->Transfer(id, frames);
      if (out.ok()) worst[t] = ((*out)[1] - reference[1]).cwiseAbs().maxCoeff();
    });
  for (auto& th : threads) th.join();
  for (double w : worst) EXPECT_LT(w, 1e-6);
}

}  // namespace
}  // namespace nfdt::nn
