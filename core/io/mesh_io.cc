#include "core/io/mesh_io.h"

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <set>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "core/base/files.h"
#include "core/base/parallel.h"
#include "core/base/status_macros.h"
#include "core/io/draco_codec.h"
#include "core/io/io_internal.h"
#include "core/io/obj_format.h"

namespace nfdt {
namespace fs = std::filesystem;

namespace io_internal {

absl::Status WithPath(const std::string& path, const absl::Status& s) {
  if (s.ok() || absl::StartsWith(s.message(), path)) return s;
  return absl::Status(s.code(), absl::StrCat(path, ": ", s.message()));
}

absl::StatusOr<nlohmann::json> ReadJsonFile(const std::string& path) {
  NFDT_ASSIGN_OR_RETURN(std::string text, ReadFileBounded(path, ReadLimits()));
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": not valid JSON: ", e.what()));
  }
}

bool IsMeshExtension(const std::string& ext) {
  return ext == "obj" || ext == "ply" || ext == "off" || ext == "stl" ||
         ext == "glb" || ext == "gltf" || ext == "drc";
}

}  // namespace io_internal

using io_internal::WithPath;

namespace {

absl::StatusOr<Mesh> ReadMeshUnvalidated(const std::string& path,
                                         const ReadLimits& limits) {
  const std::string ext = FileExtension(path);
  if (ext == "obj") {
    NFDT_ASSIGN_OR_RETURN(std::string text,
                          io_internal::ReadFileBounded(path, limits));
    return ParseObj(text, path, limits);
  }
  if (ext == "ply" || ext == "off" || ext == "stl") {
    return io_internal::ReadOpenMeshFile(path, limits);
  }
  if (ext == "glb" || ext == "gltf") {
    NFDT_ASSIGN_OR_RETURN(Rig rig, io_internal::ReadGltfRig(path, limits));
    return std::move(rig.neutral);
  }
  if (ext == "drc") {
    NFDT_ASSIGN_OR_RETURN(std::string bytes,
                          io_internal::ReadFileBounded(path, limits));
    absl::StatusOr<Mesh> mesh = DecodeMeshDraco(bytes, limits);
    if (!mesh.ok()) return WithPath(path, mesh.status());
    return mesh;
  }
  return absl::InvalidArgumentError(
      absl::StrCat(path, ": unknown mesh extension '", ext,
                   "' (expected obj, ply, off, stl, glb, gltf or drc)"));
}

// Positions of one frame or shape file: OBJ takes the fast path that skips
// faces, other formats are read whole.
absl::StatusOr<Positions> ReadPositions(const std::string& path,
                                        const ReadLimits& limits) {
  if (FileExtension(path) == "obj") {
    NFDT_ASSIGN_OR_RETURN(std::string text,
                          io_internal::ReadFileBounded(path, limits));
    NFDT_ASSIGN_OR_RETURN(Positions p, ParseObjPositions(text, path, limits));
    if (p.rows() == 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": mesh has no vertices"));
    }
    return p;
  }
  NFDT_ASSIGN_OR_RETURN(Mesh mesh, ReadMesh(path, limits));
  return std::move(mesh.positions);
}

// Reads `paths` in parallel; the first failure (in path order) is returned.
// Their vertices together may not pass `vertex_budget`: once they do, the
// files not yet read are skipped, so memory stays within the budget plus one
// file per thread.
absl::StatusOr<std::vector<Positions>> ReadAllPositions(
    const std::vector<std::string>& paths, const ReadLimits& limits,
    int64_t vertex_budget) {
  std::vector<absl::StatusOr<Positions>> read(paths.size());
  std::atomic<int64_t> total{0};
  ParallelFor(0, static_cast<int>(paths.size()), [&](int i) {
    if (total.load() > vertex_budget) {
      read[i] = CheckLimit(paths[i], total.load(), vertex_budget,
                           "vertices read before this file");
      return;
    }
    read[i] = ReadPositions(paths[i], limits);
    if (read[i].ok() && (total += read[i]->rows()) > vertex_budget) {
      read[i] = CheckLimit(paths[i], total.load(), vertex_budget,
                           "vertices read with the files before it");
    }
  });
  std::vector<Positions> out;
  out.reserve(paths.size());
  for (auto& r : read) {
    if (!r.ok()) return r.status();
    out.push_back(std::move(r).value());
  }
  return out;
}

