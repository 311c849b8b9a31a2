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

// A closed ellipsoid (`rings` x `segments` UV sphere, poles along y) about
// `centre` with semi-axes `radii`, outward-facing triangles.
inline Mesh Ellipsoid(const Eigen::RowVector3d& centre,
                      const Eigen::RowVector3d& radii, int rings = 16,
                      int segments = 24) {
  Mesh m;
  const int nv = 2 + (rings - 1) * segments;
  m.positions.resize(nv, 3);
  m.positions.row(0) << 0, 1, 0;
  for (int i = 1; i < rings; ++i) {
    const double th = M_PI * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double ph = 2 * M_PI * j / segments;
      m.positions.row(1 + (i - 1) * segments + j) << std::sin(th) *
                                                         std::cos(ph),
          std::cos(th), std::sin(th) * std::sin(ph);
    }
  }
  m.positions.row(nv - 1) << 0, -1, 0;
  auto ring = [&](int i, int j) {
    return 1 + (i - 1) * segments + (j % segments);
  };
  for (int j = 0; j < segments; ++j) m.faces.Add({0, ring(1, j + 1), ring(1, j)});
  for (int i = 1; i + 1 < rings; ++i) {
    for (int j = 0; j < segments; ++j) {
      m.faces.Add({ring(i, j), ring(i, j + 1), ring(i + 1, j + 1)});
      m.faces.Add({ring(i, j), ring(i + 1, j + 1), ring(i + 1, j)});
    }
  }
  for (int j = 0; j < segments; ++j)
    m.faces.Add({nv - 1, ring(rings - 1, j), ring(rings - 1, j + 1)});
  m.positions = (m.positions.array().rowwise() * radii.array()).matrix();
  m.positions.rowwise() += centre;
  return m;
}

// A standing body of ellipsoids below a head, in millimetres, +y up: a neck
// centred at (0, neck_y, z), a torso whose top meets it 30 mm below that,
// arms hanging beside the torso, legs down to neck_y - 1480 (as parts
// appended to `mesh`).
inline void AppendBodyBelowNeck(double neck_y, double z, Mesh* mesh) {
  AppendPart(Ellipsoid({0, neck_y, z}, {55, 80, 55}), mesh);
  AppendPart(Ellipsoid({0, neck_y - 330, z}, {180, 300, 110}), mesh);
  for (double side : {-1.0, 1.0}) {
    AppendPart(Ellipsoid({side * 230, neck_y - 380, z}, {40, 330, 40}), mesh);
    AppendPart(Ellipsoid({side * 90, neck_y - 1030, z}, {70, 450, 70}), mesh);
  }
}

}  // namespace nfdt::testing

#endif  // NFDT_TESTS_TESTING_TEST_MESHES_H_
