#include "core/datagen/projection.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>

#include "Eigen/SVD"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "ceres/ceres.h"
#include "core/base/status_macros.h"

namespace nfdt {
namespace {

using RowMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Clock = std::chrono::steady_clock;

// One patch's data, regularisation and temporal rows on its weights w (N):
//   [ sd R ; sr I ; st I ] w - [ sd c ; 0 ; st w_prev ].
class PatchCost : public ceres::CostFunction {
 public:
  PatchCost(const RowMatrix* r, Eigen::VectorXd c, double sd, double sr,
            double st, Eigen::VectorXd prev)
      : r_(r),
        c_(std::move(c)),
        sd_(sd),
        sr_(sr),
        st_(st),
        prev_(std::move(prev)) {
    n_ = static_cast<int>(r_->cols());
    rows_ = static_cast<int>(r_->rows());
    set_num_residuals(rows_ + (sr_ > 0 ? n_ : 0) + (st_ > 0 ? n_ : 0));
    mutable_parameter_block_sizes()->push_back(n_);
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    Eigen::Map<const Eigen::VectorXd> w(parameters[0], n_);
    Eigen::Map<Eigen::VectorXd> res(residuals, num_residuals());
    res.head(rows_) = sd_ * ((*r_) * w - c_);
    int at = rows_;
    if (sr_ > 0) {
      res.segment(at, n_) = sr_ * w;
      at += n_;
    }
    if (st_ > 0) res.segment(at, n_) = st_ * (w - prev_);
    if (jacobians != nullptr && jacobians[0] != nullptr) {
      Eigen::Map<RowMatrix> j(jacobians[0], num_residuals(), n_);
      j.topRows(rows_) = sd_ * (*r_);
      j.bottomRows(num_residuals() - rows_).setZero();
      for (int i = 0; i < n_; ++i) {
        if (sr_ > 0) j(rows_ + i, i) = sr_;
        if (st_ > 0) j(rows_ + (sr_ > 0 ? n_ : 0) + i, i) = st_;
      }
    }
    return true;
  }

 private:
  const RowMatrix* r_;
  Eigen::VectorXd c_;
  double sd_, sr_, st_;
  Eigen::VectorXd prev_;
  int n_ = 0, rows_ = 0;
};

// Agreement of two overlapping patches on their shared vertices:
//   s R [w_a; w_b], R = the factor of [D_a, -D_b] (PatchModel::Overlap). A
// patch without shapes has no parameter block and contributes no columns.
class OverlapCost : public ceres::CostFunction {
 public:
  OverlapCost(const RowMatrix* r, int na, int nb, double s)
      : r_(r), na_(na), nb_(nb), s_(s) {
    set_num_residuals(static_cast<int>(r_->rows()));
    if (na_ > 0) mutable_parameter_block_sizes()->push_back(na_);
    if (nb_ > 0) mutable_parameter_block_sizes()->push_back(nb_);
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    Eigen::VectorXd x(na_ + nb_);
    int block = 0;
    if (na_ > 0)
      x.head(na_) = Eigen::Map<const Eigen::VectorXd>(parameters[block++], na_);
    if (nb_ > 0)
      x.tail(nb_) = Eigen::Map<const Eigen::VectorXd>(parameters[block], nb_);
    Eigen::Map<Eigen::VectorXd>(residuals, num_residuals()) = s_ * ((*r_) * x);
    if (jacobians != nullptr) {
      block = 0;
      if (na_ > 0) {
        if (jacobians[block] != nullptr) {
          Eigen::Map<RowMatrix>(jacobians[block], num_residuals(), na_) =
              s_ * r_->leftCols(na_);
        }
        ++block;
      }
      if (nb_ > 0 && jacobians[block] != nullptr) {
        Eigen::Map<RowMatrix>(jacobians[block], num_residuals(), nb_) =
            s_ * r_->rightCols(nb_);
      }
    }
    return true;
  }

