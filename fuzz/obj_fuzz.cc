// OBJ text. Properties: a parsed mesh that validates writes back (FormatObj)
// to text that parses to the same mesh, bit for bit (obj_format.h promises
// it); the positions-only parse agrees with the full one.
#include <string_view>

#include "core/io/obj_format.h"
#include "fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  nfdt::ReadLimits limits;
  limits.max_vertices = 100'000;
  limits.max_faces = 100'000;
  absl::StatusOr<nfdt::Mesh> mesh = nfdt::ParseObj(text, "fuzz.obj", limits);
  absl::StatusOr<nfdt::Positions> positions =
      nfdt::ParseObjPositions(text, "fuzz.obj", limits);
  if (mesh.ok()) {
    NFDT_FUZZ_CHECK(positions.ok());
    NFDT_FUZZ_CHECK(positions->rows() == mesh->positions.rows());
    if (mesh->Validate().ok()) {
      const std::string again = nfdt::FormatObj(*mesh);
      absl::StatusOr<nfdt::Mesh> back = nfdt::ParseObj(again, "again.obj");
      NFDT_FUZZ_CHECK(back.ok());
      NFDT_FUZZ_CHECK(*back == *mesh);
    }
  }
  return 0;
}
