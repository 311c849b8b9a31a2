// Small meshes that tests build in code (no files).
#ifndef NFDT_TESTS_TESTING_TEST_MESHES_H_
#define NFDT_TESTS_TESTING_TEST_MESHES_H_

#include <cmath>
#include <vector>

#include "core/geometry/mesh.h"

namespace nfdt::testing {

// An n x n grid of quads over [-40, 40]^2 mm with a Gaussian bump of height
// `bump` mm (n^2 vertices).
inline Mesh GridPatch(int n, double bump = 10) {
  Mesh m;
  m.positions.resize(n * n, 3);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double x = -40 + 80.0 * j / (n - 1), y = -40 + 80.0 * i / (n - 1);
      m.positions.row(i * n + j) << x, y,
          bump * std::exp(-(x * x + y * y) / 900);
    }
  }
  for (int i = 0; i + 1 < n; ++i) {
    for (int j = 0; j + 1 < n; ++j) {
      m.faces.Add(
          {i * n + j, i * n + j + 1, (i + 1) * n + j + 1, (i + 1) * n + j});
    }
  }
  return m;
}

// Appends `part` to `mesh` as another connected part (its vertices after
// mesh's, its faces renumbered).
inline void AppendPart(const Mesh& part, Mesh* mesh) {
  const int base = mesh->num_vertices();
  Positions p(base + part.num_vertices(), 3);
  p << mesh->positions, part.positions;
  mesh->positions = std::move(p);
  for (int f = 0; f < part.faces.num_faces(); ++f) {
    std::vector<int32_t> face(part.faces.face(f),
                              part.faces.face(f) + part.faces.arity(f));
    for (int32_t& v : face) v += base;
    mesh->faces.Add(face.data(), static_cast<int>(face.size()));
  }
}

}  // namespace nfdt::testing

#endif  // NFDT_TESTS_TESTING_TEST_MESHES_H_
