#include "core/geometry/opening_travel.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/base/status_macros.h"

namespace nfdt {

absl::Status OpeningTravelOptions::Validate() const {
  if (!(min_gain > 0) || !(max_gain >= min_gain) || !std::isfinite(max_gain) ||
      !(reach > 0) || !std::isfinite(reach) ||
      !(corner_taper > 0 && corner_taper <= 0.5)) {
    return absl::InvalidArgumentError(
        "opening travel: need 0 < min_gain <= max_gain, reach > 0 (finite) "
        "and corner_taper in (0, 0.5]");
  }
  return absl::OkStatus();
}

std::string OpeningTravel::BriefReport() const {
  std::vector<std::string> parts;
  for (int k = 0; k < 3; ++k) {
    if (gain[k] == 1) continue;
    parts.push_back(absl::StrFormat("%s %.2fx (gap %.1f mm vs %.1f)",
                                    OpeningName(static_cast<OpeningKind>(k)),
                                    gain[k], target_gap_mm[k],
                                    template_gap_mm[k]));
  }
  if (parts.empty()) return "";
  return absl::StrCat("lid travel: ", absl::StrJoin(parts, ", "));
}

namespace {

constexpr double kMinGapMm = 0.5;

// Along-the-surface distance (edges of `faces`, positions `p`) from the
// line vertices of `o` and of its front edges `m`, up to `limit` (infinity
// beyond), and for each vertex reached the line vertex it is nearest (-1
// beyond).
std::vector<double> DistanceFromLines(const Positions& p,
                                      const std::vector<std::vector<int>>& nbr,
                                      const Opening& o, const Opening& m,
                                      double limit, std::vector<int>* nearest) {
  const int n = static_cast<int>(p.rows());
  std::vector<double> dist(n, std::numeric_limits<double>::infinity());
  nearest->assign(n, -1);
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  for (const std::vector<int>* line :
       {&o.upper, &o.lower, &m.upper, &m.lower}) {
    for (int v : *line) {
      if (dist[v] == 0) continue;
      dist[v] = 0;
      (*nearest)[v] = v;
      queue.push({0.0, v});
    }
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > dist[v]) continue;
    for (int w : nbr[v]) {
      const double dw = d + (p.row(v) - p.row(w)).norm();
      if (dw < dist[w] && dw <= limit) {
        dist[w] = dw;
        (*nearest)[w] = (*nearest)[v];
        queue.push({dw, w});
      }
    }
  }
  return dist;
}

double SmoothStep01(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

// Unit direction from the lower line to the upper (mean over the paired
// points); zero when the lines coincide.
Eigen::RowVector3d AcrossAxis(const Positions& p, const Opening& o) {
  const Eigen::RowVector3d mean = OpeningSpans(p, o).colwise().mean();
  const double norm = mean.norm();
  return norm > 0 ? Eigen::RowVector3d(mean / norm)
                  : Eigen::RowVector3d::Zero();
}

}  // namespace

absl::StatusOr<OpeningTravel> ComputeOpeningTravel(
    const Openings& template_openings, const Mesh& template_neutral,
    const Openings& target_openings, const Positions& placed_target,
    const PolygonFaces& faces, const OpeningTravelOptions& options) {
  NFDT_RETURN_IF_ERROR(options.Validate());
  if (template_openings.openings.size() != target_openings.openings.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "opening travel: ", template_openings.openings.size(),
        " template openings, ", target_openings.openings.size(), " target's"));
  }
  OpeningTravel travel;
  if (!options.eyes) return travel;
  const int n = static_cast<int>(placed_target.rows());
  std::vector<std::vector<int>> nbr;
  for (size_t k = 0; k < template_openings.openings.size() && k < 3; ++k) {
    const Opening& t = template_openings.openings[k];
    const Opening& o = target_openings.openings[k];
    if (t.kind == OpeningKind::kMouth || !t.found() || !o.found()) continue;
    // Gaps between the front edges (the lids' margins), where a blink
    // closes.
    const Opening& tm = template_openings.FrontEdge(k);
    const Opening& om = target_openings.FrontEdge(k);
    for (const std::vector<int>* line :
         {&o.upper, &o.lower, &om.upper, &om.lower})
      for (int v : *line)
        if (v < 0 || v >= n)
          return absl::InvalidArgumentError(
              "opening travel: a target line vertex is out of range");
    const double template_gap =
        OpeningGaps(template_neutral.positions, tm).mean();
    const double target_gap = OpeningGaps(placed_target, om).mean();
    travel.template_gap_mm[k] = template_gap;
    travel.target_gap_mm[k] = target_gap;
    if (!(template_gap >= kMinGapMm) || !(target_gap >= kMinGapMm)) continue;
    const double gain = std::clamp(target_gap / template_gap, options.min_gain,
                                   options.max_gain);
    const Eigen::RowVector3d axis = AcrossAxis(placed_target, om);
    if (axis.isZero() || gain == 1) continue;
    travel.gain[k] = gain;
    if (nbr.empty()) nbr = VertexNeighbours(n, faces);
    if (travel.maps.size() == 0) {
      travel.maps = Eigen::MatrixXd::Zero(n, 9);
      travel.maps.col(0).setOnes();
      travel.maps.col(4).setOnes();
      travel.maps.col(8).setOnes();
    }
    const double width =
        (placed_target.row(o.upper.front()) - placed_target.row(o.upper.back()))
            .norm();
    const double reach = options.reach * width;
    std::vector<int> nearest;
    const std::vector<double> dist =
        DistanceFromLines(placed_target, nbr, o, om, reach, &nearest);
    // The corners do not travel: the gain tapers to none over the outer
    // `corner_taper` of the way from corner to corner.
    const Eigen::RowVector3d from = placed_target.row(o.upper.front());
    const Eigen::RowVector3d chord = placed_target.row(o.upper.back()) - from;
    const Eigen::Matrix3d across = axis.transpose() * axis;
    for (int v = 0; v < n; ++v) {
      if (!(dist[v] < reach) || nearest[v] < 0) continue;
      const double s = (placed_target.row(nearest[v]) - from).dot(chord) /
                       std::max(chord.squaredNorm(), 1e-300);
      const double taper =
          SmoothStep01(std::min(s, 1 - s) / options.corner_taper);
      const double w = (1 - SmoothStep01(dist[v] / reach)) * taper;
      const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> add =
          (gain - 1) * w * across;
      for (int j = 0; j < 9; ++j) travel.maps(v, j) += add.data()[j];
    }
  }
  return travel;
}

}  // namespace nfdt
