#include "core/synth/face_model.h"

#include <algorithm>
#include <cmath>

#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "core/synth/random.h"

namespace nfdt::synth {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kThetaMax = 78.0 * kPi / 180.0;  // u = 0, 1: near the ears
// Constant seed of the trait -> response map: the same physics in every world.
constexpr uint64_t kResponseMapSeed = 0x5EEDF00Dull;
// The same for the units only the ARKit rig has, so that adding them left the
// core units' responses as they were, bit for bit.
constexpr uint64_t kArkitResponseMapSeed = 0xA4C17F00Dull;

double Clamp(double x, double lo, double hi) {
  return std::min(hi, std::max(lo, x));
}
double Smoothstep(double e0, double e1, double x) {
  double t = Clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}
double Gauss(double d2, double sigma) {
  return std::exp(-0.5 * d2 / (sigma * sigma));
}

// Monotone cubic Hermite interpolation (Fritsch-Carlson), linear beyond ends.
class Spline {
 public:
  Spline(std::vector<double> x, std::vector<double> y)
      : x_(std::move(x)), y_(std::move(y)), m_(x_.size()) {
    const int n = static_cast<int>(x_.size());
    std::vector<double> d(n - 1);
    for (int i = 0; i + 1 < n; ++i)
      d[i] = (y_[i + 1] - y_[i]) / (x_[i + 1] - x_[i]);
    m_[0] = d[0];
    m_[n - 1] = d[n - 2];
    for (int i = 1; i + 1 < n; ++i) {
      m_[i] = d[i - 1] * d[i] <= 0 ? 0 : 2.0 / (1.0 / d[i - 1] + 1.0 / d[i]);
    }
  }
  double operator()(double t) const {
    const int n = static_cast<int>(x_.size());
    if (t <= x_[0]) return y_[0] + m_[0] * (t - x_[0]);
    if (t >= x_[n - 1]) return y_[n - 1] + m_[n - 1] * (t - x_[n - 1]);
    int i = 0;
    while (t > x_[i + 1]) ++i;
    const double h = x_[i + 1] - x_[i], s = (t - x_[i]) / h;
    const double h00 = (1 + 2 * s) * (1 - s) * (1 - s),
                 h10 = s * (1 - s) * (1 - s);
    const double h01 = s * s * (3 - 2 * s), h11 = s * s * (s - 1);
    return h00 * y_[i] + h10 * h * m_[i] + h01 * y_[i + 1] +
           h11 * h * m_[i + 1];
  }

