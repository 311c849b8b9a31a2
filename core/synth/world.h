// The synthetic world: a template character, a subject database (neutral,
// static expressions, sequences) with the true matching template expressions,
// and a held-out evaluation set with ground truth. Everything is in memory
// and deterministic for a seed; `nfdt synth` writes it to disk. Generation is
// per subject / per case so callers can stream and parallelise.
#ifndef NFDT_CORE_SYNTH_WORLD_H_
#define NFDT_CORE_SYNTH_WORLD_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/synth/face_model.h"
#include "core/synth/production_head.h"
#include "core/synth/tessellation.h"

namespace nfdt::synth {

struct WorldOptions {
  // The template, its tessellations, the creature and the capture session's
  // prompt list.
  uint64_t seed = 1;
  // The people (database and held-out subjects) and the evaluation
  // performances; 0: `seed`. A test world is the training world's `seed`
  // with a people seed of its own (TestWorldPeopleSeed): the same template,
  // people nothing was trained or chosen on.
  uint64_t people_seed = 0;
  int subjects = 120;  // database subjects (train + held out)
  int heldout = -1;    // held-out subjects; -1: subjects / 6
  Resolution resolution = Resolution::kLo;
  int expressions = 40;  // static expressions per subject
  int sequences = 2;     // sequences per subject
  int sequence_frames = 60;
  int eval_subjects = -1;      // held-out subjects in eval/; -1: all
  bool head_motion = true;     // small rigid head motion on database captures
  int eval_static_extra = 24;  // random combinations after the single units
  // Database static expressions from one prompt list shared by every subject
  // (as a capture session asks each person for the same expressions), each
  // person performing a prompt with their own intensity per unit; false:
  // every subject draws its own random combinations.
  bool shared_prompts = true;
  // With shared_prompts: the prompt list opens with every action unit alone
  // at full activation (a FACS range-of-motion session, as studios capture
  // before the combinations), then the random combinations; expressions
  // counts both (the first min(expressions, #AU) are the single units). The
  // combinations are the same draws as without it, in the same order.
  bool unit_prompts = false;
  // Every head of the world whole (issue 26 item 2; off until the default
  // model is retrained for it): the template, the database subjects and the
  // eval targets are production_head.h heads on their tessellations (the
  // face, an inner mouth joined to the lips, eyeballs, teeth, and the skin
  // round the back of the head, over the crown and under the jaw down the
  // neck to a cut), the lips together (the template's 0.2 mm apart, each
  // person's 0.1-0.5 mm). The skin past the face moves by the smooth
  // extension of the face's motion, so jawOpen carries the skin under the
  // jaw. The face's vertices come first and are the ones scored; there are
  // no body cases (a head is already delivered whole).
  bool whole_head = false;
  // The template rig's units and what the people perform (face_model.h): the
  // core 26 (the default model's), or the ARKit set's 51. A core world is
  // the same bit for bit as before the ARKit set existed.
  UnitSet units = UnitSet::kCore;

  // INVALID_ARGUMENT naming the field when a count is out of range.
  absl::Status Validate() const;
};

// A static expression: a name and #AU activations.
struct Expression {
  std::string name;
  Activations activations;
};
// A sequence: one activation vector per frame.
struct Sequence {
  std::string name;
  std::vector<Activations> frames;
};
// Rigid motion of a capture: x -> rotation * (x - pivot) + pivot + translation.
struct RigidMotion {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d pivot = Eigen::Vector3d::Zero();
  Positions Apply(const Positions& p) const;
};

struct Subject {
  std::string name;   // "subject_000"
  std::string split;  // "train" or "heldout"
  Identity identity;
  std::vector<Expression> expressions;
  std::vector<RigidMotion> expression_motion;  // per expression
  std::vector<Sequence> sequences;
  std::vector<std::vector<RigidMotion>> sequence_motion;  // per frame
};

// Positions of one subject's database and its truth, all #V by 3 mm on the
// regular tessellation.
struct SubjectData {
  Mesh neutral;
  std::vector<Positions> expressions;             // with head motion
  std::vector<std::vector<Positions>> sequences;  // with head motion
  std::vector<Positions> truth_expressions;       // template, no motion
  std::vector<std::vector<Positions>> truth_sequences;
};

struct EvalCaseSpec {
  std::string name;     // "subject_100_static", "creature_seq0", ...
  std::string kind;     // static, sequence, interpolation, irregular, creature,
                        // body, production
  std::string subject;  // subject name or "creature"
  int subject_index = -1;        // into subjects(); -1 for the creature
  bool irregular = false;        // target on the irregular tessellation
  bool linear_template = false;  // template frames = linear rig blend
  std::vector<Activations> frames;
  // The target is the subject's face on a simple body (body.h), delivered
  // as a whole character: registered with its head found, not as a subject
  // of the database; only the face's vertices are scored.
  bool on_body = false;
  // The target is the subject's face as a production head (production_
  // head.h, its skin joined round the back of the head and down the neck)
  // on a production tessellation, its lips together, in its own units and
  // pose; delivered like on_body, only the face's vertices scored.
  bool production = false;
};

// A topology of the world's meshes: its name, vertex count and faces.
struct Topology {
  std::string name;
  int vertices = 0;
  PolygonFaces faces;
};

struct EvalCaseResult {
  Mesh target_neutral;                     // target topology
  std::vector<Positions> template_frames;  // template topology, #V by 3 mm
  std::vector<Positions> ground_truth;     // target topology, #V by 3 mm
  // On a body or a production head: the face's vertex count (its rows come
  // first; a body's ground truth is its neutral, a head's parts follow its
  // face, production_head.h); -1: every vertex is scored.
  int scored_vertices = -1;
  // Millimetres per unit of target_neutral and ground_truth (a production
  // head's own units; 1 otherwise). template_frames are millimetres.
  double unit_mm = 1;
};

class World {
 public:
  // `options` must pass Validate().
  explicit World(const WorldOptions& options);

