#include "core/geometry/openings.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <queue>
#include <set>
#include <unordered_map>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/base/parallel.h"
#include "core/base/status_macros.h"
#include "core/geometry/aabb_tree.h"

namespace nfdt {

const char* OpeningName(OpeningKind kind) {
  switch (kind) {
    case OpeningKind::kMouth:
      return "mouth";
    case OpeningKind::kLeftEye:
      return "left eye";
    case OpeningKind::kRightEye:
      return "right eye";
  }
  return "?";
}

int Opening::num_vertices() const {
  if (upper.empty()) return 0;
  std::set<int> all(upper.begin(), upper.end());
  all.insert(lower.begin(), lower.end());
  return static_cast<int>(all.size());
}

absl::Status OpeningOptions::Validate() const {
  if (!(side_radius >= 0) || !(max_offset > 0) || !(min_width_ratio > 0) ||
      !(max_width_ratio >= min_width_ratio) || !(ray_length_mm > 0) ||
      !std::isfinite(max_width_ratio) || !std::isfinite(ray_length_mm) ||
      !(margin_radius >= 0) || !std::isfinite(margin_radius) ||
      !(template_front_tilt >= 0) || !std::isfinite(template_front_tilt)) {
    return absl::InvalidArgumentError(
        "openings: need side_radius >= 0, max_offset > 0, 0 < "
        "min_width_ratio <= max_width_ratio, ray_length_mm > 0 (finite), "
        "margin_radius >= 0 (finite) and template_front_tilt >= 0 (finite)");
  }
  return absl::OkStatus();
}

namespace {

// Closed vertex loops bounding the faces `faces` (border half-edges walked
// head to tail). A vertex where two loops touch is left by its first unused
// outgoing edge, so touching loops may come out as one.
std::vector<std::vector<int>> BorderLoops(const PolygonFaces& faces) {
  std::map<std::pair<int, int>, int> uses;
  for (int f = 0; f < faces.num_faces(); ++f) {
    const int32_t* c = faces.face(f);
    const int k = faces.arity(f);
    for (int i = 0; i < k; ++i) {
      const int a = c[i], b = c[(i + 1) % k];
      ++uses[{std::min(a, b), std::max(a, b)}];
    }
  }
  std::multimap<int, int> next;  // border half-edge a -> b
  for (int f = 0; f < faces.num_faces(); ++f) {
    const int32_t* c = faces.face(f);
    const int k = faces.arity(f);
    for (int i = 0; i < k; ++i) {
      const int a = c[i], b = c[(i + 1) % k];
      if (uses[{std::min(a, b), std::max(a, b)}] == 1) next.emplace(a, b);
    }
  }
  std::vector<std::vector<int>> loops;
  while (!next.empty()) {
    auto it = next.begin();
    const int start = it->first;
    std::vector<int> loop;
    int at = start;
    while (true) {
      auto e = next.find(at);
      if (e == next.end()) break;
      loop.push_back(at);
      at = e->second;
      next.erase(e);
      if (at == start) break;
    }
    if (loop.size() >= 3) loops.push_back(std::move(loop));
  }
  return loops;
}

struct LoopShape {
  Eigen::RowVector3d centroid = Eigen::RowVector3d::Zero();
  double width = 0;  // x extent
  double length = 0;
};

LoopShape ShapeOf(const Positions& p, const std::vector<int>& loop) {
  LoopShape s;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (size_t i = 0; i < loop.size(); ++i) {
    s.centroid += p.row(loop[i]);
    lo = std::min(lo, p(loop[i], 0));
    hi = std::max(hi, p(loop[i], 0));
    s.length += (p.row(loop[i]) - p.row(loop[(i + 1) % loop.size()])).norm();
  }
  s.centroid /= static_cast<double>(loop.size());
  s.width = hi - lo;
  return s;
}

// Splits a closed loop at its extreme-x vertices into the upper and lower
// sides, both from the low-x corner to the high-x corner.
void SplitLoop(const Positions& p, const std::vector<int>& loop, Opening* out) {
  const int n = static_cast<int>(loop.size());
  int lo = 0, hi = 0;
  for (int i = 1; i < n; ++i) {
    if (p(loop[i], 0) < p(loop[lo], 0)) lo = i;
    if (p(loop[i], 0) > p(loop[hi], 0)) hi = i;
  }
  std::vector<int> a, b;  // lo -> hi forwards, and lo -> hi backwards
  for (int i = lo;; i = (i + 1) % n) {
    a.push_back(loop[i]);
    if (i == hi) break;
  }
  for (int i = lo;; i = (i + n - 1) % n) {
    b.push_back(loop[i]);
    if (i == hi) break;
  }
  auto mean_y = [&](const std::vector<int>& side) {
    double y = 0;
    for (int v : side) y += p(v, 1);
    return y / side.size();
  };
  if (mean_y(a) >= mean_y(b)) {
    out->upper = std::move(a);
    out->lower = std::move(b);
  } else {
    out->upper = std::move(b);
    out->lower = std::move(a);
  }
}

// Side labels: multi-source Dijkstra along the edges of `faces` from every
// found opening's line, up to side_radius times the template opening's
// width; the corners seed no side. `distance` gets each vertex's distance
// along the surface from the nearest line (infinity beyond the radius) and
// `source` the line vertex (or corner) it is nearest (-1 beyond).
std::vector<int> SideLabels(const Positions& p, const PolygonFaces& faces,
                            const std::vector<Opening>& openings,
                            const std::vector<double>& radius,
                            std::vector<double>* distance,
                            std::vector<int>* source) {
  const int n = static_cast<int>(p.rows());
  source->assign(n, -1);
  const std::vector<std::vector<int>> nbr = VertexNeighbours(n, faces);
  std::vector<int> side(n, 0);
  std::vector<double>& dist = *distance;
  dist.assign(n, std::numeric_limits<double>::infinity());
  std::vector<double> reach(n, 0);
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  for (size_t k = 0; k < openings.size(); ++k) {
    const Opening& o = openings[k];
    if (!o.found()) continue;
    // The corners seed "neither side": what lies nearer a corner than the
    // rest of the line (the skin beyond the corners) has no side.
    for (int corner : {o.upper.front(), o.upper.back()}) {
      dist[corner] = 0;
      side[corner] = 0;
      reach[corner] = radius[k];
      (*source)[corner] = corner;
      queue.push({0.0, corner});
    }
    for (int s = 0; s < 2; ++s) {
      const std::vector<int>& line = s == 0 ? o.upper : o.lower;
      for (size_t i = 1; i + 1 < line.size(); ++i) {
        const int v = line[i];
        if (dist[v] == 0) continue;
        dist[v] = 0;
        side[v] = static_cast<int>(2 * k + 1 + s);
        reach[v] = radius[k];
        (*source)[v] = v;
        queue.push({0.0, v});
      }
    }
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > dist[v]) continue;
    for (int w : nbr[v]) {
      const double dw = d + (p.row(v) - p.row(w)).norm();
      if (dw < dist[w] && dw <= reach[v]) {
        dist[w] = dw;
        side[w] = side[v];
        reach[w] = reach[v];
        (*source)[w] = (*source)[v];
        queue.push({dw, w});
      }
    }
  }
  return side;
}

// Openings::margins for opening number k (see there): `side` and `dist`
// from SideLabels, `radius` the search radius along the surface. The mouth
// keeps its line (closed lips meet at their front edges).
Opening FrontEdges(const Positions& p, const Opening& o, int k,
                   const std::vector<int>& side,
                   const std::vector<double>& dist,
                   const std::vector<int>& source, double radius) {
  if (!o.found() || o.kind == OpeningKind::kMouth) return o;
  const Eigen::RowVector3d mean = OpeningSpans(p, o).colwise().mean();
  if (!(mean.norm() > 0)) return o;
  const Eigen::RowVector3d across = mean / mean.norm();  // lower to upper
  Opening out = o;
  for (int s = 0; s < 2; ++s) {
    const std::vector<int>& line = s == 0 ? o.upper : o.lower;
    const int label = 2 * k + 1 + s;
    // How far a vertex lies across towards the other side.
    const double sign = s == 0 ? -1.0 : 1.0;
    const auto towards = [&](int v) { return sign * p.row(v).dot(across); };
    std::vector<int> best(line.begin(), line.end());
    std::unordered_map<int, size_t> index;
    for (size_t i = 1; i + 1 < line.size(); ++i) index[line[i]] = i;
    for (int v = 0; v < static_cast<int>(p.rows()); ++v) {
      if (side[v] != label || !(dist[v] <= radius)) continue;
      const auto it = index.find(source[v]);
      if (it == index.end()) continue;
      if (towards(v) > towards(best[it->second])) best[it->second] = v;
    }
    // Where some of the line lies behind a front edge, a line vertex whose
    // own column offers nothing further across (the front edge passes it
    // by, fed from its neighbours' columns) is left out.
    bool any_moved = false;
    for (size_t i = 1; i + 1 < line.size(); ++i)
      any_moved = any_moved || best[i] != line[i];
    std::vector<int>& edge = s == 0 ? out.upper : out.lower;
    edge.clear();
    for (size_t i = 0; i < best.size(); ++i) {
      const bool corner = i == 0 || i + 1 == best.size();
      if (any_moved && !corner && best[i] == line[i]) continue;
      if (edge.empty() || edge.back() != best[i]) edge.push_back(best[i]);
    }
  }
  return out;
}

// The visible skin of a mesh (`p` #V by 3 mm, `faces`): faces of the used
// parts (`use`, #V flags, empty: all) whose corners all see out along their
// normal, the largest connected piece of them. A corner is hidden when its
// normal ray (OpeningOptions::ray_length_mm) meets a used part or a closed
// part (no border: an eyeball, a tooth); open sheets (lashes, tear films) do
// not hide skin. With `borders_visible` a vertex on the mesh's border counts
// as seeing out (a face mask's lip and lid edges, whose rays may graze the
// facing lip). With `front_tilt` > 0 a vertex whose normal ray is stopped
// also sees out when a second ray, its normal plus front_tilt times the
// front (+z), escapes (OpeningOptions::template_front_tilt). `skin` gets #V
// flags of the piece's corners.
PolygonFaces VisibleSkin(const Positions& p, const PolygonFaces& faces,
                         const std::vector<bool>& use, bool borders_visible,
                         double front_tilt, const OpeningOptions& options,
                         std::vector<bool>* skin_flags) {
  const int n = static_cast<int>(p.rows());
  auto used = [&](int v) { return use.empty() || use[v]; };
  int num_parts = 0;
  const std::vector<int> part = ConnectedComponents(n, faces, &num_parts);
  const EdgeList edges = Edges(faces);
  std::vector<bool> open_part(num_parts, false), on_border(n, false);
  for (size_t e = 0; e < edges.edges.size(); ++e) {
    if (edges.uses[e] != 1) continue;
    open_part[part[edges.edges[e].first]] = true;
    on_border[edges.edges[e].first] = on_border[edges.edges[e].second] = true;
  }
  const Triangles triangles = Triangulate(faces);
  Triangles occluders(triangles.rows(), 3);
  int count = 0;
  for (int t = 0; t < triangles.rows(); ++t) {
    const int v = triangles(t, 0);
    if (used(v) || !open_part[part[v]])
      occluders.row(count++) = triangles.row(t);
  }
  occluders.conservativeResize(count, 3);
  TriangleAabbTree tree;
  tree.Build(p, occluders);
  const Positions normals = VertexNormals(p, triangles);
  std::vector<char> visible(n, 0);
  ParallelFor(0, n, [&](int v) {
    if (!used(v)) return;
    if (borders_visible && on_border[v]) {
      visible[v] = 1;
      return;
    }
    const Eigen::Vector3d nv = normals.row(v).transpose();
    if (nv.squaredNorm() == 0) return;
    const Eigen::Vector3d origin = p.row(v).transpose() + 0.02 * nv;
    visible[v] = !tree.RayHits(origin, nv, options.ray_length_mm);
    if (!visible[v] && front_tilt > 0) {
      const Eigen::Vector3d d =
          nv.normalized() + front_tilt * Eigen::Vector3d::UnitZ();
      if (d.squaredNorm() > 1e-6)
        visible[v] =
            !tree.RayHits(origin, d.normalized(), options.ray_length_mm);
    }
  });
  PolygonFaces skin;
  for (int f = 0; f < faces.num_faces(); ++f) {
    const int32_t* c = faces.face(f);
    bool all = true;
    for (int i = 0; i < faces.arity(f) && all; ++i)
      all = used(c[i]) && visible[c[i]];
    if (all) skin.Add(c, faces.arity(f));
  }
  int pieces = 0;
  const std::vector<int> piece = ConnectedComponents(n, skin, &pieces);
  std::vector<int> piece_faces(pieces, 0);
  for (int f = 0; f < skin.num_faces(); ++f)
    ++piece_faces[piece[skin.face(f)[0]]];
  PolygonFaces main_skin;
  skin_flags->assign(n, false);
  if (pieces == 0) return main_skin;
  const int largest = static_cast<int>(
      std::max_element(piece_faces.begin(), piece_faces.end()) -
      piece_faces.begin());
  for (int f = 0; f < skin.num_faces(); ++f)
    if (piece[skin.face(f)[0]] == largest)
      main_skin.Add(skin.face(f), skin.arity(f));
  for (int32_t v : main_skin.corners) (*skin_flags)[v] = true;
  return main_skin;
}

// The mesh's border edges (vertex pairs, smaller first).
std::set<std::pair<int, int>> MeshBorder(const PolygonFaces& faces) {
  const EdgeList edges = Edges(faces);
  std::set<std::pair<int, int>> border;
  for (size_t e = 0; e < edges.edges.size(); ++e)
    if (edges.uses[e] == 1) border.insert(edges.edges[e]);
  return border;
}

// A loop of the visible skin is a border loop of the mesh when at least
// half its edges are on the mesh's border, else a contact line.
OpeningSource SourceOf(const std::vector<int>& loop,
                       const std::set<std::pair<int, int>>& mesh_border) {
  int on_border = 0;
  for (size_t i = 0; i < loop.size(); ++i) {
    const int a = loop[i], b = loop[(i + 1) % loop.size()];
    on_border += mesh_border.count({std::min(a, b), std::max(a, b)});
  }
  return 2 * on_border >= static_cast<int>(loop.size())
             ? OpeningSource::kBorderLoop
             : OpeningSource::kContactLine;
}

}  // namespace

