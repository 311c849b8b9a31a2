#include "core/geometry/laplacian.h"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "Eigen/Geometry"
#include "Eigen/SparseCholesky"
#include "absl/strings/str_cat.h"

namespace nfdt {
namespace {

using Sparse = Eigen::SparseMatrix<double>;

constexpr double kMinEdgeWeight = 1e-2;
constexpr double kMaxEdgeWeight = 1e2;

}  // namespace

void CotangentLaplacian(const Positions& p, const Triangles& triangles,
                        Sparse* stiffness, Eigen::VectorXd* mass) {
  const int n = static_cast<int>(p.rows());
  std::vector<std::pair<std::pair<int, int>, double>> half;
  half.reserve(static_cast<size_t>(triangles.rows()) * 3);
  *mass = Eigen::VectorXd::Zero(n);
  for (int t = 0; t < triangles.rows(); ++t) {
    const int c[3] = {triangles(t, 0), triangles(t, 1), triangles(t, 2)};
    const Eigen::RowVector3d e1 = p.row(c[1]) - p.row(c[0]);
    const Eigen::RowVector3d e2 = p.row(c[2]) - p.row(c[0]);
    const double area = 0.5 * e1.cross(e2).norm();
    if (!(area > 0)) continue;
    for (int k = 0; k < 3; ++k) (*mass)[c[k]] += area / 3;
    for (int k = 0; k < 3; ++k) {
      const int i = c[(k + 1) % 3], j = c[(k + 2) % 3];
      const Eigen::RowVector3d a = p.row(i) - p.row(c[k]);
      const Eigen::RowVector3d b = p.row(j) - p.row(c[k]);
      const double cross = a.cross(b).norm();
      if (!(cross > 0)) continue;
      half.push_back(
          {{std::min(i, j), std::max(i, j)}, 0.5 * a.dot(b) / cross});
    }
  }
  std::sort(half.begin(), half.end(),
            [](const auto& x, const auto& y) { return x.first < y.first; });
  std::vector<Eigen::Triplet<double>> entries;
  Eigen::VectorXd diagonal = Eigen::VectorXd::Zero(n);
  for (size_t k = 0; k < half.size();) {
    const std::pair<int, int> edge = half[k].first;
    double w = 0;
    for (; k < half.size() && half[k].first == edge; ++k) w += half[k].second;
    w = std::clamp(w, kMinEdgeWeight, kMaxEdgeWeight);
    entries.emplace_back(edge.first, edge.second, -w);
    entries.emplace_back(edge.second, edge.first, -w);
    diagonal[edge.first] += w;
    diagonal[edge.second] += w;
  }
  for (int v = 0; v < n; ++v)
    if (diagonal[v] > 0) entries.emplace_back(v, v, diagonal[v]);
  stiffness->resize(n, n);
  stiffness->setFromTriplets(entries.begin(), entries.end());
}

struct SurfaceSmoother::Solver {
  Eigen::SimplicialLDLT<Sparse> system;  // M + tau L, #V by #V
  Eigen::VectorXd mass;                  // the right-hand side's M (#V)
};

absl::StatusOr<SurfaceSmoother> SurfaceSmoother::Build(
    const Positions& positions, const Triangles& triangles, double sigma_mm) {
  if (!(sigma_mm > 0) || !std::isfinite(sigma_mm))
    return absl::InvalidArgumentError(absl::StrCat(
        "surface smoothing: sigma must be finite and > 0 mm, not ", sigma_mm));
  const int n = static_cast<int>(positions.rows());
  for (Eigen::Index t = 0; t < triangles.rows(); ++t)
    for (int k = 0; k < 3; ++k)
      if (triangles(t, k) < 0 || triangles(t, k) >= n)
        return absl::InvalidArgumentError(
            absl::StrCat("surface smoothing: triangle ", t, " indexes vertex ",
                         triangles(t, k), " of ", n));
  Sparse stiffness;
  auto solver = std::make_shared<Solver>();
  CotangentLaplacian(positions, triangles, &stiffness, &solver->mass);
  // A vertex on no triangle (zero area, no edge) keeps its value: unit mass.
  for (int v = 0; v < n; ++v)
    if (!(solver->mass[v] > 0)) solver->mass[v] = 1;
  const double tau = 0.5 * sigma_mm * sigma_mm;
  Sparse system = tau * stiffness;
  for (int v = 0; v < n; ++v) system.coeffRef(v, v) += solver->mass[v];
  system.makeCompressed();
  solver->system.compute(system);
  if (solver->system.info() != Eigen::Success)
    return absl::InternalError(
        "surface smoothing: the smoothing system does not factorise");
  SurfaceSmoother out;
  out.solver_ = std::move(solver);
  out.num_vertices_ = n;
  return out;
}

absl::Status SurfaceSmoother::Apply(Eigen::MatrixXd* field) const {
  if (solver_ == nullptr) return absl::OkStatus();
  if (field->rows() != num_vertices_)
    return absl::InvalidArgumentError(
        absl::StrCat("surface smoothing: a field of ", field->rows(),
                     " rows on a surface of ", num_vertices_, " vertices"));
  const Eigen::MatrixXd rhs = solver_->mass.asDiagonal() * (*field);
  *field = solver_->system.solve(rhs);
  return absl::OkStatus();
}

size_t SurfaceSmoother::bytes() const {
  if (solver_ == nullptr) return 0;
  const Eigen::Index nonzeros =
      solver_->system.matrixL().nestedExpression().nonZeros();
  return static_cast<size_t>(nonzeros) * (sizeof(double) + sizeof(int)) +
         static_cast<size_t>(num_vertices_) *
             (3 * sizeof(double) + 2 * sizeof(int));
}

}  // namespace nfdt
