// GLB / glTF rigs through tinygltf: the neutral is the first mesh's geometry,
// morph targets are the blendshapes, named by mesh.extras.targetNames (the
// convention Blender reads and writes).
//
// What a round trip keeps: glTF vertex i is mesh vertex i (no splitting), so
// vertex order, unreferenced vertices and every shape are kept; positions are
// float32 in glTF, so values come back rounded to float. Shapes are written
// so that neutral + target, added in float as renderers do, equals the shape
// rounded to float; for the rare coordinate where no float displacement can
// (neutral and shape of very different magnitude) it is off by at most one
// float step at the larger magnitude (ICT head: under 1% of coordinates).
// glTF has only triangles: polygons are
// fan-triangulated on write. UVs (TEXCOORD_0) and normals are per vertex in
// glTF; they are written when the mesh has one value per vertex and left out
// when it has seams. Numbers are written as they are (millimetres), without
// a metre conversion; node transforms are not applied on read. A file with
// several primitives (one per material, as Blender writes) becomes one mesh
// with the primitives' vertices concatenated in order.
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "core/base/files.h"
#include "core/base/status_macros.h"
#include "core/io/io_internal.h"
#include "nlohmann/json.hpp"
#include "tiny_gltf.h"

namespace nfdt::io_internal {
namespace {

// Textures are irrelevant to rigs: skip decoding images.
bool SkipImage(tinygltf::Image*, const int, std::string*, std::string*, int,
               int, const unsigned char*, int, void*) {
  return true;
}

size_t ComponentBytes(int type) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return 2;
    case TINYGLTF_COMPONENT_TYPE_INT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return 4;
    default:
      return 0;
  }
}

double LoadComponent(const unsigned char* p, int type, bool normalized) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: {
      float f;
      std::memcpy(&f, p, 4);
      return f;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
      uint32_t u;
      std::memcpy(&u, p, 4);
      return u;
    }
    case TINYGLTF_COMPONENT_TYPE_INT: {
      int32_t i;
      std::memcpy(&i, p, 4);
      return i;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      uint16_t u;
      std::memcpy(&u, p, 2);
      return normalized ? u / 65535.0 : u;
    }
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      int16_t i;
      std::memcpy(&i, p, 2);
      return normalized ? std::max(i / 32767.0, -1.0) : i;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return normalized ? *p / 255.0 : *p;
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      const int8_t i = static_cast<int8_t>(*p);
      return normalized ? std::max(i / 127.0, -1.0) : i;
    }
  }
  return 0;
}

// Bounds-checked view of `count` elements of `comps` components. Every
// offset comes from the file, so the arithmetic is checked for overflow.
absl::Status ReadView(const tinygltf::Model& model, int view_index,
                      size_t offset, size_t count, int comps, int type,
                      bool normalized, const std::string& what,
                      std::vector<double>* out) {
  const size_t elem = ComponentBytes(type) * comps;
  if (elem == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": unsupported component type ", type));
  }
  if (view_index < 0 ||
      view_index >= static_cast<int>(model.bufferViews.size())) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": buffer view ", view_index, " does not exist"));
  }
  const tinygltf::BufferView& view = model.bufferViews[view_index];
  if (view.buffer < 0 ||
      view.buffer >= static_cast<int>(model.buffers.size())) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": buffer ", view.buffer, " does not exist"));
  }
  const std::vector<unsigned char>& data = model.buffers[view.buffer].data;
  const size_t stride = view.byteStride ? view.byteStride : elem;
  const absl::Status past_end = absl::InvalidArgumentError(absl::StrCat(
      what, ": accessor runs past the end of its buffer (truncated file?)"));
  // The view must lie inside the buffer, the elements inside the view.
  if (view.byteOffset > data.size() ||
      view.byteLength > data.size() - view.byteOffset) {
    return past_end;
  }
  if (count > 0) {
    if (stride < elem || offset > view.byteLength ||
        elem > view.byteLength - offset ||
        count - 1 > (view.byteLength - offset - elem) / stride) {
      return past_end;
    }
  }
  const size_t start = view.byteOffset + offset;
  out->resize(count * comps);
  const size_t csize = ComponentBytes(type);
  for (size_t i = 0; i < count; ++i) {
    const unsigned char* p = data.data() + start + i * stride;
    for (int c = 0; c < comps; ++c) {
      (*out)[i * comps + c] = LoadComponent(p + c * csize, type, normalized);
    }
  }
  return absl::OkStatus();
}

