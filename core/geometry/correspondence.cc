#include "core/geometry/correspondence.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>
#include <utility>
#include <vector>

#include "Eigen/Geometry"
#include "Eigen/LU"
#include "Eigen/SVD"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/parallel.h"
#include "core/base/status_macros.h"
#include "core/geometry/aabb_tree.h"

namespace nfdt {

Positions Similarity::Apply(const Positions& positions) const {
  Positions out = scale * positions * rotation.transpose();
  out.rowwise() += translation;
  return out;
}

Eigen::RowVector3d Similarity::Apply(const Eigen::RowVector3d& point) const {
  return scale * point * rotation.transpose() + translation;
}

Positions Similarity::Rotate(const Positions& vectors) const {
  return vectors * rotation.transpose();
}

Positions Similarity::ApplyLinear(const Positions& vectors) const {
  return scale * vectors * rotation.transpose();
}

Similarity Similarity::Inverse() const {
  Similarity inv;
  inv.scale = 1.0 / scale;
  inv.rotation = rotation.transpose();
  inv.translation = -inv.scale * translation * rotation;
  return inv;
}

absl::StatusOr<Similarity> FitSimilarity(const Positions& source,
                                         const Positions& target,
                                         const Eigen::VectorXd& weights,
                                         bool with_scale) {
  const int n = static_cast<int>(source.rows());
  if (target.rows() != n) {
    return absl::InvalidArgumentError(absl::StrCat(
        "FitSimilarity: source has ", n, " points, target ", target.rows()));
  }
  if (weights.size() != 0 && weights.size() != n) {
    return absl::InvalidArgumentError(absl::StrCat(
        "FitSimilarity: ", weights.size(), " weights for ", n, " points"));
  }
  if (n < 3) {
    return absl::InvalidArgumentError(
        absl::StrCat("FitSimilarity: needs at least 3 points, got ", n));
  }
  Eigen::VectorXd w = weights.size() == 0 ? Eigen::VectorXd::Ones(n) : weights;
  const double total = w.sum();
  if (!(total > 0) || !w.allFinite() || (w.array() < 0).any()) {
    return absl::InvalidArgumentError(
        "FitSimilarity: weights must be finite, >= 0 and not all zero");
  }
  const Eigen::RowVector3d mu_s = (w.transpose() * source) / total;
  const Eigen::RowVector3d mu_t = (w.transpose() * target) / total;
  Eigen::Matrix3d sigma = Eigen::Matrix3d::Zero();
  double var_s = 0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d s = (source.row(i) - mu_s).transpose();
    const Eigen::Vector3d t = (target.row(i) - mu_t).transpose();
    sigma += w[i] * t * s.transpose();
    var_s += w[i] * s.squaredNorm();
  }
  sigma /= total;
  var_s /= total;
  if (!(var_s > 1e-24)) {
    return absl::InvalidArgumentError(
        "FitSimilarity: source points coincide (zero spread)");
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(
      sigma, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d d = svd.singularValues();
  if (!(d[1] > 1e-12 * std::max(d[0], 1e-300))) {
    return absl::InvalidArgumentError(
        "FitSimilarity: points are collinear; rotation undetermined");
  }
  Eigen::Vector3d s_diag(1, 1, 1);
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) {
    s_diag[2] = -1;
  }
  Similarity out;
  out.rotation =
      svd.matrixU() * s_diag.asDiagonal() * svd.matrixV().transpose();
  out.scale = with_scale ? d.dot(s_diag) / var_s : 1.0;
  out.translation = mu_t - out.scale * mu_s * out.rotation.transpose();
  return out;
}

absl::Status AlignmentOptions::Validate() const {
  if (!(target_unit_mm >= 0) || !std::isfinite(target_unit_mm)) {
    return absl::InvalidArgumentError(
        "alignment: target_unit_mm must be finite and >= 0 (0: detect)");
  }
  if (max_iterations < 0) {
    return absl::InvalidArgumentError("alignment: max_iterations must be >= 0");
  }
  if (!(tolerance_mm >= 0)) {
    return absl::InvalidArgumentError("alignment: tolerance_mm must be >= 0");
  }
  if (!(max_proportion >= 1) || !std::isfinite(max_proportion)) {
    return absl::InvalidArgumentError(
        "alignment: max_proportion must be finite and >= 1");
  }
  if (!(max_rotation_degrees > 0 && max_rotation_degrees <= 180)) {
    return absl::InvalidArgumentError(
        "alignment: max_rotation_degrees must be in (0, 180]");
  }
  if (!std::isfinite(outlier_factor)) {
    return absl::InvalidArgumentError("alignment: outlier_factor not finite");
  }
  if (max_points < 3) {
    return absl::InvalidArgumentError("alignment: max_points must be >= 3");
  }
  return absl::OkStatus();
}

std::string AlignmentSummary::BriefReport() const {
  return absl::StrFormat(
      "alignment: units %s, face size %.3f x the template's, %d iterations "
      "(best of %d starts), RMS %.3f -> %.3f mm%s",
      UnitsName(target_unit_mm), proportion, iterations, starts, initial_rms_mm,
      final_rms_mm, converged ? " (converged)" : "");
}

namespace {

// Closest template points for every row of `points`; returns squared
// distances and fills `closest` and the unit face normals there.
Eigen::VectorXd ClosestPoints(const TriangleAabbTree& tree,
                              const Positions& points, Positions* closest,
                              Positions* normals) {
  const int n = static_cast<int>(points.rows());
  closest->resize(n, 3);
  normals->resize(n, 3);
  Eigen::VectorXd d2(n);
  ParallelFor(0, n, [&](int i) {
    const TriangleAabbTree::Hit hit = tree.Closest(points.row(i).transpose());
    closest->row(i) = hit.point.transpose();
    normals->row(i) = hit.normal.transpose();
    d2[i] = hit.squared_distance;
  });
  return d2;
}

double RotationAngleDegrees(const Eigen::Matrix3d& r) {
  const double c = std::clamp((r.trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
}

// Weights of 0 for pairs farther than factor * median distance.
Eigen::VectorXd InlierWeights(const Eigen::VectorXd& d2, double factor) {
  const int n = static_cast<int>(d2.size());
  Eigen::VectorXd w = Eigen::VectorXd::Ones(n);
  if (factor <= 0) return w;
  std::vector<double> sorted(d2.data(), d2.data() + n);
  std::nth_element(sorted.begin(), sorted.begin() + n / 2, sorted.end());
  const double limit = factor * factor * sorted[n / 2];
  if (!(limit > 0)) return w;
  for (int i = 0; i < n; ++i) {
    if (d2[i] > limit) w[i] = 0;
  }
  if (w.sum() < 7) w.setOnes();
  return w;
}

// One Gauss-Newton step of point-to-plane ICP for a similarity: solves for a
// small rotation w, translation tau and scale change sigma about the
// centroid c of y, and composes it onto `current`.
Similarity PointToPlaneStep(const Similarity& current, const Positions& y,
                            const Positions& closest, const Positions& normals,
                            const Eigen::VectorXd& w,
                            const AlignmentOptions& options) {
  const int n = static_cast<int>(y.rows());
  const double total = w.sum();
  const Eigen::RowVector3d c = (w.transpose() * y) / total;
  // Unknowns: [w (3), tau (3), sigma (1)].
  Eigen::Matrix<double, 7, 7> jtj = Eigen::Matrix<double, 7, 7>::Zero();
  Eigen::Matrix<double, 7, 1> jtr = Eigen::Matrix<double, 7, 1>::Zero();
  for (int i = 0; i < n; ++i) {
    if (w[i] == 0) continue;
    const Eigen::Vector3d yc = (y.row(i) - c).transpose();
    const Eigen::Vector3d nrm = normals.row(i).transpose();
    Eigen::Matrix<double, 7, 1> row;
    row.head<3>() = yc.cross(nrm);
    row.segment<3>(3) = nrm;
    row[6] = yc.dot(nrm);
    const double r = (closest.row(i) - y.row(i)).dot(normals.row(i));
    jtj += w[i] * row * row.transpose();
    jtr += w[i] * r * row;
  }
  // Damping keeps directions the surface does not constrain (sliding along
  // a flat region) at zero instead of undetermined.
  const double damping = 1e-6 * (jtj.trace() / 7 + 1e-12);
  jtj.diagonal().array() += damping;
  if (!options.with_rotation) {
    jtj.block<3, 7>(0, 0).setZero();
    jtj.block<7, 3>(0, 0).setZero();
    jtj.block<3, 3>(0, 0).setIdentity();
    jtr.head<3>().setZero();
  }
  if (!options.with_scale) {
    jtj.row(6).setZero();
    jtj.col(6).setZero();
    jtj(6, 6) = 1;
    jtr[6] = 0;
  }
  Eigen::Matrix<double, 7, 1> delta = jtj.ldlt().solve(jtr);
  // Trust region: the linearisation holds for small steps only, and far from
  // the solution (a first start a few millimetres off) it can ask for a
  // shrink towards the centroid that no later step undoes. At most 0.1 rad
  // and 10% of scale per step; the translation follows from the solve.
  const double angle_step = delta.head<3>().norm();
  if (angle_step > 0.1) delta.head<3>() *= 0.1 / angle_step;
  delta[6] = std::clamp(delta[6], -0.1, 0.1);
  const Eigen::Vector3d omega = delta.head<3>();
  const double angle = omega.norm();
  const Eigen::Matrix3d r_step =
      angle > 0 ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix()
                : Eigen::Matrix3d::Identity();
  const double s_step = 1.0 + delta[6];
  // x -> c + s_step * R_step * (current(x) - c) + tau
  Similarity next;
  next.scale = s_step * current.scale;
  next.rotation = r_step * current.rotation;
  next.translation = s_step * (current.translation - c) * r_step.transpose() +
                     c + delta.segment<3>(3).transpose();
  return next;
}

// Mean of the points whose z lies in the top 2% of the z range: the nose tip
// region of a face delivered looking along +z.
Eigen::RowVector3d FrontPoint(const Positions& p) {
  const double top = p.col(2).maxCoeff();
  const double cut = top - 0.02 * (top - p.col(2).minCoeff());
  Eigen::RowVector3d sum = Eigen::RowVector3d::Zero();
  int count = 0;
  for (int i = 0; i < p.rows(); ++i) {
    if (p(i, 2) >= cut) {
      sum += p.row(i);
      ++count;
    }
  }
  return sum / std::max(count, 1);
}

// Millimetres per target unit from the two meshes' sizes: mm, cm or m,
// whichever puts the target's bounding-box diagonal nearest 1.5 times the
// template's (a head or a bust around a face mask; it accepts 0.5 to 4.7
// times). Units a factor 10 apart are told apart this way; inches (2.54 cm)
// are not, and must be given.
double DetectUnits(double template_diagonal_mm, double target_diagonal) {
  double best = kMillimetre, best_error = 1e300;
  for (double unit : {kMillimetre, kCentimetre, kMetre}) {
    const double error = std::abs(
        std::log(target_diagonal * unit / (1.5 * template_diagonal_mm)));
    if (error < best_error) {
      best = unit;
      best_error = error;
    }
  }
  return best;
}

struct IcpRun {
  Similarity template_to_target;
  double initial_rms_mm = 0, final_rms_mm = 0;
  int iterations = 0;
  bool converged = false;
};

// Closest target points of the moved template points; squared distances in
// template millimetres (divided by the similarity's scale), and pair
// weights: outliers and pairs whose normals face away get 0.
Eigen::VectorXd TemplatePairs(const TriangleAabbTree& target_tree,
                              const Similarity& x, const Positions& points,
                              const Positions& normals,
                              const AlignmentOptions& options, Positions* y,
                              Positions* closest, Positions* closest_normals,
                              Eigen::VectorXd* weights) {
  *y = x.Apply(points);
  Eigen::VectorXd d2 = ClosestPoints(target_tree, *y, closest, closest_normals);
  d2 /= x.scale * x.scale;
  *weights = InlierWeights(d2, options.outlier_factor);
  const Positions n = x.Rotate(normals);
  for (int i = 0; i < d2.size(); ++i) {
    if (n.row(i).dot(closest_normals->row(i)) < 0) (*weights)[i] = 0;
  }
  if (weights->sum() < 7) weights->setOnes();
  return d2;
}

double WeightedRms(const Eigen::VectorXd& d2, const Eigen::VectorXd& w) {
  return std::sqrt(w.dot(d2) / std::max(w.sum(), 1e-300));
}

// ICP of the template points onto the target surface (millimetres) from
// `start`; the similarity's scale stays within max_proportion of 1.
IcpRun RunIcp(const TriangleAabbTree& target_tree, const Positions& points,
              const Positions& normals, const Similarity& start,
              const AlignmentOptions& options) {
  IcpRun run;
  run.template_to_target = start;
  Positions y, closest, closest_normals;
  Eigen::VectorXd w;
  Eigen::VectorXd d2 =
      TemplatePairs(target_tree, start, points, normals, options, &y, &closest,
                    &closest_normals, &w);
  const double rms = WeightedRms(d2, w);
  run.initial_rms_mm = run.final_rms_mm = rms;
  Similarity current = start;
  int still_count = 0;
  for (int it = 0; it < options.max_iterations; ++it) {
    const Similarity next =
        PointToPlaneStep(current, y, closest, closest_normals, w, options);
    const double proportion = next.scale;
    if (!next.rotation.allFinite() || !std::isfinite(next.scale) ||
        !(proportion * options.max_proportion >= 1) ||
        !(proportion <= options.max_proportion) ||
        RotationAngleDegrees(next.rotation) > options.max_rotation_degrees) {
      break;  // diverging or out of range: keep the last good alignment
    }
    Positions next_y, next_closest, next_normals;
    Eigen::VectorXd next_w;
    const Eigen::VectorXd next_d2 =
        TemplatePairs(target_tree, next, points, normals, options, &next_y,
                      &next_closest, &next_normals, &next_w);
    const double next_rms = WeightedRms(next_d2, next_w);
    run.iterations = it + 1;
    // Point-to-plane steps need not lower the closest-point RMS every time
    // (pairs change, outliers come and go): keep going, remember the best,
    // stop after three steps that did not better it by the tolerance (on a
    // surface that leaves a direction free, such as a dome's turn about its
    // axis, later steps would only wander along it).
    current = next;
    y = std::move(next_y);
    closest = std::move(next_closest);
    closest_normals = std::move(next_normals);
    w = std::move(next_w);
    if (next_rms < run.final_rms_mm - options.tolerance_mm) {
      still_count = 0;
    } else if (++still_count >= 3) {
      run.converged = true;
    }
    if (next_rms < run.final_rms_mm) {
      run.template_to_target = current;
      run.final_rms_mm = next_rms;
    }
    if (run.converged) break;
  }
  return run;
}

// INVALID_ARGUMENT naming `mesh` when a triangle's vertex is out of range.
absl::Status CheckTriangles(const Triangles& triangles, Eigen::Index vertices,
                            const char* mesh) {
  for (int t = 0; t < triangles.rows(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const int v = triangles(t, k);
      if (v < 0 || v >= vertices) {
        return absl::InvalidArgumentError(absl::StrCat(
            mesh, ": triangle ", t, " has vertex ", v, " out of range"));
      }
    }
  }
  return absl::OkStatus();
}

absl::Status BuildTemplateTree(const Positions& template_positions,
                               const Triangles& template_triangles,
                               TriangleAabbTree* tree) {
  NFDT_RETURN_IF_ERROR(CheckTriangles(
      template_triangles, template_positions.rows(), "template neutral"));
  tree->Build(template_positions, template_triangles);
  if (tree->num_triangles() == 0) {
    return absl::InvalidArgumentError(
        "template neutral: no triangle of non-zero area");
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<Alignment> AlignToTemplate(const Positions& template_positions,
                                          const Triangles& template_triangles,
                                          const Positions& target_positions,
                                          const Triangles& target_triangles,
                                          const AlignmentOptions& options,
                                          AlignmentSummary* summary) {
  NFDT_RETURN_IF_ERROR(options.Validate());
  AlignmentSummary local;
  AlignmentSummary& s = summary ? *summary : local;
  s = AlignmentSummary();
  if (FindNonFinite(template_positions).first >= 0) {
    return absl::InvalidArgumentError(
        "alignment: template neutral has a non-finite coordinate");
  }
  if (FindNonFinite(target_positions).first >= 0) {
    return absl::InvalidArgumentError(
        "alignment: target neutral has a non-finite coordinate");
  }
  if (template_positions.rows() < 3 || target_positions.rows() < 3) {
    return absl::InvalidArgumentError(
        "alignment: a mesh has fewer than 3 vertices");
  }
  if (!(ComputeBounds(template_positions).diagonal() > 0) ||
      !(ComputeBounds(target_positions).diagonal() > 0)) {
    return absl::InvalidArgumentError(
        "alignment: a mesh has all its vertices at one point");
  }
  NFDT_RETURN_IF_ERROR(CheckTriangles(
      template_triangles, template_positions.rows(), "template neutral"));
  NFDT_RETURN_IF_ERROR(CheckTriangles(target_triangles, target_positions.rows(),
                                      "target neutral"));
  // The template's points (a strided subset) and normals.
  const Positions all_normals =
      VertexNormals(template_positions, template_triangles);
  const int n = static_cast<int>(template_positions.rows());
  const int stride =
      std::max(1, (n + options.max_points - 1) / options.max_points);
  std::vector<int> picked;
  for (int i = 0; i < n; i += stride) {
    if (all_normals.row(i).squaredNorm() > 0) picked.push_back(i);
  }
  if (picked.size() < 3) {
    return absl::InvalidArgumentError(
        "template neutral: fewer than 3 vertices on non-degenerate faces");
  }
  Positions points(picked.size(), 3), normals(picked.size(), 3);
  for (size_t k = 0; k < picked.size(); ++k) {
    points.row(k) = template_positions.row(picked[k]);
    normals.row(k) = all_normals.row(picked[k]);
  }
  const double unit =
      options.target_unit_mm > 0
          ? options.target_unit_mm
          : DetectUnits(ComputeBounds(template_positions).diagonal(),
                        ComputeBounds(target_positions).diagonal());
  // ICP runs in millimetres whatever the target's units, so a mesh in cm
  // aligns exactly as the same mesh in mm does.
  const Positions target_mm = unit * target_positions;
  TriangleAabbTree target_tree;
  target_tree.Build(target_mm, target_triangles, 0.0);
  if (target_tree.num_triangles() == 0) {
    return absl::InvalidArgumentError(
        "target neutral: no triangle of non-zero area (the alignment needs "
        "its surface)");
  }
  AlignmentOptions icp_options = options;
  if (!options.with_scale) icp_options.max_proportion = 1.0;
  const Eigen::RowVector3d c_tmpl = template_positions.colwise().mean();
  const Eigen::RowVector3d front_tmpl = FrontPoint(template_positions);
  const Eigen::RowVector3d c_tgt = target_mm.colwise().mean();
  const Eigen::RowVector3d front_tgt = FrontPoint(target_mm);
  IcpRun best;
  for (int start = 0; start < 2; ++start) {
    Similarity x;  // template -> target, both millimetres
    const Eigen::RowVector3d from = start == 0 ? front_tmpl : c_tmpl;
    const Eigen::RowVector3d to = start == 0 ? front_tgt : c_tgt;
    x.translation = to - from;
    IcpRun run = RunIcp(target_tree, points, normals, x, icp_options);
    ++s.starts;
    if (start == 0 || run.final_rms_mm < best.final_rms_mm) best = run;
  }
  s.iterations = best.iterations;
  s.initial_rms_mm = best.initial_rms_mm;
  s.final_rms_mm = best.final_rms_mm;
  s.converged = best.converged;
  s.target_unit_mm = unit;
  s.proportion = best.template_to_target.scale;
  // Into the target's units.
  Similarity x = best.template_to_target;
  x.scale /= unit;
  x.translation /= unit;
  Alignment out;
  out.target_unit_mm = unit;
  out.target_to_template = x.Inverse();
  // At its own size: units and rotation of the inverse, translated so that
  // the template's centroid and its image agree.
  out.placement.scale = unit;
  out.placement.rotation = x.rotation.transpose();
  out.placement.translation = c_tmpl - unit * x.Apply(c_tmpl) * x.rotation;
  return out;
}

absl::Status CorrespondenceOptions::Validate() const {
  NFDT_RETURN_IF_ERROR(alignment.Validate());
  if (!(part_distance_mm > 0) || !(full_coverage_mm >= 0) ||
      !(zero_coverage_mm > full_coverage_mm) ||
      !std::isfinite(zero_coverage_mm)) {
    return absl::InvalidArgumentError(
        "correspondence: need part_distance_mm > 0 and 0 <= "
        "full_coverage_mm < zero_coverage_mm (finite)");
  }
  if (smooth_extension &&
      (!(still_mm > full_coverage_mm) || !std::isfinite(still_mm))) {
    return absl::InvalidArgumentError(
        "correspondence: need full_coverage_mm < still_mm (finite) for the "
        "smooth extension");
  }
  if (!(hidden_full_mm >= 0) || !(hidden_zero_mm > hidden_full_mm) ||
      !std::isfinite(hidden_zero_mm)) {
    return absl::InvalidArgumentError(
        "correspondence: need 0 <= hidden_full_mm < hidden_zero_mm (finite)");
  }
  if (!(attached_part_mm >= 0) || !std::isfinite(attached_part_mm)) {
    return absl::InvalidArgumentError(
        "correspondence: attached_part_mm must be finite and >= 0");
  }
  if (!(part_max_normal_degrees > 0 && part_max_normal_degrees <= 180)) {
    return absl::InvalidArgumentError(
        "correspondence: part_max_normal_degrees must be in (0, 180]");
  }
  if (!(part_min_fraction >= 0 && part_min_fraction <= 1) ||
      !(part_min_template_fraction >= 0)) {
    return absl::InvalidArgumentError(
        "correspondence: part_min_fraction must be in [0, 1] and "
        "part_min_template_fraction >= 0");
  }
  NFDT_RETURN_IF_ERROR(travel.Validate());
  return fitting.Validate();
}

std::string CorrespondenceSummary::BriefReport() const {
  return absl::StrCat(
      head_located ? head.BriefReport() + "; " : "", alignment.BriefReport(),
      "; ", openings, openings.empty() ? "" : "; ", travel,
      travel.empty() ? "" : "; ", fit.BriefReport(),
      absl::StrFormat("; %d of %d parts covered", parts_covered, parts),
      parts_attached > 0 ? absl::StrFormat(", %d attached", parts_attached)
                         : std::string(),
      absl::StrFormat(" (%d vertices", covered_vertices),
      extended_vertices > 0
          ? absl::StrFormat(", %d moved by the smooth extension",
                            extended_vertices)
          : std::string(),
      absl::StrFormat("); closest-point distance mean %.3f, max %.3f mm",
                      mean_distance_mm, max_distance_mm));
}

namespace {

// Per-vertex area (a third of each adjacent triangle's), #V.
Eigen::VectorXd VertexAreas(const Positions& p, const Triangles& triangles) {
  Eigen::VectorXd area = Eigen::VectorXd::Zero(p.rows());
  for (int t = 0; t < triangles.rows(); ++t) {
    const Eigen::RowVector3d e1 =
        p.row(triangles(t, 1)) - p.row(triangles(t, 0));
    const Eigen::RowVector3d e2 =
        p.row(triangles(t, 2)) - p.row(triangles(t, 0));
    const double a = 0.5 * e1.cross(e2).norm() / 3.0;
    for (int k = 0; k < 3; ++k) area[triangles(t, k)] += a;
  }
  return area;
}

// Which connected parts of the (aligned) target lie on the template: see
// CorrespondenceOptions. Returns a flag per part.
std::vector<bool> CoveredParts(const TriangleAabbTree& template_tree,
                               double template_area, const Positions& aligned,
                               const Triangles& target_triangles,
                               const std::vector<int>& part, int num_parts,
                               const CorrespondenceOptions& options) {
  const int n = static_cast<int>(aligned.rows());
  const Positions normals = VertexNormals(aligned, target_triangles);
  const Eigen::VectorXd area = VertexAreas(aligned, target_triangles);
  const double cos_max =
      std::cos(options.part_max_normal_degrees * M_PI / 180.0);
  std::vector<char> near(n, 0);
  ParallelFor(0, n, [&](int i) {
    const TriangleAabbTree::Hit hit =
        template_tree.Closest(aligned.row(i).transpose());
    near[i] = hit.squared_distance <=
                  options.part_distance_mm * options.part_distance_mm &&
              normals.row(i).dot(hit.normal.transpose()) >= cos_max;
  });
  std::vector<double> total(num_parts, 0), covered(num_parts, 0);
  for (int i = 0; i < n; ++i) {
    total[part[i]] += area[i];
    if (near[i]) covered[part[i]] += area[i];
  }
  std::vector<bool> keep(num_parts);
  for (int k = 0; k < num_parts; ++k) {
    keep[k] =
        total[k] > 0 &&
        (covered[k] >= options.part_min_fraction * total[k] ||
         covered[k] >= options.part_min_template_fraction * template_area);
  }
  return keep;
}

// The fit's features from matched openings: template lines onto target
// lines (points at the same fraction of the way from corner to corner), and
// the side labels of the matched ones.
FitFeatures OpeningFeatures(const Openings& tmpl, const Openings& target,
                            const Positions& template_positions,
                            const Positions& aligned) {
  FitFeatures f;
  f.template_side = tmpl.side;
  f.target_side = target.side;
  std::vector<Eigen::RowVector3d> points;
  for (size_t k = 0; k < tmpl.openings.size(); ++k) {
    const Opening& t = tmpl.openings[k];
    const Opening& o = target.openings[k];
    if (!o.found()) {
      for (int& l : f.template_side)
        if (l == static_cast<int>(2 * k + 1) ||
            l == static_cast<int>(2 * k + 2))
          l = 0;
      continue;
    }
    for (int s = 0; s < 2; ++s) {
      const std::vector<int>& tl = s == 0 ? t.upper : t.lower;
      const std::vector<int>& ol = s == 0 ? o.upper : o.lower;
      // Each template line vertex at its fraction of the way from corner to
      // corner, onto the target line's point at the same fraction.
      const Eigen::RowVector3d t_from = template_positions.row(t.upper.front());
      const Eigen::RowVector3d axis =
          template_positions.row(t.upper.back()) - t_from;
      std::vector<double> fraction;
      for (int v : tl)
        fraction.push_back(
            std::clamp((template_positions.row(v) - t_from).dot(axis) /
                           std::max(axis.squaredNorm(), 1e-300),
                       0.0, 1.0));
      const Positions at =
          PointsAcrossLine(aligned, ol, aligned.row(o.upper.front()),
                           aligned.row(o.upper.back()), fraction);
      for (size_t i = 0; i < tl.size(); ++i) {
        f.template_vertices.push_back(tl[i]);
        points.push_back(at.row(static_cast<Eigen::Index>(i)));
      }
    }
  }
  f.target_points.resize(static_cast<Eigen::Index>(points.size()), 3);
  for (size_t i = 0; i < points.size(); ++i)
    f.target_points.row(static_cast<Eigen::Index>(i)) = points[i];
  return f;
}

// The template's vertices off its visible skin (`skin`, #Vtemplate, empty:
// all visible) on a part that has visible skin: an inner mouth behind
// closed lips, a socket. Closed parts of their own (eyeballs, teeth) are not
// among them. #Vtemplate flags, all false on a face mask.
std::vector<bool> HiddenSkinSide(const Mesh& template_neutral,
                                 const std::vector<bool>& skin) {
  const int n = template_neutral.num_vertices();
  std::vector<bool> hidden(n, false);
  if (skin.empty()) return hidden;
  int parts = 0;
  const std::vector<int> part =
      ConnectedComponents(n, template_neutral.faces, &parts);
  std::vector<bool> has_skin(parts, false);
  for (int v = 0; v < n; ++v)
    if (skin[v]) has_skin[part[v]] = true;
  for (int v = 0; v < n; ++v) hidden[v] = !skin[v] && has_skin[part[v]];
  return hidden;
}

double Smoothstep(double x, double full, double zero) {
  if (x <= full) return 1.0;
  if (x >= zero) return 0.0;
  const double t = (x - full) / (zero - full);
  return 1.0 - t * t * (3.0 - 2.0 * t);
}

// See CorrespondenceOptions::attached_part_mm: a part the face does not
// cover, with a border (not closed like an eyeball or a tooth) and vertices
// within attached_part_mm of the visible skin (its roots), moves with the
// skin under its roots: every vertex takes the skin vertex under the root
// nearest to it along the part (a lash tip with its lash's root, not with
// whatever skin lies nearest the tip). `tree` holds `skin_triangles` (the
// skin's); `before` is the correspondence of the skin. Returns how many
// parts were attached.
int FollowRootedParts(
    const std::vector<bool>& skin, const Positions& aligned,
    const std::vector<std::vector<int>>& nbr, const std::vector<bool>& border,
    const std::vector<bool>& kept, const std::vector<int>& part,
    const TriangleAabbTree& tree, const Triangles& skin_triangles,
    const Correspondence& before, const CorrespondenceOptions& options,
    Correspondence* c, std::vector<int>* follows) {
  const int n = static_cast<int>(aligned.rows());
  if (!(options.attached_part_mm > 0) || tree.num_triangles() == 0) return 0;
  const int parts =
      part.empty() ? 0 : *std::max_element(part.begin(), part.end()) + 1;
  std::vector<bool> open(parts, false);  // parts with a border
  for (int v = 0; v < n; ++v)
    if (border[v]) open[part[v]] = true;
  // Roots and the skin vertex under each.
  std::vector<int> root_skin(n, -1);
  ParallelFor(0, n, [&](int v) {
    if (skin[v] || kept[part[v]] || !open[part[v]]) return;
    const TriangleAabbTree::Hit hit = tree.Closest(aligned.row(v).transpose());
    if (hit.squared_distance >
        options.attached_part_mm * options.attached_part_mm)
      return;
    int k = 0;
    hit.barycentric.maxCoeff(&k);
    root_skin[v] = skin_triangles(hit.triangle, k);
  });
  std::vector<int> source(n, -1);
  std::vector<double> dist(n, std::numeric_limits<double>::infinity());
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  std::vector<bool> attached(parts, false);
  for (int v = 0; v < n; ++v) {
    if (root_skin[v] < 0) continue;
    source[v] = root_skin[v];
    dist[v] = 0;
    attached[part[v]] = true;
    queue.push({0.0, v});
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > dist[v]) continue;
    for (int w : nbr[v]) {
      const double dw = d + (aligned.row(v) - aligned.row(w)).norm();
      if (dw < dist[w]) {
        dist[w] = dw;
        source[w] = source[v];
        queue.push({dw, w});
      }
    }
  }
  for (int v = 0; v < n; ++v) {
    const int from = source[v];
    if (from < 0) continue;
    c->triangle[v] = before.triangle[from];
    c->barycentric.row(v) = before.barycentric.row(from);
    c->coverage[v] = before.coverage[from];
    (*follows)[v] = from;
  }
  return static_cast<int>(std::count(attached.begin(), attached.end(), true));
}

// See CorrespondenceOptions::hidden_full_mm and attached_part_mm: vertices
// of covered parts off the visible skin, and of open parts rooted on it, take
// the correspondence of a skin vertex. `follows` (#V) gets that vertex, or -1.
// Returns the number of attached parts.
int FollowTheSkin(const std::vector<bool>& skin, const Positions& aligned,
                  const PolygonFaces& faces, const std::vector<bool>& kept,
                  const std::vector<int>& part,
                  const CorrespondenceOptions& options, Correspondence* c,
                  std::vector<int>* follows) {
  const int n = static_cast<int>(aligned.rows());
  const std::vector<std::vector<int>> nbr = VertexNeighbours(n, faces);
  follows->assign(n, -1);
  std::vector<int> source(n, -1);
  std::vector<double> depth(n, std::numeric_limits<double>::infinity());
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  for (int v = 0; v < n; ++v) {
    if (!skin[v]) continue;
    source[v] = v;
    depth[v] = 0;
    queue.push({0.0, v});
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > depth[v]) continue;
    for (int w : nbr[v]) {
      const double dw = d + (aligned.row(v) - aligned.row(w)).norm();
      if (dw < depth[w] && dw < options.hidden_zero_mm) {
        depth[w] = dw;
        source[w] = source[v];
        queue.push({dw, w});
      }
    }
  }
  // Parts with no skin: the nearest skin vertex in space.
  Triangles skin_triangles = Triangulate(faces);
  int count = 0;
  for (int t = 0; t < skin_triangles.rows(); ++t) {
    if (skin[skin_triangles(t, 0)] && skin[skin_triangles(t, 1)] &&
        skin[skin_triangles(t, 2)])
      skin_triangles.row(count++) = skin_triangles.row(t);
  }
  skin_triangles.conservativeResize(count, 3);
  TriangleAabbTree tree;
  tree.Build(aligned, skin_triangles);
  std::vector<bool> skin_part(
      part.empty() ? 0 : *std::max_element(part.begin(), part.end()) + 1,
      false);
  for (int v = 0; v < n; ++v)
    if (skin[v]) skin_part[part[v]] = true;
  const Correspondence before = *c;
  ParallelFor(0, n, [&](int v) {
    if (skin[v] || !kept[part[v]]) return;
    int from = source[v];
    double factor = 1.0;
    if (skin_part[part[v]]) {
      factor =
          Smoothstep(depth[v], options.hidden_full_mm, options.hidden_zero_mm);
      if (from < 0) {
        c->coverage[v] = 0;
        return;
      }
    } else if (tree.num_triangles() > 0) {
      const TriangleAabbTree::Hit hit =
          tree.Closest(aligned.row(v).transpose());
      int k = 0;
      hit.barycentric.maxCoeff(&k);
      from = skin_triangles(hit.triangle, k);
    }
    if (from < 0) return;
    c->triangle[v] = before.triangle[from];
    c->barycentric.row(v) = before.barycentric.row(from);
    c->coverage[v] = before.coverage[from] * factor;
    (*follows)[v] = from;
  });
  return FollowRootedParts(skin, aligned, nbr, BorderVertices(n, Edges(faces)),
                           kept, part, tree, skin_triangles, before, options, c,
                           follows);
}

double Coverage(double distance_mm, const CorrespondenceOptions& options) {
  if (distance_mm <= options.full_coverage_mm) return 1.0;
  if (distance_mm >= options.zero_coverage_mm) return 0.0;
  const double t = (distance_mm - options.full_coverage_mm) /
                   (options.zero_coverage_mm - options.full_coverage_mm);
  return 1.0 - t * t * (3.0 - 2.0 * t);  // smoothstep down
}

// CorrespondenceOptions::smooth_extension: the roles of the covered parts'
// vertices (`aligned`, template millimetres; `border`: the mesh's border
// vertices) and their extension. Skin (`skin`, empty: every vertex) within
// full_coverage_mm of the fitted template is known; skin from still_mm,
// skin on a border beyond zero_coverage_mm and hidden vertices nothing
// leads are still; the rest of the skin and every follower is free.
absl::StatusOr<MotionExtension> ExtendBeyondTheFace(
    const Positions& aligned, const PolygonFaces& faces,
    const std::vector<bool>& border, const std::vector<bool>& kept,
    const std::vector<int>& part, const std::vector<bool>& skin,
    const std::vector<int>& follows, const CorrespondenceOptions& options,
    const Correspondence& c) {
  const int n = static_cast<int>(aligned.rows());
  std::vector<ExtensionRole> roles(n, ExtensionRole::kOutside);
  for (int v = 0; v < n; ++v) {
    if (!kept[part[v]]) continue;
    const double d = c.distance_mm[v];
    if (!follows.empty() && follows[v] >= 0) {
      roles[v] = ExtensionRole::kFree;
    } else if ((!skin.empty() && !skin[v]) || d >= options.still_mm ||
               (border[v] && d > options.zero_coverage_mm)) {
      roles[v] = ExtensionRole::kStill;
    } else if (d <= options.full_coverage_mm) {
      roles[v] = ExtensionRole::kKnown;
    } else {
      roles[v] = ExtensionRole::kFree;
    }
  }
  return MotionExtension::Build(aligned, faces, roles);
}

// ComputeCorrespondence on a target as it is (no head search), both meshes
// and the options validated.
absl::StatusOr<Correspondence> RegisterAsDelivered(
    const Mesh& template_neutral, const Mesh& target_neutral,
    const CorrespondenceOptions& options, CorrespondenceSummary* summary) {
  Correspondence c;
  c.num_template_vertices = template_neutral.num_vertices();
  c.template_triangles = Triangulate(template_neutral.faces);
  TriangleAabbTree tree;
  NFDT_RETURN_IF_ERROR(BuildTemplateTree(template_neutral.positions,
                                         c.template_triangles, &tree));
  CorrespondenceSummary local;
  CorrespondenceSummary& s = summary ? *summary : local;
  s = CorrespondenceSummary();
  const Triangles target_triangles = Triangulate(target_neutral.faces);
  if (options.align) {
    NFDT_ASSIGN_OR_RETURN(
        Alignment alignment,
        AlignToTemplate(template_neutral.positions, c.template_triangles,
                        target_neutral.positions, target_triangles,
                        options.alignment, &s.alignment));
    c.target_to_template = alignment.target_to_template;
    if (!options.keep_pose) {
      c.placement = alignment.placement;
      c.target_unit_mm = alignment.target_unit_mm;
    }
  }
  const Positions aligned =
      c.target_to_template.Apply(target_neutral.positions);
  const int n = target_neutral.num_vertices();

  // The target's parts the template covers; only they pull the fit.
  const std::vector<int> part =
      ConnectedComponents(n, target_neutral.faces, &s.parts);
  const double template_area =
      VertexAreas(template_neutral.positions, c.template_triangles).sum();
  const std::vector<bool> kept = CoveredParts(
      tree, template_area, aligned, target_triangles, part, s.parts, options);
  for (bool k : kept) s.parts_covered += k;
  if (s.parts_covered == 0) {
    return absl::FailedPreconditionError(absl::StrCat(
        "target neutral: no part of it lies on the template's face after "
        "alignment (",
        s.alignment.BriefReport(),
        "); is it a face, facing +z with +y up, in the units given?"));
  }
  PolygonFaces kept_faces;
  for (int f = 0; f < target_neutral.faces.num_faces(); ++f) {
    const int32_t* face = target_neutral.faces.face(f);
    if (kept[part[face[0]]])
      kept_faces.Add(face, target_neutral.faces.arity(f));
  }

  // The openings, matched; their features hold the fit and side labels
  // keep every closest point on its own side.
  FitFeatures features;
  std::vector<bool> target_skin;
  if (options.openings) {
    NFDT_ASSIGN_OR_RETURN(
        const Openings template_openings,
        FindTemplateOpenings(template_neutral, options.opening));
    std::vector<bool> use(n);
    for (int i = 0; i < n; ++i) use[i] = kept[part[i]];
    NFDT_ASSIGN_OR_RETURN(
        const Openings target_openings,
        FindTargetOpenings(template_openings, template_neutral, aligned,
                           target_neutral.faces, use, options.opening));
    s.openings = OpeningsReport(template_openings, target_openings);
    s.template_openings = template_openings;
    target_skin = target_openings.skin;
    s.target_openings = target_openings;
    for (const Opening& o : target_openings.openings)
      s.openings_missing = s.openings_missing || !o.found();
    features = OpeningFeatures(template_openings, target_openings,
                               template_neutral.positions, aligned);
    features.template_free =
        HiddenSkinSide(template_neutral, template_openings.skin);
  }
  // Template triangles a target vertex of the visible skin may take: those
  // of the template's visible skin, when the template has a hidden side (an
  // inner mouth; not its eyeballs or teeth either); every triangle of a
  // face mask.
  bool any_hidden = false;
  for (bool h : features.template_free) any_hidden = any_hidden || h;
  const std::vector<bool>& template_skin = s.template_openings.skin;
  auto on_visible_skin = [&](int t) {
    if (!any_hidden) return true;
    for (int k = 0; k < 3; ++k)
      if (!template_skin[c.template_triangles(t, k)]) return false;
    return true;
  };

  Positions fitted_template;
  if (options.fit) {
    NFDT_ASSIGN_OR_RETURN(
        fitted_template,
        FitTemplateToSurface(template_neutral, aligned, kept_faces,
                             options.fitting, &s.fit, &features));
    // Same triangles, fitted positions: the barycentric coordinates found on
    // the fitted surface name points of the template.
    tree = TriangleAabbTree();
    NFDT_RETURN_IF_ERROR(
        BuildTemplateTree(fitted_template, c.template_triangles, &tree));
  }
  c.triangle.assign(n, -1);
  c.barycentric.resize(n, 3);
  c.distance_mm.resize(n);
  c.coverage.resize(n);
  // A vertex on a border of the target (a lip of a closed mouth slit, an
  // eyelid) is as close to the template's other lip as to its own: its
  // triangle is found from a point half-way to the mean of its neighbours
  // (inside its own faces), then it is projected onto that triangle.
  const std::vector<bool> border =
      BorderVertices(n, Edges(target_neutral.faces));
  const std::vector<std::vector<int>> neighbours =
      VertexNeighbours(n, target_neutral.faces);
  Positions inward = aligned;
  for (int i = 0; i < n; ++i) {
    if (!border[i] || neighbours[i].empty()) continue;
    Eigen::RowVector3d mean = Eigen::RowVector3d::Zero();
    for (int j : neighbours[i]) mean += aligned.row(j);
    mean /= static_cast<double>(neighbours[i].size());
    inward.row(i) += 0.5 * (mean - aligned.row(i));
  }
  const Positions& corners =
      options.fit ? fitted_template : template_neutral.positions;
  // Per side label, the template's triangles off the opposite side (and off
  // its hidden side); label 0 (away from the openings) gets those off the
  // hidden side when there is one. A target vertex off the visible skin and
  // away from the openings searches the whole template.
  int max_side = 0;
  for (int l : features.target_side) max_side = std::max(max_side, l);
  std::vector<TriangleAabbTree> side_trees(max_side + 1);
  std::vector<std::vector<int>> side_triangle(max_side + 1);
  for (int l = any_hidden ? 0 : 1; l <= max_side; ++l) {
    const int opposite = l == 0 ? -1 : OppositeSide(l);
    for (int t = 0; t < c.template_triangles.rows(); ++t) {
      bool off = on_visible_skin(t);
      for (int k = 0; k < 3 && off; ++k)
        off = features.template_side[c.template_triangles(t, k)] != opposite;
      if (off) side_triangle[l].push_back(t);
    }
    Triangles off(static_cast<Eigen::Index>(side_triangle[l].size()), 3);
    for (size_t k = 0; k < side_triangle[l].size(); ++k)
      off.row(static_cast<Eigen::Index>(k)) =
          c.template_triangles.row(side_triangle[l][k]);
    side_trees[l].Build(corners, off);  // hits index side_triangle[l]
  }
  ParallelFor(0, n, [&](int i) {
    const Eigen::Vector3d p = aligned.row(i).transpose();
    const int side = features.target_side.empty() ? 0 : features.target_side[i];
    const bool skin_vertex = !target_skin.empty() && target_skin[i];
    TriangleAabbTree::Hit hit;
    if ((side > 0 || (any_hidden && skin_vertex)) &&
        side_trees[side].num_triangles() > 0) {
      hit = side_trees[side].Closest(inward.row(i).transpose());
      hit.triangle = side_triangle[side][hit.triangle];
    } else {
      hit = tree.Closest(inward.row(i).transpose());
    }
    if (border[i]) {
      const auto t = c.template_triangles.row(hit.triangle);
      hit.point = ClosestPointOnTriangle(
          p, corners.row(t[0]).transpose(), corners.row(t[1]).transpose(),
          corners.row(t[2]).transpose(), &hit.barycentric);
      hit.squared_distance = (hit.point - p).squaredNorm();
    }
    c.triangle[i] = hit.triangle;
    c.barycentric.row(i) = hit.barycentric.transpose();
    c.distance_mm[i] = std::sqrt(hit.squared_distance);
    c.coverage[i] = kept[part[i]] ? Coverage(c.distance_mm[i], options) : 0.0;
  });
  std::vector<int> follows;  // the skin vertex a vertex moves with, or -1
  if (!target_skin.empty()) {
    s.parts_attached = FollowTheSkin(target_skin, aligned, target_neutral.faces,
                                     kept, part, options, &c, &follows);
  }
  if (options.openings) {
    NFDT_ASSIGN_OR_RETURN(
        OpeningTravel travel,
        ComputeOpeningTravel(s.template_openings, template_neutral,
                             s.target_openings,
                             c.placement.Apply(target_neutral.positions),
                             target_neutral.faces, options.travel));
    c.travel = std::move(travel.maps);
    s.travel = travel.BriefReport();
    if (c.travel.rows() == n && !follows.empty()) {
      for (int i = 0; i < n; ++i)
        if (follows[i] >= 0) c.travel.row(i) = c.travel.row(follows[i]);
    }
  }
  if (options.smooth_extension) {
    NFDT_ASSIGN_OR_RETURN(
        c.extension,
        ExtendBeyondTheFace(aligned, target_neutral.faces, border, kept, part,
                            target_skin, follows, options, c));
    s.extended_vertices = static_cast<int>(c.extension.free_vertices().size());
  }
  if (!follows.empty()) c.follows = std::move(follows);
  for (int i = 0; i < n; ++i) s.covered_vertices += c.coverage[i] > 0;
  s.mean_distance_mm = c.distance_mm.mean();
  s.max_distance_mm = c.distance_mm.maxCoeff();
  return c;
}

// The head region of `target` (HeadRegion::vertices) turned upright
// (HeadRegion::rotation), with the faces whose corners all lie in it,
// renumbered.
Mesh HeadMesh(const Mesh& target, const HeadRegion& head) {
  std::vector<int> index(target.num_vertices(), -1);
  Mesh out;
  out.positions.resize(static_cast<Eigen::Index>(head.vertices.size()), 3);
  for (size_t k = 0; k < head.vertices.size(); ++k) {
    index[head.vertices[k]] = static_cast<int>(k);
    out.positions.row(static_cast<Eigen::Index>(k)) =
        target.positions.row(head.vertices[k]) * head.rotation.transpose();
  }
  std::vector<int32_t> face;
  for (int f = 0; f < target.num_faces(); ++f) {
    face.clear();
    for (int i = 0; i < target.faces.arity(f); ++i) {
      const int v = index[target.faces.face(f)[i]];
      if (v < 0) break;
      face.push_back(v);
    }
    if (static_cast<int>(face.size()) == target.faces.arity(f))
      out.faces.Add(face.data(), static_cast<int>(face.size()));
  }
  return out;
}

// `inner` (of the head region, turned upright) for every vertex of the
// target: its similarities composed with the turn, the region's rows in
// place with their coverage faded out towards the region's edge, the rest
// not registered (see Correspondence::distance_mm).
Correspondence ForWholeTarget(const Correspondence& inner,
                              const HeadRegion& head, int num_vertices) {
  Correspondence c;
  c.num_template_vertices = inner.num_template_vertices;
  c.template_triangles = inner.template_triangles;
  c.target_unit_mm = inner.target_unit_mm;
  c.target_to_template = inner.target_to_template;
  c.target_to_template.rotation =
      inner.target_to_template.rotation * head.rotation;
  c.placement = inner.placement;
  c.placement.rotation = inner.placement.rotation * head.rotation;
  c.triangle.assign(num_vertices, 0);
  c.barycentric = Positions::Zero(num_vertices, 3);
  c.barycentric.col(0).setOnes();
  c.distance_mm = Eigen::VectorXd::Constant(
      num_vertices, std::numeric_limits<double>::infinity());
  c.coverage = Eigen::VectorXd::Zero(num_vertices);
  if (inner.travel.size() > 0) {
    c.travel = Eigen::MatrixXd::Zero(num_vertices, 9);
    c.travel.col(0).setOnes();
    c.travel.col(4).setOnes();
    c.travel.col(8).setOnes();
  }
  if (!inner.follows.empty()) c.follows.assign(num_vertices, -1);
  for (size_t k = 0; k < head.vertices.size(); ++k) {
    const int v = head.vertices[k];
    c.triangle[v] = inner.triangle[k];
    c.barycentric.row(v) = inner.barycentric.row(k);
    c.distance_mm[v] = inner.distance_mm[k];
    c.coverage[v] = inner.coverage[k] * head.fade[k];
    if (inner.travel.size() > 0) c.travel.row(v) = inner.travel.row(k);
    if (!inner.follows.empty() && inner.follows[k] >= 0)
      c.follows[v] = head.vertices[inner.follows[k]];
  }
  if (!inner.extension.empty())
    c.extension = inner.extension.Renumbered(head.vertices, num_vertices);
  return c;
}

// Openings found on the head region, renumbered into the whole target.
void OpeningsForWholeTarget(const HeadRegion& head, int num_vertices,
                            Openings* openings) {
  for (std::vector<Opening>* list : {&openings->openings, &openings->margins}) {
    for (Opening& o : *list) {
      for (int& v : o.upper) v = head.vertices[v];
      for (int& v : o.lower) v = head.vertices[v];
    }
  }
  const auto expand = [&](const auto& per_region, auto zero) {
    std::vector<decltype(zero)> out;
    if (per_region.empty()) return out;
    out.assign(num_vertices, zero);
    for (size_t k = 0; k < head.vertices.size(); ++k)
      out[head.vertices[k]] = per_region[k];
    return out;
  };
  openings->side = expand(openings->side, 0);
  openings->skin = expand(openings->skin, false);
}

}  // namespace

absl::StatusOr<Correspondence> ComputeCorrespondence(
    const Mesh& template_neutral, const Mesh& target_neutral,
    const CorrespondenceOptions& options, CorrespondenceSummary* summary) {
  NFDT_RETURN_IF_ERROR(options.Validate());
  if (absl::Status s = template_neutral.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("template neutral: ", s.message()));
  }
  if (absl::Status s = target_neutral.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("target neutral: ", s.message()));
  }
  if (target_neutral.num_vertices() == 0) {
    return absl::InvalidArgumentError("target neutral: no vertices");
  }
  if (options.float32_target) {
    const Positions rounded =
        target_neutral.positions.cast<float>().cast<double>();
    if (rounded != target_neutral.positions) {
      if (const auto [v, axis] = FindNonFinite(rounded); v >= 0) {
        return absl::InvalidArgumentError(
            absl::StrCat("target neutral: vertex ", v,
                         " has a coordinate beyond float32's "
                         "range (axis ",
                         axis, ")"));
      }
      Mesh at_float32 = target_neutral;
      at_float32.positions = rounded;
      CorrespondenceOptions as_given = options;
      as_given.float32_target = false;
      return ComputeCorrespondence(template_neutral, at_float32, as_given,
                                   summary);
    }
  }
  if (!options.align || options.keep_pose || !options.locate_head ||
      target_neutral.num_faces() == 0) {
    return RegisterAsDelivered(template_neutral, target_neutral, options,
                               summary);
  }
  HeadOptions head_options = options.head;
  head_options.target_unit_mm = options.alignment.target_unit_mm;
  HeadSummary head_summary;
  absl::StatusOr<HeadRegion> located =
      LocateHead(target_neutral, head_options, &head_summary);
  if (!located.ok()) {
    return absl::Status(
        located.status().code(),
        absl::StrCat("target neutral: ", located.status().message()));
  }
  const HeadRegion& head = *located;
  CorrespondenceOptions inner = options;
  inner.locate_head = false;
  inner.alignment.target_unit_mm = head.unit_mm;
  // A found turn needs both cues (a neck and the face's side); a given
  // direction is taken as it is.
  const bool turn = !head.rotation.isIdentity(0) &&
                    (head.up_source == HeadRegion::Source::kGiven ||
                     head.front_source == HeadRegion::Source::kGiven ||
                     (head.up_source == HeadRegion::Source::kFound &&
                      head.front_source == HeadRegion::Source::kFound));
  CorrespondenceSummary local;
  CorrespondenceSummary& s = summary ? *summary : local;
  absl::StatusOr<Correspondence> c;
  if (!head.body && !turn) {
    c = RegisterAsDelivered(template_neutral, target_neutral, inner, &s);
  } else {
    const Mesh region = HeadMesh(target_neutral, head);
    c = RegisterAsDelivered(template_neutral, region, inner, &s);
    if (c.ok()) {
      c = ForWholeTarget(*c, head, target_neutral.num_vertices());
      OpeningsForWholeTarget(head, target_neutral.num_vertices(),
                             &s.target_openings);
      s.covered_vertices = 0;
      for (int i = 0; i < c->num_target_vertices(); ++i)
        s.covered_vertices += c->coverage[i] > 0;
    }
  }
  s.head_located = true;
  s.head = std::move(head_summary);
  if (!c.ok()) {
    return absl::Status(
        c.status().code(),
        absl::StrCat(c.status().message(), " (", s.head.BriefReport(), ")"));
  }
  return c;
}

std::vector<int> Correspondence::CoveredVertices() const {
  std::vector<int> out;
  for (int i = 0; i < num_target_vertices(); ++i) {
    if (coverage.size() == 0 || coverage[i] > 0) out.push_back(i);
  }
  return out;
}

std::vector<int> Correspondence::LeadingVertices() const {
  std::vector<int> out;
  for (int i = 0; i < num_target_vertices(); ++i) {
    const bool covered = coverage.size() == 0 || coverage[i] > 0;
    const bool follower = !follows.empty() && follows[i] >= 0;
    if (covered && !follower) out.push_back(i);
  }
  return out;
}

absl::Status Correspondence::Complete(Positions* displacements) const {
  if (displacements->rows() != num_target_vertices()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "correspondence: ", displacements->rows(), " displacements for ",
        num_target_vertices(), " target vertices"));
  }
  if (!extension.empty()) NFDT_RETURN_IF_ERROR(extension.Apply(displacements));
  return CopyFollowers(displacements);
}

