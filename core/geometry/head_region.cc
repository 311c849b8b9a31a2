#include "core/geometry/head_region.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <vector>

#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/status_macros.h"

namespace nfdt {

absl::StatusOr<Eigen::RowVector3d> ParseDirection(const std::string& name) {
  if (name == "auto") return Eigen::RowVector3d::Zero().eval();
  std::string axis = name;
  double sign = 1;
  if (!axis.empty() && (axis[0] == '+' || axis[0] == '-')) {
    sign = axis[0] == '-' ? -1 : 1;
    axis = axis.substr(1);
  }
  Eigen::RowVector3d d = Eigen::RowVector3d::Zero();
  if (axis == "x") d[0] = sign;
  if (axis == "y") d[1] = sign;
  if (axis == "z") d[2] = sign;
  if (d.isZero())
    return absl::InvalidArgumentError(
        absl::StrCat("direction \"", name,
                     "\": expected auto or an axis: +x, -x, +y, -y, +z, -z"));
  return d;
}

std::string DirectionName(const Eigen::RowVector3d& d) {
  for (int k = 0; k < 3; ++k) {
    Eigen::RowVector3d axis = Eigen::RowVector3d::Zero();
    axis[k] = 1;
    if (d == axis) return absl::StrCat("+", std::string(1, 'x' + k));
    if (d == -axis) return absl::StrCat("-", std::string(1, 'x' + k));
  }
  return absl::StrFormat("(%.2f, %.2f, %.2f)", d[0], d[1], d[2]);
}

absl::Status HeadOptions::Validate() const {
  if (!up.allFinite() || !front.allFinite())
    return absl::InvalidArgumentError("head: up and front must be finite");
  if (!(target_unit_mm >= 0) || !std::isfinite(target_unit_mm))
    return absl::InvalidArgumentError(
        "head: target_unit_mm must be finite and >= 0 (0: detect)");
  if (!(reference_head_mm > 0) || !std::isfinite(reference_head_mm))
    return absl::InvalidArgumentError("head: reference_head_mm must be > 0");
  if (levels < 10 || levels > 100000)
    return absl::InvalidArgumentError("head: levels must be in [10, 100000]");
  if (!(neck_fraction > 0 && neck_fraction < 1) ||
      !(min_neck_fraction >= 0 && min_neck_fraction < neck_fraction) || !(shoulder_ratio > 1) ||
      !(shoulder_reach > 0) || !(max_offset > 0) ||
      !(max_head_fraction > 0 && max_head_fraction <= 1) ||
      !(min_head_aspect > 0 && max_head_aspect > min_head_aspect))
    return absl::InvalidArgumentError(
        "head: need 0 <= min_neck_fraction < neck_fraction < 1, "
        "shoulder_ratio > 1, "
        "shoulder_reach > 0, max_offset > 0, 0 < max_head_fraction <= 1, "
        "0 < min_head_aspect < max_head_aspect");
  if (!(min_face_asymmetry >= 0) || !std::isfinite(min_face_asymmetry))
    return absl::InvalidArgumentError(
        "head: min_face_asymmetry must be finite and >= 0");
  if (!(min_body_heads > 0) || !(crop_below_neck > 0) ||
      !std::isfinite(min_body_heads) || !std::isfinite(crop_below_neck))
    return absl::InvalidArgumentError(
        "head: min_body_heads and crop_below_neck must be finite and > 0");
  return absl::OkStatus();
}

std::string HeadSummary::BriefReport() const {
  const HeadRegion& h = region;
  const std::string units = h.unit_mm > 0 ? UnitsName(h.unit_mm) : "units";
  const std::string where =
      h.body ? "whole body" : (h.neck_found ? "head" : "the whole mesh");
  const auto how = [](HeadRegion::Source source) {
    return source == HeadRegion::Source::kGiven
               ? "given"
               : (source == HeadRegion::Source::kFound ? "found" : "assumed");
  };
  if (!h.neck_found && h.up_source == HeadRegion::Source::kAssumed &&
      h.front_source == HeadRegion::Source::kAssumed)
    return "head: the whole mesh as delivered (no neck found)";
  std::string out = absl::StrFormat(
      "head: %s, up %s (%s), front %s (%s)", where, DirectionName(h.up),
      how(h.up_source), DirectionName(h.front), how(h.front_source));
  if (!h.neck_found) {
    absl::StrAppend(&out, "; no neck found");
  } else {
    absl::StrAppendFormat(&out, "; neck at %.3g %s, crown to neck %.3g %s",
                          h.neck, units, h.head_height, units);
    if (h.unit_mm > 0)
      absl::StrAppendFormat(&out, " = %.0f mm", h.head_height * h.unit_mm);
    if (h.unit_detected)
      absl::StrAppendFormat(&out, " (units %s from the head's height)",
                            UnitsName(h.unit_mm));
  }
  if (h.body)
    absl::StrAppendFormat(&out, "; region above %.3g %s: %d of %d vertices",
                          h.cut, units, static_cast<int>(h.vertices.size()),
                          target_vertices);
  return out;
}

namespace {

// Cross-sections of a mesh by planes perpendicular to `up`, from the top:
// the extents along `a` and `b` (unit, perpendicular to up and to each
// other) of the points where edges cross each plane, exact for any vertex
// density. Plane k lies at top - (k + 0.5) * step.
struct CrossSections {
  Eigen::RowVector3d up, a, b;
  double top = 0, bottom = 0, step = 0;
  std::vector<double> min_a, max_a, min_b, max_b;