  const WorldOptions& options() const { return options_; }
  const Tessellation& regular() const { return regular_; }
  const Tessellation& irregular() const { return irregular_; }
  const Identity& template_identity() const { return template_identity_; }
  const Identity& creature_identity() const { return creature_identity_; }
  const FaceModel& template_model() const { return *template_model_; }
  // The template's and the irregular targets' topologies: the tessellations
  // themselves, or the whole heads built on them (WorldOptions::whole_head).
  const Topology& template_topology() const { return template_topology_; }
  const Topology& irregular_topology() const { return irregular_topology_; }

  // Neutral plus one shape per action unit at activation 1.
  Rig TemplateRig() const;
  // The template's mesh for one activation vector: its face, or its whole
  // head, #V by 3 mm.
  Positions TemplateFrame(const Activations& activations) const;

  const std::vector<Subject>& subjects() const { return subjects_; }
  // The capture session's prompt sheet (WorldOptions::shared_prompts): what
  // every subject was asked to perform, as nominal activations, named as the
  // database expressions ("expr_00"); each subject's own performance of a
  // prompt is in subjects()[s].expressions. Empty without shared prompts.
  const std::vector<Expression>& prompts() const { return prompts_; }
  SubjectData GenerateSubject(int index) const;
  // The same subject's database expressions and sequences on the irregular
  // tessellation and without head motion: what a studio has when a subject
  // was also captured on another topology, and the ground truth of the
  // paper's protocol there (`nfdt eval --dataset D --target-database
  // WORLD/eval/irregular_captures`). truth_* stay empty.
  SubjectData GenerateIrregularCaptures(int index) const;

  const std::vector<EvalCaseSpec>& eval_cases() const { return eval_cases_; }
  // OUT_OF_RANGE for an index outside eval_cases().
  absl::StatusOr<EvalCaseResult> GenerateEvalCase(int index) const;

 private:
  // A subject's neutral, expressions and sequences on `tess`; `database`:
  // with the head motion of its captures and the true template expressions.
  SubjectData Capture(int index, const Tessellation& tess, bool database) const;
  // The person's head on `tess` (whole-head worlds).
  ProductionHead HeadOf(const Tessellation& tess,
                        const Positions& face_neutral) const;
  absl::StatusOr<EvalCaseResult> GenerateProductionCase(
      const EvalCaseSpec& spec, const Identity& person) const;

  WorldOptions options_;
  Tessellation regular_, irregular_;
  Identity template_identity_, creature_identity_;
  std::unique_ptr<FaceModel> template_model_;
  std::unique_ptr<ProductionHead> template_head_;  // whole-head worlds
  Topology template_topology_, irregular_topology_;
  std::vector<Expression> prompts_;
  std::vector<Subject> subjects_;
  std::vector<EvalCaseSpec> eval_cases_;
};

// Test worlds 1, 2, 3, ...: their people seeds, k * 2^32 + 1,000,000, apart
// from every world seed `nfdt synth --seed` accepts (below 1,000,000) and
// from each other in their high bits, so no two of them, and no training or
// validation world, draw the same people (Rng::Stream: seeds that differ
// only in low bits give the same draws a few steps apart; until 2026-12-22
// these seeds were 1,000,000 + k, and test worlds 1 and 3 shared three of
// their first four people). INVALID_ARGUMENT for k outside [1, 1000000].
absl::StatusOr<uint64_t> TestWorldPeopleSeed(int k);

// A random sparse combination of 1-4 units of `set` (mirrored pairs often
// together; mouthClose only over a jawOpen at least as open).
Activations RandomCombination(uint64_t seed, UnitSet set = UnitSet::kCore);
// A person performing `prompt`: each active unit's activation scaled by
// 1 + 0.15 N(0, 1), clamped to [0, 1].
Activations PerformPrompt(const Activations& prompt, uint64_t seed);
// Smooth activation curves over `frames` frames, a few units at a time,
// each rising to a key pose of activation 0.6-1 and back (one to three times).
// mouthClose, as in RandomCombination, only over as much jawOpen.
std::vector<Activations> RandomPerformance(uint64_t seed, int frames,
                                           UnitSet set = UnitSet::kCore);

}  // namespace nfdt::synth

#endif  // NFDT_CORE_SYNTH_WORLD_H_
