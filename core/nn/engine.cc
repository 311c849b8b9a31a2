#include "core/nn/engine.h"

#include <cmath>
#include <list>
#include <mutex>
#include <numeric>
#include <unordered_map>

#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/hash.h"
#include "core/base/host_memory.h"
#include "core/base/status_macros.h"
#include "core/geometry/correspondence.h"
#include "core/geometry/laplacian.h"
#include "core/nn/features.h"
#include "core/nn/identity_prior.h"
#include "core/nn/model_file.h"
#include "core/nn/shape_transformer.h"
#include "core/nn/torch_support.h"

namespace nfdt {

absl::Status EngineOptions::Validate() const {
  if (threads < 0)
    return absl::InvalidArgumentError("engine: threads must be >= 0");
  if (target_cache_bytes < 0)
    return absl::InvalidArgumentError(
        "engine: target_cache_bytes must be >= 0");
  return absl::OkStatus();
}

namespace {

// The prior on TargetOptions::prior_placement's correction
// (IdentityPrior::FitPlacement): the shift's 1 mm per axis chosen on the
// validation people's body cases among 0.25, 0.5, 1, 2, 4 mm and none; the
// turn's 0.5 degrees on their body and production cases among 0.125, 0.25,
// 0.5, 1, 2 and 4 (core/nn/README.md).
constexpr nn::PlacementPrior kPlacementPrior{/*shift_sd_mm=*/1.0,
                                             /*turn_sd_deg=*/0.5,
                                             /*rounds=*/3};

// The gate of a smoothed correction (TargetOptions::correction_smoothing_mm)
// for a model trained without one (ModelConfig::correction_gate_mm): the
// shipped recipe's.
constexpr double kSmoothedCorrectionGateMm = 0.3;

using nn::FeaturesF;

const char* const kAxis[3] = {"x", "y", "z"};

// What a registered target keeps: its neutral, the target vertices the
// network sees (`tokens`: all for the template's own topology; for another,
// those the template's face covers, with their correspondence), the template
// neutral at them and the target encoding on the device.
struct Target {
  Mesh neutral;
  bool same_topology = true;
  std::vector<int> tokens;   // another topology: target vertex indices
  Correspondence at_tokens;  // another topology: of `tokens` only
  // Another topology with vertices that follow others (Correspondence::
  // follows): the whole correspondence, to copy their motion; else empty.
  Correspondence followers;
  Positions template_at_tokens;  // #tokens by 3, mm
  torch::Tensor code;  // [1, #tokens, D (+ identity_rank)] on the device
  // With an identity prior: its map A at each token (the target's code
  // applied; for another topology interpolated from the template's
  // vertices), #tokens by 9.
  nn::VertexMaps prior_maps;
  // Another topology with a smoothing of the network's correction: over
  // the tokens' own surface (#tokens vertices); else empty.
  SurfaceSmoother correction_smoother;
  std::string report;  // how it was registered
  int64_t bytes = 0;
};

class TorchEngine : public Engine {
 public:
  TorchEngine(nn::ModelFile model, const EngineOptions& options,
              torch::Device device, nn::ShapeTransformer net)
      : model_(std::move(model)),
        options_(options),
        device_(device),
        net_(net) {
    const nn::ModelConfig& c = model_.config;
    info_.model_id = nn::ModelId(model_);
    info_.template_vertices = model_.template_rig.neutral.num_vertices();
    info_.template_topology = model_.template_topology;
    for (const Blendshape& s : model_.template_rig.shapes)
      info_.shape_names.push_back(s.name);
    const nn::Provenance& p = model_.provenance;
    info_.model_version = absl::StrCat(p.build, "; dataset ", p.dataset_hash,
                                       "; ", p.epochs, " epochs");
    info_.device = device.str();
    info_.attention = c.AttentionLabel();
    info_.width = c.width;
    info_.blocks = c.blocks;
    info_.identity_prior = c.identity_prior;
    info_.validation_error_mm = p.validation_error_mm;
    model_.weights.clear();  // resident in the network now
    model_.weights.shrink_to_fit();
  }

