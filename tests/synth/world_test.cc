// The synthetic world as a whole: topologies, sizes, flips, determinism and
// the property that makes it worth having (delta transfer is clearly wrong).
#include "core/synth/world.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "Eigen/Geometry"
#include "core/geometry/head_region.h"
#include "core/synth/random.h"
#include "gtest/gtest.h"
#include "tests/testing/status_matchers.h"

namespace nfdt::synth {
namespace {

using ::nfdt::testing::StatusIs;
using ::testing::HasSubstr;

// The face-mask world of the core units (these tests are about its faces;
// whole heads and the ARKit set have tests of their own).
WorldOptions SmallWorld() {
  WorldOptions o;
  o.whole_head = false;
  o.units = UnitSet::kCore;
  o.seed = 7;
  o.subjects = 8;
  o.heldout = 4;
  o.expressions = 6;
  o.sequences = 1;
  o.sequence_frames = 12;
  o.eval_subjects = 4;
  return o;
}

// Signed normals of the triangles of `faces` at positions `p`.
Positions FaceNormals(const Positions& p, const PolygonFaces& faces) {
  const Triangles tri = Triangulate(faces);
  Positions n(tri.rows(), 3);
  for (int t = 0; t < tri.rows(); ++t) {
    const Eigen::RowVector3d a = p.row(tri(t, 0)), b = p.row(tri(t, 1)),
                             c = p.row(tri(t, 2));
    n.row(t) = (b - a).cross(c - a);
  }
  return n;
}

// Triangles whose normal turned by more than 90 degrees from the neutral's.
int FlippedTriangles(const Positions& neutral, const Positions& p,
                     const PolygonFaces& faces) {
  const Positions n0 = FaceNormals(neutral, faces), n1 = FaceNormals(p, faces);
  int flipped = 0;
  for (int t = 0; t < n0.rows(); ++t) {
    if (n0.row(t).dot(n1.row(t)) <= 0) ++flipped;
  }
  return flipped;
}

TEST(TessellationTest, SizesInStatedRanges) {
  const int lo = RegularTessellation(Resolution::kLo).samples.size();
  const int mid = RegularTessellation(Resolution::kMid).samples.size();
  const int hi = RegularTessellation(Resolution::kHi).samples.size();
  std::printf("regular vertices: lo %d, mid %d, hi %d\n", lo, mid, hi);
  EXPECT_GE(lo, 800);
  EXPECT_LE(lo, 1300);
  EXPECT_GE(mid, 4000);
  EXPECT_LE(mid, 6000);
  EXPECT_GE(hi, 16000);
  EXPECT_LE(hi, 24000);
  const Tessellation irr = IrregularTessellation(Resolution::kLo, 3);
  std::printf("irregular lo vertices: %zu\n", irr.samples.size());
  EXPECT_NE(irr.samples.size(), static_cast<size_t>(lo));
  EXPECT_GE(irr.samples.size(), 800u);
  EXPECT_LE(irr.samples.size(), 1600u);
}

TEST(TessellationTest, OneMeshWithMouthSlitAndTwoEyeOpenings) {
  for (const Tessellation& t : {RegularTessellation(Resolution::kLo),
                                IrregularTessellation(Resolution::kLo, 5)}) {
    int components = 0;
    ConnectedComponents(t.samples.size(), t.faces, &components);
    EXPECT_EQ(components, 1) << t.name;
    // Boundary loops: outer rim + mouth + two eyes = 4.
    std::map<std::pair<int, int>, int> edges;
    const Triangles tri = Triangulate(t.faces);
    for (int f = 0; f < tri.rows(); ++f) {
      for (int c = 0; c < 3; ++c) {
        int a = tri(f, c), b = tri(f, (c + 1) % 3);
        edges[{std::min(a, b), std::max(a, b)}]++;
      }
    }
    std::vector<std::vector<int>> adj(t.samples.size());
    for (const auto& [e, count] : edges) {
      EXPECT_LE(count, 2) << t.name << ": non-manifold edge";
      if (count == 1) {
        adj[e.first].push_back(e.second);
        adj[e.second].push_back(e.first);
      }
    }
    std::vector<int> seen(t.samples.size(), 0);
    int loops = 0;
    for (int v = 0; v < static_cast<int>(adj.size()); ++v) {
      if (adj[v].empty() || seen[v]) continue;
      ++loops;
      std::vector<int> stack{v};
      seen[v] = 1;
      while (!stack.empty()) {
        int x = stack.back();
        stack.pop_back();
        for (int y : adj[x]) {
          if (!seen[y]) {
            seen[y] = 1;
            stack.push_back(y);
          }
        }
      }
    }
    EXPECT_EQ(loops, 4) << t.name;
  }
}

TEST(WorldTest, OneTopologyPerTessellationAcrossSubjectsAndFrames) {
  const World world(SmallWorld());
  const Rig rig = world.TemplateRig();
  ASSERT_TRUE(rig.Validate().ok()) << rig.Validate();
  const int nv = world.regular().samples.size();
  const uint64_t topo = TopologyHash(nv, world.regular().faces);
  EXPECT_EQ(TopologyHash(rig.neutral.num_vertices(), rig.neutral.faces), topo);
  EXPECT_EQ(rig.num_shapes(), NumActionUnits());
  for (int s = 0; s < static_cast<int>(world.subjects().size()); ++s) {
    const SubjectData d = world.GenerateSubject(s);
    EXPECT_EQ(TopologyHash(d.neutral.num_vertices(), d.neutral.faces), topo);
    for (const auto& e : d.expressions) EXPECT_EQ(e.rows(), nv);
    for (const auto& e : d.truth_expressions) EXPECT_EQ(e.rows(), nv);
    for (const auto& q : d.sequences) {
      EXPECT_EQ(q.size(), 12u);
      for (const auto& f : q) EXPECT_EQ(f.rows(), nv);
    }
    for (const auto& q : d.truth_sequences) {
      for (const auto& f : q) EXPECT_EQ(f.rows(), nv);
    }
  }
  const int nirr = world.irregular().samples.size();
  for (int c = 0; c < static_cast<int>(world.eval_cases().size()); ++c) {
    ASSERT_OK_AND_ASSIGN(const EvalCaseResult r, world.GenerateEvalCase(c));
    const bool irr = world.eval_cases()[c].irregular;
    if (world.eval_cases()[c].on_body || world.eval_cases()[c].production)
      continue;  // BodyCases... and ProductionCases... below
    EXPECT_EQ(r.scored_vertices, -1);
    EXPECT_EQ(r.target_neutral.num_vertices(), irr ? nirr : nv);
    EXPECT_EQ(
        TopologyHash(r.target_neutral.num_vertices(), r.target_neutral.faces),
        irr ? TopologyHash(nirr, world.irregular().faces) : topo);
    ASSERT_EQ(r.template_frames.size(), r.ground_truth.size());
    for (const auto& f : r.template_frames) EXPECT_EQ(f.rows(), nv);
    for (const auto& f : r.ground_truth) EXPECT_EQ(f.rows(), irr ? nirr : nv);
  }
}

// Each evaluated subject's static case again with the face on a simple
// body (core/synth/body.h), listed after every other case: the face's
// vertices first and scored, the body's ground truth its own neutral, and a
// body whose head the registration finds.
TEST(WorldTest, BodyCasesPutTheStaticFaceOnABody) {
  const World world(SmallWorld());
  const int nv = world.regular().samples.size();
  int bodies = 0;
  bool body_seen = false;
  for (int c = 0; c < static_cast<int>(world.eval_cases().size()); ++c) {
    const EvalCaseSpec& spec = world.eval_cases()[c];
    if (!spec.on_body) {
      EXPECT_TRUE(!body_seen || spec.production)
          << spec.name << " after a body case";
      continue;
    }
    body_seen = true;
    ++bodies;
    EXPECT_EQ(spec.kind, "body");
    EXPECT_EQ(spec.name, spec.subject + "_body");
    int face_case = -1;
    for (int k = 0; k < c; ++k) {
      if (world.eval_cases()[k].name == spec.subject + "_static") face_case = k;
    }
    ASSERT_GE(face_case, 0);
    ASSERT_OK_AND_ASSIGN(const EvalCaseResult face,
                         world.GenerateEvalCase(face_case));
    ASSERT_OK_AND_ASSIGN(const EvalCaseResult body, world.GenerateEvalCase(c));
    ASSERT_EQ(body.scored_vertices, nv);
    ASSERT_GT(body.target_neutral.num_vertices(), nv + 500);
    EXPECT_TRUE(body.target_neutral.positions.topRows(nv) ==
                face.target_neutral.positions);
    ASSERT_EQ(body.ground_truth.size(), face.ground_truth.size());
    const int rest = body.target_neutral.num_vertices() - nv;
    for (size_t f = 0; f < body.ground_truth.size(); ++f) {
      EXPECT_TRUE(body.ground_truth[f].topRows(nv) == face.ground_truth[f]);
      EXPECT_TRUE(body.ground_truth[f].bottomRows(rest) ==
                  body.target_neutral.positions.bottomRows(rest));
    }
    HeadSummary summary;
    ASSERT_OK_AND_ASSIGN(HeadRegion head, LocateHead(body.target_neutral,
                                                     HeadOptions(), &summary));
    EXPECT_TRUE(head.body) << spec.name << ": " << summary.BriefReport();
    EXPECT_EQ(head.unit_mm, 1.0) << summary.BriefReport();
  }
  EXPECT_GT(bodies, 0);
}

// The other-topology captures of a held-out subject: the same person as the
// irregular eval case (same neutral), every database expression and sequence
// frame, the model evaluated on the irregular samples without head motion.
TEST(WorldTest,
     IrregularCapturesAreTheSubjectsExpressionsOnTheOtherTessellation) {
  const World world(SmallWorld());
  int checked = 0;
  for (int c = 0; c < static_cast<int>(world.eval_cases().size()); ++c) {
    const EvalCaseSpec& spec = world.eval_cases()[c];
    if (!spec.irregular) continue;
    const Subject& subject = world.subjects()[spec.subject_index];
    const SubjectData d = world.GenerateIrregularCaptures(spec.subject_index);
    EXPECT_TRUE(d.neutral == world.GenerateEvalCase(c)->target_neutral)
        << spec.name;
    ASSERT_EQ(d.expressions.size(), subject.expressions.size());
    ASSERT_EQ(d.sequences.size(), subject.sequences.size());
    EXPECT_TRUE(d.truth_expressions.empty());
    const FaceModel model(subject.identity, world.irregular().samples);
    for (size_t e = 0; e < d.expressions.size(); ++e) {
      EXPECT_EQ(
          PositionsHash(d.expressions[e]),
          PositionsHash(model.Evaluate(subject.expressions[e].activations)))
          << spec.name << " expression " << e;
    }
    const Sequence& seq = subject.sequences.back();
    ASSERT_EQ(d.sequences.back().size(), seq.frames.size());
    EXPECT_EQ(PositionsHash(d.sequences.back().back()),
              PositionsHash(model.Evaluate(seq.frames.back())));
    ++checked;
  }
  EXPECT_EQ(checked, 4);
}

// Issue 26 item 2: a whole-head world (WorldOptions::whole_head) dresses
// the template, every database subject and every eval target as a head of
// one topology per tessellation, the lips together, with the template's
// truth as heads too.
TEST(WorldTest, WholeHeadWorldDressesEveryoneAsAHead) {
  WorldOptions o;
  o.subjects = 6;
  o.heldout = 2;
  o.expressions = 3;
  o.sequences = 1;
  o.sequence_frames = 4;
  o.eval_subjects = 1;
  o.whole_head = true;
  const World world(o);
  const int face = static_cast<int>(world.regular().samples.size());
  const Rig rig = world.TemplateRig();
  ASSERT_OK(rig.Validate());
  const Topology& topology = world.template_topology();
  EXPECT_EQ(topology.name, world.regular().name + "_head");
  EXPECT_EQ(rig.neutral.num_vertices(), topology.vertices);
  EXPECT_TRUE(rig.neutral.faces == topology.faces);
  EXPECT_GT(topology.vertices, 2 * face);
  // The lips together: the mouth cut's two copies at most 0.5 mm apart in
  // the middle half of the mouth, on the template and on a person.
  const auto widest_lips = [&](const Positions& p) {
    std::map<double, std::vector<int>> columns;
    for (int v = 0; v < face; ++v) {
      const SurfaceSample& q = world.regular().samples[v];
      if (q.side != 0 && std::abs(q.v - DomainCuts::kMouthV) < 1e-12 &&
          std::abs(q.u - 0.5) < 0.5 * DomainCuts::kMouthHalfU)
        columns[q.u].push_back(v);
    }
    double widest = 0;
    for (const auto& [u, c] : columns)
      widest = std::max(widest, (p.row(c[0]) - p.row(c[1])).norm());
    return widest;
  };
  EXPECT_LE(widest_lips(rig.neutral.positions), 0.5);
  const SubjectData d = world.GenerateSubject(0);
  EXPECT_TRUE(d.neutral.faces == topology.faces);
  EXPECT_LE(widest_lips(d.neutral.positions), 0.5);
  ASSERT_EQ(d.expressions.size(), 3u);
  ASSERT_EQ(d.truth_expressions.size(), 3u);
  EXPECT_EQ(d.expressions[0].rows(), topology.vertices);
  EXPECT_EQ(d.truth_expressions[0].rows(), topology.vertices);
  EXPECT_EQ(d.truth_sequences[0][2].rows(), topology.vertices);
  // The template's jawOpen carries the skin past the face.
  const Positions& open = rig.shapes[FindActionUnit("jawOpen")].positions;
  double skin_moved = 0;
  for (int v = face; v < topology.vertices; ++v)
    skin_moved = std::max(skin_moved,
                          (open.row(v) - rig.neutral.positions.row(v)).norm());
  EXPECT_GT(skin_moved, 10);
  // Eval targets: heads of their tessellation's topology, the face scored;
  // no body cases.
  int irregular = 0;
  for (int c = 0; c < static_cast<int>(world.eval_cases().size()); ++c) {
    const EvalCaseSpec& spec = world.eval_cases()[c];
    EXPECT_FALSE(spec.on_body) << spec.name;
    ASSERT_OK_AND_ASSIGN(const EvalCaseResult r, world.GenerateEvalCase(c));
    ASSERT_FALSE(r.ground_truth.empty());
    EXPECT_EQ(r.template_frames[0].rows(), topology.vertices) << spec.name;
    EXPECT_EQ(r.ground_truth[0].rows(), r.target_neutral.num_vertices());
    if (spec.production) continue;
    const int face_rows = static_cast<int>(
        (spec.irregular ? world.irregular() : world.regular()).samples.size());
    EXPECT_EQ(r.scored_vertices, face_rows) << spec.name;
    if (spec.irregular) {
      ++irregular;
      EXPECT_EQ(r.target_neutral.num_vertices(),
                world.irregular_topology().vertices);
      EXPECT_TRUE(r.target_neutral.faces == world.irregular_topology().faces);
    } else {
      EXPECT_TRUE(r.target_neutral.faces == topology.faces) << spec.name;
    }
  }
  EXPECT_EQ(irregular, 1);
  // A face-mask world of the same seed is unchanged by the option's
  // existence: its template is the tessellation's.
  WorldOptions mask = o;
  mask.whole_head = false;
  EXPECT_EQ(World(mask).template_topology().vertices, face);
}

TEST(WorldTest, ListsTheEvaluationCases) {
  const World world(SmallWorld());
  std::map<std::string, int> kinds;
  for (const auto& c : world.eval_cases()) kinds[c.kind]++;
  EXPECT_EQ(kinds["static"], 4);
  EXPECT_EQ(kinds["sequence"], 8);
  EXPECT_EQ(kinds["interpolation"], 4);
  EXPECT_EQ(kinds["irregular"], 4);
  EXPECT_EQ(kinds["creature"], 2);
  int heldout = 0;
  for (const auto& s : world.subjects()) heldout += s.split == "heldout";
  EXPECT_EQ(heldout, 4);
  EXPECT_GE(world.eval_cases()[0].frames.size(), 26u);
}

TEST(WorldTest, DeterministicForASeed) {
  const World a(SmallWorld()), b(SmallWorld());
  WorldOptions other = SmallWorld();
  other.seed = 8;
  const World c(other);
  const SubjectData da = a.GenerateSubject(1), db = b.GenerateSubject(1);
  EXPECT_TRUE(da.neutral == db.neutral);
  for (size_t e = 0; e < da.expressions.size(); ++e) {
    EXPECT_EQ(PositionsHash(da.expressions[e]),
              PositionsHash(db.expressions[e]));
  }
  EXPECT_EQ(PositionsHash(a.TemplateRig().shapes[3].positions),
            PositionsHash(b.TemplateRig().shapes[3].positions));
  ASSERT_OK_AND_ASSIGN(const EvalCaseResult ea, a.GenerateEvalCase(4));
  ASSERT_OK_AND_ASSIGN(const EvalCaseResult eb, b.GenerateEvalCase(4));
  EXPECT_EQ(PositionsHash(ea.ground_truth[2]),
            PositionsHash(eb.ground_truth[2]));
  EXPECT_NE(PositionsHash(c.GenerateSubject(1).neutral.positions),
            PositionsHash(da.neutral.positions));
}

TEST(WorldTest, TestWorldKeepsTheTemplateAndDrawsNewPeople) {
  const World train(SmallWorld());
  WorldOptions o = SmallWorld();
  ASSERT_OK_AND_ASSIGN(o.people_seed, TestWorldPeopleSeed(1));
  const World test(o);
  WorldOptions o2 = o;
  ASSERT_OK_AND_ASSIGN(o2.people_seed, TestWorldPeopleSeed(2));
  const World test2(o2);
  // The same template (rig, tessellations) and prompt list...
  const Rig a = train.TemplateRig(), b = test.TemplateRig();
  ASSERT_EQ(a.num_shapes(), b.num_shapes());
  EXPECT_TRUE(a.neutral == b.neutral);
  for (int k = 0; k < a.num_shapes(); ++k)
    EXPECT_EQ(PositionsHash(a.shapes[k].positions),
              PositionsHash(b.shapes[k].positions));
  EXPECT_EQ(train.irregular().faces, test.irregular().faces);
  // ...and nobody the training world has, in either split.
  for (const World* w : {&test, &test2}) {
    for (int s = 0; s < static_cast<int>(w->subjects().size()); ++s) {
      const uint64_t h = PositionsHash(w->GenerateSubject(s).neutral.positions);
      for (int t = 0; t < static_cast<int>(train.subjects().size()); ++t)
        EXPECT_NE(h, PositionsHash(train.GenerateSubject(t).neutral.positions))
            << "test subject " << s << " is training subject " << t;
    }
  }
  // No two test worlds share a person either (test worlds 1 and 3 did while
  // their people seeds were 1,000,000 + k: the same draws two steps apart).
  std::vector<std::vector<uint64_t>> people;
  for (int k = 1; k <= 4; ++k) {
    WorldOptions ok = o;
    ASSERT_OK_AND_ASSIGN(ok.people_seed, TestWorldPeopleSeed(k));
    const World w(ok);
    people.emplace_back();
    for (int s = 0; s < static_cast<int>(w.subjects().size()); ++s)
      people.back().push_back(
          PositionsHash(w.GenerateSubject(s).neutral.positions));
  }
  for (size_t a = 0; a < people.size(); ++a)
    for (size_t b = a + 1; b < people.size(); ++b)
      for (uint64_t h : people[a])
        EXPECT_EQ(std::count(people[b].begin(), people[b].end(), h), 0)
            << "test worlds " << a + 1 << " and " << b + 1 << " share a person";
  EXPECT_THAT(
      TestWorldPeopleSeed(0),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("--test-world")));
}

TEST(WorldTest, DatabaseSubjectsPerformOnePromptListEachTheirOwnWay) {
  const World world(SmallWorld());
  const auto& subjects = world.subjects();
  int differ = 0;
  for (int e = 0; e < SmallWorld().expressions; ++e) {
    const Activations& a = subjects[0].expressions[e].activations;
    for (size_t s = 1; s < subjects.size(); ++s) {
      const Activations& b = subjects[s].expressions[e].activations;
      EXPECT_EQ(subjects[s].expressions[e].name,
                subjects[0].expressions[e].name);
      for (int k = 0; k < a.size(); ++k) {
        // The same units of one prompt, intensities within 1 +- 4 sigma.
        EXPECT_EQ(a(k) > 0, b(k) > 0) << "prompt " << e << " unit " << k;
        if (a(k) > 0.05 && b(k) > 0.05 && b(k) < 1 && a(k) < 1) {
          EXPECT_LT(std::abs(std::log(b(k) / a(k))), std::log(1.6 / 0.4));
        }
      }
      differ += (a - b).norm() > 1e-3;
    }
  }
  EXPECT_GT(differ, 0);  // people do a prompt their own way
  // The prompt sheet: what each was asked for, named as their expressions;
  // every performance has the prompt's units at 1 +- 4 sigma of its weight.
  ASSERT_EQ(static_cast<int>(world.prompts().size()), SmallWorld().expressions);
  for (int e = 0; e < SmallWorld().expressions; ++e) {
    const Activations& p = world.prompts()[e].activations;
    EXPECT_EQ(world.prompts()[e].name, subjects[0].expressions[e].name);
    for (const Subject& subject : subjects) {
      const Activations& a = subject.expressions[e].activations;
      for (int k = 0; k < p.size(); ++k) {
        EXPECT_EQ(p(k) > 0, a(k) > 0) << "prompt " << e << " unit " << k;
        if (p(k) > 0 && a(k) < 1) EXPECT_LT(std::abs(a(k) / p(k) - 1), 0.6);
      }
    }
  }
  WorldOptions own = SmallWorld();
  own.shared_prompts = false;
  const World random(own);
  EXPECT_TRUE(random.prompts().empty());
  int same_units = 0;
  for (int e = 0; e < own.expressions; ++e) {
    const Activations& a = random.subjects()[0].expressions[e].activations;
    const Activations& b = random.subjects()[1].expressions[e].activations;
    same_units += ((a.array() > 0) == (b.array() > 0)).all();
  }
  EXPECT_LT(same_units, own.expressions);
}

TEST(WorldTest, UnitPromptsOpenTheListWithEveryUnitAloneThenTheSameCombos) {
  WorldOptions o = SmallWorld();
  o.expressions = NumActionUnits() + 3;
  o.unit_prompts = true;
  const World facs(o);
  WorldOptions combos = SmallWorld();
  combos.expressions = 3;
  const World plain(combos);
  for (const Subject& s : facs.subjects()) {
    ASSERT_EQ(static_cast<int>(s.expressions.size()), o.expressions);
    for (int k = 0; k < NumActionUnits(); ++k) {
      const Activations& a = s.expressions[k].activations;
      // Unit k alone, at the person's own intensity near full.
      EXPECT_GT(a(k), 0.4) << s.name << " unit " << k;
      EXPECT_EQ((a.array() > 0).count(), 1) << s.name << " unit " << k;
    }
  }
  // The combinations after the units are the plain list's prompts: the same
  // units active for the first subject (intensities are the person's own).
  for (int e = 0; e < 3; ++e) {
    const Activations& a =
        facs.subjects()[0].expressions[NumActionUnits() + e].activations;
    const Activations& b = plain.subjects()[0].expressions[e].activations;
    EXPECT_TRUE(((a.array() > 0) == (b.array() > 0)).all()) << "combo " << e;
  }
  WorldOptions bad = o;
  bad.shared_prompts = false;
  EXPECT_EQ(bad.Validate().code(), absl::StatusCode::kInvalidArgument);
}

TEST(WorldTest, DatabaseCarriesSmallRigidHeadMotionTruthNone) {
  const World world(SmallWorld());
  const Subject& s = world.subjects()[0];
  const SubjectData d = world.GenerateSubject(0);
  const FaceModel model(s.identity, world.regular().samples);
  const Positions clean = model.Evaluate(s.expressions[0].activations);
  const double moved = (d.expressions[0] - clean).rowwise().norm().maxCoeff();
  EXPECT_GT(moved, 0.05);
  EXPECT_LT(moved, 8.0);
  const Positions truth =
      world.template_model().Evaluate(s.expressions[0].activations);
  EXPECT_EQ(PositionsHash(truth), PositionsHash(d.truth_expressions[0]));
}

// With `set`'s units alone at three activations, all at 1, and 40 random
// vectors; mouthClose (ARKit set) never past jawOpen, as in the world's draws
// (RandomCombination): alone it lifts the lower lip through the upper.
void ExpectNoFlippedTriangles(UnitSet set) {
  WorldOptions o = SmallWorld();
  o.subjects = 24;
  o.expressions = 0;
  o.units = set;
  const World world(o);
  std::vector<Identity> ids = {world.template_identity(),
                               world.creature_identity()};
  for (const Subject& s : world.subjects()) ids.push_back(s.identity);
  const int n = NumActionUnits(set);
  const int jaw = FindActionUnit("jawOpen", set);
  const int close = FindActionUnit("mouthClose", set);
  for (const Tessellation* tess : {&world.regular(), &world.irregular()}) {
    for (const Identity& id : ids) {
      const FaceModel model(id, tess->samples, set);
      EXPECT_EQ(FlippedTriangles(model.neutral(), model.neutral(), tess->faces),
                0);
      std::vector<Activations> tests;
      for (int k = 0; k < n; ++k) {
        for (double a : {0.3, 0.7, 1.0}) {
          Activations v = Activations::Zero(n);
          v(k) = a;
          v(0) = k == 0 ? a : 0;
          tests.push_back(v);
        }
      }
      tests.push_back(Activations::Ones(n));
      Rng rng(11);
      for (int r = 0; r < 40; ++r) {
        Activations v(n);
        for (int k = 0; k < n; ++k)
          v(k) = rng.Uniform() < 0.5 ? rng.Uniform() : 1.0;
        tests.push_back(v);
      }
      for (Activations& v : tests) {
        if (close >= 0) v(jaw) = std::max(v(jaw), v(close));
        const int f =
            FlippedTriangles(model.neutral(), model.Evaluate(v), tess->faces);
        EXPECT_EQ(f, 0) << tess->name << " flips at " << v.transpose();
      }
    }
  }
}

TEST(WorldTest, NoFlippedTrianglesAtAnyActivation) {
  ExpectNoFlippedTriangles(UnitSet::kCore);
}

TEST(WorldTest, NoFlippedTrianglesAtAnyActivationOfTheArkitSet) {
  ExpectNoFlippedTriangles(UnitSet::kArkit);
}

// Delta transfer (S0 + T_P - T0) against the ground truth on the face-mask
// world's eval cases of template topology (`nfdt synth --whole-head=false
// --units core` writes them to eval/): the world must be hard for it. Its
// identity effects are mostly ones a blend of template shapes cannot imitate
// (the direction of motion, the jaw's arc centre and glide, mask extents,
// wrinkles), so what delta gets wrong is what a learned transfer can fix, while
// the units stay sized like a production rig's (ict_calibration_test.cc).
// Measured: 1.55 mm, 38% of the mean displacement (4.09 mm).
TEST(WorldTest, DeltaTransferIsClearlyWrongOnTheEvalSet) {
  WorldOptions face_mask;
  face_mask.whole_head = false;
  face_mask.units = UnitSet::kCore;
  const World world(face_mask);
  const Positions& t0 = world.template_model().neutral();
  double err = 0, disp = 0;
  long count = 0;
  std::map<std::string, std::pair<double, double>> by_kind;
  std::map<std::string, long> kind_count;
  for (int c = 0; c < static_cast<int>(world.eval_cases().size()); ++c) {
    const EvalCaseSpec& spec = world.eval_cases()[c];
    if (spec.irregular || spec.on_body || spec.production)
      continue;  // other topologies
    ASSERT_OK_AND_ASSIGN(const EvalCaseResult r, world.GenerateEvalCase(c));
    const Positions& s0 = r.target_neutral.positions;
    for (size_t f = 0; f < r.ground_truth.size(); ++f) {
      const Positions transfer = s0 + (r.template_frames[f] - t0);
      const double e = (transfer - r.ground_truth[f]).rowwise().norm().sum();
      const double d = (r.ground_truth[f] - s0).rowwise().norm().sum();
      err += e;
      disp += d;
      count += s0.rows();
      by_kind[spec.kind].first += e;
      by_kind[spec.kind].second += d;
      kind_count[spec.kind] += s0.rows();
    }
  }
  err /= count;
  disp /= count;
  for (const auto& [kind, v] : by_kind) {
    std::printf(
        "delta transfer on %-13s: error %.2f mm, displacement %.2f mm, ratio "
        "%.0f%%\n",
        kind.c_str(), v.first / kind_count[kind], v.second / kind_count[kind],
        100 * v.first / v.second);
  }
  std::printf(
      "delta transfer on eval: mean error %.2f mm, mean displacement %.2f mm, "
      "ratio %.1f%%\n",
      err, disp, 100 * err / disp);
  EXPECT_GE(err, 1.5);
  EXPECT_GE(err / disp, 0.25);
}

}  // namespace
}  // namespace nfdt::synth

