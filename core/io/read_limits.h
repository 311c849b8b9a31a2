// Bounds that every reader and decoder of nfdt_io enforces on what its input
// declares (vertex, face, shape and frame counts, file sizes), checked before
// memory is allocated for it: what a call allocates is bounded by these
// limits (about 24 bytes per vertex counted), never by a count a hostile or
// corrupt file or message claims.
//
// Exceeding a limit is RESOURCE_EXHAUSTED, with a message naming the file (or
// field), the declared count and the limit. The defaults hold a studio head
// or body rig and long shots (max_total_vertices allows about 6 GB); a
// service passes tighter ones.
//
//   ReadLimits limits;
//   limits.max_vertices = server_options.max_vertices;
//   NFDT_ASSIGN_OR_RETURN(Mesh neutral, DecodeMeshDraco(bytes, limits));
#ifndef NFDT_CORE_IO_READ_LIMITS_H_
#define NFDT_CORE_IO_READ_LIMITS_H_

#include <cstdint>
#include <string>

#include "absl/status/status.h"

namespace nfdt {

struct ReadLimits {
  // Size of one file read whole (mesh, rig, point cache, JSON), in bytes.
  int64_t max_file_bytes = int64_t{4} << 30;
  // Vertices (points) of one mesh, shape or frame.
  int64_t max_vertices = 4'000'000;
  // Faces of one mesh (polygons; triangles for formats that hold only those).
  int64_t max_faces = 8'000'000;
  // Corners of one polygon face.
  int64_t max_face_corners = 1'000;
  // Shapes of one rig (morph targets, or mesh files of a rig folder).
  int64_t max_shapes = 10'000;
  // Frames of one sequence (point cache frames, files of a folder or pattern).
  int64_t max_frames = 1'000'000;
  // Vertices over every mesh, shape and frame one call returns (24 bytes each
  // as doubles): the bound on a call's total memory. A glTF may share one
  // accessor among many morph targets, so file size alone does not bound it.
  int64_t max_total_vertices = 250'000'000;

  // INVALID_ARGUMENT naming the first limit that is not positive.
  absl::Status Validate() const;
};

// RESOURCE_EXHAUSTED "<what>: <count> <noun>, over the limit of <limit>"
// when count > limit; OK otherwise.
absl::Status CheckLimit(const std::string& what, int64_t count, int64_t limit,
                        const char* noun);

}  // namespace nfdt

#endif  // NFDT_CORE_IO_READ_LIMITS_H_
