// KeepFreedMemoryInProcess: large blocks come from the heap and stay there
// when freed (glibc's malloc statistics show it); ReleaseFreedMemory hands
// them back.
#include "core/base/host_memory.h"

#include <cstdlib>
#include <cstring>

#include "gtest/gtest.h"

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace nfdt {
namespace {

#if defined(__GLIBC__) && (__GLIBC__ > 2 || __GLIBC_MINOR__ >= 33)
TEST(HostMemoryTest, LargeBlocksStayInTheHeapUntilReleased) {
  KeepFreedMemoryInProcess();
  KeepFreedMemoryInProcess();  // once per process: a second call is harmless
  const size_t bytes = size_t{64} << 20;  // above glibc's largest threshold
  const size_t mapped_before = mallinfo2().hblkhd;
  char* block = static_cast<char*>(std::malloc(bytes));
  ASSERT_NE(block, nullptr);
  std::memset(block, 1, bytes);
  EXPECT_EQ(mallinfo2().hblkhd, mapped_before) << "the block was mmap'd";
  std::free(block);
  // Freed, it stays with the process for the next frame's tensors.
  EXPECT_GE(mallinfo2().fordblks, bytes);
  // Released, the resident set shrinks by about the block.
  EXPECT_GT(ReleaseFreedMemory(), static_cast<long long>(bytes / 2));
  EXPECT_LT(mallinfo2().fordblks, bytes);
}
#else
TEST(HostMemoryTest, LargeBlocksStayInTheHeapUntilReleased) {
  GTEST_SKIP() << "needs glibc >= 2.33 (mallinfo2)";
}
#endif

}  // namespace
}  // namespace nfdt
