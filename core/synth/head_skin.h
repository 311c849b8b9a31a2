// The skin of a whole head around a face of the world: one surface joined to
// the face's outer edge (its grid's first and last rows and columns) that
// runs behind the ears round the back of the head, over the scalp to the
// crown, and under the jaw down the neck to an open cut. Its shape comes from
// the face alone (the face's size, its edge, the height of its rows), so the
// same face gives the same skin bit for bit and every person's head is their
// own. Millimetres, +y up, facing +z, as the face.
#ifndef NFDT_CORE_SYNTH_HEAD_SKIN_H_
#define NFDT_CORE_SYNTH_HEAD_SKIN_H_

#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/synth/tessellation.h"

namespace nfdt::synth {

struct HeadSkin {
  // #E by 3 mm: the skin's own vertices.
  Positions positions;
  // Quads, and triangles round the crown, counter-clockwise from outside:
  // corners below the face's vertex count are the face's (its edge), the
  // others `first + e` for skin vertex e (BuildHeadSkin's `first`).
  PolygonFaces faces;
  // Skin vertices (0 .. #E-1) on the neck's cut (an open loop, the mesh's
  // only border once joined to a face) and far from the face (at least
  // `still_distance_mm` from every vertex of its edge): where the head's
  // skin holds still while the face moves.
  std::vector<int> cut;
  std::vector<int> far;
  double still_distance_mm = 0;
};

// The skin around `face_neutral` (#V by 3 mm, the rows of `tess`, whose
// `columns` and `rows` describe its grid), numbered from `first` (>= #V,
// where the caller puts the skin's vertices in the head). About twice the
// face's vertices. INVALID_ARGUMENT when `tess` is not a grid of at least
// 4 by 4 or the positions do not match it.
absl::StatusOr<HeadSkin> BuildHeadSkin(const Tessellation& tess,
                                       const Positions& face_neutral,
                                       int first);

}  // namespace nfdt::synth

#endif  // NFDT_CORE_SYNTH_HEAD_SKIN_H_
