// Delta transfer, the simplest baseline: the target moves by the template's
// displacement, S_P = S_0 + (T_P - T_0), vertex by vertex (same topology) or
// through a surface correspondence (another topology).
#ifndef NFDT_CORE_GEOMETRY_DELTA_TRANSFER_H_
#define NFDT_CORE_GEOMETRY_DELTA_TRANSFER_H_

#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry/correspondence.h"
#include "core/geometry/mesh.h"

namespace nfdt {

// Same topology. template_neutral and every frame: #V by 3; target_neutral:
// #V by 3 (millimetres). Returns one #V by 3 frame per template frame.
// INVALID_ARGUMENT on a vertex-count mismatch or a non-finite coordinate,
// naming the frame.
absl::StatusOr<std::vector<Positions>> DeltaTransfer(
    const Positions& template_neutral,
    const std::vector<Positions>& template_frames,
    const Positions& target_neutral);

// Any topology: template displacements (#Vtemplate by 3) are interpolated at
// the target's corresponding surface points and carried back from the
// template frame into the target's (Correspondence::ToTargetDisplacements:
// rotation undone, millimetres into the target's units, parts the template
// does not cover left still; the face's proportions are not applied), and
// the rest of the covered vertices completed from them
// (Correspondence::Complete: the smooth extension beyond the template's
// face, the followers).
// target_neutral: #Vtarget by 3, matching correspondence.num_target_vertices.
absl::StatusOr<std::vector<Positions>> DeltaTransfer(
    const Correspondence& correspondence, const Positions& template_neutral,
    const std::vector<Positions>& template_frames,
    const Positions& target_neutral);

}  // namespace nfdt

#endif  // NFDT_CORE_GEOMETRY_DELTA_TRANSFER_H_
