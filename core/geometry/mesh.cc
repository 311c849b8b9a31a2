#include "core/geometry/mesh.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <unordered_set>

#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "core/base/hash.h"

namespace nfdt {

void PolygonFaces::Add(std::initializer_list<int32_t> face) {
  corners.insert(corners.end(), face.begin(), face.end());
  offsets.push_back(static_cast<int32_t>(corners.size()));
}

void PolygonFaces::Add(const int32_t* face, int count) {
  corners.insert(corners.end(), face, face + count);
  offsets.push_back(static_cast<int32_t>(corners.size()));
}

std::pair<int, int> FindNonFinite(const Positions& positions) {
  for (int v = 0; v < positions.rows(); ++v) {
    for (int a = 0; a < 3; ++a) {
      if (!std::isfinite(positions(v, a))) return {v, a};
    }
  }
  return {-1, -1};
}

namespace {

absl::Status ValidateCornerIndices(const std::vector<int32_t>& indices,
                                   int corner_count, int array_size,
                                   const char* what) {
  if (indices.empty()) return absl::OkStatus();
  if (static_cast<int>(indices.size()) != corner_count) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": ", indices.size(), " corner indices for ",
                     corner_count, " face corners"));
  }
  for (size_t i = 0; i < indices.size(); ++i) {
    if (indices[i] < 0 || indices[i] >= array_size) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": corner ", i, " index ", indices[i],
                       " out of range [0, ", array_size, ")"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status Mesh::Validate() const {
  if (positions.rows() == 0) {
    return absl::InvalidArgumentError("mesh has no vertices");
  }
  auto [bad_v, bad_a] = FindNonFinite(positions);
  if (bad_v >= 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "vertex ", bad_v, " has a non-finite coordinate ",
        std::string(1, "xyz"[bad_a]), " = ", positions(bad_v, bad_a)));
  }
  if (faces.offsets.empty() || faces.offsets[0] != 0 ||
      faces.offsets.back() != faces.num_corners()) {
    return absl::InvalidArgumentError("face offsets are inconsistent");
  }
  const int nv = num_vertices();
  for (int f = 0; f < faces.num_faces(); ++f) {
    // Offsets rise by at least 3 and stay within the corners: checked
    // before a face's corners are read (a decreasing offset could point
    // past them while the last one still matches).
    if (faces.offsets[f + 1] > faces.num_corners()) {
      return absl::InvalidArgumentError(
          absl::StrCat("face ", f, " ends at corner ", faces.offsets[f + 1],
                       " but there are ", faces.num_corners(), " corners"));
    }
    if (faces.arity(f) < 3) {
      return absl::InvalidArgumentError(absl::StrCat(
          "face ", f, " has ", faces.arity(f), " corners, at least 3 needed"));
    }
    const int32_t* face = faces.face(f);
    for (int c = 0; c < faces.arity(f); ++c) {
      if (face[c] < 0 || face[c] >= nv) {
        return absl::InvalidArgumentError(
            absl::StrCat("face ", f, " refers to vertex ", face[c],
                         " but the mesh has ", nv, " vertices"));
      }
    }
  }
  absl::Status s = ValidateCornerIndices(uv_corners, faces.num_corners(),
                                         static_cast<int>(uvs.rows()), "uv");
  if (!s.ok()) return s;
  return ValidateCornerIndices(normal_corners, faces.num_corners(),
                               static_cast<int>(normals.rows()), "normal");
}

bool Mesh::operator==(const Mesh& o) const {
  auto same = [](const auto& a, const auto& b) {
    return a.rows() == b.rows() && a.cols() == b.cols() &&
           (a.size() == 0 ||
            std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0);
  };
  return same(positions, o.positions) && faces == o.faces && same(uvs, o.uvs) &&
         uv_corners == o.uv_corners && same(normals, o.normals) &&
         normal_corners == o.normal_corners;
}

int Rig::FindShape(const std::string& name) const {
  for (int i = 0; i < num_shapes(); ++i) {
    if (shapes[i].name == name) return i;
  }
  return -1;
}

