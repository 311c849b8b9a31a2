// How the process keeps freed heap memory: LibTorch's CPU tensors are large
// (a frame's activations are 0.3-200 MB) and short-lived, and glibc's
// defaults hand such blocks back to the kernel on every free, so each
// operator starts on fresh zero-filled pages.
#ifndef NFDT_CORE_BASE_HOST_MEMORY_H_
#define NFDT_CORE_BASE_HOST_MEMORY_H_

namespace nfdt {

// Keeps freed memory in the process for reuse: no mmap'd blocks (glibc maps
// every block above 128 KiB-32 MiB and unmaps it on free) and no trimming
// of the heap top. The process then holds on to its peak heap, as LibTorch's
// CUDA caching allocator does on a GPU. Measured on 2 cores
// (nfdt_bench_nn, width 64, 3 blocks): full attention at 1k vertices 1.5 ->
// 12.7 fps (batch 1) and 1.4 -> 11.0 (batch 8); induced at 20k vertices,
// batch 8, 0.45 -> 2.26 fps; full-attention training 2.1 -> 13.7 samples/s.
// Once per process; the engine and the learner call it. No-op without glibc.
void KeepFreedMemoryInProcess();

// Returns what the process keeps of freed memory to the kernel now (for an
// idle service, or before measuring the next peak). How much the resident
// set shrank, bytes (0 where unknown).
long long ReleaseFreedMemory();

}  // namespace nfdt

#endif  // NFDT_CORE_BASE_HOST_MEMORY_H_
