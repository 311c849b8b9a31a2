#include "core/geometry/surface_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "Eigen/SparseCholesky"
#include "Eigen/SparseCore"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/parallel.h"
#include "core/base/status_macros.h"
#include "core/geometry/aabb_tree.h"
#include "core/geometry/openings.h"

namespace nfdt {

absl::Status FitOptions::Validate() const {
  if (stiffness.empty()) {
    return absl::InvalidArgumentError("fit: stiffness needs at least a stage");
  }
  for (double s : stiffness) {
    if (!(s > 0) || !std::isfinite(s)) {
      return absl::InvalidArgumentError(
          absl::StrCat("fit: stiffness ", s, " must be > 0"));
    }
  }
  if (iterations_per_stage < 1) {
    return absl::InvalidArgumentError("fit: iterations_per_stage must be >= 1");
  }
  if (!(max_normal_degrees > 0 && max_normal_degrees <= 180)) {
    return absl::InvalidArgumentError(
        "fit: max_normal_degrees must be in (0, 180]");
  }
  if (!(border_weight > 0)) {
    return absl::InvalidArgumentError("fit: border_weight must be > 0");
  }
  if (!(border_reach_edges >= 0)) {
    return absl::InvalidArgumentError("fit: border_reach_edges must be >= 0");
  }
  return absl::OkStatus();
}

std::string FitSummary::BriefReport() const {
  return absl::StrFormat(
      "template fit: mean distance to the target %.3f -> %.3f mm, %d border "
      "pairs, %d feature pairs",
      initial_mean_mm, final_mean_mm, border_pairs, feature_pairs);
}

namespace {

// Closest point to p on segment ab.
Eigen::Vector3d ClosestOnSegment(const Eigen::Vector3d& p,
                                 const Eigen::Vector3d& a,
                                 const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  if (len2 <= 0) return a;
  const double t = std::clamp((p - a).dot(ab) / len2, 0.0, 1.0);
  return a + t * ab;
}

struct Pull {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  double distance = 0;
  bool border = false;
};

}  // namespace

absl::StatusOr<Positions> FitTemplateToSurface(
    const Mesh& template_neutral, const Positions& target_positions,
    const PolygonFaces& target_faces, const FitOptions& options,
    FitSummary* summary, const FitFeatures* features) {
  NFDT_RETURN_IF_ERROR(options.Validate());
  if (absl::Status s = template_neutral.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("template neutral: ", s.message()));
  }
  Mesh target;
  target.positions = target_positions;
  target.faces = target_faces;
  if (absl::Status s = target.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("target neutral: ", s.message()));
  }
  const Triangles target_tri = Triangulate(target_faces);
  TriangleAabbTree tree;
  tree.Build(target_positions, target_tri);
  if (tree.num_triangles() == 0) {
    return absl::InvalidArgumentError(
        "target neutral: no triangle with a non-zero area");
  }
  FitSummary local;
  FitSummary& summary_out = summary ? *summary : local;
  summary_out = FitSummary();

  const Positions& rest = template_neutral.positions;
  const int n = template_neutral.num_vertices();
  const FitFeatures no_features;
  const FitFeatures& f = features ? *features : no_features;
  if (static_cast<Eigen::Index>(f.template_vertices.size()) !=
          f.target_points.rows() ||
      (!f.template_side.empty() &&
       static_cast<int>(f.template_side.size()) != n) ||
      (!f.target_side.empty() &&
       static_cast<Eigen::Index>(f.target_side.size()) !=
           target_positions.rows()) ||
      f.template_side.empty() != f.target_side.empty() ||
      (!f.template_free.empty() &&
       static_cast<int>(f.template_free.size()) != n)) {
    return absl::InvalidArgumentError(
        "template fit: features of the wrong size (one target point per "
        "template vertex; side labels for every vertex of both or neither; "
        "free flags for every template vertex or none)");
  }
  std::vector<int> held(n, -1);  // index into f.template_vertices
  for (size_t k = 0; k < f.template_vertices.size(); ++k) {
    const int v = f.template_vertices[k];
    if (v < 0 || v >= n) {
      return absl::InvalidArgumentError(
          absl::StrCat("template fit: feature vertex ", v, " out of range"));
    }
    held[v] = static_cast<int>(k);
  }
  // Per side label, the target's triangles off the opposite side.
  int max_side = 0;
  for (int l : f.template_side) max_side = std::max(max_side, l);
  std::vector<TriangleAabbTree> side_trees(max_side + 1);
  for (int l = 1; l <= max_side; ++l) {
    const int opposite = OppositeSide(l);
    Triangles kept(target_tri.rows(), 3);
    int count = 0;
    for (int t = 0; t < target_tri.rows(); ++t) {
      bool off = true;
      for (int k = 0; k < 3 && off; ++k)
        off = f.target_side[target_tri(t, k)] != opposite;
      if (off) kept.row(count++) = target_tri.row(t);
    }
    kept.conservativeResize(count, 3);
    side_trees[l].Build(target_positions, kept);
  }
  const Triangles template_tri = Triangulate(template_neutral.faces);
  const EdgeList template_edges = Edges(template_neutral.faces);
  const std::vector<bool> template_border = BorderVertices(n, template_edges);
  double edge_sum = 0;
  for (const auto& [a, b] : template_edges.edges)
    edge_sum += (rest.row(a) - rest.row(b)).norm();
  const double mean_edge =
      template_edges.edges.empty() ? 0 : edge_sum / template_edges.edges.size();
  // The target's border edges.
  const EdgeList target_edges = Edges(target_faces);
  std::vector<std::pair<int, int>> target_border;
  for (size_t e = 0; e < target_edges.edges.size(); ++e) {
    if (target_edges.uses[e] == 1)
      target_border.push_back(target_edges.edges[e]);
  }

  // Smoothness: uniform graph Laplacian over the template's edges.
  std::vector<Eigen::Triplet<double>> lap;
  Eigen::VectorXd degree = Eigen::VectorXd::Zero(n);
  for (const auto& [a, b] : template_edges.edges) {
    lap.emplace_back(a, b, -1.0);
    lap.emplace_back(b, a, -1.0);
    degree[a] += 1;
    degree[b] += 1;
  }
  for (int v = 0; v < n; ++v) lap.emplace_back(v, v, degree[v]);
  Eigen::SparseMatrix<double> laplacian(n, n);
  laplacian.setFromTriplets(lap.begin(), lap.end());
  Eigen::SparseMatrix<double> identity(n, n);
  identity.setIdentity();
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
  solver.analyzePattern(laplacian + identity);

  const double cos_limit = std::cos(options.max_normal_degrees * M_PI / 180);
  Positions fitted = rest;
  std::vector<Pull> pulls(n);
  // Closest target points of the current fitted template. A border pull has
  // no normal: it is exempt from the normal gate.
  auto find_pulls = [&]() {
    ParallelFor(0, n, [&](int v) {
      const Eigen::Vector3d x = fitted.row(v).transpose();
      const int side = f.template_side.empty() ? 0 : f.template_side[v];
      const TriangleAabbTree& search =
          side > 0 && side_trees[side].num_triangles() > 0 ? side_trees[side]
                                                           : tree;
      const TriangleAabbTree::Hit hit = search.Closest(x);
      Pull p;
      p.point = hit.point;
      p.normal = hit.normal;
      p.distance = std::sqrt(hit.squared_distance);
      if (held[v] >= 0) {
        p.point = f.target_points.row(held[v]).transpose();
        p.normal.setZero();
        p.distance = (p.point - x).norm();
        p.border = true;
      } else if (template_border[v] && !target_border.empty()) {
        double best = std::numeric_limits<double>::infinity();
        Eigen::Vector3d q = x;
        for (const auto& [a, b] : target_border) {
          const Eigen::Vector3d c =
              ClosestOnSegment(x, target_positions.row(a).transpose(),
                               target_positions.row(b).transpose());
          const double d = (c - x).norm();
          if (d < best) {
            best = d;
            q = c;
          }
        }
        if (best <= p.distance + options.border_reach_edges * mean_edge) {
          p.point = q;
          p.normal.setZero();
          p.distance = best;
          p.border = true;
        }
      }
      pulls[v] = p;
    });
  };

  auto is_free = [&](int v) {
    return !f.template_free.empty() && f.template_free[v];
  };
  auto mean_distance = [&]() {
    double sum = 0;
    int count = 0;
    for (int v = 0; v < n; ++v) {
      if (is_free(v)) continue;
      sum += pulls[v].distance;
      ++count;
    }
    return count > 0 ? sum / count : 0.0;
  };

  for (size_t stage = 0; stage < options.stiffness.size(); ++stage) {
    for (int it = 0; it < options.iterations_per_stage; ++it) {
      find_pulls();
      if (stage == 0 && it == 0) summary_out.initial_mean_mm = mean_distance();
      const Positions normals = VertexNormals(fitted, template_tri);
      // Weights: border_weight for a border pull, 1 for a surface pull whose
      // normal agrees and whose distance is not an outlier. A target wound
      // the other way agrees with no normal: then only the angle between the
      // lines counts.
      Eigen::VectorXd weight = Eigen::VectorXd::Zero(n);
      int agreeing = 0;
      int pulled = 0;
      for (int v = 0; v < n; ++v) {
        if (is_free(v)) continue;
        ++pulled;
        agreeing +=
            !pulls[v].border &&
            normals.row(v).dot(pulls[v].normal.transpose()) >= cos_limit;
      }
      const bool signed_normals = agreeing >= pulled / 3;
      std::vector<double> kept;
      for (int v = 0; v < n; ++v) {
        if (is_free(v)) continue;
        double dot = normals.row(v).dot(pulls[v].normal.transpose());
        if (!signed_normals) dot = std::abs(dot);
        if (pulls[v].border || dot >= cos_limit ||
            normals.row(v).squaredNorm() == 0) {
          weight[v] = pulls[v].border ? options.border_weight : 1.0;
          kept.push_back(pulls[v].distance);
        }
      }
      if (kept.size() < 3) break;  // nothing to fit to
      std::nth_element(kept.begin(), kept.begin() + kept.size() / 2,
                       kept.end());
      const double limit = options.outlier_factor * kept[kept.size() / 2];
      if (options.outlier_factor > 0 && limit > 1e-9) {
        // Border pulls are exempt: they are the features that have to move
        // furthest (border_reach_edges bounds them instead).
        for (int v = 0; v < n; ++v) {
          if (pulls[v].distance > limit && !pulls[v].border) weight[v] = 0;
        }
      }
      // (stiffness L + W + eps I) U = W (C - T): the displacement U from the
      // rest template; eps keeps a vertex with no pull in its component
      // where the smoothness leaves it.
      Eigen::SparseMatrix<double> system = options.stiffness[stage] * laplacian;
      Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n, 3);
      std::vector<Eigen::Triplet<double>> diag;
      for (int v = 0; v < n; ++v) {
        diag.emplace_back(v, v, weight[v] + 1e-6);
        if (weight[v] > 0) {
          rhs.row(v) = weight[v] * (pulls[v].point.transpose() - rest.row(v));
        }
      }
      Eigen::SparseMatrix<double> w(n, n);
      w.setFromTriplets(diag.begin(), diag.end());
      system += w;
      solver.factorize(system);
      if (solver.info() != Eigen::Success) {
        return absl::InternalError("template fit: the linear solve failed");
      }
      const Eigen::MatrixXd u = solver.solve(rhs);
      fitted = rest + Positions(u);
    }
  }
  find_pulls();
  summary_out.final_mean_mm = mean_distance();
  for (int v = 0; v < n; ++v) {
    if (held[v] >= 0) {
      ++summary_out.feature_pairs;
    } else if (!is_free(v)) {
      summary_out.border_pairs += pulls[v].border;
    }
  }
  if (!fitted.allFinite()) {
    return absl::InternalError("template fit: non-finite result");
  }
  return fitted;
}

}  // namespace nfdt
