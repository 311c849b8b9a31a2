// The training loop on a tiny dataset written with datagen's DatasetWriter.
#include "training/trainer/trainer.h"

#include <cmath>
#include <cstdio>
#include <functional>
#include <random>

#include "core/base/files.h"
#include "core/datagen/dataset.h"
#include "core/nn/engine.h"
#include "core/nn/model_file.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/testing/status_matchers.h"
#include "tests/testing/test_meshes.h"

namespace nfdt::trainer {
namespace {

using ::nfdt::testing::GridPatch;
using ::nfdt::testing::StatusIs;
using ::testing::HasSubstr;
using ::testing::Not;

Positions Field(const Positions& p, double a) {
  Positions d(p.rows(), 3);
  for (int i = 0; i < p.rows(); ++i)
    d.row(i) << 0.1 * a * p(i, 1), 0, a * std::sin(p(i, 0) / 25.0);
  return d;
}

// Writes a dataset over `tmpl` into the temp folder "trainer_<name>":
// subjects subject_0.. (`heldout` in the held-out split, the rest training),
// fill(s, &shard) giving each one's neutral and samples.
std::string WriteDataset(const std::string& name, const Mesh& tmpl,
                         int subjects, int heldout,
                         const std::function<void(int, ShardData*)>& fill) {
  const std::string folder =
      std::string(::testing::TempDir()) + "/trainer_" + name;
  DatasetWriter writer;
  EXPECT_OK(writer.Open(folder, tmpl));
  for (int s = 0; s < subjects; ++s) {
    ShardData shard;
    shard.subject = "subject_" + std::to_string(s);
    shard.split = s == heldout ? "heldout" : "train";
    fill(s, &shard);
    EXPECT_OK(writer.WriteShard(shard));
  }
  EXPECT_OK(writer.Finish());
  return folder;
}

// Static sample "expressions/e<e>".
ShardSample Expression(int e, Positions template_expression,
                       Positions subject_expression) {
  return {"expressions/e" + std::to_string(e), std::move(template_expression),
          std::move(subject_expression)};
}

// 4 subjects (3 train, the third held out: inside the training range) of 6
// samples on a 6 x 6 grid; the subject expression scales with the subject's
// bump, so delta transfer is wrong by a learnable amount. `field(p, a)` is
// the displacement of positions p at amplitude a.
std::string MakeDataset(
    const std::string& name,
    const std::function<Positions(const Positions&, double)>& field = Field) {
  const Mesh tmpl = GridPatch(6, 10);
  return WriteDataset(name, tmpl, 4, 2, [&](int s, ShardData* shard) {
    const double bump = 6 + 5 * s;
    shard->subject_neutral = GridPatch(6, bump);
    const Positions& s0 = shard->subject_neutral.positions;
    for (int e = 0; e < 6; ++e) {
      const double a = -5 + 2 * e;
      shard->samples.push_back(
          Expression(e, tmpl.positions + field(tmpl.positions, a),
                     s0 + field(s0, a) * (bump / 10)));
    }
  });
}

TrainerOptions Tiny(const std::string& dataset, const std::string& out) {
  TrainerOptions o;
  o.dataset_dir = dataset;
  o.output_path = std::string(::testing::TempDir()) + "/" + out;
  o.model.width = 16;
  o.model.blocks = 1;
  o.model.heads = 2;
  o.model.mlp_ratio = 2;
  o.model.delta_skip = true;
  o.epochs = 6;
  o.batch_size = 6;
  o.vertex_subset = 20;
  o.learning_rate = 3e-3;
  o.warmup_steps = 2;
  o.threads = 1;
  o.seed = 5;
  return o;
}

// Tiny, but wide and fast enough to learn what the datasets here hold.
TrainerOptions Learning(const std::string& dataset, const std::string& out) {
  TrainerOptions o = Tiny(dataset, out);
  o.learning_rate = 1e-2;
  o.vertex_subset = 0;
  o.model.width = 32;
  o.model.heads = 4;
  return o;
}

TEST(TrainerTest, FitsWritesModelLogAndPlotAndImprovesHeldOut) {
  const std::string data = MakeDataset("basic");
  TrainerOptions o = Learning(data, "basic.nfdt");
  o.epochs = 40;
  o.batch_size = 3;
  int progress_calls = 0;
  o.progress = [&](const Progress& p) { ++progress_calls; };
  ASSERT_OK_AND_ASSIGN(TrainerSummary s, Train(o));
  EXPECT_EQ(s.epochs_run, 40);
  EXPECT_EQ(s.train_samples, 18);
  EXPECT_EQ(s.heldout_samples, 6);
  EXPECT_EQ(s.train_subjects, 3);
  EXPECT_EQ(s.template_vertices, 36);
  ASSERT_EQ(s.history.size(), 41u);  // epoch 0 (untrained) + 40
  EXPECT_GT(s.initial_validation_error_mm, 0.5);
  EXPECT_LT(s.history.back().train_rms_mm, 0.5 * s.history[1].train_rms_mm);
  EXPECT_LT(s.final_validation_error_mm, s.initial_validation_error_mm);
  EXPECT_GT(progress_calls, 0);
  EXPECT_TRUE(FileExists(o.output_path + ".csv"));
  EXPECT_TRUE(FileExists(o.output_path + ".png"));
  EXPECT_TRUE(FileExists(o.output_path + ".ckpt"));
  ASSERT_OK_AND_ASSIGN(std::string csv,
                       ReadFileToString(o.output_path + ".csv"));
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 42);