absl::Status Correspondence::CopyFollowers(Positions* displacements) const {
  if (displacements->rows() != num_target_vertices()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "correspondence: ", displacements->rows(), " displacements for ",
        num_target_vertices(), " target vertices"));
  }
  if (follows.empty()) return absl::OkStatus();
  for (int v = 0; v < num_target_vertices(); ++v) {
    const int from = follows[v];
    if (from < 0) continue;
    const double lead = coverage.size() > 0 ? coverage[from] : 1.0;
    const double own = coverage.size() > 0 ? coverage[v] : 1.0;
    if (lead > 0) {
      displacements->row(v) = displacements->row(from) * (own / lead);
    } else {
      displacements->row(v).setZero();
    }
  }
  return absl::OkStatus();
}

Correspondence Correspondence::Rows(const std::vector<int>& rows) const {
  Correspondence out;
  out.num_template_vertices = num_template_vertices;
  out.target_to_template = target_to_template;
  out.placement = placement;
  out.target_unit_mm = target_unit_mm;
  out.template_triangles = template_triangles;
  const Eigen::Index n = static_cast<Eigen::Index>(rows.size());
  out.triangle.resize(rows.size());
  out.barycentric.resize(n, 3);
  out.distance_mm.resize(n);
  if (coverage.size() > 0) out.coverage.resize(n);
  if (travel.size() > 0) out.travel.resize(n, 9);
  for (Eigen::Index k = 0; k < n; ++k) {
    const int r = rows[k];
    out.triangle[k] = triangle[r];
    out.barycentric.row(k) = barycentric.row(r);
    out.distance_mm[k] = distance_mm[r];
    if (coverage.size() > 0) out.coverage[k] = coverage[r];
    if (travel.size() > 0) out.travel.row(k) = travel.row(r);
  }
  return out;
}