  const ModelInfo& info() const override { return info_; }
  const Rig& template_rig() const override { return model_.template_rig; }

  absl::StatusOr<std::string> RegisterTarget(
      const Mesh& neutral, const TargetOptions& target_options) override {
    if (!(target_options.unit_mm >= 0) ||
        !std::isfinite(target_options.unit_mm)) {
      return absl::InvalidArgumentError(
          "target units: must be finite and >= 0 (0: detect)");
    }
    if (!(target_options.correction_smoothing_mm >= 0) ||
        !std::isfinite(target_options.correction_smoothing_mm)) {
      return absl::InvalidArgumentError(
          "correction smoothing: must be finite and >= 0 mm (0: off)");
    }
    const std::string id = TargetId(neutral, target_options);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (Touch(id) != nullptr) return id;
    }
    absl::Status valid = neutral.Validate();
    if (!valid.ok())
      return absl::InvalidArgumentError(
          absl::StrCat("target neutral: ", valid.message()));
    auto target = std::make_shared<Target>();
    target->neutral = neutral;
    const Mesh& tmpl = model_.template_rig.neutral;
    // A target of the template's topology is read in the template's frame
    // and millimetres, unless the options say it is in another (a subject
    // exported from a Z-up DCC, in centimetres): then it is registered as
    // any other mesh, so that its units and axes are honoured.
    const bool template_frame =
        (target_options.unit_mm == 0 || target_options.unit_mm == 1) &&
        (target_options.up.isZero() ||
         target_options.up == Eigen::RowVector3d(0, 1, 0)) &&
        (target_options.front.isZero() ||
         target_options.front == Eigen::RowVector3d(0, 0, 1));
    target->same_topology =
        template_frame && neutral.num_vertices() == tmpl.num_vertices() &&
        TopologyHash(neutral.num_vertices(), neutral.faces) ==
            model_.template_topology;
    Positions placed;  // the target's tokens in the template frame, mm
    if (target->same_topology) {
      target->template_at_tokens = tmpl.positions;
      placed = neutral.positions;
      target->report = "the template's topology: no correspondence";
    } else {
      if (neutral.num_faces() == 0)
        return absl::InvalidArgumentError(
            "target neutral: a target of another topology needs faces for "
            "the surface correspondence");
      CorrespondenceOptions options;
      options.alignment.target_unit_mm = target_options.unit_mm;
      options.keep_pose = target_options.keep_pose;
      options.head.up = target_options.up;
      options.head.front = target_options.front;
      options.travel.eyes = target_options.lid_travel;
      options.smooth_extension = target_options.smooth_extension;
      CorrespondenceSummary summary;
      NFDT_ASSIGN_OR_RETURN(
          Correspondence correspondence,
          ComputeCorrespondence(tmpl, neutral, options, &summary));
      target->report = summary.BriefReport();
      target->tokens = correspondence.LeadingVertices();
      target->at_tokens = correspondence.Rows(target->tokens);
      if (!correspondence.follows.empty() || !correspondence.extension.empty())
        target->followers = std::move(correspondence);
      NFDT_ASSIGN_OR_RETURN(
          target->template_at_tokens,
          target->at_tokens.InterpolatePositions(tmpl.positions));
      placed.resize(static_cast<Eigen::Index>(target->tokens.size()), 3);
      for (size_t k = 0; k < target->tokens.size(); ++k)
        placed.row(static_cast<Eigen::Index>(k)) =
            neutral.positions.row(target->tokens[k]);
      placed = correspondence.placement.Apply(placed);
      if (model_.config.identity_prior > 0 && !target_options.keep_pose &&
          target_options.prior_placement) {
        NFDT_RETURN_IF_ERROR(RefinePlacement(&placed, target.get()));
      }
    }
    if (model_.config.identity_prior > 0) {
      NFDT_RETURN_IF_ERROR(PriorMaps(placed, target.get()));
    }
    if (!target->same_topology &&
        options_.output != EngineOptions::Output::kDeltaTransfer &&
        target_options.correction_smoothing_mm > 0) {
      NFDT_ASSIGN_OR_RETURN(
          target->correction_smoother,
          TokenSmoother(*target, placed,
                        target_options.correction_smoothing_mm));
    }
    FeaturesF features =
        nn::TargetFeatures(model_.config, placed, target->template_at_tokens);
    NFDT_RETURN_IF_ERROR(nn::CatchTorch("encoding the target", [&] {
      torch::NoGradGuard no_grad;
      torch::Tensor f =
          torch::from_blob(features.data(),
                           {1, features.rows(), nn::kFeatureChannels},
                           torch::kFloat32)
              .to(device_);
      target->code = net_->EncodeTarget(f, VertexCodesAt(*target)).contiguous();
      if (device_.is_cpu()) target->code = target->code.clone();
    }));
    target->bytes = target->code.numel() * 4 + neutral.positions.size() * 8 +
                    target->template_at_tokens.size() * 8 +
                    target->at_tokens.barycentric.size() * 12 +
                    target->tokens.size() * 4 + target->prior_maps.size() * 4 +
                    target->followers.num_target_vertices() * 128 +
                    target->followers.extension.bytes() +
                    target->correction_smoother.bytes();
    std::lock_guard<std::mutex> lock(mutex_);
    if (Touch(id) == nullptr) {
      lru_.push_front(id);
      targets_[id] = {target, lru_.begin()};
      cache_bytes_ += target->bytes;
      Evict(id);
    }
    return id;
  }

