// The properties that make the synthetic face a fair test of transfer, each
// measured on the model (see core/synth/face_model.h).
#include "core/synth/face_model.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/synth/random.h"
#include "core/synth/tessellation.h"
#include "gtest/gtest.h"

namespace nfdt::synth {
namespace {

Activations Unit(const std::string& name, double a = 1) {
  Activations v = Activations::Zero(NumActionUnits());
  v(FindActionUnit(name)) = a;
  return v;
}

Identity NoIdiosyncrasy(Identity id) {
  id.idiosyncrasy_scale = 0;
  return id;
}

double MeanNorm(const Positions& d) { return d.rowwise().norm().mean(); }

TEST(IdentityTest, TraitsInAdultRangesCreatureOutside) {
  ASSERT_GE(static_cast<int>(kNumTraits), 12);
  const auto& ranges = TraitRanges();
  EXPECT_EQ(ranges[kFaceWidth].min, 120);
  EXPECT_EQ(ranges[kFaceWidth].max, 160);
  std::vector<double> lo(kNumTraits, 1e9), hi(kNumTraits, -1e9);
  for (uint64_t s = 0; s < 300; ++s) {
    const Identity id = SampleIdentity(s);
    for (int k = 0; k < kNumTraits; ++k) {
      EXPECT_GE(id.traits[k], ranges[k].min) << ranges[k].name;
      EXPECT_LE(id.traits[k], ranges[k].max) << ranges[k].name;
      lo[k] = std::min(lo[k], id.traits[k]);
      hi[k] = std::max(hi[k], id.traits[k]);
    }
  }
  for (int k = 0; k < kNumTraits; ++k) {
    // The population covers most of each range.
    EXPECT_GT(hi[k] - lo[k], 0.6 * (ranges[k].max - ranges[k].min))
        << ranges[k].name;
  }
  const Identity creature = CreatureIdentity(1);
  int outside = 0;
  for (int k = 0; k < kNumTraits; ++k) {
    const double span = ranges[k].max - ranges[k].min;
    if (creature.traits[k] > ranges[k].max + 0.2 * span ||
        creature.traits[k] < ranges[k].min - 0.2 * span) {
      ++outside;
    }
  }
  EXPECT_GE(outside, 10);
}

TEST(FaceModelTest, FaceWidthTraitIsTheMeasuredWidth) {
  const Tessellation t = RegularTessellation(Resolution::kMid);
  for (double width : {125.0, 155.0}) {
    Identity id = TemplateIdentity(1);
    id.traits[kFaceWidth] = width;
    id.field_amplitude_mm = 0;
    const FaceModel m(id, t.samples);
    // Widest point at cheekbone height, in front of the ears (|z| > 20 mm).
    double widest = 0;
    for (int i = 0; i < m.num_vertices(); ++i) {
      if (m.neutral()(i, 2) > 20)
        widest = std::max(widest, std::abs(m.neutral()(i, 0)));
    }
    EXPECT_NEAR(2 * widest, width, 0.2 * width);
  }
}

TEST(FaceModelTest, JawOpenFollowsAnArcAboutAnIdentityHinge) {
  const std::vector<SurfaceSample> chin = {{0.5, 0.02, 0}};
  const Identity a = NoIdiosyncrasy(SampleIdentity(3));
  const Identity b = NoIdiosyncrasy(SampleIdentity(4));
  const FaceModel m(a, chin);
  std::vector<Eigen::RowVector3d> path;
  for (double s : {0.0, 0.25, 0.5, 0.75, 1.0}) {
    path.push_back(m.Evaluate(Unit("jawOpen", s)).row(0));
  }
  const Eigen::RowVector3d chord = path[4] - path[0];
  const Eigen::RowVector3d mid = path[2] - path[0];
  const double off_chord =
      (mid - mid.dot(chord.normalized()) * chord.normalized()).norm();
  std::printf("chin travel %.1f mm, arc deviation from the chord %.2f mm\n",
              chord.norm(), off_chord);
  EXPECT_GT(chord.norm(), 15);
  EXPECT_GT(off_chord, 0.5);
  const double hinge_shift =
      (ResponseOf(a).jaw_hinge - ResponseOf(b).jaw_hinge).norm();
  EXPECT_GT(hinge_shift, 1.0);
}

// The glide is what makes one subject's jaw more than a scaled copy of
// another's: its amount and slope vary with identity, and it turns the
// direction in which the chin travels, which no weight on the template's
// jawOpen can do.
TEST(FaceModelTest, JawGlideTurnsTheChinPathPerIdentity) {
  const std::vector<SurfaceSample> chin = {{0.5, 0.02, 0}};
  const FaceModel tmpl(TemplateIdentity(1), chin);
  const Eigen::RowVector3d dt =
      (tmpl.Evaluate(Unit("jawOpen")) - tmpl.neutral()).row(0);
  double glide_lo = 1e9, glide_hi = 0, slope_lo = 1e9, slope_hi = 0;
  double max_turn = 0;
  for (uint64_t s = 0; s < 40; ++s) {
    const Identity id = NoIdiosyncrasy(SampleIdentity(100 + s));
    const ResponseParams r = ResponseOf(id);
    glide_lo = std::min(glide_lo, r.jaw_glide_mm);
    glide_hi = std::max(glide_hi, r.jaw_glide_mm);
    slope_lo = std::min(slope_lo, r.jaw_glide_deg);
    slope_hi = std::max(slope_hi, r.jaw_glide_deg);
    const FaceModel m(id, chin);
    const Eigen::RowVector3d d =
        (m.Evaluate(Unit("jawOpen")) - m.neutral()).row(0);
    const double c = d.dot(dt) / (d.norm() * dt.norm());
    max_turn = std::max(max_turn, std::acos(std::min(1.0, c)) * 180 / M_PI);
    // Half-way open, the glide has done 0.5^1.5 of its travel.
    const FaceModel no_glide(
        id,
        [&] {
          ResponseParams q = r;
          q.jaw_glide_mm = 0;
          return q;
        }(),
        chin);
    const double full =
        (m.Evaluate(Unit("jawOpen")) - no_glide.Evaluate(Unit("jawOpen")))
            .row(0)
            .norm();
    const double half = (m.Evaluate(Unit("jawOpen", 0.5)) -
                         no_glide.Evaluate(Unit("jawOpen", 0.5)))
                            .row(0)
                            .norm();
    EXPECT_NEAR(full, r.jaw_glide_mm, 0.05 * r.jaw_glide_mm);
    EXPECT_NEAR(half / full, std::pow(0.5, 1.5 * r.gamma[0]), 0.05);
  }
  std::printf(
      "jaw glide %.1f-%.1f mm at slope %.0f-%.0f deg; chin path turned up to "
      "%.1f deg from the template's\n",
      glide_lo, glide_hi, slope_lo, slope_hi, max_turn);
  EXPECT_GT(glide_hi / glide_lo, 2.5);
  EXPECT_GT(slope_hi - slope_lo, 15);
  EXPECT_GT(max_turn, 8);
}

TEST(FaceModelTest, ResponseCurveIsAPowerWithIdentityExponent) {
  // noseSneer has a single power field: |D(a)| = a^gamma |D(1)|.
  const std::vector<SurfaceSample> samples =
      RegularTessellation(Resolution::kLo).samples;
  std::vector<double> gammas;
  for (uint64_t s : {5u, 6u, 7u, 8u}) {
    const Identity id = SampleIdentity(s);
    const FaceModel m(id, samples);
    const double d1 =
        MeanNorm(m.Evaluate(Unit("noseSneer_L", 1)) - m.neutral());
    const double dh =
        MeanNorm(m.Evaluate(Unit("noseSneer_L", 0.5)) - m.neutral());
    const double gamma = m.response().gamma[FindActionUnit("noseSneer_L")];
    EXPECT_NEAR(dh / d1, std::pow(0.5, gamma), 1e-9);
    gammas.push_back(gamma);
  }
  const auto [lo, hi] = std::minmax_element(gammas.begin(), gammas.end());
  EXPECT_GT(*hi - *lo, 0.05);
}

TEST(FaceModelTest, ResponseMapIsSmoothAndIdentitySpecific) {
  const Identity a = SampleIdentity(10);
  Identity b = a;
  b.traits[kNoseLength] += 1e-4;
  const ResponseParams ra = ResponseFromTraits(a.traits),
                       rb = ResponseFromTraits(b.traits);
  const ResponseParams rc = ResponseFromTraits(SampleIdentity(11).traits);
  double small = 0, large = 0;
  for (int k = 0; k < NumActionUnits(); ++k) {
    small = std::max(small, std::abs(std::log(ra.gain[k] / rb.gain[k])));
    large = std::max(large, std::abs(std::log(ra.gain[k] / rc.gain[k])));
  }
  EXPECT_LT(small, 1e-3);
  EXPECT_GT(large, 0.1);
}

TEST(FaceModelTest, SmileCheekBulgeGrowsWithCheekFullness) {
  const std::vector<SurfaceSample> samples =
      RegularTessellation(Resolution::kLo).samples;
  Identity thin = NoIdiosyncrasy(TemplateIdentity(1)), full = thin;
  thin.traits[kCheekFullness] = 1;
  full.traits[kCheekFullness] = 9;
  const ResponseParams rt = ResponseFromTraits(thin.traits);
  const ResponseParams rf = ResponseFromTraits(full.traits);
  EXPECT_GT(rf.cheek_bulge_mm, rt.cheek_bulge_mm + 2);
  // Same face, same response except the bulge: the smile moves the cheek more.
  ResponseParams bulged = rt;
  bulged.cheek_bulge_mm = rf.cheek_bulge_mm;
  const FaceModel mt(thin, rt, samples), mf(thin, bulged, samples);
  const double dt = MeanNorm(mt.Evaluate(Unit("mouthSmile_L")) - mt.neutral());
  const double df = MeanNorm(mf.Evaluate(Unit("mouthSmile_L")) - mf.neutral());
  std::printf("smile mean displacement: thin cheeks %.3f mm, full %.3f mm\n",
              dt, df);
  EXPECT_GT(df, dt * 1.05);
}

// Dominant spacing of the brow-raise wrinkles along the forehead midline:
// the brow raise with wrinkles minus the same without, peak to peak.
double WrinkleSpacing(const Identity& id) {
  std::vector<SurfaceSample> column;
  for (int i = 0; i < 600; ++i)
    column.push_back({0.5, 0.6 + 0.38 * i / 599.0, 0});
  const ResponseParams r = ResponseFromTraits(id.traits);
  ResponseParams flat = r;
  flat.wrinkle_depth_mm = 0;
  const FaceModel m(id, r, column), smooth(id, flat, column);
  const Positions d =
      m.Evaluate(Unit("browInnerUp")) - smooth.Evaluate(Unit("browInnerUp"));
  std::vector<double> h(column.size());
  for (size_t i = 0; i < column.size(); ++i)
    h[i] = d.row(i).norm() * (d(i, 2) > 0 ? 1 : -1);
  std::vector<double> peaks;
  for (size_t i = 1; i + 1 < column.size(); ++i) {
    if (h[i] > h[i - 1] && h[i] >= h[i + 1] && h[i] > 0.02)
      peaks.push_back(m.neutral()(i, 1));
  }
  if (peaks.size() < 2) return 0;
  return (peaks.back() - peaks.front()) / (peaks.size() - 1);
}

TEST(FaceModelTest, ForeheadWrinkleSpacingFollowsForeheadHeight) {
  Identity low = NoIdiosyncrasy(TemplateIdentity(1)), high = low;
  low.field_amplitude_mm = high.field_amplitude_mm = 0;
  low.traits[kForeheadHeight] = 50;
  high.traits[kForeheadHeight] = 74;
  const double sl = WrinkleSpacing(low), sh = WrinkleSpacing(high);
  std::printf("wrinkle spacing: forehead 50 mm -> %.1f mm, 74 mm -> %.1f mm\n",
              sl, sh);
  ASSERT_GT(sl, 0);
  EXPECT_NEAR(sh / sl, 74.0 / 50.0, 0.3);
}

TEST(FaceModelTest, PuckerLipRollGrowsWithLipFullness) {
  const std::vector<SurfaceSample> lip = {{0.5, DomainCuts::kMouthV, +1},
                                          {0.5, DomainCuts::kMouthV, -1}};
  Identity thin = NoIdiosyncrasy(TemplateIdentity(1)), full = thin;
  thin.traits[kLipFullness] = 4;
  full.traits[kLipFullness] = 11;
  const ResponseParams rt = ResponseFromTraits(thin.traits);
  const ResponseParams rf = ResponseFromTraits(full.traits);
  EXPECT_GT(rf.lip_roll_mm, rt.lip_roll_mm * 2);
  ResponseParams rolled = rt;
  rolled.lip_roll_mm = rf.lip_roll_mm;
  const FaceModel mt(thin, rt, lip), mf(thin, rolled, lip);
  // The lips part vertically as they roll out.
  auto parting = [](const FaceModel& m) {
    const Positions p = m.Evaluate(Unit("mouthPucker"));
    return (p(0, 1) - p(1, 1)) - (m.neutral()(0, 1) - m.neutral()(1, 1));
  };
  std::printf("pucker lip parting: thin %.2f mm, full %.2f mm\n", parting(mt),
              parting(mf));
  EXPECT_GT(parting(mf), parting(mt) + 1);
}

TEST(FaceModelTest, CombinationsAreNotAdditive) {
  const std::vector<SurfaceSample> samples =
      RegularTessellation(Resolution::kLo).samples;
  const FaceModel m(SampleIdentity(21), samples);
  const Positions& n = m.neutral();
  for (const auto& [a, b] : std::vector<std::pair<std::string, std::string>>{
           {"jawOpen", "mouthSmile_L"},
           {"mouthPucker", "jawOpen"},
           {"eyeBlink_L", "cheekSquint_L"}}) {
    const Positions both = m.Evaluate(Unit(a) + Unit(b));
    const Positions sum = m.Evaluate(Unit(a)) + m.Evaluate(Unit(b)) - n;
    const double gap = (both - sum).rowwise().norm().maxCoeff();
    std::printf("%s + %s: largest departure from the sum %.2f mm\n", a.c_str(),
                b.c_str(), gap);
    EXPECT_GT(gap, 1.0) << a << " + " << b;
  }
  // Lids meet but do not cross under blink + squint.
  const std::vector<SurfaceSample> lids = {
      {0.5 + 0.5 * (DomainCuts::kEyeInnerU + DomainCuts::kEyeOuterU),
       DomainCuts::kEyeV, +1},
      {0.5 + 0.5 * (DomainCuts::kEyeInnerU + DomainCuts::kEyeOuterU),
       DomainCuts::kEyeV, -1}};
  const FaceModel e(SampleIdentity(21), lids);
  const Positions closed =
      e.Evaluate(Unit("eyeBlink_L") + Unit("cheekSquint_L"));
  EXPECT_GT(closed(0, 1), closed(1, 1) - 0.05);
  EXPECT_LT((closed.row(0) - closed.row(1)).norm(),
            0.15 * (e.neutral().row(0) - e.neutral().row(1)).norm());
}

// Units on one mouth corner add up while their load stays moderate and
// saturate when antagonists pile up (core/synth/face_model.cc,
// LimitMouthLoad); frown and stretch have no corrective between them, so
// below the limit their sum is exact.
TEST(FaceModelTest, MouthCornerLoadSaturatesOnlyWhenUnitsPileUp) {
  const std::vector<SurfaceSample> samples =
      RegularTessellation(Resolution::kLo).samples;
  const FaceModel m(SampleIdentity(21), samples);
  const Positions& n = m.neutral();
  auto additive = [&](const std::vector<std::string>& units, double a) {
    Positions sum = n;
    Activations all = Activations::Zero(NumActionUnits());
    for (const std::string& u : units) {
      sum += m.Evaluate(Unit(u, a)) - n;
      all += Unit(u, a);
    }
    return std::make_pair(m.Evaluate(all), sum);
  };
  const auto [light, light_sum] =
      additive({"mouthFrown_L", "mouthStretch_L"}, 0.7);  // load 1.4
  EXPECT_LT((light - light_sum).rowwise().norm().maxCoeff(), 1e-9);
  const auto [piled, piled_sum] =
      additive({"mouthFrown_L", "mouthStretch_L", "mouthPucker"}, 1.0);
  const double ratio = MeanNorm(piled - n) / MeanNorm(piled_sum - n);
  std::printf("frown + stretch + pucker at 1: %.0f%% of their sum\n",
              100 * ratio);
  EXPECT_LT(ratio, 0.9);
  EXPECT_GT(ratio, 0.5);
}

TEST(FaceModelTest, IdiosyncrasyIsSmallAndInvisibleInTheNeutral) {
  const std::vector<SurfaceSample> samples =
      RegularTessellation(Resolution::kLo).samples;
  const Identity base = TemplateIdentity(1);
  double idio = 0, specific = 0;
  for (uint64_t s = 30; s < 36; ++s) {
    Identity id = SampleIdentity(s);
    Identity other = id;
    other.idiosyncrasy_seed ^= 0xABCDEF;
    const FaceModel full(id, samples), twin(other, samples);
    EXPECT_EQ(PositionsHash(full.neutral()), PositionsHash(twin.neutral()));
    const FaceModel none(NoIdiosyncrasy(id), samples);
    // Generic response: the template's, with this face's hinge.
    ResponseParams generic = ResponseFromTraits(base.traits);
    generic.jaw_hinge = none.response().jaw_hinge;
    const FaceModel gen(NoIdiosyncrasy(id), generic, samples);
    Rng rng(s);
    for (int e = 0; e < 10; ++e) {
      Activations a = Activations::Zero(NumActionUnits());
      for (int k = 0; k < 3; ++k)
        a(rng.Below(NumActionUnits())) = rng.Uniform(0.3, 1);
      const Positions pf = full.Evaluate(a), pn = none.Evaluate(a),
                      pg = gen.Evaluate(a);
      idio += MeanNorm(pf - pn);
      specific += MeanNorm(pn - pg);
      EXPECT_GT((twin.Evaluate(a) - pf).rowwise().norm().maxCoeff(), 0.01);
    }
  }
  std::printf("idiosyncrasy: %.1f%% of the identity-specific part\n",
              100 * idio / specific);
  EXPECT_LE(idio / specific, 0.15);
  EXPECT_GE(idio / specific, 0.02);
}

}  // namespace
}  // namespace nfdt::synth

