#include "core/geometry/deformation_transfer.h"

#include <chrono>
#include <cmath>
#include <numeric>

#include "Eigen/Geometry"
#include "Eigen/LU"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/parallel.h"
#include "core/base/status_macros.h"
#include "core/geometry/correspondence.h"

namespace nfdt {
namespace {

// Edge matrix [v2 - v1, v3 - v1, v4 - v1] with the fourth vertex along the
// normal, scaled by 1/sqrt(|n|) so the frame's third axis has length
// proportional to the triangle's size (Sumner and Popovic, eq. 1).
Eigen::Matrix3d EdgeMatrix(const Positions& p, int a, int b, int c) {
  const Eigen::Vector3d v1 = p.row(a).transpose();
  const Eigen::Vector3d e1 = p.row(b).transpose() - v1;
  const Eigen::Vector3d e2 = p.row(c).transpose() - v1;
  const Eigen::Vector3d n = e1.cross(e2);
  Eigen::Matrix3d m;
  m.col(0) = e1;
  m.col(1) = e2;
  m.col(2) = n / std::sqrt(n.norm());
  return m;
}

double TriangleArea(const Positions& p, int a, int b, int c) {
  return 0.5 * (p.row(b) - p.row(a)).cross(p.row(c) - p.row(a)).norm();
}

int FindRoot(std::vector<int>& parent, int x) {
  while (parent[x] != x) {
    parent[x] = parent[parent[x]];
    x = parent[x];
  }
  return x;
}

absl::Status CheckFrame(const Positions& frame, int vertices, int index) {
  if (frame.rows() != vertices) {
    return absl::InvalidArgumentError(
        absl::StrCat("deformation transfer: template frame ", index, " has ",
                     frame.rows(), " vertices, the template ", vertices));
  }
  const auto bad = FindNonFinite(frame);
  if (bad.first >= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("deformation transfer: template frame ", index, " vertex ",
                     bad.first, " has a non-finite coordinate"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status DeformationTransferOptions::Validate() const {
  if (!(degenerate_area_fraction >= 0 && degenerate_area_fraction < 1)) {
    return absl::InvalidArgumentError(
        "deformation transfer: degenerate_area_fraction must be in [0, 1)");
  }
  if (!(static_threshold_mm >= 0) || !std::isfinite(static_threshold_mm)) {
    return absl::InvalidArgumentError(
        "deformation transfer: static_threshold_mm must be finite and >= 0");
  }
  return absl::OkStatus();
}

std::string DeformationTransferSummary::BriefReport() const {
  return absl::StrFormat(
      "deformation transfer: %d vertices, %d triangles (%d degenerate left "
      "out), %d parts, %d unconstrained vertices, %d non-zeros, factored in "
      "%.3f s",
      vertices, triangles, degenerate_triangles, parts, unconstrained_vertices,
      system_nonzeros, factor_seconds);
}

absl::StatusOr<std::unique_ptr<DeformationTransferSolver>>
DeformationTransferSolver::Create(const Mesh& template_neutral,
                                  const Positions& target_neutral,
                                  const DeformationTransferOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  NFDT_RETURN_IF_ERROR(options.Validate());
  if (absl::Status s = template_neutral.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("deformation transfer: template neutral: ", s.message()));
  }
  const int nv = template_neutral.num_vertices();
  if (target_neutral.rows() != nv) {
    return absl::InvalidArgumentError(
        absl::StrCat("deformation transfer: target neutral has ",
                     target_neutral.rows(), " vertices, the template ", nv,
                     " (deformation transfer needs the same topology)"));
  }
  const auto bad = FindNonFinite(target_neutral);
  if (bad.first >= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("deformation transfer: target neutral vertex ", bad.first,
                     " has a non-finite coordinate"));
  }
  for (int a : options.anchor_vertices) {
    if (a < 0 || a >= nv) {
      return absl::InvalidArgumentError(absl::StrCat(
          "deformation transfer: anchor vertex ", a, " out of range"));
    }
  }
  std::unique_ptr<DeformationTransferSolver> solver(
      new DeformationTransferSolver());
  DeformationTransferSolver& s = *solver;
  s.options_ = options;
  if (!options.anchor_vertices.empty()) {
    s.listed_.assign(nv, 0);
    for (int a : options.anchor_vertices) s.listed_[a] = 1;
  }
  s.template_neutral_ = template_neutral.positions;
  s.target_neutral_ = target_neutral;
  s.summary_.vertices = nv;

  // Rigid alignment target -> template over the shared vertices.
  s.to_template_.setIdentity();
  if (nv >= 3) {
    absl::StatusOr<Similarity> fit = FitSimilarity(
        target_neutral, template_neutral.positions, {}, /*with_scale=*/false);
    if (fit.ok()) s.to_template_ = fit->rotation;
  }
  const Positions aligned = target_neutral * s.to_template_.transpose();

  const Triangles all = Triangulate(template_neutral.faces);
  s.summary_.triangles = static_cast<int>(all.rows());
  double mean_tmpl = 0, mean_tgt = 0;
  std::vector<double> area_tmpl(all.rows()), area_tgt(all.rows());
  for (int t = 0; t < all.rows(); ++t) {
    area_tmpl[t] = TriangleArea(template_neutral.positions, all(t, 0),
                                all(t, 1), all(t, 2));
    area_tgt[t] = TriangleArea(aligned, all(t, 0), all(t, 1), all(t, 2));
    mean_tmpl += area_tmpl[t];
    mean_tgt += area_tgt[t];
  }
  if (all.rows() > 0) {
    mean_tmpl /= all.rows();
    mean_tgt /= all.rows();
  }
  std::vector<int> kept;
  for (int t = 0; t < all.rows(); ++t) {
    if (area_tmpl[t] > options.degenerate_area_fraction * mean_tmpl &&
        area_tgt[t] > options.degenerate_area_fraction * mean_tgt &&
        area_tmpl[t] > 0 && area_tgt[t] > 0) {
      kept.push_back(t);
    }
  }
  s.summary_.degenerate_triangles =
      static_cast<int>(all.rows()) - static_cast<int>(kept.size());
  s.triangles_.resize(kept.size(), 3);
  for (size_t j = 0; j < kept.size(); ++j)
    s.triangles_.row(j) = all.row(kept[j]);
  const int nt = static_cast<int>(kept.size());

  // Parts over kept triangles; one pinned vertex (value 0) per part.
  std::vector<int> parent(nv);
  std::iota(parent.begin(), parent.end(), 0);
  s.constrained_.assign(nv, 0);
  for (int j = 0; j < nt; ++j) {
    for (int k = 0; k < 3; ++k) s.constrained_[s.triangles_(j, k)] = 1;
    const int r0 = FindRoot(parent, s.triangles_(j, 0));
    for (int k = 1; k < 3; ++k) {
      const int rk = FindRoot(parent, s.triangles_(j, k));
      if (rk != r0) parent[rk] = r0;
    }
  }
  s.part_of_vertex_.assign(nv, -1);
  s.unknown_of_vertex_.assign(nv, -1);
  std::vector<int> part_of_root(nv, -1);
  int parts = 0;
  for (int v = 0; v < nv; ++v) {
    if (!s.constrained_[v]) {
      ++s.summary_.unconstrained_vertices;
      continue;
    }
    const int r = FindRoot(parent, v);
    if (part_of_root[r] < 0) {
      part_of_root[r] = parts++;  // first vertex of a part is pinned
      s.part_of_vertex_[v] = part_of_root[r];
      s.pinned_of_part_.push_back(v);
      continue;
    }
    s.part_of_vertex_[v] = part_of_root[r];
    s.unknown_of_vertex_[v] = s.num_unknowns_++;
  }
  s.summary_.parts = parts;

  // Per-triangle operators and the Schur-complemented system.
  Eigen::Matrix<double, 3, 4> d;
  d << -1, 1, 0, 0, -1, 0, 1, 0, -1, 0, 0, 1;
  s.template_inverse_.resize(nt);
  s.target_operator_.resize(nt);
  std::vector<Eigen::Triplet<double>> entries, all_entries;
  entries.reserve(static_cast<size_t>(nt) * 9);
  all_entries.reserve(static_cast<size_t>(nt) * 9);
  for (int j = 0; j < nt; ++j) {
    const int a = s.triangles_(j, 0), b = s.triangles_(j, 1),
              c = s.triangles_(j, 2);
    const Eigen::Matrix3d v = EdgeMatrix(template_neutral.positions, a, b, c);
    const Eigen::Matrix3d w = EdgeMatrix(aligned, a, b, c);
    s.template_inverse_[j] = v.inverse();
    const Eigen::Matrix<double, 3, 4> g = w.inverse().transpose() * d;
    const Eigen::Matrix4d m = g.transpose() * g;
    const double m44 = m(3, 3);
    const Eigen::Matrix3d local =
        m.topLeftCorner<3, 3>() -
        m.topRightCorner<3, 1>() * m.bottomLeftCorner<1, 3>() / m44;
    // Right-hand side map: local rhs (3 corners) = H q with q a row of Q.
    Eigen::Matrix<double, 3, 4> elim = Eigen::Matrix<double, 3, 4>::Zero();
    elim.leftCols<3>().setIdentity();
    elim.col(3) = -m.topRightCorner<3, 1>() / m44;
    s.target_operator_[j] = elim * g.transpose();
    const int corner[3] = {a, b, c};
    for (int p = 0; p < 3; ++p) {
      for (int q = 0; q < 3; ++q)
        all_entries.emplace_back(corner[p], corner[q], local(p, q));
      const int up = s.unknown_of_vertex_[corner[p]];
      if (up < 0) continue;
      for (int q = 0; q < 3; ++q) {
        const int uq = s.unknown_of_vertex_[corner[q]];
        if (uq < 0) continue;
        entries.emplace_back(up, uq, local(p, q));
      }
    }
  }
  s.system_.resize(nv, nv);
  s.system_.setFromTriplets(all_entries.begin(), all_entries.end());
  if (s.num_unknowns_ > 0) {
    Eigen::SparseMatrix<double> system(s.num_unknowns_, s.num_unknowns_);
    system.setFromTriplets(entries.begin(), entries.end());
    s.summary_.system_nonzeros = static_cast<int>(system.nonZeros());
    s.ldlt_.compute(system);
    if (s.ldlt_.info() != Eigen::Success) {
      return absl::InvalidArgumentError(
          "deformation transfer: the system could not be factored (target "
          "neutral too degenerate)");
    }
  }
  s.summary_.factor_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  return solver;
}

bool DeformationTransferSolver::IsUnmoved(const Positions& template_frame,
                                          int v) const {
  if (!listed_.empty()) return listed_[v] != 0;
  const double thr = options_.static_threshold_mm;
  return (template_frame.row(v) - template_neutral_.row(v)).squaredNorm() <=
         thr * thr;
}

std::vector<int> DeformationTransferSolver::HeldVertices(
    const Positions& template_frame) const {
  std::vector<int> held;
  if (options_.placement !=
      DeformationTransferOptions::Placement::kFixedVertices)
    return held;
  const int nv = static_cast<int>(template_neutral_.rows());
  for (int v = 0; v < nv; ++v) {
    if (part_of_vertex_[v] >= 0 && IsUnmoved(template_frame, v))
      held.push_back(v);
  }
  return held;
}

absl::StatusOr<std::shared_ptr<const DeformationTransferSolver::Factor>>
DeformationTransferSolver::FactorWithout(const std::vector<int>& held,
                                         std::vector<int>* unknown) const {
  const int nv = static_cast<int>(template_neutral_.rows());
  std::vector<char> part_held(pinned_of_part_.size(), 0);
  std::vector<char> is_held(nv, 0);
  for (int v : held) {
    is_held[v] = 1;
    part_held[part_of_vertex_[v]] = 1;
  }
  unknown->assign(nv, -1);
  int count = 0;
  for (int v = 0; v < nv; ++v) {
    const int p = part_of_vertex_[v];
    if (p < 0 || is_held[v]) continue;
    if (!part_held[p] && pinned_of_part_[p] == v) continue;
    (*unknown)[v] = count++;
  }
  {
    std::lock_guard<std::mutex> lock(cache_mutex_);
    auto it = cache_.find(held);
    if (it != cache_.end()) return it->second;
  }
  std::vector<Eigen::Triplet<double>> entries;
  for (int k = 0; k < system_.outerSize(); ++k) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(system_, k); it; ++it) {
      const int r = (*unknown)[it.row()], c = (*unknown)[it.col()];
      if (r >= 0 && c >= 0) entries.emplace_back(r, c, it.value());
    }
  }
  Eigen::SparseMatrix<double> reduced(count, count);
  reduced.setFromTriplets(entries.begin(), entries.end());
  auto factor = std::make_shared<Factor>();
  if (count > 0) {
    factor->compute(reduced);
    if (factor->info() != Eigen::Success) {
      return absl::InvalidArgumentError(
          "deformation transfer: the system with the unmoved vertices held "
          "could not be factored (target neutral too degenerate)");
    }
  }
  std::lock_guard<std::mutex> lock(cache_mutex_);
  // Sequences and rigs rarely repeat a set beyond a few frames: a small
  // cache bounds the memory.
  if (cache_.size() >= 32) cache_.clear();
  cache_.emplace(held, factor);
  return std::shared_ptr<const Factor>(factor);
}

absl::StatusOr<Positions> DeformationTransferSolver::Solve(
    const Positions& template_frame) const {
  const int nv = static_cast<int>(template_neutral_.rows());
  NFDT_RETURN_IF_ERROR(CheckFrame(template_frame, nv, 0));
  const int nt = static_cast<int>(triangles_.rows());
  // Right-hand side per vertex: sum over its triangles of H q.
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(nv, 3);
  for (int j = 0; j < nt; ++j) {
    const int corner[3] = {triangles_(j, 0), triangles_(j, 1),
                           triangles_(j, 2)};
    const Eigen::Matrix3d q =
        EdgeMatrix(template_frame, corner[0], corner[1], corner[2]) *
        template_inverse_[j];
    // Columns: coordinates; rows: the triangle's corners.
    const Eigen::Matrix3d local = target_operator_[j] * q.transpose();
    for (int p = 0; p < 3; ++p) rhs.row(corner[p]) += local.row(p);
  }
  const std::vector<int> held = HeldVertices(template_frame);
  Positions aligned = Positions::Zero(nv, 3);
  if (held.empty()) {
    if (num_unknowns_ > 0) {
      Eigen::MatrixXd b(num_unknowns_, 3);
      for (int v = 0; v < nv; ++v) {
        const int u = unknown_of_vertex_[v];
        if (u >= 0) b.row(u) = rhs.row(v);
      }
      const Eigen::MatrixXd x = ldlt_.solve(b);
      for (int v = 0; v < nv; ++v) {
        const int u = unknown_of_vertex_[v];
        if (u >= 0) aligned.row(v) = x.row(u);
      }
    }
  } else {
    std::vector<int> unknown;
    NFDT_ASSIGN_OR_RETURN(std::shared_ptr<const Factor> factor,
                          FactorWithout(held, &unknown));
    // Held vertices at the target's neutral (in the template's frame);
    // their columns move to the right-hand side.
    Eigen::MatrixXd fixed = Eigen::MatrixXd::Zero(nv, 3);
    for (int v : held) {
      fixed.row(v) = target_neutral_.row(v) * to_template_.transpose();
      aligned.row(v) = fixed.row(v);
    }
    const Eigen::MatrixXd moved_rhs = rhs - system_ * fixed;
    int count = 0;
    for (int u : unknown) count += u >= 0;
    if (count > 0) {
      Eigen::MatrixXd b(count, 3);
      for (int v = 0; v < nv; ++v) {
        if (unknown[v] >= 0) b.row(unknown[v]) = moved_rhs.row(v);
      }
      const Eigen::MatrixXd x = factor->solve(b);
      for (int v = 0; v < nv; ++v) {
        if (unknown[v] >= 0) aligned.row(v) = x.row(unknown[v]);
      }
    }
  }
  // Back to the target frame (aligned = target * R^T).
  Positions result = aligned * to_template_;
  for (int v : held) result.row(v) = target_neutral_.row(v);  // exactly
  const Positions template_displacement =
      (template_frame - template_neutral_) * to_template_;

  // Place each part by its anchors.
  const int parts = summary_.parts;
  std::vector<Eigen::RowVector3d> sum_all(parts, Eigen::RowVector3d::Zero());
  std::vector<Eigen::RowVector3d> sum_anchor(parts, Eigen::RowVector3d::Zero());
  std::vector<int> count_all(parts, 0), count_anchor(parts, 0);
  std::vector<char> part_held(parts, 0);
  for (int v : held) part_held[part_of_vertex_[v]] = 1;
  for (int v = 0; v < nv; ++v) {
    const int p = part_of_vertex_[v];
    if (p < 0) continue;
    // Wanted: mean over anchors of (result + shift - S0) equals the
    // template's mean displacement there.
    const Eigen::RowVector3d gap =
        target_neutral_.row(v) + template_displacement.row(v) - result.row(v);
    sum_all[p] += gap;
    ++count_all[p];
    if (IsUnmoved(template_frame, v)) {
      sum_anchor[p] += gap;
      ++count_anchor[p];
    }
  }
  std::vector<Eigen::RowVector3d> shift(parts);
  for (int p = 0; p < parts; ++p) {
    if (part_held[p]) {
      shift[p].setZero();  // placed by its held vertices
    } else {
      shift[p] = count_anchor[p] >= 3 ? sum_anchor[p] / count_anchor[p]
                                      : sum_all[p] / std::max(count_all[p], 1);
    }
  }
  for (int v = 0; v < nv; ++v) {
    const int p = part_of_vertex_[v];
    if (p < 0) {
      result.row(v) = target_neutral_.row(v) + template_displacement.row(v);
    } else {
      result.row(v) += shift[p];
    }
  }
  const auto bad = FindNonFinite(result);
  if (bad.first >= 0) {
    return absl::InternalError(
        absl::StrCat("deformation transfer: non-finite result at vertex ",
                     bad.first, " (ill-conditioned target neutral)"));
  }
  return result;
}

absl::StatusOr<std::vector<Positions>> DeformationTransferSolver::SolveFrames(
    const std::vector<Positions>& template_frames) const {
  const int nv = static_cast<int>(template_neutral_.rows());
  for (size_t f = 0; f < template_frames.size(); ++f) {
    NFDT_RETURN_IF_ERROR(
        CheckFrame(template_frames[f], nv, static_cast<int>(f)));
  }
  std::vector<Positions> out(template_frames.size());
  std::vector<absl::Status> status(template_frames.size());
  ParallelFor(
      0, static_cast<int>(template_frames.size()),
      [&](int f) {
        absl::StatusOr<Positions> r = Solve(template_frames[f]);
        if (r.ok()) {
          out[f] = *std::move(r);
        } else {
          status[f] = r.status();
        }
      },
      options_.threads);
  for (const absl::Status& s : status) NFDT_RETURN_IF_ERROR(s);
  return out;
}

absl::StatusOr<std::vector<Positions>> DeformationTransfer(
    const Mesh& template_neutral, const std::vector<Positions>& template_frames,
    const Positions& target_neutral, const DeformationTransferOptions& options,
    DeformationTransferSummary* summary) {
  NFDT_ASSIGN_OR_RETURN(std::unique_ptr<DeformationTransferSolver> solver,
                        DeformationTransferSolver::Create(
                            template_neutral, target_neutral, options));
  if (summary) *summary = solver->summary();
  return solver->SolveFrames(template_frames);
}

}  // namespace nfdt
