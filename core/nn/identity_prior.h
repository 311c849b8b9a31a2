// The identity prior: the closed-form part of a model, fitted by the trainer
// before gradient descent and applied ahead of the network (ModelConfig::
// identity_prior). LibTorch-free (Eigen).
//
// A person's way of moving is, to first order, a per-vertex linear map of
// the template's motion whose coefficients depend on the person's face:
//
//   S - S0 = d + A_v(z) d,   d = T - T0 at template vertex v (mm),
//   A_v(z) = M_v0 + sum_k z_k M_vk   (3 by 3 each),
//   z = whitened coordinates of S0 - T0 on the training people's first K
//       principal components (z_k = <S0 - T0 - mean, u_k> / sd_k).
//
// The M_vk are fitted in closed form (ridge regression per vertex over every
// training sample); the network then learns only what this misses. Measured
// on the synthetic world before it went in (400 training people, K = 64):
// this map alone predicts held-out people's static expressions at 0.70 of
// delta transfer's error and sequences at 0.60, where the network with a
// pooled identity code reached 0.81 / 0.72 (models/README.md).
//
// A target of another topology gets z by least squares through its
// correspondence (its offsets along the template's normal against the
// principal components interpolated at its vertices) and A by interpolating
// the template vertices' maps.
#ifndef NFDT_CORE_NN_IDENTITY_PRIOR_H_
#define NFDT_CORE_NN_IDENTITY_PRIOR_H_

#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "core/geometry/correspondence.h"
#include "core/geometry/mesh.h"

namespace nfdt::nn {

// One 3 by 3 map per row (row-major: row c, column a multiplies d_a into
// the output's c), #rows by 9.
using VertexMaps = Eigen::Matrix<float, Eigen::Dynamic, 9, Eigen::RowMajor>;
using RowMatrixF =
    Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct IdentityPriorOptions {
  int rank = 64;  // K principal components of the training neutrals
  // Ridge penalty on the maps, mm^2 per training sample (the fit minimises
  // the mean over samples of |S - S0 - d - A d|^2 plus this times |M|^2).
  double ridge_mm2 = 0.01;
  int threads = 0;  // 0: all cores

  absl::Status Validate() const;
};

// What the fit sees: every training person's neutral on the template
// topology, and samples (a person, the template side T, the person's
// expression S), all #V by 3 millimetres. Pointers must outlive the fit.
struct IdentityPriorData {
  PositionsF template_neutral;
  std::vector<const PositionsF*> neutrals;  // per person, S0
  struct Sample {
    int person = 0;
    const PositionsF* template_side = nullptr;  // T
    const PositionsF* expression = nullptr;     // S
  };
  std::vector<Sample> samples;
};

struct IdentityPriorSummary {
  int people = 0, samples = 0, vertices = 0, rank = 0;
  double explained_variance = 0;  // of the neutrals' offsets, by K components
  // Mean per-vertex error over the fit's samples, millimetres: delta
  // transfer's (S - S0 against d) and the prior's.
  double delta_error_mm = 0;
  double prior_error_mm = 0;
  double seconds = 0;
};

// IdentityPrior::FitPlacement's prior on a delivered target's placement.
struct PlacementPrior {
  double shift_sd_mm = 1;  // per axis; 0: the shift is free
  double turn_sd_deg = 0;  // per axis of the rotation vector; 0: no turn
  int rounds = 3;          // Gauss-Newton rounds of the linearised turn
};

// Where FitPlacement moves a delivered target's tokens (template frame):
// x -> turn * (x - pivot) + pivot + shift.
struct PlacementCorrection {
  Eigen::Matrix3d turn = Eigen::Matrix3d::Identity();
  Eigen::RowVector3d pivot = Eigen::RowVector3d::Zero();  // mm
  Eigen::RowVector3d shift = Eigen::RowVector3d::Zero();  // mm
};

struct IdentityPrior {
  Eigen::VectorXf mean;   // 3V: mean training offset S0 - T0, mm
  RowMatrixF directions;  // K by 3V, orthonormal rows
  Eigen::VectorXf sd;     // K: standard deviation along each, mm
  RowMatrixF maps;        // V by (K + 1) * 9: M_v0, M_v1 ... row-major
  // Variance per coordinate of what K components leave of a training
  // offset, mm^2: the least squares of another topology's code weighs its
  // fit against the prior z ~ N(0, 1) with it.
  float residual_mm2 = 1;

