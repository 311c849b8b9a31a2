// Small procedural meshes for the geometry tests (no files needed).
#ifndef NFDT_TESTS_GEOMETRY_TEST_MESHES_H_
#define NFDT_TESTS_GEOMETRY_TEST_MESHES_H_

#include <cmath>
#include <vector>

#include "Eigen/Geometry"
#include "core/geometry/mesh.h"
#include "tests/testing/test_meshes.h"

namespace nfdt::testing {

// Grid cell a-b-c-d (counter-clockwise) as one quad or two triangles.
inline void AddCell(int a, int b, int c, int d, bool quads, Mesh* m) {
  if (quads) {
    m->faces.Add({a, b, c, d});
  } else {
    m->faces.Add({a, b, c});
    m->faces.Add({a, c, d});
  }
}

// A bumpy open grid (n by n vertices, quads) over [0, size]^2 in x, y with a
// smooth height field in z: face-like enough (curved, open boundary). With
// lo < hi the same surface is sampled over [lo, hi]^2 instead (a larger or
// smaller piece of it).
inline Mesh BumpyGrid(int n, double size = 100.0, bool quads = true,
                      double lo = 0, double hi = 0) {
  if (!(lo < hi)) hi = lo + size;
  Mesh m;
  m.positions.resize(n * n, 3);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const double x = lo + (hi - lo) * i / (n - 1),
                   y = lo + (hi - lo) * j / (n - 1);
      const double z =
          10.0 * std::sin(x / size * 3.0) * std::cos(y / size * 2.0) +
          0.002 * (x - size / 2) * (x - size / 2);
      m.positions.row(j * n + i) << x, y, z;
    }
  }
  for (int j = 0; j + 1 < n; ++j) {
    for (int i = 0; i + 1 < n; ++i) {
      const int a = j * n + i, b = a + 1, c = a + n + 1, d = a + n;
      AddCell(a, b, c, d, quads, &m);
    }
  }
  return m;
}

// A flat-ish "mouth": an n by n grid over [0, size]^2 (n odd) with a closed
// slit along the middle row from x = 0.3 size to 0.7 size: the slit's
// interior vertices are doubled, the faces below using the lower copies, so
// the two lips coincide at rest but are not connected. `lower_lip` receives
// per vertex whether it moves with the lower side (below the middle row, or
// a lower copy). (u, v) in [0, 1]^2 of each vertex go to `uv` when given, so
// a warped copy knows where each vertex sits on the undeformed grid.
inline Mesh SlitGrid(int n, double size, bool quads,
                     std::vector<bool>* lower_lip,
                     Eigen::MatrixX2d* uv = nullptr) {
  const int mid = (n - 1) / 2;
  const int i0 = static_cast<int>(std::lround(0.3 * (n - 1)));
  const int i1 = static_cast<int>(std::lround(0.7 * (n - 1)));
  const int copies = i1 - i0 - 1;
  Mesh m;
  m.positions.resize(n * n + copies, 3);
  lower_lip->assign(n * n + copies, false);
  if (uv) uv->resize(n * n + copies, 2);
  auto place = [&](int row, int i, int j) {
    const double u = static_cast<double>(i) / (n - 1);
    const double v = static_cast<double>(j) / (n - 1);
    m.positions.row(row) << size * u, size * v,
        8.0 * std::sin(u * 3.0) * std::cos((v - 0.5) * 2.0);
    if (uv) uv->row(row) << u, v;
    (*lower_lip)[row] = j < mid;
  };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) place(j * n + i, i, j);
  for (int k = 0; k < copies; ++k) {
    place(n * n + k, i0 + 1 + k, mid);
    (*lower_lip)[n * n + k] = true;
  }
  // Vertex (i, j) as seen from a face whose band is below the middle row.
  auto below = [&](int i, int j) {
    if (j == mid && i > i0 && i < i1) return n * n + (i - i0 - 1);
    return j * n + i;
  };
  for (int j = 0; j + 1 < n; ++j) {
    for (int i = 0; i + 1 < n; ++i) {
      const bool under = j + 1 == mid;
      const int a = j * n + i, b = a + 1;
      const int c = under ? below(i + 1, j + 1) : a + n + 1;
      const int d = under ? below(i, j + 1) : a + n;
      AddCell(a, b, c, d, quads, &m);
    }
  }
  return m;
}

// A UV sphere of radius r (closed, triangles), `rings` by `segments`.
inline Mesh Sphere(int rings, int segments, double r = 80.0) {
  return Ellipsoid(Eigen::RowVector3d::Zero(), Eigen::RowVector3d::Constant(r),
                   rings, segments);
}

inline Eigen::Matrix3d RotationXYZ(double ax, double ay, double az) {
  return (Eigen::AngleAxisd(az, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(ay, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(ax, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// A smooth non-rigid "expression" of a grid: a bump raised near (cx, cy),
// vertices outside radius `radius` stay exactly where they were.
inline Positions RaiseBump(const Positions& p, double cx, double cy,
                           double radius, double height) {
  Positions out = p;
  for (int v = 0; v < p.rows(); ++v) {
    const double r = std::hypot(p(v, 0) - cx, p(v, 1) - cy) / radius;
    if (r < 1) {
      const double w = (1 - r * r) * (1 - r * r);
      out(v, 2) += height * w;
      out(v, 0) += 0.3 * height * w;
    }
  }
  return out;
}

}  // namespace nfdt::testing

#endif  // NFDT_TESTS_GEOMETRY_TEST_MESHES_H_