 private:
  std::vector<double> x_, y_, m_;
};

const std::array<TraitRange, kNumTraits> kRanges = {{
    {"face_width", 120, 160},
    {"face_height", 105, 135},
    {"face_depth", 85, 115},
    {"protrusion", 0, 12},
    {"jaw_width", 90, 130},
    {"chin_length", 14, 28},
    {"cheekbone_height", 10, 26},
    {"cheekbone_prominence", 2, 10},
    {"cheek_fullness", 0, 10},
    {"nose_length", 40, 60},
    {"nose_width", 30, 42},
    {"nose_projection", 14, 30},
    {"brow_ridge", 1, 10},
    {"lip_fullness", 3, 12},
    {"mouth_width", 44, 60},
    {"eye_spacing", 56, 70},
    {"forehead_slope", 4, 25},
    {"forehead_height", 48, 76},
}};

// Every unit the face model has: the core rig's 26 (the order of a core
// activation vector), then those only the ARKit rig has.
const std::vector<std::string> kUnits = {
    "jawOpen", "mouthSmile_L", "mouthSmile_R", "mouthFrown_L", "mouthFrown_R",
    "mouthPucker", "mouthFunnel", "mouthStretch_L", "mouthStretch_R",
    "mouthPress", "mouthUpperUp", "mouthLowerDown", "cheekPuff",
    "cheekSquint_L", "cheekSquint_R", "noseSneer_L", "noseSneer_R",
    "browInnerUp", "browOuterUp_L", "browOuterUp_R", "browDown_L", "browDown_R",
    "eyeBlink_L", "eyeBlink_R", "eyeWide_L", "eyeWide_R",
    // ARKit only.
    "eyeLookUp_L", "eyeLookUp_R", "eyeLookDown_L", "eyeLookDown_R",
    "eyeLookIn_L", "eyeLookIn_R", "eyeLookOut_L", "eyeLookOut_R", "eyeSquint_L",
    "eyeSquint_R", "jawForward", "jawLeft", "jawRight", "mouthClose",
    "mouthLeft", "mouthRight", "mouthDimple_L", "mouthDimple_R",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper",
    "mouthPress_L", "mouthPress_R", "mouthUpperUp_L", "mouthUpperUp_R",
    "mouthLowerDown_L", "mouthLowerDown_R"};
enum Unit {
  kJawOpen,
  kSmileL,
  kSmileR,
  kFrownL,
  kFrownR,
  kPucker,
  kFunnel,
  kStretchL,
  kStretchR,
  kPress,
  kUpperUp,
  kLowerDown,
  kCheekPuff,
  kSquintL,
  kSquintR,
  kSneerL,
  kSneerR,
  kBrowInnerUp,
  kBrowOuterUpL,
  kBrowOuterUpR,
  kBrowDownL,
  kBrowDownR,
  kBlinkL,
  kBlinkR,
  kWideL,
  kWideR,
  kNumCoreUnits,
  kLookUpL = kNumCoreUnits,
  kLookUpR,
  kLookDownL,
  kLookDownR,
  kLookInL,
  kLookInR,
  kLookOutL,
  kLookOutR,
  kEyeSquintL,
  kEyeSquintR,
  kJawForward,
  kJawLeft,
  kJawRight,
  kMouthClose,
  kMouthLeft,
  kMouthRight,
  kDimpleL,
  kDimpleR,
  kRollLower,
  kRollUpper,
  kShrugLower,
  kShrugUpper,
  kPressL,
  kPressR,
  kUpperUpL,
  kUpperUpR,
  kLowerDownL,
  kLowerDownR,
  kNumUnits
};

// A set's units as indices of kUnits, in the order of its activations: the
// core rig's 26, or ARKit's 52 names but tongueOut (no tongue part), with
// mouthPress, mouthUpperUp and mouthLowerDown split into _L and _R.
const std::vector<int>& SetUnits(UnitSet set) {
  static const std::vector<int> core = [] {
    std::vector<int> u;
    for (int k = 0; k < kNumCoreUnits; ++k) u.push_back(k);
    return u;
  }();
  static const std::vector<int> arkit = [] {
    std::vector<int> u;
    for (int k = 0; k < kNumUnits; ++k) {
      if (k != kPress && k != kUpperUp && k != kLowerDown) u.push_back(k);
    }
    return u;
  }();
  return set == UnitSet::kArkit ? arkit : core;
}

// ---------------------------------------------------------- neutral surface

// Identity geometry in millimetres: landmark heights and profiles.
struct Shape {
  std::array<double, kNumTraits> t;
  double y_chin, y_sto, y_sn, y_eye, y_brow, y_top;
  Spline y_of_v{{0, 1}, {0, 1}};
  Spline half_width{{0, 1}, {0, 1}};
  Spline front_z{{0, 1}, {0, 1}};
  // Horizontal warp so mouth corners and eye corners land at the identity's
  // millimetre positions while the cuts stay fixed in (u, v).
  double mouth_delta = 0;
  double eye_delta[2] = {0, 0};
  double s_mouth = 0, s_eye[2] = {0, 0};
  // Random field: sum of low-frequency sinusoids in (u, v).
  std::vector<std::array<double, 4>> field;  // amplitude, ku, kv, phase
  double ear_g = 0;
  double lip_gap_scale = 1;  // Identity::lip_gap_scale
};

constexpr double kWarpSigma = 0.12;
double Odd(double s, double c) {
  return std::exp(-0.5 * (s - c) * (s - c) / (kWarpSigma * kWarpSigma)) -
         std::exp(-0.5 * (s + c) * (s + c) / (kWarpSigma * kWarpSigma));
}

Shape MakeShape(const Identity& id) {
  Shape sh;
  sh.t = id.traits;
  sh.lip_gap_scale = id.lip_gap_scale;
  const auto& t = id.traits;
  sh.y_eye = -4;
  sh.y_brow = 14;
  sh.y_top = sh.y_brow + t[kForeheadHeight];
  sh.y_sn = -t[kNoseLength];
  sh.y_chin = -t[kFaceHeight];
  sh.y_sto = sh.y_chin + t[kChinLength] + 18;
  sh.y_sto = Clamp(sh.y_sto, sh.y_chin + 24, sh.y_sn - 10);
  sh.y_of_v =
      Spline({0, DomainCuts::kMouthV, 0.34, DomainCuts::kEyeV, 0.6, 1},
             {sh.y_chin, sh.y_sto, sh.y_sn, sh.y_eye, sh.y_brow, sh.y_top});
  const double fw = t[kFaceWidth] / 2, jw = t[kJawWidth] / 2;
  const double y_cb = sh.y_eye - t[kCheekboneHeight];
  sh.half_width = Spline(
      {sh.y_chin, sh.y_sto - 12, sh.y_sto, y_cb, sh.y_eye, sh.y_brow, sh.y_top},
      {0.45 * jw, 0.9 * jw, 0.5 * (jw + fw) * 0.97, fw, 0.97 * fw, 0.93 * fw,
       0.78 * fw});
  const double slope = std::tan(t[kForeheadSlope] * kPi / 180);
  sh.front_z =
      Spline({sh.y_chin, sh.y_sto, sh.y_sn, sh.y_eye, sh.y_brow, sh.y_top},
             {-8, 0, 2, -6, 0, -slope * t[kForeheadHeight]});
  sh.ear_g = std::pow(1 - std::pow(std::sin(kThetaMax), 2), 0.45);

  // Horizontal warp: solve for the offsets that put the corners in place.
  auto s_of_u = [](double u) { return std::sin((2 * u - 1) * kThetaMax); };
  sh.s_mouth = s_of_u(0.5 + DomainCuts::kMouthHalfU);
  const double hw_m = sh.half_width(sh.y_sto);
  const double target_m = Clamp(t[kMouthWidth] / 2 / hw_m, 0.15, 0.8);
  sh.mouth_delta = (target_m - sh.s_mouth) / Odd(sh.s_mouth, sh.s_mouth);
  sh.s_eye[0] = s_of_u(0.5 + DomainCuts::kEyeInnerU);
  sh.s_eye[1] = s_of_u(0.5 + DomainCuts::kEyeOuterU);
  const double hw_e = sh.half_width(sh.y_eye);
  const double eye_half = 14.5 * t[kFaceWidth] / 140;
  double target_e[2] = {
      Clamp((t[kEyeSpacing] / 2 - eye_half) / hw_e, 0.08, 0.6),
      Clamp((t[kEyeSpacing] / 2 + eye_half) / hw_e, 0.2, 0.85)};
  Eigen::Matrix2d a;
  Eigen::Vector2d b;
  for (int r = 0; r < 2; ++r) {
    for (int c = 0; c < 2; ++c) a(r, c) = Odd(sh.s_eye[r], sh.s_eye[c]);
    b(r) = target_e[r] - sh.s_eye[r];
  }
  Eigen::Vector2d d = a.fullPivLu().solve(b);
  sh.eye_delta[0] = d(0);
  sh.eye_delta[1] = d(1);

  Rng rng = Rng::Stream(id.field_seed, 17);
  const int kTerms = 10;
  for (int i = 0; i < kTerms; ++i) {
    const double ang = rng.Uniform(0, 2 * kPi);
    const double freq = rng.Uniform(0.6, 2.6);
    sh.field.push_back(
        {id.field_amplitude_mm * std::sqrt(2.0 / kTerms) * rng.Normal(),
         freq * std::cos(ang), freq * std::sin(ang), rng.Uniform(0, 2 * kPi)});
  }
  return sh;
}

// Half-height (in v) by which the neutral opens a cut at u: which = 0 mouth,
// 1 left eye (u > 0.5), 2 right eye; side = +1 upper edge, -1 lower edge.
double CutProfile(double u, int which, double* x_norm) {
  double c, half;
  if (which == 0) {
    c = 0.5;
    half = DomainCuts::kMouthHalfU;
  } else {
    const double mid = 0.5 * (DomainCuts::kEyeInnerU + DomainCuts::kEyeOuterU);
    c = which == 1 ? 0.5 + mid : 0.5 - mid;
    half = 0.5 * (DomainCuts::kEyeOuterU - DomainCuts::kEyeInnerU);
  }
  const double x = (u - c) / half;
  if (x_norm) *x_norm = x;
  return std::abs(x) < 1 ? 1 - x * x : 0;
}
double CutWarpHalfHeight(double u, int which, int side) {
  double x;
  const double p = CutProfile(u, which, &x);
  if (p <= 0) return 0;
  if (which == 0) return 0.004 * std::pow(p, 0.8);
  // Almond: the upper lid peaks a little toward the nose.
  const double inward = which == 1 ? -x : x;
  return side > 0 ? 0.026 * std::pow(p, 0.7) * (1 + 0.15 * inward)
                  : 0.014 * std::pow(p, 0.9);
}

// Opens the cuts: v' = v + side * h(u) * exp(-(dv / kappa)^2).
// `lip_gap` scales the mouth's opening (Identity::lip_gap_scale).
double WarpV(double u, double v, int side, double lip_gap) {
  double out = v;
  {
    const double dv = v - DomainCuts::kMouthV;
    const int sd =
        side != 0 && std::abs(dv) < 1e-12 ? side : (dv >= 0 ? 1 : -1);
    const double h = lip_gap * CutWarpHalfHeight(u, 0, sd);
    if (h > 0) out += sd * h * std::exp(-dv * dv / (0.03 * 0.03));
  }
  {
    const double dv = v - DomainCuts::kEyeV;
    const int sd =
        side != 0 && std::abs(dv) < 1e-12 ? side : (dv >= 0 ? 1 : -1);
    const double h =
        std::max(CutWarpHalfHeight(u, 1, sd), CutWarpHalfHeight(u, 2, sd));
    if (h > 0) out += sd * h * std::exp(-dv * dv / (0.06 * 0.06));
  }
  return out;
}

// The neutral surface at (u, warped v), millimetres.
// `features` false gives the underlying head form (no nose, lips, ...): its
// smooth frame carries the action units' displacements.
Eigen::Vector3d BasePoint(const Shape& sh, double u, double vw,
                          bool features = true) {
  const auto& t = sh.t;
  const double y = sh.y_of_v(vw);
  double s = std::sin((2 * u - 1) * kThetaMax);
  const double wm = std::exp(-std::pow((vw - DomainCuts::kMouthV) / 0.1, 2));
  const double we = std::exp(-std::pow((vw - DomainCuts::kEyeV) / 0.1, 2));
  s += wm * sh.mouth_delta * Odd(s, sh.s_mouth) +
       we * (sh.eye_delta[0] * Odd(s, sh.s_eye[0]) +
             sh.eye_delta[1] * Odd(s, sh.s_eye[1]));
  s = Clamp(s, -0.995, 0.995);
  const double hw = sh.half_width(y);
  const double x = hw * s;
  const double g = (std::pow(1 - s * s, 0.45) - sh.ear_g) / (1 - sh.ear_g);
  const double front = Clamp(g, 0.0, 1.0);
  double z = (t[kFaceDepth] + sh.front_z(y)) * g;
  if (!features) return Eigen::Vector3d(x, y, z);

  // Features, anchored to the landmark heights.
  const double x2 = x * x;
  // Nose: a ridge from the nasion to the tip, then the columella.
  const double tip_y = sh.y_sn + 7;
  const double along = Clamp((0 - y) / (0 - tip_y), 0.0, 1.3);
  const double ridge = (0.22 + 0.78 * std::pow(Clamp(along, 0, 1), 1.6)) *
                       Smoothstep(sh.y_sn - 3, sh.y_sn + 4, y) *
                       (1 - Smoothstep(0, 8, y));
  const double nose_w = 5 + (t[kNoseWidth] * 0.28 - 5) * Clamp(along, 0, 1);
  z += t[kNoseProjection] * ridge * Gauss(x2, nose_w);
  for (int k = -1; k <= 1; k += 2) {  // alar wings
    z += 4.5 * Gauss(std::pow(x - k * t[kNoseWidth] * 0.38, 2) +
                         std::pow(y - sh.y_sn - 5, 2),
                     5.5);
  }
  // Brow ridge, eye sockets, cheekbones, cheeks.
  z += t[kBrowRidge] * Gauss(std::pow(y - sh.y_brow + 2, 2), 7) *
       Gauss(x2, 45) * front;
  const double ex = t[kEyeSpacing] / 2;
  const double y_cb = sh.y_eye - t[kCheekboneHeight];
  for (int k = -1; k <= 1; k += 2) {
    const double dx = x - k * ex;
    z -= 7 * std::exp(-0.5 * (dx * dx / (15 * 15) +
                              std::pow(y - sh.y_eye, 2) / (10 * 10)));
    z += t[kCheekboneProminence] *
         std::exp(-0.5 * (std::pow(x - k * t[kFaceWidth] * 0.3, 2) / (18 * 18) +
                          std::pow(y - y_cb, 2) / (11 * 11)));
    z += t[kCheekFullness] *
         std::exp(-0.5 *
                  (std::pow(x - k * (t[kMouthWidth] / 2 + 20), 2) / (17 * 17) +
                   std::pow(y - sh.y_sto - 10, 2) / (17 * 17)));
  }
  // Midface protrusion, lips, mentolabial sulcus, chin.
  z += t[kProtrusion] * Gauss(std::pow(y - sh.y_sn, 2), 22) * Gauss(x2, 38);
  const double mw = t[kMouthWidth] / 2;
  const double lip_x = std::exp(-std::pow(x2 / (mw * mw), 2));
  z += t[kLipFullness] * 0.8 * lip_x *
       (Gauss(std::pow(y - sh.y_sto - 4, 2), 3.8) +
        0.9 * Gauss(std::pow(y - sh.y_sto + 5, 2), 4.2));
  z -= 3 * Gauss(std::pow(y - sh.y_sto + 15, 2), 4) * Gauss(x2, 18);
  z += 6 * Gauss(std::pow(y - sh.y_chin - 11, 2), 9) * Gauss(x2, 16);

  Eigen::Vector3d p(x, y, z);
  // Random field along the head's radial direction.
  double f = 0;
  for (const auto& term : sh.field) {
    f += term[0] * std::sin(2 * kPi * (term[1] * u + term[2] * vw) + term[3]);
  }
  p += f * Eigen::Vector3d(s, 0, std::sqrt(1 - s * s));
  return p;
}

Eigen::Vector3d SurfacePoint(const Shape& sh, const SurfaceSample& q) {
  return BasePoint(sh, q.u, WarpV(q.u, q.v, q.side, sh.lip_gap_scale));
}

// ------------------------------------------------------- the response map

struct MapWeights {
  static constexpr int kHidden = 10;
  Eigen::MatrixXd w1, w2;
  Eigen::VectorXd b1;
};
MapWeights MakeWeights(uint64_t seed, int outputs) {
  MapWeights m;
  Rng rng(seed);
  m.w1.resize(MapWeights::kHidden, kNumTraits);
  m.b1.resize(MapWeights::kHidden);
  m.w2.resize(outputs, MapWeights::kHidden);
  for (int i = 0; i < m.w1.size(); ++i)
    m.w1(i) = rng.Normal() * 1.6 / std::sqrt(kNumTraits * 1.0);
  for (int i = 0; i < m.b1.size(); ++i) m.b1(i) = rng.Normal() * 0.3;
  for (int i = 0; i < m.w2.size(); ++i)
    m.w2(i) = rng.Normal() / std::sqrt(MapWeights::kHidden * 1.0);
  return m;
}
// The core units' map: 4 outputs per unit and 11 for the jaw, cheeks, lips,
// wrinkles and correctives.
const MapWeights& CoreWeights() {
  static const MapWeights w =
      MakeWeights(kResponseMapSeed, 4 * kNumCoreUnits + 11);
  return w;
}
// The ARKit-only units' map: 4 outputs per unit.
const MapWeights& ArkitWeights() {
  static const MapWeights w =
      MakeWeights(kArkitResponseMapSeed, 4 * (kNumUnits - kNumCoreUnits));
  return w;
}

}  // namespace

