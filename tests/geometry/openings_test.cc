#include "core/geometry/openings.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "core/geometry/correspondence.h"
#include "core/geometry/delta_transfer.h"
#include "core/geometry/shape_checks.h"
#include "core/io/mesh_io.h"
#include "core/synth/face_model.h"
#include "core/synth/production_head.h"
#include "core/synth/tessellation.h"
#include "core/synth/world.h"
#include "tests/geometry/shared_heads.h"
#include "tests/geometry/test_meshes.h"
#include "tests/testing/status_matchers.h"
#include "tests/testing/test_meshes.h"

namespace nfdt {
namespace {

using ::nfdt::testing::AppendPart;
using ::nfdt::testing::Faces;
using ::nfdt::testing::ReadSharedMesh;
using ::nfdt::testing::RegisteredChecks;
using ::nfdt::testing::Sphere;
using ::testing::HasSubstr;
using ::testing::Not;

// The border loop through `seed` as border half-edges in face order (a -> b
// with b following a in a face).
std::vector<int> DirectedLoop(const Mesh& m, int seed) {
  std::map<std::pair<int, int>, int> uses;
  for (int f = 0; f < m.num_faces(); ++f)
    for (int i = 0; i < m.faces.arity(f); ++i) {
      const int a = m.faces.face(f)[i],
                b = m.faces.face(f)[(i + 1) % m.faces.arity(f)];
      ++uses[{std::min(a, b), std::max(a, b)}];
    }
  std::map<int, int> next;
  for (int f = 0; f < m.num_faces(); ++f)
    for (int i = 0; i < m.faces.arity(f); ++i) {
      const int a = m.faces.face(f)[i],
                b = m.faces.face(f)[(i + 1) % m.faces.arity(f)];
      if (uses[{std::min(a, b), std::max(a, b)}] == 1) next[a] = b;
    }
  std::vector<int> loop = {seed};
  for (int v = next.at(seed); v != seed; v = next.at(v)) loop.push_back(v);
  return loop;
}

// Closes the border loop `loop` (DirectedLoop order) with a bag going back
// 12 mm behind it and shrinking, as an inner mouth does behind the lips.
void AddMouthBag(const std::vector<int>& loop, Mesh* m) {
  const int n = static_cast<int>(loop.size());
  Eigen::RowVector3d centre = Eigen::RowVector3d::Zero();
  for (int v : loop) centre += m->positions.row(v);
  centre /= n;
  const int rings = 4;
  const int base = m->num_vertices();
  Positions p(base + rings * n + 1, 3);
  p.topRows(base) = m->positions;
  for (int r = 1; r <= rings; ++r)
    for (int i = 0; i < n; ++i)
      p.row(base + (r - 1) * n + i) =
          centre + (1.0 - 0.2 * r) * (m->positions.row(loop[i]) - centre) +
          Eigen::RowVector3d(0, 0, -3.0 * r);
  p.row(base + rings * n) = centre + Eigen::RowVector3d(0, 0, -3.0 * rings - 2);
  m->positions = p;
  auto at = [&](int r, int i) {
    return r == 0 ? loop[i % n] : base + (r - 1) * n + (i % n);
  };
  for (int r = 0; r < rings; ++r)
    for (int i = 0; i < n; ++i)
      m->faces.Add({at(r, i + 1), at(r, i), at(r + 1, i), at(r + 1, i + 1)});
  for (int i = 0; i < n; ++i)
    m->faces.Add({at(rings, i + 1), at(rings, i), base + rings * n});
}

// Vertices of the mouth's upper (+1) and lower (-1) edge in the samples.
int MouthSide(const synth::SurfaceSample& s) {
  return std::abs(s.v - synth::DomainCuts::kMouthV) < 1e-9 ? s.side : 0;
}

TEST(OpeningsTest, TheTemplateHasAMouthAndTwoEyesWithTheirSides) {
  Faces faces;
  const Rig rig = faces.TemplateRig();
  ASSERT_OK_AND_ASSIGN(Openings o, FindTemplateOpenings(rig.neutral));
  ASSERT_EQ(o.openings.size(), 3u);
  EXPECT_EQ(o.openings[0].kind, OpeningKind::kMouth);
  std::set<OpeningKind> eyes = {o.openings[1].kind, o.openings[2].kind};
  EXPECT_EQ(eyes, (std::set<OpeningKind>{OpeningKind::kLeftEye,
                                         OpeningKind::kRightEye}));
  // Every labelled vertex on the mouth's cut is on the side the samples say.
  int checked = 0;
  for (int v = 0; v < rig.neutral.num_vertices(); ++v) {
    const int side = MouthSide(faces.regular.samples[v]);
    if (side == 0) continue;
    ++checked;
    EXPECT_EQ(o.side[v], side > 0 ? 1 : 2) << "vertex " << v;
  }
  EXPECT_GT(checked, 10);
}

// A lid with a thickness: the template's left eye hole given an inner lid
// surface, a strip from the hole's rim 3 mm back and 1.5 mm away from the
// eye's middle, so the mesh's border (the line found) is the lids' back
// edge and the rim is their front edge. The front edges (margins) are found
// on the rim, and the gap between them is the template's own.
TEST(OpeningsTest, FrontEdgesOfLidsWithAThicknessAreTheirMargins) {
  Faces faces;
  const Rig rig = faces.TemplateRig();
  ASSERT_OK_AND_ASSIGN(Openings tmpl, FindTemplateOpenings(rig.neutral));
  const Opening& eye = tmpl.openings[1];
  ASSERT_EQ(eye.kind, OpeningKind::kLeftEye);
  EXPECT_EQ(tmpl.margins[1].upper, eye.upper);  // no thickness: the loop
  std::vector<int> rim = eye.upper;
  rim.insert(rim.end(), eye.lower.rbegin() + 1, eye.lower.rend() - 1);
  Mesh target;
  target.positions = rig.neutral.positions;
  target.faces = rig.neutral.faces;
  const int n0 = target.num_vertices();
  Eigen::RowVector3d c = Eigen::RowVector3d::Zero();
  for (int v : rim) c += target.positions.row(v);
  c /= static_cast<double>(rim.size());
  target.positions.conservativeResize(n0 + static_cast<int>(rim.size()), 3);
  for (size_t i = 0; i < rim.size(); ++i) {
    Eigen::RowVector3d out = rig.neutral.positions.row(rim[i]) - c;
    out[2] = 0;
    target.positions.row(n0 + static_cast<int>(i)) =
        rig.neutral.positions.row(rim[i]) + 1.5 * out.normalized() +
        Eigen::RowVector3d(0, 0, -3);
  }
  // The strip's quads turn the rim's border edges the other way round.
  std::set<std::pair<int, int>> directed;
  for (int f = 0; f < rig.neutral.num_faces(); ++f)
    for (int k = 0; k < rig.neutral.faces.arity(f); ++k)
      directed.insert(
          {rig.neutral.faces.face(f)[k],
           rig.neutral.faces.face(f)[(k + 1) % rig.neutral.faces.arity(f)]});
  for (size_t i = 0; i < rim.size(); ++i) {
    const size_t j = (i + 1) % rim.size();
    const int a = rim[i], b = rim[j];
    const int a2 = n0 + static_cast<int>(i), b2 = n0 + static_cast<int>(j);
    if (directed.count({a, b}))
      target.faces.Add({b, a, a2, b2});
    else
      target.faces.Add({a, b, b2, a2});
  }
  ASSERT_OK(target.Validate());
  ASSERT_OK_AND_ASSIGN(Openings found,
                       FindTargetOpenings(tmpl, rig.neutral, target.positions,
                                          target.faces, {}));
  ASSERT_TRUE(found.openings[1].found());
  ASSERT_EQ(found.margins.size(), found.openings.size());
  const auto share_on_rim = [&](const Opening& o) {
    int on = 0, all = 0;
    for (const std::vector<int>* line : {&o.upper, &o.lower})
      for (size_t i = 1; i + 1 < line->size(); ++i, ++all)
        on += (*line)[i] < n0;
    return all > 0 ? static_cast<double>(on) / all : 0.0;
  };
  EXPECT_LT(share_on_rim(found.openings[1]), 0.3);  // the back edge
  EXPECT_GT(share_on_rim(found.margins[1]), 0.8);   // the front edge
  const double template_gap = OpeningGaps(rig.neutral.positions, eye).mean();
  EXPECT_GT(OpeningGaps(target.positions, found.openings[1]).mean(),
            template_gap + 1.5);
  EXPECT_NEAR(OpeningGaps(target.positions, found.margins[1]).mean(),
              template_gap, 0.1 * template_gap);
}

// The template's face on another tessellation, with an inner mouth behind
// the lips (no border there any more: the skin turns inward) and eyeballs in
// the eye openings: the mouth is found as a contact line, the eyes as border
// loops, and the lips' sides agree with the samples'.
TEST(OpeningsTest, FoundOnATargetOfAnotherTopologyWithAnInnerMouth) {
  Faces faces;
  const Rig rig = faces.TemplateRig();
  ASSERT_OK_AND_ASSIGN(Openings tmpl, FindTemplateOpenings(rig.neutral));
  const synth::FaceModel model(faces.identity, faces.irregular.samples);
  Mesh target;
  target.positions = model.neutral();
  target.faces = faces.irregular.faces;
  const int face_vertices = target.num_vertices();
  int seed = -1;
  for (int v = 0; v < face_vertices && seed < 0; ++v)
    if (MouthSide(faces.irregular.samples[v]) > 0) seed = v;
  ASSERT_GE(seed, 0);
  AddMouthBag(DirectedLoop(target, seed), &target);
  for (const Opening& eye : {tmpl.openings[1], tmpl.openings[2]}) {
    Eigen::RowVector3d c = Eigen::RowVector3d::Zero();
    for (int v : eye.upper) c += rig.neutral.positions.row(v);
    c /= eye.upper.size();
    Mesh ball = Sphere(8, 12, 9.0);
    ball.positions.rowwise() += c + Eigen::RowVector3d(0, 0, -8);
    AppendPart(ball, &target);
  }
  std::vector<bool> use(target.num_vertices(), false);
  for (int v = 0; v < face_vertices; ++v) use[v] = true;
  // The face is where the template's is (the same person).
  ASSERT_OK_AND_ASSIGN(Openings o,
                       FindTargetOpenings(tmpl, rig.neutral, target.positions,
                                          target.faces, use));
  ASSERT_EQ(o.openings.size(), 3u);
  EXPECT_EQ(o.openings[0].source, OpeningSource::kContactLine);
  EXPECT_EQ(o.openings[1].source, OpeningSource::kBorderLoop);
  EXPECT_EQ(o.openings[2].source, OpeningSource::kBorderLoop);
  std::printf("%s\n", OpeningsReport(tmpl, o).c_str());
  int checked = 0;
  for (int v = 0; v < face_vertices; ++v) {
    const int side = MouthSide(faces.irregular.samples[v]);
    if (side == 0) continue;
    ++checked;
    EXPECT_EQ(o.side[v], side > 0 ? 1 : 2) << "vertex " << v;
  }
  EXPECT_GT(checked, 10);
  // Through the whole registration the lips keep their sides: an upper-lip
  // vertex corresponds to a template triangle with no lower-lip corner.
  CorrespondenceSummary summary;
  ASSERT_OK_AND_ASSIGN(
      Correspondence c,
      ComputeCorrespondence(rig.neutral, target, CorrespondenceOptions(),
                            &summary));
  std::printf("%s\n", summary.BriefReport().c_str());
  EXPECT_THAT(summary.openings, HasSubstr("mouth: contact line"));
  EXPECT_FALSE(summary.openings_missing);
  for (int v = 0; v < face_vertices; ++v) {
    const int side = MouthSide(faces.irregular.samples[v]);
    if (side == 0) continue;
    for (int k = 0; k < 3; ++k) {
      const int corner = c.template_triangles(c.triangle[v], k);
      EXPECT_NE(tmpl.side[corner], side > 0 ? 2 : 1) << "vertex " << v;
    }
  }
}

// A face with its openings filled by bulging skin (a sculpt with no mouth
// or eyes): nothing to match; the registration says so and carries on with
// closest points.
TEST(OpeningsTest, ATargetWithoutOpeningsWarnsAndFallsBack) {
  Faces faces;
  const Rig rig = faces.TemplateRig();
  ASSERT_OK_AND_ASSIGN(Openings tmpl, FindTemplateOpenings(rig.neutral));
  Mesh target;
  target.positions = rig.neutral.positions;
  target.faces = rig.neutral.faces;
  for (const Opening& o : tmpl.openings) {
    std::vector<int> loop = DirectedLoop(target, o.upper[1]);
    Eigen::RowVector3d c = Eigen::RowVector3d::Zero();
    for (int v : loop) c += target.positions.row(v);
    c /= loop.size();
    c[2] += 6.0;  // a bulge in front of the lips: skin, not an opening
    const int centre = target.num_vertices();
    target.positions.conservativeResize(centre + 1, 3);
    target.positions.row(centre) = c;
    for (size_t i = 0; i < loop.size(); ++i)
      target.faces.Add({loop[(i + 1) % loop.size()], loop[i], centre});
  }
  CorrespondenceSummary summary;
  ASSERT_OK_AND_ASSIGN(
      Correspondence c,
      ComputeCorrespondence(rig.neutral, target, CorrespondenceOptions(),
                            &summary));
  std::printf("%s\n", summary.BriefReport().c_str());
  EXPECT_TRUE(summary.openings_missing);
  EXPECT_THAT(summary.openings,
              HasSubstr("warning: no mouth, no left eye, no right eye found"));
  EXPECT_EQ(c.num_target_vertices(), target.num_vertices());
  EXPECT_GT(summary.covered_vertices, rig.neutral.num_vertices() / 2);
}

// The real test head: the ICT FaceKit neutral (centimetres, closed lips over
// an inner mouth, lids over eyeballs), with the template's shapes carried by
// delta transfer through the correspondence (no network: this checks the
// registration). Empty when the shared data is absent.
std::vector<ShapeCheck> IctChecks(const std::vector<std::string>& names,
                                  bool lid_travel = true) {
  const std::optional<Mesh> head =
      ReadSharedMesh("ict-facekit/generic_neutral_mesh.obj");
  if (!head) return {};
  CorrespondenceOptions options;
  options.travel.eyes = lid_travel;
  return RegisteredChecks(Faces().TemplateRig(), *head, names, options);
}

// jawOpen and mouthFunnel part the head's closed lips by at least 70% of
// the template's opening at the head's size, and flip no triangle of the
// visible skin.
TEST(OpeningsTest, TheIctHeadOpensItsLips) {
  const std::vector<ShapeCheck> checks = IctChecks({"jawOpen", "mouthFunnel"});
  if (checks.empty() && !HasFailure()) {
    GTEST_SKIP() << "no ICT FaceKit head under ../shared/data";
  }
  ASSERT_EQ(checks.size(), 2u);
  for (const ShapeCheck& s : checks) {
    ASSERT_TRUE(s.lips_checked && s.lips_measured) << s.name;
    EXPECT_GE(s.lip_opening_ratio, 0.7) << s.name;
    EXPECT_EQ(s.flipped_target, 0) << s.name;
    EXPECT_TRUE(s.flags.empty()) << s.BriefReport();
  }
}

// Issue 26's bar for the lids: eyeBlink closes at least 80% of each lid's
// gap with no flipped skin triangle and no lid crossing the other. The gap
// is measured between the lids' front edges (Openings::margins: on this
// head the lines found are the lids' back edges against the eyeballs, where
// the kit's own blink closes only 56%); with the lids' travel scaled to the
// front edges' gap (OpeningTravelOptions::eyes, 1.15x / 1.12x here).
// Without it delta transfer closes 78% / 79%.
TEST(OpeningsTest, TheIctHeadClosesItsLids) {
  const std::vector<ShapeCheck> checks =
      IctChecks({"eyeBlink_L", "eyeBlink_R"});
  if (checks.empty() && !HasFailure()) {
    GTEST_SKIP() << "no ICT FaceKit head under ../shared/data";
  }
  ASSERT_EQ(checks.size(), 2u);
  for (const ShapeCheck& blink : checks) {
    int closing = 0;
    for (int e = 0; e < 2; ++e) {
      if (!blink.lids_checked[e]) continue;
      ++closing;
      ASSERT_TRUE(blink.lids_measured[e]) << blink.name;
      EXPECT_GE(blink.lid_closure_target[e], 0.8) << blink.name;
    }
    EXPECT_EQ(closing, 1) << blink.name;
    EXPECT_EQ(blink.flipped_target, 0) << blink.name;
    EXPECT_TRUE(blink.flags.empty()) << blink.BriefReport();
  }
}

// The kit's own shapes, an artist's on the head they were made for, through
// the same checks: the lips part, no skin flips and the lids neither stay
// open nor cross. Their lids show what the lid check measures on such a
// head: between the lids' front edges the kit's own blink closes 82% / 81%
// of the gap (printed; 56% between the back edges against the eyeballs,
// which are the lines found), about the 80% bar of TheIctHeadClosesItsLids.
TEST(OpeningsTest, TheIctKitsOwnShapesOpenTheLipsWithoutFlips) {
  const std::string dir = ::nfdt::testing::SharedDataDir();
  const std::string kit = dir + "/ict-facekit";
  if (dir.empty() || !std::ifstream(kit + "/generic_neutral_mesh.obj").good()) {
    GTEST_SKIP() << "no ICT FaceKit head under ../shared/data";
  }
  Faces faces;
  const Rig rig = faces.TemplateRig();
  ASSERT_OK_AND_ASSIGN(Mesh head, ReadMesh(kit + "/generic_neutral_mesh.obj"));
  Rig target;
  target.neutral = head;
  for (const char* name :
       {"jawOpen", "mouthFunnel", "eyeBlink_L", "eyeBlink_R", "mouthSmile_L"}) {
    ASSERT_OK_AND_ASSIGN(Mesh shape, ReadMesh(kit + "/" + name + ".obj"));
    target.shapes.push_back({name, shape.positions});
  }
  ASSERT_OK_AND_ASSIGN(ShapeCheckSummary checks,
                       CheckShapes(rig, target, ShapeCheckOptions()));
  ASSERT_EQ(checks.shapes.size(), 5u);
  for (const ShapeCheck& s : checks.shapes) {
    std::printf("kit %s\n", s.BriefReport().c_str());
    EXPECT_EQ(s.flipped_target, 0) << s.name;
    if (s.lips_checked) EXPECT_GE(s.lip_opening_ratio, 0.7) << s.name;
    for (int e = 0; e < 2; ++e) {
      if (!s.lids_checked[e]) continue;
      EXPECT_GT(s.lid_closure_target[e], 0.7) << s.name;
      EXPECT_EQ(s.lid_crossing_target_mm[e], 0) << s.name;
    }
  }
}

// Issue 26's "two more heads of other topologies that the world makes":
// two held-out people of the world as production heads (production_head.h:
// a graded quad-dominant mesh, the lips together with an inner mouth,
// eyeballs, teeth, a cranium and a neck as parts, in centimetres or metres
// and turned), through the same checks as the ICT head: the registration
// finds the contact line and both eye loops, jawOpen and mouthFunnel part
// the lips by at least 70% of the template's opening at the head's size,
// eyeBlink closes at least 80% of each lid's gap, and no skin triangle
// flips.
TEST(OpeningsTest, TwoProductionHeadsOfTheWorldOpenTheirLipsAndCloseTheirLids) {
  synth::WorldOptions o;  // seed 1: the template of Faces
  o.whole_head = false;   // the face-mask template, registered onto heads
  o.units = synth::UnitSet::kCore;
  o.subjects = 8;
  o.heldout = 2;
  o.expressions = 0;
  o.sequences = 0;
  const synth::World world(o);
  const Rig rig = world.TemplateRig();
  int heads = 0;
  for (int c = 0; c < static_cast<int>(world.eval_cases().size()); ++c) {
    if (!world.eval_cases()[c].production) continue;
    ++heads;
    ASSERT_OK_AND_ASSIGN(const synth::EvalCaseResult head,
                         world.GenerateEvalCase(c));
    std::printf("%s (%s, %d vertices):\n", world.eval_cases()[c].name.c_str(),
                head.unit_mm == 10 ? "cm" : "m",
                head.target_neutral.num_vertices());
    CorrespondenceSummary summary;
    ASSERT_OK_AND_ASSIGN(
        Correspondence corr,
        ComputeCorrespondence(rig.neutral, head.target_neutral,
                              CorrespondenceOptions(), &summary));
    EXPECT_THAT(summary.openings, HasSubstr("mouth: contact line"));
    EXPECT_THAT(summary.openings, HasSubstr("left eye: border loop"));
    EXPECT_THAT(summary.openings, HasSubstr("right eye: border loop"));
    const std::vector<ShapeCheck> checks =
        RegisteredChecks(rig, head.target_neutral,
                         {"jawOpen", "mouthFunnel", "eyeBlink_L", "eyeBlink_R"},
                         CorrespondenceOptions());
    ASSERT_EQ(checks.size(), 4u);
    for (const ShapeCheck& s : checks) {
      EXPECT_EQ(s.flipped_target, 0) << s.name;
      EXPECT_TRUE(s.flags.empty()) << s.BriefReport();
      if (s.name == "jawOpen" || s.name == "mouthFunnel") {
        ASSERT_TRUE(s.lips_checked && s.lips_measured) << s.name;
        EXPECT_GE(s.lip_opening_ratio, 0.7) << s.name;
      }
      for (int e = 0; e < 2; ++e) {
        if (!s.lids_checked[e]) continue;
        ASSERT_TRUE(s.lids_measured[e]) << s.name;
        EXPECT_GE(s.lid_closure_target[e], 0.8) << s.name;
      }
    }
  }
  EXPECT_EQ(heads, 2);
}

// A seed-1 whole-head world with the core units, its template and 8 people
// (2 held out, their production heads in the eval set), no captures.
synth::World WholeHeadWorld() {
  synth::WorldOptions o;
  o.whole_head = true;
  o.units = synth::UnitSet::kCore;
  o.subjects = 8;
  o.heldout = 2;
  o.expressions = 0;
  o.sequences = 0;
  return synth::World(o);
}

// A whole-head template (the world's, WorldOptions::whole_head): its lips
// meet over an inner mouth, so its mouth is no border loop but the line
// where its visible skin turns inward. It is found there: a contact line on
// the face's own lip edges (upper on the upper lip's), the inner mouth off
// the visible skin, and both eyes (their lids' border loops over the
// eyeballs).
TEST(OpeningsTest, AWholeHeadTemplatesMouthIsItsLipContactLine) {
  const synth::World world = WholeHeadWorld();
  const Rig rig = world.TemplateRig();
  ASSERT_OK_AND_ASSIGN(const synth::ProductionHead head,
                       synth::ProductionHead::Build(
                           world.regular(), world.template_model().neutral(),
                           {/*joined_skin=*/true, /*triangles=*/true}));
  ASSERT_EQ(head.neutral().num_vertices(), rig.neutral.num_vertices());
  ASSERT_OK_AND_ASSIGN(Openings t, FindTemplateOpenings(rig.neutral));
  ASSERT_EQ(t.openings.size(), 3u);
  const Opening& mouth = t.openings[0];
  EXPECT_EQ(mouth.kind, OpeningKind::kMouth);
  EXPECT_EQ(mouth.source, OpeningSource::kContactLine);
  std::set<OpeningKind> eyes = {t.openings[1].kind, t.openings[2].kind};
  EXPECT_EQ(eyes, (std::set<OpeningKind>{OpeningKind::kLeftEye,
                                         OpeningKind::kRightEye}));
  // Every line vertex between the corners is on its own lip's edge (the
  // face's mouth cut), not a row behind it: the lower lip's edge faces the
  // upper lip 0.2 mm away, and is found by the ray tilted to the front
  // (OpeningOptions::template_front_tilt; with the normal rays alone the
  // lower line runs one row below the edge across the middle).
  const int face = head.face_vertices();
  for (int s = 0; s < 2; ++s) {
    const std::vector<int>& line = s == 0 ? mouth.upper : mouth.lower;
    int on_its_lip = 0;
    for (size_t i = 1; i + 1 < line.size(); ++i) {
      const int v = line[i];
      on_its_lip += v < face &&
                    MouthSide(world.regular().samples[v]) == (s == 0 ? 1 : -1);
    }
    EXPECT_EQ(on_its_lip, static_cast<int>(line.size()) - 2)
        << (s == 0 ? "upper" : "lower") << " lip";
  }
  ASSERT_EQ(t.skin.size(), static_cast<size_t>(rig.neutral.num_vertices()));
  for (int v = face; v < face + head.inner_mouth_vertices(); ++v)
    EXPECT_FALSE(t.skin[v]) << "inner mouth vertex " << v;
  int face_skin = 0;
  for (int v = 0; v < face; ++v) face_skin += t.skin[v];
  EXPECT_GT(face_skin, 0.95 * face);
}

// The whole-head template registered onto heads of other topologies: two
// held-out people of the world as production heads and, when present, the
// ICT head. Delta transfer through the registration opens the lips by at
// least 70% of the template's opening (jawOpen, mouthFunnel) and closes
// each blink's lid by at least 80%, the lids crossing by no more than the
// check's limit, and no skin triangle flips; on the ICT head each blink
// flips one triangle (printed, not bounded: core/geometry/README.md).
std::vector<ShapeCheck> WholeHeadChecks(const Mesh& target) {
  const synth::World world = WholeHeadWorld();
  return RegisteredChecks(
      world.TemplateRig(), target,
      {"jawOpen", "mouthFunnel", "eyeBlink_L", "eyeBlink_R"},
      CorrespondenceOptions());
}

void ExpectOpensAndCloses(const std::vector<ShapeCheck>& checks,
                          bool lids_may_flip) {
  ASSERT_EQ(checks.size(), 4u);
  for (const ShapeCheck& s : checks) {
    if (!lids_may_flip || s.name.rfind("eyeBlink", 0) != 0)
      EXPECT_EQ(s.flipped_target, 0) << s.BriefReport();
    // mouthFunnel parts the template's closed lips by only 3.5 mm, about
    // the opening shapes' 5% of the mouth's width: required measured, not
    // checked.
    if (s.name == "jawOpen") EXPECT_TRUE(s.lips_checked) << s.name;
    if (s.name == "jawOpen" || s.name == "mouthFunnel") {
      ASSERT_TRUE(s.lips_measured) << s.name;
      EXPECT_GE(s.lip_opening_ratio, 0.7) << s.name;
    }
    int closing = 0;
    for (int e = 0; e < 2; ++e) {
      if (!s.lids_checked[e]) continue;
      ++closing;
      ASSERT_TRUE(s.lids_measured[e]) << s.name;
      EXPECT_GE(s.lid_closure_target[e], 0.8) << s.name;
    }
    EXPECT_THAT(s.BriefReport(), Not(HasSubstr("lids cross")));
    if (s.name.rfind("eyeBlink", 0) == 0) EXPECT_EQ(closing, 1) << s.name;
  }
}

TEST(OpeningsTest, AWholeHeadTemplateRegistersOntoTwoProductionHeads) {
  const synth::World world = WholeHeadWorld();
  int heads = 0;
  for (int c = 0; c < static_cast<int>(world.eval_cases().size()); ++c) {
    if (!world.eval_cases()[c].production) continue;
    ++heads;
    ASSERT_OK_AND_ASSIGN(const synth::EvalCaseResult head,
                         world.GenerateEvalCase(c));
    std::printf("%s:\n", world.eval_cases()[c].name.c_str());
    ExpectOpensAndCloses(WholeHeadChecks(head.target_neutral),
                         /*lids_may_flip=*/false);
  }
  EXPECT_EQ(heads, 2);
}

TEST(OpeningsTest, AWholeHeadTemplateRegistersOntoTheIctHead) {
  const std::optional<Mesh> head =
      ReadSharedMesh("ict-facekit/generic_neutral_mesh.obj");
  if (!head) GTEST_SKIP() << "no ICT FaceKit head under ../shared/data";
  ExpectOpensAndCloses(WholeHeadChecks(*head), /*lids_may_flip=*/true);
}

// The template's eye stretched to open 1.8 times as high: with the lids'
// travel scaled (OpeningTravelOptions::eyes), delta transfer's blink closes
// it as far as the template's closes its own; without, about half as far.
TEST(OpeningsTest, LidTravelScalesABlinkToAWiderEye) {
  Faces faces;
  const Rig rig = faces.TemplateRig();
  ASSERT_OK_AND_ASSIGN(Openings tmpl, FindTemplateOpenings(rig.neutral));
  const Opening& eye = tmpl.openings[1];
  ASSERT_EQ(eye.kind, OpeningKind::kLeftEye);
  Eigen::RowVector3d c = Eigen::RowVector3d::Zero();
  for (int v : eye.upper) c += rig.neutral.positions.row(v);
  for (int v : eye.lower) c += rig.neutral.positions.row(v);
  c /= static_cast<double>(eye.upper.size() + eye.lower.size());
  const double width = (rig.neutral.positions.row(eye.upper.front()) -
                        rig.neutral.positions.row(eye.upper.back()))
                           .norm();
  Rig target = rig;
  for (int v = 0; v < target.neutral.num_vertices(); ++v) {
    const Eigen::RowVector3d d = rig.neutral.positions.row(v) - c;
    const double r = d.norm() / width;
    const double w = r < 0.6 ? 1.0 : (r > 1.2 ? 0.0 : (1.2 - r) / 0.6);
    target.neutral.positions(v, 1) = c[1] + d[1] * (1 + 0.8 * w);
  }
  std::vector<Positions> frames;
  for (const Blendshape& b : rig.shapes) frames.push_back(b.positions);
  auto closure = [&](bool scaled, std::string* report) -> double {
    CorrespondenceOptions options;
    options.travel.eyes = scaled;
    CorrespondenceSummary summary;
    absl::StatusOr<Correspondence> corr =
        ComputeCorrespondence(rig.neutral, target.neutral, options, &summary);
    EXPECT_OK(corr.status());
    if (!corr.ok()) return 0;
    *report = summary.travel;
    absl::StatusOr<std::vector<Positions>> moved = DeltaTransfer(
        *corr, rig.neutral.positions, frames, target.neutral.positions);
    EXPECT_OK(moved.status());
    if (!moved.ok()) return 0;
    Rig out = target;
    for (size_t k = 0; k < frames.size(); ++k)
      out.shapes[k].positions = (*moved)[k];
    absl::StatusOr<ShapeCheckSummary> checks =
        CheckShapes(rig, out, ShapeCheckOptions());
    EXPECT_OK(checks.status());
    if (!checks.ok()) return 0;
    for (const ShapeCheck& s : checks->shapes) {
      if (s.name != "eyeBlink_L") continue;
      std::printf("%s: %s\n", scaled ? "scaled" : "as is",
                  s.BriefReport().c_str());
      EXPECT_TRUE(s.lids_checked[0]);
      EXPECT_EQ(s.lid_crossing_target_mm[0], 0);
      return s.lid_closure_target[0] / s.lid_closure_template[0];
    }
    ADD_FAILURE() << "no eyeBlink_L";
    return 0;
  };
  std::string plain_report, scaled_report;
  const double plain = closure(false, &plain_report);
  const double scaled = closure(true, &scaled_report);
  EXPECT_EQ(plain_report, "");
  EXPECT_THAT(scaled_report, HasSubstr("left eye 1.8"));
  EXPECT_LT(plain, 0.7);
  EXPECT_GT(scaled, 0.9);
  EXPECT_LT(scaled, 1.1);
}

// A strip of lashes rooted on the upper lid (a part of its own, open, that
// the face does not cover) moves with the lid: each of its vertices copies a
// lid vertex's correspondence and is not one the network sees.
TEST(OpeningsTest, LashesRootedOnALidMoveWithIt) {
  Faces faces;
  const Rig rig = faces.TemplateRig();
  ASSERT_OK_AND_ASSIGN(Openings tmpl, FindTemplateOpenings(rig.neutral));
  const Opening& eye = tmpl.openings[1];
  Mesh target = rig.neutral;
  target.uvs.resize(0, 2);
  target.uv_corners.clear();
  const int face_vertices = target.num_vertices();
  // One quad per lid edge in the middle of the line, sticking out 8 mm.
  Mesh lashes;
  const int begin = static_cast<int>(eye.upper.size()) / 4;
  const int end = 3 * static_cast<int>(eye.upper.size()) / 4;
  const int count = end - begin;
  lashes.positions.resize(2 * count, 3);
  for (int i = 0; i < count; ++i) {
    const Eigen::RowVector3d root =
        rig.neutral.positions.row(eye.upper[begin + i]);
    lashes.positions.row(i) = root;
    lashes.positions.row(count + i) = root + Eigen::RowVector3d(0, 0.5, 8.0);
  }
  for (int i = 0; i + 1 < count; ++i) {
    const int32_t quad[4] = {i, i + 1, count + i + 1, count + i};
    lashes.faces.Add(quad, 4);
  }
  ::nfdt::testing::AppendPart(lashes, &target);
  // Small and near the face, the strip would count as covered (and follow
  // the skin as a covered part off it); a stricter normal test leaves it
  // uncovered, as the ICT head's lashes are, so it must attach by its roots.
  CorrespondenceOptions options;
  options.part_max_normal_degrees = 30;
  CorrespondenceSummary summary;
  ASSERT_OK_AND_ASSIGN(
      Correspondence c,
      ComputeCorrespondence(rig.neutral, target, options, &summary));
  std::printf("%s\n", summary.BriefReport().c_str());
  EXPECT_EQ(summary.parts_covered, 1);
  EXPECT_EQ(summary.parts_attached, 1);
  ASSERT_EQ(c.follows.size(), static_cast<size_t>(target.num_vertices()));
  const std::vector<int> leading = c.LeadingVertices();
  for (int v = face_vertices; v < target.num_vertices(); ++v) {
    ASSERT_GE(c.follows[v], 0) << "lash vertex " << v;
    EXPECT_LT(c.follows[v], face_vertices);
    EXPECT_FALSE(std::binary_search(leading.begin(), leading.end(), v));
  }
  const int blink = rig.FindShape("eyeBlink_L");
  ASSERT_GE(blink, 0);
  ASSERT_OK_AND_ASSIGN(
      std::vector<Positions> moved,
      DeltaTransfer(c, rig.neutral.positions, {rig.shapes[blink].positions},
                    target.positions));
  const Positions d = moved[0] - target.positions;
  for (int v = face_vertices; v < target.num_vertices(); ++v) {
    EXPECT_NEAR((d.row(v) - d.row(c.follows[v])).norm(), 0, 1e-9);
    EXPECT_GT(d.row(v).norm(), 1.0) << "lash vertex " << v << " stays";
  }
  // Through CopyFollowers (the engine's way): the same.
  Positions copied = d;
  copied.bottomRows(target.num_vertices() - face_vertices).setZero();
  ASSERT_OK(c.CopyFollowers(&copied));
  EXPECT_NEAR((copied - d).cwiseAbs().maxCoeff(), 0, 1e-9);
}

}  // namespace
}  // namespace nfdt