// Reads an accessor (dense or sparse) as doubles, `comps` per element; an
// accessor of more than `max_count` elements is refused before allocating.
absl::Status ReadAccessor(const tinygltf::Model& model, int index, int comps,
                          int64_t max_count, const std::string& what,
                          std::vector<double>* out) {
  if (index < 0 || index >= static_cast<int>(model.accessors.size())) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": accessor ", index, " does not exist"));
  }
  const tinygltf::Accessor& a = model.accessors[index];
  const int have = tinygltf::GetNumComponentsInType(a.type);
  if (have != comps) {
    return absl::InvalidArgumentError(absl::StrCat(
        what, ": accessor has ", have, " components, expected ", comps));
  }
  // An accessor without a buffer view is all zeros of any declared count.
  if (a.count > static_cast<uint64_t>(max_count)) {
    return CheckLimit(absl::StrCat(what, ": accessor declares"),
                      static_cast<int64_t>(std::min<uint64_t>(
                          a.count, std::numeric_limits<int64_t>::max())),
                      max_count, "elements");
  }
  if (a.sparse.isSparse &&
      (a.sparse.count < 0 || static_cast<size_t>(a.sparse.count) > a.count)) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": sparse accessor of ", a.sparse.count,
                     " values for ", a.count, " elements"));
  }
  if (a.bufferView >= 0) {
    NFDT_RETURN_IF_ERROR(ReadView(model, a.bufferView, a.byteOffset, a.count,
                                  comps, a.componentType, a.normalized, what,
                                  out));
  } else {
    out->assign(a.count * comps, 0.0);
  }
  if (a.sparse.isSparse) {
    std::vector<double> indices, values;
    NFDT_RETURN_IF_ERROR(ReadView(model, a.sparse.indices.bufferView,
                                  a.sparse.indices.byteOffset, a.sparse.count,
                                  1, a.sparse.indices.componentType, false,
                                  what, &indices));
    NFDT_RETURN_IF_ERROR(ReadView(
        model, a.sparse.values.bufferView, a.sparse.values.byteOffset,
        a.sparse.count, comps, a.componentType, a.normalized, what, &values));
    for (size_t i = 0; i < indices.size(); ++i) {
      if (!(indices[i] >= 0 && indices[i] < static_cast<double>(a.count))) {
        return absl::InvalidArgumentError(
            absl::StrCat(what, ": sparse index ", indices[i], " out of range"));
      }
      const size_t at = static_cast<size_t>(indices[i]);
      for (int c = 0; c < comps; ++c) {
        (*out)[at * comps + c] = values[i * comps + c];
      }
    }
  }
  return absl::OkStatus();
}

void AppendFloats(const std::vector<float>& values,
                  std::vector<unsigned char>* buffer) {
  const size_t at = buffer->size();
  buffer->resize(at + values.size() * sizeof(float));
  std::memcpy(buffer->data() + at, values.data(),
              values.size() * sizeof(float));
}

