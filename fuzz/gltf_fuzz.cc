// glTF rigs from memory: the first byte picks .glb (even) or .gltf (odd),
// the rest is the file. Properties: a parsed rig validates and stays within
// the limits (its shapes count towards max_total_vertices).
#include <string>

#include "core/io/io_internal.h"
#include "fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string ext = data[0] % 2 == 0 ? "glb" : "gltf";
  const std::string bytes(reinterpret_cast<const char*>(data + 1), size - 1);
  nfdt::ReadLimits limits;
  limits.max_vertices = 100'000;
  limits.max_faces = 100'000;
  limits.max_total_vertices = 1'000'000;
  absl::StatusOr<nfdt::Rig> rig = nfdt::io_internal::ParseGltfRig(
      bytes, ext, "fuzz." + ext, /*folder=*/"", limits);
  if (rig.ok()) {
    NFDT_FUZZ_CHECK(rig->Validate().ok());
    NFDT_FUZZ_CHECK(rig->neutral.num_vertices() <= limits.max_vertices);
    NFDT_FUZZ_CHECK(static_cast<int64_t>(rig->neutral.num_vertices()) *
                        (1 + rig->num_shapes()) <=
                    limits.max_total_vertices);
  }
  return 0;
}
