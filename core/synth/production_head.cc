#include "core/synth/production_head.h"

#include <algorithm>
#include <cmath>

#include "Eigen/Eigenvalues"
#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "core/synth/face_model.h"
#include "core/synth/head_skin.h"
#include "core/synth/parts.h"

namespace nfdt::synth {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kMouthRings = 8;  // inner mouth rows from upper to lower lip

bool OnRow(const SurfaceSample& s, double v) {
  return std::abs(s.v - v) < 1e-12;
}

Eigen::RowVector3d Mean(const Positions& p, const std::vector<int>& rows) {
  Eigen::RowVector3d m = Eigen::RowVector3d::Zero();
  for (int r : rows) m += p.row(r);
  return m / std::max<size_t>(1, rows.size());
}

// The mouth cut's columns: lower and upper copy per column (sorted by u)
// and the single vertices just past each end (the corners).
struct MouthColumns {
  std::vector<int> lower, upper;
  int corner_low_u = -1, corner_high_u = -1;
};

MouthColumns FindMouth(const Tessellation& tess) {
  MouthColumns m;
  std::vector<std::pair<double, int>> lower, upper;
  for (int i = 0; i < static_cast<int>(tess.samples.size()); ++i) {
    const SurfaceSample& s = tess.samples[i];
    if (!OnRow(s, DomainCuts::kMouthV)) continue;
    if (s.side < 0) lower.push_back({s.u, i});
    if (s.side > 0) upper.push_back({s.u, i});
  }
  std::sort(lower.begin(), lower.end());
  std::sort(upper.begin(), upper.end());
  for (const auto& [u, i] : lower) m.lower.push_back(i);
  for (const auto& [u, i] : upper) m.upper.push_back(i);
  if (lower.empty()) return m;
  double below = -1, above = 2;
  for (int i = 0; i < static_cast<int>(tess.samples.size()); ++i) {
    const SurfaceSample& s = tess.samples[i];
    if (!OnRow(s, DomainCuts::kMouthV) || s.side != 0) continue;
    if (s.u < lower.front().first && s.u > below) {
      below = s.u;
      m.corner_low_u = i;
    }
    if (s.u > lower.back().first && s.u < above) {
      above = s.u;
      m.corner_high_u = i;
    }
  }
  return m;
}

}  // namespace

absl::StatusOr<ProductionHead> ProductionHead::Build(
    const Tessellation& tess, const Positions& face_neutral,
    const Options& options) {
  ProductionHead head;
  NFDT_RETURN_IF_ERROR(head.Place(tess, face_neutral, options.joined_skin));
  if (options.triangles) {
    const Triangles t = Triangulate(head.neutral_.faces);
    PolygonFaces faces;
    for (int r = 0; r < t.rows(); ++r) faces.Add({t(r, 0), t(r, 1), t(r, 2)});
    head.neutral_.faces = std::move(faces);
  }
  return head;
}

