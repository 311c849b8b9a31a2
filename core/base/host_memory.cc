#include "core/base/host_memory.h"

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

long long ReleaseFreedMemory() {
#if defined(__GLIBC__) && (__GLIBC__ > 2 || __GLIBC_MINOR__ >= 33)
  const long long before = static_cast<long long>(mallinfo2().fordblks);
  malloc_trim(0);
  const long long after = static_cast<long long>(mallinfo2().fordblks);
  return before > after ? before - after : 0;
#elif defined(__GLIBC__)
  malloc_trim(0);
#endif
  return 0;
}

}  // namespace nfdt