absl::StatusOr<Openings> FindTemplateOpenings(const Mesh& template_neutral,
                                              const OpeningOptions& options) {
  NFDT_RETURN_IF_ERROR(options.Validate());
  if (absl::Status s = template_neutral.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("template neutral: ", s.message()));
  }
  const Positions& p = template_neutral.positions;
  Openings out;
  out.side.assign(template_neutral.num_vertices(), 0);
  const std::vector<std::vector<int>> loops =
      BorderLoops(VisibleSkin(p, template_neutral.faces, {},
                              /*borders_visible=*/true,
                              options.template_front_tilt, options, &out.skin));
  if (loops.size() < 2) return out;
  const std::set<std::pair<int, int>> mesh_border =
      MeshBorder(template_neutral.faces);
  std::vector<LoopShape> shapes;
  for (const auto& l : loops) shapes.push_back(ShapeOf(p, l));
  int outer = 0;
  for (size_t i = 1; i < loops.size(); ++i)
    if (shapes[i].length > shapes[outer].length) outer = static_cast<int>(i);
  std::vector<int> inner;
  for (size_t i = 0; i < loops.size(); ++i)
    if (static_cast<int>(i) != outer) inner.push_back(static_cast<int>(i));
  // The mouth: the lowest inner loop.
  std::sort(inner.begin(), inner.end(), [&](int a, int b) {
    return shapes[a].centroid[1] < shapes[b].centroid[1];
  });
  const int mouth = inner.front();
  inner.erase(inner.begin());
  std::sort(inner.begin(), inner.end(),
            [&](int a, int b) { return shapes[a].width > shapes[b].width; });
  if (inner.size() > 2) inner.resize(2);
  std::vector<int> chosen = {mouth};
  chosen.insert(chosen.end(), inner.begin(), inner.end());
  std::vector<double> radius;
  for (size_t c = 0; c < chosen.size(); ++c) {
    Opening o;
    o.source = SourceOf(loops[chosen[c]], mesh_border);
    o.kind = c == 0                              ? OpeningKind::kMouth
             : shapes[chosen[c]].centroid[0] > 0 ? OpeningKind::kLeftEye
                                                 : OpeningKind::kRightEye;
    SplitLoop(p, loops[chosen[c]], &o);
    radius.push_back(options.side_radius * shapes[chosen[c]].width);
    out.openings.push_back(std::move(o));
  }
  std::vector<double> dist;
  std::vector<int> source;
  out.side = SideLabels(p, template_neutral.faces, out.openings, radius, &dist,
                        &source);
  // The template's loops have no thickness: they are their front edges.
  out.margins = out.openings;
  return out;
}