namespace nfdt::synth {
namespace {

// An ARKit whole-head world: its rig has the set's 51 shapes, and the eye
// looks turn the eyeball of their side about its centre (rigidly), carrying
// the lids, while the other eyeball holds still.
TEST(WorldTest, AnArkitWholeHeadsLooksTurnItsEyeballs) {
  WorldOptions o;
  o.subjects = 2;
  o.heldout = 1;
  o.expressions = 2;
  o.sequences = 0;
  o.eval_subjects = 1;
  o.whole_head = true;
  o.units = UnitSet::kArkit;
  const World world(o);
  const Rig rig = world.TemplateRig();
  ASSERT_OK(rig.Validate());
  ASSERT_EQ(rig.shapes.size(), 51u);
  for (int k = 0; k < 51; ++k)
    EXPECT_EQ(rig.shapes[k].name, ActionUnitNames(UnitSet::kArkit)[k]);
  const Positions& n = rig.neutral.positions;
  const int face = static_cast<int>(world.regular().samples.size());
  auto shape = [&](const std::string& name) -> const Positions& {
    return rig.shapes[FindActionUnit(name, UnitSet::kArkit)].positions;
  };
  // Vertices that move rigidly under eyeLookUp_L past the face: the left
  // eyeball (x > 0).
  const Positions& up = shape("eyeLookUp_L");
  std::vector<int> moved;
  for (int i = face; i < n.rows(); ++i) {
    if ((up.row(i) - n.row(i)).norm() > 0.5) moved.push_back(i);
  }
  ASSERT_GT(moved.size(), 50u);
  Eigen::RowVector3d centre = Eigen::RowVector3d::Zero();
  for (int i : moved) centre += n.row(i);
  centre /= moved.size();
  EXPECT_GT(centre.x(), 10);
  int front = moved[0];
  for (int i : moved) {
    if (n(i, 2) > n(front, 2)) front = i;
    // Rigid: every pair of moved vertices keeps its distance.
    EXPECT_NEAR((up.row(i) - up.row(moved[0])).norm(),
                (n.row(i) - n.row(moved[0])).norm(), 1e-9);
  }
  EXPECT_GT(up(front, 1) - n(front, 1), 2);  // the front of the eye goes up
  const Positions& down = shape("eyeLookDown_R");
  for (int i : moved) EXPECT_EQ(down.row(i), n.row(i));
  const Positions& out = shape("eyeLookOut_L");
  EXPECT_GT(out(front, 0) - n(front, 0), 2);  // toward +x, the left ear
}

}  // namespace
}  // namespace nfdt::synth