absl::StatusOr<Positions> Correspondence::ToTargetDisplacements(
    const Positions& template_frame_displacements) const {
  if (template_frame_displacements.rows() != num_target_vertices()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "correspondence: ", template_frame_displacements.rows(),
        " displacements for ", num_target_vertices(), " target vertices"));
  }
  Positions d = template_frame_displacements;
  if (travel.rows() == d.rows()) {
    for (Eigen::Index i = 0; i < d.rows(); ++i) {
      const Eigen::RowVector3d in = d.row(i);
      for (int r = 0; r < 3; ++r)
        d(i, r) = travel(i, 3 * r) * in[0] + travel(i, 3 * r + 1) * in[1] +
                  travel(i, 3 * r + 2) * in[2];
    }
  }
  Positions out = placement.Inverse().ApplyLinear(d);
  if (coverage.size() == out.rows()) out.array().colwise() *= coverage.array();
  return out;
}

namespace {
template <typename T>
absl::Status InterpolateImpl(const Correspondence& c, const T* values, int rows,
                             int k, T* out) {
  if (rows != c.num_template_vertices) {
    return absl::InvalidArgumentError(absl::StrCat(
        "correspondence: per-template-vertex values have ", rows,
        " rows, the template has ", c.num_template_vertices, " vertices"));
  }
  if (k < 0) return absl::InvalidArgumentError("correspondence: k < 0");
  const int n = c.num_target_vertices();
  for (int i = 0; i < n; ++i) {
    const auto tri = c.template_triangles.row(c.triangle[i]);
    const T w0 = static_cast<T>(c.barycentric(i, 0));
    const T w1 = static_cast<T>(c.barycentric(i, 1));
    const T w2 = static_cast<T>(c.barycentric(i, 2));
    const T* r0 = values + static_cast<size_t>(tri[0]) * k;
    const T* r1 = values + static_cast<size_t>(tri[1]) * k;
    const T* r2 = values + static_cast<size_t>(tri[2]) * k;
    T* o = out + static_cast<size_t>(i) * k;
    for (int j = 0; j < k; ++j) o[j] = w0 * r0[j] + w1 * r1[j] + w2 * r2[j];
  }
  return absl::OkStatus();
}

template <typename Matrix>
absl::StatusOr<Matrix> InterpolateMatrix(const Correspondence& c,
                                         const Matrix& values) {
  using Scalar = typename Matrix::Scalar;
  using RowMajor =
      Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const RowMajor in = values;
  RowMajor out(c.num_target_vertices(), values.cols());
  NFDT_RETURN_IF_ERROR(
      InterpolateImpl<Scalar>(c, in.data(), static_cast<int>(in.rows()),
                              static_cast<int>(in.cols()), out.data()));
  return Matrix(out);
}
}  // namespace