const std::array<TraitRange, kNumTraits>& TraitRanges() { return kRanges; }
const std::vector<std::string>& ActionUnitNames(UnitSet set) {
  static const std::vector<std::string> core(kUnits.begin(),
                                             kUnits.begin() + kNumCoreUnits);
  static const std::vector<std::string> arkit = [] {
    std::vector<std::string> names;
    for (int k : SetUnits(UnitSet::kArkit)) names.push_back(kUnits[k]);
    return names;
  }();
  return set == UnitSet::kArkit ? arkit : core;
}
int NumActionUnits(UnitSet set) {
  return static_cast<int>(SetUnits(set).size());
}
int FindActionUnit(const std::string& name, UnitSet set) {
  const std::vector<std::string>& names = ActionUnitNames(set);
  for (int i = 0; i < static_cast<int>(names.size()); ++i) {
    if (names[i] == name) return i;
  }
  return -1;
}

absl::StatusOr<UnitSet> ParseUnitSet(const std::string& name) {
  if (name == "core") return UnitSet::kCore;
  if (name == "arkit") return UnitSet::kArkit;
  return absl::InvalidArgumentError(
      absl::StrCat("--units: \"", name, "\" is not core or arkit"));
}
const char* UnitSetName(UnitSet set) {
  return set == UnitSet::kArkit ? "arkit" : "core";
}

namespace {
// `set`'s activations as one entry per unit of the face model, each clamped
// to [0, 1] (missing trailing entries and units outside `set`: 0).
std::vector<double> ModelActivations(const Activations& activations,
                                     UnitSet set) {
  const std::vector<int>& units = SetUnits(set);
  std::vector<double> a(kNumUnits, 0.0);
  for (int k = 0; k < static_cast<int>(units.size()) && k < activations.size();
       ++k) {
    a[units[k]] = Clamp(activations(k), 0, 1);
  }
  return a;
}
}  // namespace

EyeGaze GazeOf(const Activations& activations, UnitSet set) {
  EyeGaze g;
  if (set != UnitSet::kArkit) return g;
  const std::vector<double> a = ModelActivations(activations, set);
  for (int e = 0; e < 2; ++e) {
    const int up = e == 0 ? kLookUpL : kLookUpR;
    const int down = e == 0 ? kLookDownL : kLookDownR;
    const int in = e == 0 ? kLookInL : kLookInR;
    const int out = e == 0 ? kLookOutL : kLookOutR;
    g.up_deg[e] = EyeGaze::kUpDeg * a[up] - EyeGaze::kDownDeg * a[down];
    // The left eye (x > 0) looks out toward +x, the right eye in.
    const double outward = EyeGaze::kSideDeg * (a[out] - a[in]);
    g.left_deg[e] = e == 0 ? outward : -outward;
  }
  return g;
}

bool OnCut(double u, double v) {
  if (std::abs(v - DomainCuts::kMouthV) < 1e-12) {
    return CutProfile(u, 0, nullptr) > 0;
  }
  if (std::abs(v - DomainCuts::kEyeV) < 1e-12) {
    return CutProfile(u, 1, nullptr) > 0 || CutProfile(u, 2, nullptr) > 0;
  }
  return false;
}

Identity SampleIdentity(uint64_t seed) {
  Rng rng = Rng::Stream(seed, 1);
  Identity id;
  const double size = rng.Normal();  // overall size couples widths and heights
  for (int k = 0; k < kNumTraits; ++k) {
    const double mid = 0.5 * (kRanges[k].min + kRanges[k].max);
    const double half = 0.5 * (kRanges[k].max - kRanges[k].min);
    double coupling = 0;
    if (k == kFaceWidth || k == kFaceHeight || k == kJawWidth ||
        k == kFaceDepth || k == kNoseLength || k == kMouthWidth ||
        k == kEyeSpacing) {
      coupling = 0.5;
    }
    const double z =
        coupling * size + std::sqrt(1 - coupling * coupling) * rng.Normal();
    id.traits[k] = mid + half * std::tanh(0.55 * z) / std::tanh(0.55 * 2.2);
    id.traits[k] = Clamp(id.traits[k], kRanges[k].min, kRanges[k].max);
  }
  id.field_seed = rng.Next();
  id.field_amplitude_mm = rng.Uniform(1.0, 2.2);
  id.idiosyncrasy_seed = rng.Next();
  return id;
}

Identity TemplateIdentity(uint64_t seed) {
  Identity id;
  for (int k = 0; k < kNumTraits; ++k) {
    id.traits[k] = 0.5 * (kRanges[k].min + kRanges[k].max);
  }
  id.field_seed = Rng::Stream(seed, 2).Next();
  id.field_amplitude_mm = 1.2;
  id.idiosyncrasy_scale = 0;
  return id;
}

Identity CreatureIdentity(uint64_t seed) {
  Identity id;
  auto& t = id.traits;
  t[kFaceWidth] = 195;
  t[kFaceHeight] = 150;
  t[kFaceDepth] = 140;
  t[kProtrusion] = 26;
  t[kJawWidth] = 170;
  t[kChinLength] = 36;
  t[kCheekboneHeight] = 8;
  t[kCheekboneProminence] = 16;
  t[kCheekFullness] = 14;
  t[kNoseLength] = 70;
  t[kNoseWidth] = 58;
  t[kNoseProjection] = 44;
  t[kBrowRidge] = 17;
  t[kLipFullness] = 16;
  t[kMouthWidth] = 84;
  t[kEyeSpacing] = 92;
  t[kForeheadSlope] = 34;
  t[kForeheadHeight] = 42;
  id.field_seed = Rng::Stream(seed, 3).Next();
  id.field_amplitude_mm = 3.5;
  id.idiosyncrasy_seed = Rng::Stream(seed, 4).Next();
  return id;
}

