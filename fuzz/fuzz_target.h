// The one entry point every fuzz target defines, as libFuzzer calls it. The
// same executable links either libFuzzer (NFDT_FUZZ=ON, clang) or
// replay_main.cc, which runs the target over files and folders so the seed
// corpus and the regression inputs run as ctest tests in every build.
#ifndef NFDT_FUZZ_FUZZ_TARGET_H_
#define NFDT_FUZZ_FUZZ_TARGET_H_

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

// Stops the process when a property every input must keep is broken, so
// libFuzzer records the input (and replay fails the test).
#define NFDT_FUZZ_CHECK(condition)                                             \
  do {                                                                         \
    if (!(condition)) {                                                        \
      std::fprintf(stderr, "%s:%d: property broken: %s\n", __FILE__, __LINE__, \
                   #condition);                                                \
      std::abort();                                                            \
    }                                                                          \
  } while (0)

#endif  // NFDT_FUZZ_FUZZ_TARGET_H_