  absl::StatusOr<std::string> TargetReport(
      const std::string& target_id) const override {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = targets_.find(target_id);
    if (it == targets_.end()) return NotFound(target_id);
    return it->second.target->report;
  }

  bool HasTarget(const std::string& target_id) const override {
    std::lock_guard<std::mutex> lock(mutex_);
    return targets_.count(target_id) > 0;
  }

  absl::StatusOr<Mesh> TargetNeutral(
      const std::string& target_id) const override {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = targets_.find(target_id);
    if (it == targets_.end()) return NotFound(target_id);
    return it->second.target->neutral;
  }

  std::vector<absl::StatusOr<Positions>> TransferBatch(
      const std::vector<TargetFrame>& frames) override {
    const std::vector<std::shared_ptr<Target>> targets = Lookup(frames);
    std::vector<absl::StatusOr<Positions>> out(
        frames.size(), absl::InternalError("transfer: frame not run"));
    // Every frame's network is launched before any result is read back, so
    // a GPU runs them back to back; each sees its own frame only.
    std::vector<torch::Tensor> normalised(frames.size());
    std::vector<Positions> deltas(frames.size());
    for (size_t i = 0; i < frames.size(); ++i) {
      if (targets[i] == nullptr) {
        out[i] = NotFound(frames[i].target_id);
        continue;
      }
      absl::StatusOr<torch::Tensor> launched =
          Launch(*targets[i], frames[i].template_frame, &deltas[i]);
      if (launched.ok()) {
        normalised[i] = *std::move(launched);
      } else {
        out[i] = launched.status();
      }
    }
    for (size_t i = 0; i < frames.size(); ++i) {
      if (normalised[i].defined())
        out[i] = Displacements(*targets[i], normalised[i], deltas[i]);
    }
    return out;
  }

 private:
  // The registered target of each frame (null: unknown or evicted), marked
  // most recently used.
  std::vector<std::shared_ptr<Target>> Lookup(
      const std::vector<TargetFrame>& frames) {
    std::vector<std::shared_ptr<Target>> targets(frames.size());
    std::lock_guard<std::mutex> lock(mutex_);
    for (size_t i = 0; i < frames.size(); ++i)
      targets[i] = Touch(frames[i].target_id);
    return targets;
  }

