// Non-rigid fit of the template neutral onto a target surface, the step that
// makes the correspondence between two different faces semantic rather than
// nearest: after a similarity alignment two people's lips, eyes and chins
// still sit millimetres apart, so the closest template point of a target's
// upper lip can be the template's lower lip or chin. The template is pulled
// onto the target by closest points (its mouth and eye borders onto the
// target's borders) under a smoothness term on the displacement whose
// stiffness falls stage by stage (coarse to fine, as in non-rigid ICP,
// Amberg et al. 2007; the correspondence step of Sumner and Popovic 2004).
//
//   FitOptions options;
//   NFDT_ASSIGN_OR_RETURN(Positions fitted,
//       FitTemplateToSurface(template_neutral, target_aligned, target_faces,
//                            options));
//   // closest points on `fitted` (template triangles) give the correspondence
#ifndef NFDT_CORE_GEOMETRY_SURFACE_FIT_H_
#define NFDT_CORE_GEOMETRY_SURFACE_FIT_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace nfdt {

struct FitOptions {
  // Stiffness of the displacement's smoothness term per stage, relative to a
  // data weight of 1 per template vertex (a uniform graph Laplacian over the
  // template's edges). Decreasing: large values move the template as a
  // whole, small ones let it follow local shape.
  std::vector<double> stiffness = {50, 15, 5, 1.5};
  int iterations_per_stage = 3;  // closest-point updates per stage
  // Surface pairs farther than this multiple of the median pair distance,
  // or whose normals differ by more than max_normal_degrees (default: facing
  // away), pull nothing. Border pairs are exempt from both: border normals
  // are unreliable, and where two lips touch the closest face of either is
  // a tie, so a gate there would turn on rounding noise.
  double outlier_factor = 6.0;
  double max_normal_degrees = 90.0;
  // A template border vertex (mouth, eyes, mask edge) is pulled onto the
  // target's nearest border when that is at most this many mean template
  // edge lengths farther than the nearest surface point (so a target whose
  // border lies elsewhere, a full head say, does not drag it).
  double border_reach_edges = 3.0;
  // Weight of a border pull against 1 for a surface pull: the borders are
  // the features (lips, eyelids) the fit exists to bring together.
  double border_weight = 10.0;

  absl::Status Validate() const;
};

// Features matched beforehand (openings.h): template vertices held onto
// given target points, and side labels that keep each side of an opening on
// its own side.
struct FitFeatures {
  // #K template vertex indices and #K by 3 target points (the target's
  // frame given to the fit, millimetres), each pulled with border_weight
  // instead of the vertex's closest point: the template's lip and lid lines
  // onto the target's.
  std::vector<int> template_vertices;
  Positions target_points;
  // Side labels (Openings::side) of the template (#Vtemplate) and the
  // target (#Vtarget) vertices, or both empty: a template vertex labelled l
  // takes its closest point only on target triangles none of whose corners
  // is labelled OppositeSide(l).
  std::vector<int> template_side, target_side;
  // #Vtemplate flags, or empty for none: template vertices that take no
  // closest-point pull (an inner mouth behind closed lips, which would
  // otherwise be drawn onto the target's lips): they move with the surface
  // around them through the smoothness term, and the summary's mean
  // distances leave them out.
  std::vector<bool> template_free;
};

struct FitSummary {
  double initial_mean_mm = 0;  // template vertex to target surface, before
  double final_mean_mm = 0;    // after
  int border_pairs = 0;        // border vertices pulled onto target borders
  int feature_pairs = 0;       // template vertices held on matched features
  std::string BriefReport() const;
};

// Template neutral (positions + faces, millimetres) fitted onto the target
// surface given by `target_positions` (#Vtarget by 3, already in the template
// frame) and `target_faces`, with `features` when given (a template border
// vertex held by a feature takes no border pull). Returns the fitted
// template positions (#Vtemplate by 3, same order as the template's). Errors
// name the mesh; INVALID_ARGUMENT on features of the wrong size.
absl::StatusOr<Positions> FitTemplateToSurface(
    const Mesh& template_neutral, const Positions& target_positions,
    const PolygonFaces& target_faces, const FitOptions& options,
    FitSummary* summary = nullptr, const FitFeatures* features = nullptr);

}  // namespace nfdt

#endif  // NFDT_CORE_GEOMETRY_SURFACE_FIT_H_