  ASSERT_OK_AND_ASSIGN(nn::ModelFile m, nn::ReadModelFile(o.output_path));
  EXPECT_EQ(m.provenance.epochs, 40);
  EXPECT_NEAR(m.provenance.validation_error_mm, s.final_validation_error_mm,
              1e-9);
  EXPECT_FALSE(m.provenance.dataset_hash.empty());
  EXPECT_TRUE(m.extra.empty());  // optimizer state only in the checkpoint
  ASSERT_OK_AND_ASSIGN(auto engine, Engine::Load(o.output_path, {}));
  EXPECT_EQ(engine->info().template_vertices, 36);
}

// Runs `o` for its first `epochs` epochs (a job killed there) and leaves it
// set to resume from its checkpoint.
absl::StatusOr<TrainerSummary> Interrupt(TrainerOptions* o, int epochs) {
  o->stop_after_epochs = epochs;
  absl::StatusOr<TrainerSummary> s = Train(*o);
  o->stop_after_epochs = 0;
  o->resume = true;
  return s;
}

// The weights id of the model file `o` wrote ("" when it cannot be read).
std::string WrittenWeightsId(const TrainerOptions& o) {
  absl::StatusOr<nn::ModelFile> m = nn::ReadModelFile(o.output_path);
  EXPECT_TRUE(m.ok()) << m.status();
  return m.ok() ? nn::WeightsId(m->weights) : "";
}

TEST(TrainerTest, DeterministicForASeedAndResumeMatchesUninterrupted) {
  const std::string data = MakeDataset("determinism");
  TrainerOptions a = Tiny(data, "det_a.nfdt");
  TrainerOptions b = Tiny(data, "det_b.nfdt");
  TrainerOptions c = Tiny(data, "det_c.nfdt");
  ASSERT_OK(Train(a).status());
  ASSERT_OK(Train(b).status());
  ASSERT_OK_AND_ASSIGN(TrainerSummary half, Interrupt(&c, 3));
  EXPECT_EQ(half.epochs_run, 3);
  ASSERT_OK_AND_ASSIGN(TrainerSummary rest, Train(c));
  EXPECT_EQ(rest.epochs_run, 3);
  EXPECT_EQ(rest.epochs_total, 6);
  EXPECT_EQ(WrittenWeightsId(a), WrittenWeightsId(b));
  EXPECT_EQ(WrittenWeightsId(a), WrittenWeightsId(c));
  // Resuming with another schedule would not be the uninterrupted run: the
  // checkpoint refuses it and names what differs.
  TrainerOptions e = Tiny(data, "det_e.nfdt");
  ASSERT_OK(Interrupt(&e, 2).status());
  e.learning_rate *= 2;
  e.epochs += 1;
  auto changed = Train(e);
  EXPECT_THAT(changed, StatusIs(absl::StatusCode::kFailedPrecondition));
  EXPECT_THAT(changed.status().message(), HasSubstr("learning_rate"));
  EXPECT_THAT(changed.status().message(), HasSubstr("epochs 6 -> 7"));
  EXPECT_THAT(changed.status().message(), Not(HasSubstr("seed")));
  e.threads = 1;  // device and threads may change
  e.learning_rate /= 2;
  e.epochs -= 1;
  ASSERT_OK_AND_ASSIGN(TrainerSummary resumed, Train(e));
  EXPECT_EQ(resumed.epochs_total, 6);

  TrainerOptions d = Tiny(data, "det_d.nfdt");
  d.seed = 6;
  ASSERT_OK(Train(d).status());
  EXPECT_NE(WrittenWeightsId(a), WrittenWeightsId(d));
}

// With a moving average of the weights the model file holds the average (not
// the last weights), the checkpoint carries it, and a resumed run writes the
// uninterrupted run's model.
TEST(TrainerTest, WeightAverageIsTheModelAndResumes) {
  const std::string data = MakeDataset("average");
  TrainerOptions last = Tiny(data, "avg_last.nfdt");
  TrainerOptions a = Tiny(data, "avg_a.nfdt");
  a.weight_average_decay = 0.9;
  TrainerOptions c = Tiny(data, "avg_c.nfdt");
  c.weight_average_decay = 0.9;
  ASSERT_OK(Train(last).status());
  ASSERT_OK(Train(a).status());
  ASSERT_OK(Interrupt(&c, 3).status());
  ASSERT_OK(Train(c).status());
  EXPECT_NE(WrittenWeightsId(last), WrittenWeightsId(a));
  EXPECT_EQ(WrittenWeightsId(a), WrittenWeightsId(c));
  // A checkpoint without an average cannot resume a run that keeps one.
  TrainerOptions e = Tiny(data, "avg_e.nfdt");
  ASSERT_OK(Interrupt(&e, 2).status());
  e.weight_average_decay = 0.9;
  auto changed = Train(e);
  EXPECT_THAT(changed, StatusIs(absl::StatusCode::kFailedPrecondition,
                                HasSubstr("weight_average_decay")));
}

// A database whose people performed one prompt list, where datagen's T*
// keeps each person's own gain (the part of their motion the template's
// blendshapes can imitate): 6 train subjects and a held-out one, prompts
// e0..e5. The held-out person (gain 1.75, inside the training range) has as
// truth their neutral plus the field at their own gain, which follows from
// their bump.
constexpr int kPromptSubjects = 7, kHeldOut = 5;
double PromptGain(int s) { return 0.5 + 0.25 * s; }
double PromptBump(int s) { return 6 + 3 * s; }
Positions PromptField(const Positions& p, int e) {
  return Field(p, -5 + 2 * e);
}
std::string MakePromptDataset(const std::string& name) {
  const Mesh tmpl = GridPatch(6, 10);
  return WriteDataset(
      name, tmpl, kPromptSubjects, kHeldOut, [&](int s, ShardData* shard) {
        shard->subject_neutral = GridPatch(6, PromptBump(s));
        const Positions& s0 = shard->subject_neutral.positions;
        for (int e = 0; e < 6; ++e)
          shard->samples.push_back(Expression(
              e,
              tmpl.positions + PromptField(tmpl.positions, e) * PromptGain(s),
              s0 + PromptField(s0, e) * PromptGain(s)));
      });
}

// Mean gain of the training people: their consensus's.
double MeanTrainingGain() {
  double mean_gain = 0;
  for (int s = 0; s < kPromptSubjects; ++s)
    if (s != kHeldOut) mean_gain += PromptGain(s) / (kPromptSubjects - 1);
  return mean_gain;
}

// Mean error of a model on the held-out person when the template performs
// each prompt at `template_gain` (the training people's consensus: 1.17,
// against the held-out person's 1.75).
double HeldOutError(const std::string& model, double template_gain) {
  auto engine = Engine::Load(model, {});
  EXPECT_OK(engine.status());
  const Mesh tmpl = GridPatch(6, 10);
  const Mesh neutral = GridPatch(6, PromptBump(kHeldOut));
  auto id = (*engine)->RegisterTarget(neutral);
  EXPECT_OK(id.status());
  std::vector<Positions> frames;
  for (int e = 0; e < 6; ++e)
    frames.push_back(tmpl.positions +
                     PromptField(tmpl.positions, e) * template_gain);
  auto out = (*engine)->Transfer(*id, frames);
  EXPECT_OK(out.status());
  double sum = 0;
  for (int e = 0; e < 6; ++e)
    sum +=
        ((*out)[e] - PromptField(neutral.positions, e) * PromptGain(kHeldOut))
            .rowwise()
            .norm()
            .mean();
  return sum / 6;
}

// 60 epochs on the prompt dataset; with `consensus` every sample takes its
// prompt's consensus as the template side (all of them: here own T* equals
// the person's motion exactly, so mixed in it pins the output to the input's
// gain; the recipe mixes on a world where T* is only close).
TrainerOptions PromptLearning(const std::string& data, const std::string& out,
                              bool consensus) {
  TrainerOptions o = Learning(data, out);
  o.epochs = 60;
  if (consensus) {
    o.consensus_fraction = 1.0;
    o.consensus_min_subjects = 6;
  }
  return o;
}

TEST(TrainerTest, ConsensusTemplateSideTeachesAPersonsOwnGainFromTheNeutral) {
  const std::string data = MakePromptDataset("prompts");
  const TrainerOptions own = PromptLearning(data, "own.nfdt", false);
  const TrainerOptions consensus = PromptLearning(data, "cons.nfdt", true);
  ASSERT_OK_AND_ASSIGN(TrainerSummary so, Train(own));
  ASSERT_OK_AND_ASSIGN(TrainerSummary sc, Train(consensus));
  EXPECT_EQ(so.consensus_prompts, 0);
  EXPECT_EQ(sc.consensus_prompts, 6);
  // Consensus validation and, beside it, the same samples with own T*.
  EXPECT_EQ(so.history.back().validation_own_mm, -1);
  EXPECT_GE(sc.history.back().validation_own_mm, 0);
  EXPECT_NE(sc.history.back().validation_own_mm,
            sc.history.back().validation_error_mm);
  ASSERT_OK_AND_ASSIGN(std::string csv,
                       ReadFileToString(consensus.output_path + ".csv"));
  EXPECT_EQ(csv.rfind("epoch,steps,train_rms_mm,validation_error_mm,"
                      "learning_rate,seconds,validation_own_mm\n",
                      0),
            0u);
  EXPECT_NE(sc.BriefReport().find("6 prompts with a consensus"),
            std::string::npos);
  // Trained on its own T* only, a model passes the template side's gain
  // through; the consensus-trained one learned the person's from S0.
  const double e_own = HeldOutError(own.output_path, MeanTrainingGain());
  const double e_consensus =
      HeldOutError(consensus.output_path, MeanTrainingGain());
  std::printf(
      "held-out error, template side the consensus: own T* %.3f mm, "
      "with consensus %.3f mm\n",
      e_own, e_consensus);
  EXPECT_LT(e_consensus, 0.7 * e_own);

  TrainerOptions too_few = consensus;
  too_few.consensus_min_subjects = 7;  // only 6 training people
  EXPECT_THAT(Train(too_few), StatusIs(absl::StatusCode::kFailedPrecondition));
  TrainerOptions bad = consensus;
  bad.consensus_fraction = 1.5;
  EXPECT_THAT(Train(bad), StatusIs(absl::StatusCode::kInvalidArgument));
  bad.consensus_fraction = 1.0;
  bad.consensus_min_subjects = 1;
  EXPECT_THAT(Train(bad), StatusIs(absl::StatusCode::kInvalidArgument));
}

// The template's rig for the prompt dataset: shapes "neg" and "pos", the
// field at -5 and +5 (gain 1), and the sheet of prompts e0..e5 posing it at
// the prompts' -5 + 2e: the template performs every prompt at gain 1.
Rig PromptRig() {
  Rig rig;
  rig.neutral = GridPatch(6, 10);
  const Positions& t0 = rig.neutral.positions;
  rig.shapes = {{"neg", t0 + Field(t0, -5)}, {"pos", t0 + Field(t0, 5)}};
  return rig;
}
PromptSheet PromptRigSheet() {
  PromptSheet sheet;
  for (int e = 0; e < 6; ++e) {
    const double a = -5 + 2 * e;
    sheet.push_back(
        {"e" + std::to_string(e), {{a < 0 ? "neg" : "pos", std::abs(a) / 5}}});
  }
  return sheet;
}

TEST(TrainerTest, PromptSheetPutsTheTemplatesOwnPerformanceOnTheTemplateSide) {
  const std::string data = MakePromptDataset("sheet");
  TrainerOptions consensus = PromptLearning(data, "sheet_cons.nfdt", true);
  consensus.template_rig = PromptRig();
  TrainerOptions sheet = PromptLearning(data, "sheet.nfdt", true);
  sheet.template_rig = PromptRig();
  sheet.prompt_sheet = PromptRigSheet();
  ASSERT_OK_AND_ASSIGN(TrainerSummary sc, Train(consensus));
  ASSERT_OK_AND_ASSIGN(TrainerSummary ss, Train(sheet));
  EXPECT_EQ(sc.sheet_prompts, 0);
  EXPECT_EQ(ss.consensus_prompts, 6);
  EXPECT_EQ(ss.sheet_prompts, 6);
  EXPECT_NE(ss.BriefReport().find("(6 from the prompt sheet)"),
            std::string::npos);
  // Untrained (delta skip), validation is delta transfer from the template
  // side: the rig posed by the sheet, gain 1 on the held-out person's 1.75.
  const Positions s0 = GridPatch(6, PromptBump(kHeldOut)).positions;
  const Positions t0 = GridPatch(6, 10).positions;
  double delta = 0;
  for (int e = 0; e < 6; ++e)
    delta += (PromptField(t0, e) - PromptField(s0, e) * PromptGain(kHeldOut))
                 .rowwise()
                 .norm()
                 .mean() /
             6;
  EXPECT_NEAR(ss.history.front().validation_error_mm, delta, 1e-3);
  EXPECT_GT(std::abs(sc.history.front().validation_error_mm - delta), 0.05);
  // Trained on the population's way of doing the prompts, a model maps that
  // to a person; trained on the template's own, it maps the template's, which
  // is what it is given at inference.
  const double e_consensus = HeldOutError(consensus.output_path, 1.0);
  const double e_sheet = HeldOutError(sheet.output_path, 1.0);
  std::printf(
      "held-out error, the template performing at gain 1: trained on the "
      "consensus %.3f mm, on the prompt sheet %.3f mm\n",
      e_consensus, e_sheet);
  EXPECT_LT(e_sheet, 0.7 * e_consensus);

  TrainerOptions no_shape = sheet;
  no_shape.prompt_sheet[2].weights[0].first = "smile";
  EXPECT_THAT(Train(no_shape), StatusIs(absl::StatusCode::kInvalidArgument,
                                        HasSubstr("no shape 'smile'")));
  TrainerOptions other_names = sheet;
  for (Prompt& p : other_names.prompt_sheet) p.name = "x" + p.name;
  EXPECT_THAT(Train(other_names),
              StatusIs(absl::StatusCode::kFailedPrecondition,
                       HasSubstr("none of the prompt sheet's 6 prompts")));
  TrainerOptions no_consensus = sheet;
  no_consensus.consensus_fraction = 0;
  EXPECT_THAT(Train(no_consensus),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("prompt sheet needs consensus_fraction")));
}

