#include "core/geometry/shape_checks.h"

#include <algorithm>
#include <cmath>

#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/base/status_macros.h"

namespace nfdt {

absl::Status ShapeCheckOptions::Validate() const {
  NFDT_RETURN_IF_ERROR(registration.Validate());
  if (!(lip_shape_fraction > 0) || !(min_lip_opening >= 0) ||
      !(lid_shape_fraction > 0 && lid_shape_fraction <= 1) ||
      !(min_lid_closure >= 0) || !(max_lid_crossing >= 0) ||
      !(flip_degrees > 0 && flip_degrees < 180) || !(max_stretch_ratio >= 1)) {
    return absl::InvalidArgumentError(
        "shape checks: need lip_shape_fraction > 0, min_lip_opening >= 0, "
        "lid_shape_fraction in (0, 1], min_lid_closure >= 0, "
        "max_lid_crossing >= 0, flip_degrees in (0, 180) and "
        "max_stretch_ratio >= 1");
  }
  return absl::OkStatus();
}

std::string ShapeCheck::BriefReport() const {
  std::string lips = "-";
  if (lips_measured && (lips_checked || lip_opening_template_mm > 0.5)) {
    lips = absl::StrFormat("%.1f of %.1f mm (%.2f)", lip_opening_target_mm,
                           lip_opening_template_mm, lip_opening_ratio);
  }
  std::vector<std::string> lids;
  const char* eye[2] = {"L", "R"};
  for (int e = 0; e < 2; ++e) {
    if (lids_measured[e] && (lids_checked[e] || lid_closure_template[e] > 0.2))
      lids.push_back(absl::StrFormat("%s %.0f%% of %.0f%%", eye[e],
                                     100 * lid_closure_target[e],
                                     100 * lid_closure_template[e]));
  }
  std::string out = absl::StrFormat(
      "%s: lips %s, lids %s, flipped %d (template %d), stretch %.2f "
      "(template %.2f)",
      name, lips, lids.empty() ? "-" : absl::StrJoin(lids, ", "),
      flipped_target, flipped_template, stretch_target, stretch_template);
  if (!flags.empty())
    absl::StrAppend(&out, "  FLAG ", absl::StrJoin(flags, "; "));
  return out;
}

namespace {

double MeanGap(const Positions& p, const Opening& o, double* max_gap) {
  const Eigen::VectorXd gap = OpeningGaps(p, o);
  if (max_gap) *max_gap = gap.maxCoeff();
  return gap.mean();
}

// Growth of the mean gap (and the largest growth) from neutral to shape.
double GapGrowth(const Positions& neutral, const Positions& shape,
                 const Opening& o, double* max_growth) {
  const Eigen::VectorXd g = OpeningGaps(shape, o) - OpeningGaps(neutral, o);
  if (max_growth) *max_growth = g.maxCoeff();
  return g.mean();
}

// Fraction of the neutral gap closed, from the gaps measured along each
// neutral span's own direction, so lids that pass each other count as
// closing past 100%, not as opening again; `crossing` gets the farthest
// the upper line passes below the lower (millimetres, >= 0).
double Closure(const Positions& neutral, const Positions& shape,
               const Opening& o, double* crossing) {
  const Positions n = OpeningSpans(neutral, o);
  const Positions m = OpeningSpans(shape, o);
  const Eigen::VectorXd g0 = n.rowwise().norm();
  if (crossing) *crossing = 0;
  if (!(g0.mean() > 0)) return 0;
  double signed_sum = 0;
  for (Eigen::Index k = 0; k < n.rows(); ++k) {
    const double g = g0[k] > 0 ? m.row(k).dot(n.row(k)) / g0[k] : 0.0;
    signed_sum += g;
    if (crossing) *crossing = std::max(*crossing, -g);
  }
  return 1.0 - signed_sum / static_cast<double>(n.rows()) / g0.mean();
}

// The triangles and edges checked: of the visible skin (`skin`, #V flags;
// empty: all).
Triangles SkinTriangles(const Triangles& tri, const std::vector<bool>& skin) {
  if (skin.empty()) return tri;
  Triangles out(tri.rows(), 3);
  int count = 0;
  for (int t = 0; t < tri.rows(); ++t)
    if (skin[tri(t, 0)] && skin[tri(t, 1)] && skin[tri(t, 2)])
      out.row(count++) = tri.row(t);
  out.conservativeResize(count, 3);
  return out;
}

EdgeList SkinEdges(const PolygonFaces& faces, const std::vector<bool>& skin) {
  if (skin.empty()) return Edges(faces);
  PolygonFaces kept;
  for (int f = 0; f < faces.num_faces(); ++f) {
    bool all = true;
    for (int i = 0; i < faces.arity(f) && all; ++i)
      all = skin[faces.face(f)[i]];
    if (all) kept.Add(faces.face(f), faces.arity(f));
  }
  return Edges(kept);
}

int Flipped(const Positions& neutral, const Positions& shape,
            const Triangles& tri, double cos_limit) {
  int count = 0;
  for (int t = 0; t < tri.rows(); ++t) {
    const Eigen::RowVector3d n0 =
        (neutral.row(tri(t, 1)) - neutral.row(tri(t, 0)))
            .cross(neutral.row(tri(t, 2)) - neutral.row(tri(t, 0)));
    const Eigen::RowVector3d n1 =
        (shape.row(tri(t, 1)) - shape.row(tri(t, 0)))
            .cross(shape.row(tri(t, 2)) - shape.row(tri(t, 0)));
    const double a = n0.norm() * n1.norm();
    if (!(a > 0)) continue;
    if (n0.dot(n1) < cos_limit * a) ++count;
  }
  return count;
}

// Largest length ratio over the edges at least half the median edge long
// (slivers where two lips meet stretch many times over in any real shape).
double LargestStretch(const Positions& neutral, const Positions& shape,
                      const EdgeList& edges) {
  std::vector<double> lengths;
  for (const auto& [a, b] : edges.edges)
    lengths.push_back((neutral.row(a) - neutral.row(b)).norm());
  if (lengths.empty()) return 1;
  std::vector<double> sorted = lengths;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2,
                   sorted.end());
  const double shortest = 0.5 * sorted[sorted.size() / 2];
  double out = 1;
  for (size_t e = 0; e < edges.edges.size(); ++e) {
    const auto [a, b] = edges.edges[e];
    const double l0 = lengths[e];
    if (!(l0 > 0) || l0 < shortest) continue;
    out = std::max(out, (shape.row(a) - shape.row(b)).norm() / l0);
  }
  return out;
}

int EyeIndex(OpeningKind kind) { return kind == OpeningKind::kLeftEye ? 0 : 1; }

}  // namespace

