// Bounding-volume hierarchy over triangles for closest-point queries (the
// correspondence and the evaluation's surface distances). Built once, queried
// concurrently: Closest() is const and thread-safe.
#ifndef NFDT_CORE_GEOMETRY_AABB_TREE_H_
#define NFDT_CORE_GEOMETRY_AABB_TREE_H_

#include <vector>

#include "Eigen/Core"
#include "core/geometry/mesh.h"

namespace nfdt {

// Closest point on triangle (a, b, c) to p; `barycentric` receives the weights
// of a, b, c (>= 0, sum 1). Handles degenerate triangles (segments, points).
Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p,
                                       const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c,
                                       Eigen::Vector3d* barycentric);

class TriangleAabbTree {
 public:
  struct Hit {
    int triangle = -1;  // index into the triangles given to Build, -1: none
    Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();
    Eigen::Vector3d point = Eigen::Vector3d::Zero();
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // unit face normal
    double squared_distance = 0;
  };

  // positions: #V by 3, millimetres; triangles: #T by 3. Triangles whose
  // area is below `min_area_mm2` are left out (never returned by a query).
  // Both are copied; the tree owns its data.
  void Build(const Positions& positions, const Triangles& triangles,
             double min_area_mm2 = 1e-12);

  // The closest point of the surface to `query`; triangle == -1 only when
  // the tree holds no triangle.
  Hit Closest(const Eigen::Vector3d& query) const;

  // Whether the ray origin + t * direction (direction need not be unit
  // length) meets a triangle for some t in (0, max_t]. Thread-safe.
  bool RayHits(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
               double max_t) const;

  int num_triangles() const { return static_cast<int>(order_.size()); }

 private:
  struct Node {
    Eigen::Vector3d min, max;
    int left = -1, right = -1;  // children, or -1 in a leaf
    int begin = 0, end = 0;     // leaf range in order_
  };
  int BuildNode(int begin, int end, std::vector<Eigen::Vector3d>& centroids);

  std::vector<Eigen::Vector3d> a_, b_, c_;  // corners per kept triangle
  std::vector<int> source_;                 // original triangle index
  std::vector<int> order_;                  // permutation of kept triangles
  std::vector<Node> nodes_;
};

}  // namespace nfdt

#endif  // NFDT_CORE_GEOMETRY_AABB_TREE_H_