  // INVALID_ARGUMENT when a template frame has the wrong vertex count or a
  // coordinate that is not finite.
  absl::Status CheckFrame(const Positions& frame) const {
    const Positions& t0 = model_.template_rig.neutral.positions;
    if (frame.rows() != t0.rows() || frame.cols() != 3)
      return absl::InvalidArgumentError(absl::StrCat(
          "has ", frame.rows(), " vertices, the template has ", t0.rows()));
    auto [vertex, axis] = FindNonFinite(frame);
    if (vertex >= 0)
      return absl::InvalidArgumentError(
          absl::StrCat("vertex ", vertex, " coordinate ", kAxis[axis],
                       " is not finite (", frame(vertex, axis), ")"));
    return absl::OkStatus();
  }

  // One frame through the network, alone: [1, #tokens, 3], the normalised
  // target displacement at the target's tokens, on the device. The shapes
  // are those of this frame only, so nothing else in a batch reaches its
  // numbers (a folded batch changes the matrix products' sizes, and BLAS
  // then rounds differently).
  // `delta_out`, when given and the target smooths the model's correction,
  // gets delta transfer's displacement at the tokens (#tokens by 3, mm, the
  // template's frame) for Displacements.
  absl::StatusOr<torch::Tensor> Launch(const Target& target,
                                       const Positions& frame,
                                       Positions* delta_out) {
    NFDT_RETURN_IF_ERROR(CheckFrame(frame));
    const int64_t nt = target.template_at_tokens.rows();
    Positions frame_at_tokens;
    if (target.same_topology) {
      frame_at_tokens = frame;
    } else {
      NFDT_ASSIGN_OR_RETURN(frame_at_tokens,
                            target.at_tokens.InterpolatePositions(frame));
    }
    // The template's displacement at the tokens, mm: delta transfer's.
    const Positions delta = frame_at_tokens - target.template_at_tokens;
    if (options_.output == EngineOptions::Output::kDeltaTransfer) {
      const Positions d = delta / model_.config.displacement_scale_mm;
      torch::Tensor result;
      NFDT_RETURN_IF_ERROR(nn::CatchTorch("transfer", [&] {
        result = torch::from_blob(const_cast<double*>(d.data()), {1, nt, 3},
                                  torch::kFloat64)
                     .clone();
      }));
      return result;
    }
    FeaturesF features = nn::TemplateFeatures(
        model_.config, target.template_at_tokens, frame_at_tokens);
    PositionsF prior;  // #tokens by 3, normalised; empty without a prior
    if (model_.config.identity_prior > 0) {
      prior = nn::PriorDisplacement(delta, target.prior_maps) /
              static_cast<float>(model_.config.displacement_scale_mm);
    }
    torch::Tensor result;
    NFDT_RETURN_IF_ERROR(nn::CatchTorch("transfer", [&] {
      torch::NoGradGuard no_grad;
      torch::Tensor p;
      if (prior.size() > 0)
        p = torch::from_blob(prior.data(), {1, nt, 3}, torch::kFloat32)
                .to(device_);
      if (options_.output == EngineOptions::Output::kIdentityPriorOnly) {
        result = p.clone();  // p may alias `prior`, which goes out of scope
        return;
      }
      torch::Tensor x =
          torch::from_blob(features.data(), {1, nt, nn::kFeatureChannels},
                           torch::kFloat32)
              .to(device_);
      result = net_->Decode(x, target.code, p);
    }));
    if (delta_out != nullptr && !target.correction_smoother.empty())
      *delta_out = delta;
    return result;
  }