// Adds a bufferView + accessor for `values` (`comps` floats per element).
int AddFloatAccessor(tinygltf::Model* model, const std::vector<float>& values,
                     int comps, bool with_bounds, int target) {
  std::vector<unsigned char>& buffer = model->buffers[0].data;
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = buffer.size();
  view.byteLength = values.size() * sizeof(float);
  view.target = target;
  AppendFloats(values, &buffer);
  model->bufferViews.push_back(view);
  tinygltf::Accessor a;
  a.bufferView = static_cast<int>(model->bufferViews.size()) - 1;
  a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  a.count = values.size() / comps;
  a.type = comps == 2 ? TINYGLTF_TYPE_VEC2 : TINYGLTF_TYPE_VEC3;
  if (with_bounds && a.count > 0) {
    a.minValues.assign(comps, std::numeric_limits<double>::infinity());
    a.maxValues.assign(comps, -std::numeric_limits<double>::infinity());
    for (size_t i = 0; i < a.count; ++i) {
      for (int c = 0; c < comps; ++c) {
        a.minValues[c] =
            std::min<double>(a.minValues[c], values[i * comps + c]);
        a.maxValues[c] =
            std::max<double>(a.maxValues[c], values[i * comps + c]);
      }
    }
  }
  model->accessors.push_back(a);
  return static_cast<int>(model->accessors.size()) - 1;
}

// A float32 displacement d with float(base + d) == shape exactly, where base
// and shape are float32 values.
float ExactDelta(float base, float shape) {
  float d = static_cast<float>(static_cast<double>(shape) - base);
  for (int step = 0; step < 4 && base + d != shape; ++step) {
    const float up = std::nextafter(d, std::numeric_limits<float>::infinity());
    const float down =
        std::nextafter(d, -std::numeric_limits<float>::infinity());
    if (base + up == shape) return up;
    if (base + down == shape) return down;
    d = (base + d < shape) ? up : down;
  }
  return d;
}

template <typename Matrix>
bool PerVertexValues(const Mesh& mesh, const Matrix& values,
                     const std::vector<int32_t>& corners,
                     std::vector<float>* out) {
  if (corners.empty()) return false;
  const int comps = static_cast<int>(values.cols());
  if (corners == mesh.faces.corners && values.rows() == mesh.num_vertices()) {
    out->resize(values.size());  // already per vertex
    for (Eigen::Index i = 0; i < values.size(); ++i) {
      (*out)[i] = static_cast<float>(values.data()[i]);
    }
    return true;
  }
  out->assign(static_cast<size_t>(mesh.num_vertices()) * comps, 0.f);
  std::vector<int32_t> seen(mesh.num_vertices(), -1);
  for (size_t k = 0; k < corners.size(); ++k) {
    const int32_t v = mesh.faces.corners[k];
    if (seen[v] < 0) {
      seen[v] = corners[k];
      for (int c = 0; c < comps; ++c) {
        (*out)[v * comps + c] = static_cast<float>(values(corners[k], c));
      }
    } else if (seen[v] != corners[k] &&
               values.row(seen[v]) != values.row(corners[k])) {
      return false;
    }
  }
  return true;
}

// The JSON of a .gltf, or of a .glb's first chunk; empty when it cannot be
// found (tinygltf then reports the file as unreadable).
std::string GltfJson(const std::string& bytes, const std::string& ext) {
  if (ext != "glb") return bytes;
  if (bytes.size() < 20 || bytes.compare(0, 4, "glTF") != 0) return "";
  uint32_t length = 0;
  std::memcpy(&length, bytes.data() + 12, sizeof(length));
  if (bytes.compare(16, 4, "JSON") != 0 || length > bytes.size() - 20) {
    return "";
  }
  return bytes.substr(20, length);
}

// Refuses a glTF whose buffers or images name files (URIs other than data:
// URIs): bytes parsed in memory have no folder to resolve them in.
absl::Status CheckNoExternalFiles(const std::string& bytes,
                                  const std::string& ext,
                                  const std::string& path) {
  const nlohmann::json json =
      nlohmann::json::parse(GltfJson(bytes, ext), nullptr,
                            /*allow_exceptions=*/false);
  if (!json.is_object()) return absl::OkStatus();
  for (const char* list : {"buffers", "images"}) {
    auto it = json.find(list);
    if (it == json.end() || !it->is_array()) continue;
    for (const nlohmann::json& item : *it) {
      if (!item.is_object()) continue;
      auto uri = item.find("uri");
      if (uri == item.end() || !uri->is_string()) continue;
      const std::string& value = uri->get_ref<const std::string&>();
      if (value.compare(0, 5, "data:") != 0) {
        return absl::InvalidArgumentError(absl::StrCat(
            path, ": ", list, " refer to the file '", value.substr(0, 200),
            "', which glTF bytes in memory cannot resolve"));
      }
    }
  }
  return absl::OkStatus();
}