absl::StatusOr<ShapeCheckSummary> CheckShapes(
    const Rig& template_rig, const Rig& target_rig,
    const ShapeCheckOptions& options) {
  NFDT_RETURN_IF_ERROR(options.Validate());
  NFDT_RETURN_IF_ERROR(template_rig.Validate());
  NFDT_RETURN_IF_ERROR(target_rig.Validate());
  CorrespondenceSummary registration;
  CorrespondenceOptions ro = options.registration;
  ro.openings = true;
  NFDT_ASSIGN_OR_RETURN(
      const Correspondence c,
      ComputeCorrespondence(template_rig.neutral, target_rig.neutral, ro,
                            &registration));
  ShapeCheckSummary out;
  out.registration = registration.BriefReport();
  const Openings& to = registration.template_openings;
  const Openings& go = registration.target_openings;
  const Positions& t0 = template_rig.neutral.positions;
  const Positions g0 = c.target_to_template.Apply(target_rig.neutral.positions);
  // Flips and stretch on each mesh's visible skin (a whole-head template's
  // inner mouth stretches as the lips part; a face mask is all skin).
  const Triangles t_tri =
      SkinTriangles(Triangulate(template_rig.neutral.faces), to.skin);
  const Triangles g_tri =
      SkinTriangles(Triangulate(target_rig.neutral.faces), go.skin);
  const EdgeList t_edges = SkinEdges(template_rig.neutral.faces, to.skin);
  const EdgeList g_edges = SkinEdges(target_rig.neutral.faces, go.skin);
  const double cos_limit = std::cos(options.flip_degrees * M_PI / 180.0);
  for (const Blendshape& shape : target_rig.shapes) {
    const int k = template_rig.FindShape(shape.name);
    if (k < 0) continue;
    const Positions& t1 = template_rig.shapes[k].positions;
    const Positions g1 = c.target_to_template.Apply(shape.positions);
    ShapeCheck check;
    check.name = shape.name;
    for (size_t o = 0; o < to.openings.size(); ++o) {
      const Opening& topen = to.FrontEdge(o);
      const Opening& gopen = go.FrontEdge(o);
      const int slot = topen.kind == OpeningKind::kMouth     ? 0
                       : topen.kind == OpeningKind::kLeftEye ? 1
                                                             : 2;
      check.neutral_gap_template_mm[slot] = MeanGap(t0, topen, nullptr);
      if (gopen.found())
        check.neutral_gap_target_mm[slot] = MeanGap(g0, gopen, nullptr);
      if (topen.kind == OpeningKind::kMouth) {
        double max_growth = 0;
        std::vector<int> corners = {topen.upper.front(), topen.upper.back()};
        const double width = (t0.row(corners[0]) - t0.row(corners[1])).norm();
        check.lip_opening_template_mm = GapGrowth(t0, t1, topen, nullptr);
        check.lips_checked =
            check.lip_opening_template_mm >= options.lip_shape_fraction * width;
        if (!gopen.found()) continue;
        check.lips_measured = true;
        check.lip_opening_target_mm = GapGrowth(g0, g1, gopen, &max_growth);
        check.lip_opening_target_max_mm = max_growth;
        check.lip_opening_ratio =
            check.lip_opening_template_mm != 0
                ? check.lip_opening_target_mm / check.lip_opening_template_mm
                : 0;
        if (check.lips_checked &&
            check.lip_opening_ratio < options.min_lip_opening) {
          check.flags.push_back(absl::StrFormat(
              "lips do not open (%.2f of the template's, limit %.2f)",
              check.lip_opening_ratio, options.min_lip_opening));
        }
      } else {
        const int e = EyeIndex(topen.kind);
        check.lid_closure_template[e] = Closure(t0, t1, topen, nullptr);
        check.lids_checked[e] =
            check.lid_closure_template[e] >= options.lid_shape_fraction;
        if (!gopen.found()) continue;
        check.lids_measured[e] = true;
        check.lid_closure_target[e] =
            Closure(g0, g1, gopen, &check.lid_crossing_target_mm[e]);
        if (check.lids_checked[e] &&
            check.lid_closure_target[e] <
                options.min_lid_closure * check.lid_closure_template[e]) {
          check.flags.push_back(absl::StrFormat(
              "%s lid does not close (%.0f%% of its gap, the template %.0f%%)",
              e == 0 ? "left" : "right", 100 * check.lid_closure_target[e],
              100 * check.lid_closure_template[e]));
        }
        const double gap = check.neutral_gap_target_mm[slot];
        if (check.lid_crossing_target_mm[e] > options.max_lid_crossing * gap) {
          check.flags.push_back(absl::StrFormat(
              "%s lids cross (by %.1f mm, limit %.0f%% of the %.1f mm gap)",
              e == 0 ? "left" : "right", check.lid_crossing_target_mm[e],
              100 * options.max_lid_crossing, gap));
        }
      }
    }
    check.flipped_template = Flipped(t0, t1, t_tri, cos_limit);
    check.flipped_target = Flipped(g0, g1, g_tri, cos_limit);
    if (check.flipped_target > 0 &&
        static_cast<double>(check.flipped_target) /
                std::max<Eigen::Index>(g_tri.rows(), 1) >
            static_cast<double>(check.flipped_template) /
                std::max<Eigen::Index>(t_tri.rows(), 1)) {
      check.flags.push_back(
          absl::StrFormat("%d flipped triangles", check.flipped_target));
    }
    check.stretch_template = LargestStretch(t0, t1, t_edges);
    check.stretch_target = LargestStretch(g0, g1, g_edges);
    if (check.stretch_target >
        options.max_stretch_ratio * check.stretch_template) {
      check.flags.push_back(absl::StrFormat(
          "an edge stretches %.2f x (the template's largest %.2f x, limit "
          "%.1f times it)",
          check.stretch_target, check.stretch_template,
          options.max_stretch_ratio));
    }
    out.flagged += !check.flags.empty();
    out.shapes.push_back(std::move(check));
  }
  return out;
}

}  // namespace nfdt
