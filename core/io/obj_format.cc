#include "core/io/obj_format.h"

#include <charconv>
#include <cmath>
#include <cstring>
#include <vector>

#include "absl/strings/str_cat.h"

namespace nfdt {
namespace {

// A cursor over one line of OBJ text; never reads past `end`.
struct Cursor {
  const char* p;
  const char* end;

  void SkipSpaces() {
    while (p < end && (*p == ' ' || *p == '\t' || *p == '\r')) ++p;
  }
  bool AtEnd() {
    SkipSpaces();
    return p >= end;
  }
  // Parses a double; false on a malformed number.
  bool Number(double* value) {
    SkipSpaces();
    if (p < end && *p == '+') ++p;
    auto [next, ec] = std::from_chars(p, end, *value);
    if (ec != std::errc() || next == p) return false;
    p = next;
    // A number must end at a separator ("1.0abc" is not a number).
    return p >= end || *p == ' ' || *p == '\t' || *p == '\r';
  }
  bool Integer(long* value) {
    auto [next, ec] = std::from_chars(p, end, *value);
    if (ec != std::errc() || next == p) return false;
    p = next;
    return true;
  }
};

std::string At(const std::string& path, long line) {
  return absl::StrCat(path, ":", line, ": ");
}

// RESOURCE_EXHAUSTED: the text goes past `limit` elements of one kind.
absl::Status OverLimit(const std::string& where, int64_t limit,
                       const char* what) {
  return absl::ResourceExhaustedError(
      absl::StrCat(where, "more than ", limit, " ", what,
                   ", over the reading limit of ", limit));
}

// Resolves a 1-based or negative (relative) OBJ index against `count`
// elements read so far. Returns -1 when out of range.
int32_t Resolve(long index, size_t count) {
  long resolved = index > 0 ? index - 1 : static_cast<long>(count) + index;
  if (index == 0 || resolved < 0 || resolved >= static_cast<long>(count)) {
    return -1;
  }
  return static_cast<int32_t>(resolved);
}

// Appends the shortest round-trip text of `value` to `out`.
inline void AppendNumber(double value, std::string* out) {
  char buffer[32];
  auto [end, ec] = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out->append(buffer, end);
}

inline void AppendInt(long value, std::string* out) {
  char buffer[24];
  auto [end, ec] = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out->append(buffer, end);
}

template <int kCols>
void ToMatrix(
    const std::vector<double>& values,
    Eigen::Matrix<double, Eigen::Dynamic, kCols, Eigen::RowMajor>* matrix) {
  matrix->resize(static_cast<Eigen::Index>(values.size() / kCols), kCols);
  if (!values.empty()) {
    std::memcpy(matrix->data(), values.data(), values.size() * sizeof(double));
  }
}

// The shared parser; `positions_only` skips everything but `v` lines.
absl::Status Parse(std::string_view text, const std::string& path,
                   bool positions_only, const ReadLimits& limits, Mesh* mesh) {
  std::vector<double> positions, uvs, normals;
  positions.reserve(text.size() / 24);
  PolygonFaces faces;
  std::vector<int32_t> uv_corners, normal_corners;
  // Per face: whether its corners carry UV / normal indices; every face must
  // agree with the first so the per-corner arrays stay aligned.
  int face_uvs = -1, face_normals = -1;
  std::vector<int32_t> corner_v, corner_t, corner_n;

  const char* p = text.data();
  const char* const text_end = p + text.size();
  long line = 0;
  while (p < text_end) {
    ++line;
    const char* eol = static_cast<const char*>(
        std::memchr(p, '\n', static_cast<size_t>(text_end - p)));
    if (eol == nullptr) eol = text_end;
    Cursor c{p, eol};
    p = eol + 1;
    c.SkipSpaces();
    if (c.p >= c.end || *c.p == '#') continue;
    const char* word = c.p;
    while (c.p < c.end && *c.p != ' ' && *c.p != '\t' && *c.p != '\r') ++c.p;
    const size_t word_size = static_cast<size_t>(c.p - word);

    if (word_size == 1 && word[0] == 'v') {
      double xyz[3];
      for (double& x : xyz) {
        if (!c.Number(&x)) {
          return absl::InvalidArgumentError(
              absl::StrCat(At(path, line), "vertex ", positions.size() / 3,
                           " needs 3 numeric coordinates"));
        }
        if (!std::isfinite(x)) {
          return absl::InvalidArgumentError(
              absl::StrCat(At(path, line), "vertex ", positions.size() / 3,
                           " has a non-finite coordinate"));
        }
      }
      if (static_cast<int64_t>(positions.size() / 3) >= limits.max_vertices) {
        return OverLimit(At(path, line), limits.max_vertices, "vertices");
      }
      positions.insert(positions.end(), xyz, xyz + 3);
      continue;  // optional w or colour ignored
    }
    if (positions_only) continue;

    if (word_size == 2 && word[0] == 'v' &&
        (word[1] == 't' || word[1] == 'n')) {
      const bool is_uv = word[1] == 't';
      const int count = is_uv ? 2 : 3;
      std::vector<double>& into = is_uv ? uvs : normals;
      for (int i = 0; i < count; ++i) {
        double x;
        if (!c.Number(&x) || !std::isfinite(x)) {
          return absl::InvalidArgumentError(absl::StrCat(
              At(path, line), is_uv ? "texture coordinate " : "normal ",
              into.size() / count, " needs ", count, " finite numbers"));
        }
        into.push_back(x);
      }
      continue;
    }
    if (word_size == 1 && word[0] == 'f') {
      corner_v.clear();
      corner_t.clear();
      corner_n.clear();
      bool has_t = false, has_n = false;
      if (faces.num_faces() >= limits.max_faces) {
        return OverLimit(At(path, line), limits.max_faces, "faces");
      }
      while (!c.AtEnd()) {
        if (static_cast<int64_t>(corner_v.size()) >= limits.max_face_corners) {
          return OverLimit(
              absl::StrCat(At(path, line), "face ", faces.num_faces(), ": "),
              limits.max_face_corners, "corners");
        }
        long v = 0, t = 0, n = 0;
        if (!c.Integer(&v)) {
          return absl::InvalidArgumentError(absl::StrCat(
              At(path, line), "face ", faces.num_faces(),
              " has a malformed corner (expected v, v/t, v//n or v/t/n)"));
        }
        bool corner_t_present = false, corner_n_present = false;
        if (c.p < c.end && *c.p == '/') {
          ++c.p;
          if (c.p < c.end && *c.p != '/') {
            if (!c.Integer(&t)) {
              return absl::InvalidArgumentError(
                  absl::StrCat(At(path, line), "face ", faces.num_faces(),
                               " has a malformed texture index"));
            }
            corner_t_present = true;
          }
          if (c.p < c.end && *c.p == '/') {
            ++c.p;
            if (!c.Integer(&n)) {
              return absl::InvalidArgumentError(
                  absl::StrCat(At(path, line), "face ", faces.num_faces(),
                               " has a malformed normal index"));
            }
            corner_n_present = true;
          }
        }
        if (c.p < c.end && *c.p != ' ' && *c.p != '\t' && *c.p != '\r') {
          return absl::InvalidArgumentError(
              absl::StrCat(At(path, line), "face ", faces.num_faces(),
                           " has a malformed corner"));
        }
        if (corner_v.empty()) {
          has_t = corner_t_present;
          has_n = corner_n_present;
        } else if (has_t != corner_t_present || has_n != corner_n_present) {
          return absl::InvalidArgumentError(
              absl::StrCat(At(path, line), "face ", faces.num_faces(),
                           " mixes corners with and without v/t/n indices"));
        }
        const int32_t rv = Resolve(v, positions.size() / 3);
        if (rv < 0) {
          return absl::InvalidArgumentError(absl::StrCat(
              At(path, line), "face ", faces.num_faces(), " refers to vertex ",
              v, " but only ", positions.size() / 3, " vertices precede it"));
        }
        corner_v.push_back(rv);
        if (has_t) {
          const int32_t rt = Resolve(t, uvs.size() / 2);
          if (rt < 0) {
            return absl::InvalidArgumentError(
                absl::StrCat(At(path, line), "face ", faces.num_faces(),
                             " refers to texture coordinate ", t, " but only ",
                             uvs.size() / 2, " precede it"));
          }
          corner_t.push_back(rt);
        }
        if (has_n) {
          const int32_t rn = Resolve(n, normals.size() / 3);
          if (rn < 0) {
            return absl::InvalidArgumentError(
                absl::StrCat(At(path, line), "face ", faces.num_faces(),
                             " refers to normal ", n, " but only ",
                             normals.size() / 3, " precede it"));
          }
          corner_n.push_back(rn);
        }
      }
      if (corner_v.size() < 3) {
        return absl::InvalidArgumentError(
            absl::StrCat(At(path, line), "face ", faces.num_faces(), " has ",
                         corner_v.size(), " corners, at least 3 needed"));
      }
      const int this_uvs = has_t ? 1 : 0, this_normals = has_n ? 1 : 0;
      if (face_uvs < 0) {
        face_uvs = this_uvs;
        face_normals = this_normals;
      } else if (face_uvs != this_uvs || face_normals != this_normals) {
        return absl::InvalidArgumentError(absl::StrCat(
            At(path, line), "face ", faces.num_faces(),
            " differs from the first face in carrying texture or normal "
            "indices; every face must carry the same kinds"));
      }
      faces.Add(corner_v.data(), static_cast<int>(corner_v.size()));
      uv_corners.insert(uv_corners.end(), corner_t.begin(), corner_t.end());
      normal_corners.insert(normal_corners.end(), corner_n.begin(),
                            corner_n.end());
      continue;
    }
    // Everything else (o, g, s, usemtl, mtllib, l, p, vp, ...) is skipped.
  }

  ToMatrix<3>(positions, &mesh->positions);
  if (positions_only) return absl::OkStatus();
  mesh->faces = std::move(faces);
  ToMatrix<2>(uvs, &mesh->uvs);
  ToMatrix<3>(normals, &mesh->normals);
  mesh->uv_corners = std::move(uv_corners);
  mesh->normal_corners = std::move(normal_corners);
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<Mesh> ParseObj(std::string_view text, const std::string& path,
                              const ReadLimits& limits) {
  Mesh mesh;
  absl::Status s = Parse(text, path, /*positions_only=*/false, limits, &mesh);
  if (!s.ok()) return s;
  return mesh;
}

absl::StatusOr<Positions> ParseObjPositions(std::string_view text,
                                            const std::string& path,
                                            const ReadLimits& limits) {
  Mesh mesh;
  absl::Status s = Parse(text, path, /*positions_only=*/true, limits, &mesh);
  if (!s.ok()) return s;
  return std::move(mesh.positions);
}

std::string FormatObj(const Mesh& mesh) {
  std::string out;
  out.reserve(static_cast<size_t>(mesh.num_vertices()) * 40 +
              static_cast<size_t>(mesh.uvs.rows()) * 24 +
              static_cast<size_t>(mesh.normals.rows()) * 40 +
              static_cast<size_t>(mesh.faces.num_corners()) * 20);
  out += "# written by nfdt\n";
  auto rows = [&out](const char* tag, const auto& m) {
    for (Eigen::Index r = 0; r < m.rows(); ++r) {
      out += tag;
      for (Eigen::Index a = 0; a < m.cols(); ++a) {
        out += ' ';
        AppendNumber(m(r, a), &out);
      }
      out += '\n';
    }
  };
  rows("v", mesh.positions);
  rows("vt", mesh.uvs);
  rows("vn", mesh.normals);
  const bool uv = mesh.has_uvs(), normal = mesh.has_normals();
  for (int f = 0; f < mesh.faces.num_faces(); ++f) {
    out += 'f';
    for (int k = mesh.faces.offsets[f]; k < mesh.faces.offsets[f + 1]; ++k) {
      out += ' ';
      AppendInt(mesh.faces.corners[k] + 1L, &out);
      if (uv || normal) {
        out += '/';
        if (uv) AppendInt(mesh.uv_corners[k] + 1L, &out);
        if (normal) {
          out += '/';
          AppendInt(mesh.normal_corners[k] + 1L, &out);
        }
      }
    }
    out += '\n';
  }
  return out;
}

}  // namespace nfdt