// What tinygltf reads of a glTF's external buffers (images are not read,
// tiny_gltf_impl.cc), through FsCallbacks: only files in the glTF's folder
// (tinygltf would also look in the working directory; none for bytes from
// memory), only regular files (a FIFO or device would block or never end),
// each counted against what is left of limits.max_file_bytes, the glTF's
// own bytes included, before it is read (tinygltf reads a whole file before
// comparing it with the buffer's byteLength, and reads a file again for
// every buffer that names it).
class ExternalFiles {
 public:
  ExternalFiles(const std::string& gltf_path, const std::string& folder,
                int64_t gltf_bytes, const ReadLimits& limits)
      : gltf_path_(gltf_path),
        folder_(folder),
        read_(gltf_bytes),
        limit_(limits.max_file_bytes) {}

  tinygltf::FsCallbacks Callbacks() {
    return {&Exists, &AsIs, &Read, &RefuseWrite, this};
  }
  // RESOURCE_EXHAUSTED once a file was refused for the limit; OK otherwise.
  const absl::Status& status() const { return status_; }

 private:
  static bool Exists(const std::string& path, void* self) {
    const std::string& folder = Self(self)->folder_;
    std::error_code ec;
    return !folder.empty() && path.compare(0, folder.size(), folder) == 0 &&
           std::filesystem::exists(path, ec);
  }
  static std::string AsIs(const std::string& path, void*) { return path; }
  static bool RefuseWrite(std::string* err, const std::string&,
                          const std::vector<unsigned char>&, void*) {
    *err = "nfdt does not write glTF side files";
    return false;
  }
  static bool Read(std::vector<unsigned char>* out, std::string* err,
                   const std::string& path, void* self_pointer) {
    ExternalFiles* self = Self(self_pointer);
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {
      *err = "not a regular file";
      return false;
    }
    const uintmax_t size = std::filesystem::file_size(path, ec);
    if (ec) {
      *err = ec.message();
      return false;
    }
    const int64_t total =
        self->read_ + static_cast<int64_t>(std::min<uintmax_t>(
                          size, std::numeric_limits<int64_t>::max() / 2));
    absl::Status s = CheckLimit(
        absl::StrCat(self->gltf_path_, " with its external file '", path, "'"),
        total, self->limit_, "bytes");
    if (!s.ok()) {
      if (self->status_.ok()) self->status_ = s;
      *err = std::string(s.message());
      return false;
    }
    std::ifstream in(path, std::ios::binary);
    out->resize(size);
    in.read(reinterpret_cast<char*>(out->data()),
            static_cast<std::streamsize>(size));
    if (!in || in.gcount() != static_cast<std::streamsize>(size)) {
      *err = "read failed";
      return false;
    }
    self->read_ = total;
    return true;
  }
  static ExternalFiles* Self(void* p) { return static_cast<ExternalFiles*>(p); }

  const std::string gltf_path_;
  const std::string folder_;
  int64_t read_;  // bytes read so far, the glTF's own included
  const int64_t limit_;
  absl::Status status_;
};

}  // namespace

