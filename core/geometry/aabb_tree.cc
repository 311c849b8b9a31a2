#include "core/geometry/aabb_tree.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "Eigen/Geometry"

namespace nfdt {

// Ericson, Real-Time Collision Detection, 5.1.5: Voronoi regions of the
// triangle's vertices, edges and face.
Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p,
                                       const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c,
                                       Eigen::Vector3d* bary) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) {
    *bary = {1, 0, 0};
    return a;
  }
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) {
    *bary = {0, 1, 0};
    return b;
  }
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0 && d1 - d3 > 0) {
    const double v = d1 / (d1 - d3);
    *bary = {1 - v, v, 0};
    return a + v * ab;
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) {
    *bary = {0, 0, 1};
    return c;
  }
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0 && d2 - d6 > 0) {
    const double w = d2 / (d2 - d6);
    *bary = {1 - w, 0, w};
    return a + w * ac;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0 &&
      (d4 - d3) + (d5 - d6) > 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    *bary = {0, 1 - w, w};
    return b + w * (c - b);
  }
  const double sum = va + vb + vc;
  if (!(sum > 0)) {
    // Degenerate triangle not caught above: nearest of the three corners.
    const double da = (p - a).squaredNorm(), db = (p - b).squaredNorm(),
                 dc = (p - c).squaredNorm();
    if (da <= db && da <= dc) {
      *bary = {1, 0, 0};
      return a;
    }
    if (db <= dc) {
      *bary = {0, 1, 0};
      return b;
    }
    *bary = {0, 0, 1};
    return c;
  }
  const double denom = 1.0 / sum;
  const double v = vb * denom, w = vc * denom;
  *bary = {1 - v - w, v, w};
  return a + ab * v + ac * w;
}

namespace {
constexpr int kLeafSize = 4;

double BoxSquaredDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& mn,
                          const Eigen::Vector3d& mx) {
  double d = 0;
  for (int k = 0; k < 3; ++k) {
    const double e = std::max({mn[k] - p[k], 0.0, p[k] - mx[k]});
    d += e * e;
  }
  return d;
}
}  // namespace

void TriangleAabbTree::Build(const Positions& positions,
                             const Triangles& triangles, double min_area_mm2) {
  a_.clear();
  b_.clear();
  c_.clear();
  source_.clear();
  nodes_.clear();
  std::vector<Eigen::Vector3d> centroids;
  for (int t = 0; t < triangles.rows(); ++t) {
    const Eigen::Vector3d a = positions.row(triangles(t, 0)).transpose();
    const Eigen::Vector3d b = positions.row(triangles(t, 1)).transpose();
    const Eigen::Vector3d c = positions.row(triangles(t, 2)).transpose();
    const double area = 0.5 * (b - a).cross(c - a).norm();
    if (!(area >= min_area_mm2)) continue;
    a_.push_back(a);
    b_.push_back(b);
    c_.push_back(c);
    source_.push_back(t);
    centroids.push_back((a + b + c) / 3.0);
  }
  order_.resize(a_.size());
  for (size_t i = 0; i < order_.size(); ++i) order_[i] = static_cast<int>(i);
  if (!order_.empty()) {
    nodes_.reserve(2 * order_.size() / kLeafSize + 2);
    BuildNode(0, static_cast<int>(order_.size()), centroids);
  }
}

int TriangleAabbTree::BuildNode(int begin, int end,
                                std::vector<Eigen::Vector3d>& centroids) {
  const int index = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  Eigen::Vector3d mn =
      Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d mx = -mn;
  Eigen::Vector3d cmn = mn, cmx = mx;
  for (int i = begin; i < end; ++i) {
    const int t = order_[i];
    mn = mn.cwiseMin(a_[t]).cwiseMin(b_[t]).cwiseMin(c_[t]);
    mx = mx.cwiseMax(a_[t]).cwiseMax(b_[t]).cwiseMax(c_[t]);
    cmn = cmn.cwiseMin(centroids[t]);
    cmx = cmx.cwiseMax(centroids[t]);
  }
  nodes_[index].min = mn;
  nodes_[index].max = mx;
  if (end - begin <= kLeafSize) {
    nodes_[index].begin = begin;
    nodes_[index].end = end;
    return index;
  }
  int axis;
  (cmx - cmn).maxCoeff(&axis);
  const int mid = (begin + end) / 2;
  std::nth_element(
      order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
      [&](int x, int y) { return centroids[x][axis] < centroids[y][axis]; });
  const int left = BuildNode(begin, mid, centroids);
  const int right = BuildNode(mid, end, centroids);
  nodes_[index].left = left;
  nodes_[index].right = right;
  return index;
}

