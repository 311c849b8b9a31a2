// How far a lid travels on a target whose eyes open wider or narrower than
// the template's. The template's blink moves its lid by its own gap (6.8 mm
// on the synthetic face); moved by the same millimetres, a lid over a gap
// twice as high stops half way. Around each matched eye this gives every
// target vertex a linear map that scales the across-the-eye component of a
// template-frame displacement by the ratio of the two gaps, fading to the
// identity along the surface away from the lid lines, so a shape closes (or
// widens) the target's eye by the fraction the template's closes its own.
//
//   NFDT_ASSIGN_OR_RETURN(OpeningTravel travel,
//       ComputeOpeningTravel(template_openings, template_neutral,
//                            target_openings, placed_target, faces, {}));
//   // travel.maps: #Vtarget by 9, row-major 3x3 (template frame).
#ifndef NFDT_CORE_GEOMETRY_OPENING_TRAVEL_H_
#define NFDT_CORE_GEOMETRY_OPENING_TRAVEL_H_

#include <string>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/geometry/openings.h"

namespace nfdt {

struct OpeningTravelOptions {
  // Scale the lids' travel (both eyes), by the gap between the lids' front
  // edges (Openings::margins) against the template's: on a head whose lids
  // have a thickness over an eyeball the lines found are the back edges,
  // where a blink closes only part of the way (the ICT kit's own eyeBlink
  // 56%, against 82% between the front edges). The mouth is never scaled:
  // a closed target mouth has no gap to compare with the template's open
  // one. On by default: on the ICT head it takes the default model's
  // eyeBlink from 81% / 84% to 92% / 93% of the gap and delta transfer's
  // from 78% / 79% to 89% / 88%; on the training world's validation people
  // it changed no error (irregular kind: 0.720 mm either way; their eyes
  // are border loops near the template's gap). `nfdt transfer
  // --lid-travel=false` turns it off.
  bool eyes = true;
  // The gain (target gap / template gap, both at the target's size in the
  // template frame) is clamped to [min_gain, max_gain].
  double min_gain = 0.5;
  double max_gain = 2.5;
  // Full gain on the lid lines, falling smoothly to none at this fraction of
  // the target eye's width (corner to corner) along the surface.
  double reach = 0.5;
  // ... and from full gain over the middle of the lines to none at the
  // corners, over this fraction of the way from each corner (the corners
  // stay where they are in a blink).
  double corner_taper = 0.3;
  absl::Status Validate() const;
};

struct OpeningTravel {
  // #Vtarget by 9: per target vertex a row-major 3x3 map of template-frame
  // displacements (identity away from the eyes); empty when no eye was
  // scaled.
  Eigen::MatrixXd maps;
  // Per opening (openings.h order): the gain applied, 1 when not scaled,
  // and the gaps compared (between the front edges, mean over the middle
  // 60% of the lines, OpeningGaps; template frame, millimetres at the
  // target's size).
  double gain[3] = {1, 1, 1};
  double template_gap_mm[3] = {0, 0, 0};
  double target_gap_mm[3] = {0, 0, 0};
  // "lid travel: left eye 1.15x (gap 7.9 mm vs 6.8), right eye 1.12x ..."
  // or empty when nothing was scaled.
  std::string BriefReport() const;
};

// `template_neutral` (millimetres) with its openings;
// `placed_target` #Vtarget by 3, the target in the template frame at its own
// size (Correspondence::placement applied), with `faces` and the openings
// found on it (FindTargetOpenings, same order as the template's). An eye
// either side lacks, or whose gap is under 0.5 mm on either, keeps the
// identity. INVALID_ARGUMENT on bad options or mismatched sizes.
absl::StatusOr<OpeningTravel> ComputeOpeningTravel(
    const Openings& template_openings, const Mesh& template_neutral,
    const Openings& target_openings, const Positions& placed_target,
    const PolygonFaces& faces, const OpeningTravelOptions& options);

}  // namespace nfdt

#endif  // NFDT_CORE_GEOMETRY_OPENING_TRAVEL_H_
