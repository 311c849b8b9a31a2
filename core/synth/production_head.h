// A face of the world dressed as studios deliver a head (issue 26's
// production eval kind): the face's skin first, its lips together, then an
// inner mouth joined to the lips' inner edges, two eyeballs behind the eye
// openings, upper and lower teeth, a cranium and a neck, each a part of its
// own. Millimetres, +y up, facing +z; units and pose are the caller's.
#ifndef NFDT_CORE_SYNTH_PRODUCTION_HEAD_H_
#define NFDT_CORE_SYNTH_PRODUCTION_HEAD_H_

#include <vector>

#include "core/geometry/mesh.h"
#include "core/synth/tessellation.h"

namespace nfdt::synth {

class ProductionHead {
 public:
  // `tess`: the face's tessellation, with a mouth cut; `face_neutral`: its
  // #V by 3 neutral (mm) from a FaceModel on `tess`. The parts are placed
  // from the face alone, so the same face gives the same head bit for bit.
  ProductionHead(const Tessellation& tess, const Positions& face_neutral);

  // Face (vertices 0 .. face_vertices()-1, as given), inner mouth, eyeballs,
  // teeth, cranium, neck. Faces counter-clockwise from outside (the inner
  // mouth's from the mouth's air); no UVs.
  const Mesh& neutral() const { return neutral_; }
  int face_vertices() const { return face_vertices_; }
  // The inner mouth's vertices, after the face's.
  int inner_mouth_vertices() const { return inner_mouth_vertices_; }

  // The head for one face frame (#V by 3 mm, the face's rows): the inner
  // mouth follows its lips (each vertex a blend of its column's upper and
  // lower lip edge, by how far round the mouth it lies), the lower teeth
  // follow the middle of the lower lip, and the rest holds still.
  Positions Pose(const Positions& face) const;

 private:
  struct Follower {
    int vertex;  // appended vertex
    int a, b;    // face vertices it follows (b may be -1)
    double wa, wb;
  };
  Mesh neutral_;
  int face_vertices_ = 0;
  int inner_mouth_vertices_ = 0;
  std::vector<Follower> followers_;
};

}  // namespace nfdt::synth

#endif  // NFDT_CORE_SYNTH_PRODUCTION_HEAD_H_
