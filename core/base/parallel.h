// Data-parallel loops over all cores; the thread count is the caller's choice.
#ifndef NFDT_CORE_BASE_PARALLEL_H_
#define NFDT_CORE_BASE_PARALLEL_H_

#include <functional>

namespace nfdt {

// Number of hardware threads (at least 1).
int HardwareThreads();

// The process's thread budget: what "all cores" (a thread count <= 0) means
// for ParallelFor and the inference engine. A command's --threads sets it
// once, before its work starts, so a job sharing a machine (an eval beside a
// training) stays on its cores. n <= 0: all hardware threads (the default).
void SetThreadBudget(int n);
// The budget, at least 1.
int ThreadBudget();

// Calls body(i) for i in [begin, end) on up to `threads` threads (<= 0: the
// thread budget). Iterations are handed out dynamically, so uneven work
// balances. `body` must be safe to call concurrently for different i.
void ParallelFor(int begin, int end, const std::function<void(int)>& body,
                 int threads = 0);

}  // namespace nfdt

#endif  // NFDT_CORE_BASE_PARALLEL_H_
