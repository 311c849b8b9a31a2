// Where the head is on a target that may be more than a head: a whole body
// standing, a head and shoulders, in its own units and with its own up and
// face directions. The neck is the narrowest cross-section between the head
// and the widening to the shoulders; the head's crown-to-neck height gives
// the units; the face's direction is the side the jaw and nose stand out on.
//
//   NFDT_ASSIGN_OR_RETURN(HeadRegion head, LocateHead(body, {}));
//   // head.rotation takes the target's up to +y and its face to +z;
//   // head.vertices is the region ComputeCorrespondence registers.
#ifndef NFDT_CORE_GEOMETRY_HEAD_REGION_H_
#define NFDT_CORE_GEOMETRY_HEAD_REGION_H_

#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/geometry/units.h"

namespace nfdt {

// "+x", "-x", "+y", "-y", "+z", "-z" (or "x", "y", "z": positive) -> a unit
// vector; "auto" -> zero (found from the mesh). INVALID_ARGUMENT otherwise.
absl::StatusOr<Eigen::RowVector3d> ParseDirection(const std::string& name);
// The inverse for reports: "+y", "-z", or "(0.00, 0.71, 0.71)".
std::string DirectionName(const Eigen::RowVector3d& direction);

struct HeadOptions {
  // The target's up direction and the direction its face looks, in its own
  // coordinates (any length; perpendicular once normalised). Zero: found
  // from the mesh among the coordinate axes (up: the axis and sign along
  // which a neck is found, see below; front: the side of the lower head the
  // jaw and nose stand out on, ahead of the neck). A target with no neck
  // keeps +y up and faces +z, as delivered for the template.
  Eigen::RowVector3d up = Eigen::RowVector3d::Zero();
  Eigen::RowVector3d front = Eigen::RowVector3d::Zero();
  // Millimetres per target unit; 0: from the head's crown-to-neck height
  // (the one of mm, cm, dm, in, m that makes it nearest
  // `reference_head_mm`) when a neck is found, else unknown (0 in the
  // result: the caller keeps its own rule).
  double target_unit_mm = 0;
  double reference_head_mm = 240.0;  // crown to neck, adult (ICT, MakeHuman)
  // Cross-section planes along up, from the top.
  int levels = 200;
  // A neck: a cross-section at most `neck_fraction` and at least
  // `min_neck_fraction` of the widest one above it (a tube, not the pole of
  // a ball), followed within `shoulder_reach` crown-to-neck heights below by one
  // at least `shoulder_ratio` times as wide (the shoulders), centred under
  // the neck along their own wider axis (within `max_offset` of their
  // width: an arm's widening into the torso is off to the side), under a
  // head between `min_head_aspect` and `max_head_aspect` times as high,
  // crown to neck, as its widest cross-section (not two hands held apart,
  // not an arm). Of several
  // candidate axes the one with the shortest head wins; a head longer than
  // `max_head_fraction` of the mesh's length along up is not one.
  double neck_fraction = 0.85;
  double min_neck_fraction = 0.35;
  double shoulder_ratio = 1.8;
  double shoulder_reach = 0.6;
  double max_offset = 0.25;
  double max_head_fraction = 0.8;
  double min_head_aspect = 0.8, max_head_aspect = 2.5;
  // The face's side: over the lower half of the head, how far it stands out
  // ahead of the neck's centre against behind it, in head heights, along
  // each axis across up (0.3 to 0.4 on real heads, 0 across the face); at
  // least this, and twice the other axis', or the convention is kept.
  double min_face_asymmetry = 0.05;
  // A body: the mesh goes on below the neck for at least `min_body_heads`
  // crown-to-neck heights. Only then is the head region a part of the mesh,
  // reaching `crop_below_neck` heights below the neck; a head or a bust is
  // registered whole.
  double min_body_heads = 0.75;
  double crop_below_neck = 0.3;
  absl::Status Validate() const;
};

// Where the head is. Lengths are in the target's units, along `up` (the
// projection of a point onto `up`).
struct HeadRegion {
  bool neck_found = false;
  // A body below the neck (HeadOptions::min_body_heads): `vertices` is the
  // head region only.
  bool body = false;
  // How up and front were decided.
  enum class Source { kGiven, kFound, kAssumed };
  Source up_source = Source::kAssumed, front_source = Source::kAssumed;
  Eigen::RowVector3d up = Eigen::RowVector3d::UnitY();
  Eigen::RowVector3d front = Eigen::RowVector3d::UnitZ();
  // Target directions into the canonical frame (rows: the face's left
  // (+x), up (+y), front (+z)); identity for +y up, +z front.
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  double top = 0;     // the crown
  double neck = 0;    // the narrowest cross-section; `bottom` when none
  double bottom = 0;  // the mesh's lowest point
  // Below this the target does not take part (the lowest point when the
  // whole mesh is the head).
  double cut = 0;
  // Crown to neck (without a neck: the mesh's length along up).
  double head_height = 0;
  double neck_width = 0;  // widest extent of the neck's cross-section
  // Millimetres per target unit: given, detected from head_height, or 0
  // (not given and no neck).
  double unit_mm = 0;
  bool unit_detected = false;
  // Target vertex indices at or above `cut`, ascending (all when !body).
  std::vector<int> vertices;
  // Weight of the face's motion per vertex of `vertices` from the crop:
  // 0 at `cut`, rising smoothly to 1 at `neck` (1 everywhere when !body),
  // so the motion fades out before the region ends.
  std::vector<double> fade;
};

struct HeadSummary {
  HeadRegion region;
  int target_vertices = 0;
  // "head: whole body, up +y, front +z (found); neck at 6.13 dm, crown to
  // neck 2.36 dm = 236 mm (units dm, from the head's height); region above
  // 5.42 dm: 4710 of 13886 vertices"
  std::string BriefReport() const;
};

// Finds the head on `target` (positions #V by 3 in its own units, faces;
// nothing else is read). INVALID_ARGUMENT on bad options, a mesh without
// faces, or given up and front directions that are zero-length or parallel.
absl::StatusOr<HeadRegion> LocateHead(const Mesh& target,
                                      const HeadOptions& options,
                                      HeadSummary* summary = nullptr);

}  // namespace nfdt

#endif  // NFDT_CORE_GEOMETRY_HEAD_REGION_H_