ResponseParams ResponseFromTraits(
    const std::array<double, kNumTraits>& traits) {
  const int n = kNumCoreUnits;
  const MapWeights& m = CoreWeights();
  Eigen::VectorXd z(kNumTraits);
  for (int k = 0; k < kNumTraits; ++k) {
    z(k) = (traits[k] - 0.5 * (kRanges[k].min + kRanges[k].max)) /
           (0.5 * (kRanges[k].max - kRanges[k].min));
  }
  // Smoothly saturate traits far outside the adult range (the creature).
  for (int k = 0; k < kNumTraits; ++k) z(k) = 2.0 * std::tanh(0.5 * z(k));
  const Eigen::VectorXd h = (m.w1 * z + m.b1).array().tanh().matrix();
  const Eigen::VectorXd o = m.w2 * h;
  const MapWeights& ma = ArkitWeights();
  const Eigen::VectorXd oa =
      ma.w2 * (ma.w1 * z + ma.b1).array().tanh().matrix();
  const auto& t = traits;
  ResponseParams r;
  r.gain.resize(kNumUnits);
  r.gamma.resize(kNumUnits);
  r.extent.resize(kNumUnits);
  r.twist_deg.resize(kNumUnits);
  // Ranges: what a template blend could imitate (a stronger or weaker unit,
  // its curve, its opening angle) varies modestly; what it cannot (the
  // direction of motion, the jaw's glide, the extent of a mask) varies more.
  const int na = kNumUnits - kNumCoreUnits;
  for (int k = 0; k < kNumUnits; ++k) {
    const bool core = k < n;
    const Eigen::VectorXd& out = core ? o : oa;
    const int j = core ? k : k - n, stride = core ? n : na;
    r.gain[k] = std::exp(0.15 * std::tanh(1.4 * out(j))) *
                std::pow(Clamp(t[kFaceWidth] / 140, 0.85, 1.15), 0.25);
    r.gamma[k] = std::exp(0.15 * std::tanh(1.2 * out(stride + j)));
    r.extent[k] = std::exp(0.75 * std::tanh(1.2 * out(2 * stride + j)));
    r.twist_deg[k] = 63 * std::tanh(1.5 * out(3 * stride + j));
  }
  const double* e = o.data() + 4 * n;
  // The hinge sits in front of the ear, below the eye line; it moves with
  // face height and depth and with the map (10th-90th percentile over the
  // population: a 22 mm range in height, 45 mm in depth): the effective
  // centre of the lower face's arc, which the soft tissue spreads far more
  // than the bony joint.
  r.jaw_hinge =
      Eigen::Vector3d(0, -4 - (0.27 + 0.165 * std::tanh(e[1])) * t[kFaceHeight],
                      t[kFaceDepth] * (0.12 + 0.3 * std::tanh(e[2])));
  // People open the mouth by a similar distance, not by a similar angle: the
  // angle shrinks as the chin sits further from the hinge (chin distance of
  // the average face: 112 mm), within +-8% from the map.
  const double chin_distance = std::hypot(-t[kFaceHeight] - r.jaw_hinge.y(),
                                          t[kFaceDepth] - 8 - r.jaw_hinge.z());
  r.jaw_angle_deg =
      24 * (112.0 / chin_distance) * std::exp(0.08 * std::tanh(1.5 * e[0]));
  // About 2.3-25 mm (1st-99th percentile; 10th-90th 2.7-20): longer chins
  // and deeper faces glide further; the eminence is steeper (10th-90th
  // percentile 22-43 deg) for taller faces.
  r.jaw_glide_mm =
      7.5 * std::exp(1.25 * std::tanh(1.5 * e[9] + 0.8 * z(kChinLength) +
                                      0.5 * z(kFaceDepth)));
  r.jaw_glide_deg = 35 + 21 * std::tanh(1.2 * e[10] + 0.6 * z(kFaceHeight));
  r.cheek_bulge_mm = (0.8 + 0.5 * t[kCheekFullness]) * std::exp(0.1 * e[3]);
  r.wrinkle_spacing_mm = t[kForeheadHeight] / 4.2;
  r.wrinkle_depth_mm = 1.1 * std::exp(0.25 * e[4]);
  r.lip_roll_mm = 0.32 * t[kLipFullness] * std::exp(0.1 * e[5]);
  r.jaw_band = std::exp(0.5 * std::tanh(1.5 * e[7]));
  // Soft tissue of the chin slides down on opening, more for a long chin.
  r.jaw_drag_mm =
      4 * std::pow(t[kChinLength] / 21, 2) * std::exp(0.4 * std::tanh(e[8]));
  for (int c = 0; c < 3; ++c)
    r.corrective[c] = std::exp(0.3 * o(4 * n + 4 + (c + 2) % 3));
  r.corrective[1] *= std::exp(0.1 * e[6]);
  return r;
}

ResponseParams ResponseOf(const Identity& identity) {
  ResponseParams r = ResponseFromTraits(identity.traits);
  const double s = identity.idiosyncrasy_scale;
  if (s == 0) return r;
  // Idiosyncrasy: small seeded perturbations the neutral does not reveal.
  Rng rng = Rng::Stream(identity.idiosyncrasy_seed, 5);
  for (int k = 0; k < kNumCoreUnits; ++k) {
    r.gain[k] *= std::exp(s * 0.045 * rng.Normal());
    r.gamma[k] *= std::exp(s * 0.035 * rng.Normal());
    r.extent[k] *= std::exp(s * 0.02 * rng.Normal());
    r.twist_deg[k] += s * 2.0 * rng.Normal();
  }
  r.jaw_angle_deg *= std::exp(s * 0.02 * rng.Normal());
  r.jaw_drag_mm *= std::exp(s * 0.05 * rng.Normal());
  r.jaw_glide_mm *= std::exp(s * 0.05 * rng.Normal());
  r.jaw_glide_deg += s * 1.5 * rng.Normal();
  r.jaw_hinge += s * 0.8 * Eigen::Vector3d(0, rng.Normal(), rng.Normal());
  r.cheek_bulge_mm *= std::exp(s * 0.05 * rng.Normal());
  r.lip_roll_mm *= std::exp(s * 0.05 * rng.Normal());
  for (double& c : r.corrective) c *= std::exp(s * 0.05 * rng.Normal());
  // The ARKit-only units from a stream of their own (the core draws above
  // are as they were before these units existed).
  Rng arkit = Rng::Stream(identity.idiosyncrasy_seed, 6);
  for (int k = kNumCoreUnits; k < kNumUnits; ++k) {
    r.gain[k] *= std::exp(s * 0.045 * arkit.Normal());
    r.gamma[k] *= std::exp(s * 0.035 * arkit.Normal());
    r.extent[k] *= std::exp(s * 0.02 * arkit.Normal());
    r.twist_deg[k] += s * 2.0 * arkit.Normal();
  }
  return r;
}

// ------------------------------------------------------------- FaceModel

namespace {

enum Curve {
  kPower,    // r = a^gamma
  kLate,     // r^2: engages toward full activation
  kBump,     // 4 r (1 - r): out and back (an arc)
  kProduct,  // r_a * r_b: a corrective
};

// The lips and mouth corners cannot be pulled every way at once: per side,
// the load of the units acting on that corner (smile, frown, stretch, and
// pucker and funnel, which gather both corners; half for press, upper lip
// up and lower lip down) passes unchanged up to 1.5 and saturates smoothly
// toward 2.2 beyond (C1 at 1.5), scaling that side's units and the shared
// ones (by the more loaded side). Any unit alone, and the sparse
// combinations people make, are unchanged; piling antagonists up (smile +
// frown + stretch + pucker at full) no longer folds the lips. The same for
// every identity: it is mechanics, not style.
// The ARKit set's units count the same way: a dimple as a corner unit of its
// side, the halves of press, upper lip up and lower lip down as half units of
// their side, mouthLeft / Right (which carry both corners) as shared units,
// roll and shrug as shared half units. A core activation vector has them at
// 0, so its load is what it was before they existed.
void LimitMouthLoad(std::vector<double>& a) {
  constexpr double kFree = 1.5, kCap = 2.2;
  const int shared_full[] = {kPucker, kFunnel, kMouthLeft, kMouthRight};
  const int shared_half[] = {kPress,     kUpperUp,    kLowerDown, kRollLower,
                             kRollUpper, kShrugLower, kShrugUpper};
  double shared = 0;
  for (int k : shared_full) shared += a[k];
  for (int k : shared_half) shared += 0.5 * a[k];
  double scale[2];
  const int side_units[2][4] = {{kSmileL, kFrownL, kStretchL, kDimpleL},
                                {kSmileR, kFrownR, kStretchR, kDimpleR}};
  const int side_half[2][3] = {{kPressL, kUpperUpL, kLowerDownL},
                               {kPressR, kUpperUpR, kLowerDownR}};
  for (int side = 0; side < 2; ++side) {
    double load = shared;
    for (int k : side_units[side]) load += a[k];
    for (int k : side_half[side]) load += 0.5 * a[k];
    scale[side] = 1;
    if (load > kFree) {
      const double limited =
          kFree + (kCap - kFree) * std::tanh((load - kFree) / (kCap - kFree));
      scale[side] = limited / load;
    }
    for (int k : side_units[side]) a[k] *= scale[side];
    for (int k : side_half[side]) a[k] *= scale[side];
  }
  const double both = std::min(scale[0], scale[1]);
  for (int k : shared_full) a[k] *= both;
  for (int k : shared_half) a[k] *= both;
}

}  // namespace

