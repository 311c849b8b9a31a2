// Issue 26's production eval kind: the world's people meshed and dressed as
// studios deliver heads (core/synth/production_head.h, the production
// tessellation), in their own units and pose, with the world's truth.
#include "core/synth/production_head.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <vector>

#include "Eigen/Geometry"
#include "core/synth/face_model.h"
#include "core/synth/tessellation.h"
#include "core/synth/world.h"
#include "gtest/gtest.h"
#include "tests/testing/status_matchers.h"

namespace nfdt::synth {
namespace {

// Directed edge -> how many faces use it that way.
std::map<std::pair<int, int>, int> DirectedEdges(const PolygonFaces& faces) {
  std::map<std::pair<int, int>, int> uses;
  for (int f = 0; f < faces.num_faces(); ++f)
    for (int i = 0; i < faces.arity(f); ++i)
      ++uses[{faces.face(f)[i], faces.face(f)[(i + 1) % faces.arity(f)]}];
  return uses;
}

int Components(const Mesh& m) {
  std::vector<int> parent(m.num_vertices());
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  for (int f = 0; f < m.faces.num_faces(); ++f)
    for (int i = 1; i < m.faces.arity(f); ++i)
      parent[find(m.faces.face(f)[i])] = find(m.faces.face(f)[0]);
  int count = 0;
  for (int v = 0; v < m.num_vertices(); ++v) count += find(v) == v;
  return count;
}

double MedianEdge(const Tessellation& t, const Positions& p,
                  bool (*in)(double, double)) {
  std::vector<double> lengths;
  for (const auto& [edge, n] : DirectedEdges(t.faces)) {
    const SurfaceSample& a = t.samples[edge.first];
    if (in(a.u, a.v)) {
      lengths.push_back((p.row(edge.first) - p.row(edge.second)).norm());
    }
  }
  std::nth_element(lengths.begin(), lengths.begin() + lengths.size() / 2,
                   lengths.end());
  return lengths.empty() ? 0 : lengths[lengths.size() / 2];
}

TEST(ProductionTessellationTest, QuadDominantAndDenseAroundTheMouthAndEyes) {
  const Tessellation t = ProductionTessellation(Resolution::kLo, 3);
  const Tessellation regular = RegularTessellation(Resolution::kLo);
  int quads = 0;
  for (int f = 0; f < t.faces.num_faces(); ++f) quads += t.faces.arity(f) == 4;
  const double quad_share = static_cast<double>(quads) / t.faces.num_faces();
  EXPECT_GT(quad_share, 0.7);   // of faces: a split cell gives two
  EXPECT_LT(quad_share, 0.95);  // some triangles, as in a production mesh
  EXPECT_GT(t.samples.size(), 1.1 * regular.samples.size());
  EXPECT_LT(t.samples.size(), 1.5 * regular.samples.size());
  const FaceModel face(TemplateIdentity(1), t.samples);
  const double mouth = MedianEdge(t, face.neutral(), [](double u, double v) {
    return std::abs(v - DomainCuts::kMouthV) < 0.03 && std::abs(u - 0.5) < 0.15;
  });
  const double forehead = MedianEdge(
      t, face.neutral(), [](double u, double v) { return v > 0.88; });
  std::printf("median edge: mouth %.2f mm, forehead %.2f mm; quads %.0f%%\n",
              mouth, forehead, 100 * quad_share);
  EXPECT_LT(mouth, 0.6 * forehead);
  // Deterministic for a seed; another seed splits other cells.
  EXPECT_TRUE(ProductionTessellation(Resolution::kLo, 3).faces == t.faces);
  EXPECT_FALSE(ProductionTessellation(Resolution::kLo, 4).faces == t.faces);
}

TEST(ProductionHeadTest, LipsTogetherWithAnInnerMouthEyeballsTeethAndParts) {
  const Tessellation t = ProductionTessellation(Resolution::kLo, 3);
  Identity person = SampleIdentity(11);
  person.lip_gap_scale = 0.1;
  const FaceModel face(person, t.samples);
  ASSERT_OK_AND_ASSIGN(const ProductionHead head,
                       ProductionHead::Build(t, face.neutral(), {}));
  const Mesh& m = head.neutral();
  ASSERT_OK(m.Validate());
  const int nv = head.face_vertices();
  ASSERT_EQ(nv, static_cast<int>(t.samples.size()));
  EXPECT_TRUE(m.positions.topRows(nv) == face.neutral());
  EXPECT_GT(head.inner_mouth_vertices(), 50);
  EXPECT_GT(head.skin_vertices(), nv);
  // Face, inner mouth and the head's skin are one surface; two eyeballs and
  // two rows of teeth are parts of their own.
  EXPECT_EQ(Components(m), 5);
  // Oriented: no edge used twice the same way.
  const auto uses = DirectedEdges(m.faces);
  for (const auto& [edge, n] : uses) {
    ASSERT_EQ(n, 1) << "edge " << edge.first << "-" << edge.second;
  }
  // The lips meet (0 to 0.5 mm apart in the middle) and the mouth's edges
  // are no border any more: the inner mouth continues the skin. The eyes
  // keep their openings (border loops) with an eyeball behind each; the
  // skin's one other border is the neck's cut, below the chin.
  std::map<double, std::vector<int>> mouth_columns;
  int mouth_border = 0, eye_border = 0, other_border = 0;
  const int skin_first = m.num_vertices() - head.skin_vertices();
  const double chin = face.neutral().col(1).minCoeff();
  for (const auto& [edge, n] : uses) {
    if (uses.count({edge.second, edge.first})) continue;
    const int v = edge.first;
    if (v < nv) {  // a cut's edge or corner
      const bool mouth = std::abs(t.samples[v].v - DomainCuts::kMouthV) < 1e-12;
      (mouth ? mouth_border : eye_border)++;
    } else {
      ++other_border;
      EXPECT_GE(v, skin_first) << "border edge at vertex " << v;
      EXPECT_LT(m.positions(v, 1), chin - 30) << "border edge at vertex " << v;
    }
  }
  for (int v = 0; v < nv; ++v) {
    const SurfaceSample& s = t.samples[v];
    if (s.side != 0 && std::abs(s.v - DomainCuts::kMouthV) < 1e-12)
      mouth_columns[s.u].push_back(v);
  }
  EXPECT_EQ(mouth_border, 0);
  EXPECT_GT(eye_border, 10);
  EXPECT_GT(other_border, 30);  // the neck's cut
  double widest = 0;
  for (const auto& [u, column] : mouth_columns) {
    ASSERT_EQ(column.size(), 2u);
    if (std::abs(u - 0.5) > 0.5 * DomainCuts::kMouthHalfU) continue;
    widest = std::max(
        widest,
        (m.positions.row(column[0]) - m.positions.row(column[1])).norm());
  }
  std::printf("lips apart by at most %.3f mm in the middle half\n", widest);
  EXPECT_LE(widest, 0.5);
  // A head's size: about 22-26 cm from the neck's cut to the crown and 17-22
  // cm from the nose to the back of the head.
  const Eigen::RowVector3d size =
      m.positions.colwise().maxCoeff() - m.positions.colwise().minCoeff();
  std::printf("head %.0f x %.0f x %.0f mm, %d skin vertices\n", size[0],
              size[1], size[2], head.skin_vertices());
  EXPECT_GT(size[1], 220);
  EXPECT_LT(size[1], 320);
  EXPECT_GT(size[2], 170);
  EXPECT_LT(size[2], 240);

  // Posing: jawOpen parts the lips and carries the inner mouth's lower half
  // with them, the skin under the chin goes with the chin and the skin far
  // away holds still; of the parts only the lower teeth move.
  Activations open = Activations::Zero(NumActionUnits());
  open(FindActionUnit("jawOpen")) = 1;
  ASSERT_OK_AND_ASSIGN(const Positions posed, head.Pose(face.Evaluate(open)));
  ASSERT_EQ(posed.rows(), m.num_vertices());
  EXPECT_FALSE(head.Pose(face.neutral().topRows(nv - 1)).ok());
  const int inner_end = nv + head.inner_mouth_vertices();
  double inner_moved = 0;
  for (int v = nv; v < inner_end; ++v)
    inner_moved =
        std::max(inner_moved, (posed.row(v) - m.positions.row(v)).norm());
  EXPECT_GT(inner_moved, 5);
  int parts_moved = 0;
  for (int v = inner_end; v < skin_first; ++v)
    parts_moved += (posed.row(v) - m.positions.row(v)).norm() > 0;
  // Only the lower teeth (4 corners at each of 11 arch points) ride along.
  EXPECT_EQ(parts_moved, 44);
  double chin_drop = 0, under_chin = 0, far_moved = 0;
  for (int v = 0; v < nv; ++v)
    chin_drop = std::max(chin_drop, m.positions(v, 1) - posed(v, 1));
  for (int v = skin_first; v < m.num_vertices(); ++v) {
    const Eigen::RowVector3d x = m.positions.row(v);
    if (x[1] < chin && x[1] > chin - 15 && x[2] > 40)
      under_chin = std::max(under_chin, x[1] - posed(v, 1));
  }
  for (int v : head.still_skin())
    far_moved = std::max(far_moved, (posed.row(v) - m.positions.row(v)).norm());
  std::printf("jawOpen: chin down %.1f mm, skin under it %.1f mm\n", chin_drop,
              under_chin);
  EXPECT_GT(under_chin, 0.4 * chin_drop);
  EXPECT_EQ(far_moved, 0);
  EXPECT_GT(head.still_skin().size(), 100u);
  // No skin face turns over: each keeps its side (normal within 90 degrees
  // of the neutral's).
  int turned = 0;
  for (int f = 0; f < m.faces.num_faces(); ++f) {
    const int32_t* c = m.faces.face(f);
    if (c[0] < skin_first && c[1] < skin_first && c[2] < skin_first) continue;
    const auto normal = [&](const Positions& x) {
      const Eigen::Vector3d a = x.row(c[0]), b = x.row(c[1]), d = x.row(c[2]);
      return Eigen::Vector3d((b - a).cross(d - a));
    };
    turned += normal(m.positions).dot(normal(posed)) <= 0;
  }
  EXPECT_EQ(turned, 0);
}

TEST(ProductionHeadTest, ACraniumAndANeckAsPartsHoldStill) {
  const Tessellation t = ProductionTessellation(Resolution::kLo, 3);
  Identity person = SampleIdentity(11);
  person.lip_gap_scale = 0.1;
  const FaceModel face(person, t.samples);
  ASSERT_OK_AND_ASSIGN(
      const ProductionHead head,
      ProductionHead::Build(t, face.neutral(), {/*joined_skin=*/false}));
  const Mesh& m = head.neutral();
  EXPECT_EQ(head.skin_vertices(), 0);
  // Face with inner mouth, two eyeballs, two rows of teeth, cranium, neck.
  EXPECT_EQ(Components(m), 7);
  Activations open = Activations::Zero(NumActionUnits());
  open(FindActionUnit("jawOpen")) = 1;
  ASSERT_OK_AND_ASSIGN(const Positions posed, head.Pose(face.Evaluate(open)));
  const int inner_end = head.face_vertices() + head.inner_mouth_vertices();
  int parts_moved = 0;
  for (int v = inner_end; v < m.num_vertices(); ++v)
    parts_moved += (posed.row(v) - m.positions.row(v)).norm() > 0;
  EXPECT_EQ(parts_moved, 44);  // the lower teeth only
}

TEST(ProductionHeadTest,
     TheWorldsProductionCasesAreHeadsInTheirOwnUnitsAndPose) {
  WorldOptions o;
  o.subjects = 8;
  o.heldout = 3;
  o.expressions = 2;
  o.sequences = 0;
  const World world(o);
  int cases = 0;
  for (int c = 0; c < static_cast<int>(world.eval_cases().size()); ++c) {
    const EvalCaseSpec& spec = world.eval_cases()[c];
    if (!spec.production) continue;
    ++cases;
    EXPECT_EQ(spec.kind, "production");
    EXPECT_EQ(spec.name, spec.subject + "_production");
    ASSERT_OK_AND_ASSIGN(const EvalCaseResult r, world.GenerateEvalCase(c));
    EXPECT_TRUE(r.unit_mm == 10 || r.unit_mm == 1000) << r.unit_mm;
    ASSERT_GT(r.scored_vertices, 1100);
    ASSERT_EQ(r.ground_truth.size(), spec.frames.size());
    // In its own units: a head of 15-30 cm; posed: standing height.
    const Positions mm = r.target_neutral.positions * r.unit_mm;
    const Eigen::RowVector3d size =
        mm.colwise().maxCoeff() - mm.colwise().minCoeff();
    EXPECT_GT(size.maxCoeff(), 150);
    EXPECT_LT(size.maxCoeff(), 400);
    EXPECT_GT(mm.col(1).mean(), 1200);
    // The ground truth is the world's own face of that person: rigidly the
    // same distances as a FaceModel of them on the target's samples gives.
    const int nv = r.scored_vertices;
    const int unit = FindActionUnit("jawOpen");
    const Positions opened = r.ground_truth[unit] * r.unit_mm;
    double chin_drop = 0;
    for (int v = 0; v < nv; ++v)
      chin_drop = std::max(chin_drop, (opened.row(v) - mm.row(v)).norm());
    EXPECT_GT(chin_drop, 10);
  }
  EXPECT_EQ(cases, 3);
}

}  // namespace
}  // namespace nfdt::synth
