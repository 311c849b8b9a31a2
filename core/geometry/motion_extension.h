// The smooth extension of a motion known on part of a surface to the rest of
// it: where a target reaches past what the template's face covers (the skin
// under the jaw, the neck, the scalp, the back of a head), its vertices move
// by the displacement field of least bending that agrees with the covered
// vertices and is still where the surface is held (far from the face, a
// neck's cut). Discrete biharmonic: minimises sum_v area_v |(M^-1 L d)_v|^2
// over the free vertices, L the cotangent Laplacian of the surface's
// triangles (weights clamped positive), M its lumped vertex areas, so the
// field leaves the covered vertices with their value and slope instead of
// fading over a band. Independent of the mesh's units and its placement.
//
//   NFDT_ASSIGN_OR_RETURN(MotionExtension e,
//                         MotionExtension::Build(positions, faces, roles));
//   NFDT_RETURN_IF_ERROR(e.Apply(&displacements));  // fills the free rows
#ifndef NFDT_CORE_GEOMETRY_MOTION_EXTENSION_H_
#define NFDT_CORE_GEOMETRY_MOTION_EXTENSION_H_

#include <cstddef>
#include <memory>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace nfdt {

// What a vertex is to the extension.
enum class ExtensionRole : char {
  kOutside = 0,  // not part of the surface the extension works on
  kKnown,        // its motion is given (by the transfer) each frame
  kStill,        // held at zero motion
  kFree,         // solved from the others
};

// Plain data to share: copies share one immutable factorisation; Apply is
// const and safe from many threads at once.
class MotionExtension {
 public:
  MotionExtension() = default;

  // The extension on the surface `faces` (any arity; only faces whose
  // corners are all not kOutside take part) over `positions` (#V by 3, any
  // units). `roles` has #V entries. A connected piece of free vertices that
  // touches no known or still vertex has nothing to follow: it is held
  // still (counted in still_islands()). INVALID_ARGUMENT when the sizes
  // disagree or an index is out of range.
  static absl::StatusOr<MotionExtension> Build(
      const Positions& positions, const PolygonFaces& faces,
      const std::vector<ExtensionRole>& roles);

  // Sets the free rows of `displacements` (#V by 3, any units, the known
  // rows filled) to the extension of the known rows, and the still rows to
  // zero; other rows are left as they are. INVALID_ARGUMENT on a row count
  // other than #V. An empty extension (no free vertex) changes nothing.
  absl::Status Apply(Positions* displacements) const;

  // The same extension for vertices renumbered: vertex v here is
  // `index[v]` there, of `num_vertices` (e.g. a head region inside a body).
  MotionExtension Renumbered(const std::vector<int>& index,
                             int num_vertices) const;

  int num_vertices() const { return num_vertices_; }
  // Indices of the vertices Apply solves for, and of those it holds still
  // (given, or free islands with nothing to follow): ascending as built,
  // in the same order after Renumbered.
  const std::vector<int>& free_vertices() const { return free_; }
  const std::vector<int>& still_vertices() const { return still_; }
  int still_islands() const { return still_islands_; }
  // Memory it holds (the factorisation, the coupling and the indices),
  // shared by its copies.
  size_t bytes() const;
  bool empty() const { return free_.empty(); }

 private:
  struct Solver;
  int num_vertices_ = 0;
  std::vector<int> free_;
  std::vector<int> still_;
  std::vector<int> known_;  // the known vertices that enter the free rows
  int still_islands_ = 0;
  std::shared_ptr<const Solver> solver_;
};

}  // namespace nfdt

#endif  // NFDT_CORE_GEOMETRY_MOTION_EXTENSION_H_