TriangleAabbTree::Hit TriangleAabbTree::Closest(
    const Eigen::Vector3d& query) const {
  Hit best;
  best.squared_distance = std::numeric_limits<double>::infinity();
  if (nodes_.empty()) return best;
  // Depth-first, nearer child first, pruned by the best distance so far.
  int stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    if (BoxSquaredDistance(query, node.min, node.max) >= best.squared_distance)
      continue;
    if (node.left < 0) {
      for (int i = node.begin; i < node.end; ++i) {
        const int t = order_[i];
        Eigen::Vector3d bary;
        const Eigen::Vector3d q =
            ClosestPointOnTriangle(query, a_[t], b_[t], c_[t], &bary);
        const double d = (q - query).squaredNorm();
        if (d < best.squared_distance) {
          best.squared_distance = d;
          best.triangle = source_[t];
          best.barycentric = bary;
          best.point = q;
        }
      }
      continue;
    }
    const Node& l = nodes_[node.left];
    const Node& r = nodes_[node.right];
    const double dl = BoxSquaredDistance(query, l.min, l.max);
    const double dr = BoxSquaredDistance(query, r.min, r.max);
    // Push the farther one first so the nearer is visited next.
    if (dl < dr) {
      stack[top++] = node.right;
      stack[top++] = node.left;
    } else {
      stack[top++] = node.left;
      stack[top++] = node.right;
    }
  }
  if (best.triangle >= 0) {
    // Recover the kept triangle of the hit for its normal.
    // (source_ is increasing, so a binary search finds it.)
    const auto it =
        std::lower_bound(source_.begin(), source_.end(), best.triangle);
    const int t = static_cast<int>(it - source_.begin());
    best.normal = (b_[t] - a_[t]).cross(c_[t] - a_[t]).normalized();
  }
  return best;
}

bool TriangleAabbTree::RayHits(const Eigen::Vector3d& origin,
                               const Eigen::Vector3d& direction,
                               double max_t) const {
  if (nodes_.empty()) return false;
  const Eigen::Vector3d inv = direction.cwiseInverse();
  int stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    // Slab test of the box against the ray segment.
    double t0 = 0, t1 = max_t;
    for (int k = 0; k < 3 && t0 <= t1; ++k) {
      double a = (node.min[k] - origin[k]) * inv[k];
      double b = (node.max[k] - origin[k]) * inv[k];
      if (std::isnan(a) || std::isnan(b)) {  // parallel to this slab
        if (origin[k] < node.min[k] || origin[k] > node.max[k]) t0 = 1, t1 = 0;
        continue;
      }
      if (a > b) std::swap(a, b);
      t0 = std::max(t0, a);
      t1 = std::min(t1, b);
    }
    if (t0 > t1) continue;
    if (node.left < 0) {
      for (int i = node.begin; i < node.end; ++i) {
        const int t = order_[i];
        // Moller-Trumbore.
        const Eigen::Vector3d e1 = b_[t] - a_[t], e2 = c_[t] - a_[t];
        const Eigen::Vector3d pv = direction.cross(e2);
        const double det = e1.dot(pv);
        if (std::abs(det) < 1e-18) continue;
        const Eigen::Vector3d tv = origin - a_[t];
        const double u = tv.dot(pv) / det;
        if (u < 0 || u > 1) continue;
        const Eigen::Vector3d qv = tv.cross(e1);
        const double v = direction.dot(qv) / det;
        if (v < 0 || u + v > 1) continue;
        const double hit_t = e2.dot(qv) / det;
        if (hit_t > 0 && hit_t <= max_t) return true;
      }
      continue;
    }
    stack[top++] = node.left;
    stack[top++] = node.right;
  }
  return false;
}

}  // namespace nfdt