  int levels() const { return static_cast<int>(min_a.size()); }
  double Level(int k) const { return top - (k + 0.5) * step; }
  bool Empty(int k) const { return !(max_a[k] >= min_a[k]); }
  double ExtentA(int k) const { return Empty(k) ? 0 : max_a[k] - min_a[k]; }
  double ExtentB(int k) const { return Empty(k) ? 0 : max_b[k] - min_b[k]; }
  double Width(int k) const { return std::max(ExtentA(k), ExtentB(k)); }
};

CrossSections ComputeCrossSections(const Positions& positions,
                                   const EdgeList& edges,
                                   const Eigen::RowVector3d& up,
                                   const Eigen::RowVector3d& a,
                                   const Eigen::RowVector3d& b, int levels) {
  CrossSections s;
  s.up = up;
  s.a = a;
  s.b = b;
  const Eigen::VectorXd u = positions * up.transpose();
  s.top = u.maxCoeff();
  s.bottom = u.minCoeff();
  s.step = (s.top - s.bottom) / levels;
  const double inf = std::numeric_limits<double>::infinity();
  s.min_a.assign(levels, inf);
  s.max_a.assign(levels, -inf);
  s.min_b.assign(levels, inf);
  s.max_b.assign(levels, -inf);
  if (!(s.step > 0)) return s;
  for (const auto& [i, j] : edges.edges) {
    const double ui = u[i], uj = u[j];
    if (ui == uj) continue;
    const double hi = std::max(ui, uj), lo = std::min(ui, uj);
    const int k0 = std::max(
        0, static_cast<int>(std::ceil((s.top - hi) / s.step - 0.5)));
    const int k1 =
        std::min(levels - 1,
                 static_cast<int>(std::floor((s.top - lo) / s.step - 0.5)));
    for (int k = k0; k <= k1; ++k) {
      const double t = (s.Level(k) - ui) / (uj - ui);
      const Eigen::RowVector3d p =
          positions.row(i) + t * (positions.row(j) - positions.row(i));
      const double pa = p.dot(a), pb = p.dot(b);
      s.min_a[k] = std::min(s.min_a[k], pa);
      s.max_a[k] = std::max(s.max_a[k], pa);
      s.min_b[k] = std::min(s.min_b[k], pb);
      s.max_b[k] = std::max(s.max_b[k], pb);
    }
  }
  return s;
}

struct Neck {
  int level = -1;  // index into the cross-sections
  double head_height = 0;
  double fraction = 1;  // head_height / the mesh's length along up
};

// The first neck from the top (HeadOptions), if any.
std::optional<Neck> FindNeck(const CrossSections& s,
                             const HeadOptions& options) {
  const int n = s.levels();
  const double length = s.top - s.bottom;
  double above = 0;  // widest cross-section so far
  for (int k = 0; k < n; ++k) {
    const double w = s.Width(k);
    above = std::max(above, w);
    if (s.Empty(k) || !(w <= options.neck_fraction * above)) continue;
    const double height = (k + 0.5) * s.step;
    if (height > options.max_head_fraction * length) return std::nullopt;
    const int reach =
        k + static_cast<int>(options.shoulder_reach * height / s.step);
    int shoulders = -1;
    for (int j = k + 1; j <= std::min(reach, n - 1); ++j) {
      if (s.Width(j) >= options.shoulder_ratio * w) {
        shoulders = j;
        break;
      }
    }
    if (shoulders < 0) continue;
    // The narrowest cross-section on the way; a gap (no cross-section) is
    // two parts, not a neck.
    int neck = k;
    bool gap = false;
    for (int j = k; j < shoulders; ++j) {
      gap = gap || s.Empty(j);
      if (!s.Empty(j) && s.Width(j) < s.Width(neck)) neck = j;
    }
    if (gap || s.Width(neck) < options.min_neck_fraction * above) continue;
    // A head is about as high as it is wide (not two hands held apart).
    const double head_height = (neck + 0.5) * s.step;
    if (head_height < options.min_head_aspect * above ||
        head_height > options.max_head_aspect * above)
      continue;
    // The shoulders are centred under the neck along their wider axis.
    const bool along_a = s.ExtentA(shoulders) >= s.ExtentB(shoulders);
    const double centre_neck = along_a
                                   ? 0.5 * (s.min_a[neck] + s.max_a[neck])
                                   : 0.5 * (s.min_b[neck] + s.max_b[neck]);
    const double centre_shoulders =
        along_a ? 0.5 * (s.min_a[shoulders] + s.max_a[shoulders])
                : 0.5 * (s.min_b[shoulders] + s.max_b[shoulders]);
    if (std::abs(centre_neck - centre_shoulders) >
        options.max_offset * s.Width(shoulders))
      continue;
    Neck out;
    out.level = neck;
    out.head_height = head_height;
    out.fraction = out.head_height / length;
    return out;
  }
  return std::nullopt;
}

// Two unit vectors completing `up` to an orthonormal frame; coordinate
// axes when `up` is one.
void Complement(const Eigen::RowVector3d& up, Eigen::RowVector3d* a,
                Eigen::RowVector3d* b) {
  int k = 0;
  up.cwiseAbs().maxCoeff(&k);
  if (std::abs(up[k]) == 1.0) {
    *a = Eigen::RowVector3d::Zero();
    *b = Eigen::RowVector3d::Zero();
    (*a)[(k + 1) % 3] = 1;
    (*b)[(k + 2) % 3] = 1;
    return;
  }
  Eigen::RowVector3d other = Eigen::RowVector3d::Zero();
  other[(k + 1) % 3] = 1;
  *a = up.cross(other).normalized();
  *b = up.cross(*a).normalized();
}

// How far, on average over the lower half of the head, the head stands out
// ahead of the neck's centre along `a` and `b` (positive: towards +a / +b)
// against behind it, in head heights. The face's side stands out most (jaw,
// mouth, nose); the head is left-right symmetric.
Eigen::Vector2d Asymmetry(const CrossSections& s, const Neck& neck) {
  const int k = neck.level;
  const double ca = 0.5 * (s.min_a[k] + s.max_a[k]);
  const double cb = 0.5 * (s.min_b[k] + s.max_b[k]);
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  int count = 0;
  const int first = std::max(0, k - static_cast<int>(0.5 * k));
  for (int j = first; j < k; ++j) {
    if (s.Empty(j)) continue;
    sum[0] += (s.max_a[j] - ca) - (ca - s.min_a[j]);
    sum[1] += (s.max_b[j] - cb) - (cb - s.min_b[j]);
    ++count;
  }
  if (count == 0) return Eigen::Vector2d::Zero();
  return sum / (count * neck.head_height);
}

// The unit among mm, cm, dm, in, m that makes `height` (target units)
// nearest a reference head height.
double UnitsFromHead(double height, double reference_mm) {
  double best = kMillimetre, best_error = 1e300;
  for (double unit : {kMillimetre, kCentimetre, kInch, kDecimetre, kMetre}) {
    const double error = std::abs(std::log(height * unit / reference_mm));
    if (error < best_error) {
      best = unit;
      best_error = error;
    }
  }
  return best;
}

double Smoothstep01(double t) {
  t = std::clamp(t, 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

}  // namespace

namespace {

// HeadRegion::up and its cross-sections: given, or the coordinate axis (and
// sign) with a neck; of several, the shortest head, then the delivery
// conventions (+y, +z). `neck` is empty when none is found.
CrossSections ChooseUp(const Positions& p, const EdgeList& edges,
                       const HeadOptions& options, HeadRegion* h,
                       std::optional<Neck>* neck) {
  std::vector<Eigen::RowVector3d> candidates;
  if (!options.up.isZero()) {
    candidates.push_back(options.up.normalized());
    h->up_source = HeadRegion::Source::kGiven;
  } else {
    candidates = {Eigen::RowVector3d(0, 1, 0),  Eigen::RowVector3d(0, 0, 1),
                  Eigen::RowVector3d(0, -1, 0), Eigen::RowVector3d(0, 0, -1),
                  Eigen::RowVector3d(1, 0, 0),  Eigen::RowVector3d(-1, 0, 0)};
  }
  std::optional<CrossSections> chosen;
  for (const Eigen::RowVector3d& up : candidates) {
    Eigen::RowVector3d a, b;
    Complement(up, &a, &b);
    CrossSections s = ComputeCrossSections(p, edges, up, a, b, options.levels);
    std::optional<Neck> found = FindNeck(s, options);
    const bool better =
        !chosen ||
        (found && (!*neck || found->fraction < (*neck)->fraction - 1e-9));
    if (!better) continue;
    *neck = found;
    chosen = std::move(s);
    h->up = up;
  }
  if (*neck && h->up_source != HeadRegion::Source::kGiven)
    h->up_source = HeadRegion::Source::kFound;
  return *std::move(chosen);
}

// HeadRegion::front: given, the side the lower head stands out on (with a
// neck), or the convention for the up axis (+z; -y for z up, as Blender's).
absl::Status ChooseFront(const CrossSections& s,
                         const std::optional<Neck>& neck,
                         const HeadOptions& options, HeadRegion* h) {
  if (!options.front.isZero()) {
    const Eigen::RowVector3d f =
        options.front - options.front.dot(h->up) * h->up;
    if (!(f.norm() > 1e-6 * options.front.norm()))
      return absl::InvalidArgumentError(
          "head: the front direction is parallel to up");
    h->front = f.normalized();
    h->front_source = HeadRegion::Source::kGiven;
    return absl::OkStatus();
  }
  const Eigen::RowVector3d convention = std::abs(h->up[2]) > 0.9
                                            ? Eigen::RowVector3d(0, -1, 0)
                                            : Eigen::RowVector3d(0, 0, 1);
  h->front = (convention - convention.dot(h->up) * h->up).normalized();
  if (!neck) return absl::OkStatus();
  const Eigen::Vector2d asym = Asymmetry(s, *neck);
  const int k = std::abs(asym[0]) >= std::abs(asym[1]) ? 0 : 1;
  const double strong = std::abs(asym[k]), weak = std::abs(asym[1 - k]);
  if (strong >= options.min_face_asymmetry && strong >= 2 * weak) {
    h->front = (asym[k] > 0 ? 1.0 : -1.0) * (k == 0 ? s.a : s.b);
    h->front_source = HeadRegion::Source::kFound;
  }
  return absl::OkStatus();
}

// Units, body or head, and the region's vertices with their fade.
void ChooseRegion(const Positions& p, const HeadOptions& options,
                  bool neck_found, HeadRegion* h) {
  if (options.target_unit_mm > 0) {
    h->unit_mm = options.target_unit_mm;
  } else if (neck_found) {
    h->unit_mm = UnitsFromHead(h->head_height, options.reference_head_mm);
    h->unit_detected = true;
  }
  h->body = neck_found &&
            h->neck - h->bottom >= options.min_body_heads * h->head_height;
  h->cut = h->body ? h->neck - options.crop_below_neck * h->head_height
                   : h->bottom;
  const Eigen::VectorXd u = p * h->up.transpose();
  for (int v = 0; v < static_cast<int>(p.rows()); ++v) {
    if (h->body && u[v] < h->cut) continue;
    h->vertices.push_back(v);
    h->fade.push_back(
        h->body ? Smoothstep01((u[v] - h->cut) / (h->neck - h->cut)) : 1.0);
  }
}

}  // namespace

absl::StatusOr<HeadRegion> LocateHead(const Mesh& target,
                                      const HeadOptions& options,
                                      HeadSummary* summary) {
  NFDT_RETURN_IF_ERROR(options.Validate());
  if (target.num_vertices() == 0 || target.num_faces() == 0)
    return absl::InvalidArgumentError(
        "head: the target needs vertices and faces");
  if (FindNonFinite(target.positions).first >= 0)
    return absl::InvalidArgumentError(
        "head: the target has a non-finite coordinate");
  HeadRegion h;
  std::optional<Neck> neck;
  const CrossSections s =
      ChooseUp(target.positions, Edges(target.faces), options, &h, &neck);
  h.top = s.top;
  h.bottom = s.bottom;
  h.neck_found = neck.has_value();
  h.neck = neck ? s.Level(neck->level) : s.bottom;
  h.head_height = neck ? neck->head_height : s.top - s.bottom;
  h.neck_width = neck ? s.Width(neck->level) : 0;
  NFDT_RETURN_IF_ERROR(ChooseFront(s, neck, options, &h));
  h.rotation.row(0) = h.up.cross(h.front);  // the face's left, +x
  h.rotation.row(1) = h.up;
  h.rotation.row(2) = h.front;
  ChooseRegion(target.positions, options, h.neck_found, &h);
  if (summary) {
    summary->region = h;
    summary->target_vertices = target.num_vertices();
  }
  return h;
}

}  // namespace nfdt
