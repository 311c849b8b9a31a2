// The cotangent Laplacian of a triangle surface, and the smoothing of a
// field over it that the engine gives a network's correction.
//
//   NFDT_ASSIGN_OR_RETURN(SurfaceSmoother s,
//                         SurfaceSmoother::Build(positions_mm, triangles, 2));
//   NFDT_RETURN_IF_ERROR(s.Apply(&field));  // #V by C, smoothed in place
#ifndef NFDT_CORE_GEOMETRY_LAPLACIAN_H_
#define NFDT_CORE_GEOMETRY_LAPLACIAN_H_

#include <cstddef>
#include <memory>

#include "Eigen/SparseCore"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace nfdt {

// The cotangent stiffness of `triangles` over `p` (#V by 3, any units):
// #V by #V, symmetric, positive semi-definite (L d is minus the Laplacian
// of d, times the vertex areas), each edge's weight (half the sum of its
// opposite angles' cotangents) clamped into [1e-2, 1e2] so an obtuse pair
// still links its edge and a sliver does not dominate; `mass` gets the
// lumped vertex areas (#V, units squared; 0 for a vertex on no triangle).
// Degenerate triangles add nothing. Indices must lie in [0, #V).
void CotangentLaplacian(const Positions& p, const Triangles& triangles,
                        Eigen::SparseMatrix<double>* stiffness,
                        Eigen::VectorXd* mass);

// Heat-kernel smoothing of per-vertex fields on a surface: one implicit
// step (M + tau L) u = M u0 with tau = sigma^2 / 2, M the lumped areas and L
// the cotangent stiffness above, so a field is blurred over about `sigma`
// whatever the mesh's density (a mesh twice as fine gives the same
// result, up to its discretisation). A vertex on no triangle keeps its
// value; a field constant over a connected piece stays so.
// Plain data to share: copies share one immutable factorisation; Apply is
// const and safe from many threads at once.
class SurfaceSmoother {
 public:
  SurfaceSmoother() = default;

  // `positions`: #V by 3 in millimetres; `triangles` index them; sigma_mm
  // > 0 and finite. INVALID_ARGUMENT on a bad sigma or an index out of
  // range, INTERNAL when the system does not factorise.
  static absl::StatusOr<SurfaceSmoother> Build(const Positions& positions,
                                               const Triangles& triangles,
                                               double sigma_mm);

  // Smooths each column of `field` (#V by any count, any units) in place.
  // INVALID_ARGUMENT on a row count other than #V; an empty smoother
  // (default-constructed) changes nothing.
  absl::Status Apply(Eigen::MatrixXd* field) const;

  int num_vertices() const { return num_vertices_; }
  bool empty() const { return solver_ == nullptr; }
  // Memory held by the factorisation, bytes (0 when empty).
  size_t bytes() const;

 private:
  struct Solver;
  std::shared_ptr<const Solver> solver_;
  int num_vertices_ = 0;
};

}  // namespace nfdt

#endif  // NFDT_CORE_GEOMETRY_LAPLACIAN_H_
