// PC2 point caches from memory. Properties: every frame has the header's
// point count and finite values; the total is within the limits.
#include <string>

#include "core/io/io_internal.h"
#include "fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  const nfdt::ReadLimits limits;
  absl::StatusOr<std::vector<nfdt::Positions>> frames =
      nfdt::io_internal::ParsePointCache(bytes, "fuzz.pc2", limits);
  if (frames.ok()) {
    int64_t total = 0;
    for (const nfdt::Positions& frame : *frames) {
      NFDT_FUZZ_CHECK(frame.rows() == (*frames)[0].rows());
      NFDT_FUZZ_CHECK(nfdt::FindNonFinite(frame).first < 0);
      total += frame.rows();
    }
    NFDT_FUZZ_CHECK(total <= limits.max_total_vertices);
  }
  return 0;
}
