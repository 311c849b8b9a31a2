// How a target's skin beyond the template's face moves
// (CorrespondenceOptions::smooth_extension): on the template's face with a
// skirt of skin around it, and on the ICT FaceKit head (../shared, skipped
// when absent), jawOpen carries the skin under the chin down with the jaw
// and lets it die out without folding, where the fade of the closest
// points' motion folds it.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <utility>
#include <vector>

#include "Eigen/Geometry"
#include "core/geometry/correspondence.h"
#include "core/geometry/delta_transfer.h"
#include "gtest/gtest.h"
#include "tests/geometry/shared_heads.h"
#include "tests/testing/status_matchers.h"

namespace nfdt {
namespace {

// `face` with skin hanging from its lowest border (the jaw's lower edge,
// within 0.5 mm of the lowest point): `rings` rows of quads straight down,
// `step_mm` apart, that the template does not cover. The face's vertices
// keep their indices; row r (1..rings) vertex k follows at n + (r-1) m + k,
// below (*edge)[k], m = edge->size().
Mesh WithNeckCurtain(const Mesh& face, int rings, double step_mm,
                     std::vector<int>* edge) {
  const int n = face.num_vertices();
  const EdgeList edges = Edges(face.faces);
  std::map<std::pair<int, int>, int> uses;
  for (size_t e = 0; e < edges.edges.size(); ++e)
    uses[edges.edges[e]] = edges.uses[e];
  // Directed border edges as the faces run them.
  std::vector<int> next(n, -1);
  for (int f = 0; f < face.faces.num_faces(); ++f) {
    const int32_t* c = face.faces.face(f);
    const int k = face.faces.arity(f);
    for (int i = 0; i < k; ++i) {
      const int a = c[i], b = c[(i + 1) % k];
      if (uses[{std::min(a, b), std::max(a, b)}] == 1) next[a] = b;
    }
  }
  const double bottom = face.positions.col(1).minCoeff();
  const auto low = [&](int v) {
    return v >= 0 && face.positions(v, 1) < bottom + 0.5;
  };
  // The run of low border vertices, in the faces' direction.
  int start = -1;
  for (int v = 0; v < n && start < 0; ++v) {
    if (next[v] < 0 || !low(v)) continue;
    int back = -1;  // a low border vertex whose next is v
    for (int u = 0; u < n; ++u)
      if (next[u] == v) back = u;
    if (!low(back)) start = v;
  }
  edge->clear();
  for (int v = start; low(v) && edge->size() < static_cast<size_t>(n);
       v = next[v])
    edge->push_back(v);
  const int m = static_cast<int>(edge->size());
  Mesh out = face;
  out.uvs.resize(0, 2);
  out.uv_corners.clear();
  out.positions.conservativeResize(n + rings * m, 3);
  const auto at = [&](int r, int k) {
    return r == 0 ? (*edge)[k] : n + (r - 1) * m + k;
  };
  for (int r = 1; r <= rings; ++r)
    for (int k = 0; k < m; ++k)
      out.positions.row(at(r, k)) = face.positions.row((*edge)[k]) +
                                    Eigen::RowVector3d(0, -r * step_mm, 0);
  for (int r = 0; r < rings; ++r)
    for (int k = 0; k + 1 < m; ++k)  // edge[k] -> edge[k+1] is a face's edge
      out.faces.Add({at(r, k + 1), at(r, k), at(r + 1, k), at(r + 1, k + 1)});
  return out;
}

// The largest change of the angle between neighbouring triangles' normals
// (degrees), shape against neutral, over the edges with a corner in
// `vertices`.
double LargestBend(const Mesh& neutral, const Positions& shape,
                   const std::vector<int>& vertices) {
  const Triangles t = Triangulate(neutral.faces);
  std::vector<bool> in(neutral.num_vertices(), false);
  for (int v : vertices) in[v] = true;
  std::map<std::pair<int, int>, std::vector<int>> sides;
  for (int f = 0; f < t.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = t(f, k), b = t(f, (k + 1) % 3);
      if (in[a] || in[b]) sides[{std::min(a, b), std::max(a, b)}].push_back(f);
    }
  const auto normal = [&](const Positions& p, int f) {
    const Eigen::RowVector3d e1 = p.row(t(f, 1)) - p.row(t(f, 0));
    const Eigen::RowVector3d e2 = p.row(t(f, 2)) - p.row(t(f, 0));
    return Eigen::RowVector3d(e1.cross(e2).normalized());
  };
  const auto angle = [&](const Positions& p, int f, int g) {
    return std::acos(std::clamp(normal(p, f).dot(normal(p, g)), -1.0, 1.0)) *
           180 / M_PI;
  };
  const auto area = [&](const Positions& p, int f) {
    return (p.row(t(f, 1)) - p.row(t(f, 0)))
        .cross(p.row(t(f, 2)) - p.row(t(f, 0)))
        .norm();
  };
  double largest = 0;
  for (const auto& [edge, f] : sides) {
    if (f.size() != 2) continue;
    if (!(area(neutral.positions, f[0]) > 0 &&
          area(neutral.positions, f[1]) > 0))
      continue;
    largest = std::max(largest, std::abs(angle(shape, f[0], f[1]) -
                                         angle(neutral.positions, f[0], f[1])));
  }
  return largest;
}

struct Carried {
  Correspondence correspondence;
  Positions shape;  // #Vtarget by 3, target units
};

// The template's `name` carried onto `target` by delta transfer through
// the correspondence, with the extension or the fade.
std::optional<Carried> Carry(const Rig& rig, const Mesh& target,
                             const std::string& name, bool smooth,
                             CorrespondenceOptions options = {}) {
  options.smooth_extension = smooth;
  CorrespondenceSummary summary;
  absl::StatusOr<Correspondence> c =
      ComputeCorrespondence(rig.neutral, target, options, &summary);
  EXPECT_OK(c.status());
  if (!c.ok()) return std::nullopt;
  std::printf("%s\n", summary.BriefReport().c_str());
  absl::StatusOr<std::vector<Positions>> moved = DeltaTransfer(
      *c, rig.neutral.positions, {rig.shapes[rig.FindShape(name)].positions},
      target.positions);
  EXPECT_OK(moved.status());
  if (!moved.ok()) return std::nullopt;
  return Carried{*std::move(c), std::move((*moved)[0])};
}

// The template's face with 8 rows of skin hanging from the jaw's lower edge,
// 8 mm apart (the neck the template does not cover): the rows are moved by
// the extension (but the first row at the ends, within 5 mm of the mask's
// sides), the last (64 mm down, a border past zero_coverage_mm) is
// still, and jawOpen carries the skin down with the jaw: the first row moves
// with the jaw's edge, and the skin bends by less than half as much as with
// the fade.
TEST(BeyondTheFaceTest, SkinBelowTheTemplatesJawFollowsItWithoutAFold) {
  const Rig rig = testing::Faces().TemplateRig();
  const int n = rig.neutral.num_vertices();
  const int rows = 8;
  std::vector<int> edge;
  const Mesh target = WithNeckCurtain(rig.neutral, rows, 8.0, &edge);
  const int m = static_cast<int>(edge.size());
  ASSERT_GT(m, 10);
  // The curtain's open sides start at the mask edge's corners, where no
  // head has a border: the fit would pull the template's edge onto them.
  CorrespondenceOptions options;
  options.fitting.border_reach_edges = 0;
  const std::optional<Carried> smooth =
      Carry(rig, target, "jawOpen", true, options);
  const std::optional<Carried> fade =
      Carry(rig, target, "jawOpen", false, options);
  ASSERT_TRUE(smooth && fade);
  EXPECT_GE(smooth->correspondence.extension.free_vertices().size(),
            static_cast<size_t>((rows - 2) * m));
  // The face moves as the template's own jawOpen, both ways.
  const Positions& own = rig.shapes[rig.FindShape("jawOpen")].positions;
  EXPECT_LT((smooth->shape.topRows(n) - own).cwiseAbs().maxCoeff(), 0.05);
  EXPECT_LT((fade->shape.topRows(n) - own).cwiseAbs().maxCoeff(), 0.05);
  const auto moved = [&](const Positions& shape, int v) {
    return (shape.row(v) - target.positions.row(v)).norm();
  };
  double jaw = 0, first = 0, last = 0;
  std::vector<int> curtain;
  for (int k = 0; k < m; ++k) {
    jaw += moved(smooth->shape, edge[k]);
    first += moved(smooth->shape, n + k);
    last += moved(smooth->shape, n + (rows - 1) * m + k);
    for (int r = 1; r <= rows; ++r) curtain.push_back(n + (r - 1) * m + k);
  }
  std::printf(
      "below the jaw's edge (mean of %d): edge %.2f mm, first row "
      "%.2f, last row %.2f\n",
      m, jaw / m, first / m, last / m);
  EXPECT_GT(jaw / m, 5.0);
  EXPECT_GT(first, 0.8 * jaw);
  EXPECT_EQ(last, 0.0);
  const double bend_smooth = LargestBend(target, smooth->shape, curtain);
  const double bend_fade = LargestBend(target, fade->shape, curtain);
  std::printf("largest bend below the jaw: extension %.1f, fade %.1f degrees\n",
              bend_smooth, bend_fade);
  EXPECT_LT(bend_smooth, 0.5 * bend_fade);
}

// On the ICT FaceKit head (a whole head: the template covers its face), the
// skin the extension moves (under the jaw, the neck, behind the ears) bends
// by at most 25 degrees on jawOpen (17.8 measured; the kit's own jawOpen
// bends the same skin by up to 34), where the fade folds it under the chin
// (70.9 degrees measured).
TEST(BeyondTheFaceTest, TheIctNeckFollowsTheJawWithoutAFold) {
  const std::optional<Mesh> head =
      testing::ReadSharedMesh("ict-facekit/generic_neutral_mesh.obj");
  if (!head) {
    if (!HasFailure())
      GTEST_SKIP() << "no ICT FaceKit head under ../shared/data";
    return;
  }
  const Rig rig = testing::Faces().TemplateRig();
  const std::optional<Carried> smooth = Carry(rig, *head, "jawOpen", true);
  const std::optional<Carried> fade = Carry(rig, *head, "jawOpen", false);
  ASSERT_TRUE(smooth && fade);
  // The skin the extension moves (not the followers among its free
  // vertices: the inner mouth and the sockets, whose slivers fold in the
  // kit's own shapes too).
  const Correspondence& c = smooth->correspondence;
  std::vector<int> skin;
  for (int v : c.extension.free_vertices())
    if (c.follows.empty() || c.follows[v] < 0) skin.push_back(v);
  EXPECT_GT(skin.size(), 2000u);
  const double bend_smooth = LargestBend(*head, smooth->shape, skin);
  const double bend_fade = LargestBend(*head, fade->shape, skin);
  std::printf("largest bend beyond the face: extension %.1f, fade %.1f\n",
              bend_smooth, bend_fade);
  EXPECT_LT(bend_smooth, 25.0);
  EXPECT_GT(bend_fade, 45.0);
}

}  // namespace
}  // namespace nfdt