absl::Status Rig::Validate() const {
  absl::Status s = neutral.Validate();
  if (!s.ok())
    return absl::InvalidArgumentError(absl::StrCat("neutral: ", s.message()));
  std::unordered_set<std::string> names;
  for (const Blendshape& shape : shapes) {
    if (shape.name.empty()) {
      return absl::InvalidArgumentError("a blendshape has an empty name");
    }
    if (!names.insert(shape.name).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("blendshape name '", shape.name, "' appears twice"));
    }
    if (shape.positions.rows() != neutral.num_vertices()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "blendshape '", shape.name, "' has ", shape.positions.rows(),
          " vertices but the neutral has ", neutral.num_vertices()));
    }
    auto [v, a] = FindNonFinite(shape.positions);
    if (v >= 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("blendshape '", shape.name, "' vertex ", v,
                       " has a non-finite coordinate"));
    }
  }
  return absl::OkStatus();
}

Triangles Triangulate(const PolygonFaces& faces,
                      std::vector<int>* source_face) {
  int count = 0;
  for (int f = 0; f < faces.num_faces(); ++f) {
    count += std::max(0, faces.arity(f) - 2);
  }
  Triangles tris(count, 3);
  if (source_face) source_face->assign(count, 0);
  int t = 0;
  for (int f = 0; f < faces.num_faces(); ++f) {
    const int32_t* face = faces.face(f);
    for (int c = 1; c + 1 < faces.arity(f); ++c) {
      tris.row(t) << face[0], face[c], face[c + 1];
      if (source_face) (*source_face)[t] = f;
      ++t;
    }
  }
  return tris;
}

absl::StatusOr<PolygonFaces> RegroupFans(const PolygonFaces& triangles,
                                         const std::vector<uint32_t>& sizes) {
  const int count = triangles.num_faces();
  if (triangles.num_corners() != 3 * count) {
    return absl::InvalidArgumentError(
        "polygon sizes given for faces that are not all triangles");
  }
  int64_t needed = 0;
  for (size_t k = 0; k < sizes.size(); ++k) {
    if (sizes[k] < 3) {
      return absl::InvalidArgumentError(absl::StrCat(
          "polygon ", k, " has ", sizes[k], " corners (at least 3)"));
    }
    needed += sizes[k] - 2;
  }
  if (needed != count) {
    return absl::InvalidArgumentError(
        absl::StrCat("the ", sizes.size(), " polygon sizes make ", needed,
                     " triangles, the mesh has ", count));
  }
  PolygonFaces polygons;
  polygons.corners.reserve(static_cast<size_t>(count) + 2 * sizes.size());
  polygons.offsets.reserve(sizes.size() + 1);
  int t = 0;
  for (size_t k = 0; k < sizes.size(); ++k) {
    const int32_t* first = triangles.face(t);
    polygons.corners.insert(polygons.corners.end(), first, first + 3);
    for (uint32_t j = 1; j + 2 < sizes[k]; ++j) {
      const int32_t* next = triangles.face(t + static_cast<int>(j));
      if (next[0] != first[0] || next[1] != polygons.corners.back()) {
        return absl::InvalidArgumentError(
            absl::StrCat("polygon ", k, " (", sizes[k],
                         " corners): its triangles are not a fan from its "
                         "first corner"));
      }
      polygons.corners.push_back(next[2]);
    }
    polygons.offsets.push_back(static_cast<int32_t>(polygons.corners.size()));
    t += static_cast<int>(sizes[k] - 2);
  }
  return polygons;
}

EdgeList Edges(const PolygonFaces& faces) {
  std::vector<std::pair<int, int>> all;
  all.reserve(faces.num_corners());
  for (int f = 0; f < faces.num_faces(); ++f) {
    const int32_t* face = faces.face(f);
    const int arity = faces.arity(f);
    for (int k = 0; k < arity; ++k) {
      const int a = face[k], b = face[(k + 1) % arity];
      if (a != b) all.emplace_back(std::min(a, b), std::max(a, b));
    }
  }
  std::sort(all.begin(), all.end());
  EdgeList out;
  for (size_t i = 0; i < all.size();) {
    size_t j = i;
    while (j < all.size() && all[j] == all[i]) ++j;
    out.edges.push_back(all[i]);
    out.uses.push_back(static_cast<int>(j - i));
    i = j;
  }
  return out;
}