absl::StatusOr<Eigen::MatrixXd> Correspondence::Interpolate(
    const Eigen::MatrixXd& per_template_vertex) const {
  return InterpolateMatrix(*this, per_template_vertex);
}

absl::StatusOr<Eigen::MatrixXf> Correspondence::Interpolate(
    const Eigen::MatrixXf& per_template_vertex) const {
  return InterpolateMatrix(*this, per_template_vertex);
}

absl::StatusOr<Positions> Correspondence::InterpolatePositions(
    const Positions& per_template_vertex) const {
  Positions out(num_target_vertices(), 3);
  NFDT_RETURN_IF_ERROR(InterpolateImpl<double>(
      *this, per_template_vertex.data(),
      static_cast<int>(per_template_vertex.rows()), 3, out.data()));
  return out;
}

absl::Status Correspondence::InterpolateRowMajor(const float* values, int rows,
                                                 int k, float* out) const {
  return InterpolateImpl<float>(*this, values, rows, k, out);
}

absl::Status Correspondence::InterpolateRowMajor(const double* values, int rows,
                                                 int k, double* out) const {
  return InterpolateImpl<double>(*this, values, rows, k, out);
}

Eigen::SparseMatrix<double, Eigen::RowMajor>
Correspondence::InterpolationMatrix() const {
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(3 * triangle.size());
  for (int i = 0; i < num_target_vertices(); ++i) {
    for (int k = 0; k < 3; ++k) {
      entries.emplace_back(i, template_triangles(triangle[i], k),
                           barycentric(i, k));
    }
  }
  Eigen::SparseMatrix<double, Eigen::RowMajor> m(num_target_vertices(),
                                                 num_template_vertices);
  m.setFromTriplets(entries.begin(), entries.end());
  return m;
}

}  // namespace nfdt
