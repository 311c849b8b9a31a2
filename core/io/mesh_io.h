// Reading and writing meshes, rigs and frame sequences. Vertex order is kept
// exactly: vertex i of a file is row i of Mesh::positions, always.
//
// Formats by extension: obj (own reader/writer: keeps order, UVs, normals,
// unreferenced vertices), ply / off / stl (OpenMesh), glb / gltf (tinygltf,
// morph targets = named blendshapes), drc (Draco mesh), pc2 (point cache:
// a sequence of frames of one topology, float32, the DCC standard).
//
// Every function returns a Status whose message starts with the file path.
// Every reader is bounded by its ReadLimits (read_limits.h): counts a file
// declares are checked before memory is allocated for them, and a count over
// a limit is RESOURCE_EXHAUSTED.
#ifndef NFDT_CORE_IO_MESH_IO_H_
#define NFDT_CORE_IO_MESH_IO_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/io/read_limits.h"

namespace nfdt {

// Reads one mesh (obj, ply, off, stl, glb/gltf neutral, drc). Validates it:
// indices in range, finite coordinates, at least one vertex.
absl::StatusOr<Mesh> ReadMesh(const std::string& path,
                              const ReadLimits& limits = {});

// Writes one mesh, format by extension, atomically (temp file + rename).
absl::Status WriteMesh(const std::string& path, const Mesh& mesh);

// A rig is a GLB/glTF with named morph targets, or a folder holding
// neutral.obj plus one mesh per shape (file name = shape name, any mesh
// extension). Shapes must match the neutral's vertex count; the message names
// the offending file. At most limits.max_shapes shapes.
absl::StatusOr<Rig> ReadRig(const std::string& path,
                            const ReadLimits& limits = {});
// The neutral of a template given as a rig (GLB or folder, as ReadRig) or
// as a single mesh file: what frames were authored against. The rig's
// error when it is neither.
absl::StatusOr<Mesh> ReadTemplateNeutral(const std::string& path,
                                         const ReadLimits& limits = {});
// Writes a GLB (path ends in .glb) or an OBJ folder (any other path).
absl::Status WriteRig(const std::string& path, const Rig& rig);

// Point cache (.pc2): #frames positions arrays of the same vertex count.
absl::StatusOr<std::vector<Positions>> ReadPointCache(
    const std::string& path, const ReadLimits& limits = {});
// Positions are stored as float32, so a written cache reads back rounded to
// float precision.
absl::Status WritePointCache(const std::string& path,
                             const std::vector<Positions>& frames,
                             double start_frame = 0, double sample_rate = 1);

// The header of a point cache, without reading its frames' values.
struct PointCacheInfo {
  int num_points = 0;
  int num_frames = 0;
  double start_frame = 0;
  double sample_rate = 1;
};
absl::StatusOr<PointCacheInfo> ReadPointCacheInfo(
    const std::string& path, const ReadLimits& limits = {});

// A sequence of frames of one topology, from:
//   - a .pc2 point cache,
//   - a folder of mesh files (sorted by name; frame i = i-th file),
//   - a printf pattern such as "shots/frame_%04d.obj" (from 0 or 1 upward
//     until the first missing index),
//   - a .glb rig: its morph targets, in order, as frames.
// Each frame must have `expected_vertices` vertices (-1: any, but all equal).
// At most limits.max_frames frames; a pattern's width is at most 2 digits.
absl::StatusOr<std::vector<Positions>> ReadFrames(
    const std::string& input, int expected_vertices = -1,
    const ReadLimits& limits = {});

}  // namespace nfdt

#endif  // NFDT_CORE_IO_MESH_IO_H_
