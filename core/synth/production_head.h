// A face of the world dressed as studios deliver a head (issue 26's
// production eval kind): the face's skin first, its lips together, then an
// inner mouth joined to the lips' inner edges, two eyeballs behind the eye
// openings, upper and lower teeth (parts of their own), and the rest of the
// head: its skin joined to the face's edge (head_skin.h: round the back,
// over the crown, under the jaw and down the neck to a cut), or a cranium
// and a neck as parts of their own behind the face. Millimetres, +y up,
// facing +z; units and pose are the caller's.
#ifndef NFDT_CORE_SYNTH_PRODUCTION_HEAD_H_
#define NFDT_CORE_SYNTH_PRODUCTION_HEAD_H_

#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/geometry/motion_extension.h"
#include "core/synth/face_model.h"
#include "core/synth/tessellation.h"

namespace nfdt::synth {

class ProductionHead {
 public:
  // `tess`: the face's grid tessellation, with a mouth cut; `face_neutral`:
  // its #V by 3 neutral (mm) from a FaceModel on `tess`. The parts and the
  // skin are placed from the face alone, so the same face gives the same
  // head bit for bit. INVALID_ARGUMENT when `tess` is not a grid that
  // matches the positions (head_skin.h).
  struct Options {
    // The skin joined to the face (whole-head worlds); false: a cranium and
    // a neck as separate parts that hold still (the face-mask world's
    // production eval kind, as it has been since it was made).
    bool joined_skin = true;
    // Every face split into triangles (fans), as a glTF file stores them
    // (the world's template and its people); false: the skin's and the
    // inner mouth's cells stay quads, as artists mesh them.
    bool triangles = false;
  };
  static absl::StatusOr<ProductionHead> Build(const Tessellation& tess,
                                              const Positions& face_neutral,
                                              const Options& options);

  // Face (vertices 0 .. face_vertices()-1, as given), inner mouth, eyeballs,
  // teeth, then the head's skin (or cranium and neck). Faces counter-clockwise
  // from outside (the inner mouth's from the mouth's air); no UVs.
  const Mesh& neutral() const { return neutral_; }
  int face_vertices() const { return face_vertices_; }
  // The inner mouth's vertices, after the face's.
  int inner_mouth_vertices() const { return inner_mouth_vertices_; }
  // The joined skin's vertices: the last skin_vertices() of the head (0
  // without a joined skin).
  int skin_vertices() const { return skin_vertices_; }
  // The skin's vertices on the neck's cut and far from the face (held
  // still), as head vertex indices.
  const std::vector<int>& still_skin() const { return still_skin_; }

  // The head for one face frame (#V by 3 mm, the face's rows): the inner
  // mouth follows its lips (each vertex a blend of its column's upper and
  // lower lip edge, by how far round the mouth it lies), the lower teeth
  // follow the middle of the lower lip, the eyeballs, upper teeth, cranium
  // and neck hold still, and a joined skin moves by the smooth (biharmonic)
  // extension of the face's motion, still at the neck's cut and far from
  // the face (motion_extension.h): the skin under the jaw goes with the
  // chin.
  // The eyeballs turn about their centres by `gaze` (face_model.h; still
  // when it is zero).
  // INVALID_ARGUMENT when `face` does not have the face's rows.
  absl::StatusOr<Positions> Pose(const Positions& face,
                                 const EyeGaze& gaze = {}) const;

 private:
  ProductionHead() = default;
  absl::Status Place(const Tessellation& tess, const Positions& face_neutral,
                     bool joined_skin);

  struct Follower {
    int vertex;  // appended vertex
    int a, b;    // face vertices it follows (b may be -1)
    double wa, wb;
  };
  Mesh neutral_;
  int face_vertices_ = 0;
  int inner_mouth_vertices_ = 0;
  int skin_vertices_ = 0;
  std::vector<int> still_skin_;
  std::vector<Follower> followers_;
  struct Eyeball {
    int first = 0, count = 0;                          // its vertices
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // mm
  };
  Eyeball eyeballs_[2];  // [0] the left eye (x > 0)
  MotionExtension skin_motion_;
};

}  // namespace nfdt::synth

#endif  // NFDT_CORE_SYNTH_PRODUCTION_HEAD_H_
