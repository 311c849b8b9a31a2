// Peak resident memory of a benchmark row (Linux /proc): ResetPeak() before
// the row, PeakRssMiB() after. The engine keeps freed memory in the process
// (core/base/host_memory.h), so it is handed back first: each row's peak is
// its own.
#ifndef NFDT_BENCH_COMMON_PEAK_MEMORY_H_
#define NFDT_BENCH_COMMON_PEAK_MEMORY_H_

#include <cstdlib>
#include <fstream>
#include <string>

#include "core/base/host_memory.h"

namespace nfdt::bench {

inline void ResetPeak() {
  ReleaseFreedMemory();
  std::ofstream("/proc/self/clear_refs") << "5";
}

// Peak resident set since the last ResetPeak(), MiB; -1 where unknown.
inline double PeakRssMiB() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmHWM:", 0) == 0)
      return std::atof(line.c_str() + 6) / 1024.0;
  return -1;
}

}  // namespace nfdt::bench

#endif  // NFDT_BENCH_COMMON_PEAK_MEMORY_H_
