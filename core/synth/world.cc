#include "core/synth/world.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "core/synth/body.h"
#include "core/synth/production_head.h"
#include "core/synth/random.h"

namespace nfdt::synth {
namespace {

// What the world builds from its own tessellations cannot fail but for a
// bug; one that does stops the process with the reason rather than return
// a wrong world.
template <typename T>
T Required(absl::StatusOr<T> value, const char* what) {
  if (!value.ok()) {
    std::fprintf(stderr, "internal error: %s: %s\n", what,
                 std::string(value.status().message()).c_str());
    std::abort();
  }
  return *std::move(value);
}

constexpr double kPi = 3.14159265358979323846;

std::string Numbered(const char* prefix, int i, int width) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%s%0*d", prefix, width, i);
  return buf;
}

// The mirror unit of a _L / _R name of `set`, or -1.
int Mirror(int unit, UnitSet set) {
  const std::string& n = ActionUnitNames(set)[unit];
  if (n.size() < 2) return -1;
  const std::string tail = n.substr(n.size() - 2);
  const std::string stem = n.substr(0, n.size() - 2);
  const std::string other = tail == "_L" ? "_R" : "_L";
  if (tail != "_L" && tail != "_R") return -1;
  // The eyes look one way together: one eye's look out with the other's in.
  if (stem == "eyeLookIn") return FindActionUnit("eyeLookOut" + other, set);
  if (stem == "eyeLookOut") return FindActionUnit("eyeLookIn" + other, set);
  return FindActionUnit(stem + other, set);
}

// mouthClose takes back the jaw's opening: no more of it than of jawOpen.
void CloseOnlyOverTheJaw(UnitSet set, Activations* a) {
  const int close = FindActionUnit("mouthClose", set);
  if (close < 0 || (*a)(close) == 0) return;
  const int jaw = FindActionUnit("jawOpen", set);
  (*a)(jaw) = std::max((*a)(jaw), (*a)(close));
}

RigidMotion MakeMotion(double rx, double ry, double rz,
                       const Eigen::Vector3d& t) {
  RigidMotion m;
  m.rotation = (Eigen::AngleAxisd(rz, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(ry, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(rx, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  m.translation = t;
  m.pivot = Eigen::Vector3d(0, -70, 0);  // about the neck
  return m;
}

}  // namespace

Positions RigidMotion::Apply(const Positions& p) const {
  Positions out(p.rows(), 3);
  for (int i = 0; i < p.rows(); ++i) {
    const Eigen::Vector3d x = p.row(i).transpose();
    out.row(i) = (rotation * (x - pivot) + pivot + translation).transpose();
  }
  return out;
}

absl::Status WorldOptions::Validate() const {
  if (subjects < 1 || subjects > 100000) {
    return absl::InvalidArgumentError("--subjects: must be in [1, 100000]");
  }
  const int h = heldout < 0 ? subjects / 6 : heldout;
  if (h > subjects) {
    return absl::InvalidArgumentError("--heldout: more than --subjects");
  }
  if (expressions < 0 || expressions > 10000) {
    return absl::InvalidArgumentError("--expressions: must be in [0, 10000]");
  }
  if (sequences < 0 || sequences > 100 || sequence_frames < 1 ||
      sequence_frames > 100000) {
    return absl::InvalidArgumentError(
        "--sequences / --sequence-frames: out of range");
  }
  if (unit_prompts && !shared_prompts) {
    return absl::InvalidArgumentError(
        "--unit-prompts: the units open the shared prompt list, so not with "
        "--no-shared-prompts");
  }
  if (eval_static_extra < 0) {
    return absl::InvalidArgumentError("eval_static_extra: must be >= 0");
  }
  return absl::OkStatus();
}

absl::StatusOr<uint64_t> TestWorldPeopleSeed(int k) {
  if (k < 1 || k > 1000000) {
    return absl::InvalidArgumentError(
        absl::StrCat("--test-world: must be in [1, 1000000], got ", k));
  }
  return (static_cast<uint64_t>(k) << 32) + uint64_t{1000000};
}

Activations RandomCombination(uint64_t seed, UnitSet set) {
  Rng rng(seed);
  const int n = NumActionUnits(set);
  Activations a = Activations::Zero(n);
  const int count = 1 + rng.Below(4);
  if (rng.Uniform() < 0.35)
    a(FindActionUnit("jawOpen", set)) = rng.Uniform(0.3, 1);
  for (int c = 0; c < count; ++c) {
    const int k = rng.Below(n);
    const double v = rng.Uniform(0.3, 1);
    a(k) = std::max(a(k), v);
    const int m = Mirror(k, set);
    if (m >= 0 && rng.Uniform() < 0.6) {
      a(m) = std::max(a(m), std::min(1.0, v * rng.Uniform(0.8, 1.1)));
    }
  }
  CloseOnlyOverTheJaw(set, &a);
  return a;
}

Activations PerformPrompt(const Activations& prompt, uint64_t seed) {
  Rng rng(seed);
  Activations a = prompt;
  for (int k = 0; k < a.size(); ++k) {
    if (a(k) > 0) a(k) = std::clamp(a(k) * (1 + 0.15 * rng.Normal()), 0.0, 1.0);
  }
  return a;
}

std::vector<Activations> RandomPerformance(uint64_t seed, int frames,
                                           UnitSet set) {
  Rng rng(seed);
  const int n = NumActionUnits(set);
  std::vector<Activations> out(frames, Activations::Zero(n));
  const int units = 4 + rng.Below(4);
  std::vector<int> chosen;
  if (rng.Uniform() < 0.7) chosen.push_back(FindActionUnit("jawOpen", set));
  while (static_cast<int>(chosen.size()) < units) {
    const int k = rng.Below(n);
    if (std::find(chosen.begin(), chosen.end(), k) == chosen.end()) {
      chosen.push_back(k);
    }
  }
  for (int k : chosen) {
    const int bumps = 1 + rng.Below(3);
    const int m = Mirror(k, set);
    const bool paired = m >= 0 && rng.Uniform() < 0.5;
    for (int b = 0; b < bumps; ++b) {
      const double centre = rng.Uniform(0, frames - 1);
      const double width = rng.Uniform(0.15, 0.5) * frames;
      const double amp = rng.Uniform(0.6, 1.0);
      for (int f = 0; f < frames; ++f) {
        const double x = (f - centre) / width;
        if (std::abs(x) >= 1) continue;
        const double v = amp * 0.5 * (1 + std::cos(kPi * x));
        out[f](k) = std::min(1.0, out[f](k) + v);
        if (paired) out[f](m) = std::min(1.0, out[f](m) + 0.9 * v);
      }
    }
  }
  for (Activations& a : out) CloseOnlyOverTheJaw(set, &a);
  return out;
}

World::World(const WorldOptions& options) : options_(options) {
  const uint64_t seed = options.seed;
  regular_ = RegularTessellation(options.resolution);
  irregular_ = IrregularTessellation(options.resolution, seed);
  template_identity_ = TemplateIdentity(seed);
  creature_identity_ = CreatureIdentity(seed);
  if (options.whole_head) {  // lips together, 0.2 mm apart
    template_identity_.lip_gap_scale = 0.1;
    creature_identity_.lip_gap_scale = 0.1;
  }
  const UnitSet units = options.units;
  template_model_ =
      std::make_unique<FaceModel>(template_identity_, regular_.samples, units);
  if (options.whole_head) {
    template_head_ = std::make_unique<ProductionHead>(
        HeadOf(regular_, template_model_->neutral()));
    const ProductionHead irregular_head = HeadOf(
        irregular_,
        FaceModel(template_identity_, irregular_.samples, units).neutral());
    template_topology_ = {regular_.name + "_head",
                          template_head_->neutral().num_vertices(),
                          template_head_->neutral().faces};
    irregular_topology_ = {irregular_.name + "_head",
                           irregular_head.neutral().num_vertices(),
                           irregular_head.neutral().faces};
  } else {
    template_topology_ = {regular_.name,
                          static_cast<int>(regular_.samples.size()),
                          regular_.faces};
    irregular_topology_ = {irregular_.name,
                           static_cast<int>(irregular_.samples.size()),
                           irregular_.faces};
  }

  const uint64_t people = options.people_seed != 0 ? options.people_seed : seed;
  const int heldout =
      options.heldout < 0 ? options.subjects / 6 : options.heldout;
  // The database's prompt list (WorldOptions::shared_prompts), from a stream
  // of its own: the subjects' draws below are the same with or without it.
  Rng prompt_rng = Rng::Stream(seed, 102);
  for (int e = 0; options.shared_prompts && e < options.expressions; ++e) {
    Activations prompt = Activations::Zero(NumActionUnits(units));
    if (options.unit_prompts && e < NumActionUnits(units)) {
      prompt(e) = 1;
    } else {
      prompt = RandomCombination(prompt_rng.Next(), units);
    }
    prompts_.push_back({Numbered("expr_", e, 2), prompt});
  }
  // Training and held-out subjects draw from separate streams, so a world
  // with more training subjects (the default model's recipe) has the same
  // held-out people as the default world: they are never trained on.
  Rng train_rng = Rng::Stream(people, 100);
  Rng heldout_rng = Rng::Stream(people, 101);
  for (int s = 0; s < options.subjects; ++s) {
    Subject subject;
    subject.name = Numbered("subject_", s, 3);
    subject.split = s >= options.subjects - heldout ? "heldout" : "train";
    Rng& rng = subject.split == "heldout" ? heldout_rng : train_rng;
    subject.identity = SampleIdentity(rng.Next());
    if (options.whole_head) {  // lips together, 0.1-0.5 mm apart
      subject.identity.lip_gap_scale =
          Rng::Stream(subject.identity.field_seed, 43).Uniform(0.05, 0.25);
    }
    Rng srng(rng.Next());
    for (int e = 0; e < options.expressions; ++e) {
      const uint64_t draw = srng.Next();
      subject.expressions.push_back(
          {Numbered("expr_", e, 2),
           options.shared_prompts ? PerformPrompt(prompts_[e].activations, draw)
                                  : RandomCombination(draw, units)});
      RigidMotion m;
      if (options.head_motion) {
        const double deg = kPi / 180;
        m = MakeMotion(
            0.8 * deg * srng.Normal(), 0.8 * deg * srng.Normal(),
            0.5 * deg * srng.Normal(),
            0.8 * Eigen::Vector3d(srng.Normal(), srng.Normal(), srng.Normal()));
      }
      subject.expression_motion.push_back(m);
    }
    for (int q = 0; q < options.sequences; ++q) {
      subject.sequences.push_back(
          {Numbered("seq_", q, 1),
           RandomPerformance(srng.Next(), options.sequence_frames, units)});
      // Slow sway: a sinusoid per rotation / translation axis.
      double ph[6], am[6];
      for (int k = 0; k < 6; ++k) {
        ph[k] = srng.Uniform(0, 2 * kPi);
        am[k] = srng.Uniform(0.3, 1.0);
      }
      std::vector<RigidMotion> motion;
      for (int f = 0; f < options.sequence_frames; ++f) {
        const double w = 2 * kPi * f / std::max(1, options.sequence_frames);
        RigidMotion m;
        if (options.head_motion) {
          const double deg = kPi / 180;
          m = MakeMotion(deg * am[0] * std::sin(w + ph[0]),
                         deg * am[1] * std::sin(0.7 * w + ph[1]),
                         0.5 * deg * am[2] * std::sin(1.3 * w + ph[2]),
                         Eigen::Vector3d(am[3] * std::sin(w + ph[3]),
                                         am[4] * std::sin(0.8 * w + ph[4]),
                                         am[5] * std::sin(1.1 * w + ph[5])));
        }
        motion.push_back(m);
      }
      subject.sequence_motion.push_back(motion);
    }
    subjects_.push_back(std::move(subject));
  }

  // The evaluation performance: every unit alone at full activation, then
  // random combinations; two sequences; the same for every target.
  Rng erng = Rng::Stream(people, 200);
  std::vector<Activations> static_set;
  for (int k = 0; k < NumActionUnits(units); ++k) {
    Activations a = Activations::Zero(NumActionUnits(units));
    a(k) = 1;
    static_set.push_back(a);
  }
  for (int e = 0; e < options.eval_static_extra; ++e) {
    static_set.push_back(RandomCombination(erng.Next(), units));
  }
  std::vector<std::vector<Activations>> eval_sequences;
  for (int q = 0; q < 2; ++q) {
    eval_sequences.push_back(
        RandomPerformance(erng.Next(), options.sequence_frames, units));
  }
  int eval_count = 0;
  for (int s = 0; s < options.subjects; ++s) {
    if (subjects_[s].split != "heldout") continue;
    if (options.eval_subjects >= 0 && eval_count >= options.eval_subjects)
      break;
    ++eval_count;
    const std::string& name = subjects_[s].name;
    eval_cases_.push_back(
        {name + "_static", "static", name, s, false, false, static_set});
    for (int q = 0; q < 2; ++q) {
      eval_cases_.push_back({name + "_seq" + std::to_string(q), "sequence",
                             name, s, false, false, eval_sequences[q]});
    }
    eval_cases_.push_back({name + "_interp", "interpolation", name, s, false,
                           true, eval_sequences[0]});
    eval_cases_.push_back(
        {name + "_irregular", "irregular", name, s, true, false, static_set});
  }
  eval_cases_.push_back({"creature_static", "creature", "creature", -1, false,
                         false, static_set});
  eval_cases_.push_back({"creature_seq0", "creature", "creature", -1, false,
                         false, eval_sequences[0]});
  // Last, so the cases above keep their indices: each evaluated subject's
  // static case again with the face on a simple body, delivered as a whole
  // character, then (for the same reason after the bodies) as a production
  // head.
  const int listed = static_cast<int>(eval_cases_.size());
  const auto again = [&](const std::string& kind, bool EvalCaseSpec::*flag) {
    for (int k = 0; k < listed; ++k) {
      if (eval_cases_[k].kind != "static") continue;
      EvalCaseSpec spec = eval_cases_[k];
      spec.name = spec.subject + "_" + kind;
      spec.kind = kind;
      spec.*flag = true;
      eval_cases_.push_back(std::move(spec));
    }
  };
  if (!options.whole_head) again("body", &EvalCaseSpec::on_body);
  again("production", &EvalCaseSpec::production);
}

Positions World::TemplateFrame(const Activations& activations) const {
  if (!template_head_) return template_model_->Evaluate(activations);
  return Required(template_head_->Pose(template_model_->Evaluate(activations),
                                       GazeOf(activations, options_.units)),
                  "the template head's frame");
}

ProductionHead World::HeadOf(const Tessellation& tess,
                             const Positions& face_neutral) const {
  return Required(ProductionHead::Build(tess, face_neutral,
                                        {/*joined_skin=*/true,
                                         /*triangles=*/true}),
                  "a head on the world's tessellation");
}

Rig World::TemplateRig() const {
  Rig rig;
  rig.neutral = template_head_ ? template_head_->neutral()
                               : MakeMesh(regular_, template_model_->neutral());
  const UnitSet units = options_.units;
  for (int k = 0; k < NumActionUnits(units); ++k) {
    Activations a = Activations::Zero(NumActionUnits(units));
    a(k) = 1;
    rig.shapes.push_back({ActionUnitNames(units)[k], TemplateFrame(a)});
  }
  return rig;
}

SubjectData World::GenerateSubject(int index) const {
  return Capture(index, regular_, /*database=*/true);
}

SubjectData World::GenerateIrregularCaptures(int index) const {
  return Capture(index, irregular_, /*database=*/false);
}

SubjectData World::Capture(int index, const Tessellation& tess,
                           bool database) const {
  const Subject& subject = subjects_[index];
  const FaceModel model(subject.identity, tess.samples, options_.units);
  SubjectData data;
  std::unique_ptr<ProductionHead> head;
  if (options_.whole_head) {
    head = std::make_unique<ProductionHead>(HeadOf(tess, model.neutral()));
    data.neutral = head->neutral();
  } else {
    data.neutral = MakeMesh(tess, model.neutral());
  }
  const auto frame = [&](const Activations& a) {
    return head ? Required(
                      head->Pose(model.Evaluate(a), GazeOf(a, options_.units)),
                      "a head's frame")
                : model.Evaluate(a);
  };
  for (int e = 0; e < static_cast<int>(subject.expressions.size()); ++e) {
    const Activations& a = subject.expressions[e].activations;
    Positions p = frame(a);
    if (database) {
      p = subject.expression_motion[e].Apply(p);
      data.truth_expressions.push_back(TemplateFrame(a));
    }
    data.expressions.push_back(std::move(p));
  }
  for (int q = 0; q < static_cast<int>(subject.sequences.size()); ++q) {
    std::vector<Positions> frames, truth;
    const Sequence& seq = subject.sequences[q];
    for (int f = 0; f < static_cast<int>(seq.frames.size()); ++f) {
      Positions p = frame(seq.frames[f]);
      if (database) {
        p = subject.sequence_motion[q][f].Apply(p);
        truth.push_back(TemplateFrame(seq.frames[f]));
      }
      frames.push_back(std::move(p));
    }
    data.sequences.push_back(std::move(frames));
    if (database) data.truth_sequences.push_back(std::move(truth));
  }
  return data;
}

absl::StatusOr<EvalCaseResult> World::GenerateEvalCase(int index) const {
  if (index < 0 || index >= static_cast<int>(eval_cases_.size())) {
    return absl::OutOfRangeError(
        absl::StrCat("eval case ", index, " of ", eval_cases_.size()));
  }
  const EvalCaseSpec& spec = eval_cases_[index];
  const Identity& identity = spec.subject_index >= 0
                                 ? subjects_[spec.subject_index].identity
                                 : creature_identity_;
  if (spec.production) return GenerateProductionCase(spec, identity);
  const Tessellation& tess = spec.irregular ? irregular_ : regular_;
  const UnitSet units = options_.units;
  const FaceModel target(identity, tess.samples, units);
  EvalCaseResult out;
  std::unique_ptr<ProductionHead> head;
  if (options_.whole_head) {
    NFDT_ASSIGN_OR_RETURN(
        ProductionHead built,
        ProductionHead::Build(tess, target.neutral(),
                              {/*joined_skin=*/true, /*triangles=*/true}));
    head = std::make_unique<ProductionHead>(std::move(built));
    out.target_neutral = head->neutral();
    out.scored_vertices = head->face_vertices();
  } else {
    out.target_neutral = MakeMesh(tess, target.neutral());
  }
  const Positions t0 = TemplateFrame(Activations::Zero(NumActionUnits(units)));
  std::vector<Positions> unit_shapes;
  if (spec.linear_template) {
    for (int k = 0; k < NumActionUnits(units); ++k) {
      Activations a = Activations::Zero(NumActionUnits(units));
      a(k) = 1;
      unit_shapes.push_back(TemplateFrame(a) - t0);
    }
  }
  for (const Activations& a : spec.frames) {
    if (spec.linear_template) {
      // The template frame is the rig's linear blend of its unit shapes; the
      // truth stays the nonlinear model (the paper's Fig. 6 case).
      Positions p = t0;
      for (int k = 0; k < NumActionUnits(units); ++k) {
        if (a(k) != 0) p += a(k) * unit_shapes[k];
      }
      out.template_frames.push_back(p);
    } else {
      out.template_frames.push_back(TemplateFrame(a));
    }
    if (head) {
      NFDT_ASSIGN_OR_RETURN(Positions posed,
                            head->Pose(target.Evaluate(a), GazeOf(a, units)));
      out.ground_truth.push_back(std::move(posed));
    } else {
      out.ground_truth.push_back(target.Evaluate(a));
    }
  }
  if (spec.on_body) {
    const int face = out.target_neutral.num_vertices();
    out.target_neutral = OnSimpleBody(out.target_neutral);
    out.scored_vertices = face;
    const int all = out.target_neutral.num_vertices();
    for (Positions& truth : out.ground_truth) {
      truth.conservativeResize(all, 3);
      truth.bottomRows(all - face) =
          out.target_neutral.positions.bottomRows(all - face);
    }
  }
  return out;
}

absl::StatusOr<EvalCaseResult> World::GenerateProductionCase(
    const EvalCaseSpec& spec, const Identity& person) const {
  // The same person with the lips together, meshed as artists mesh heads:
  // one skin from the face round the back of the head and down the neck
  // (no border where the template's face ends, as on a real head), an
  // inner mouth, eyeballs and teeth.
  Identity identity = person;
  identity.lip_gap_scale = 0.1;
  Rng rng = Rng::Stream(identity.field_seed, 31);
  const Tessellation tess =
      ProductionTessellation(options_.resolution, rng.Next());
  const FaceModel target(identity, tess.samples, options_.units);
  NFDT_ASSIGN_OR_RETURN(
      const ProductionHead head,
      ProductionHead::Build(tess, target.neutral(),
                            {/*joined_skin=*/true, /*triangles=*/false}));
  // Its own pose (turned up to 15 degrees, standing height) and units.
  const double deg = kPi / 180;
  RigidMotion pose =
      MakeMotion(rng.Uniform(-10, 10) * deg, rng.Uniform(-15, 15) * deg,
                 rng.Uniform(-5, 5) * deg,
                 Eigen::Vector3d(rng.Uniform(-50, 50), rng.Uniform(1400, 1700),
                                 rng.Uniform(-50, 50)));
  pose.pivot = Eigen::Vector3d::Zero();
  EvalCaseResult out;
  out.unit_mm = rng.Uniform() < 2.0 / 3 ? 10 : 1000;  // cm or m
  const auto delivered = [&](const Positions& mm) -> Positions {
    return pose.Apply(mm) / out.unit_mm;
  };
  out.target_neutral = head.neutral();
  out.target_neutral.positions = delivered(head.neutral().positions);
  out.scored_vertices = head.face_vertices();
  for (const Activations& a : spec.frames) {
    out.template_frames.push_back(TemplateFrame(a));
    NFDT_ASSIGN_OR_RETURN(
        const Positions posed,
        head.Pose(target.Evaluate(a), GazeOf(a, options_.units)));
    out.ground_truth.push_back(delivered(posed));
  }
  return out;
}

}  // namespace nfdt::synth