 private:
  const RowMatrix* r_;
  int na_, nb_;
  double s_;
};

absl::StatusOr<ceres::LinearSolverType> ParseLinearSolver(
    const std::string& name) {
  if (name == "sparse_normal_cholesky") return ceres::SPARSE_NORMAL_CHOLESKY;
  if (name == "dense_normal_cholesky") return ceres::DENSE_NORMAL_CHOLESKY;
  if (name == "dense_qr") return ceres::DENSE_QR;
  if (name == "cgnr") return ceres::CGNR;
  return absl::InvalidArgumentError(absl::StrCat(
      "ProjectionOptions.linear_solver '", name,
      "' is not one of sparse_normal_cholesky, dense_normal_cholesky, "
      "dense_qr, cgnr"));
}

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

}  // namespace

absl::Status ProjectionOptions::Validate() const {
  auto bad = [](const std::string& what) {
    return absl::InvalidArgumentError(absl::StrCat("ProjectionOptions.", what));
  };
  if (!(data_weight > 0)) return bad("data_weight must be > 0");
  if (!(consistency_weight >= 0)) return bad("consistency_weight must be >= 0");
  if (!(regularization >= 0)) return bad("regularization must be >= 0");
  if (!(temporal_weight >= 0)) return bad("temporal_weight must be >= 0");
  if (bounded && !(lower_bound < upper_bound)) {
    return bad(absl::StrCat("lower_bound (", lower_bound,
                            ") must be below upper_bound (", upper_bound, ")"));
  }
  if (!(stable_fraction > 0 && stable_fraction <= 1)) {
    return bad("stable_fraction must be in (0, 1]");
  }
  if (max_iterations < 1) return bad("max_iterations must be >= 1");
  if (rigid_refinements < 0) return bad("rigid_refinements must be >= 0");
  if (max_active_set_rounds < 0) {
    return bad("max_active_set_rounds must be >= 0");
  }
  if (!(function_tolerance >= 0 && gradient_tolerance >= 0 &&
        parameter_tolerance >= 0)) {
    return bad("tolerances must be >= 0");
  }
  return ParseLinearSolver(linear_solver).status();
}

std::string ProjectionSummary::BriefReport() const {
  return absl::StrFormat(
      "iterations %d, cost %.3g -> %.3g, residual %.3f mm (max %.3f), "
      "%d weights at bounds, %.1f ms%s",
      iterations, initial_cost, final_cost, residual_mm, max_residual_mm,
      weights_at_bounds, 1e3 * time_s,
      rigid_motion_removed
          ? absl::StrFormat(", rigid motion removed (%.2f deg, %.2f mm)",
                            rigid_rotation_deg, rigid_translation_mm)
          : std::string());
}

double RigidMotion::angle_deg() const {
  const double c = std::clamp((rotation.trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
}

Positions RigidMotion::Apply(const Positions& p) const {
  Positions out =
      (p * rotation.transpose()).rowwise() + translation.transpose();
  return out;
}

RigidMotion FitRigidMotion(const Positions& from, const Positions& to,
                           const std::vector<int>& vertices) {
  std::vector<int> idx = vertices;
  if (idx.empty()) {
    idx.resize(from.rows());
    std::iota(idx.begin(), idx.end(), 0);
  }
  Eigen::Vector3d cf = Eigen::Vector3d::Zero(), ct = Eigen::Vector3d::Zero();
  for (int v : idx) {
    cf += from.row(v).transpose();
    ct += to.row(v).transpose();
  }
  cf /= idx.size();
  ct /= idx.size();
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (int v : idx) {
    h += (from.row(v).transpose() - cf) *
         (to.row(v).transpose() - ct).transpose();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(
      h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) {
    d(2, 2) = -1;
  }
  RigidMotion m;
  m.rotation = svd.matrixV() * d * svd.matrixU().transpose();
  m.translation = ct - m.rotation * cf;
  return m;
}

std::vector<int> StableVertices(const PatchModel& model, double fraction) {
  const Eigen::VectorXd motion = model.RigMotion();
  const int nv = model.num_vertices();
  std::vector<int> order(nv);
  std::iota(order.begin(), order.end(), 0);
  const int keep =
      std::min(nv, std::max(3, static_cast<int>(std::ceil(fraction * nv))));
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return motion[a] < motion[b]; });
  order.resize(keep);
  std::sort(order.begin(), order.end());
  return order;
}

double MeanVertexError(const Positions& a, const Positions& b) {
  if (a.rows() == 0) return 0;
  return (a - b).rowwise().norm().mean();
}

absl::StatusOr<PatchProjector> PatchProjector::Create(
    const PatchModel* model, const ProjectionOptions& options) {
  if (model == nullptr) {
    return absl::InvalidArgumentError("PatchProjector needs a model");
  }
  NFDT_RETURN_IF_ERROR(options.Validate());
  PatchProjector p;
  p.model_ = model;
  p.options_ = options;
  p.stable_vertices_ = StableVertices(*model, options.stable_fraction);
  return p;
}

absl::StatusOr<ProjectionResult> PatchProjector::ProjectEstimate(
    const Positions& estimate, const PatchWeights* previous) const {
  const auto start = Clock::now();
  const PatchModel& m = *model_;
  const int nv = m.num_vertices(), k = m.num_patches(), n = m.num_shapes();
  if (estimate.rows() != nv) {
    return absl::InvalidArgumentError(absl::StrCat(
        "estimate has ", estimate.rows(), " vertices, the template ", nv));
  }
  if (previous != nullptr && (previous->rows() != k || previous->cols() != n)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "previous weights are ", previous->rows(), " by ", previous->cols(),
        ", the model has ", k, " patches by ", n, " shapes"));
  }
  ProjectionResult result;
  result.estimate = estimate;
  result.weights = PatchWeights::Zero(k, n);
  if (previous != nullptr) result.weights = *previous;
  if (options_.bounded) {
    result.weights = result.weights.cwiseMax(options_.lower_bound)
                         .cwiseMin(options_.upper_bound);
  }