FaceModel::FaceModel(const Identity& identity,
                     const std::vector<SurfaceSample>& samples, UnitSet set)
    : FaceModel(identity, ResponseOf(identity), samples, set) {}

FaceModel::FaceModel(const Identity& identity, const ResponseParams& response,
                     const std::vector<SurfaceSample>& samples, UnitSet set)
    : identity_(identity), response_(response), set_(set) {
  Build(samples);
}

void FaceModel::Build(const std::vector<SurfaceSample>& samples) {
  const Shape sh = MakeShape(identity_);
  const ResponseParams& rp = response_;
  const auto& t = identity_.traits;
  const int nv = static_cast<int>(samples.size());
  const double scale = t[kFaceWidth] / 140;
  const double mw = t[kMouthWidth] / 2;

  neutral_.resize(nv, 3);
  Positions tu(nv, 3), tv(nv, 3), hn(nv, 3), nn(nv, 3);
  std::vector<double> yc(nv);  // closed-cut height (mm)
  for (int i = 0; i < nv; ++i) {
    const SurfaceSample& q = samples[i];
    const double vw = WarpV(q.u, q.v, q.side, sh.lip_gap_scale);
    const Eigen::Vector3d p = BasePoint(sh, q.u, vw);
    neutral_.row(i) = p.transpose();
    const double e = 1e-4;
    // Detailed normal (wrinkles, lid bulge) and the head form's frame.
    {
      const Eigen::Vector3d du =
          BasePoint(sh, q.u + e, vw) - BasePoint(sh, q.u - e, vw);
      const Eigen::Vector3d dv =
          BasePoint(sh, q.u, vw + e) - BasePoint(sh, q.u, vw - e);
      nn.row(i) = du.cross(dv).normalized().transpose();
    }
    Eigen::Vector3d du =
        BasePoint(sh, q.u + e, vw, false) - BasePoint(sh, q.u - e, vw, false);
    Eigen::Vector3d dv =
        BasePoint(sh, q.u, vw + e, false) - BasePoint(sh, q.u, vw - e, false);
    du.normalize();
    const Eigen::Vector3d n = du.cross(dv).normalized();
    const Eigen::Vector3d up = n.cross(du).normalized();
    tu.row(i) = du.transpose();
    tv.row(i) = up.transpose();
    hn.row(i) = n.transpose();
    yc[i] = sh.y_of_v(q.v);
  }
  auto P = [&](int i) -> Eigen::Vector3d {
    return neutral_.row(i).transpose();
  };
  auto Frame = [&](int i, double out, double up,
                   double normal) -> Eigen::Vector3d {
    return out * tu.row(i).transpose() + up * tv.row(i).transpose() +
           normal * hn.row(i).transpose();
  };
  // Around the lips the surface curls (vermilion, philtrum, sulcus): there
  // displacements use the head's fixed up and forward directions, since
  // offsets along curling tangents or normals would fold thin triangles.
  auto MouthFrame = [&](int i, double out, double up,
                        double fwd) -> Eigen::Vector3d {
    Eigen::Vector3d lateral = tu.row(i).transpose();
    lateral.y() = 0;
    lateral.normalize();
    return out * lateral + Eigen::Vector3d(0, up, fwd);
  };
  auto Landmark = [&](double u, double v, int side) {
    return SurfacePoint(sh, {u, v, side});
  };
  const double eye_mid =
      0.5 * (DomainCuts::kEyeInnerU + DomainCuts::kEyeOuterU);
  // Landmarks per side k (0 = left, x > 0; 1 = right).
  Eigen::Vector3d corner[2], cheek[2], eye[2], brow_in[2], brow_out[2],
      brow_mid[2], alar[2], infraorbital[2];
  for (int k = 0; k < 2; ++k) {
    const double sg = k == 0 ? 1 : -1;
    corner[k] =
        Landmark(0.5 + sg * DomainCuts::kMouthHalfU, DomainCuts::kMouthV, 0);
    cheek[k] = Landmark(0.5 + sg * 0.22, 0.31, 0);
    eye[k] = Landmark(0.5 + sg * eye_mid, DomainCuts::kEyeV, 0);
    brow_in[k] = Landmark(0.5 + sg * 0.1, 0.6, 0);
    brow_out[k] = Landmark(0.5 + sg * 0.27, 0.6, 0);
    brow_mid[k] = Landmark(0.5 + sg * 0.18, 0.6, 0);
    alar[k] = Landmark(0.5 + sg * 0.06, 0.355, 0);
    infraorbital[k] = Landmark(0.5 + sg * eye_mid, 0.43, 0);
  }
  const Eigen::Vector3d mouth = Landmark(0.5, DomainCuts::kMouthV, 0);
  const Eigen::Vector3d glabella = Landmark(0.5, 0.6, 0);
  // Lips push along one direction: offsets along varying normals would fold
  // the concave sulcus above the chin.
  const Eigen::Vector3d forward(0, 0, 1);

  // Which side of the mouth line: the jaw weight (1 moves with the jaw).
  // Inside the mouth cut the two lips jump (J = 1 at the centre), outside
  // it the transition widens toward the cheeks so corners stretch smoothly.
  jaw_weight_.resize(nv);
  std::vector<double> lower(nv);  // lower-lip side indicator near the mouth
  const double y_hinge = rp.jaw_hinge.y();
  for (int i = 0; i < nv; ++i) {
    const SurfaceSample& q = samples[i];
    const double x = neutral_(i, 0);
    const double hw = sh.half_width(sh.y_sto);
    const double qx =
        Clamp((std::abs(x) - 0.9 * mw) / std::max(1.0, hw - 0.9 * mw), 0, 1);
    const double y_line = sh.y_sto + (y_hinge - 8 - sh.y_sto) * qx * qx;
    const double s = yc[i] - y_line;
    const double band =
        rp.jaw_band * (5 + 10 * Clamp(std::abs(x) / mw, 0, 2.5));
    const double tt = std::tanh(s / band);
    double xn;
    const double jump = CutProfile(q.u, 0, &xn);
    int sg = s > 0 ? 1 : -1;
    if (std::abs(q.v - DomainCuts::kMouthV) < 1e-12 && q.side != 0) sg = q.side;
    double w;
    if (sg > 0) {
      w = 0.5 * (1 - jump) * (1 - tt);
    } else {
      w = 0.5 * (1 - tt) + 0.5 * jump * (1 + tt);
    }
    jaw_weight_(i) = Clamp(w, 0, 1);
    lower[i] = sg < 0 ? 1 : 0;
  }

  auto add = [&](int unit, int curve, const Positions& d) {
    fields_.push_back({unit, curve, d});
    fields_.back().unit = unit;
  };
  auto field = [&](auto fn) {
    Positions d(nv, 3);
    for (int i = 0; i < nv; ++i) d.row(i) = fn(i).transpose();
    return d;
  };
  auto dist2 = [&](int i, const Eigen::Vector3d& c) {
    return (P(i) - c).squaredNorm();
  };
  auto G = [&](int i, const Eigen::Vector3d& c, double sigma_mm, int unit) {
    return Gauss(dist2(i, c), sigma_mm * scale * rp.extent[unit]);
  };
  // Lip mask: near the mouth line, within the mouth width.
  // Under the nose the surface faces down: lip motion must fade out there.
  auto nose_guard = [&](int i) {
    const double x = neutral_(i, 0);
    return 1 - Smoothstep(sh.y_sn - 22, sh.y_sn, yc[i]) *
                   Gauss(x * x, 0.5 * t[kNoseWidth]);
  };
  auto lip_mask = [&](int i, int unit) {
    const double x = neutral_(i, 0);
    const double e = rp.extent[unit];
    return nose_guard(i) * Gauss(std::pow(yc[i] - sh.y_sto, 2), 8 * e) *
           std::exp(-std::pow(x * x / (mw * mw * e * e * 1.2), 2)) *
           Clamp(hn(i, 2) * 2, 0, 1);
  };
  // Gap vectors of a cut at a vertex's u: from its own edge to the other.
  auto gap = [&](int i, double v_cut, double kappa) -> Eigen::Vector3d {
    const SurfaceSample& q = samples[i];
    const double dv = q.v - v_cut;
    const int sg = std::abs(dv) < 1e-12 ? q.side : (dv > 0 ? 1 : -1);
    if (sg == 0) return Eigen::Vector3d::Zero();
    const Eigen::Vector3d own = SurfacePoint(sh, {q.u, v_cut, sg});
    const Eigen::Vector3d other = SurfacePoint(sh, {q.u, v_cut, -sg});
    return (other - own) * std::exp(-dv * dv / (kappa * kappa));
  };
  auto eye_side = [&](int i) { return neutral_(i, 0) > 0 ? 0 : 1; };
  auto upper_of_cut = [&](int i, double v_cut) {
    const SurfaceSample& q = samples[i];
    const double dv = q.v - v_cut;
    return std::abs(dv) < 1e-12 ? q.side > 0 : dv > 0;
  };

  // Mouth corners: smile, frown, stretch (per side).
  for (int k = 0; k < 2; ++k) {
    const double sg = k == 0 ? 1 : -1;
    const int smile = k == 0 ? kSmileL : kSmileR;
    const int frown = k == 0 ? kFrownL : kFrownR;
    const int stretch = k == 0 ? kStretchL : kStretchR;
    add(smile, kPower, field([&](int i) -> Eigen::Vector3d {
          return rp.gain[smile] * G(i, corner[k], 24, smile) *
                 Frame(i, 9 * sg, 9, -3);
        }));
    // Secondary: the cheek bulges, more for fuller cheeks, late in the smile.
    add(smile, kLate, field([&](int i) -> Eigen::Vector3d {
          return G(i, cheek[k], 24, smile) *
                 Frame(i, 0, 1.2 * rp.cheek_bulge_mm * 0.5, rp.cheek_bulge_mm);
        }));
    add(frown, kPower, field([&](int i) -> Eigen::Vector3d {
          return rp.gain[frown] * G(i, corner[k], 18, frown) *
                 Frame(i, 2 * sg, -7, -1);
        }));
    add(stretch, kPower, field([&](int i) -> Eigen::Vector3d {
          return rp.gain[stretch] * G(i, corner[k], 22, stretch) *
                 Frame(i, 9 * sg, -5, -1.5);
        }));
    // Corrective jawOpen + smile: with the mouth open the corners go further
    // back and out and the upper lip lifts.
    fields_.push_back({smile, kProduct, field([&](int i) -> Eigen::Vector3d {
                         return rp.corrective[0] * G(i, corner[k], 18, smile) *
                                Frame(i, 4 * sg, 2, -3);
                       })});
  }
  // Pucker: lips pushed forward and gathered; they roll out (lip fullness).
  add(kJawOpen, kPower, field([&](int i) -> Eigen::Vector3d {
        const double low = jaw_weight_(i);
        return rp.jaw_drag_mm * low *
               G(i, mouth + Eigen::Vector3d(0, -25, 0), 24, kJawOpen) *
               Frame(i, 0, -1, -0.3);
      }));
  add(kPucker, kPower, field([&](int i) -> Eigen::Vector3d {
        const double x = neutral_(i, 0);
        const double m = lip_mask(i, kPucker) + 0.5 * G(i, mouth, 28, kPucker);
        return rp.gain[kPucker] * m *
               MouthFrame(i, -7 * Clamp(x / mw, -1.3, 1.3), 0, 7);
      }));
  add(kPucker, kLate, field([&](int i) -> Eigen::Vector3d {
        const double up = upper_of_cut(i, DomainCuts::kMouthV) ? 1 : -1;
        const double roll = rp.lip_roll_mm *
                            Gauss(std::pow(yc[i] - sh.y_sto, 2), 7) *
                            std::exp(-std::pow(neutral_(i, 0) / mw, 4));
        return roll * Frame(i, 0, up, 0.4);
      }));
  // Corrective pucker + jawOpen: an O, lips further forward and in.
  fields_.push_back({kPucker, kProduct, field([&](int i) -> Eigen::Vector3d {
                       const double x = neutral_(i, 0);
                       return rp.corrective[1] * lip_mask(i, kPucker) *
                              MouthFrame(i, -3.5 * Clamp(x / mw, -1.3, 1.3), 0,
                                         3.5);
                     })});
  add(kFunnel, kPower, field([&](int i) -> Eigen::Vector3d {
        const double x = neutral_(i, 0);
        const double up = upper_of_cut(i, DomainCuts::kMouthV) ? 1 : -1;
        const double in = Clamp(x / mw, -1.3, 1.3);
        // The lips flare up and down between the corners only (beyond them
        // the two lips are one surface); around them the tissue goes
        // forward and in, continuous across the mouth line.
        const double open = 1 - Smoothstep(0.6 * mw, 0.95 * mw, std::abs(x));
        return rp.gain[kFunnel] *
               (lip_mask(i, kFunnel) *
                    MouthFrame(i, -3.5 * in, 3 * up * open, 5) +
                0.5 * G(i, mouth, 22, kFunnel) * MouthFrame(i, -2 * in, 0, 4));
      }));
  // Press: lips meet (never cross: the travel is a fraction of the gap).
  // Each a unit's motion for its own response: the core set's whole units
  // and the ARKit set's halves share them.
  auto press_motion = [&](int i, int unit) -> Eigen::Vector3d {
    const double f = 0.42 * std::min(rp.gain[unit], 1.12);
    return f * gap(i, DomainCuts::kMouthV, 0.04) +
           rp.gain[unit] *
               (lip_mask(i, unit) * -3.0 * forward +
                0.4 * G(i, mouth + Eigen::Vector3d(0, -18, 0), 20, unit) *
                    Frame(i, 0, 2.5, 0));
  };
  auto upper_up_motion = [&](int i, int unit) -> Eigen::Vector3d {
    const double m = upper_of_cut(i, DomainCuts::kMouthV) ? 1.0 : 0.15;
    return rp.gain[unit] * m * nose_guard(i) * G(i, mouth, 28, unit) *
           MouthFrame(i, 0, 7.5, 1.5);
  };
  auto lower_down_motion = [&](int i, int unit) -> Eigen::Vector3d {
    const double m = upper_of_cut(i, DomainCuts::kMouthV) ? 0.15 : 1.0;
    return rp.gain[unit] * m * G(i, mouth, 28, unit) *
           MouthFrame(i, 0, -7, 1.5);
  };
  add(kPress, kPower,
      field([&](int i) -> Eigen::Vector3d { return press_motion(i, kPress); }));
  add(kUpperUp, kPower, field([&](int i) -> Eigen::Vector3d {
        return upper_up_motion(i, kUpperUp);
      }));
  add(kLowerDown, kPower, field([&](int i) -> Eigen::Vector3d {
        return lower_down_motion(i, kLowerDown);
      }));
  add(kCheekPuff, kPower, field([&](int i) -> Eigen::Vector3d {
        return rp.gain[kCheekPuff] *
               ((G(i, cheek[0], 32, kCheekPuff) +
                 G(i, cheek[1], 32, kCheekPuff)) *
                    Frame(i, 0, 0, 11) +
                0.3 * lip_mask(i, kCheekPuff) * MouthFrame(i, 0, 0, 2));
      }));
  for (int k = 0; k < 2; ++k) {
    const double sg = k == 0 ? 1 : -1;
    const int squint = k == 0 ? kSquintL : kSquintR;
    const int sneer = k == 0 ? kSneerL : kSneerR;
    const int outer = k == 0 ? kBrowOuterUpL : kBrowOuterUpR;
    const int down = k == 0 ? kBrowDownL : kBrowDownR;
    const int blink = k == 0 ? kBlinkL : kBlinkR;
    const int wide = k == 0 ? kWideL : kWideR;
    const double lift = 0.22 * std::min(rp.gain[squint], 1.3);
    auto on_side = [&](int i) { return eye_side(i) == k ? 1.0 : 0.0; };
    add(squint, kPower, field([&](int i) -> Eigen::Vector3d {
          Eigen::Vector3d d =
              rp.gain[squint] * G(i, infraorbital[k], 24, squint) *
              Smoothstep(0, 0.06, DomainCuts::kEyeV - samples[i].v) *
              Frame(i, 0, 5, 3);
          if (!upper_of_cut(i, DomainCuts::kEyeV))
            d += lift * on_side(i) * gap(i, DomainCuts::kEyeV, 0.04);
          return d;
        }));
    add(sneer, kPower, field([&](int i) -> Eigen::Vector3d {
          return rp.gain[sneer] *
                 (G(i, alar[k], 15, sneer) * Frame(i, 0.8 * sg, 7.5, 1.5) +
                  0.4 * G(i, alar[k] + Eigen::Vector3d(0, -12, 0), 9, sneer) *
                      Frame(i, 0, 2, 0));
        }));
    add(outer, kPower, field([&](int i) -> Eigen::Vector3d {
          return rp.gain[outer] * G(i, brow_out[k], 20, outer) *
                 Frame(i, 0, 9, 0);
        }));
    add(down, kPower, field([&](int i) -> Eigen::Vector3d {
          return rp.gain[down] *
                 (G(i, brow_mid[k], 18, down) * Frame(i, -2.5 * sg, -6, -1) +
                  G(i, glabella, 8, down) * Frame(i, 0, 0, 1.2));
        }));
    // Blink: the upper lid travels to the lower one, bulging forward on the
    // way over the eyeball; the travel is a fraction of the identity's gap.
    add(blink, kPower, field([&](int i) -> Eigen::Vector3d {
          if (!upper_of_cut(i, DomainCuts::kEyeV))
            return Eigen::Vector3d::Zero().eval();
          return (0.96 * on_side(i) * gap(i, DomainCuts::kEyeV, 0.045)).eval();
        }));
    add(blink, kBump, field([&](int i) -> Eigen::Vector3d {
          if (!upper_of_cut(i, DomainCuts::kEyeV))
            return Eigen::Vector3d::Zero().eval();
          const double g = on_side(i) * gap(i, DomainCuts::kEyeV, 0.045).norm();
          return (rp.gain[blink] * 0.12 * g * nn.row(i).transpose()).eval();
        }));
    // Corrective blink + squint: the lids meet higher, as the lower lid rose.
    fields_.push_back(
        {blink, kProduct, field([&](int i) -> Eigen::Vector3d {
           if (!upper_of_cut(i, DomainCuts::kEyeV))
             return Eigen::Vector3d::Zero().eval();
           const double c = lift * std::max(1.0, rp.corrective[2]);
           return (-c * on_side(i) * gap(i, DomainCuts::kEyeV, 0.045)).eval();
         })});
    add(wide, kPower, field([&](int i) -> Eigen::Vector3d {
          const double f = upper_of_cut(i, DomainCuts::kEyeV) ? -0.3 : -0.08;
          return (f * std::min(rp.gain[wide], 1.3) * on_side(i) *
                      gap(i, DomainCuts::kEyeV, 0.05) +
                  rp.gain[wide] * G(i, brow_mid[k], 15, wide) *
                      Frame(i, 0, 1.5, 0))
              .eval();
        }));
  }
  // Brow raises: inner (both sides) and outer; forehead wrinkles with the
  // identity's spacing engage late.
  add(kBrowInnerUp, kPower, field([&](int i) -> Eigen::Vector3d {
        return rp.gain[kBrowInnerUp] *
               (G(i, brow_in[0], 18, kBrowInnerUp) +
                G(i, brow_in[1], 18, kBrowInnerUp)) *
               Frame(i, 0, 9, 0);
      }));
  const Eigen::Vector3d forehead =
      glabella + Eigen::Vector3d(0, 0.45 * t[kForeheadHeight], 0);
  auto wrinkles = [&](int i, const Eigen::Vector3d& centre, double sigma) {
    const double y = neutral_(i, 1) - sh.y_brow;
    const double band =
        Smoothstep(4, 14, y) * (1 - Smoothstep(0.7 * t[kForeheadHeight],
                                               0.95 * t[kForeheadHeight], y));
    return rp.wrinkle_depth_mm * band * Gauss(dist2(i, centre), sigma) *
           std::sin(2 * kPi * y / rp.wrinkle_spacing_mm) *
           nn.row(i).transpose();
  };
  add(kBrowInnerUp, kLate, field([&](int i) -> Eigen::Vector3d {
        return wrinkles(i, forehead, 28 * scale);
      }));
  for (int k = 0; k < 2; ++k) {
    const int outer = k == 0 ? kBrowOuterUpL : kBrowOuterUpR;
    const Eigen::Vector3d c =
        brow_out[k] + Eigen::Vector3d(0, 0.4 * t[kForeheadHeight], 0);
    add(outer, kLate, field([&](int i) -> Eigen::Vector3d {
          return wrinkles(i, c, 22 * scale);
        }));
  }
  if (set_ == UnitSet::kArkit) {
    // Each half of a unit the core set has whole: the same motion with the
    // half's own response, split by a smooth mask across the middle (5 mm).
    auto half = [&](int i, int k) {
      const double sg = k == 0 ? 1 : -1;
      return 1 / (1 + std::exp(-sg * neutral_(i, 0) / 5));
    };
    for (int k = 0; k < 2; ++k) {
      const int press = k == 0 ? kPressL : kPressR;
      const int up = k == 0 ? kUpperUpL : kUpperUpR;
      const int down = k == 0 ? kLowerDownL : kLowerDownR;
      add(press, kPower, field([&](int i) -> Eigen::Vector3d {
            return half(i, k) * press_motion(i, press);
          }));
      add(up, kPower, field([&](int i) -> Eigen::Vector3d {
            return half(i, k) * upper_up_motion(i, up);
          }));
      add(down, kPower, field([&](int i) -> Eigen::Vector3d {
            return half(i, k) * lower_down_motion(i, down);
          }));
    }
    // The lids follow the eyeball: looking up lifts the upper lid and a
    // little of the lower, looking down lowers both (the upper most, short
    // of a blink), looking in or out carries the lids' margins sideways.
    // The eyeballs themselves turn in ProductionHead::Pose (EyeGaze).
    for (int k = 0; k < 2; ++k) {
      const double sg = k == 0 ? 1 : -1;
      const int look_up = k == 0 ? kLookUpL : kLookUpR;
      const int look_down = k == 0 ? kLookDownL : kLookDownR;
      const int look_in = k == 0 ? kLookInL : kLookInR;
      const int look_out = k == 0 ? kLookOutL : kLookOutR;
      const int squint = k == 0 ? kEyeSquintL : kEyeSquintR;
      auto on_side = [&](int i) { return eye_side(i) == k ? 1.0 : 0.0; };
      auto lids = [&](int i, double upper, double lower) -> Eigen::Vector3d {
        const double f = upper_of_cut(i, DomainCuts::kEyeV) ? upper : lower;
        return f * on_side(i) * gap(i, DomainCuts::kEyeV, 0.05);
      };
      // Lids and the skin round the eye, fading over the orbit.
      auto orbit = [&](int i, int unit) {
        const double dv = samples[i].v - DomainCuts::kEyeV;
        return on_side(i) * std::exp(-dv * dv / (0.06 * 0.06)) *
               G(i, eye[k], 14, unit);
      };
      add(look_up, kPower, field([&](int i) -> Eigen::Vector3d {
            return (std::min(rp.gain[look_up], 1.3) * lids(i, -0.3, 0.08) +
                    rp.gain[look_up] * orbit(i, look_up) * Frame(i, 0, 1, 0))
                .eval();
          }));
      add(look_down, kPower, field([&](int i) -> Eigen::Vector3d {
            return (std::min(rp.gain[look_down], 1.2) * lids(i, 0.75, -0.12))
                .eval();
          }));
      add(look_in, kPower, field([&](int i) -> Eigen::Vector3d {
            return (rp.gain[look_in] * orbit(i, look_in) *
                    Eigen::Vector3d(-2.4 * sg, 0, 0))
                .eval();
          }));
      add(look_out, kPower, field([&](int i) -> Eigen::Vector3d {
            return (rp.gain[look_out] * orbit(i, look_out) *
                    Eigen::Vector3d(2.2 * sg, 0, 0))
                .eval();
          }));
      // The lower lid rises and the skin under it bunches up and in.
      add(squint, kPower, field([&](int i) -> Eigen::Vector3d {
            return (std::min(rp.gain[squint], 1.3) * lids(i, 0.06, 0.3) +
                    rp.gain[squint] * G(i, infraorbital[k], 14, squint) *
                        Smoothstep(0, 0.06, DomainCuts::kEyeV - samples[i].v) *
                        Frame(i, -1.5 * sg, 3, 0.5))
                .eval();
          }));
    }
    // The jaw's other motions carry what moves with it (the jaw weight).
    add(kJawForward, kPower, field([&](int i) -> Eigen::Vector3d {
          return rp.gain[kJawForward] * jaw_weight_(i) *
                 Eigen::Vector3d(0, -1, 10);
        }));
    add(kJawLeft, kPower, field([&](int i) -> Eigen::Vector3d {
          return rp.gain[kJawLeft] * jaw_weight_(i) *
                 Eigen::Vector3d(8.5, 0, 0);
        }));
    add(kJawRight, kPower, field([&](int i) -> Eigen::Vector3d {
          return rp.gain[kJawRight] * jaw_weight_(i) *
                 Eigen::Vector3d(-8.5, 0, 0);
        }));
    // mouthClose turns back the jaw's opening of the lower lip (Evaluate).
    close_weight_.resize(nv);
    for (int i = 0; i < nv; ++i) {
      const double x = neutral_(i, 0);
      const double below = Clamp(sh.y_sto - yc[i], 0, 1e9);
      // Smooth everywhere: the jaw's motion it scales is already the lower
      // side's only (so no nose guard: that would reach the lower lip of a
      // face whose mouth sits close under the nose).
      close_weight_(i) =
          Clamp(rp.gain[kMouthClose], 0, 1) * Gauss(x * x, 1.1 * mw) *
          Gauss(below * below, 24 * scale * std::sqrt(rp.extent[kMouthClose]));
    }
    // The mouth goes sideways; the corner it goes away from comes forward.
    for (int k = 0; k < 2; ++k) {
      const int unit = k == 0 ? kMouthLeft : kMouthRight;
      const double sg = k == 0 ? 1 : -1;
      add(unit, kPower, field([&](int i) -> Eigen::Vector3d {
            const double x = neutral_(i, 0);
            const double m = 0.35 * lip_mask(i, unit) + G(i, mouth, 28, unit);
            return rp.gain[unit] * m *
                   Eigen::Vector3d(13 * sg, 0, 4 * Clamp(-sg * x / mw, 0, 1.3));
          }));
    }
    for (int k = 0; k < 2; ++k) {
      const double sg = k == 0 ? 1 : -1;
      const int unit = k == 0 ? kDimpleL : kDimpleR;
      add(unit, kPower, field([&](int i) -> Eigen::Vector3d {
            return rp.gain[unit] * G(i, corner[k], 14, unit) *
                   Frame(i, 1.5 * sg, 5, -6);
          }));
    }
    // The lips roll in over the teeth (the vermilion back, a little away
    // from the other lip so they never cross); the shrugs push the chin and
    // the lower lip (the upper with it, so they never cross) or the upper
    // lip up.
    auto vermilion = [&](int i, int unit, bool upper) {
      const double x = neutral_(i, 0);
      const double dy = yc[i] - sh.y_sto;
      // The other lip barely moves between the corners; beyond them, where
      // the two are one surface, both sides move alike.
      const bool own = upper_of_cut(i, DomainCuts::kMouthV) == upper;
      const double open = 1 - Smoothstep(0.6 * mw, 0.95 * mw, std::abs(x));
      // Under the nose the upper lip's motion fades (nose_guard); the lower
      // lip is never there.
      return (0.55 + (own ? 0.45 : -0.45) * open) *
             (upper ? nose_guard(i) : 1.0) *
             Gauss(dy * dy, 8 * scale * std::sqrt(rp.extent[unit])) *
             std::exp(-std::pow(x * x / (mw * mw), 2));
    };
    add(kRollLower, kPower, field([&](int i) -> Eigen::Vector3d {
          return rp.gain[kRollLower] * vermilion(i, kRollLower, false) *
                 Eigen::Vector3d(0, -0.5, -9.5);
        }));
    add(kRollUpper, kPower, field([&](int i) -> Eigen::Vector3d {
          return rp.gain[kRollUpper] * vermilion(i, kRollUpper, true) *
                 Eigen::Vector3d(0, 0.5, -8.5);
        }));
    add(kShrugLower, kPower, field([&](int i) -> Eigen::Vector3d {
          return rp.gain[kShrugLower] *
                 G(i, mouth + Eigen::Vector3d(0, -24, 0), 20, kShrugLower) *
                 Eigen::Vector3d(0, 11, 2.5);
        }));
    add(kShrugUpper, kPower, field([&](int i) -> Eigen::Vector3d {
          return rp.gain[kShrugUpper] * vermilion(i, kShrugUpper, true) *
                 Eigen::Vector3d(0, 5, 1);
        }));
  }
  // Identity-specific direction: the in-surface part of each unit's motion
  // turns about the head-form normal by the unit's twist (not for the lids,
  // whose travel is fixed by the gap, nor the wrinkles; nor for the jaw's
  // and the mouth's sideways and forward motions, whose direction is the
  // joint's).
  for (Field& f : fields_) {
    if (f.unit == kBlinkL || f.unit == kBlinkR || f.unit == kWideL ||
        f.unit == kWideR || f.unit == kSquintL || f.unit == kSquintR ||
        f.unit == kPress || f.curve == kLate) {
      continue;
    }
    if (f.unit >= kLookUpL && f.unit <= kJawRight) continue;
    if (f.unit == kMouthLeft || f.unit == kMouthRight || f.unit == kPressL ||
        f.unit == kPressR) {
      continue;
    }
    const double th = rp.twist_deg[f.unit] * kPi / 180;
    const double c = std::cos(th), sn = std::sin(th);
    for (int i = 0; i < nv; ++i) {
      const Eigen::Vector3d n = hn.row(i).transpose();
      const Eigen::Vector3d d = f.displacement.row(i).transpose();
      f.displacement.row(i) =
          (d * c + n.cross(d) * sn + n * n.dot(d) * (1 - c)).transpose();
    }
  }
}

