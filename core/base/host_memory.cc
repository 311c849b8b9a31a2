#include "core/base/host_memory.h"

#include <unistd.h>

#include <fstream>
#include <limits>
#include <mutex>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace nfdt {

void KeepFreedMemoryInProcess() {
#if defined(__GLIBC__)
  static std::once_flag once;
  std::call_once(once, [] {
    mallopt(M_MMAP_MAX, 0);
    mallopt(M_TRIM_THRESHOLD, std::numeric_limits<int>::max());
  });
#endif
}

namespace {

// Resident set in bytes (Linux /proc), -1 where unknown.
long long ResidentBytes() {
  std::ifstream statm("/proc/self/statm");
  long long pages_total = 0, pages_resident = 0;
  if (!(statm >> pages_total >> pages_resident)) return -1;
  return pages_resident * sysconf(_SC_PAGESIZE);
}

}  // namespace

long long ReleaseFreedMemory() {
#if defined(__GLIBC__)
  const long long before = ResidentBytes();
  malloc_trim(0);  // trims the top and madvises free pages inside the heap
  const long long after = ResidentBytes();
  if (before >= 0 && after >= 0 && before > after) return before - after;
#endif
  return 0;
}

}  // namespace nfdt
