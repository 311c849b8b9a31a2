// Whether a template neutral is the one a model was trained for, and the
// mapping of frames authored against another neutral of the same topology.
// A model reads (frame - its own template neutral) as the expression, so
// frames authored against a neutral that lies even a millimetre away carry
// that offset as a spurious expression on every frame.
//
//   NFDT_RETURN_IF_ERROR(CheckTemplateMatches(model_neutral, "model.nfdt",
//                                             given, "rig.glb", {}));
#ifndef NFDT_CORE_GEOMETRY_TEMPLATE_MATCH_H_
#define NFDT_CORE_GEOMETRY_TEMPLATE_MATCH_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace nfdt {

// Largest per-vertex distance (mm) at which two template neutrals count as
// the same: well above the float32 rounding of a model file's copy (about
// 1e-5 mm on a 200 mm head) and of a lossless Draco round trip, well below
// any modelling change a rigger could see.
inline constexpr double kTemplateToleranceMm = 0.01;

struct TemplateDistance {
  bool same_topology = false;  // vertex count and faces
  double max_mm = 0, mean_mm = 0;
  int max_vertex = -1;  // where max_mm is reached
};

// Per-vertex distances between two neutrals of the same vertex count
// (#V by 3, mm). Faces are compared by TopologyHash. INVALID_ARGUMENT for a
// non-finite coordinate.
absl::StatusOr<TemplateDistance> MeasureTemplateDistance(const Mesh& a,
                                                         const Mesh& b);

// OK when `given` (what the caller's frames were authored against, named
// `given_name` in messages) is `model_template` (named `model_name`) within
// `tolerance_mm`. FAILED_PRECONDITION otherwise, naming both, the vertex
// count or topology that differs, or the largest and mean distance and the
// remedy (map the frames onto the model's template, or use the model trained
// for that template).
absl::Status CheckTemplateMatches(const Mesh& model_template,
                                  const std::string& model_name,
                                  const Mesh& given,
                                  const std::string& given_name,
                                  double tolerance_mm = kTemplateToleranceMm);

// Frames authored against `given` (each #V by 3, mm) re-expressed on the
// model's template: frame - given + model_template. Needs the same vertex
// count (INVALID_ARGUMENT naming the frame otherwise).
absl::StatusOr<std::vector<Positions>> MapFramesToTemplate(
    const std::vector<Positions>& frames, const Positions& given,
    const Positions& model_template);

}  // namespace nfdt

#endif  // NFDT_CORE_GEOMETRY_TEMPLATE_MATCH_H_
