// The continuous synthetic face: F(u, v; identity, activations) -> position in
// millimetres. (u, v) in [0, 1]^2 spans the face mask (u: subject's right ear
// to left ear, v: chin to hairline); the mouth and the two eyes are cuts of the
// domain that the neutral geometry opens, so any sampling gives a mesh with
// separated lips and two eye openings. Frame: x to the subject's left, y up,
// z out of the face.
//
// What makes the world a fair test of deformation transfer (each measured in
// tests/synth/face_model_test.cc):
//  - jawOpen rotates the lower face about an identity-dependent hinge, so the
//    motion follows an arc (nonlinear in the activation), and glides it
//    forward and down by an identity-dependent amount growing as r^1.5 (the
//    condyle riding the articular eminence): a direction of motion the
//    template's own jawOpen does not have, so no blend of template shapes
//    reproduces another subject's jaw;
//  - responses are identity-specific: per action unit gain, response curve
//    a^gamma, mask extent and direction of motion come from the traits
//    through a fixed, seeded, smooth nonlinear map (ResponseFromTraits).
//    What a blend of the template's own shapes could imitate (a stronger or
//    weaker unit, its curve, the opening angle) varies modestly; what it
//    cannot (directions, the glide, wider masks, wrinkles) varies widely, so
//    datagen's projection removes most of a subject's identity effect and
//    delta transfer's error is mostly what a learned transfer can predict
//    from the neutral. Secondary effects follow
//    traits: the smile's cheek bulge grows with cheek fullness, brow-raise
//    wrinkles have a spacing set by forehead height, the pucker rolls the lips
//    out in proportion to lip fullness;
//  - combinations are not additive: correctives for jawOpen+smile,
//    pucker+jawOpen and blink+squint, and jawOpen rotates what the other
//    units displaced;
//  - a small per-subject idiosyncrasy (Identity::idiosyncrasy_seed) perturbs
//    the response without touching the neutral, so it cannot be predicted.
//
// Sizes: each action unit's largest motion and the area it moves are those
// of a production ARKit rig (the ICT FaceKit's shapes: largest motion 0.6-2.1
// of the kit's, median 0.95; tests/synth/ict_calibration_test.cc). Units on
// one mouth corner saturate together when antagonists pile up, so no
// activation in [0, 1] folds the lips.
#ifndef NFDT_CORE_SYNTH_FACE_MODEL_H_
#define NFDT_CORE_SYNTH_FACE_MODEL_H_

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace nfdt::synth {

// ---------------------------------------------------------------- identity

// Interpretable identity traits. Units are millimetres except forehead_slope
// (degrees). Adult ranges in TraitRanges().
enum Trait : int {
  kFaceWidth = 0,        // bizygomatic width, 120-160 mm
  kFaceHeight,           // nasion to chin, 105-135 mm
  kFaceDepth,            // ear to front of the face, 85-115 mm
  kProtrusion,           // forward push of the midface, 0-12 mm
  kJawWidth,             // bigonial width, 90-130 mm
  kChinLength,           // lower lip to chin, 14-28 mm
  kCheekboneHeight,      // cheekbone below the eye line, 10-26 mm
  kCheekboneProminence,  // 2-10 mm
  kCheekFullness,        // 0-10 mm
  kNoseLength,           // nasion to nose base, 40-60 mm
  kNoseWidth,            // alar width, 30-42 mm
  kNoseProjection,       // tip in front of the face, 14-30 mm
  kBrowRidge,            // 1-10 mm
  kLipFullness,          // vermilion bulge, 3-12 mm
  kMouthWidth,           // corner to corner, 44-60 mm
  kEyeSpacing,           // between eye centres, 56-70 mm
  kForeheadSlope,        // backward slope, 4-25 degrees
  kForeheadHeight,       // brow to hairline, 48-76 mm
  kNumTraits
};

struct TraitRange {
  const char* name;
  double min;
  double max;
};
// Realistic adult range of each trait, indexed by Trait.
const std::array<TraitRange, kNumTraits>& TraitRanges();

struct Identity {
  std::array<double, kNumTraits> traits{};  // see Trait for units
  // Smooth random field added to the neutral along the head's radial
  // direction (a few mm): individual shape the traits do not describe.
  uint64_t field_seed = 0;
  double field_amplitude_mm = 1.5;  // RMS of the field
  // Per-subject idiosyncrasy of the response; scale 0 disables it.
  uint64_t idiosyncrasy_seed = 0;
  double idiosyncrasy_scale = 1.0;
  // How far the neutral parts the lips, as a multiple of the world's (about
  // 2 mm at the middle of the mouth): 1 in the database, 0.1 for heads
  // delivered with the lips together (about 0.2 mm apart). Changes the
  // neutral near the mouth only; the response's parameters are the same
  // (mouthPress, whose travel is a fraction of the gap, travels less).
  double lip_gap_scale = 1.0;
};

// An adult drawn from the population (traits correlated through overall size
// and kept inside TraitRanges()).
Identity SampleIdentity(uint64_t seed);
// The template character: every trait at the middle of its range.
Identity TemplateIdentity(uint64_t seed);
// A stylised creature, well outside the adult ranges (wide flat face, long
// snout, narrow eyes far apart, heavy brow, huge mouth).
Identity CreatureIdentity(uint64_t seed);

// -------------------------------------------------------------- expressions

// The named action units a world's rig has.
//  - kCore: 26 units (the default world's rig and the default model's).
//  - kArkit: ARKit's 52 names but tongueOut (the face has no tongue part):
//    the core 26 with mouthPress, mouthUpperUp and mouthLowerDown split into
//    _L and _R, then the eye looks (which turn the eyeballs of whole heads,
//    EyeGaze, and carry the lids), eyeSquint, jawForward / Left / Right,
//    mouthClose (what closes the lips over an open jaw: alone it lifts the
//    lower lip through the upper, as ARKit's and the ICT kit's shape does),
//    mouthLeft / Right, mouthDimple, mouthRoll and mouthShrug; 51 in all.
//    The core units respond exactly as in a core world.
enum class UnitSet { kCore, kArkit };
// INVALID_ARGUMENT naming --units for anything but "core" or "arkit".
absl::StatusOr<UnitSet> ParseUnitSet(const std::string& name);
const char* UnitSetName(UnitSet set);

// ARKit-style action unit names, in the order of an activation vector.
const std::vector<std::string>& ActionUnitNames(UnitSet set = UnitSet::kCore);
int NumActionUnits(UnitSet set = UnitSet::kCore);
// Index of a named unit in `set`, or -1.
int FindActionUnit(const std::string& name, UnitSet set = UnitSet::kCore);

// #AU activations in [0, 1], ordered as ActionUnitNames(set).
using Activations = Eigen::VectorXd;

// Each eyeball's turn for one activation vector, degrees; [0] the left eye
// (x > 0), [1] the right. up: the front of the eye toward +y; left: toward
// +x. Zero for the core set (it has no eye looks).
struct EyeGaze {
  static constexpr double kUpDeg = 25;    // eyeLookUp at 1
  static constexpr double kDownDeg = 30;  // eyeLookDown at 1
  static constexpr double kSideDeg = 32;  // eyeLookIn / eyeLookOut at 1
  double up_deg[2] = {0, 0};
  double left_deg[2] = {0, 0};
};
EyeGaze GazeOf(const Activations& activations, UnitSet set);

// Per-identity response of the face to the action units.
// The per-unit vectors have one entry per unit of the face model: the core
// set's 26 first, then the ARKit set's others, in face_model.cc's order.
struct ResponseParams {
  std::vector<double> gain;       // multiplicative gain, about 0.8-1.2
  std::vector<double> gamma;      // response exponent: r(a) = a^gamma
  std::vector<double> extent;     // mask size factor, about 0.5-2.0
  std::vector<double> twist_deg;  // turn of the in-surface motion, +-63
  double jaw_angle_deg = 20;      // jawOpen rotation at a = 1 (about 20-27)
  Eigen::Vector3d jaw_hinge = Eigen::Vector3d::Zero();  // mm, axis along x
  double cheek_bulge_mm = 2;       // smile cheek bulge (grows with fullness)
  double wrinkle_spacing_mm = 14;  // brow-raise wrinkles (forehead height)
  double wrinkle_depth_mm = 0.6;
  double lip_roll_mm = 2;  // pucker lip roll (grows with lip fullness)
  double jaw_band = 1;     // width factor of the jaw mask's transition
  double jaw_drag_mm = 4;  // chin soft tissue sliding on jawOpen
  // Condylar glide: on wide opening the jaw also slides forward and down
  // along the articular eminence, growing as r^1.5; millimetres at a = 1.
  double jaw_glide_mm = 7;
  double jaw_glide_deg = 35;  // eminence slope: glide direction below forward
  std::array<double, 3> corrective{1, 1, 1};  // jaw+smile, pucker+jaw,
                                              // blink+squint
};

// The fixed nonlinear map from traits to response (a small tanh network with
// weights from a constant seed, the same for every world, plus the documented
// monotone secondary effects). Smooth in the traits; no idiosyncrasy.
ResponseParams ResponseFromTraits(const std::array<double, kNumTraits>& traits);
// Applies the identity's idiosyncrasy (seeded, scaled by idiosyncrasy_scale).
ResponseParams ResponseOf(const Identity& identity);

// ------------------------------------------------------------ the surface

// A point of the parameter domain. `side` is +1 on the upper edge of a cut
// (mouth or eye), -1 on the lower edge, 0 elsewhere (points strictly inside a
// cut's interior need a side; elsewhere it is ignored).
struct SurfaceSample {
  double u = 0;
  double v = 0;
  int side = 0;
};

// Cuts of the domain (constants of the parameterisation, shared by every
// tessellation): rows of v and ranges of u.
struct DomainCuts {
  static constexpr double kMouthV = 0.24;
  static constexpr double kMouthHalfU = 0.16;  // about 0.5
  static constexpr double kEyeV = 0.5;
  static constexpr double kEyeInnerU = 0.093;  // offsets from 0.5
  static constexpr double kEyeOuterU = 0.28;
};
// True when (u, v) lies strictly inside a cut segment (so needs a side).
bool OnCut(double u, double v);

// The face of one identity sampled at fixed points: precomputes the neutral,
// the local surface frames and the per-unit displacement fields, so that each
// expression costs a few passes over the vertices. Thread-safe to Evaluate.
class FaceModel {
 public:
  // `set`: the units Evaluate's activations name.
  FaceModel(const Identity& identity, const std::vector<SurfaceSample>& samples,
            UnitSet set = UnitSet::kCore);
  FaceModel(const Identity& identity, const ResponseParams& response,
            const std::vector<SurfaceSample>& samples,
            UnitSet set = UnitSet::kCore);

  // #V by 3 neutral positions, millimetres.
  const Positions& neutral() const { return neutral_; }
  const ResponseParams& response() const { return response_; }
  int num_vertices() const { return static_cast<int>(neutral_.rows()); }

  UnitSet unit_set() const { return set_; }
  // #V by 3 positions for `activations` (#AU of unit_set(), each clamped to
  // [0, 1]; missing trailing entries count as 0).
  Positions Evaluate(const Activations& activations) const;

 private:
  struct Field {
    int unit;                // action unit driving it (or corrective index)
    int curve;               // response curve kind (see face_model.cc)
    Positions displacement;  // #V by 3 mm at full response
  };
  void Build(const std::vector<SurfaceSample>& samples);

  Identity identity_;
  ResponseParams response_;
  UnitSet set_;
  Positions neutral_;
  std::vector<Field> fields_;
  Eigen::VectorXd jaw_weight_;  // #V in [0, 1]
  // #V in [0, 1]: how much of the jaw's motion mouthClose takes back (the
  // lower lip; empty for the core set).
  Eigen::VectorXd close_weight_;
};

}  // namespace nfdt::synth

#endif  // NFDT_CORE_SYNTH_FACE_MODEL_H_
