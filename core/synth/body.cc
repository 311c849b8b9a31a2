#include "core/synth/body.h"

#include <cmath>

namespace nfdt::synth {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Appends a closed ellipsoid (`rings` latitude bands, `segments` around y)
// centred at `c` with semi-axes `r` (mm) to `mesh`, outward facing.
void AppendEllipsoid(const Eigen::RowVector3d& c, const Eigen::RowVector3d& r,
                     int rings, int segments, Mesh* mesh) {
  const int first = static_cast<int>(mesh->positions.rows());
  const int count = 2 + (rings - 1) * segments;
  mesh->positions.conservativeResize(first + count, 3);
  int v = first;
  mesh->positions.row(v++) << c[0], c[1] + r[1], c[2];  // top pole
  for (int i = 1; i < rings; ++i) {
    const double theta = kPi * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double phi = 2 * kPi * j / segments;
      mesh->positions.row(v++) << c[0] + r[0] * std::sin(theta) * std::sin(phi),
          c[1] + r[1] * std::cos(theta),
          c[2] + r[2] * std::sin(theta) * std::cos(phi);
    }
  }
  mesh->positions.row(v++) << c[0], c[1] - r[1], c[2];  // bottom pole
  const auto ring = [&](int i, int j) {
    return first + 1 + (i - 1) * segments + (j % segments);
  };
  const int bottom = first + count - 1;
  for (int j = 0; j < segments; ++j) {
    mesh->faces.Add({first, ring(1, j), ring(1, j + 1)});
    for (int i = 1; i + 1 < rings; ++i) {
      mesh->faces.Add(
          {ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), ring(i, j + 1)});
    }
    mesh->faces.Add({ring(rings - 1, j), bottom, ring(rings - 1, j + 1)});
  }
}

// Appends a tube along y (open ends hidden inside the parts it joins) of
// `radius` (x) and `depth` (z) from y = top down to y = bottom.
void AppendTube(const Eigen::RowVector3d& axis, double radius, double depth,
                double top, double bottom, int rings, int segments,
                Mesh* mesh) {
  const int first = static_cast<int>(mesh->positions.rows());
  mesh->positions.conservativeResize(first + (rings + 1) * segments, 3);
  for (int i = 0; i <= rings; ++i) {
    const double y = top + (bottom - top) * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double phi = 2 * kPi * j / segments;
      mesh->positions.row(first + i * segments + j)
          << axis[0] + radius * std::sin(phi),
          y, axis[2] + depth * std::cos(phi);
    }
  }
  for (int i = 0; i < rings; ++i) {
    for (int j = 0; j < segments; ++j) {
      const int a = first + i * segments + j;
      const int b = first + i * segments + (j + 1) % segments;
      mesh->faces.Add({a, a + segments, b + segments, b});
    }
  }
}

}  // namespace

Mesh OnSimpleBody(const Mesh& face) {
  Mesh out;
  out.positions = face.positions;
  out.faces = face.faces;
  const Eigen::RowVector3d lo = face.positions.colwise().minCoeff();
  const Eigen::RowVector3d hi = face.positions.colwise().maxCoeff();
  const double width = hi[0] - lo[0];  // about 145 mm
  const double cx = 0.5 * (lo[0] + hi[0]);
  const double chin = lo[1];
  const double rim = lo[2];
  // The cranium sits behind the face's rim, its crown well above the
  // brow, so the head is about as high as it is wide (crown to chin about
  // 240 mm for a 145 mm face).
  const Eigen::RowVector3d cranium_radii(0.55 * width, 0.8 * width,
                                         0.6 * width);
  const Eigen::RowVector3d cranium_centre(cx, chin + 0.86 * width,
                                          rim - 0.3 * width);
  AppendEllipsoid(cranium_centre, cranium_radii, 16, 24, &out);
  // The neck from inside the cranium's lower half down to the shoulders.
  const double neck_top = chin + 0.35 * width;
  const double neck_bottom = chin - 0.65 * width;
  const Eigen::RowVector3d axis(cx, 0, rim - 0.25 * width);
  AppendTube(axis, 0.36 * width, 0.36 * width, neck_top, neck_bottom, 8, 20,
             &out);
  // The torso: shoulders about 2.8 face widths across.
  const Eigen::RowVector3d torso_radii(1.4 * width, 1.5 * width, 0.75 * width);
  AppendEllipsoid(
      Eigen::RowVector3d(cx, neck_bottom - 1.35 * width, rim - 0.25 * width),
      torso_radii, 16, 24, &out);
  return out;
}

}  // namespace nfdt::synth