absl::Status ProductionHead::Place(const Tessellation& tess,
                                   const Positions& face_neutral,
                                   bool joined_skin) {
  if (face_neutral.rows() != static_cast<int>(tess.samples.size())) {
    return absl::InvalidArgumentError(absl::StrCat(
        "production head: ", face_neutral.rows(), " face positions for ",
        tess.samples.size(), " samples of '", tess.name, "'"));
  }
  neutral_.positions = face_neutral;
  neutral_.faces = tess.faces;
  face_vertices_ = static_cast<int>(face_neutral.rows());
  const Positions& p = face_neutral;
  const Eigen::RowVector3d lo = p.colwise().minCoeff();
  const Eigen::RowVector3d hi = p.colwise().maxCoeff();
  const double width = hi[0] - lo[0];  // about 145 mm
  const double size = width / 145;

  // The inner mouth: a pocket from the upper lip's edge back, up behind the
  // lip, down the back of the mouth and forward to the lower lip's edge,
  // shallow at the corners and closed there by fans to the corner vertices.
  const MouthColumns mouth = FindMouth(tess);
  const int n = static_cast<int>(mouth.lower.size());
  if (n >= 2 && n == static_cast<int>(mouth.upper.size()) &&
      mouth.corner_low_u >= 0 && mouth.corner_high_u >= 0) {
    const double mouth_width =
        (p.row(mouth.corner_high_u) - p.row(mouth.corner_low_u)).norm();
    const double depth = 0.35 * mouth_width, height = 0.2 * mouth_width;
    const int first = face_vertices_;
    const int interior = kMouthRings - 1;
    neutral_.positions.conservativeResize(first + n * interior, 3);
    auto grid = [&](int i, int m) {
      if (m == 0) return mouth.upper[i];
      if (m == kMouthRings) return mouth.lower[i];
      return first + i * interior + (m - 1);
    };
    for (int i = 0; i < n; ++i) {
      const double x =
          (tess.samples[mouth.lower[i]].u - 0.5) / DomainCuts::kMouthHalfU;
      const double profile = std::sqrt(std::max(0.0, 1 - x * x));
      const Eigen::RowVector3d up = p.row(mouth.upper[i]);
      const Eigen::RowVector3d down = p.row(mouth.lower[i]);
      for (int m = 1; m < kMouthRings; ++m) {
        const double theta = kPi * m / kMouthRings;
        const double c = 0.5 * (1 + std::cos(theta));
        neutral_.positions.row(grid(i, m)) =
            c * up + (1 - c) * down +
            profile * Eigen::RowVector3d(0, height * std::sin(2 * theta),
                                         -depth * std::sin(theta));
        followers_.push_back(
            {grid(i, m), mouth.upper[i], mouth.lower[i], c, 1 - c});
      }
    }
    // Seen from the mouth's air: the skin crosses each lip edge into it.
    for (int i = 0; i + 1 < n; ++i) {
      for (int m = 0; m < kMouthRings; ++m) {
        neutral_.faces.Add(
            {grid(i, m + 1), grid(i + 1, m + 1), grid(i + 1, m), grid(i, m)});
      }
    }
    for (int m = 0; m < kMouthRings; ++m) {
      neutral_.faces.Add({mouth.corner_low_u, grid(0, m + 1), grid(0, m)});
      neutral_.faces.Add(
          {mouth.corner_high_u, grid(n - 1, m), grid(n - 1, m + 1)});
    }
    inner_mouth_vertices_ = n * interior;
  }

  // Eyeballs: a sphere behind each eye opening, its front 1.5 mm behind the
  // opening's centre along the opening's normal.
  for (int eye = 0; eye < 2; ++eye) {
    std::vector<int> rim;
    for (int i = 0; i < face_vertices_; ++i) {
      const SurfaceSample& s = tess.samples[i];
      if (OnRow(s, DomainCuts::kEyeV) && s.side != 0 &&
          (s.u > 0.5) == (eye == 0)) {
        rim.push_back(i);
      }
    }
    if (rim.size() < 3) continue;
    const Eigen::RowVector3d centre = Mean(p, rim);
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (int r : rim) {
      const Eigen::Vector3d d = (p.row(r) - centre).transpose();
      cov += d * d.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(cov);
    Eigen::RowVector3d normal = solver.eigenvectors().col(0).transpose();
    if (normal[2] < 0) normal = -normal;
    const double radius = 12 * size;
    Eyeball& ball = eyeballs_[eye];
    ball.first = neutral_.num_vertices();
    ball.centre = (centre - (radius + 1.5) * normal).transpose();
    AppendEllipsoid(ball.centre.transpose(),
                    Eigen::RowVector3d::Constant(radius), 12, 16, &neutral_);
    ball.count = neutral_.num_vertices() - ball.first;
  }

  // Teeth: an upper and a lower row along an arch behind the lips.
  if (n >= 2 && mouth.corner_low_u >= 0 && mouth.corner_high_u >= 0) {
    std::vector<int> middle;
    for (int i = 0; i < n; ++i) {
      const double x =
          (tess.samples[mouth.lower[i]].u - 0.5) / DomainCuts::kMouthHalfU;
      if (std::abs(x) < 0.3) {
        middle.push_back(mouth.lower[i]);
        middle.push_back(mouth.upper[i]);
      }
    }
    if (middle.empty()) middle = {mouth.lower[n / 2], mouth.upper[n / 2]};
    const Eigen::RowVector3d lips = Mean(p, middle);
    const double x_mid =
        0.5 * (p(mouth.corner_low_u, 0) + p(mouth.corner_high_u, 0));
    const double half =
        0.42 * (p.row(mouth.corner_high_u) - p.row(mouth.corner_low_u)).norm();
    std::vector<Eigen::RowVector3d> arch, outward;
    const int points = 11;
    for (int k = 0; k < points; ++k) {
      const double t = -1 + 2.0 * k / (points - 1);
      const double back = 16 * size;
      arch.push_back(Eigen::RowVector3d(x_mid + t * half, 0,
                                        lips[2] - 8 * size - back * t * t));
      outward.push_back(Eigen::RowVector3d(2 * back * t, 0, half).normalized());
    }
    const double gap = 0.4 * size, tall = 8 * size, thick = 6 * size;
    AppendSweptBar(arch, outward, lips[1] + gap, lips[1] + tall, thick,
                   &neutral_);
    const int lower_first = static_cast<int>(neutral_.positions.rows());
    AppendSweptBar(arch, outward, lips[1] - tall, lips[1] - gap, thick,
                   &neutral_);
    // The lower row rides with the lower lip's middle.
    int anchor = mouth.lower[0];
    for (int i : mouth.lower) {
      if (std::abs(tess.samples[i].u - 0.5) <
          std::abs(tess.samples[anchor].u - 0.5)) {
        anchor = i;
      }
    }
    for (int v = lower_first; v < neutral_.positions.rows(); ++v)
      followers_.push_back({v, anchor, -1, 1, 0});
  }

  if (!joined_skin) {
    // The cranium behind the face's rim and a neck down to a cut, as on the
    // simple body (body.h) but without the torso.
    const double cx = 0.5 * (lo[0] + hi[0]);
    const double chin = lo[1];
    const double rim = lo[2];
    AppendEllipsoid(
        Eigen::RowVector3d(cx, chin + 0.86 * width, rim - 0.3 * width),
        Eigen::RowVector3d(0.55 * width, 0.8 * width, 0.6 * width), 16, 24,
        &neutral_);
    AppendTube(Eigen::RowVector3d(cx, 0, rim - 0.25 * width), 0.36 * width,
               0.36 * width, chin + 0.35 * width, chin - 0.45 * width, 6, 20,
               &neutral_);
    return absl::OkStatus();
  }
  // The rest of the head's skin, joined to the face's edge; it moves by the
  // smooth extension of the face's motion.
  const int skin_first = static_cast<int>(neutral_.positions.rows());
  NFDT_ASSIGN_OR_RETURN(HeadSkin skin,
                        BuildHeadSkin(tess, face_neutral, skin_first));
  skin_vertices_ = static_cast<int>(skin.positions.rows());
  neutral_.positions.conservativeResize(skin_first + skin_vertices_, 3);
  neutral_.positions.bottomRows(skin_vertices_) = skin.positions;
  for (int f = 0; f < skin.faces.num_faces(); ++f)
    neutral_.faces.Add(skin.faces.face(f), skin.faces.arity(f));
  std::vector<ExtensionRole> roles(neutral_.positions.rows(),
                                   ExtensionRole::kOutside);
  for (int v = 0; v < face_vertices_; ++v) roles[v] = ExtensionRole::kKnown;
  for (int e = 0; e < skin_vertices_; ++e)
    roles[skin_first + e] = ExtensionRole::kFree;
  for (const std::vector<int>* still : {&skin.cut, &skin.far}) {
    for (int e : *still) roles[skin_first + e] = ExtensionRole::kStill;
  }
  for (int v = 0; v < static_cast<int>(roles.size()); ++v) {
    if (roles[v] == ExtensionRole::kStill) still_skin_.push_back(v);
  }
  NFDT_ASSIGN_OR_RETURN(
      skin_motion_,
      MotionExtension::Build(neutral_.positions, neutral_.faces, roles));
  return absl::OkStatus();
}

absl::StatusOr<Positions> ProductionHead::Pose(const Positions& face,
                                               const EyeGaze& gaze) const {
  if (face.rows() != face_vertices_ || face.cols() != 3) {
    return absl::InvalidArgumentError(
        absl::StrCat("production head: a face frame of ", face.rows(),
                     " rows for a face of ", face_vertices_, " vertices"));
  }
  const Positions& rest = neutral_.positions;
  Positions motion = Positions::Zero(rest.rows(), 3);
  motion.topRows(face_vertices_) = face - rest.topRows(face_vertices_);
  if (skin_vertices_ > 0) NFDT_RETURN_IF_ERROR(skin_motion_.Apply(&motion));
  for (const Follower& f : followers_) {
    Eigen::RowVector3d d = f.wa * motion.row(f.a);
    if (f.b >= 0) d += f.wb * motion.row(f.b);
    motion.row(f.vertex) = d;
  }
  Positions posed = rest + motion;
  constexpr double kDeg = 3.14159265358979323846 / 180;
  for (int eye = 0; eye < 2; ++eye) {
    const Eyeball& ball = eyeballs_[eye];
    if (ball.count == 0 || (gaze.up_deg[eye] == 0 && gaze.left_deg[eye] == 0))
      continue;
    // Up turns the front (+z) toward +y, left toward +x.
    const Eigen::Matrix3d turn =
        (Eigen::AngleAxisd(gaze.left_deg[eye] * kDeg,
                           Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(-gaze.up_deg[eye] * kDeg, Eigen::Vector3d::UnitX()))
            .toRotationMatrix();
    for (int v = ball.first; v < ball.first + ball.count; ++v) {
      const Eigen::Vector3d x = rest.row(v).transpose() - ball.centre;
      posed.row(v) = (ball.centre + turn * x).transpose();
    }
  }
  return posed;
}

}  // namespace nfdt::synth
