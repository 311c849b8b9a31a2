// Surface correspondence from a target neutral of any topology to the template
// neutral, for targets as studios deliver them (their own units and pose, a
// whole head with eyes and teeth around the face, or a whole body): the head
// is found (head_region.h) and turned upright, the template is aligned
// onto the target (AlignToTemplate: units, rotation, translation and the
// face's proportions), its mouth and eye openings are found on the target
// (openings.h), it is fitted onto it non-rigidly with the openings held
// (surface_fit.h: the two faces' features meet), then every target vertex
// takes the closest point on the fitted template, on its own side of every
// opening, as a template triangle and barycentric coordinates, and a
// coverage (the parts the template's face lacks stay still). Computed
// once per target; afterwards any per-template-vertex quantity (#Vtemplate by
// k) is carried to the target by Interpolate(), and template-frame
// displacements go back by ToTargetDisplacements().
//
//   NFDT_ASSIGN_OR_RETURN(Correspondence c,
//                         ComputeCorrespondence(template_neutral, target, {}));
//   NFDT_ASSIGN_OR_RETURN(Positions d, c.InterpolatePositions(displacements));
//   NFDT_ASSIGN_OR_RETURN(Positions out, c.ToTargetDisplacements(d));
#ifndef NFDT_CORE_GEOMETRY_CORRESPONDENCE_H_
#define NFDT_CORE_GEOMETRY_CORRESPONDENCE_H_

#include <string>
#include <vector>

#include "Eigen/Core"
#include "Eigen/SparseCore"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/head_region.h"
#include "core/geometry/mesh.h"
#include "core/geometry/motion_extension.h"
#include "core/geometry/opening_travel.h"
#include "core/geometry/openings.h"
#include "core/geometry/surface_fit.h"
#include "core/geometry/units.h"

namespace nfdt {

// x' = scale * rotation * x + translation, for column vectors x. On row-major
// Positions (#V by 3) Apply() computes scale * P * rotation^T + translation.
struct Similarity {
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::RowVector3d translation = Eigen::RowVector3d::Zero();

  Positions Apply(const Positions& positions) const;
  Eigen::RowVector3d Apply(const Eigen::RowVector3d& point) const;
  // Rotation only (no scale, no translation).
  Positions Rotate(const Positions& vectors) const;
  // Scale and rotation (no translation): for displacement vectors.
  Positions ApplyLinear(const Positions& vectors) const;
  Similarity Inverse() const;
};

// Least-squares similarity (Umeyama 1991) taking `source` onto `target`, rows
// corresponded one to one (both #N by 3, millimetres, N >= 3 not collinear).
// `weights` (#N, >= 0) may be empty for uniform weights. With
// with_scale=false the scale is fixed to 1 (rigid).
absl::StatusOr<Similarity> FitSimilarity(const Positions& source,
                                         const Positions& target,
                                         const Eigen::VectorXd& weights = {},
                                         bool with_scale = true);

struct AlignmentOptions {
  // Millimetres per target unit (kCentimetre for a head modelled in cm...);
  // 0: mm, cm or m, whichever makes the target's bounding box 0.5 to 4.7
  // times the template's (a face, a head, a bust). Inches are too close to
  // centimetres to tell from size: give them.
  double target_unit_mm = 0;
  // Iterations of closest-point similarity fitting (ICP) from each start.
  // 0: initial placement only.
  int max_iterations = 30;
  // Stop when the RMS closest-point distance improves by less than this (mm,
  // measured in the template frame).
  double tolerance_mm = 1e-4;
  // Besides the units, the template may be scaled onto the target by up to
  // this factor either way (two people's faces differ in size; the
  // correspondence wants the features to meet). false: rigid.
  bool with_scale = true;
  double max_proportion = 1.6;
  bool with_rotation = true;  // false: translation (+ scale) only
  // The pairs are template points to their closest target points, so a
  // target with parts the template lacks (a whole head, a neck, eyes, teeth)
  // pairs its face with the template's and the rest with nothing. Pairs
  // farther than this multiple of the median pair distance, or whose normals
  // face away from each other, are dropped from each fit. <= 0: keep all.
  double outlier_factor = 3.0;
  // Largest rotation accepted (degrees) before ICP is judged to be
  // diverging; the meshes are expected in roughly the same orientation
  // (face front along +z, up +y, as assets are delivered).
  double max_rotation_degrees = 45.0;
  // At most this many template vertices (evenly strided) take part in ICP.
  int max_points = 4000;

