// Helpers shared by the nfdt_io sources; not part of the library's interface.
#ifndef NFDT_CORE_IO_IO_INTERNAL_H_
#define NFDT_CORE_IO_IO_INTERNAL_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/io/read_limits.h"
#include "nlohmann/json.hpp"

namespace nfdt::io_internal {

// Returns `s` with "<path>: " in front of its message unless it already
// starts with the path.
absl::Status WithPath(const std::string& path, const absl::Status& s);

// ReadFileToString, refusing (RESOURCE_EXHAUSTED) a file over
// limits.max_file_bytes before reading it.
absl::StatusOr<std::string> ReadFileBounded(const std::string& path,
                                            const ReadLimits& limits);

// Reads and parses a JSON file: NOT_FOUND when missing, INVALID_ARGUMENT
// "<path>: not valid JSON: ..." when it does not parse (the one place the
// parser's exceptions become a status).
absl::StatusOr<nlohmann::json> ReadJsonFile(const std::string& path);

// True for the extensions ReadMesh understands.
bool IsMeshExtension(const std::string& ext);

// Format back ends (openmesh_io.cc, gltf_io.cc, point_cache.cc). The Parse
// functions read the bytes of a file in memory; `path` names it in messages
// and `ext` (lower case, "glb" or "gltf") picks the format. Every back end
// enforces `limits` before allocating for declared counts.
absl::StatusOr<Mesh> ReadOpenMeshFile(const std::string& path,
                                      const ReadLimits& limits);
absl::Status WriteOpenMeshFile(const std::string& path, const Mesh& mesh);
// External buffers and images are resolved in `folder` ("dir/"); with an
// empty `folder` (bytes from memory) a file URI is refused.
absl::StatusOr<Rig> ParseGltfRig(const std::string& bytes,
                                 const std::string& ext,
                                 const std::string& path,
                                 const std::string& folder,
                                 const ReadLimits& limits);
absl::StatusOr<Rig> ReadGltfRig(const std::string& path,
                                const ReadLimits& limits);
absl::Status WriteGltfRig(const std::string& path, const Rig& rig);
absl::StatusOr<std::vector<Positions>> ParsePointCache(
    const std::string& bytes, const std::string& path,
    const ReadLimits& limits);

}  // namespace nfdt::io_internal

#endif  // NFDT_CORE_IO_IO_INTERNAL_H_