  const double sd = std::sqrt(options_.data_weight);
  const double sr = std::sqrt(options_.regularization);
  const double st =
      previous != nullptr ? std::sqrt(options_.temporal_weight) : 0;
  const double sc = std::sqrt(options_.consistency_weight);
  const double lo = options_.lower_bound, hi = options_.upper_bound;

  // Unknowns: per patch, its weights over its own shapes (PatchModel::Patch).
  std::vector<Eigen::VectorXd> w(k), c(k), prev(k);
  int num_free = 0;
  for (int p = 0; p < k; ++p) {
    const PatchModel::Patch& patch = m.patches()[p];
    const int np = static_cast<int>(patch.shapes.size());
    // b = T~ - T0 on the patch, reduced to c = Q^T b.
    Eigen::VectorXd b(3 * patch.vertices.size());
    for (size_t i = 0; i < patch.vertices.size(); ++i) {
      const int v = patch.vertices[i];
      b.segment<3>(3 * i) = (estimate.row(v) - m.neutral().row(v)).transpose();
    }
    c[p] = patch.Qt * b;
    w[p].resize(np);
    prev[p] = Eigen::VectorXd::Zero(np);
    for (int j = 0; j < np; ++j) {
      w[p][j] = result.weights(p, patch.shapes[j]);
      if (previous != nullptr) prev[p][j] = (*previous)(p, patch.shapes[j]);
    }
    num_free += np;
  }