absl::StatusOr<Rig> ParseGltfRig(const std::string& bytes,
                                 const std::string& ext,
                                 const std::string& path,
                                 const std::string& folder,
                                 const ReadLimits& limits) {
  if (bytes.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": file is empty"));
  }
  // tinygltf takes the size as unsigned int.
  NFDT_RETURN_IF_ERROR(
      CheckLimit(path, static_cast<int64_t>(bytes.size()),
                 std::min<int64_t>(limits.max_file_bytes,
                                   std::numeric_limits<unsigned int>::max()),
                 "bytes"));
  if (folder.empty()) {
    NFDT_RETURN_IF_ERROR(CheckNoExternalFiles(bytes, ext, path));
  }
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(&SkipImage, nullptr);
  ExternalFiles external(path, folder, static_cast<int64_t>(bytes.size()),
                         limits);
  loader.SetFsCallbacks(external.Callbacks());
  tinygltf::Model model;
  std::string err, warn;
  bool ok;
  if (ext == "glb") {
    ok = loader.LoadBinaryFromMemory(
        &model, &err, &warn,
        reinterpret_cast<const unsigned char*>(bytes.data()),
        static_cast<unsigned int>(bytes.size()), folder);
  } else {
    ok = loader.LoadASCIIFromString(&model, &err, &warn, bytes.data(),
                                    static_cast<unsigned int>(bytes.size()),
                                    folder);
  }
  if (!ok) {
    if (!external.status().ok()) return external.status();
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": not a readable glTF file: ", err));
  }
  const tinygltf::Mesh* gmesh = nullptr;
  for (const tinygltf::Mesh& m : model.meshes) {
    if (!m.primitives.empty()) {
      gmesh = &m;
      break;
    }
  }
  if (gmesh == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": holds no mesh"));
  }
  Rig rig;
  Mesh& mesh = rig.neutral;
  std::vector<double> pos, uv, nrm, idx;
  std::vector<double> all_uv, all_nrm;
  bool has_uv = true, has_nrm = true;
  const size_t num_targets = gmesh->primitives[0].targets.size();
  NFDT_RETURN_IF_ERROR(CheckLimit(path, static_cast<int64_t>(num_targets),
                                  limits.max_shapes, "morph targets"));
  int64_t base = 0;
  std::vector<double> all_pos;
  std::vector<std::vector<double>> all_targets(num_targets);
  for (size_t p = 0; p < gmesh->primitives.size(); ++p) {
    const tinygltf::Primitive& prim = gmesh->primitives[p];
    const std::string what =
        absl::StrCat(path, ": mesh '", gmesh->name, "' primitive ", p);
    if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != -1) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": mode ", prim.mode, " is not triangles"));
    }
    auto position = prim.attributes.find("POSITION");
    if (position == prim.attributes.end()) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": no POSITION"));
    }
    NFDT_RETURN_IF_ERROR(ReadAccessor(model, position->second, 3,
                                      limits.max_vertices - base, what, &pos));
    const size_t nv = pos.size() / 3;
    // The neutral and every morph target hold all vertices read so far.
    NFDT_RETURN_IF_ERROR(CheckLimit(
        path,
        (base + static_cast<int64_t>(nv)) *
            (1 + static_cast<int64_t>(num_targets)),
        limits.max_total_vertices, "vertices over the neutral and its shapes"));
    all_pos.insert(all_pos.end(), pos.begin(), pos.end());
    auto texcoord = prim.attributes.find("TEXCOORD_0");
    if (has_uv && texcoord != prim.attributes.end()) {
      NFDT_RETURN_IF_ERROR(
          ReadAccessor(model, texcoord->second, 2, nv, what, &uv));
      if (uv.size() != nv * 2) {
        return absl::InvalidArgumentError(
            absl::StrCat(what, ": TEXCOORD_0 count differs from POSITION"));
      }
      all_uv.insert(all_uv.end(), uv.begin(), uv.end());
    } else {
      has_uv = false;
    }
    auto normal = prim.attributes.find("NORMAL");
    if (has_nrm && normal != prim.attributes.end()) {
      NFDT_RETURN_IF_ERROR(
          ReadAccessor(model, normal->second, 3, nv, what, &nrm));
      if (nrm.size() != nv * 3) {
        return absl::InvalidArgumentError(
            absl::StrCat(what, ": NORMAL count differs from POSITION"));
      }
      all_nrm.insert(all_nrm.end(), nrm.begin(), nrm.end());
    } else {
      has_nrm = false;
    }
    if (prim.indices >= 0) {
      NFDT_RETURN_IF_ERROR(
          ReadAccessor(model, prim.indices, 1,
                       3 * (limits.max_faces - mesh.num_faces()), what, &idx));
    } else {
      idx.resize(nv);
      for (size_t i = 0; i < nv; ++i) idx[i] = static_cast<double>(i);
    }
    if (idx.size() % 3 != 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": ", idx.size(),
                       " indices is not a whole number of triangles"));
    }
    for (size_t t = 0; t < idx.size(); t += 3) {
      int32_t tri[3];
      for (int c = 0; c < 3; ++c) {
        // Written so that a NaN (a float index accessor) fails too.
        if (!(idx[t + c] >= 0 && idx[t + c] < nv)) {
          return absl::InvalidArgumentError(
              absl::StrCat(what, ": triangle ", t / 3, " refers to vertex ",
                           idx[t + c], " of ", nv));
        }
        tri[c] = static_cast<int32_t>(base) + static_cast<int32_t>(idx[t + c]);
      }
      mesh.faces.Add(tri, 3);
    }
    if (prim.targets.size() != num_targets) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": has ", prim.targets.size(),
                       " morph targets, primitive 0 has ", num_targets));
    }
    for (size_t t = 0; t < num_targets; ++t) {
      auto tp = prim.targets[t].find("POSITION");
      std::vector<double> delta(nv * 3, 0.0);
      if (tp != prim.targets[t].end()) {
        NFDT_RETURN_IF_ERROR(ReadAccessor(model, tp->second, 3, nv,
                                          absl::StrCat(what, " target ", t),
                                          &delta));
        if (delta.size() != nv * 3) {
          return absl::InvalidArgumentError(
              absl::StrCat(what, ": morph target ", t, " has ",
                           delta.size() / 3, " vertices, POSITION has ", nv));
        }
      }
      // Added in float32, as renderers do; see the top of the file.
      for (size_t i = 0; i < delta.size(); ++i) {
        delta[i] = static_cast<float>(static_cast<float>(pos[i]) +
                                      static_cast<float>(delta[i]));
      }
      all_targets[t].insert(all_targets[t].end(), delta.begin(), delta.end());
    }
    base += static_cast<int64_t>(nv);
  }
  const int nv = static_cast<int>(base);
  mesh.positions = Eigen::Map<const Positions>(all_pos.data(), nv, 3);
  if (has_uv) {
    mesh.uvs = Eigen::Map<const TexCoords>(all_uv.data(), nv, 2);
    mesh.uv_corners = mesh.faces.corners;
  }
  if (has_nrm) {
    mesh.normals = Eigen::Map<const Positions>(all_nrm.data(), nv, 3);
    mesh.normal_corners = mesh.faces.corners;
  }
  std::vector<std::string> names;
  if (gmesh->extras.Has("targetNames") &&
      gmesh->extras.Get("targetNames").IsArray()) {
    const tinygltf::Value& list = gmesh->extras.Get("targetNames");
    for (size_t i = 0; i < list.ArrayLen(); ++i) {
      names.push_back(list.Get(static_cast<int>(i)).IsString()
                          ? list.Get(static_cast<int>(i)).Get<std::string>()
                          : "");
    }
  }
  for (size_t t = 0; t < num_targets; ++t) {
    Blendshape shape;
    shape.name = t < names.size() && !names[t].empty()
                     ? names[t]
                     : absl::StrCat("target_", t);
    shape.positions = Eigen::Map<const Positions>(all_targets[t].data(), nv, 3);
    rig.shapes.push_back(std::move(shape));
  }
  absl::Status s = rig.Validate();
  if (!s.ok()) return WithPath(path, s);
  return rig;
}