namespace nfdt::synth {
namespace {

// The ARKit set (face_model.h): ARKit's names but tongueOut, the core units
// responding exactly as in a core model, the halves of a split unit each
// moving their own side.
TEST(FaceModelTest, TheArkitSetNamesArkitsShapesAndKeepsTheCoreUnits) {
  const std::vector<std::string>& names = ActionUnitNames(UnitSet::kArkit);
  EXPECT_EQ(names.size(), 51u);
  EXPECT_EQ(NumActionUnits(UnitSet::kArkit), 51);
  for (const char* name :
       {"eyeLookUp_L", "eyeLookOut_R", "eyeSquint_L", "jawForward", "jawLeft",
        "mouthClose", "mouthRight", "mouthDimple_R", "mouthRollLower",
        "mouthShrugUpper", "mouthPress_L", "mouthUpperUp_R", "mouthLowerDown_L",
        "jawOpen", "eyeBlink_R", "browInnerUp"}) {
    EXPECT_GE(FindActionUnit(name, UnitSet::kArkit), 0) << name;
  }
  for (const char* name : {"tongueOut", "mouthPress", "mouthUpperUp"})
    EXPECT_EQ(FindActionUnit(name, UnitSet::kArkit), -1) << name;
  EXPECT_EQ(NumActionUnits(), 26);
  EXPECT_EQ(FindActionUnit("jawLeft"), -1);
  ASSERT_TRUE(ParseUnitSet("arkit").ok());
  EXPECT_FALSE(ParseUnitSet("arkit52").ok());

  const std::vector<SurfaceSample> samples =
      RegularTessellation(Resolution::kLo).samples;
  const Identity id = SampleIdentity(33);
  const FaceModel core(id, samples), arkit(id, samples, UnitSet::kArkit);
  ASSERT_EQ(core.neutral(), arkit.neutral());
  Activations mix = Activations::Zero(26), mix_arkit = Activations::Zero(51);
  for (int k = 0; k < NumActionUnits(); ++k) {
    const std::string& name = ActionUnitNames()[k];
    const int j = FindActionUnit(name, UnitSet::kArkit);
    if (j < 0) continue;  // split in the ARKit set
    Activations a = Activations::Zero(51);
    a(j) = 0.8;
    EXPECT_EQ(core.Evaluate(Unit(name, 0.8)), arkit.Evaluate(a)) << name;
    mix(k) = mix_arkit(j) = 0.1 + 0.03 * k;
  }
  EXPECT_EQ(core.Evaluate(mix), arkit.Evaluate(mix_arkit));

  Activations left = Activations::Zero(51);
  left(FindActionUnit("mouthUpperUp_L", UnitSet::kArkit)) = 1;
  const Positions d = arkit.Evaluate(left) - arkit.neutral();
  double on_left = 0, on_right = 0;
  for (int i = 0; i < d.rows(); ++i)
    (arkit.neutral()(i, 0) > 0 ? on_left : on_right) += d.row(i).norm();
  std::printf("mouthUpperUp_L: %.0f%% of its motion on the left\n",
              100 * on_left / (on_left + on_right));
  EXPECT_GT(on_left, 4 * on_right);
}

// mouthClose is what closes the lips over an open jaw: with jawOpen the lower
// lip comes back to its neutral place while the chin stays down; alone it
// lifts the lower lip by about the jaw's opening.
TEST(FaceModelTest, MouthCloseClosesTheLipsOverAnOpenJaw) {
  const Tessellation tess = RegularTessellation(Resolution::kLo);
  const FaceModel m(SampleIdentity(5), tess.samples, UnitSet::kArkit);
  int lip = -1, chin = -1;
  double best_lip = 1e9, best_chin = 1e9;
  for (int i = 0; i < static_cast<int>(tess.samples.size()); ++i) {
    const SurfaceSample& q = tess.samples[i];
    const double du = std::abs(q.u - 0.5);
    if (q.side < 0 && std::abs(q.v - DomainCuts::kMouthV) < 1e-12 &&
        du < best_lip) {
      best_lip = du;
      lip = i;
    }
    const double dc = du + std::abs(q.v - 0.05);
    if (dc < best_chin) {
      best_chin = dc;
      chin = i;
    }
  }
  ASSERT_GE(lip, 0);
  const int jaw = FindActionUnit("jawOpen", UnitSet::kArkit);
  const int close = FindActionUnit("mouthClose", UnitSet::kArkit);
  Activations open = Activations::Zero(51), both = open, alone = open;
  open(jaw) = 1;
  both(jaw) = both(close) = 1;
  alone(close) = 1;
  const Positions& n = m.neutral();
  const Positions po = m.Evaluate(open), pb = m.Evaluate(both),
                  pa = m.Evaluate(alone);
  const double opened = (po.row(lip) - n.row(lip)).norm();
  const double closed = (pb.row(lip) - n.row(lip)).norm();
  const double chin_open = (po.row(chin) - n.row(chin)).norm();
  const double chin_both = (pb.row(chin) - n.row(chin)).norm();
  const double lifted = pa(lip, 1) - n(lip, 1);
  std::printf(
      "lower lip: jawOpen %.1f mm, with mouthClose %.1f mm; chin %.1f -> "
      "%.1f mm; mouthClose alone lifts the lip %.1f mm\n",
      opened, closed, chin_open, chin_both, lifted);
  EXPECT_GT(opened, 15);
  EXPECT_LT(closed, 0.2 * opened);
  EXPECT_GT(chin_both, 0.3 * chin_open);
  EXPECT_GT(lifted, 0.6 * opened);
}

}  // namespace
}  // namespace nfdt::synth
