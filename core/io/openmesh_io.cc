// PLY, OFF and STL through OpenMesh, in double precision.
//
// What each format keeps (tests/io/mesh_io_test.cc checks each statement):
//   PLY, OFF: vertex order and unreferenced vertices; polygon faces as given.
//     PLY also keeps per-vertex UVs and normals (a mesh whose UVs or normals
//     have seams, i.e. several values at one vertex, is written without
//     them). PLY is written (by our own writer: OpenMesh's narrows to float)
//     binary with double properties; OFF as text with 17 significant digits.
//   STL: a triangle soup. Reading merges corners with exactly equal positions
//     into one vertex (OpenMesh's STL reader), numbered in order of first
//     appearance; unreferenced vertices, UVs and normals are lost, polygons
//     are fan-triangulated on write. STL stores float32.
// OpenMesh's readers narrow every value to float32, so PLY and OFF files come
// back at float precision (what the file held, rounded to float).
// OpenMesh drops or splits non-manifold faces while reading; a file whose
// vertex count changes that way is rejected rather than silently renumbered.
#include <cstdio>
#include <vector>

#include "OpenMesh/Core/IO/MeshIO.hh"
#include "OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh"
#include "OpenMesh/Core/System/omstream.hh"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "core/base/files.h"
#include "core/base/status_macros.h"
#include "core/io/io_internal.h"
#include "core/io/openmesh_checks.h"

namespace nfdt::io_internal {
namespace {

struct DoubleTraits : public OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
  typedef OpenMesh::Vec3d Normal;
  typedef OpenMesh::Vec2d TexCoord2D;
};
using OmMesh = OpenMesh::PolyMesh_ArrayKernelT<DoubleTraits>;

// OpenMesh reports through global streams; a library stays silent.
void SilenceOpenMesh() {
  static const bool silenced = [] {
    omerr().disable();
    omlog().disable();
    omout().disable();
    return true;
  }();
  (void)silenced;
}

}  // namespace

absl::StatusOr<Mesh> ReadOpenMeshFile(const std::string& path,
                                      const ReadLimits& limits) {
  SilenceOpenMesh();
  NFDT_ASSIGN_OR_RETURN(std::string bytes, ReadFileBounded(path, limits));
  if (bytes.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": file is empty"));
  }
  const std::string ext = FileExtension(path);
  NFDT_ASSIGN_OR_RETURN(const DeclaredCounts declared,
                        CheckOpenMeshInput(bytes, ext, path, limits));
  OmMesh om;
  om.request_vertex_normals();
  om.request_vertex_texcoords2D();
  OpenMesh::IO::Options options;
  options += OpenMesh::IO::Options::VertexNormal;
  options += OpenMesh::IO::Options::VertexTexCoord;
  if (!OpenMesh::IO::read_mesh(om, path, options)) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": OpenMesh could not read this ", ext,
                     " file (truncated or malformed?)"));
  }
  if (ext != "stl" && declared.vertices != static_cast<long>(om.n_vertices())) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": header declares ", declared.vertices,
                     " vertices but OpenMesh read ", om.n_vertices(),
                     " (non-manifold faces are split or dropped by OpenMesh)"));
  }
  NFDT_RETURN_IF_ERROR(
      CheckLimit(path, om.n_vertices(), limits.max_vertices, "vertices"));
  NFDT_RETURN_IF_ERROR(
      CheckLimit(path, om.n_faces(), limits.max_faces, "faces"));
  Mesh mesh;
  const int nv = static_cast<int>(om.n_vertices());
  mesh.positions.resize(nv, 3);
  for (int v = 0; v < nv; ++v) {
    const OpenMesh::Vec3d& p = om.point(OmMesh::VertexHandle(v));
    mesh.positions.row(v) << p[0], p[1], p[2];
  }
  for (const OmMesh::FaceHandle fh : om.faces()) {
    // The face's halfedge ends at the face's first corner (it leaves the
    // last one); walking from there gives the corners as they were added.
    std::vector<int32_t> corners;
    const OmMesh::HalfedgeHandle first = om.halfedge_handle(fh);
    OmMesh::HalfedgeHandle h = first;
    do {
      corners.push_back(om.to_vertex_handle(h).idx());
      h = om.next_halfedge_handle(h);
    } while (h != first && corners.size() <= om.n_vertices());
    mesh.faces.Add(corners.data(), static_cast<int>(corners.size()));
  }
  if (ext != "stl" && options.vertex_has_texcoord()) {
    mesh.uvs.resize(nv, 2);
    for (int v = 0; v < nv; ++v) {
      const OpenMesh::Vec2d& t = om.texcoord2D(OmMesh::VertexHandle(v));
      mesh.uvs.row(v) << t[0], t[1];
    }
    mesh.uv_corners = mesh.faces.corners;
  }
  if (ext != "stl" && options.vertex_has_normal()) {
    mesh.normals.resize(nv, 3);
    for (int v = 0; v < nv; ++v) {
      const OpenMesh::Vec3d& n = om.normal(OmMesh::VertexHandle(v));
      mesh.normals.row(v) << n[0], n[1], n[2];
    }
    mesh.normal_corners = mesh.faces.corners;
  }
  return mesh;
}

