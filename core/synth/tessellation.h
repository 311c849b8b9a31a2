// Tessellations of the face domain: where the continuous face is sampled and
// how the samples are connected. Every tessellation respects the cuts (mouth
// slit, eye openings: vertices on a cut are duplicated, one per edge), so all
// share the surface and ground truth exists on each.
#ifndef NFDT_CORE_SYNTH_TESSELLATION_H_
#define NFDT_CORE_SYNTH_TESSELLATION_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/synth/face_model.h"

namespace nfdt::synth {

enum class Resolution { kLo, kMid, kHi };
// "lo" | "mid" | "hi"; INVALID_ARGUMENT names the text otherwise.
absl::StatusOr<Resolution> ParseResolution(const std::string& text);
const char* ResolutionName(Resolution res);

struct Tessellation {
  std::string name;                    // "regular_lo", "irregular_lo", ...
  std::vector<SurfaceSample> samples;  // one per vertex
  PolygonFaces faces;  // triangles (quads too in a production tessellation),
                       // counter-clockwise from outside
  // The grid it was made from: sample j * columns + i is column i (u rising)
  // of row j (v rising), for j < rows; the upper copies of cut vertices
  // follow. The grid's outer rows and columns lie on the domain's edges
  // (u = 0, u = 1, v = 0, v = 1) and on no cut.
  int columns = 0;
  int rows = 0;
};

// A regular grid (about 1k, 5k, 20k vertices), mirror-symmetric about the
// face's midline. Deterministic.
Tessellation RegularTessellation(Resolution res);

// Jittered samples with random diagonals, about 1.2 times as many vertices as
// the regular grid of the same resolution: different vertex placement,
// count and connectivity over the same surface.
Tessellation IrregularTessellation(Resolution res, uint64_t seed);

// A face meshed the way artists and scanners mesh heads: quad-dominant (one
// cell in eight split into triangles), its rows and columns graded so the
// mouth and the eyes are about three times as dense as the chin and the
// hairline; about 1.25 times the regular grid's vertices. Faces are quads
// and triangles. Deterministic for `seed`.
Tessellation ProductionTessellation(Resolution res, uint64_t seed);

// A mesh of the tessellation with the given #V by 3 positions (millimetres);
// UVs are the (u, v) of the samples.
Mesh MakeMesh(const Tessellation& tess, const Positions& positions);

}  // namespace nfdt::synth

#endif  // NFDT_CORE_SYNTH_TESSELLATION_H_