absl::StatusOr<Rig> ReadGltfRig(const std::string& path,
                                const ReadLimits& limits) {
  NFDT_ASSIGN_OR_RETURN(std::string bytes, ReadFileBounded(path, limits));
  const size_t slash = path.find_last_of('/');
  const std::string folder =
      slash == std::string::npos ? "./" : path.substr(0, slash + 1);
  return ParseGltfRig(bytes, FileExtension(path), path, folder, limits);
}

absl::Status WriteGltfRig(const std::string& path, const Rig& rig) {
  const Mesh& mesh = rig.neutral;
  const int nv = mesh.num_vertices();
  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "nfdt";
  model.asset.extras = tinygltf::Value(
      tinygltf::Value::Object{{"units", tinygltf::Value(std::string("mm"))}});
  model.buffers.emplace_back();

  std::vector<float> neutral(static_cast<size_t>(nv) * 3);
  for (int i = 0; i < nv * 3; ++i) {
    neutral[i] = static_cast<float>(mesh.positions.data()[i]);
  }
  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.attributes["POSITION"] = AddFloatAccessor(
      &model, neutral, 3, /*with_bounds=*/true, TINYGLTF_TARGET_ARRAY_BUFFER);
  std::vector<float> values;
  if (PerVertexValues(mesh, mesh.normals, mesh.normal_corners, &values)) {
    prim.attributes["NORMAL"] = AddFloatAccessor(&model, values, 3, false,
                                                 TINYGLTF_TARGET_ARRAY_BUFFER);
  }
  if (PerVertexValues(mesh, mesh.uvs, mesh.uv_corners, &values)) {
    prim.attributes["TEXCOORD_0"] = AddFloatAccessor(
        &model, values, 2, false, TINYGLTF_TARGET_ARRAY_BUFFER);
  }
  // Indices: fan-triangulated polygons, uint32.
  const Triangles tris = Triangulate(mesh.faces);
  if (tris.rows() > 0) {
    std::vector<unsigned char>& buffer = model.buffers[0].data;
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = buffer.size();
    view.byteLength = static_cast<size_t>(tris.size()) * 4;
    view.target = TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER;
    buffer.resize(buffer.size() + view.byteLength);
    for (Eigen::Index i = 0; i < tris.size(); ++i) {
      const uint32_t u = static_cast<uint32_t>(tris.data()[i]);
      std::memcpy(buffer.data() + view.byteOffset + i * 4, &u, 4);
    }
    model.bufferViews.push_back(view);
    tinygltf::Accessor a;
    a.bufferView = static_cast<int>(model.bufferViews.size()) - 1;
    a.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    a.count = static_cast<size_t>(tris.size());
    a.type = TINYGLTF_TYPE_SCALAR;
    model.accessors.push_back(a);
    prim.indices = static_cast<int>(model.accessors.size()) - 1;
  }
  tinygltf::Value::Array names;
  for (const Blendshape& shape : rig.shapes) {
    std::vector<float> delta(neutral.size());
    for (size_t i = 0; i < delta.size(); ++i) {
      delta[i] =
          ExactDelta(neutral[i], static_cast<float>(shape.positions.data()[i]));
    }
    prim.targets.push_back(
        {{"POSITION", AddFloatAccessor(&model, delta, 3, true,
                                       TINYGLTF_TARGET_ARRAY_BUFFER)}});
    names.emplace_back(shape.name);
  }
  tinygltf::Mesh gmesh;
  gmesh.name = FileStem(path);
  gmesh.primitives.push_back(prim);
  if (!rig.shapes.empty()) {
    gmesh.extras = tinygltf::Value(tinygltf::Value::Object{
        {"targetNames", tinygltf::Value(std::move(names))}});
    gmesh.weights.assign(rig.shapes.size(), 0.0);
  }
  model.meshes.push_back(std::move(gmesh));
  tinygltf::Node node;
  node.mesh = 0;
  node.name = FileStem(path);
  model.nodes.push_back(node);
  tinygltf::Scene scene;
  scene.nodes.push_back(0);
  model.scenes.push_back(scene);
  model.defaultScene = 0;

  tinygltf::TinyGLTF writer;
  std::ostringstream stream;
  const bool binary = FileExtension(path) == "glb";
  if (!writer.WriteGltfSceneToStream(&model, stream, /*prettyPrint=*/!binary,
                                     binary)) {
    return absl::InternalError(absl::StrCat(path, ": glTF writing failed"));
  }
  return WriteFileAtomically(path, stream.str());
}

}  // namespace nfdt::io_internal