  // A launched frame's result read back: the displacements in millimetres,
  // in the target's frame and units, at every target vertex (those the
  // template's face does not cover do not move).
  // `delta`: Launch's delta_out (empty: nothing to smooth).
  absl::StatusOr<Positions> Displacements(const Target& target,
                                          const torch::Tensor& normalised,
                                          const Positions& delta) {
    torch::Tensor r;
    NFDT_RETURN_IF_ERROR(nn::CatchTorch("transfer", [&] {
      r = normalised.to(torch::kCPU, torch::kFloat64).contiguous();
    }));
    const int nt = static_cast<int>(target.template_at_tokens.rows());
    const double ds = model_.config.displacement_scale_mm;
    const double* values = r.data_ptr<double>();
    Positions d(nt, 3);
    for (int64_t i = 0; i < d.size(); ++i) d.data()[i] = values[i] * ds;
    if (target.same_topology) return d;
    if (delta.rows() == nt) {
      // The model's correction over delta transfer, smoothed on the
      // target's surface (TargetOptions::correction_smoothing_mm), then
      // gated again to where the template moves, as the network's own
      // correction is, so the smoothing does not spill onto still skin.
      Eigen::MatrixXd correction = d - delta;
      NFDT_RETURN_IF_ERROR(target.correction_smoother.Apply(&correction));
      const double gate_mm = model_.config.correction_gate_mm > 0
                                 ? model_.config.correction_gate_mm
                                 : kSmoothedCorrectionGateMm;
      for (int k = 0; k < nt; ++k)
        correction.row(k) *= 1 - std::exp(-delta.row(k).norm() / gate_mm);
      d = delta + correction;
    }
    NFDT_ASSIGN_OR_RETURN(Positions moved,
                          target.at_tokens.ToTargetDisplacements(d));
    Positions all = Positions::Zero(target.neutral.num_vertices(), 3);
    for (int k = 0; k < nt; ++k) all.row(target.tokens[k]) = moved.row(k);
    if (target.followers.num_target_vertices() > 0)
      NFDT_RETURN_IF_ERROR(target.followers.Complete(&all));
    return all;
  }

  // The smoothing of the model's correction over the surface the
  // target's tokens span: the target's triangles whose corners are all
  // tokens, at `placed` (#tokens by 3, template frame, mm).
  static absl::StatusOr<SurfaceSmoother> TokenSmoother(const Target& target,
                                                       const Positions& placed,
                                                       double sigma_mm) {
    std::vector<int> slot(target.neutral.num_vertices(), -1);
    for (size_t k = 0; k < target.tokens.size(); ++k)
      slot[target.tokens[k]] = static_cast<int>(k);
    const Triangles all = Triangulate(target.neutral.faces);
    std::vector<Eigen::Index> kept;
    for (Eigen::Index t = 0; t < all.rows(); ++t)
      if (slot[all(t, 0)] >= 0 && slot[all(t, 1)] >= 0 && slot[all(t, 2)] >= 0)
        kept.push_back(t);
    Triangles triangles(static_cast<Eigen::Index>(kept.size()), 3);
    for (size_t k = 0; k < kept.size(); ++k)
      for (int c = 0; c < 3; ++c)
        triangles(static_cast<Eigen::Index>(k), c) = slot[all(kept[k], c)];
    return SurfaceSmoother::Build(placed, triangles, sigma_mm);
  }

  // TargetOptions::prior_placement: a delivered target of another topology
  // shifted and turned where the prior's model of neutrals puts it
  // (IdentityPrior::FitPlacement): `placed` and the placement its
  // displacements go back through; the report says by how much.
  absl::Status RefinePlacement(Positions* placed, Target* target) {
    NFDT_ASSIGN_OR_RETURN(
        const nn::PlacementCorrection fix,
        model_.prior.FitPlacement(
            target->at_tokens, *placed - target->template_at_tokens,
            model_.template_rig.neutral.positions, kPlacementPrior, nullptr));
    for (Eigen::Index j = 0; j < placed->rows(); ++j)
      placed->row(j) =
          (fix.turn * (placed->row(j) - fix.pivot).transpose()).transpose() +
          fix.pivot + fix.shift;
    // The displacements go back through the placement: turn it as well.
    Similarity& p = target->at_tokens.placement;
    p.rotation = fix.turn * p.rotation;
    p.translation =
        (fix.turn * (p.translation - fix.pivot).transpose()).transpose() +
        fix.pivot + fix.shift;
    const Eigen::AngleAxisd turned(fix.turn);
    target->report += absl::StrFormat(
        "; placement moved by the identity prior: %.2f mm (%.2f, %.2f, "
        "%.2f), turned %.2f degrees",
        fix.shift.norm(), fix.shift[0], fix.shift[1], fix.shift[2],
        turned.angle() * 180 / 3.14159265358979323846);
    return absl::OkStatus();
  }