namespace {

// Per-vertex values of a per-corner attribute, or false when a vertex has
// two different values (a seam).
template <typename Matrix>
bool PerVertex(const Mesh& mesh, const Matrix& values,
               const std::vector<int32_t>& corners, Matrix* out) {
  if (corners.empty()) return false;
  if (corners == mesh.faces.corners && values.rows() == mesh.num_vertices()) {
    *out = values;  // already per vertex, unreferenced vertices included
    return true;
  }
  out->setZero(mesh.num_vertices(), values.cols());
  std::vector<int32_t> seen(mesh.num_vertices(), -1);
  for (size_t k = 0; k < corners.size(); ++k) {
    const int32_t v = mesh.faces.corners[k];
    if (seen[v] < 0) {
      seen[v] = corners[k];
      out->row(v) = values.row(corners[k]);
    } else if (seen[v] != corners[k] &&
               values.row(seen[v]) != values.row(corners[k])) {
      return false;
    }
  }
  return true;
}

}  // namespace

namespace {

void AppendDouble(double value, std::string* out) {
  out->append(reinterpret_cast<const char*>(&value), sizeof(double));
}

// Binary little-endian PLY with double properties: OpenMesh's PLY writer
// narrows to float, which would break the bit-exact round trip.
absl::StatusOr<std::string> FormatPly(const Mesh& mesh, bool uvs, bool normals,
                                      const TexCoords& vertex_uvs,
                                      const Positions& vertex_normals) {
  std::string out = absl::StrCat(
      "ply\nformat binary_little_endian 1.0\ncomment written by nfdt\n"
      "element vertex ",
      mesh.num_vertices(),
      "\nproperty double x\nproperty double y\nproperty double z\n");
  if (normals) {
    out += "property double nx\nproperty double ny\nproperty double nz\n";
  }
  if (uvs) out += "property double u\nproperty double v\n";
  absl::StrAppend(&out, "element face ", mesh.num_faces(),
                  "\nproperty list uchar int vertex_indices\nend_header\n");
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    for (int a = 0; a < 3; ++a) AppendDouble(mesh.positions(v, a), &out);
    if (normals) {
      for (int a = 0; a < 3; ++a) AppendDouble(vertex_normals(v, a), &out);
    }
    if (uvs) {
      for (int a = 0; a < 2; ++a) AppendDouble(vertex_uvs(v, a), &out);
    }
  }
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const int arity = mesh.faces.arity(f);
    if (arity > 255) {
      return absl::InvalidArgumentError(absl::StrCat(
          "face ", f, " has ", arity, " corners, PLY lists hold at most 255"));
    }
    out.push_back(static_cast<char>(arity));
    out.append(reinterpret_cast<const char*>(mesh.faces.face(f)),
               sizeof(int32_t) * arity);
  }
  return out;
}

std::string FormatOff(const Mesh& mesh) {
  std::string out =
      absl::StrCat("OFF\n", mesh.num_vertices(), " ", mesh.num_faces(), " 0\n");
  char buffer[128];
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    std::snprintf(buffer, sizeof(buffer), "%.17g %.17g %.17g\n",
                  mesh.positions(v, 0), mesh.positions(v, 1),
                  mesh.positions(v, 2));
    out += buffer;
  }
  for (int f = 0; f < mesh.num_faces(); ++f) {
    absl::StrAppend(&out, mesh.faces.arity(f));
    for (int c = 0; c < mesh.faces.arity(f); ++c) {
      absl::StrAppend(&out, " ", mesh.faces.face(f)[c]);
    }
    out += '\n';
  }
  return out;
}

}  // namespace

absl::Status WriteOpenMeshFile(const std::string& path, const Mesh& mesh) {
  SilenceOpenMesh();
  const std::string ext = FileExtension(path);
  if (ext == "off") return WriteFileAtomically(path, FormatOff(mesh));
  if (ext == "ply") {
    TexCoords vertex_uvs;
    Positions vertex_normals;
    const bool uvs = PerVertex(mesh, mesh.uvs, mesh.uv_corners, &vertex_uvs);
    const bool normals =
        PerVertex(mesh, mesh.normals, mesh.normal_corners, &vertex_normals);
    absl::StatusOr<std::string> ply =
        FormatPly(mesh, uvs, normals, vertex_uvs, vertex_normals);
    if (!ply.ok()) return WithPath(path, ply.status());
    return WriteFileAtomically(path, *ply);
  }
  // STL: a binary triangle soup written by OpenMesh (float32).
  OmMesh om;
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    om.add_vertex(OpenMesh::Vec3d(mesh.positions(v, 0), mesh.positions(v, 1),
                                  mesh.positions(v, 2)));
  }
  const Triangles tris = Triangulate(mesh.faces);
  for (Eigen::Index t = 0; t < tris.rows(); ++t) {
    // Through add_face a non-manifold triangle would be refused; a soup
    // writer only needs the corners, so faces are added one by one and a
    // refused one is an error rather than a silent loss.
    if (!om.add_face(OmMesh::VertexHandle(tris(t, 0)),
                     OmMesh::VertexHandle(tris(t, 1)),
                     OmMesh::VertexHandle(tris(t, 2)))
             .is_valid()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": triangle ", t,
                       " is non-manifold; OpenMesh cannot write it"));
    }
  }
  OpenMesh::IO::Options options = OpenMesh::IO::Options::Binary;
  // OpenMesh writes to a path; write a temporary next to the target, then
  // move it into place so readers never see a partial file.
  const std::string temp = absl::StrCat(path, ".tmp-openmesh.", ext);
  if (!OpenMesh::IO::write_mesh(om, temp, options)) {
    std::remove(temp.c_str());
    return absl::InternalError(
        absl::StrCat(path, ": OpenMesh failed to write the ", ext, " file"));
  }
  absl::StatusOr<std::string> bytes = ReadFileToString(temp);
  std::remove(temp.c_str());
  if (!bytes.ok()) return bytes.status();
  return WriteFileAtomically(path, *bytes);
}

}  // namespace nfdt::io_internal
