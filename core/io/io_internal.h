// Helpers shared by the nfdt_io sources; not part of the library's interface.
#ifndef NFDT_CORE_IO_IO_INTERNAL_H_
#define NFDT_CORE_IO_IO_INTERNAL_H_

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "nlohmann/json.hpp"

namespace nfdt::io_internal {

// Returns `s` with "<path>: " in front of its message unless it already
// starts with the path.
absl::Status WithPath(const std::string& path, const absl::Status& s);

// Reads and parses a JSON file: NOT_FOUND when missing, INVALID_ARGUMENT
// "<path>: not valid JSON: ..." when it does not parse (the one place the
// parser's exceptions become a status).
absl::StatusOr<nlohmann::json> ReadJsonFile(const std::string& path);

// True for the extensions ReadMesh understands.
bool IsMeshExtension(const std::string& ext);

// Format back ends (openmesh_io.cc, gltf_io.cc).
absl::StatusOr<Mesh> ReadOpenMeshFile(const std::string& path);
absl::Status WriteOpenMeshFile(const std::string& path, const Mesh& mesh);
absl::StatusOr<Rig> ReadGltfRig(const std::string& path);
absl::Status WriteGltfRig(const std::string& path, const Rig& rig);

}  // namespace nfdt::io_internal

#endif  // NFDT_CORE_IO_IO_INTERNAL_H_