std::vector<bool> BorderVertices(int num_vertices, const EdgeList& edges) {
  std::vector<bool> border(num_vertices, false);
  for (size_t e = 0; e < edges.edges.size(); ++e) {
    if (edges.uses[e] != 1) continue;
    const auto [a, b] = edges.edges[e];
    if (a < num_vertices) border[a] = true;
    if (b < num_vertices) border[b] = true;
  }
  return border;
}

std::vector<std::vector<int>> VertexNeighbours(int num_vertices,
                                               const PolygonFaces& faces) {
  // Edges() lists (low, high) pairs in sorted order, so every list comes out
  // sorted and without repeats.
  std::vector<std::vector<int>> nb(num_vertices);
  for (const auto& [a, b] : Edges(faces).edges) {
    nb[a].push_back(b);
    nb[b].push_back(a);
  }
  return nb;
}

std::vector<int> ConnectedComponents(int num_vertices,
                                     const PolygonFaces& faces, int* count) {
  std::vector<int> parent(num_vertices);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[x] != x) {
      parent[x] = parent[parent[x]];
      x = parent[x];
    }
    return x;
  };
  for (int f = 0; f < faces.num_faces(); ++f) {
    const int32_t* face = faces.face(f);
    for (int c = 1; c < faces.arity(f); ++c) {
      int a = find(face[0]), b = find(face[c]);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  }
  std::vector<int> label(num_vertices, -1), component(num_vertices);
  int next = 0;
  for (int v = 0; v < num_vertices; ++v) {
    int root = find(v);
    if (label[root] < 0) label[root] = next++;
    component[v] = label[root];
  }
  if (count) *count = next;
  return component;
}

Positions VertexNormals(const Positions& positions,
                        const Triangles& triangles) {
  Positions normals = Positions::Zero(positions.rows(), 3);
  for (int t = 0; t < triangles.rows(); ++t) {
    const int a = triangles(t, 0), b = triangles(t, 1), c = triangles(t, 2);
    Eigen::RowVector3d n = (positions.row(b) - positions.row(a))
                               .cross(positions.row(c) - positions.row(a));
    normals.row(a) += n;
    normals.row(b) += n;
    normals.row(c) += n;
  }
  for (int v = 0; v < normals.rows(); ++v) {
    double len = normals.row(v).norm();
    if (len > 0) normals.row(v) /= len;
  }
  return normals;
}

Bounds ComputeBounds(const Positions& positions) {
  Bounds b;
  if (positions.rows() == 0) return b;
  b.min = positions.colwise().minCoeff();
  b.max = positions.colwise().maxCoeff();
  return b;
}

uint64_t TopologyHash(int num_vertices, const PolygonFaces& faces) {
  Hasher h;
  h.Add("nfdt-topology-v1");
  h.AddValue<int64_t>(num_vertices);
  h.AddValue<int64_t>(faces.num_faces());
  h.Add(faces.offsets.data(), faces.offsets.size() * sizeof(int32_t));
  h.Add(faces.corners.data(), faces.corners.size() * sizeof(int32_t));
  return h.digest();
}

uint64_t PositionsHash(const Positions& positions) {
  Hasher h;
  h.Add("nfdt-positions-v1");
  h.AddValue<int64_t>(positions.rows());
  h.Add(positions.data(), sizeof(double) * positions.size());
  return h.digest();
}

uint64_t ContentHash(const Mesh& mesh) {
  Hasher h;
  h.AddValue(TopologyHash(mesh.num_vertices(), mesh.faces));
  h.AddValue(PositionsHash(mesh.positions));
  return h.digest();
}

}  // namespace nfdt
