// The one place the server converts nfdt.v1 messages to core types and back.
// Every decoder validates and names the field (and frame) in its error.
#ifndef NFDT_SERVER_WIRE_H_
#define NFDT_SERVER_WIRE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/nn/engine.h"
#include "nfdt/v1/nfdt.pb.h"

namespace nfdt::service {

// The largest |coordinate| accepted in a frame (millimetres) or a target
// neutral (its units), and the largest |displacement| answered: beyond these
// the network's answer is meaningless (a 1e30 coordinate makes every output
// non-finite), so such input is refused and such output is an error.
inline constexpr double kMaxCoordinate = 1e5;
inline constexpr double kMaxDisplacement = 1e5;

// A target neutral from a Draco mesh buffer and, when not empty, its
// polygons' corner counts (the request's neutral_face_sizes: each polygon
// the fan of that many corners' triangles, RegroupFans); checks vertex count
// against `max_vertices` (RESOURCE_EXHAUSTED), finiteness and kMaxCoordinate
// (INVALID_ARGUMENT), and that the sizes group the triangles
// (INVALID_ARGUMENT naming neutral_face_sizes).
absl::StatusOr<Mesh> DecodeNeutral(const std::string& draco,
                                   const std::vector<uint32_t>& face_sizes,
                                   int max_vertices, const std::string& field);

// A request's neutral_face_sizes, copied.
template <typename Message>
std::vector<uint32_t> FaceSizesOf(const Message& m) {
  return {m.neutral_face_sizes().begin(), m.neutral_face_sizes().end()};
}

// Template positions of one frame (#Vtemplate by 3, millimetres), decoded
// absolute or relative to `template_neutral` as `encoding` says; a buffer of
// another vertex count, non-finite values or a coordinate beyond
// kMaxCoordinate is INVALID_ARGUMENT. `what` prefixes errors ("frame 12").
absl::StatusOr<Positions> DecodeTemplatePositions(
    const std::string& draco, v1::FrameEncoding encoding,
    const Positions& template_neutral, const std::string& what);

// INVALID_ARGUMENT naming `what` and the vertex when a displacement is not
// finite or beyond kMaxDisplacement (the input gave no usable answer).
absl::Status CheckDisplacements(const Positions& displacements,
                                const std::string& what);

// Fills `out` with `displacements` (#V by 3, millimetres) in `encoding`.
void EncodeDisplacements(const Positions& displacements,
                         v1::DisplacementEncoding encoding,
                         v1::Displacements* out);

void FillInfo(const ModelInfo& info, v1::GetInfoResponse* out);

// How a request says its target neutral is read: its target_units
// (LengthUnit), target_up and target_front (Axis) fields; 0 is AUTO.
struct TargetReadingFields {
  int units = 0;
  int up = 0;
  int front = 0;
};
template <typename Message>
TargetReadingFields ReadingOf(const Message& m) {
  return {m.target_units(), m.target_up(), m.target_front()};
}

// Engine target options from those fields; INVALID_ARGUMENT naming the field
// for a value this build does not know, or target_front when it lies along
// target_up.
absl::StatusOr<TargetOptions> DecodeTargetReading(
    const TargetReadingFields& fields);

}  // namespace nfdt::service

#endif  // NFDT_SERVER_WIRE_H_