absl::StatusOr<Openings> FindTargetOpenings(const Openings& template_openings,
                                            const Mesh& template_neutral,
                                            const Positions& aligned,
                                            const PolygonFaces& faces,
                                            const std::vector<bool>& use,
                                            const OpeningOptions& options) {
  NFDT_RETURN_IF_ERROR(options.Validate());
  const int n = static_cast<int>(aligned.rows());
  if (!use.empty() && static_cast<int>(use.size()) != n) {
    return absl::InvalidArgumentError(
        absl::StrCat("openings: ", use.size(), " flags for ", n, " vertices"));
  }
  Mesh check;
  check.positions = aligned;
  check.faces = faces;
  if (absl::Status s = check.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("target neutral: ", s.message()));
  }
  Openings out;
  out.side.assign(n, 0);
  for (const Opening& t : template_openings.openings) {
    Opening o;
    o.kind = t.kind;
    out.openings.push_back(o);
  }
  if (template_openings.openings.empty()) return out;
  auto used = [&](int v) { return use.empty() || use[v]; };
  const PolygonFaces main_skin =
      VisibleSkin(aligned, faces, use, /*borders_visible=*/false,
                  /*front_tilt=*/0, options, &out.skin);
  std::vector<std::vector<int>> loops = BorderLoops(main_skin);
  std::vector<LoopShape> shapes;
  for (const auto& l : loops) shapes.push_back(ShapeOf(aligned, l));
  const std::set<std::pair<int, int>> mesh_border = MeshBorder(faces);

  std::vector<bool> taken(loops.size(), false);
  std::vector<double> radius, widths;
  for (size_t k = 0; k < template_openings.openings.size(); ++k) {
    const Opening& t = template_openings.openings[k];
    std::vector<int> tloop = t.upper;
    tloop.insert(tloop.end(), t.lower.rbegin() + 1, t.lower.rend() - 1);
    const LoopShape ts = ShapeOf(template_neutral.positions, tloop);
    radius.push_back(options.side_radius * ts.width);
    widths.push_back(ts.width);
    int best = -1;
    double best_d = std::numeric_limits<double>::infinity();
    for (size_t l = 0; l < loops.size(); ++l) {
      if (taken[l]) continue;
      const double d = (shapes[l].centroid - ts.centroid).norm();
      const double ratio = shapes[l].width / std::max(ts.width, 1e-12);
      if (d <= options.max_offset * ts.width &&
          ratio >= options.min_width_ratio &&
          ratio <= options.max_width_ratio && d < best_d) {
        best = static_cast<int>(l);
        best_d = d;
      }
    }
    if (best < 0) continue;
    taken[best] = true;
    Opening& o = out.openings[k];
    const std::vector<int>& loop = loops[best];
    o.source = SourceOf(loop, mesh_border);
    SplitLoop(aligned, loop, &o);
  }
  PolygonFaces used_faces;
  for (int f = 0; f < faces.num_faces(); ++f)
    if (used(faces.face(f)[0])) used_faces.Add(faces.face(f), faces.arity(f));
  std::vector<double> dist;
  std::vector<int> source;
  out.side =
      SideLabels(aligned, used_faces, out.openings, radius, &dist, &source);
  for (size_t k = 0; k < out.openings.size(); ++k) {
    out.margins.push_back(
        FrontEdges(aligned, out.openings[k], static_cast<int>(k), out.side,
                   dist, source, options.margin_radius * widths[k]));
  }
  return out;
}

