// Closed and open primitive parts appended to a synthetic mesh (the simple
// body's cranium, neck and torso; a production head's eyeballs and teeth).
// Millimetres, faces counter-clockwise seen from outside.
#ifndef NFDT_CORE_SYNTH_PARTS_H_
#define NFDT_CORE_SYNTH_PARTS_H_

#include <vector>

#include "Eigen/Core"
#include "core/geometry/mesh.h"

namespace nfdt::synth {

// Appends a closed ellipsoid (`rings` latitude bands, `segments` around y)
// centred at `c` with semi-axes `r` (mm) to `mesh`, outward facing.
void AppendEllipsoid(const Eigen::RowVector3d& c, const Eigen::RowVector3d& r,
                     int rings, int segments, Mesh* mesh);

// Appends a tube along y (both ends open) about the vertical line through
// `axis` (its y ignored), of half-widths `radius` (x) and `depth` (z), from
// y = top down to y = bottom, outward facing.
void AppendTube(const Eigen::RowVector3d& axis, double radius, double depth,
                double top, double bottom, int rings, int segments, Mesh* mesh);

// Appends a closed bar swept along `path` (#P >= 2 points, mm): at each
// point a rectangle spanning y in [bottom, top] and from the point back by
// `thickness` along -`outward` (#P unit horizontal directions the bar's
// front faces), with both ends capped: a row of teeth along an arch.
void AppendSweptBar(const std::vector<Eigen::RowVector3d>& path,
                    const std::vector<Eigen::RowVector3d>& outward,
                    double bottom, double top, double thickness, Mesh* mesh);

}  // namespace nfdt::synth

#endif  // NFDT_CORE_SYNTH_PARTS_H_