// A motion of the left half of the grid (x < 0), or with `right` its mirror
// image, scaled by a person's gain.
Positions SideField(const Positions& p, int e, bool right) {
  Positions d(p.rows(), 3);
  for (int i = 0; i < p.rows(); ++i) {
    const double x = right ? -p(i, 0) : p(i, 0), y = p(i, 1);
    const double w = 1 / (1 + std::exp(x / 6)), a = 1 + 0.5 * e;
    d.row(i) << (right ? -1 : 1) * 0.2 * a * w * y / 10, 0.1 * a * w * x / 10,
        a * w * std::cos(y / 20);
  }
  return d;
}

TEST(TrainerTest, MirrorAugmentationTeachesTheOtherSide) {
  // The training people only ever move their left side; the held-out person
  // (gain 1.25) is asked for the mirrored motions. Trained with mirrored
  // samples, the model has seen right-side motion at a person's gain; without,
  // it has not.
  const Mesh tmpl = GridPatch(7, 10);
  const std::string folder =
      WriteDataset("mirror", tmpl, 6, 3, [&](int s, ShardData* shard) {
        shard->subject_neutral = GridPatch(7, PromptBump(s));
        const Positions& s0 = shard->subject_neutral.positions;
        for (int e = 0; e < 4; ++e)
          shard->samples.push_back(Expression(
              e, tmpl.positions + SideField(tmpl.positions, e, false),
              s0 + SideField(s0, e, false) * PromptGain(s)));
      });
  TrainerOptions plain = Learning(folder, "plain_mirror.nfdt");
  plain.epochs = 60;
  plain.batch_size = 5;
  TrainerOptions mirrored = plain;
  mirrored.output_path = std::string(::testing::TempDir()) + "/mirrored.nfdt";
  mirrored.mirror_fraction = 0.5;
  ASSERT_OK(Train(plain).status());
  ASSERT_OK(Train(mirrored).status());
  auto right_side_error = [&](const std::string& model) {
    auto engine = Engine::Load(model, {});
    EXPECT_OK(engine.status());
    const Mesh neutral = GridPatch(7, PromptBump(3));
    auto id = (*engine)->RegisterTarget(neutral);
    EXPECT_OK(id.status());
    std::vector<Positions> frames;
    for (int e = 0; e < 4; ++e)
      frames.push_back(tmpl.positions + SideField(tmpl.positions, e, true));
    auto out = (*engine)->Transfer(*id, frames);
    EXPECT_OK(out.status());
    double sum = 0;
    for (int e = 0; e < 4; ++e)
      sum += ((*out)[e] - SideField(neutral.positions, e, true) * PromptGain(3))
                 .rowwise()
                 .norm()
                 .mean();
    return sum / 4;
  };
  const double e_plain = right_side_error(plain.output_path);
  const double e_mirrored = right_side_error(mirrored.output_path);
  std::printf(
      "held-out error on the right side: plain %.3f mm, mirrored %.3f mm\n",
      e_plain, e_mirrored);
  EXPECT_LT(e_mirrored, 0.7 * e_plain);

  // An asymmetric template is refused with the figures.
  Mesh skew = tmpl;
  for (int v = 0; v < skew.num_vertices(); ++v)
    if (skew.positions(v, 0) > 0) skew.positions(v, 2) += 20;
  const std::string lopsided =
      WriteDataset("mirror_lopsided", skew, 2, 1, [&](int, ShardData* shard) {
        shard->subject_neutral = skew;
        shard->samples.push_back(
            Expression(0, skew.positions,
                       skew.positions + SideField(skew.positions, 0, false)));
      });
  TrainerOptions refused = Tiny(lopsided, "lopsided.nfdt");
  refused.mirror_fraction = 0.5;
  auto r = Train(refused);
  EXPECT_THAT(r, StatusIs(absl::StatusCode::kFailedPrecondition));
  EXPECT_THAT(r.status().message(), HasSubstr("symmetric template"));
  refused.mirror_fraction = 2;
  EXPECT_THAT(Train(refused), StatusIs(absl::StatusCode::kInvalidArgument));
}

