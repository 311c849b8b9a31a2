// The one place the server converts nfdt.v1 messages to core types and back.
// Every decoder validates and names the field (and frame) in its error.
#ifndef NFDT_SERVER_WIRE_H_
#define NFDT_SERVER_WIRE_H_

#include <string>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/nn/engine.h"
#include "nfdt/v1/nfdt.pb.h"

namespace nfdt::service {

// A target neutral from a Draco mesh buffer; checks vertex count against
// `max_vertices` (RESOURCE_EXHAUSTED) and finiteness (INVALID_ARGUMENT).
absl::StatusOr<Mesh> DecodeNeutral(const std::string& draco, int max_vertices,
                                   const std::string& field);

// Template positions of one frame (#Vtemplate by 3, millimetres), decoded
// absolute or relative to `template_neutral` as `encoding` says. `what`
// prefixes errors ("frame 12").
absl::StatusOr<Positions> DecodeTemplatePositions(
    const std::string& draco, v1::FrameEncoding encoding,
    const Positions& template_neutral, const std::string& what);

// Fills `out` with `displacements` (#V by 3, millimetres) in `encoding`.
void EncodeDisplacements(const Positions& displacements,
                         v1::DisplacementEncoding encoding,
                         v1::Displacements* out);

void FillInfo(const ModelInfo& info, v1::GetInfoResponse* out);

// Engine target options from a request's LengthUnit; INVALID_ARGUMENT naming
// `field` for a value this build does not know.
absl::StatusOr<TargetOptions> DecodeTargetUnits(int units,
                                                const std::string& field);

}  // namespace nfdt::service

#endif  // NFDT_SERVER_WIRE_H_