  // Half the energy and its gradient at w (the cost Ceres reports).
  auto energy = [&](std::vector<Eigen::VectorXd>* gradient) {
    double cost = 0;
    if (gradient != nullptr) gradient->assign(k, Eigen::VectorXd());
    for (int p = 0; p < k; ++p) {
      const RowMatrix& r = m.patches()[p].R;
      const Eigen::VectorXd e = r * w[p] - c[p];
      cost += sd * sd * e.squaredNorm() + sr * sr * w[p].squaredNorm() +
              st * st * (w[p] - prev[p]).squaredNorm();
      if (gradient != nullptr) {
        (*gradient)[p] = sd * sd * (r.transpose() * e) + sr * sr * w[p] +
                         st * st * (w[p] - prev[p]);
      }
    }
    for (const PatchModel::Overlap& o : m.overlaps()) {
      const int na = static_cast<int>(w[o.a].size());
      const int nb = static_cast<int>(w[o.b].size());
      if (na + nb == 0 || sc == 0) continue;
      Eigen::VectorXd x(na + nb);
      x << w[o.a], w[o.b];
      const Eigen::VectorXd e = o.R * x;
      cost += sc * sc * e.squaredNorm();
      if (gradient != nullptr) {
        const Eigen::VectorXd g = sc * sc * (o.R.transpose() * e);
        (*gradient)[o.a] += g.head(na);
        (*gradient)[o.b] += g.tail(nb);
      }
    }
    return 0.5 * cost;
  };