  absl::Status Validate() const;
};

struct AlignmentSummary {
  int iterations = 0;         // ICP iterations of the chosen start
  int starts = 0;             // initial placements tried
  double initial_rms_mm = 0;  // RMS closest-point distance before ICP
  double final_rms_mm = 0;    // after (inlier pairs, template millimetres)
  bool converged = false;
  double target_unit_mm = 1;  // the units used (given or detected)
  double proportion = 1;      // size of the target's face / the template's
  std::string BriefReport() const;
};

// Where a target sits relative to the template.
struct Alignment {
  // Target (in its own units) into the template frame with the template's
  // proportions: the pose the surface correspondence is found in.
  Similarity target_to_template;
  // Target into the template frame at its own size (units, rotation and
  // translation; no proportional scale): what the network sees, since a
  // face's size is part of its identity. Agrees with target_to_template at
  // the template's centroid.
  Similarity placement;
  double target_unit_mm = 1;
};

// Aligns `target` (positions #Vtarget by 3 in its own units, triangles) to
// the template surface (positions in millimetres, triangles). Starts from
// the orientation as delivered, with centroids and with front-most points
// (nose tips) matched, then alternates closest
// target points of template vertices and a point-to-plane Gauss-Newton step
// of the similarity, outliers trimmed; the start with the smallest residual
// wins. INVALID_ARGUMENT on a degenerate mesh or bad options.
absl::StatusOr<Alignment> AlignToTemplate(const Positions& template_positions,
                                          const Triangles& template_triangles,
                                          const Positions& target_positions,
                                          const Triangles& target_triangles,
                                          const AlignmentOptions& options,
                                          AlignmentSummary* summary = nullptr);

struct CorrespondenceOptions {
  bool align = true;  // false: target already in the template frame
  // The target is in the template's frame and millimetres already (a subject
  // of a registered database, a scan registered to the template): it is
  // still aligned for the closest points, but its placement is the identity,
  // so the network sees and displacements keep its coordinates as they are.
  // Between two different faces the alignment finds a turn of a few degrees
  // and a shift of millimetres that such a target does not have.
  bool keep_pose = false;
  // Find the head first (head_region.h; not with keep_pose): on a whole
  // body only the head region (down to a little below the neck) is
  // registered and moves, the motion fading out towards the region's lower
  // edge; a target whose up and face directions are given, or found from a
  // neck and the face's side, is turned to +y up, +z front before the
  // alignment. Units come from alignment.target_unit_mm when given, else
  // from the head's height when a neck is found (head.target_unit_mm is not
  // read). false: the whole target as delivered.
  bool locate_head = true;
  HeadOptions head;
  AlignmentOptions alignment;
  // Fit the template onto the target before taking closest points. Without
  // it a target's lips and eyes map to wherever the template's nearest
  // surface is, millimetres off between two people.
  bool fit = true;
  FitOptions fitting;
  // Find the template's mouth and eye openings on the target (openings.h)
  // and match them: the fit holds the template's lip and lid lines on the
  // target's, and no closest point (in the fit or in the correspondence)
  // crosses a matched opening: a vertex on one side of it takes its point on
  // the same side. An opening the target lacks falls back to closest points
  // there, with a warning in the summary. On a template with a hidden side
  // (a whole head whose lips meet over an inner mouth: Openings::skin) the
  // target's visible skin takes its points on the template's visible skin
  // only, and the fit leaves the hidden side to its smoothness term
  // (FitFeatures::template_free), so no lip lands on the inner mouth.
  bool openings = true;
  OpeningOptions opening;
  // With the openings search: around each matched eye, displacements across
  // it scale by the ratio of the target's gap to the template's
  // (opening_travel.h), so a blink closes the target's lids as far as the
  // template's close its own.
  OpeningTravelOptions travel;
  // With the openings search: a vertex of a covered part off the visible
  // skin (the inner mouth, a socket behind an eyeball, lashes and tear
  // films) moves with the nearest skin vertex, along the surface for the
  // skin's own part (each side of the mouth with its lip) and in space for
  // other parts; along the surface its coverage falls smoothly from 1 at
  // `hidden_full_mm` from the skin to 0 at `hidden_zero_mm` (the back of the
  // inner mouth stays still).
  double hidden_full_mm = 10.0;
  double hidden_zero_mm = 40.0;
  // With the openings search: a part the face does not cover that has a
  // border (lashes, a tear line, brows as cards; not a closed eyeball or
  // tooth) and touches the visible skin (vertices within this distance,
  // template millimetres) moves with the skin under the root nearest each of
  // its vertices along the part: lashes go with their lid. 0: never.
  double attached_part_mm = 0.1;
  // Which target vertices the template's face covers (Correspondence::
  // coverage). A connected part of the target takes part when at least
  // `part_min_fraction` of its area, or `part_min_template_fraction` of the
  // template's area, lies within `part_distance_mm` of the aligned template
  // with normals within `part_max_normal_degrees`: a head's face does, its
  // eyeballs, teeth and tongue do not. Within a part, coverage is 1 up to
  // `full_coverage_mm` from the fitted template and falls smoothly to 0 at
  // `zero_coverage_mm` (the back of a head, a neck: they do not move). The
  // full band is wider than the fit's mean distance on a real face (about 2
  // mm); the fade is long enough that a jaw's drop at the template's edge
  // does not fold the skin under the chin (core/geometry/README.md).
  double part_distance_mm = 8.0;
  double part_max_normal_degrees = 60.0;
  double part_min_fraction = 0.5;
  double part_min_template_fraction = 0.25;
  double full_coverage_mm = 5.0;
  double zero_coverage_mm = 40.0;
  // How the skin of a covered part beyond the template's face moves (under
  // the jaw, the neck, the scalp, behind the ears). true: by the smooth
  // extension (motion_extension.h) of the motion of the skin within
  // `full_coverage_mm` of the fitted template, held still from `still_mm`
  // off it and on the part's borders farther than `zero_coverage_mm` (a
  // neck's cut, a head region's edge), so a jaw's drop carries the skin
  // under the chin with it and dies out down the neck; what was computed
  // for that skin is replaced (Correspondence::Complete). false: the
  // closest point's motion scaled by coverage, fading from full_coverage_mm
  // to zero_coverage_mm. Either way `coverage` is the fade's, so a model
  // reads the target the same (its tokens and their weights), and a hidden
  // vertex follows its skin vertex's motion scaled by their coverages (one
  // whose skin vertex lies past zero_coverage_mm stays still).
  bool smooth_extension = true;
  double still_mm = 80.0;
  // Register the target at float32 precision (its coordinates rounded to
  // the nearest float, in its own units), as DCCs, mesh files written from
  // them and the wire (Draco) store it: a re-export of the same mesh, or the
  // same mesh sent by nfdt-client, then registers bit for bit as the file
  // does. The registration moves by up to a couple of millimetres with
  // imperceptible changes of its input (core/geometry/README.md); this
  // removes the ones rounding makes, not the others. false: as given.
  bool float32_target = true;
  absl::Status Validate() const;
};

struct CorrespondenceSummary {
  // Where the head was found (with locate_head); the counts below are of
  // the head region.
  bool head_located = false;
  HeadSummary head;
  AlignmentSummary alignment;
  FitSummary fit;
  int parts = 0;             // connected parts of the target
  int parts_covered = 0;     // of them, taking part
  int parts_attached = 0;    // not covered, moving with the skin they touch
  int covered_vertices = 0;  // target vertices with coverage > 0
  // Of them, moved by the smooth extension beyond the template's face.
  int extended_vertices = 0;
  // What the openings search found ("openings: mouth: contact line, 212
  // vertices, ...", with a warning for each the target lacks); empty
  // without it.
  std::string openings;
  // Closest-point distance to the (fitted) template, template frame.
  double mean_distance_mm = 0;
  double max_distance_mm = 0;
  // Whether a template opening went unmatched (its warning is in
  // `openings`).
  bool openings_missing = false;
  // The openings themselves (template and target vertex indices), e.g. for
  // shape_checks.h; empty without the search.
  Openings template_openings, target_openings;
  // The lids' travel gains ("lid travel: left eye 2.13x ..."); empty when
  // none was scaled.
  std::string travel;
  std::string BriefReport() const;
};

// For each target vertex, the closest point on the (triangulated) template
// surface after alignment. Plain data: safe to copy, cache and share.
struct Correspondence {
  int num_template_vertices = 0;
  Similarity target_to_template;  // the alignment used (Alignment)
  Similarity placement;           // the target at its own size (Alignment)
  double target_unit_mm = 1;      // millimetres per target unit
  Triangles template_triangles;   // #T by 3, the triangulated template faces
  std::vector<int> triangle;      // #Vtarget: index into template_triangles
  // #Vtarget by 3 barycentric coordinates (>= 0, sum 1) of the closest point
  // within its triangle, weights of the triangle's three corners in order.
  Positions barycentric;
  // #Vtarget distance to the fitted template; infinity for a vertex below
  // a whole body's head region (not registered; triangle 0, barycentric
  // (1, 0, 0), coverage 0).
  Eigen::VectorXd distance_mm;
  // #Vtarget in [0, 1]: how much of the template's motion a target vertex
  // takes (0 for parts the template lacks: eyeballs, teeth, the back of a
  // head, a body below the head region). See CorrespondenceOptions.
  Eigen::VectorXd coverage;
  // #Vtarget by 9 (row-major 3x3 each), or empty for the identity: the map
  // a template-frame displacement goes through before it leaves the template
  // frame (opening_travel.h: the lids' travel on a target whose eyes open
  // wider or narrower than the template's).
  Eigen::MatrixXd travel;
  // #Vtarget, or empty for none: the target vertex whose motion a vertex
  // copies (-1: its own). Vertices off the visible skin (the inner mouth
  // behind a closed lip, a socket) and parts rooted on the skin (lashes)
  // follow a skin vertex: they carry its template triangle, and a network
  // sees only the vertices they follow (LeadingVertices, CopyFollowers).
  std::vector<int> follows;
  // The smooth extension (CorrespondenceOptions::smooth_extension), or
  // empty: its free vertices (the skin beyond full_coverage_mm of the fitted
  // template, and the followers) take the extension of the skin within it,
  // its still ones zero, whatever was computed for them. `coverage` keeps
  // the fade's values: what a model weighs each vertex of the target by when
  // it reads it.
  MotionExtension extension;

