#include "core/synth/body.h"

#include <cmath>

#include "core/synth/parts.h"

namespace nfdt::synth {

Mesh OnSimpleBody(const Mesh& face) {
  Mesh out;
  out.positions = face.positions;
  out.faces = face.faces;
  const Eigen::RowVector3d lo = face.positions.colwise().minCoeff();
  const Eigen::RowVector3d hi = face.positions.colwise().maxCoeff();
  const double width = hi[0] - lo[0];  // about 145 mm
  const double cx = 0.5 * (lo[0] + hi[0]);
  const double chin = lo[1];
  const double rim = lo[2];
  // The cranium sits behind the face's rim, its crown well above the
  // brow, so the head is about as high as it is wide (crown to chin about
  // 240 mm for a 145 mm face).
  const Eigen::RowVector3d cranium_radii(0.55 * width, 0.8 * width,
                                         0.6 * width);
  const Eigen::RowVector3d cranium_centre(cx, chin + 0.86 * width,
                                          rim - 0.3 * width);
  AppendEllipsoid(cranium_centre, cranium_radii, 16, 24, &out);
  // The neck from inside the cranium's lower half down to the shoulders.
  const double neck_top = chin + 0.35 * width;
  const double neck_bottom = chin - 0.65 * width;
  const Eigen::RowVector3d axis(cx, 0, rim - 0.25 * width);
  AppendTube(axis, 0.36 * width, 0.36 * width, neck_top, neck_bottom, 8, 20,
             &out);
  // The torso: shoulders about 2.8 face widths across.
  const Eigen::RowVector3d torso_radii(1.4 * width, 1.5 * width, 0.75 * width);
  AppendEllipsoid(
      Eigen::RowVector3d(cx, neck_bottom - 1.35 * width, rim - 0.25 * width),
      torso_radii, 16, 24, &out);
  return out;
}

}  // namespace nfdt::synth
