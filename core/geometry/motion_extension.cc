#include "core/geometry/motion_extension.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "Eigen/Geometry"
#include "Eigen/SparseCholesky"
#include "Eigen/SparseCore"
#include "absl/strings/str_cat.h"
#include "core/geometry/laplacian.h"

namespace nfdt {
namespace {

using Sparse = Eigen::SparseMatrix<double>;

bool Takes(ExtensionRole r) { return r != ExtensionRole::kOutside; }

// The triangles of `faces` whose corners all take part.
Triangles SurfaceTriangles(const PolygonFaces& faces,
                           const std::vector<ExtensionRole>& roles) {
  const Triangles all = Triangulate(faces);
  std::vector<int> kept;
  for (int t = 0; t < all.rows(); ++t) {
    if (Takes(roles[all(t, 0)]) && Takes(roles[all(t, 1)]) &&
        Takes(roles[all(t, 2)]))
      kept.push_back(t);
  }
  Triangles out(static_cast<Eigen::Index>(kept.size()), 3);
  for (size_t k = 0; k < kept.size(); ++k)
    out.row(static_cast<Eigen::Index>(k)) = all.row(kept[k]);
  return out;
}

}  // namespace

struct MotionExtension::Solver {
  Eigen::SimplicialLDLT<Sparse> free_free;  // #free by #free
  Sparse free_known;                        // #free by #known
};

absl::StatusOr<MotionExtension> MotionExtension::Build(
    const Positions& positions, const PolygonFaces& faces,
    const std::vector<ExtensionRole>& roles) {
  const int n = static_cast<int>(positions.rows());
  if (static_cast<int>(roles.size()) != n) {
    return absl::InvalidArgumentError(absl::StrCat(
        "motion extension: ", roles.size(), " roles for ", n, " vertices"));
  }
  for (int32_t c : faces.corners) {
    if (c < 0 || c >= n) {
      return absl::InvalidArgumentError(
          absl::StrCat("motion extension: face corner ", c, " out of range (",
                       n, " vertices)"));
    }
  }
  if (FindNonFinite(positions).first >= 0) {
    return absl::InvalidArgumentError(
        "motion extension: a non-finite coordinate");
  }
  MotionExtension out;
  out.num_vertices_ = n;
  std::vector<ExtensionRole> role = roles;
  const Triangles triangles = SurfaceTriangles(faces, role);

  // A free vertex on no triangle, or a free piece that touches nothing
  // given, is held still.
  std::vector<std::vector<int>> neighbours(n);
  for (int t = 0; t < triangles.rows(); ++t) {
    for (int k = 0; k < 3; ++k) {
      neighbours[triangles(t, k)].push_back(triangles(t, (k + 1) % 3));
      neighbours[triangles(t, (k + 1) % 3)].push_back(triangles(t, k));
    }
  }
  std::vector<int> piece(n, -1);
  for (int seed = 0; seed < n; ++seed) {
    if (role[seed] != ExtensionRole::kFree || piece[seed] >= 0) continue;
    std::vector<int> members{seed};
    piece[seed] = seed;
    bool anchored = false;
    for (size_t k = 0; k < members.size(); ++k) {
      for (int j : neighbours[members[k]]) {
        if (role[j] == ExtensionRole::kKnown ||
            role[j] == ExtensionRole::kStill) {
          anchored = true;
        } else if (role[j] == ExtensionRole::kFree && piece[j] < 0) {
          piece[j] = seed;
          members.push_back(j);
        }
      }
    }
    if (!anchored) {
      ++out.still_islands_;
      for (int v : members) role[v] = ExtensionRole::kStill;
    }
  }
  std::vector<int> slot(n, -1);
  for (int v = 0; v < n; ++v) {
    if (role[v] == ExtensionRole::kFree) {
      slot[v] = static_cast<int>(out.free_.size());
      out.free_.push_back(v);
    } else if (role[v] == ExtensionRole::kStill) {
      out.still_.push_back(v);
    }
  }
  if (out.free_.empty()) return out;

  // Q = L^T M^-1 L, then its free rows against the free and known columns.
  Sparse stiffness;
  Eigen::VectorXd mass;
  CotangentLaplacian(positions, triangles, &stiffness, &mass);
  double mean_mass = 0;
  int massive = 0;
  for (int v = 0; v < n; ++v) {
    if (mass[v] > 0) {
      mean_mass += mass[v];
      ++massive;
    }
  }
  mean_mass = massive > 0 ? mean_mass / massive : 1.0;
  Eigen::VectorXd inverse_mass(n);
  for (int v = 0; v < n; ++v)
    inverse_mass[v] = 1.0 / std::max(mass[v], 1e-3 * mean_mass);
  const Sparse q =
      Sparse(stiffness.transpose()) * inverse_mass.asDiagonal() * stiffness;

  std::vector<int> known_slot(n, -1);
  std::vector<Eigen::Triplet<double>> ff, fk;
  for (int col = 0; col < q.outerSize(); ++col) {
    for (Sparse::InnerIterator it(q, col); it; ++it) {
      const int row = static_cast<int>(it.row());
      if (slot[row] < 0) continue;
      if (slot[col] >= 0) {
        ff.emplace_back(slot[row], slot[col], it.value());
      } else if (role[col] == ExtensionRole::kKnown) {
        if (known_slot[col] < 0) {
          known_slot[col] = static_cast<int>(out.known_.size());
          out.known_.push_back(col);
        }
        fk.emplace_back(slot[row], known_slot[col], it.value());
      }
    }
  }
  auto solver = std::make_shared<Solver>();
  const int nf = static_cast<int>(out.free_.size());
  Sparse free_free(nf, nf);
  free_free.setFromTriplets(ff.begin(), ff.end());
  solver->free_known.resize(nf, static_cast<int>(out.known_.size()));
  solver->free_known.setFromTriplets(fk.begin(), fk.end());
  solver->free_free.compute(free_free);
  if (solver->free_free.info() != Eigen::Success) {
    return absl::InternalError(
        absl::StrCat("motion extension: the system of ", nf,
                     " free vertices could not be factored"));
  }
  out.solver_ = std::move(solver);
  return out;
}

absl::Status MotionExtension::Apply(Positions* displacements) const {
  if (displacements->rows() != num_vertices_) {
    return absl::InvalidArgumentError(
        absl::StrCat("motion extension: ", displacements->rows(),
                     " displacements for ", num_vertices_, " vertices"));
  }
  for (int v : still_) displacements->row(v).setZero();
  if (free_.empty()) return absl::OkStatus();
  Eigen::MatrixXd known(static_cast<Eigen::Index>(known_.size()), 3);
  for (size_t k = 0; k < known_.size(); ++k)
    known.row(static_cast<Eigen::Index>(k)) = displacements->row(known_[k]);
  const Eigen::MatrixXd rhs = -(solver_->free_known * known);
  const Eigen::MatrixXd solved = solver_->free_free.solve(rhs);
  for (size_t k = 0; k < free_.size(); ++k)
    displacements->row(free_[k]) = solved.row(static_cast<Eigen::Index>(k));
  return absl::OkStatus();
}

size_t MotionExtension::bytes() const {
  size_t total = (free_.size() + still_.size() + known_.size()) * sizeof(int);
  if (solver_) {
    const auto nonzeros = [](Eigen::Index k) {
      return static_cast<size_t>(k) * (sizeof(double) + sizeof(int));
    };
    total +=
        nonzeros(solver_->free_free.matrixL().nestedExpression().nonZeros()) +
        nonzeros(solver_->free_known.nonZeros()) +
        free_.size() * (sizeof(double) + 2 * sizeof(int));
  }
  return total;
}

MotionExtension MotionExtension::Renumbered(const std::vector<int>& index,
                                            int num_vertices) const {
  MotionExtension out = *this;
  out.num_vertices_ = num_vertices;
  for (int& v : out.free_) v = index[v];
  for (int& v : out.still_) v = index[v];
  for (int& v : out.known_) v = index[v];
  return out;
}

}  // namespace nfdt