  ceres::Solver::Options so;
  so.linear_solver_type = *ParseLinearSolver(options_.linear_solver);
  so.minimizer_type = ceres::TRUST_REGION;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  // The problem is linear: a huge initial radius makes the first step the
  // Gauss-Newton solution, so a solve on a fixed active set takes one step.
  so.initial_trust_region_radius = 1e12;
  so.max_num_iterations = options_.max_iterations;
  so.function_tolerance = options_.function_tolerance;
  so.gradient_tolerance = options_.gradient_tolerance;
  so.parameter_tolerance = options_.parameter_tolerance;
  so.num_threads = 1;  // samples run in parallel; one thread each
  // Eigen's sparse Cholesky, not SuiteSparse's: CHOLMOD calls the system BLAS
  // for its small supernodes, and a multi-threaded BLAS (OpenBLAS) called
  // from several sample threads at once spends its time spawning and locking
  // (a 4-subject datagen: 23 s against 7 s here, the same T* to the bit).
  if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE))
    so.sparse_linear_algebra_library_type = ceres::EIGEN_SPARSE;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;

  // state: 0 free, -1 held at the lower bound, +1 at the upper bound.
  std::vector<std::vector<int>> state(k);
  for (int p = 0; p < k; ++p) state[p].assign(w[p].size(), 0);

  // One Ceres solve: free weights move, held ones stay (SubsetManifold);
  // `with_bounds` hands the box to Ceres' own bounded trust region instead.
  int iterations = 0;
  std::string message;
  auto solve = [&](bool with_bounds) -> absl::Status {
    ceres::Problem problem;
    int movable = 0;
    for (int p = 0; p < k; ++p) {
      const int np = static_cast<int>(w[p].size());
      if (np == 0) continue;
      problem.AddResidualBlock(
          new PatchCost(&m.patches()[p].R, c[p], sd, sr, st, prev[p]), nullptr,
          w[p].data());
      std::vector<int> held;
      for (int j = 0; j < np; ++j) {
        if (state[p][j] != 0) held.push_back(j);
      }
      if (static_cast<int>(held.size()) == np) {
        problem.SetParameterBlockConstant(w[p].data());
        continue;
      }
      movable += np - static_cast<int>(held.size());
      if (!held.empty()) {
        problem.SetManifold(w[p].data(), new ceres::SubsetManifold(np, held));
      }
      if (with_bounds) {
        for (int j = 0; j < np; ++j) {
          problem.SetParameterLowerBound(w[p].data(), j, lo);
          problem.SetParameterUpperBound(w[p].data(), j, hi);
        }
      }
    }
    if (movable == 0) return absl::OkStatus();
    if (sc > 0) {
      for (const PatchModel::Overlap& o : m.overlaps()) {
        const int na = static_cast<int>(w[o.a].size());
        const int nb = static_cast<int>(w[o.b].size());
        if (na + nb == 0) continue;
        std::vector<double*> blocks;
        if (na > 0) blocks.push_back(w[o.a].data());
        if (nb > 0) blocks.push_back(w[o.b].data());
        problem.AddResidualBlock(new OverlapCost(&o.R, na, nb, sc), nullptr,
                                 blocks);
      }
    }
    ceres::Solver::Summary cs;
    ceres::Solve(so, &problem, &cs);
    iterations += static_cast<int>(cs.iterations.size()) - 1;
    if (cs.termination_type == ceres::FAILURE) {
      // The one-step Gauss-Newton radius can meet a nearly singular active
      // set (seen on 1 sample in 19,200 of the default world: "consecutive
      // invalid steps"). Ceres keeps the last valid point; finish from there
      // with an ordinary trust region before giving up on the sample.
      ceres::Solver::Options careful = so;
      careful.initial_trust_region_radius = 1e4;
      careful.max_num_consecutive_invalid_steps = 50;
      ceres::Solve(careful, &problem, &cs);
      iterations += static_cast<int>(cs.iterations.size()) - 1;
    }
    message = cs.message;
    if (cs.termination_type == ceres::FAILURE) {
      return absl::InternalError(
          absl::StrCat("projection solve failed: ", cs.message));
    }
    return absl::OkStatus();
  };

  ProjectionSummary& s = result.summary;
  s.initial_cost = energy(nullptr);
  if (num_free > 0 && !options_.bounded) {
    NFDT_RETURN_IF_ERROR(solve(false));
    s.termination = absl::StrCat("unbounded linear solve: ", message);
  } else if (num_free > 0) {
    // Active set on the box by block principal pivoting (Judice & Pires):
    // solve on the free weights with the held ones at their bounds; the
    // infeasible are free weights outside the box and held ones whose
    // gradient points inside; exchange them all while their number drops
    // (allowing 3 failures), else one at a time (Murty's rule, finite).
    // Each round is one linear Ceres solve. Should the round cap be hit,
    // Ceres' bounded trust region finishes from the last point.
    const double eps = 1e-9 * (hi - lo);
    bool converged = false;
    int rounds = 0;
    size_t best = std::numeric_limits<size_t>::max();
    int chances = 3;
    std::vector<std::pair<int, int>> infeasible;
    for (; rounds < options_.max_active_set_rounds && !converged; ++rounds) {
      NFDT_RETURN_IF_ERROR(solve(false));
      std::vector<Eigen::VectorXd> g;
      energy(&g);
      double scale = 0;
      for (const Eigen::VectorXd& gp : g) {
        if (gp.size() > 0) scale = std::max(scale, gp.cwiseAbs().maxCoeff());
      }
      const double gtol = 1e-9 * (1.0 + scale) + 1e-12;
      infeasible.clear();
      for (int p = 0; p < k; ++p) {
        for (int j = 0; j < w[p].size(); ++j) {
          const int held = state[p][j];
          if ((held == 0 && (w[p][j] < lo - eps || w[p][j] > hi + eps)) ||
              (held < 0 && g[p][j] < -gtol) || (held > 0 && g[p][j] > gtol)) {
            infeasible.push_back({p, j});
          }
        }
      }
      if (infeasible.empty()) {
        converged = true;
        break;
      }
      if (infeasible.size() < best) {
        best = infeasible.size();
        chances = 3;
      } else if (chances > 0) {
        --chances;
      } else {
        infeasible.erase(infeasible.begin(), infeasible.end() - 1);
      }
      for (auto [p, j] : infeasible) {
        if (state[p][j] != 0) {
          state[p][j] = 0;
        } else {
          state[p][j] = w[p][j] < lo ? -1 : 1;
          w[p][j] = w[p][j] < lo ? lo : hi;
        }
      }
    }
    if (converged) ++rounds;
    for (int p = 0; p < k; ++p) w[p] = w[p].cwiseMax(lo).cwiseMin(hi);
    if (converged) {
      s.termination = absl::StrCat("active set converged in ", rounds,
                                   " rounds (last solve: ", message, ")");
    } else {
      for (auto& st_p : state) std::fill(st_p.begin(), st_p.end(), 0);
      NFDT_RETURN_IF_ERROR(solve(true));
      s.termination = absl::StrCat("active set did not settle in ", rounds,
                                   " rounds; bounded trust region: ", message);
    }
    s.active_set_rounds = rounds;
  }
  s.iterations = iterations;
  s.final_cost = energy(nullptr);
  for (int p = 0; p < k; ++p) {
    const PatchModel::Patch& patch = m.patches()[p];
    result.weights.row(p).setZero();
    for (size_t j = 0; j < patch.shapes.size(); ++j) {
      result.weights(p, patch.shapes[j]) = w[p][j];
    }
  }
  result.template_expression = m.Evaluate(result.weights);
  const Eigen::VectorXd r =
      (result.template_expression - estimate).rowwise().norm();
  s.residual_mm = r.mean();
  s.max_residual_mm = r.maxCoeff();
  if (options_.bounded) {
    const double eps = 1e-9 * (hi - lo);
    for (const Eigen::VectorXd& wp : w) {
      s.weights_at_bounds += static_cast<int>(
          ((wp.array() <= lo + eps) || (wp.array() >= hi - eps)).count());
    }
  }
  s.time_s = Seconds(start);
  return result;
}

