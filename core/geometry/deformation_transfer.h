// Deformation transfer (Sumner and Popovic 2004) for a template and a target
// of the same topology. Each template triangle's deformation gradient
// Q = V~ V^-1 (edges plus the fourth vertex v4 = v1 + n / sqrt(|n|), n the
// unnormalised normal) is imposed on the target's triangles in the least-
// squares sense, min sum_j ||X_j W_j^-1 - Q_j||_F^2 over the target vertices
// and the fourth vertices. The fourth vertices appear in one triangle each, so
// they are eliminated exactly (a per-triangle Schur complement) and the system
// is #V by #V, factored once per target (SimplicialLDLT); a frame is one
// right-hand side and a back-substitution.
//
// Frames. The target is first aligned rigidly to the template (Umeyama over
// the shared vertices), the gradients are imposed in the template's frame,
// and the result is rotated back: a rigid motion of the target moves the
// result rigidly.
//
// Translation and the still region. The energy fixes shape only, up to one
// translation per connected part. By default (Placement::kFixedVertices, as
// implementations used on blendshapes run it) the template's unmoved
// vertices of a frame hold the target's neutral positions as hard
// constraints: those displaced by at most `static_threshold_mm` in the
// template's frame (the back of the head, the neck), or the fixed list
// `anchor_vertices` when given; the system over the remaining vertices is
// factored per distinct set (cached). A part with no such vertex, and every
// part under Placement::kAnchorMean (Sumner and Popovic's unconstrained
// solve), is placed so that the mean displacement of its anchor vertices
// (the same set) equals the template's mean displacement there (rotated
// into the target frame); a part with fewer than three anchors uses all its
// vertices. Consequently, with either placement, a target equal to the
// template reproduces the template frame, and any affine motion of a part
// with no unmoved vertex transfers exactly where the target's triangles are
// parallel to the template's (Sumner's fourth vertex follows the deformed
// normal, not A, so out of the plane a shear is least squares); under
// kAnchorMean a similarity motion of the template transfers as the same
// similarity to any target.
//
// Bad input. Quads and n-gons are fan-triangulated. Triangles of (near) zero
// area in either neutral carry no gradient and are left out (counted in the
// summary); a vertex left in no triangle follows delta transfer. Non-manifold
// edges need no special care (every triangle is one term). Vertex-count
// mismatches, bad indices and non-finite coordinates are INVALID_ARGUMENT.
#ifndef NFDT_CORE_GEOMETRY_DEFORMATION_TRANSFER_H_
#define NFDT_CORE_GEOMETRY_DEFORMATION_TRANSFER_H_

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "Eigen/SparseCholesky"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace nfdt {

struct DeformationTransferOptions {
  // How each part's translation (and the still region) is fixed; see the
  // file comment.
  enum class Placement { kFixedVertices, kAnchorMean };
  Placement placement = Placement::kFixedVertices;
  // A triangle whose area is below this fraction of the mean triangle area
  // (in either neutral) is left out of the energy.
  double degenerate_area_fraction = 1e-10;
  // Template vertices displaced by at most this (mm) in a frame are that
  // frame's unmoved vertices: held (kFixedVertices) or anchors (kAnchorMean).
  double static_threshold_mm = 1e-3;
  // When non-empty, these vertices are the unmoved ones for every frame
  // instead.
  std::vector<int> anchor_vertices;
  // Threads for SolveFrames (<= 0: all hardware threads).
  int threads = 0;

  absl::Status Validate() const;
};

struct DeformationTransferSummary {
  int vertices = 0;
  int triangles = 0;               // after triangulation
  int degenerate_triangles = 0;    // left out
  int unconstrained_vertices = 0;  // in no kept triangle: delta transfer
  int parts = 0;                   // connected parts (one translation each)
  int system_nonzeros = 0;         // of the #V by #V system
  double factor_seconds = 0;
  std::string BriefReport() const;
};

class DeformationTransferSolver {
 public:
  // Factors the system for this template/target pair. Both neutrals must
  // have the same vertex count and faces (the template's faces are used).
  static absl::StatusOr<std::unique_ptr<DeformationTransferSolver>> Create(
      const Mesh& template_neutral, const Positions& target_neutral,
      const DeformationTransferOptions& options);

  // One template frame (#V by 3, mm) -> the target frame (#V by 3, mm).
  // Thread-safe: frames may be solved concurrently.
  absl::StatusOr<Positions> Solve(const Positions& template_frame) const;
  // All frames, in parallel over frames.
  absl::StatusOr<std::vector<Positions>> SolveFrames(
      const std::vector<Positions>& template_frames) const;

  const DeformationTransferSummary& summary() const { return summary_; }
  // The rigid rotation taking the target's frame to the template's; an
  // affine template motion x -> Ax + t transfers as R^T A R on the target.
  const Eigen::Matrix3d& target_to_template_rotation() const {
    return to_template_;
  }

 private:
  DeformationTransferSolver() = default;

  DeformationTransferOptions options_;
  DeformationTransferSummary summary_;
  Positions template_neutral_;   // #V by 3
  Positions target_neutral_;     // #V by 3, target frame
  Eigen::Matrix3d to_template_;  // rigid rotation target -> template
  Triangles triangles_;          // kept triangles, #T by 3
  // Per kept triangle: inverse of the template's edge matrix V (for Q) and
  // the target operator H (fourth vertex eliminated) mapping a row of Q to
  // the triangle's three corner contributions of the right-hand side.
  std::vector<Eigen::Matrix3d> template_inverse_;
  std::vector<Eigen::Matrix3d> target_operator_;
  using Factor = Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>>;
  // The frame's held vertices (kFixedVertices): its unmoved vertices in
  // parts that have any, in vertex order. Empty under kAnchorMean.
  std::vector<int> HeldVertices(const Positions& template_frame) const;
  // The factor of the system over the vertices neither held nor pinned
  // (`unknown` numbers them, -1 otherwise), cached per held set.
  absl::StatusOr<std::shared_ptr<const Factor>> FactorWithout(
      const std::vector<int>& held, std::vector<int>* unknown) const;
  // Per template frame: the unmoved-vertex test (threshold or list).
  bool IsUnmoved(const Positions& template_frame, int v) const;

  std::vector<int> unknown_of_vertex_;  // -1: pinned or unconstrained
  std::vector<int> part_of_vertex_;     // -1: unconstrained
  std::vector<int> pinned_of_part_;     // the vertex each part pins at 0
  std::vector<char> constrained_;       // vertex in a kept triangle
  std::vector<char> listed_;            // anchor_vertices as a mask
  int num_unknowns_ = 0;
  Factor ldlt_;  // every part pinned at one vertex (nothing held)
  // The #V by #V system over all vertices (rows of unconstrained ones
  // empty), for the held-vertex solves.
  Eigen::SparseMatrix<double> system_;
  mutable std::mutex cache_mutex_;
  mutable std::map<std::vector<int>, std::shared_ptr<const Factor>> cache_;
};

// One shot: factors and solves every frame.
absl::StatusOr<std::vector<Positions>> DeformationTransfer(
    const Mesh& template_neutral, const std::vector<Positions>& template_frames,
    const Positions& target_neutral,
    const DeformationTransferOptions& options = {},
    DeformationTransferSummary* summary = nullptr);

}  // namespace nfdt

#endif  // NFDT_CORE_GEOMETRY_DEFORMATION_TRANSFER_H_