  // Indices of the target vertices with coverage > 0, ascending (all when
  // coverage is empty).
  std::vector<int> CoveredVertices() const;
  // CoveredVertices() less those that follow another (`follows`): the
  // vertices whose motion is computed (a network's tokens); Complete() then
  // sets the rest, and the extension's rows.
  std::vector<int> LeadingVertices() const;
  // Completes `displacements` (#Vtarget by 3, the target's frame and units,
  // the rows of LeadingVertices() set as ToTargetDisplacements gives them,
  // the others zero): the extension's rows (extension.Apply), then the
  // followers' (CopyFollowers). INVALID_ARGUMENT on a row count other than
  // #Vtarget.
  absl::Status Complete(Positions* displacements) const;
  // Sets each follower's row of `displacements` (#Vtarget by 3, the
  // target's frame and units, scaled by coverage as ToTargetDisplacements
  // gives them) to its leader's, rescaled from the leader's coverage to its
  // own. INVALID_ARGUMENT on a row count other than #Vtarget.
  absl::Status CopyFollowers(Positions* displacements) const;
  // The correspondence of the target vertices `rows` only (indices into
  // this one's; the same template, alignment and placement; no `follows`,
  // no extension),
  // e.g. of LeadingVertices().
  Correspondence Rows(const std::vector<int>& rows) const;
  // Template-frame displacements (#Vtarget by 3, template millimetres) into
  // the target's frame and units, through `travel` and scaled by coverage:
  // rotation undone,
  // millimetres divided by target_unit_mm. INVALID_ARGUMENT on a row count
  // other than #Vtarget.
  absl::StatusOr<Positions> ToTargetDisplacements(
      const Positions& template_frame_displacements) const;

