// A head on a simple body around a synthetic face (issue 28's whole-body
// eval case): the face, then a cranium behind it, a neck and a torso, each a
// closed part of its own, so the character reads as a whole body standing
// (+y up, facing +z, millimetres) whose head core/geometry/head_region.h
// finds. The face keeps its vertices first and in order.
#ifndef NFDT_CORE_SYNTH_BODY_H_
#define NFDT_CORE_SYNTH_BODY_H_

#include "core/geometry/mesh.h"

namespace nfdt::synth {

// `face`: a face mask of the world (#V by 3 millimetres, +y up, facing +z,
// about 145 mm wide with its chin near y = -130 and its rim near z = 0).
// Returns face + cranium + neck + torso (vertices 0 .. #V-1 are the face's;
// the parts follow). The parts are placed from the face's bounding box
// alone, so the same face gives the same body bit for bit.
Mesh OnSimpleBody(const Mesh& face);

}  // namespace nfdt::synth

#endif  // NFDT_CORE_SYNTH_BODY_H_
