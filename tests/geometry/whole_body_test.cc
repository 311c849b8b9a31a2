// Characters that arrive as whole bodies (issue 28): the head found on the
// body in any orientation and unit, only the head region registered, the
// body below it bit for bit the neutral.
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "core/geometry/correspondence.h"
#include "core/geometry/head_region.h"
#include "core/geometry/shape_checks.h"
#include "tests/geometry/shared_heads.h"
#include "tests/testing/status_matchers.h"
#include "tests/testing/test_meshes.h"

namespace nfdt {
namespace {

using ::nfdt::testing::AppendBodyBelowNeck;
using ::nfdt::testing::AppendPart;
using ::nfdt::testing::Ellipsoid;
using ::nfdt::testing::Faces;
using ::nfdt::testing::ReadSharedMesh;
using ::nfdt::testing::RegisteredChecks;
using ::testing::HasSubstr;

// A standing figure of ellipsoids in millimetres, +y up, facing +z, feet at
// y = 0: a head (crown at 1720) ahead of the neck, as a skull sits on the
// spine, with a jaw and a nose standing out in front, a neck, a torso whose
// top meets the neck at about 1450, arms, legs.
Mesh SimpleBody() {
  Mesh body = Ellipsoid({0, 1610, 25}, {80, 110, 95});         // head
  AppendPart(Ellipsoid({0, 1545, 70}, {50, 45, 55}), &body);   // jaw
  AppendPart(Ellipsoid({0, 1610, 120}, {12, 25, 22}), &body);  // nose
  AppendBodyBelowNeck(1480, 0, &body);
  return body;
}

// The 24 turns taking +y, +z to coordinate axes: columns are the images of
// x, y (up), z (front).
std::vector<Eigen::Matrix3d> AxisTurns() {
  std::vector<Eigen::Matrix3d> turns;
  for (int a = 0; a < 3; ++a)
    for (double sa : {1.0, -1.0})
      for (int b = 0; b < 3; ++b)
        for (double sb : {1.0, -1.0}) {
          if (a == b) continue;
          Eigen::Vector3d up = Eigen::Vector3d::Zero(), front = up;
          up[a] = sa;
          front[b] = sb;
          Eigen::Matrix3d r;
          r.col(1) = up;
          r.col(2) = front;
          r.col(0) = up.cross(front);
          turns.push_back(r);
        }
  return turns;
}

// A body turned any axis-aligned way and scaled into any of the units:
// the head is found, up and front with it, and the units from its height.
TEST(LocateHeadTest, FindsTheHeadOfABodyTurnedAnyWayInAnyUnit) {
  const Mesh mm = SimpleBody();
  for (double unit : {kMillimetre, kCentimetre, kInch, kDecimetre, kMetre}) {
    for (const Eigen::Matrix3d& turn : AxisTurns()) {
      Mesh body = mm;
      body.positions = mm.positions * turn.transpose() / unit;
      HeadSummary summary;
      ASSERT_OK_AND_ASSIGN(HeadRegion head,
                           LocateHead(body, HeadOptions(), &summary));
      const std::string where = summary.BriefReport();
      EXPECT_TRUE(head.body) << where;
      EXPECT_EQ(head.up_source, HeadRegion::Source::kFound) << where;
      EXPECT_EQ(head.front_source, HeadRegion::Source::kFound) << where;
      EXPECT_TRUE(head.up.isApprox(turn.col(1).transpose())) << where;
      EXPECT_TRUE(head.front.isApprox(turn.col(2).transpose())) << where;
      EXPECT_TRUE((head.rotation * turn).isIdentity(1e-12)) << where;
      EXPECT_EQ(head.unit_mm, unit) << where;
      // The neck where the torso's top meets it (1450 mm), within a
      // cross-section's spacing and the ellipsoids' rounding.
      EXPECT_NEAR(head.neck * unit, 1450, 30) << where;
      EXPECT_NEAR(head.head_height * unit, 270, 30) << where;
      // The region: the head and neck, not the shoulders' width of torso.
      for (int v : head.vertices) ASSERT_GT(mm.positions(v, 1), 1360) << where;
      ASSERT_EQ(head.fade.size(), head.vertices.size());
    }
  }
}

// A head alone (no shoulders below it) is the whole mesh, as delivered.
TEST(LocateHeadTest, AHeadAloneIsTheWholeMesh) {
  Mesh head = Ellipsoid({0, 0, 0}, {80, 110, 95});
  AppendPart(Ellipsoid({0, -65, 45}, {50, 45, 55}), &head);
  ASSERT_OK_AND_ASSIGN(HeadRegion h, LocateHead(head, HeadOptions()));
  EXPECT_FALSE(h.body);
  EXPECT_FALSE(h.neck_found);
  EXPECT_EQ(h.unit_mm, 0);  // the caller's own rule
  EXPECT_TRUE(h.rotation.isIdentity());
  EXPECT_EQ(h.vertices.size(), static_cast<size_t>(head.num_vertices()));
}

// Given directions are used as given; a front along up is refused.
TEST(LocateHeadTest, GivenDirectionsAreTakenAsGiven) {
  Mesh body = SimpleBody();
  HeadOptions options;
  options.up = Eigen::RowVector3d(0, 2, 0);
  options.front = Eigen::RowVector3d(0, 0.3, 1);  // the up part is dropped
  ASSERT_OK_AND_ASSIGN(HeadRegion h, LocateHead(body, options));
  EXPECT_EQ(h.up_source, HeadRegion::Source::kGiven);
  EXPECT_EQ(h.front_source, HeadRegion::Source::kGiven);
  EXPECT_TRUE(h.rotation.isIdentity(1e-12));
  options.front = Eigen::RowVector3d(0, -1, 0);
  EXPECT_THAT(LocateHead(body, options),
              ::nfdt::testing::StatusIs(absl::StatusCode::kInvalidArgument,
                                        HasSubstr("parallel to up")));
  EXPECT_THAT(ParseDirection("+w"),
              ::nfdt::testing::StatusIs(absl::StatusCode::kInvalidArgument));
  ASSERT_OK_AND_ASSIGN(Eigen::RowVector3d minus_z, ParseDirection("-z"));
  EXPECT_EQ(minus_z, Eigen::RowVector3d(0, 0, -1));
  EXPECT_EQ(DirectionName(minus_z), "-z");
}

// `mesh` turned by `turn` (AxisTurns) and located: what was found, for
// the caller's expectations, with the turn's up and front checked.
HeadRegion LocateTurned(const Mesh& mesh, const Eigen::Matrix3d& turn,
                        std::string* report) {
  Mesh turned = mesh;
  turned.positions = mesh.positions * turn.transpose();
  HeadSummary summary;
  absl::StatusOr<HeadRegion> head = LocateHead(turned, HeadOptions(), &summary);
  EXPECT_OK(head.status());
  if (!head.ok()) return HeadRegion();
  *report = summary.BriefReport();
  EXPECT_TRUE(head->up.isApprox(turn.col(1).transpose())) << *report;
  EXPECT_TRUE(head->front.isApprox(turn.col(2).transpose())) << *report;
  return *std::move(head);
}

constexpr char kMakeHuman[] = "makehuman/makehuman_character.obj";

// The MakeHuman character (decimetres, +y up, facing +z, eyes, teeth and
// tongue as parts): its head is found, in any of the 24 turns.
TEST(WholeBodyTest, MakeHumansHeadIsFoundTurnedAnyWay) {
  const std::optional<Mesh> mh = ReadSharedMesh(kMakeHuman);
  if (!mh) GTEST_SKIP() << "no " << kMakeHuman << " under ../shared/data";
  for (const Eigen::Matrix3d& turn : AxisTurns()) {
    std::string report;
    const HeadRegion head = LocateTurned(*mh, turn, &report);
    if (turn.isIdentity()) std::printf("%s\n", report.c_str());
    EXPECT_TRUE(head.body) << report;
    EXPECT_EQ(head.unit_mm, kDecimetre) << report;
  }
}

// The ICT head (a head and neck down to the top of the shoulders, cm) is a
// head, not a body, in any of the 24 turns: found and turned, registered
// whole.
TEST(WholeBodyTest, TheIctHeadIsAHeadTurnedAnyWay) {
  const std::optional<Mesh> ict =
      ReadSharedMesh("ict-facekit/generic_neutral_mesh.obj");
  if (!ict) GTEST_SKIP() << "no ICT FaceKit head under ../shared/data";
  for (const Eigen::Matrix3d& turn : AxisTurns()) {
    std::string report;
    const HeadRegion h = LocateTurned(*ict, turn, &report);
    EXPECT_TRUE(h.neck_found && !h.body) << report;
    EXPECT_EQ(h.unit_mm, kCentimetre) << report;
    EXPECT_EQ(h.vertices.size(), static_cast<size_t>(ict->num_vertices()));
  }
}

const std::vector<std::string>& CheckedShapes() {
  static const auto* names = new std::vector<std::string>{
      "jawOpen", "mouthFunnel", "eyeBlink_L", "eyeBlink_R", "mouthSmile_L"};
  return *names;
}

// MakeHuman registered in its own decimetres, detected and given: jawOpen
// and mouthFunnel part its closed lips by at least 70% of the template's
// opening at its size (the ICT head's bar), and the body below the head
// region is bit for bit the neutral in every shape.
TEST(WholeBodyTest, MakeHumanInDecimetresOpensItsLipsAndKeepsItsBody) {
  const std::optional<Mesh> mh = ReadSharedMesh(kMakeHuman);
  if (!mh) GTEST_SKIP() << "no " << kMakeHuman << " under ../shared/data";
  ASSERT_OK_AND_ASSIGN(HeadRegion head, LocateHead(*mh, HeadOptions()));
  for (double given : {0.0, kDecimetre}) {
    SCOPED_TRACE(given == 0 ? "auto units" : "--target-units dm");
    CorrespondenceOptions options;
    options.alignment.target_unit_mm = given;
    Rig rig;
    const std::vector<ShapeCheck> checks = RegisteredChecks(
        Faces().TemplateRig(), *mh, CheckedShapes(), options, &rig);
    ASSERT_EQ(checks.size(), CheckedShapes().size());
    for (const ShapeCheck& s : checks) {
      if (s.name != "jawOpen" && s.name != "mouthFunnel") continue;
      ASSERT_TRUE(s.lips_checked && s.lips_measured) << s.name;
      EXPECT_GE(s.lip_opening_ratio, 0.7) << s.BriefReport();
    }
    int below = 0;
    for (int v = 0; v < mh->num_vertices(); ++v) {
      if (mh->positions.row(v).dot(head.up) >= head.cut) continue;
      ++below;
      for (const Blendshape& shape : rig.shapes)
        ASSERT_TRUE(shape.positions.row(v) == mh->positions.row(v))
            << shape.name << " moves body vertex " << v;
    }
    EXPECT_GT(below, mh->num_vertices() / 2);
  }
}

// Issue 26's bar for the lids, on MakeHuman: eyeBlink closes at least 80%
// of each lid's gap. Delta transfer through the registration closes 83% /
// 84% (the template 96%), measured along the neutral's spans (78% / 79%
// measured as the remaining distance between the lines, which counts a
// lid's sideways slide as gap), with 1 flipped triangle each, not asserted
// here (core/geometry/README.md).
TEST(WholeBodyTest, MakeHumanClosesItsLids) {
  const std::optional<Mesh> mh = ReadSharedMesh(kMakeHuman);
  if (!mh) GTEST_SKIP() << "no " << kMakeHuman << " under ../shared/data";
  const std::vector<ShapeCheck> checks =
      RegisteredChecks(Faces().TemplateRig(), *mh, {"eyeBlink_L", "eyeBlink_R"},
                       CorrespondenceOptions());
  ASSERT_EQ(checks.size(), 2u);
  for (const ShapeCheck& blink : checks) {
    for (int e = 0; e < 2; ++e) {
      if (!blink.lids_checked[e]) continue;
      ASSERT_TRUE(blink.lids_measured[e]) << blink.name;
      EXPECT_GE(blink.lid_closure_target[e], 0.8) << blink.BriefReport();
    }
  }
}

}  // namespace
}  // namespace nfdt
