// Draco buffers as the server receives them: a target neutral (mesh) and
// frames (point clouds, absolute or relative to a reference), decoded with
// the default limits. Properties: a decoded mesh is valid and holds no more
// than the limits allow; a decoded frame has the reference's count.
#include <string>

#include "core/io/draco_codec.h"
#include "fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  const nfdt::ReadLimits limits;
  absl::StatusOr<nfdt::Mesh> mesh = nfdt::DecodeMeshDraco(bytes, limits);
  if (mesh.ok()) {
    NFDT_FUZZ_CHECK(mesh->num_vertices() <= limits.max_vertices);
    NFDT_FUZZ_CHECK(mesh->num_faces() <= limits.max_faces);
    NFDT_FUZZ_CHECK(mesh->Validate().ok());
  }
  absl::StatusOr<nfdt::Positions> points =
      nfdt::DecodePositionsDraco(bytes, -1, limits);
  if (points.ok()) {
    NFDT_FUZZ_CHECK(points->rows() > 0 &&
                    points->rows() <= limits.max_vertices);
    NFDT_FUZZ_CHECK(nfdt::FindNonFinite(*points).first < 0);
  }
  static const nfdt::DracoFrameCodec* codec = [] {
    nfdt::Positions reference(8, 3);
    for (int i = 0; i < 8; ++i) {
      reference.row(i) << (i & 1) * 10.0, (i & 2) * 5.0, (i & 4) * 2.5;
    }
    return new nfdt::DracoFrameCodec(reference, nfdt::DracoOptions{});
  }();
  absl::StatusOr<nfdt::Positions> frame = codec->Decode(bytes);
  if (frame.ok()) NFDT_FUZZ_CHECK(frame->rows() == codec->num_vertices());
  return 0;
}
