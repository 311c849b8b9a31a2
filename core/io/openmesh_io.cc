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
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "OpenMesh/Core/IO/MeshIO.hh"
#include "OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh"
#include "OpenMesh/Core/System/omstream.hh"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"
#include "core/base/files.h"
#include "core/base/status_macros.h"
#include "core/io/io_internal.h"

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

// Counts a file's header declares; -1 where the format has none.
struct DeclaredCounts {
  long vertices = -1;
  long faces = -1;
};

// The lines of a text, one at a time, without copying it.
class Lines {
 public:
  explicit Lines(const std::string& text) : text_(text) {}
  // The next line without its end of line; false at the end of the text.
  bool Next(absl::string_view* line) {
    if (at_ >= text_.size()) return false;
    size_t end = text_.find('\n', at_);
    if (end == std::string::npos) end = text_.size();
    *line = absl::string_view(text_).substr(at_, end - at_);
    at_ = end + 1;
    return true;
  }

 private:
  const std::string& text_;
  size_t at_ = 0;
};

absl::string_view Trim(absl::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) {
    s.remove_prefix(1);
  }
  while (!s.empty() &&
         (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

// A non-negative decimal count made of digits only, or -1.
long Count(absl::string_view word) {
  if (word.empty() || word.size() > 18) return -1;
  long value = 0;
  for (char c : word) {
    if (c < '0' || c > '9') return -1;
    value = value * 10 + (c - '0');
  }
  return value;
}

bool IsPlyType(absl::string_view t) {
  for (const char* known :
       {"char", "uchar", "short", "ushort", "int", "uint", "float", "double",
        "int8", "uint8", "int16", "uint16", "int32", "uint32", "float32",
        "float64"}) {
    if (t == known) return true;
  }
  return false;
}

// PLY: the text header (binary PLY files have one too) checked line by line
// against the format's grammar, and its "element vertex N" and "element face
// N" counts. OpenMesh's header parser loops forever or crashes on some
// malformed headers and takes a count from wherever the next token is (the
// next line, say), so anything outside the grammar is refused here:
//   ply / format (ascii|binary_little_endian|binary_big_endian) 1.0 /
//   comment ... / obj_info ... / element NAME COUNT / property TYPE NAME /
//   property list TYPE TYPE NAME / end_header,
// printable ASCII only, properties after an element, vertex and face once.
absl::StatusOr<DeclaredCounts> PlyCounts(const std::string& bytes,
                                         const std::string& path) {
  DeclaredCounts counts;
  Lines lines(bytes);
  absl::string_view line;
  int number = 0;
  bool in_element = false;
  while (lines.Next(&line)) {
    ++number;
    line = Trim(line);
    const auto refuse = [&](const char* why) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": PLY header line ", number, " ", why));
    };
    for (char c : line) {
      if (c < 0x20 && c != '\t') return refuse("holds a control character");
      if (static_cast<unsigned char>(c) >= 0x7f) {
        return refuse("holds a non-ASCII byte");
      }
    }
    std::vector<absl::string_view> words =
        absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    if (number == 1) {
      if (line != "ply") return refuse("is not 'ply'");
      continue;
    }
    if (number == 2) {
      if (words.size() != 3 || words[0] != "format" ||
          (words[1] != "ascii" && words[1] != "binary_little_endian" &&
           words[1] != "binary_big_endian") ||
          words[2] != "1.0") {
        return refuse(
            "is not 'format ascii|binary_little_endian|"
            "binary_big_endian 1.0'");
      }
      continue;
    }
    if (line == "end_header") {
      if (counts.vertices < 0) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": PLY header has no vertex element"));
      }
      if (counts.faces < 0) counts.faces = 0;  // a point cloud
      return counts;
    }
    if (words.empty() || words[0] == "comment" || words[0] == "obj_info") {
      continue;
    }
    if (words[0] == "property") {
      const bool scalar = words.size() == 3 && IsPlyType(words[1]);
      const bool list = words.size() == 5 && words[1] == "list" &&
                        IsPlyType(words[2]) && IsPlyType(words[3]);
      if (!scalar && !list) {
        return refuse(
            "is not 'property TYPE NAME' or 'property list TYPE "
            "TYPE NAME'");
      }
      if (!in_element) return refuse("is a property outside an element");
      continue;
    }
    if (words[0] != "element") return refuse("is not a PLY header line");
    const long n = words.size() == 3 ? Count(words[2]) : -1;
    if (n < 0) return refuse("is not 'element NAME COUNT'");
    in_element = true;
    long* into = words[1] == "vertex" ? &counts.vertices
                 : words[1] == "face" ? &counts.faces
                                      : nullptr;
    if (into == nullptr) continue;
    if (*into >= 0) {
      return absl::InvalidArgumentError(absl::StrCat(
          path, ": PLY header declares the ", words[1], " element twice"));
    }
    *into = n;
  }
  return absl::InvalidArgumentError(
      absl::StrCat(path, ": PLY header has no end_header line"));
}

// True for the keywords of text OFF with 3D vertices: [ST][C][N][4]OFF.
bool IsOffKeyword(absl::string_view word) {
  if (absl::StartsWith(word, "ST")) word.remove_prefix(2);
  for (char optional : {'C', 'N', '4'}) {
    if (!word.empty() && word.front() == optional) word.remove_prefix(1);
  }
  return word == "OFF";
}

