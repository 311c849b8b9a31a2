// Checks a rigger makes at a glance on a transferred rig, shape by shape,
// each against the template's own shape at the target's size: do the lips
// part where the template's do (jawOpen, mouthFunnel), do the lids meet
// where the template's do (eyeBlink), did any triangle flip, did any edge
// stretch far past the template's.
//
//   NFDT_ASSIGN_OR_RETURN(ShapeCheckSummary checks,
//                         CheckShapes(template_rig, target_rig, {}));
//   for (const ShapeCheck& c : checks.shapes) print(c.BriefReport());
#ifndef NFDT_CORE_GEOMETRY_SHAPE_CHECKS_H_
#define NFDT_CORE_GEOMETRY_SHAPE_CHECKS_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/correspondence.h"
#include "core/geometry/mesh.h"

namespace nfdt {

struct ShapeCheckOptions {
  // How the target is registered (its units, the openings search): as the
  // transfer registered it.
  CorrespondenceOptions registration;
  // Lips: a shape whose template lip gap (mean over the middle 60% of the
  // mouth's width, upper lip point to lower lip point at the same fraction
  // of the way from corner to corner, openings.h PointsAcrossLine)
  // grows by at least `lip_shape_fraction` of the template mouth's width is
  // an opening shape; it is flagged "lips do not open" when the target's gap
  // grows by less than `min_lip_opening` times the template's (both in the
  // template's frame at the template's proportions, i.e. the template's
  // opening scaled to the target's size).
  double lip_shape_fraction = 0.05;
  double min_lip_opening = 0.7;
  // Lids: a shape whose template closes at least `lid_shape_fraction` of an
  // eye's neutral gap is a closing shape for that eye; flagged "lid does not
  // close" when the target closes less than `min_lid_closure` times the
  // template's fraction.
  double lid_shape_fraction = 0.5;
  double min_lid_closure = 0.8;
  // Closure is measured along each neutral span's direction, so lids that
  // pass each other close past 100%; flagged "lids cross" when the upper
  // line passes the lower by more than this fraction of the neutral gap.
  double max_lid_crossing = 0.1;
  // Flips and stretch are measured on the target's visible skin (Openings::
  // skin: not the inner mouth, sockets, lashes, whose slivers fold in the
  // kit's own shapes) and on the whole template. A triangle flips when its
  // normal turns by more than this from the neutral's. Flagged when the
  // target has flipped triangles and a larger fraction of its triangles
  // flip than of the template's.
  double flip_degrees = 90.0;
  // Largest edge stretch (length in the shape / in the neutral, over the
  // edges at least half the median edge long) flagged past this multiple of
  // the template's own largest stretch in the shape.
  double max_stretch_ratio = 1.5;
  absl::Status Validate() const;
};

struct ShapeCheck {
  std::string name;
  // Lips (when the template and target mouths were both found): growth of
  // the mean gap, template and target millimetres (template frame and
  // proportions), the target's largest growth, and target / template.
  bool lips_checked = false;  // an opening shape (see lip_shape_fraction)
  bool lips_measured = false;
  double lip_opening_template_mm = 0;
  double lip_opening_target_mm = 0;
  double lip_opening_target_max_mm = 0;
  double lip_opening_ratio = 0;
  // Lids, [0] left eye, [1] right eye: fraction of the neutral gap closed.
  bool lids_checked[2] = {false, false};  // a closing shape for that eye
  bool lids_measured[2] = {false, false};
  double lid_closure_template[2] = {0, 0};
  double lid_closure_target[2] = {0, 0};
  double lid_crossing_target_mm[2] = {0, 0};  // template frame, >= 0
  // Neutral mean gaps (mouth, left eye, right eye), template and target
  // millimetres in the template frame.
  double neutral_gap_template_mm[3] = {0, 0, 0};
  double neutral_gap_target_mm[3] = {0, 0, 0};
  int flipped_template = 0, flipped_target = 0;     // triangles
  double stretch_template = 1, stretch_target = 1;  // largest edge ratio
  std::vector<std::string> flags;                   // empty: passes
  // "jawOpen: lips 6.1 of 8.3 mm (0.73), lids -, flipped 0 (template 0),
  // stretch 1.41 (template 1.38)" plus "  FLAG ..." when flagged.
  std::string BriefReport() const;
};

struct ShapeCheckSummary {
  std::string registration;        // CorrespondenceSummary::BriefReport()
  std::vector<ShapeCheck> shapes;  // the target rig's shapes the template has
  int flagged = 0;
};

// Checks every shape of `target_rig` (a target in its own units and pose)
// against the template rig's shape of the same name (millimetres). The
// target is registered as ComputeCorrespondence does (options.registration)
// to find and match the openings. INVALID_ARGUMENT on bad options or
// meshes; a target shape of the wrong size names the shape.
absl::StatusOr<ShapeCheckSummary> CheckShapes(const Rig& template_rig,
                                              const Rig& target_rig,
                                              const ShapeCheckOptions& options);

}  // namespace nfdt

#endif  // NFDT_CORE_GEOMETRY_SHAPE_CHECKS_H_
