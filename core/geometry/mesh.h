// The mesh model every layer shares: positions in millimetres, polygon faces
// kept as they were read, optional UVs and normals, and rigs (a neutral plus
// named blendshapes in the same topology).
#ifndef NFDT_CORE_GEOMETRY_MESH_H_
#define NFDT_CORE_GEOMETRY_MESH_H_

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace nfdt {

// #V by 3 vertex positions, millimetres unless a file says otherwise.
// Row-major so one vertex is three contiguous doubles.
using Positions = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
// The same in float32 (one vertex = three contiguous floats): the precision
// dataset shards store and the network consumes.
using PositionsF = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;
// #UV by 2 texture coordinates.
using TexCoords = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;
// #T by 3 vertex indices of triangles, counter-clockwise seen from outside.
using Triangles = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;

// Polygon faces of any arity (triangles, quads, mixed) in compressed rows:
// face f has corners [offsets[f], offsets[f+1]) of `corners`, each a vertex
// index. An empty PolygonFaces has offsets == {0}.
struct PolygonFaces {
  std::vector<int32_t> offsets{0};  // #F + 1
  std::vector<int32_t> corners;     // vertex index per corner

  int num_faces() const { return static_cast<int>(offsets.size()) - 1; }
  int num_corners() const { return static_cast<int>(corners.size()); }
  int arity(int f) const { return offsets[f + 1] - offsets[f]; }
  const int32_t* face(int f) const { return corners.data() + offsets[f]; }

  // Appends one face given by its vertex indices.
  void Add(std::initializer_list<int32_t> face);
  void Add(const int32_t* face, int count);

  bool operator==(const PolygonFaces& o) const {
    return offsets == o.offsets && corners == o.corners;
  }
};

struct Mesh {
  Positions positions;  // #V by 3, millimetres
  PolygonFaces faces;   // vertex indices per corner

  // Optional texture coordinates: `uvs` is #UV by 2 and `uv_corners` holds one
  // index into `uvs` per face corner (same layout as faces.corners). Both empty
  // when the mesh has none.
  TexCoords uvs;
  std::vector<int32_t> uv_corners;

  // Optional normals, same scheme as UVs (#N by 3 unit vectors, one index per
  // corner). Carried through I/O; geometry code recomputes its own.
  Positions normals;
  std::vector<int32_t> normal_corners;

  int num_vertices() const { return static_cast<int>(positions.rows()); }
  int num_faces() const { return faces.num_faces(); }
  bool has_uvs() const { return !uv_corners.empty(); }
  bool has_normals() const { return !normal_corners.empty(); }

  // Checks indices are in range, faces have >= 3 corners, corner arrays match
  // and every coordinate is finite. The message names the first problem.
  absl::Status Validate() const;

  // Exact equality of everything above (positions compared bit for bit).
  bool operator==(const Mesh& o) const;
};

// A named blendshape: absolute positions of the shape at full activation,
// same topology (vertex count and order) as the rig's neutral.
struct Blendshape {
  std::string name;
  Positions positions;  // #V by 3, millimetres
};

// A template character's rig: neutral plus named shapes.
struct Rig {
  Mesh neutral;
  std::vector<Blendshape> shapes;

  int num_shapes() const { return static_cast<int>(shapes.size()); }
  // Index of the named shape, or -1.
  int FindShape(const std::string& name) const;
  // Neutral validity, unique non-empty names, every shape #V by 3 and finite.
  absl::Status Validate() const;
};

// Fan-triangulates every polygon (quads and n-gons split from their first
// corner). `source_face`, when given, receives the polygon of each triangle.
Triangles Triangulate(const PolygonFaces& faces,
                      std::vector<int>* source_face = nullptr);

// The inverse of Triangulate: `triangles` (faces of 3 corners, as
// Triangulate wrote them) grouped back into polygons of `sizes` corners each
// (in order, each at least 3): polygon k is the fan of the next sizes[k] - 2
// triangles. INVALID_ARGUMENT when the triangles are not all of 3 corners,
// when the sizes do not use up exactly the triangles (sum of sizes[k] - 2),
// or when a polygon's triangles are not a fan (first corner shared, each
// triangle starting at the last one's third corner), naming the polygon.
absl::StatusOr<PolygonFaces> RegroupFans(const PolygonFaces& triangles,
                                         const std::vector<uint32_t>& sizes);

// Connected components through faces. Returns the component of each vertex
// (0-based, numbered in order of first vertex); an unreferenced vertex is a
// component of its own. `count` receives the number of components.
std::vector<int> ConnectedComponents(int num_vertices,
                                     const PolygonFaces& faces,
                                     int* count = nullptr);

// Undirected edges of polygon faces, each once as (low, high) in sorted
// order, with the number of faces using it: 1 for a border edge (the rim of a
// mouth slit, an eye opening, the edge of a face mask).
struct EdgeList {
  std::vector<std::pair<int, int>> edges;
  std::vector<int> uses;  // per edge
};
EdgeList Edges(const PolygonFaces& faces);
// Vertices on a border edge (#V flags).
std::vector<bool> BorderVertices(int num_vertices, const EdgeList& edges);
// Surface-graph neighbours of every vertex (edges of the polygon faces),
// each list sorted, without repeats.
std::vector<std::vector<int>> VertexNeighbours(int num_vertices,
                                               const PolygonFaces& faces);

// Area-weighted per-vertex normals of a triangle mesh (#V by 3, unit length;
// zero for a vertex with no non-degenerate triangle).
Positions VertexNormals(const Positions& positions, const Triangles& triangles);

// Axis-aligned bounds of positions (#V by 3); min and max are 1 by 3.
struct Bounds {
  Eigen::RowVector3d min = Eigen::RowVector3d::Zero();
  Eigen::RowVector3d max = Eigen::RowVector3d::Zero();
  Eigen::RowVector3d size() const { return max - min; }
  double diagonal() const { return size().norm(); }
};
Bounds ComputeBounds(const Positions& positions);

// Hash of vertex count and face connectivity: two meshes with the same
// topology id can share per-vertex data. Positions do not enter it.
uint64_t TopologyHash(int num_vertices, const PolygonFaces& faces);
// Hash of the positions' bytes (and the topology), used as a content id.
uint64_t ContentHash(const Mesh& mesh);
uint64_t PositionsHash(const Positions& positions);

// First non-finite coordinate as (vertex, axis) or {-1, -1}.
std::pair<int, int> FindNonFinite(const Positions& positions);

}  // namespace nfdt

#endif  // NFDT_CORE_GEOMETRY_MESH_H_
