// Side-by-side comparison images: the template frame, the ground truth and
// each method's result on the target, results coloured by their error on the
// paper's 0-10 mm scale, with a colour bar (the paper's Fig. 4).
#ifndef NFDT_TRAINING_EVALUATION_COMPARISON_H_
#define NFDT_TRAINING_EVALUATION_COMPARISON_H_

#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/io/image_io.h"
#include "core/render/render.h"

namespace nfdt {

struct TargetView {
  std::string title;    // "GROUND TRUTH", "DELTA", "DT", "NFDT"
  Positions positions;  // #Vtarget by 3, mm
  // #Vtarget, or the first n <= #Vtarget vertices' (the scored ones of a
  // face on a body or a delivered head; the rest are drawn grey), or
  // empty: shaded without heat map.
  Eigen::VectorXd error_mm;
};

struct ComparisonOptions {
  RenderOptions render;
  double max_error_mm = 10.0;  // top of the colour scale
};

// template_faces/template_frame: the template performing (template
// topology); target_faces and views: the target (target topology). The
// target panels share one framing. Quads are triangulated for drawing.
absl::StatusOr<ImageRgb> RenderComparison(const PolygonFaces& template_faces,
                                          const Positions& template_frame,
                                          const PolygonFaces& target_faces,
                                          const std::vector<TargetView>& views,
                                          const ComparisonOptions& options);

}  // namespace nfdt

#endif  // NFDT_TRAINING_EVALUATION_COMPARISON_H_