// Mesh files of a folder, sorted by file name.
std::vector<std::string> MeshFilesIn(const std::string& folder) {
  std::vector<std::string> files;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(folder, ec)) {
    if (!entry.is_regular_file(ec)) continue;
    const std::string name = entry.path().filename().string();
    if (name.empty() || name[0] == '.') continue;
    if (io_internal::IsMeshExtension(FileExtension(name))) {
      files.push_back(entry.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

absl::Status CheckVertexCounts(const std::vector<std::string>& paths,
                               const std::vector<Positions>& frames,
                               int expected_vertices) {
  for (size_t i = 0; i < frames.size(); ++i) {
    const int want = expected_vertices >= 0
                         ? expected_vertices
                         : static_cast<int>(frames[0].rows());
    if (frames[i].rows() != want) {
      return absl::InvalidArgumentError(absl::StrCat(
          paths[i], ": frame has ", frames[i].rows(), " vertices, expected ",
          want, expected_vertices >= 0 ? "" : " (as the first frame)"));
    }
  }
  return absl::OkStatus();
}

// Checks a printf pattern has exactly one integer conversion (%d, %04d, at
// most 2 width digits) and no other conversion, so formatting it with one
// int is safe and short.
bool IsFramePattern(const std::string& pattern) {
  int conversions = 0;
  for (size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] != '%') continue;
    ++i;
    if (i < pattern.size() && pattern[i] == '%') continue;
    const size_t width_start = i;
    while (i < pattern.size() &&
           std::isdigit(static_cast<unsigned char>(pattern[i]))) {
      ++i;
    }
    if (i - width_start > 2) return false;
    if (i >= pattern.size() || pattern[i] != 'd') return false;
    ++conversions;
  }
  return conversions == 1;
}

std::string FormatFrame(const std::string& pattern, int index) {
  char buffer[4096];
  std::snprintf(buffer, sizeof(buffer), pattern.c_str(), index);
  return buffer;
}

}  // namespace

absl::StatusOr<Mesh> ReadMesh(const std::string& path,
                              const ReadLimits& limits) {
  NFDT_RETURN_IF_ERROR(limits.Validate());
  NFDT_ASSIGN_OR_RETURN(Mesh mesh, ReadMeshUnvalidated(path, limits));
  NFDT_RETURN_IF_ERROR(WithPath(path, mesh.Validate()));
  return mesh;
}

absl::Status WriteMesh(const std::string& path, const Mesh& mesh) {
  NFDT_RETURN_IF_ERROR(WithPath(path, mesh.Validate()));
  const std::string ext = FileExtension(path);
  if (ext == "obj") return WriteFileAtomically(path, FormatObj(mesh));
  if (ext == "ply" || ext == "off" || ext == "stl") {
    return io_internal::WriteOpenMeshFile(path, mesh);
  }
  if (ext == "glb" || ext == "gltf") {
    Rig rig;
    rig.neutral = mesh;
    return io_internal::WriteGltfRig(path, rig);
  }
  if (ext == "drc") {
    absl::StatusOr<std::string> bytes = EncodeMeshDraco(mesh);
    if (!bytes.ok()) return WithPath(path, bytes.status());
    return WriteFileAtomically(path, *bytes);
  }
  return absl::InvalidArgumentError(
      absl::StrCat(path, ": unknown mesh extension '", ext,
                   "' (expected obj, ply, off, stl, glb, gltf or drc)"));
}

absl::StatusOr<Mesh> ReadTemplateNeutral(const std::string& path,
                                         const ReadLimits& limits) {
  absl::StatusOr<Rig> rig = ReadRig(path, limits);
  if (rig.ok()) return std::move(rig->neutral);
  absl::StatusOr<Mesh> mesh = ReadMesh(path, limits);
  if (mesh.ok()) return mesh;
  return rig.status();
}

absl::StatusOr<Rig> ReadRig(const std::string& path, const ReadLimits& limits) {
  NFDT_RETURN_IF_ERROR(limits.Validate());
  std::error_code ec;
  Rig rig;
  if (!fs::is_directory(path, ec)) {
    const std::string ext = FileExtension(path);
    if (ext != "glb" && ext != "gltf") {
      if (!fs::exists(path, ec)) {
        return absl::NotFoundError(absl::StrCat(path, ": no such rig"));
      }
      return absl::InvalidArgumentError(absl::StrCat(
          path, ": a rig is a .glb/.gltf file or a folder with neutral.obj"));
    }
    NFDT_ASSIGN_OR_RETURN(rig, io_internal::ReadGltfRig(path, limits));
  } else {
    std::vector<std::string> files = MeshFilesIn(path);
    std::string neutral_path;
    std::vector<std::string> shape_paths;
    for (const std::string& f : files) {
      if (FileStem(f) == "neutral") {
        if (neutral_path.empty() || FileExtension(f) == "obj") neutral_path = f;
      } else {
        shape_paths.push_back(f);
      }
    }
    if (neutral_path.empty()) {
      return absl::NotFoundError(
          absl::StrCat(path, ": rig folder has no neutral.obj"));
    }
    NFDT_RETURN_IF_ERROR(CheckLimit(path,
                                    static_cast<int64_t>(shape_paths.size()),
                                    limits.max_shapes, "shape files"));
    NFDT_ASSIGN_OR_RETURN(rig.neutral, ReadMesh(neutral_path, limits));
    NFDT_ASSIGN_OR_RETURN(std::vector<Positions> shapes,
                          ReadAllPositions(shape_paths, limits,
                                           limits.max_total_vertices -
                                               rig.neutral.num_vertices()));
    std::set<std::string> names;
    for (size_t i = 0; i < shapes.size(); ++i) {
      const std::string name = FileStem(shape_paths[i]);
      if (!names.insert(name).second) {
        return absl::InvalidArgumentError(absl::StrCat(
            shape_paths[i], ": shape '", name,
            "' also exists with another extension in the rig folder"));
      }
      if (shapes[i].rows() != rig.neutral.num_vertices()) {
        return absl::InvalidArgumentError(absl::StrCat(
            shape_paths[i], ": shape has ", shapes[i].rows(),
            " vertices but the neutral has ", rig.neutral.num_vertices()));
      }
      rig.shapes.push_back({name, std::move(shapes[i])});
    }
  }
  NFDT_RETURN_IF_ERROR(WithPath(path, rig.Validate()));
  return rig;
}

