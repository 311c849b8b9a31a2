#include "core/base/parallel.h"

#include <algorithm>
#include <atomic>
#include <thread>
#include <vector>

namespace nfdt {
namespace {
std::atomic<int> budget{0};  // 0: hardware threads
}  // namespace

int HardwareThreads() {
  return std::max(1u, std::thread::hardware_concurrency());
}

void SetThreadBudget(int n) { budget = std::max(0, n); }

int ThreadBudget() {
  const int n = budget;
  return n > 0 ? n : HardwareThreads();
}

void ParallelFor(int begin, int end, const std::function<void(int)>& body,
                 int threads) {
  if (end <= begin) return;
  const int n = end - begin;
  if (threads <= 0) threads = ThreadBudget();
  threads = std::min(threads, n);
  if (threads == 1) {
    for (int i = begin; i < end; ++i) body(i);
    return;
  }
  std::atomic<int> next(begin);
  auto worker = [&]() {
    for (int i = next++; i < end; i = next++) body(i);
  };
  std::vector<std::thread> pool;
  pool.reserve(threads - 1);
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
}

}  // namespace nfdt