// Every vertex has its own gain, the same for every subject and unrelated to
// its neighbours' (a lip line, an eyelid: detail at the scale of one vertex).
// A network that sees only positions draws smooth fields; the vertex table
// holds one code per template vertex, so with it the held-out subject's
// error must fall well below what the same network reaches without.
// A template that moves at 4 of its 36 vertices (as a whole head moves at
// its face): subsets of 6 vertices drawn 90% where the sample's template
// side moves (vertex_subset_moving 0.9) put the training on what there is
// to learn, and the held-out error ends lower than with uniform subsets of
// the same size and budget. With the correction gate, as the recipe has it:
// without, a network that trains on few still vertices adds noise on them
// (this toy: 0.20 mm uniform, 0.21 half moving, 1.07 all moving; gated 0.17,
// 0.17, 0.09). Out-of-range fractions are refused.
TEST(TrainerTest, SubsetsDrawnWhereTheTemplateMovesLearnFaster) {
  const std::vector<int> moving = {14, 15, 20, 21};
  auto masked = [&](const Positions& p, double a) {
    const Positions full = Field(p, a);
    Positions d = Positions::Zero(p.rows(), 3);
    for (int v : moving) d.row(v) = full.row(v);
    return d;
  };
  const std::string data = MakeDataset("moving_subset", masked);
  auto train = [&](double fraction) {
    TrainerOptions o = Learning(
        data, fraction > 0 ? "moving_subset.nfdt" : "uniform_subset.nfdt");
    o.epochs = 30;
    o.batch_size = 3;
    o.vertex_subset = 6;
    o.vertex_subset_moving = fraction;
    o.model.correction_gate_mm = 0.3;
    absl::StatusOr<TrainerSummary> s = Train(o);
    EXPECT_OK(s.status());
    return s.ok() ? s->final_validation_error_mm : -1.0;
  };
  const double uniform = train(0);
  const double weighted = train(0.9);
  std::printf("held-out error: uniform subsets %.4f mm, 90%% moving %.4f mm\n",
              uniform, weighted);
  EXPECT_GT(weighted, 0);
  EXPECT_LT(weighted, 0.8 * uniform);
  TrainerOptions bad = Learning(data, "bad_subset.nfdt");
  bad.vertex_subset = 6;
  bad.vertex_subset_moving = 1.5;
  EXPECT_THAT(Train(bad), StatusIs(absl::StatusCode::kInvalidArgument,
                                   HasSubstr("vertex_subset_moving")));
  bad.vertex_subset = 0;
  bad.vertex_subset_moving = 0.5;
  EXPECT_THAT(Train(bad), StatusIs(absl::StatusCode::kInvalidArgument,
                                   HasSubstr("needs a vertex_subset")));
}