  // Target::prior_maps from the target's tokens in the template frame
  // (`placed`, #tokens by 3 mm): its code from its offsets to the template,
  // directly on the template's topology, by least squares through the
  // correspondence on another.
  absl::Status PriorMaps(const Positions& placed, Target* target) {
    const nn::IdentityPrior& prior = model_.prior;
    const Positions offsets = placed - target->template_at_tokens;
    if (target->same_topology) {
      target->prior_maps = prior.Maps(prior.Code(offsets.cast<float>()));
      return absl::OkStatus();
    }
    NFDT_ASSIGN_OR_RETURN(
        Eigen::VectorXf code,
        prior.CodeThrough(target->at_tokens, offsets,
                          model_.template_rig.neutral.positions));
    const nn::VertexMaps at_vertices = prior.Maps(code);
    target->prior_maps.resize(placed.rows(), 9);
    return target->at_tokens.InterpolateRowMajor(
        at_vertices.data(), static_cast<int>(at_vertices.rows()), 9,
        target->prior_maps.data());
  }

  // [1, #tokens, D]: the model's vertex table at the target's tokens (a
  // template vertex each, or for another topology its corresponding
  // template triangle's corners, barycentric-weighted); undefined when the
  // model has none.
  torch::Tensor VertexCodesAt(const Target& target) {
    if (model_.config.vertex_codes == 0) return {};
    const int64_t n = target.template_at_tokens.rows();
    const int64_t k = target.same_topology ? 1 : 3;
    std::vector<int64_t> corners(static_cast<size_t>(n * k));
    std::vector<float> weights(static_cast<size_t>(n * k), 1.0f);
    if (target.same_topology) {
      std::iota(corners.begin(), corners.end(), int64_t{0});
    } else {
      const Correspondence& c = target.at_tokens;
      for (int64_t i = 0; i < n; ++i) {
        for (int j = 0; j < 3; ++j) {
          corners[i * 3 + j] = c.template_triangles(c.triangle[i], j);
          weights[i * 3 + j] = static_cast<float>(c.barycentric(i, j));
        }
      }
    }
    torch::Tensor ct =
        torch::from_blob(corners.data(), {1, n, k}, torch::kInt64).to(device_);
    torch::Tensor wt =
        torch::from_blob(weights.data(), {1, n, k}, torch::kFloat32)
            .to(device_);
    return net_->VertexCodes(ct, wt);
  }

  struct Slot {
    std::shared_ptr<Target> target;
    std::list<std::string>::iterator position;
  };

  static absl::Status NotFound(const std::string& id) {
    return absl::NotFoundError(absl::StrCat(
        "target '", id,
        "' is not registered (unknown or evicted from the cache)"));
  }

  // Marks the target most recently used; nullptr when absent. mutex_ held.
  std::shared_ptr<Target> Touch(const std::string& id) {
    auto it = targets_.find(id);
    if (it == targets_.end()) return nullptr;
    lru_.splice(lru_.begin(), lru_, it->second.position);
    return it->second.target;
  }

  // Drops least recently used targets over the budget, never `keep`.
  void Evict(const std::string& keep) {
    while (cache_bytes_ > options_.target_cache_bytes && lru_.size() > 1) {
      const std::string victim = lru_.back();
      if (victim == keep) break;
      cache_bytes_ -= targets_[victim].target->bytes;
      targets_.erase(victim);
      lru_.pop_back();
    }
  }

  nn::ModelFile model_;
  EngineOptions options_;
  ModelInfo info_;
  torch::Device device_;
  nn::ShapeTransformer net_;

  mutable std::mutex mutex_;
  std::list<std::string> lru_;  // most recent first
  std::unordered_map<std::string, Slot> targets_;
  int64_t cache_bytes_ = 0;
};

}  // namespace

