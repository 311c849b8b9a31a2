// Draco codec for the wire: whole meshes (a target neutral, once) and frames
// (template positions per frame) as order-preserving sequential point clouds.
//
// Error bound: Draco quantises each axis over the bounding cube of the data
// (its largest side L) into 2^bits - 1 steps, so every decoded coordinate is
// within L / (2^bits - 1) / 2 of the original (half a quantisation step),
// plus float32 rounding (values travel as float32: 4 * FLT_EPSILON * the
// largest |coordinate|); MaxQuantisationError() returns that bound.
// position_bits = 0 sends float32 values unquantised.
//
// Decoding is bounded: the point and face counts a buffer declares are read
// from its header and checked against ReadLimits before Draco allocates for
// them, so a message of a few bytes cannot claim billions of points. Every
// decode error is INVALID_ARGUMENT except a count over a limit,
// RESOURCE_EXHAUSTED. Decoding is thread-safe (no shared state).
#ifndef NFDT_CORE_IO_DRACO_CODEC_H_
#define NFDT_CORE_IO_DRACO_CODEC_H_

#include <string>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/io/read_limits.h"

namespace nfdt {

struct DracoOptions {
  int position_bits = 14;  // quantisation bits per axis, 1..30 (0: lossless)
  int speed = 5;           // 0 = best compression ... 10 = fastest
};

// Whole mesh with connectivity (triangulated; quads are split). Vertex order
// is kept. Use for a target neutral sent once.
absl::StatusOr<std::string> EncodeMeshDraco(const Mesh& mesh,
                                            const DracoOptions& options = {});
// Decodes a mesh buffer (sequential or edgebreaker) of at most
// limits.max_vertices points and limits.max_faces triangles. A mesh's
// attribute descriptors sit behind its connectivity, so they are not checked
// before decoding: each point may carry up to 255 components of 8 bytes per
// attribute the buffer declares (pass a max_vertices that allows for that).
absl::StatusOr<Mesh> DecodeMeshDraco(const std::string& bytes,
                                     const ReadLimits& limits = {});

// Positions only (#V by 3, millimetres), as a sequential point cloud: the
// decoded vertex i is the encoded vertex i.
absl::StatusOr<std::string> EncodePositionsDraco(
    const Positions& positions, const DracoOptions& options = {});
// `expected_vertices` >= 0 rejects a buffer with another count before
// decoding it; any count is bounded by limits.max_vertices. The buffer must
// declare exactly one attribute, POSITION, float32 x 3 (checked before
// decoding, so the bytes per point are fixed).
absl::StatusOr<Positions> DecodePositionsDraco(const std::string& bytes,
                                               int expected_vertices = -1,
                                               const ReadLimits& limits = {});

// Frame encoder relative to a reference (e.g. the template neutral): encodes
// positions - reference, whose small range quantises much finer at the same
// bit count. The decoder must hold the same reference.
class DracoFrameCodec {
 public:
  DracoFrameCodec(Positions reference, DracoOptions options);
  absl::StatusOr<std::string> Encode(const Positions& frame) const;
  // Accepts only a buffer of num_vertices() points (checked before decoding).
  absl::StatusOr<Positions> Decode(const std::string& bytes) const;
  int num_vertices() const { return static_cast<int>(reference_.rows()); }

 private:
  Positions reference_;
  DracoOptions options_;
};

// Half a quantisation step for `positions` at `bits` (millimetres).
double MaxQuantisationError(const Positions& positions, int bits);

}  // namespace nfdt

#endif  // NFDT_CORE_IO_DRACO_CODEC_H_