TEST(TrainerTest, VertexCodesLearnDetailOfOneVertex) {
  const Mesh tmpl = GridPatch(6, 10);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::VectorXd gain(tmpl.num_vertices());
  for (int v = 0; v < gain.size(); ++v) gain(v) = 1 + 0.6 * u(rng);
  const std::string data =
      WriteDataset("vertex_codes", tmpl, 4, 2, [&](int s, ShardData* shard) {
        shard->subject_neutral = GridPatch(6, 6 + 5 * s);
        const Positions& s0 = shard->subject_neutral.positions;
        for (int e = 0; e < 6; ++e) {
          const double a = -5 + 2 * e;
          const Positions d = Field(tmpl.positions, a);
          shard->samples.push_back(
              Expression(e, tmpl.positions + d,
                         s0 + Positions(gain.asDiagonal() * Field(s0, a))));
        }
      });
  auto train = [&](bool codes) {
    TrainerOptions o = Learning(data, codes ? "codes.nfdt" : "no_codes.nfdt");
    o.epochs = 40;
    o.batch_size = 3;
    o.vertex_codes = codes;
    auto s = Train(o);
    EXPECT_TRUE(s.ok()) << s.status();
    return std::make_pair(*s, o.output_path);
  };
  auto [without, plain_path] = train(false);
  auto [with, coded_path] = train(true);
  std::printf(
      "held-out error: %.3f mm untrained, %.3f mm without vertex "
      "codes, %.3f mm with\n",
      without.initial_validation_error_mm, without.final_validation_error_mm,
      with.final_validation_error_mm);
  EXPECT_LT(with.final_validation_error_mm,
            0.7 * without.final_validation_error_mm);
  ASSERT_OK_AND_ASSIGN(nn::ModelFile m, nn::ReadModelFile(coded_path));
  EXPECT_EQ(m.config.vertex_codes, 36);
  ASSERT_OK_AND_ASSIGN(auto engine, Engine::Load(coded_path, {}));
  // A config naming another template's vertex count is refused up front.
  TrainerOptions wrong = Learning(data, "wrong_codes.nfdt");
  wrong.model.vertex_codes = 35;
  EXPECT_THAT(Train(wrong),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("vertex_codes 35 is not the template's "
                                 "vertex count 36")));
}

