// The project's own Wavefront OBJ reader and writer, used by ReadMesh and
// WriteMesh for .obj. Vertex order is the file's order, unreferenced vertices
// are kept, `vt` / `vn` are carried with their per-corner indices, faces keep
// their arity, negative (relative) indices are resolved. Colours after
// `v x y z` are ignored; `o`, `g`, `s`, `usemtl`, `mtllib`, `l`, `p` and
// comments are skipped.
//
// Precision: numbers are written in the shortest decimal form that reads back
// to the same double (std::to_chars), so WriteMesh then ReadMesh returns
// positions, UVs and normals bit for bit, whatever their values; values read
// from a float32 file ("0.123456") are written back as the same short text.
#ifndef NFDT_CORE_IO_OBJ_FORMAT_H_
#define NFDT_CORE_IO_OBJ_FORMAT_H_

#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/io/read_limits.h"

namespace nfdt {

// Parses OBJ text. `path` only names the source in error messages, which read
// "<path>:<line>: <problem>". Does not run Mesh::Validate(). More vertices,
// faces or corners of one face than `limits` allow is RESOURCE_EXHAUSTED.
absl::StatusOr<Mesh> ParseObj(std::string_view text, const std::string& path,
                              const ReadLimits& limits = {});

// Reads only the `v` lines (#V by 3): the fast path for blendshapes and frames
// whose connectivity is known from elsewhere.
absl::StatusOr<Positions> ParseObjPositions(std::string_view text,
                                            const std::string& path,
                                            const ReadLimits& limits = {});

// OBJ text of `mesh` (v, vt, vn, then f with v/t/n corners).
std::string FormatObj(const Mesh& mesh);

}  // namespace nfdt

#endif  // NFDT_CORE_IO_OBJ_FORMAT_H_
