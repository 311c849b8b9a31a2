// Error metrics as the paper reports them (Table 1): per-frame, per-vertex
// Euclidean distance to ground truth in millimetres, summarised by mean,
// median and standard deviation over all vertices of all frames.
#ifndef NFDT_CORE_GEOMETRY_METRICS_H_
#define NFDT_CORE_GEOMETRY_METRICS_H_

#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace nfdt {

// |a_i - b_i| per vertex (#V), millimetres. INVALID_ARGUMENT when the
// shapes differ or a coordinate is not finite (never a NaN in the output).
absl::StatusOr<Eigen::VectorXd> PerVertexError(const Positions& a,
                                               const Positions& b);

// One per-vertex error vector per frame; frame counts and vertex counts must
// match (the message names the frame).
absl::StatusOr<std::vector<Eigen::VectorXd>> PerFrameErrors(
    const std::vector<Positions>& predicted,
    const std::vector<Positions>& ground_truth);

struct ErrorStats {
  double mean_mm = 0;
  double median_mm = 0;
  double std_mm = 0;  // population standard deviation
  double max_mm = 0;
  // Mean weighted by each vertex's share of the skin's area (a third of its
  // triangles' areas in the target's neutral): a mean per square millimetre
  // of skin, which does not change with where a mesher puts its vertices
  // (a production head's graded density weights the mouth and eyes more in
  // mean_mm). mean_mm when no weights are given.
  double area_mean_mm = 0;
  long long samples = 0;  // vertex-frames
  int frames = 0;
  std::string BriefReport() const;  // "mean 1.23, median 0.98, std 0.70 mm"
};

// Statistics over every vertex of every frame (all frames pooled).
// `weights`: empty, or one non-negative vector per frame of the frame's
// size (VertexAreas), for area_mean_mm.
ErrorStats SummarizeErrors(const std::vector<Eigen::VectorXd>& per_frame,
                           const std::vector<Eigen::VectorXd>& weights = {});

// Each vertex's share of the surface's area (#V; a third of the area of
// every triangle of the triangulated faces it is a corner of), in the
// square of the positions' units.
Eigen::VectorXd VertexAreas(const Positions& positions,
                            const PolygonFaces& faces);

// Mean per-vertex error of each frame (#frames), to find worst/median frames.
std::vector<double> FrameMeans(const std::vector<Eigen::VectorXd>& per_frame);

}  // namespace nfdt

#endif  // NFDT_CORE_GEOMETRY_METRICS_H_