  int rank() const { return static_cast<int>(directions.rows()); }
  int vertices() const { return static_cast<int>(maps.rows()); }
  bool empty() const { return maps.rows() == 0; }
  // INVALID_ARGUMENT naming the part whose shape or values are wrong
  // (`vertices`: the template's count, `rank`: the config's).
  absl::Status Validate(int vertices, int rank) const;

  // z of a neutral given at the template's vertices: offsets = S0 - T0,
  // #V by 3 mm.
  Eigen::VectorXf Code(const PositionsF& offsets) const;
  // z of a neutral of another topology: offsets (S0 - T0 at its tokens,
  // template frame, #tokens by 3 mm), their correspondence rows (one per
  // token; only tokens of coverage 1 take part) and the template neutral
  // (#V by 3 mm,
  // for its normals). A closest-point correspondence slides along the
  // surface, so only each offset's component along the template's normal
  // is fitted (its tangential part measured 1-3 mm^2 of misfit per
  // coordinate on the synthetic world's irregular tessellation, the normal
  // part 0.1); the components couple normal and tangential parts, so z
  // still gives both. Least squares against the prior z ~ N(0, 1), the
  // noise taken from a first fit's residual (see the .cc).
  // INVALID_ARGUMENT on mismatched rows.
  absl::StatusOr<Eigen::VectorXf> CodeThrough(
      const Correspondence& correspondence, const Positions& offsets,
      const Positions& template_neutral) const;
  // A delivered target's placement refined against the prior's model of
  // neutrals: a shift t and a turn R about the tokens' mean c (template
  // frame) fitted together with the code z, as CodeThrough fits z alone, to
  // the tokens moved to R (p - c) + c + t, where p = the template at the
  // tokens + `offsets` (the target's tokens placed in the template frame
  // less the template there, #tokens by 3 mm): the offsets along the
  // template's normal that the model puts there for z, z against N(0, 1),
  // over the tokens of coverage 1 (the template's face, not a real head's
  // neck or scalp past it). The alignment of two different faces leaves
  // the target a millimetre or so and a fraction of a degree from where
  // every training person stood; this puts it back. A head far from the
  // people the prior was fitted on (a real one, for a prior of the
  // synthetic world) asks for tens of millimetres when t is free: the
  // prior on the placement keeps it to what a misplacement is. `code` gets
  // z when given. INVALID_ARGUMENT on mismatched rows or bad priors.
  absl::StatusOr<PlacementCorrection> FitPlacement(
      const Correspondence& correspondence, const Positions& offsets,
      const Positions& template_neutral, const PlacementPrior& prior,
      Eigen::VectorXf* code) const;
  // A_v(z) at every template vertex, #V by 9.
  VertexMaps Maps(const Eigen::VectorXf& code) const;

  static absl::StatusOr<IdentityPrior> Fit(const IdentityPriorData& data,
                                           const IdentityPriorOptions& options,
                                           IdentityPriorSummary* summary);
};

// d + A d per row: the prior's target displacement, #N by 3 mm, from the
// template displacement (#N by 3 mm) and the maps at the same rows.
template <typename Derived>
PositionsF PriorDisplacement(const Eigen::MatrixBase<Derived>& displacement,
                             const VertexMaps& maps) {
  const Eigen::Index n = displacement.rows();
  PositionsF out(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    const float d[3] = {static_cast<float>(displacement(i, 0)),
                        static_cast<float>(displacement(i, 1)),
                        static_cast<float>(displacement(i, 2))};
    for (int c = 0; c < 3; ++c)
      out(i, c) = d[c] + maps(i, 3 * c) * d[0] + maps(i, 3 * c + 1) * d[1] +
                  maps(i, 3 * c + 2) * d[2];
  }
  return out;
}

}  // namespace nfdt::nn

#endif  // NFDT_CORE_NN_IDENTITY_PRIOR_H_
