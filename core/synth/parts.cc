#include "core/synth/parts.h"

#include <cmath>

namespace nfdt::synth {
namespace {
constexpr double kPi = 3.14159265358979323846;
}  // namespace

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

void AppendSweptBar(const std::vector<Eigen::RowVector3d>& path,
                    const std::vector<Eigen::RowVector3d>& outward,
                    double bottom, double top, double thickness, Mesh* mesh) {
  const int n = static_cast<int>(path.size());
  const int first = static_cast<int>(mesh->positions.rows());
  mesh->positions.conservativeResize(first + 4 * n, 3);
  // Per point: front top, front bottom, back bottom, back top.
  for (int i = 0; i < n; ++i) {
    const Eigen::RowVector3d front = path[i];
    const Eigen::RowVector3d back = path[i] - thickness * outward[i];
    mesh->positions.row(first + 4 * i + 0) << front[0], top, front[2];
    mesh->positions.row(first + 4 * i + 1) << front[0], bottom, front[2];
    mesh->positions.row(first + 4 * i + 2) << back[0], bottom, back[2];
    mesh->positions.row(first + 4 * i + 3) << back[0], top, back[2];
  }
  const auto at = [&](int i, int k) { return first + 4 * i + (k % 4); };
  // The path runs from the subject's right to left (+x) with the front
  // facing `outward`: seen from outside, each side's quad is then
  // counter-clockwise in this order.
  for (int i = 0; i + 1 < n; ++i) {
    for (int k = 0; k < 4; ++k) {
      mesh->faces.Add({at(i, k), at(i, k + 1), at(i + 1, k + 1), at(i + 1, k)});
    }
  }
  mesh->faces.Add({at(0, 0), at(0, 3), at(0, 2), at(0, 1)});
  mesh->faces.Add({at(n - 1, 0), at(n - 1, 1), at(n - 1, 2), at(n - 1, 3)});
}

}  // namespace nfdt::synth