Positions FaceModel::Evaluate(const Activations& activations) const {
  const int n = kNumUnits;
  std::vector<double> a = ModelActivations(activations, set_), r(n, 0.0);
  LimitMouthLoad(a);
  for (int k = 0; k < n; ++k) {
    r[k] = a[k] == 0 ? 0 : std::pow(a[k], response_.gamma[k]);
  }
  Positions p = neutral_;
  for (const Field& f : fields_) {
    const double rk = r[f.unit];
    double c = 0;
    switch (f.curve) {
      case kPower:
        c = rk;
        break;
      case kLate:
        c = rk * rk;
        break;
      case kBump:
        c = 4 * rk * (1 - rk);
        break;
      case kProduct: {
        // Correctives pair with the jaw, except blink's, which pairs with
        // the squint on the same side.
        int other = kJawOpen;
        if (f.unit == kBlinkL) other = kSquintL;
        if (f.unit == kBlinkR) other = kSquintR;
        c = rk * r[other];
        break;
      }
    }
    if (c == 0) continue;
    if (f.unit == kJawOpen && close_weight_.size() == p.rows() &&
        r[kMouthClose] != 0) {
      // mouthClose takes back the chin's drag with the opening it takes back.
      const Eigen::ArrayXd keep = 1 - r[kMouthClose] * close_weight_.array();
      p += c * (f.displacement.array().colwise() * keep).matrix();
    } else {
      p += c * f.displacement;
    }
  }
  // jawOpen: rotation about the hinge (axis x), weighted by the jaw mask,
  // then the glide forward and down along the eminence, late in the opening.
  // mouthClose turns the lower lip back by its share (close_weight_) of the
  // full opening's angle and glide: over an open jaw the lips meet, alone
  // the lower lip goes up through the upper, as ARKit's shape does.
  const double angle = response_.jaw_angle_deg * kPi / 180 * r[kJawOpen];
  const double close = close_weight_.size() == p.rows() ? r[kMouthClose] : 0;
  if (angle != 0 || close != 0) {
    const Eigen::RowVector3d hinge = response_.jaw_hinge.transpose();
    const double glide = response_.jaw_glide_mm * std::pow(r[kJawOpen], 1.5);
    const double slope = response_.jaw_glide_deg * kPi / 180;
    const double glide_y = -glide * std::sin(slope);
    const double glide_z = glide * std::cos(slope);
    const double full = response_.jaw_angle_deg * kPi / 180;
    const double full_y = -response_.jaw_glide_mm * std::sin(slope);
    const double full_z = response_.jaw_glide_mm * std::cos(slope);
    for (int i = 0; i < p.rows(); ++i) {
      const double w = jaw_weight_(i);
      if (w <= 0) continue;
      const double back = close != 0 ? close * close_weight_(i) : 0;
      const double phi = w * (angle - back * full);
      const double c = std::cos(phi), s = std::sin(phi);
      const double dy = p(i, 1) - hinge(1), dz = p(i, 2) - hinge(2);
      p(i, 1) = hinge(1) + dy * c - dz * s + w * (glide_y - back * full_y);
      p(i, 2) = hinge(2) + dy * s + dz * c + w * (glide_z - back * full_z);
    }
  }
  return p;
}

}  // namespace nfdt::synth
