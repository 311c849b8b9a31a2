// PLY, OFF and STL files checked the way OpenMesh 9 reads them, before
// openmesh_io.cc lets it read them. Internal to nfdt_io.
#ifndef NFDT_CORE_IO_OPENMESH_CHECKS_H_
#define NFDT_CORE_IO_OPENMESH_CHECKS_H_

#include <string>

#include "absl/status/statusor.h"
#include "core/io/read_limits.h"

namespace nfdt::io_internal {

// Counts a file's header declares; -1 where the format has none (a text
// STL).
struct DeclaredCounts {
  long vertices = -1;
  long faces = -1;
};

// The whole file `bytes` (its extension `ext`: "ply", "off" or "stl";
// `path` names it in messages) checked against what OpenMesh reads right
// and against `limits`, before OpenMesh reserves or reads anything: the
// header's grammar and counts (RESOURCE_EXHAUSTED over a limit), and for
// PLY (text and binary) and text OFF the body walked as OpenMesh walks it,
// every declared vertex and face present in values it reads whole, face
// sizes from 3 to limits.max_face_corners and indices below the vertex
// count (INVALID_ARGUMENT naming the line or byte). Returns the counts.
absl::StatusOr<DeclaredCounts> CheckOpenMeshInput(const std::string& bytes,
                                                  const std::string& ext,
                                                  const std::string& path,
                                                  const ReadLimits& limits);

}  // namespace nfdt::io_internal

#endif  // NFDT_CORE_IO_OPENMESH_CHECKS_H_
