// The face's openings (mouth, eyes) on the template and on a target, matched
// to each other: what lets the correspondence keep the upper lip on the upper
// lip and each lid on its lid whatever the target has there (a slit, lips
// pressed together with an inner mouth behind, lids over eyeballs, nothing).
//
//   NFDT_ASSIGN_OR_RETURN(Openings t, FindTemplateOpenings(template_neutral));
//   NFDT_ASSIGN_OR_RETURN(Openings o, FindTargetOpenings(t, template_neutral,
//                             aligned_target, target.faces, {}, {}));
//   // o.openings[k] is t.openings[k] on the target (empty when not found).
#ifndef NFDT_CORE_GEOMETRY_OPENINGS_H_
#define NFDT_CORE_GEOMETRY_OPENINGS_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace nfdt {

enum class OpeningKind { kMouth, kLeftEye, kRightEye };
// "mouth", "left eye" (the face's own left: +x), "right eye".
const char* OpeningName(OpeningKind kind);

// How an opening shows on a mesh.
enum class OpeningSource {
  kNone,         // not found
  kBorderLoop,   // a border loop of the mesh (a mouth slit, an eye hole)
  kContactLine,  // where the visible skin turns inward (closed lips over an
                 // inner mouth, lids meeting an eyeball)
};

struct Opening {
  OpeningKind kind = OpeningKind::kMouth;
  OpeningSource source = OpeningSource::kNone;
  // Vertex indices along the upper and the lower side, each ordered from the
  // corner at lower x to the corner at higher x (template frame); both start
  // and end at the same two corner vertices. Empty when not found.
  std::vector<int> upper, lower;
  bool found() const { return !upper.empty(); }
  // Distinct vertices on the line (corners once).
  int num_vertices() const;
};

// Side labels: 0 away from every opening; for openings[k], 2k+1 on its upper
// side and 2k+2 on its lower side.
inline int OppositeSide(int label) {
  return label <= 0 ? 0 : (label % 2 == 1 ? label + 1 : label - 1);
}

struct Openings {
  std::vector<Opening> openings;
  // #V side label per vertex (see OppositeSide); vertices within
  // OpeningOptions::side_radius of a found opening's line, along the
  // surface, take the side of the nearest line vertex (none when that is a
  // corner: the skin beyond the corners belongs to neither side).
  std::vector<int> side;
  // Per opening (same order): its front edges, the lines where the two
  // sides come nearest each other. Where a lid has a thickness over an
  // eyeball, the found line is its back edge (where it meets the eyeball)
  // and the front edge is its margin, the lid's lowest (upper lid) or
  // highest (lower lid) visible point, which is what closes in a blink:
  // per vertex of the line, the vertex of its side, of the visible skin and
  // within OpeningOptions::margin_radius of the line, whose column (the
  // nearest line vertex by its fraction of the way from corner to corner)
  // it is and that lies farthest across towards the other side. The same
  // corners. Equal to `openings` where the sides have no thickness (the
  // template's border loops). Gaps and closures are measured on these.
  std::vector<Opening> margins;
  // Opening k's front edges: margins[k], or openings[k] where margins were
  // not found (an Openings built by hand).
  const Opening& FrontEdge(size_t k) const {
    return k < margins.size() ? margins[k] : openings[k];
  }
  // #V flags of the visible skin, the largest connected piece of faces
  // whose corners' normal rays escape (on the template its border vertices
  // count as escaping: a face mask's lip and lid edges); empty when the
  // template has no openings.
  std::vector<bool> skin;
};

struct OpeningOptions {
  // Side labels reach this fraction of the template opening's width (its x
  // extent) along the surface from the line: the lips, the lids.
  double side_radius = 0.4;
  // A target loop matches a template opening when its centroid lies within
  // this fraction of the opening's width of the template's (the target
  // aligned onto the template) and its width is within [min, max] times
  // the template's.
  double max_offset = 0.75;
  double min_width_ratio = 0.5;
  double max_width_ratio = 2.0;
  // Visibility rays along each vertex normal (template millimetres): a
  // vertex whose ray meets its own part or a closed part (an eyeball, a
  // tooth) within this length is inside (the inner mouth, the lip contact,
  // a socket behind an eyeball).
  double ray_length_mm = 60.0;
  // Front edges (Openings::margins) are searched this fraction of the
  // template opening's width from the line, along the surface.
  double margin_radius = 0.2;
  // On the template, a vertex whose normal ray is stopped still sees out
  // when the ray along its normal plus this times the front (+z) escapes: a
  // whole head's lips, 0.2 mm apart, have edges whose normals face each
  // other, and the contact line should run along both edges, not a row
  // behind the lower one. 0: the normal rays alone (as on targets).
  double template_front_tilt = 1.0;
  absl::Status Validate() const;
};

// The template's openings: the loops bounding its visible skin (see
// Openings::skin) other than the longest (a mask's edge, a neck's cut):
// border loops of a face mask, the lip contact line of a whole head whose
// lips meet over an inner mouth, the lid lines over its eyeballs. The lowest
// is the mouth; of the others the two widest are the eyes, named by the side
// of x they lie on. positions: template millimetres, face along +z, up +y.
// A template without inner loops has none (not an error).
absl::StatusOr<Openings> FindTemplateOpenings(
    const Mesh& template_neutral, const OpeningOptions& options = {});

// The template's openings found on a target: `aligned` is #Vtarget by 3, the
// target in the template frame at the template's proportions (Alignment::
// target_to_template), `faces` its faces, `use` (#Vtarget flags, empty:
// all) the vertices of the parts the face covers. The visible skin of those
// parts (vertices whose normal ray escapes, see OpeningOptions) is bounded
// by the mesh's own border loops and by the lines where it turns inward; the
// loop nearest each template opening (see max_offset) is its match. Result:
// openings in the template's order (kNone where none matched) and side
// labels with the same numbering as the template's.
absl::StatusOr<Openings> FindTargetOpenings(const Openings& template_openings,
                                            const Mesh& template_neutral,
                                            const Positions& aligned,
                                            const PolygonFaces& faces,
                                            const std::vector<bool>& use,
                                            const OpeningOptions& options = {});

// "mouth: contact line, 212 vertices; left eye: border loop, 40 vertices;
// ..." for the template's openings, with a warning for each not found.
std::string OpeningsReport(const Openings& template_openings,
                           const Openings& target_openings);

// Points of a vertex line (indices into positions, #V by 3) where its
// projection onto the axis from `from` to `to` (1 by 3 each) first reaches
// each fraction s in [0, 1] (#s): #s by 3. Pairs the upper and the lower
// line of an opening across it (from corner to corner) even where one line
// takes a detour (a lid line around the inner corner of an eye).
Positions PointsAcrossLine(const Positions& positions,
                           const std::vector<int>& line,
                           const Eigen::RowVector3d& from,
                           const Eigen::RowVector3d& to,
                           const std::vector<double>& s);

// Spans across an opening (#13 by 3, upper minus lower): its upper and lower
// line points in `positions` (#V by 3) paired by PointsAcrossLine at 13
// fractions over the middle 60% of the way from corner to corner (the
// corners meet in any shape). Empty when the opening was not found.
Positions OpeningSpans(const Positions& positions, const Opening& opening);
// Their lengths (#13), the gap across the opening.
Eigen::VectorXd OpeningGaps(const Positions& positions, const Opening& opening);

}  // namespace nfdt

#endif  // NFDT_CORE_GEOMETRY_OPENINGS_H_