absl::StatusOr<ProjectionResult> PatchProjector::Project(
    const Positions& subject_neutral, const Positions& subject_expression,
    const PatchWeights* previous) const {
  const auto start = Clock::now();
  const int nv = model_->num_vertices();
  if (subject_neutral.rows() != nv || subject_expression.rows() != nv) {
    return absl::InvalidArgumentError(absl::StrCat(
        "subject neutral/expression have ", subject_neutral.rows(), "/",
        subject_expression.rows(), " vertices, the template ", nv));
  }
  RigidMotion motion;
  if (options_.remove_rigid_motion) {
    motion =
        FitRigidMotion(subject_expression, subject_neutral, stable_vertices_);
  }
  Positions aligned = options_.remove_rigid_motion
                          ? motion.Apply(subject_expression)
                          : subject_expression;
  Positions estimate = model_->neutral() + (aligned - subject_neutral);
  NFDT_ASSIGN_OR_RETURN(ProjectionResult result,
                        ProjectEstimate(estimate, previous));
  // Stable vertices still move a little with the expression, which biases
  // the first fit. Refine: the projection explains the expression, so the
  // capture is re-aligned on every vertex to the subject neutral plus the
  // projected displacement, and projected again.
  for (int round = 0;
       options_.remove_rigid_motion && round < options_.rigid_refinements;
       ++round) {
    const Positions predicted =
        subject_neutral + (result.template_expression - model_->neutral());
    motion = FitRigidMotion(subject_expression, predicted, {});
    aligned = motion.Apply(subject_expression);
    estimate = model_->neutral() + (aligned - subject_neutral);
    const int iterations = result.summary.iterations;
    NFDT_ASSIGN_OR_RETURN(result, ProjectEstimate(estimate, previous));
    result.summary.iterations += iterations;
  }
  result.subject_expression = std::move(aligned);
  result.rigid_motion = motion;
  result.summary.rigid_motion_removed = options_.remove_rigid_motion;
  result.summary.rigid_rotation_deg = motion.angle_deg();
  result.summary.rigid_translation_mm = motion.translation.norm();
  result.summary.time_s = Seconds(start);
  return result;
}

absl::StatusOr<std::vector<ProjectionResult>> PatchProjector::ProjectSequence(
    const Positions& subject_neutral,
    const std::vector<Positions>& frames) const {
  std::vector<ProjectionResult> out;
  out.reserve(frames.size());
  for (size_t f = 0; f < frames.size(); ++f) {
    const PatchWeights* previous =
        (options_.temporal_weight > 0 && f > 0) ? &out.back().weights : nullptr;
    absl::StatusOr<ProjectionResult> r =
        Project(subject_neutral, frames[f], previous);
    if (!r.ok()) {
      return absl::Status(
          r.status().code(),
          absl::StrCat("frame ", f, ": ", r.status().message()));
    }
    out.push_back(*std::move(r));
  }
  return out;
}

}  // namespace nfdt