absl::StatusOr<std::vector<Positions>> Engine::Transfer(
    const std::string& target_id,
    const std::vector<Positions>& template_frames) {
  std::vector<TargetFrame> frames;
  frames.reserve(template_frames.size());
  for (const Positions& f : template_frames) frames.push_back({target_id, f});
  std::vector<absl::StatusOr<Positions>> results = TransferBatch(frames);
  std::vector<Positions> out;
  out.reserve(results.size());
  for (size_t f = 0; f < results.size(); ++f) {
    if (results[f].ok()) {
      out.push_back(*std::move(results[f]));
    } else if (results[f].status().code() ==
               absl::StatusCode::kInvalidArgument) {
      return absl::InvalidArgumentError(
          absl::StrCat("frame ", f, ": ", results[f].status().message()));
    } else {
      return results[f].status();
    }
  }
  return out;
}

std::string Engine::TargetId(const Mesh& neutral,
                             const TargetOptions& options) {
  // The content hash; given units are part of what was registered.
  uint64_t key = ContentHash(neutral);
  if (options.unit_mm != 0 || options.keep_pose) {
    Hasher h;
    h.AddValue(key);
    h.AddValue(options.unit_mm);
    h.AddValue(options.keep_pose);
    key = h.digest();
  }
  if (!options.up.isZero() || !options.front.isZero()) {
    Hasher h;
    h.AddValue(key);
    for (int k = 0; k < 3; ++k) h.AddValue(options.up[k]);
    for (int k = 0; k < 3; ++k) h.AddValue(options.front[k]);
    key = h.digest();
  }
  if (!options.lid_travel) {
    Hasher h;
    h.AddValue(key);
    h.AddValue(options.lid_travel);
    key = h.digest();
  }
  // An option off by default goes into the id by a word of its own.
  const auto mark = [&key](const char* word) {
    Hasher h;
    h.AddValue(key);
    h.Add(word);
    key = h.digest();
  };
  if (!options.smooth_extension) mark("fade beyond the face");
  if (!options.prior_placement) mark("placement as aligned");
  if (options.correction_smoothing_mm !=
      TargetOptions().correction_smoothing_mm) {
    Hasher h;
    h.AddValue(key);
    h.Add("correction smoothing");
    h.AddValue(options.correction_smoothing_mm);
    key = h.digest();
  }
  return HashToHex(key);
}

absl::StatusOr<std::unique_ptr<Engine>> Engine::Load(
    const std::string& model_path, const EngineOptions& options) {
  NFDT_RETURN_IF_ERROR(options.Validate());
  NFDT_ASSIGN_OR_RETURN(
      nn::ModelFile model,
      nn::ReadModelFile(model_path, options.expected_template_topology));
  NFDT_ASSIGN_OR_RETURN(torch::Device device, nn::ParseDevice(options.device));
  nn::SetTorchThreads(options.threads);
  KeepFreedMemoryInProcess();
  if (model.config.vertex_codes != 0 &&
      model.config.vertex_codes != model.template_rig.neutral.num_vertices())
    return absl::InvalidArgumentError(absl::StrCat(
        model_path, ": config vertex_codes ", model.config.vertex_codes,
        " is not the template's vertex count ",
        model.template_rig.neutral.num_vertices()));
  if (options.output == EngineOptions::Output::kIdentityPriorOnly &&
      model.config.identity_prior == 0)
    return absl::FailedPreconditionError(
        absl::StrCat(model_path,
                     ": the model has no identity prior (trained without "
                     "--identity-prior), so there is no prior-only output"));
  nn::ShapeTransformer net{nullptr};
  NFDT_RETURN_IF_ERROR(nn::CatchTorch(
      model_path, [&] { net = nn::ShapeTransformer(model.config); }));
  absl::Status weights = nn::SetModuleWeights(*net, model.weights);
  if (!weights.ok())
    return absl::InvalidArgumentError(
        absl::StrCat(model_path, ": ", weights.message()));
  NFDT_RETURN_IF_ERROR(nn::CatchTorch(model_path, [&] {
    net->to(device);
    net->eval();
  }));
  return std::unique_ptr<Engine>(
      new TorchEngine(std::move(model), options, device, net));
}

}  // namespace nfdt