// OFF: the keyword alone on the first line, then "nv nf ne" on the next.
// OpenMesh reads exactly that (a comment before the counts makes it read
// none; counts on the keyword's line, or a keyword it does not know, and it
// takes counts from elsewhere), so nothing else is accepted: digits only,
// printable ASCII, no binary OFF.
absl::StatusOr<DeclaredCounts> OffCounts(const std::string& bytes,
                                         const std::string& path,
                                         int64_t max_integer) {
  Lines lines(bytes);
  absl::string_view line;
  std::vector<absl::string_view> words;
  int counts_line = 0;
  for (int number = 1; number <= 2 && lines.Next(&line); ++number) {
    line = Trim(line);
    for (char c : line) {
      if ((c < 0x20 && c != '\t') || static_cast<unsigned char>(c) >= 0x7f) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": OFF header line ", number,
                         " holds a byte that is not "
                         "printable ASCII"));
      }
    }
    std::vector<absl::string_view> these =
        absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    if (number == 1) {
      if (these.empty() || !IsOffKeyword(these[0])) {
        return absl::InvalidArgumentError(absl::StrCat(
            path,
            ": first line is not an OFF keyword ([ST][C][N][4]OFF; "
            "nOFF and binary OFF are not read)"));
      }
      if (these.size() > 1) {
        return absl::InvalidArgumentError(absl::StrCat(
            path,
            ": the OFF keyword must be alone on the first line (OpenMesh "
            "reads the counts from the next line only)"));
      }
      continue;
    }
    words = these;
    counts_line = number;
    break;
  }
  DeclaredCounts counts;
  if (words.size() == 3 && Count(words[2]) >= 0) {
    counts.vertices = Count(words[0]);
    counts.faces = Count(words[1]);
  }
  if (counts.vertices < 0 || counts.faces < 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        path,
        ": OFF counts are not 'vertices faces edges' right after the "
        "keyword"));
  }
  // OpenMesh reads the body with stream extraction and, once a read fails
  // mid-file, goes on with whatever it has (pushing corners for a face size
  // it never read: over 1 GiB), so the body must be numbers only, and no
  // whole number may exceed what a vertex index or a face size can be.
  Lines body(bytes);
  absl::string_view rest;
  int number = 0;
  while (body.Next(&rest)) {
    if (++number <= counts_line) continue;
    for (absl::string_view word : absl::StrSplit(
             rest, absl::ByAnyChar(" \t\r\v\f"), absl::SkipEmpty())) {
      const std::string text(word.substr(0, 64));
      char* end = nullptr;
      std::strtod(text.c_str(), &end);
      if (word.size() > 64 || end != text.c_str() + text.size()) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ":", number, ": '", word.substr(0, 30),
                         "' is not a number (an OFF body holds only numbers)"));
      }
      if (word.front() == '-' || word.front() == '+') word.remove_prefix(1);
      if (word.find_first_not_of("0123456789") != absl::string_view::npos) {
        continue;
      }
      const long n = Count(word);
      if (n < 0 || n > max_integer) {
        return absl::InvalidArgumentError(absl::StrCat(
            path, ":", number, ": the whole number ", word.substr(0, 30),
            " is larger than any vertex index or face size allowed (",
            max_integer, ")"));
      }
    }
  }
  return counts;
}

// STL: a binary file is an 80-byte header, a uint32 triangle count and 50
// bytes per triangle; anything else is read as text (bounded by its size).
DeclaredCounts StlCounts(const std::string& bytes) {
  DeclaredCounts counts;
  if (bytes.size() < 84) return counts;
  uint32_t triangles = 0;
  std::memcpy(&triangles, bytes.data() + 80, sizeof(triangles));
  if (bytes.size() == 84 + 50 * static_cast<uint64_t>(triangles)) {
    counts.faces = static_cast<long>(triangles);
    counts.vertices = 3 * counts.faces;  // corners before merging
  }
  return counts;
}

// Checks the counts a header declares against `limits` before OpenMesh
// reserves memory for them.
absl::StatusOr<DeclaredCounts> CheckDeclaredCounts(const std::string& bytes,
                                                   const std::string& ext,
                                                   const std::string& path,
                                                   const ReadLimits& limits) {
  DeclaredCounts counts;
  if (ext == "ply") {
    NFDT_ASSIGN_OR_RETURN(counts, PlyCounts(bytes, path));
  } else if (ext == "off") {
    NFDT_ASSIGN_OR_RETURN(counts, OffCounts(bytes, path,
                                            std::max(limits.max_vertices,
                                                     limits.max_face_corners)));
  } else {
    counts = StlCounts(bytes);
  }
  if (ext != "stl" && (counts.vertices < 0 || counts.faces < 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": header declares ", counts.vertices,
                     " vertices and ", counts.faces, " faces"));
  }
  // Binary STL lists every triangle's 3 corners before merging them.
  const int64_t vertex_limit =
      ext == "stl" ? 3 * limits.max_faces : limits.max_vertices;
  NFDT_RETURN_IF_ERROR(
      CheckLimit(path, counts.vertices, vertex_limit, "vertices"));
  NFDT_RETURN_IF_ERROR(CheckLimit(path, counts.faces, limits.max_faces,
                                  ext == "stl" ? "triangles" : "faces"));
  // A text vertex takes at least 6 bytes ("0 0 0\n"), a face at least 8
  // ("3 0 1 2\n"); OpenMesh loops over declared counts its body lacks.
  if (ext == "off" && static_cast<double>(bytes.size()) <
                          6.0 * counts.vertices + 8.0 * counts.faces) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, ": ", bytes.size(), " bytes cannot hold the ", counts.vertices,
        " vertices and ", counts.faces, " faces the OFF header declares"));
  }

  return counts;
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
                        CheckDeclaredCounts(bytes, ext, path, limits));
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