TEST(TrainerTest, IdentityPriorLearnsAPersonsGainInClosedForm) {
  // The prompt dataset: each person's gain follows from their bump, which is
  // the one way their neutrals differ. On the consensus template side an
  // identity prior of rank 1 holds that before any gradient step; without
  // it the untrained model is delta transfer.
  const std::string data = MakePromptDataset("prior");
  TrainerOptions plain = PromptLearning(data, "noprior.nfdt", true);
  plain.epochs = 0;
  TrainerOptions prior = plain;
  prior.output_path = std::string(::testing::TempDir()) + "/prior.nfdt";
  prior.model.identity_prior = 1;
  ASSERT_OK(Train(plain).status());
  ASSERT_OK_AND_ASSIGN(TrainerSummary s, Train(prior));
  std::printf("%s\n", s.BriefReport().c_str());
  EXPECT_EQ(s.prior.rank, 1);
  EXPECT_GT(s.prior.explained_variance, 0.999);
  EXPECT_LT(s.prior.prior_error_mm, 0.05 * s.prior.delta_error_mm);
  EXPECT_LT(s.initial_validation_error_mm,
            0.1 * HeldOutError(plain.output_path, MeanTrainingGain()));
  EXPECT_NE(s.BriefReport().find("identity prior of rank 1"),
            std::string::npos);
  const double e_plain = HeldOutError(plain.output_path, MeanTrainingGain());
  const double e_prior = HeldOutError(prior.output_path, MeanTrainingGain());
  std::printf(
      "held-out error, untrained: delta transfer %.3f mm, identity "
      "prior %.4f mm\n",
      e_plain, e_prior);
  EXPECT_LT(e_prior, 0.05 * e_plain);
  ASSERT_OK_AND_ASSIGN(nn::ModelFile m, nn::ReadModelFile(prior.output_path));
  EXPECT_EQ(m.config.identity_prior, 1);
  EXPECT_EQ(m.prior.rank(), 1);

  // Training on top of it, then resuming: the refitted prior is the same.
  TrainerOptions trained = prior;
  trained.epochs = 4;
  ASSERT_OK(Interrupt(&trained, 2).status());
  ASSERT_OK(Train(trained).status());
  const std::string resumed = WrittenWeightsId(trained);
  TrainerOptions straight = trained;
  straight.resume = false;
  straight.output_path += ".straight";
  straight.checkpoint_path = straight.output_path + ".ckpt";
  ASSERT_OK(Train(straight).status());
  EXPECT_EQ(WrittenWeightsId(straight), resumed);
  ASSERT_OK_AND_ASSIGN(nn::ModelFile a, nn::ReadModelFile(trained.output_path));
  ASSERT_OK_AND_ASSIGN(nn::ModelFile b,
                       nn::ReadModelFile(straight.output_path));
  EXPECT_EQ(a.prior.maps, b.prior.maps);

  TrainerOptions bad = prior;
  bad.model.identity_prior = 6;  // 6 training people
  EXPECT_THAT(Train(bad),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("rank 6 needs more than 6 training people")));
  bad.model.identity_prior = 1;
  bad.identity_prior_ridge_mm2 = 0;
  EXPECT_THAT(Train(bad), StatusIs(absl::StatusCode::kInvalidArgument,
                                   HasSubstr("identity_prior_ridge_mm2")));
}

TEST(TrainerTest, ZeroEpochsWritesUntrainedModelAndErrorsAreClear) {
  const std::string data = MakeDataset("zero");
  TrainerOptions o = Tiny(data, "zero.nfdt");
  o.epochs = 0;
  ASSERT_OK_AND_ASSIGN(TrainerSummary s, Train(o));
  EXPECT_EQ(s.epochs_run, 0);
  ASSERT_OK_AND_ASSIGN(nn::ModelFile m, nn::ReadModelFile(o.output_path));
  EXPECT_EQ(m.provenance.epochs, 0);

  TrainerOptions missing = Tiny(data + "_absent", "x.nfdt");
  EXPECT_FALSE(Train(missing).ok());
  TrainerOptions other = Tiny(data, "y.nfdt");
  other.template_rig.neutral = GridPatch(7, 10);
  EXPECT_THAT(Train(other), StatusIs(absl::StatusCode::kFailedPrecondition));
  TrainerOptions bad = Tiny(data, "z.nfdt");
  bad.batch_size = 0;
  EXPECT_THAT(Train(bad), StatusIs(absl::StatusCode::kInvalidArgument));
}

}  // namespace
}  // namespace nfdt::trainer
