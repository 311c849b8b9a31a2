#include "core/geometry/metrics.h"

#include <algorithm>
#include <cmath>

#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace nfdt {

absl::StatusOr<Eigen::VectorXd> PerVertexError(const Positions& a,
                                               const Positions& b) {
  if (a.rows() != b.rows()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "error metric: ", a.rows(), " vertices against ", b.rows()));
  }
  for (const Positions* p : {&a, &b}) {
    const auto bad = FindNonFinite(*p);
    if (bad.first >= 0) {
      return absl::InvalidArgumentError(absl::StrCat(
          "error metric: vertex ", bad.first, " has a non-finite coordinate"));
    }
  }
  return (a - b).rowwise().norm();
}

absl::StatusOr<std::vector<Eigen::VectorXd>> PerFrameErrors(
    const std::vector<Positions>& predicted,
    const std::vector<Positions>& ground_truth) {
  if (predicted.size() != ground_truth.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("error metric: ", predicted.size(), " frames against ",
                     ground_truth.size(), " ground-truth frames"));
  }
  std::vector<Eigen::VectorXd> out(predicted.size());
  for (size_t f = 0; f < predicted.size(); ++f) {
    absl::StatusOr<Eigen::VectorXd> e =
        PerVertexError(predicted[f], ground_truth[f]);
    if (!e.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("frame ", f, ": ", e.status().message()));
    }
    out[f] = *std::move(e);
  }
  return out;
}

ErrorStats SummarizeErrors(const std::vector<Eigen::VectorXd>& per_frame,
                           const std::vector<Eigen::VectorXd>& weights) {
  ErrorStats s;
  s.frames = static_cast<int>(per_frame.size());
  std::vector<double> all;
  for (const Eigen::VectorXd& e : per_frame) {
    all.insert(all.end(), e.data(), e.data() + e.size());
  }
  s.samples = static_cast<long long>(all.size());
  if (all.empty()) return s;
  double sum = 0;
  for (double v : all) sum += v;
  s.mean_mm = sum / all.size();
  s.area_mean_mm = s.mean_mm;
  if (weights.size() == per_frame.size()) {
    double weighted = 0, total = 0;
    bool sized = true;
    for (size_t f = 0; f < per_frame.size() && sized; ++f) {
      sized = weights[f].size() == per_frame[f].size();
      if (!sized) break;
      weighted += weights[f].dot(per_frame[f]);
      total += weights[f].sum();
    }
    if (sized && total > 0) s.area_mean_mm = weighted / total;
  }
  double var = 0;
  for (double v : all) var += (v - s.mean_mm) * (v - s.mean_mm);
  s.std_mm = std::sqrt(var / all.size());
  s.max_mm = *std::max_element(all.begin(), all.end());
  const size_t mid = all.size() / 2;
  std::nth_element(all.begin(), all.begin() + mid, all.end());
  s.median_mm = all[mid];
  if (all.size() % 2 == 0) {
    const double lower = *std::max_element(all.begin(), all.begin() + mid);
    s.median_mm = 0.5 * (s.median_mm + lower);
  }
  return s;
}

Eigen::VectorXd VertexAreas(const Positions& positions,
                            const PolygonFaces& faces) {
  Eigen::VectorXd area = Eigen::VectorXd::Zero(positions.rows());
  for (int f = 0; f < faces.num_faces(); ++f) {
    const int32_t* c = faces.face(f);
    for (int k = 1; k + 1 < faces.arity(f); ++k) {  // a fan per polygon
      const int i = c[0], j = c[k], l = c[k + 1];
      if (std::max({i, j, l}) >= positions.rows() || std::min({i, j, l}) < 0)
        continue;
      const Eigen::Vector3d a = positions.row(i).transpose();
      const Eigen::Vector3d b = positions.row(j).transpose() - a;
      const Eigen::Vector3d d = positions.row(l).transpose() - a;
      const double third = b.cross(d).norm() / 6;
      area(i) += third;
      area(j) += third;
      area(l) += third;
    }
  }
  return area;
}

std::vector<double> FrameMeans(const std::vector<Eigen::VectorXd>& per_frame) {
  std::vector<double> out;
  for (const Eigen::VectorXd& e : per_frame) {
    out.push_back(e.size() ? e.mean() : 0.0);
  }
  return out;
}

std::string ErrorStats::BriefReport() const {
  return absl::StrFormat("mean %.3f, median %.3f, std %.3f mm (%d frames)",
                         mean_mm, median_mm, std_mm, frames);
}

}  // namespace nfdt