std::string OpeningsReport(const Openings& template_openings,
                           const Openings& target_openings) {
  if (template_openings.openings.empty())
    return "openings: none on the template";
  std::vector<std::string> parts, missing;
  for (size_t k = 0; k < template_openings.openings.size(); ++k) {
    const OpeningKind kind = template_openings.openings[k].kind;
    const Opening* o = k < target_openings.openings.size()
                           ? &target_openings.openings[k]
                           : nullptr;
    if (o == nullptr || !o->found()) {
      missing.push_back(OpeningName(kind));
      continue;
    }
    parts.push_back(absl::StrFormat("%s: %s, %d vertices", OpeningName(kind),
                                    o->source == OpeningSource::kContactLine
                                        ? "contact line"
                                        : "border loop",
                                    o->num_vertices()));
  }
  std::string report = absl::StrCat(
      "openings: ", parts.empty() ? "none found" : absl::StrJoin(parts, ", "));
  if (!missing.empty()) {
    absl::StrAppend(&report, "; warning: no ", absl::StrJoin(missing, ", no "),
                    " found on the target (closest points only there)");
  }
  return report;
}

Positions PointsAcrossLine(const Positions& positions,
                           const std::vector<int>& line,
                           const Eigen::RowVector3d& from,
                           const Eigen::RowVector3d& to,
                           const std::vector<double>& s) {
  Positions out = Positions::Zero(static_cast<Eigen::Index>(s.size()), 3);
  if (line.empty()) return out;
  const Eigen::RowVector3d axis = to - from;
  const double len2 = std::max(axis.squaredNorm(), 1e-300);
  std::vector<double> p(line.size());
  for (size_t i = 0; i < line.size(); ++i)
    p[i] = (positions.row(line[i]) - from).dot(axis) / len2;
  for (size_t k = 0; k < s.size(); ++k) {
    out.row(static_cast<Eigen::Index>(k)) = positions.row(line.back());
    for (size_t i = 1; i < line.size(); ++i) {
      const double a = p[i - 1], b = p[i];
      if ((a - s[k]) * (b - s[k]) > 0) continue;
      const double w = b != a ? (s[k] - a) / (b - a) : 0.0;
      out.row(static_cast<Eigen::Index>(k)) =
          (1 - w) * positions.row(line[i - 1]) + w * positions.row(line[i]);
      break;
    }
  }
  return out;
}

Positions OpeningSpans(const Positions& positions, const Opening& opening) {
  if (!opening.found()) return {};
  std::vector<double> s;
  for (int k = 0; k <= 12; ++k) s.push_back(0.2 + 0.6 * k / 12.0);
  const Eigen::RowVector3d from = positions.row(opening.upper.front());
  const Eigen::RowVector3d to = positions.row(opening.upper.back());
  return (PointsAcrossLine(positions, opening.upper, from, to, s) -
          PointsAcrossLine(positions, opening.lower, from, to, s));
}

Eigen::VectorXd OpeningGaps(const Positions& positions,
                            const Opening& opening) {
  if (!opening.found()) return {};
  return OpeningSpans(positions, opening).rowwise().norm();
}

}  // namespace nfdt