absl::Status WriteRig(const std::string& path, const Rig& rig) {
  NFDT_RETURN_IF_ERROR(WithPath(path, rig.Validate()));
  const std::string ext = FileExtension(path);
  if (ext == "glb" || ext == "gltf")
    return io_internal::WriteGltfRig(path, rig);
  for (const Blendshape& shape : rig.shapes) {
    if (shape.name == "neutral" ||
        shape.name.find_first_of("/\\") != std::string::npos ||
        shape.name == "." || shape.name == "..") {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": shape name '", shape.name,
                       "' cannot be a file name in a rig folder"));
    }
  }
  NFDT_RETURN_IF_ERROR(MakeDirectories(path));
  NFDT_RETURN_IF_ERROR(
      WriteMesh((fs::path(path) / "neutral.obj").string(), rig.neutral));
  // Shapes carry the neutral's faces and UVs so each file opens on its own in
  // a DCC tool; the neutral's normals would be wrong for a shape, so they go.
  std::vector<absl::Status> written(rig.shapes.size());
  ParallelFor(0, rig.num_shapes(), [&](int i) {
    Mesh shape;
    shape.positions = rig.shapes[i].positions;
    shape.faces = rig.neutral.faces;
    shape.uvs = rig.neutral.uvs;
    shape.uv_corners = rig.neutral.uv_corners;
    written[i] = WriteFileAtomically(
        (fs::path(path) / (rig.shapes[i].name + ".obj")).string(),
        FormatObj(shape));
  });
  for (const absl::Status& s : written) NFDT_RETURN_IF_ERROR(s);
  return absl::OkStatus();
}

absl::StatusOr<std::vector<Positions>> ReadFrames(const std::string& input,
                                                  int expected_vertices,
                                                  const ReadLimits& limits) {
  NFDT_RETURN_IF_ERROR(limits.Validate());
  std::error_code ec;
  std::vector<std::string> paths;
  std::vector<Positions> frames;
  const std::string ext = FileExtension(input);
  if (fs::is_directory(input, ec)) {
    paths = MeshFilesIn(input);
    if (paths.empty()) {
      return absl::NotFoundError(
          absl::StrCat(input, ": folder holds no mesh files"));
    }
    NFDT_RETURN_IF_ERROR(CheckLimit(input, static_cast<int64_t>(paths.size()),
                                    limits.max_frames, "frame files"));
    NFDT_ASSIGN_OR_RETURN(
        frames, ReadAllPositions(paths, limits, limits.max_total_vertices));
  } else if (input.find('%') != std::string::npos) {
    if (!IsFramePattern(input)) {
      return absl::InvalidArgumentError(
          absl::StrCat(input,
                       ": a frame pattern needs exactly one integer conversion "
                       "such as %04d"));
    }
    int first = FileExists(FormatFrame(input, 0)) ? 0 : 1;
    for (int i = first; FileExists(FormatFrame(input, i)); ++i) {
      if (static_cast<int64_t>(paths.size()) >= limits.max_frames) {
        return CheckLimit(input, limits.max_frames + 1, limits.max_frames,
                          "or more frame files");
      }
      paths.push_back(FormatFrame(input, i));
    }
    if (paths.empty()) {
      return absl::NotFoundError(
          absl::StrCat(input, ": no frame found (tried indices 0 and 1)"));
    }
    NFDT_ASSIGN_OR_RETURN(
        frames, ReadAllPositions(paths, limits, limits.max_total_vertices));
  } else if (ext == "pc2") {
    NFDT_ASSIGN_OR_RETURN(frames, ReadPointCache(input, limits));
    paths.assign(frames.size(), input);
  } else if (ext == "glb" || ext == "gltf") {
    NFDT_ASSIGN_OR_RETURN(Rig rig, io_internal::ReadGltfRig(input, limits));
    NFDT_RETURN_IF_ERROR(CheckLimit(input, rig.num_shapes(), limits.max_frames,
                                    "morph targets as frames"));
    for (Blendshape& shape : rig.shapes) {
      frames.push_back(std::move(shape.positions));
      paths.push_back(
          absl::StrCat(input, " (morph target '", shape.name, "')"));
    }
  } else if (!fs::exists(input, ec)) {
    return absl::NotFoundError(absl::StrCat(input, ": no such file or folder"));
  } else {
    return absl::InvalidArgumentError(absl::StrCat(
        input,
        ": frames come from a .pc2, a .glb, a folder of meshes or a "
        "printf pattern"));
  }
  NFDT_RETURN_IF_ERROR(CheckVertexCounts(paths, frames, expected_vertices));
  return frames;
}

}  // namespace nfdt
