#include "core/synth/head_skin.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "absl/strings/str_cat.h"

namespace nfdt::synth {
namespace {

constexpr double kPi = 3.14159265358979323846;

double Lerp(double a, double b, double t) { return a + (b - a) * t; }

double Smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// Piecewise-linear through (x[k], y[k]), x rising; flat beyond the ends.
double Profile(const std::vector<double>& x, const std::vector<double>& y,
               double at) {
  if (at <= x.front()) return y.front();
  for (size_t k = 1; k < x.size(); ++k) {
    if (at <= x[k]) {
      const double t = (at - x[k - 1]) / (x[k] - x[k - 1]);
      // Cosine easing between knots: no kink at a knot, level slope there.
      return Lerp(y[k - 1], y[k], 0.5 - 0.5 * std::cos(kPi * t));
    }
  }
  return y.back();
}

// What the skin's shape is measured from: the face's size and heights.
struct Frame {
  double width = 0;    // x extent of the face, mm (about 145)
  double x_mid = 0;    // the face's midline
  double y_chin = 0;   // mean height of the face's bottom row
  double y_top = 0;    // mean height of its top row
  double z_ear = 0;    // mean depth of its two side columns (the ears)
  double z_front = 0;  // the face's front (max z)
};

}  // namespace

absl::StatusOr<HeadSkin> BuildHeadSkin(const Tessellation& tess,
                                       const Positions& face_neutral,
                                       int first) {
  const int nu = tess.columns, nv = tess.rows;
  const int face_count = static_cast<int>(face_neutral.rows());
  if (nu < 4 || nv < 4 || nu * nv > face_count ||
      face_count != static_cast<int>(tess.samples.size())) {
    return absl::InvalidArgumentError(absl::StrCat(
        "head skin: tessellation '", tess.name, "' is a ", nu, " by ", nv,
        " grid over ", tess.samples.size(), " samples; ", face_count,
        " positions given (a grid of at least 4 by 4 is needed)"));
  }
  if (first < face_count) {
    return absl::InvalidArgumentError(
        absl::StrCat("head skin: first skin vertex ", first,
                     " overlaps the face's ", face_count, " vertices"));
  }
  const Positions& p = face_neutral;
  const auto at = [&](int i, int j) -> Eigen::RowVector3d {
    return p.row(j * nu + i);
  };

  Frame f;
  f.x_mid = 0.5 * (p.col(0).minCoeff() + p.col(0).maxCoeff());
  f.width = p.col(0).maxCoeff() - p.col(0).minCoeff();
  f.z_front = p.col(2).maxCoeff();
  for (int i = 0; i < nu; ++i) {
    f.y_chin += at(i, 0)[1] / nu;
    f.y_top += at(i, nv - 1)[1] / nu;
  }
  for (int j = 0; j < nv; ++j)
    f.z_ear += 0.5 * (at(0, j)[2] + at(nu - 1, j)[2]) / nv;
  const double w = f.width;

  // The back of the head behind the ear plane, by height on the face
  // (0 chin, 1 top row): the neck's back low down, the occiput, the widest
  // cranium at the brow, the crown's slope at the top.
  const std::vector<double> knots = {0, 0.25, 0.45, 0.6, 0.8, 1};
  const std::vector<double> back_depth = {0.45 * w, 0.47 * w, 0.6 * w,
                                          0.66 * w, 0.67 * w, 0.6 * w};
  const double neck_half_width = 0.31 * w, neck_half_depth = 0.34 * w;
  const double neck_z = f.z_ear - 0.05 * w;  // the neck's axis
  const double neck_drop = 0.45 * w;         // from the chin to the cut
  const double crown_rise = 0.3 * w;         // from the top row to the crown

  const int back = static_cast<int>(std::lround(0.9 * nu)) | 1;
  const int ring = nu + back;
  const int neck_rows = std::max(4, static_cast<int>(std::lround(0.3 * nv)));
  const int dome_rows = std::max(4, static_cast<int>(std::lround(0.25 * nv)));
  const int rows = neck_rows + nv + (dome_rows - 1);  // then the crown

  HeadSkin skin;
  std::vector<Eigen::RowVector3d> made;
  std::vector<std::vector<int>> id(rows, std::vector<int>(ring, -1));
  const auto add = [&](const Eigen::RowVector3d& x) {
    made.push_back(x);
    return first + static_cast<int>(made.size()) - 1;
  };

  // Face rows: the face's own edge, and the back from the right ear (the
  // face's last column) round to the left ear (its first).
  for (int j = 0; j < nv; ++j) {
    const int r = neck_rows + j;
    for (int i = 0; i < nu; ++i) id[r][i] = j * nu + i;
    const Eigen::RowVector3d right = at(nu - 1, j), left = at(0, j);
    const double h = std::clamp(
        (0.5 * (right[1] + left[1]) - f.y_chin) / (f.y_top - f.y_chin), 0.0,
        1.0);
    const double depth = Profile(knots, back_depth, h);
    // Low down the back is the neck's, wider than the jaw's lower edge.
    const double low = 1 - Smoothstep(0.15, 0.4, h);
    const double beta_right = std::atan2(right[0] - f.x_mid, right[2] - neck_z);
    const double beta_left =
        std::atan2(left[0] - f.x_mid, left[2] - neck_z) + 2 * kPi;
    for (int k = 0; k < back; ++k) {
      const double psi = (k + 1.0) / (back + 1);
      const double alpha = kPi * psi;
      const double reach = Lerp(right[0] - f.x_mid, f.x_mid - left[0], psi);
      Eigen::RowVector3d x;
      x[0] = f.x_mid + reach * std::cos(alpha);
      x[1] = Lerp(right[1], left[1], psi);
      x[2] = Lerp(right[2], left[2], psi) - depth * std::sin(alpha);
      const double beta = Lerp(beta_right, beta_left, psi);
      const double blend = low * Smoothstep(0, 0.25, std::min(psi, 1 - psi));
      x[0] = Lerp(x[0], f.x_mid + neck_half_width * std::sin(beta), blend);
      x[2] = Lerp(x[2], neck_z + neck_half_depth * std::cos(beta), blend);
      id[r][nu + k] = add(x);
    }
  }
  const auto position = [&](int index) -> Eigen::RowVector3d {
    return index < first ? Eigen::RowVector3d(p.row(index))
                         : made[index - first];
  };

  // Under the jaw and down the neck: each column of the bottom row goes
  // back (early) and down (late) to its place on the neck's cut, at the
  // angle it has about the neck's axis.
  const double y_cut = f.y_chin - neck_drop;
  for (int m = 0; m < ring; ++m) {
    const Eigen::RowVector3d top = position(id[neck_rows][m]);
    const double beta = std::atan2(top[0] - f.x_mid, top[2] - neck_z);
    const Eigen::RowVector3d cut(f.x_mid + neck_half_width * std::sin(beta),
                                 y_cut,
                                 neck_z + neck_half_depth * std::cos(beta));
    for (int r = 0; r < neck_rows; ++r) {
      const double t = static_cast<double>(neck_rows - r) / neck_rows;
      const double across = 1 - (1 - t) * (1 - t);
      Eigen::RowVector3d x;
      x[0] = Lerp(top[0], cut[0], across);
      x[2] = Lerp(top[2], cut[2], across);
      x[1] = Lerp(top[1], cut[1], std::pow(t, 1.5));
      id[r][m] = add(x);
      if (r == 0) skin.cut.push_back(id[r][m] - first);
    }
  }

  // Over the scalp: the top row's ring rises and closes on the crown.
  const int top_row = neck_rows + nv - 1;
  double z_lo = 1e30, z_hi = -1e30;
  for (int m = 0; m < ring; ++m) {
    z_lo = std::min(z_lo, position(id[top_row][m])[2]);
    z_hi = std::max(z_hi, position(id[top_row][m])[2]);
  }
  const Eigen::RowVector3d crown(f.x_mid, f.y_top + crown_rise,
                                 0.5 * (z_lo + z_hi));
  for (int m = 0; m < ring; ++m) {
    const Eigen::RowVector3d base = position(id[top_row][m]);
    for (int k = 1; k < dome_rows; ++k) {
      const double gamma = 0.5 * kPi * k / dome_rows;
      Eigen::RowVector3d x;
      x[0] = crown[0] + std::cos(gamma) * (base[0] - crown[0]);
      x[2] = crown[2] + std::cos(gamma) * (base[2] - crown[2]);
      x[1] = Lerp(base[1], crown[1], std::sin(gamma));
      id[top_row + k][m] = add(x);
    }
  }
  const int pole = add(crown);

  // Cells of the cylinder, less the face's own.
  for (int r = 0; r + 1 < rows; ++r) {
    for (int m = 0; m < ring; ++m) {
      const int n = (m + 1) % ring;
      const bool face_cell =
          m + 1 < nu && r >= neck_rows && r + 1 < neck_rows + nv;
      if (face_cell) continue;
      skin.faces.Add({id[r][m], id[r][n], id[r + 1][n], id[r + 1][m]});
    }
  }
  for (int m = 0; m < ring; ++m)
    skin.faces.Add({id[rows - 1][m], id[rows - 1][(m + 1) % ring], pole});

  skin.positions.resize(static_cast<int>(made.size()), 3);
  for (size_t e = 0; e < made.size(); ++e)
    skin.positions.row(static_cast<int>(e)) = made[e];

  // Far from the face: beyond 0.4 of its width from every vertex of its
  // edge (the back of the head, the crown, the back of the neck).
  std::vector<int> edge;
  for (int i = 0; i < nu; ++i) {
    edge.push_back(i);
    edge.push_back((nv - 1) * nu + i);
  }
  for (int j = 1; j + 1 < nv; ++j) {
    edge.push_back(j * nu);
    edge.push_back(j * nu + nu - 1);
  }
  skin.still_distance_mm = 0.4 * w;
  const double d2 = skin.still_distance_mm * skin.still_distance_mm;
  for (int e = 0; e < skin.positions.rows(); ++e) {
    double nearest = 1e300;
    for (int v : edge)
      nearest =
          std::min(nearest, (skin.positions.row(e) - p.row(v)).squaredNorm());
    if (nearest >= d2) skin.far.push_back(e);
  }
  return skin;
}

}  // namespace nfdt::synth