  int num_target_vertices() const { return static_cast<int>(triangle.size()); }

  // Carries per-template-vertex values (#Vtemplate by k) to the target
  // (#Vtarget by k) by barycentric interpolation. INVALID_ARGUMENT when the
  // row count is not #Vtemplate.
  absl::StatusOr<Eigen::MatrixXd> Interpolate(
      const Eigen::MatrixXd& per_template_vertex) const;
  absl::StatusOr<Eigen::MatrixXf> Interpolate(
      const Eigen::MatrixXf& per_template_vertex) const;
  absl::StatusOr<Positions> InterpolatePositions(
      const Positions& per_template_vertex) const;
  // Raw row-major buffers (e.g. tensors): `values` is #Vtemplate by k,
  // `out` #Vtarget by k, both preallocated by the caller.
  absl::Status InterpolateRowMajor(const float* values, int rows, int k,
                                   float* out) const;
  absl::Status InterpolateRowMajor(const double* values, int rows, int k,
                                   double* out) const;
  // The same map as a sparse matrix, #Vtarget by #Vtemplate, three non-zeros
  // per row summing to 1.
  Eigen::SparseMatrix<double, Eigen::RowMajor> InterpolationMatrix() const;
};

// Computes the correspondence of `target_neutral` (its own units) onto
// `template_neutral` (millimetres). FAILED_PRECONDITION when no part of the
// target lies on the template's face after alignment (not a face, turned
// away, wrong units). On a whole body (CorrespondenceOptions::locate_head)
// the head region is registered and every other vertex gets coverage 0;
// the result is for every target vertex, in the target's order.
// A target vertex on a border (a lip of a closed mouth, an eyelid) takes its
// template triangle from a point half-way to its neighbours' mean, so it
// lands on its own side of a slit whose two edges touch; a vertex on a side
// of a matched opening (CorrespondenceOptions::openings) takes it only off
// the template's opposite side.
// Both meshes are validated; faces of any arity are triangulated internally.
// Degenerate (zero-area) template triangles are never chosen. Errors name the
// mesh ("template neutral: ...", "target neutral: ...").
absl::StatusOr<Correspondence> ComputeCorrespondence(
    const Mesh& template_neutral, const Mesh& target_neutral,
    const CorrespondenceOptions& options,
    CorrespondenceSummary* summary = nullptr);

}  // namespace nfdt

#endif  // NFDT_CORE_GEOMETRY_CORRESPONDENCE_H_
