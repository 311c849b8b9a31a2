// The inference engine the server and the tools share: a trained model
// resident on a device, targets registered once, frames transferred in
// batches. No LibTorch type appears here (pimpl), so users of the engine do
// not compile LibTorch headers.
//
//   NFDT_ASSIGN_OR_RETURN(auto engine, Engine::Load("model.nfdt", {}));
//   NFDT_ASSIGN_OR_RETURN(std::string id, engine->RegisterTarget(neutral));
//   NFDT_ASSIGN_OR_RETURN(auto displacements, engine->Transfer(id, frames));
#ifndef NFDT_CORE_NN_ENGINE_H_
#define NFDT_CORE_NN_ENGINE_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace nfdt {

struct EngineOptions {
  std::string device = "cpu";  // "cpu", "cuda", "cuda:1"
  int threads = 0;             // CPU intra-op threads (0: all cores)
  // Registered targets are kept in an LRU under this budget (bytes).
  int64_t target_cache_bytes = int64_t{512} << 20;
  // Non-zero: refuse a model trained for another template topology
  // (TopologyHash of the expected template neutral).
  uint64_t expected_template_topology = 0;
  // What Transfer returns. kModel: the model as trained (with an identity
  // prior, the prior plus the network's correction). kIdentityPriorOnly:
  // the model's closed-form identity prior alone, the network's output
  // left out (for evaluation rows and guards; Load refuses a model without
  // a prior with FAILED_PRECONDITION). kDeltaTransfer: the template's
  // displacement carried through the target's correspondence (its travel,
  // followers and coverage), no model: what a target gets before any
  // learning, to compare with.
  enum class Output { kModel, kIdentityPriorOnly, kDeltaTransfer };
  Output output = Output::kModel;

  absl::Status Validate() const;
};

// What a loaded model is; shown by GetInfo and `nfdt mesh info`.
struct ModelInfo {
  std::string model_id;  // hex hash of the model file's weights
  int template_vertices = 0;
  uint64_t template_topology = 0;        // TopologyHash of the template neutral
  std::vector<std::string> shape_names;  // the template rig's shapes
  std::string model_version;  // build that trained it, dataset hash, epochs
  std::string device;         // where it runs
  std::string attention;      // "full" or "induced(m)"
  int width = 0, blocks = 0;
  int identity_prior = 0;  // components of its identity prior; 0: none
  double validation_error_mm = -1;
};

// How a target of another topology is read (see core/geometry/
// correspondence.h).
struct TargetOptions {
  // Millimetres per unit of the target's coordinates (10: centimetres);
  // 0: detected (core/geometry/correspondence.h: from the head's height
  // among mm, cm, dm, in and m when a neck is found, else mm, cm or m).
  double unit_mm = 0;
  // The target is in the template's frame and millimetres already (a
  // registered subject): see CorrespondenceOptions::keep_pose.
  bool keep_pose = false;
  // The target's up and face directions in its own coordinates; zero:
  // found from the mesh (core/geometry/head_region.h, HeadOptions).
  Eigen::RowVector3d up = Eigen::RowVector3d::Zero();
  Eigen::RowVector3d front = Eigen::RowVector3d::Zero();
  // Scale the lids' travel to the target's eye opening
  // (OpeningTravelOptions::eyes, core/geometry/opening_travel.h).
  bool lid_travel = true;
  // Move the skin beyond the template's face by the smooth extension of the
  // face's motion (CorrespondenceOptions::smooth_extension); false: fade
  // the closest points' motion out.
  bool smooth_extension = true;
  // With a model that has an identity prior, shift and turn a delivered
  // target of another topology where the prior's model of neutrals puts it
  // (IdentityPrior::FitPlacement) before the prior and the network read it;
  // not for keep_pose targets.
  bool prior_placement = true;
  // On a target of another topology, what the model adds to delta transfer
  // through the same registration (its output minus the template's
  // displacement at the target's tokens) is smoothed over the target's
  // surface by a heat kernel of about this width (mm, the template's frame;
  // core/geometry/laplacian.h, SurfaceSmoother), so a dense real head does
  // not get creases at its own vertices' spacing, then gated again to where
  // the template moves (ModelConfig::correction_gate_mm, 0.3 mm for a model
  // without one), so skin the template leaves still stays still; 0: as the
  // model gives it.
  // For the model as trained and its prior alone (EngineOptions::Output),
  // not for the template's own topology nor the delta transfer output.
  double correction_smoothing_mm = 8;
};

// One frame of a call that may mix targets (Engine::TransferBatch).
struct TargetFrame {
  std::string target_id;     // a registered target
  Positions template_frame;  // #Vtemplate by 3, millimetres
};

class Engine {
 public:
  virtual ~Engine() = default;

  // Loads and checks a model file onto a device.
  static absl::StatusOr<std::unique_ptr<Engine>> Load(
      const std::string& model_path, const EngineOptions& options);

  virtual const ModelInfo& info() const = 0;
  // The template rig held in the model (neutral + named shapes).
  virtual const Rig& template_rig() const = 0;

  // Registers a target neutral of any topology (its encoding and the surface
  // correspondence to the template are computed once and cached). Returns the
  // target id, the hex content hash of the neutral (and of the units, when
  // given): registering the same mesh again returns the same id at no cost. A
  // target of the template's topology is taken as it is (the template's frame
  // and millimetres) unless `options` give other units or axes; another
  // topology, or that one so given, is aligned (units, pose), and only the
  // parts the template's face covers move.
  virtual absl::StatusOr<std::string> RegisterTarget(
      const Mesh& neutral, const TargetOptions& options) = 0;
  // The id RegisterTarget gives this neutral with these options.
  static std::string TargetId(const Mesh& neutral,
                              const TargetOptions& options);
  absl::StatusOr<std::string> RegisterTarget(const Mesh& neutral) {
    return RegisterTarget(neutral, TargetOptions());
  }
  // How a registered target was read: its units, alignment, fit and the
  // parts covered (one line, for logs and CLIs).
  virtual absl::StatusOr<std::string> TargetReport(
      const std::string& target_id) const = 0;
  virtual bool HasTarget(const std::string& target_id) const = 0;
  // The registered target's neutral (NOT_FOUND when evicted or unknown).
  virtual absl::StatusOr<Mesh> TargetNeutral(
      const std::string& target_id) const = 0;

  // Transfers frames of any registered targets in one call (the server's
  // batcher sends the frames of every stream together). Each frame runs
  // through the network on its own, with the shapes and operations of a call
  // holding that frame alone, so its result is bit-identical whatever else
  // the call carries. Returns one result per frame, in order: the target
  // displacements from its neutral (#Vtarget by 3, in the target's frame and
  // units), or that frame's own error (NOT_FOUND: target unknown or evicted;
  // INVALID_ARGUMENT: the frame); a failure of the device is the error of
  // every frame not yet finished. Thread-safe.
  //
  //   auto results = engine->TransferBatch({{id_a, frame}, {id_b, frame}});
  virtual std::vector<absl::StatusOr<Positions>> TransferBatch(
      const std::vector<TargetFrame>& frames) = 0;

  // Transfers template frames (each #Vtemplate by 3, millimetres) onto one
  // target through TransferBatch: all displacements, or the first failing
  // frame's error (a bad frame's message names it, "frame 2: ...").
  absl::StatusOr<std::vector<Positions>> Transfer(
      const std::string& target_id,
      const std::vector<Positions>& template_frames);
};

}  // namespace nfdt

#endif  // NFDT_CORE_NN_ENGINE_H_
