#include "server/executor.h"

#include <utility>

namespace nfdt::service {

BoundedExecutor::BoundedExecutor(std::string name, int threads,
                                 int queue_capacity)
    : name_(std::move(name)),
      capacity_(queue_capacity < 1 ? 1 : queue_capacity) {
  for (int i = 0; i < (threads < 1 ? 1 : threads); ++i) {
    threads_.emplace_back([this] { Loop(); });
  }
}

BoundedExecutor::~BoundedExecutor() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  for (std::thread& t : threads_) t.join();
}

bool BoundedExecutor::TrySubmit(std::function<void()> task) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_ || static_cast<int>(queue_.size()) >= capacity_) {
      ++refused_;
      return false;
    }
    queue_.push_back(std::move(task));
  }
  cv_.notify_one();
  return true;
}

int BoundedExecutor::queued() const {
  std::lock_guard<std::mutex> lock(mu_);
  return static_cast<int>(queue_.size());
}

int BoundedExecutor::running() const {
  std::lock_guard<std::mutex> lock(mu_);
  return running_;
}

long long BoundedExecutor::refused() const {
  std::lock_guard<std::mutex> lock(mu_);
  return refused_;
}

void BoundedExecutor::Loop() {
  while (true) {
    std::function<void()> task;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping and drained
      task = std::move(queue_.front());
      queue_.pop_front();
      ++running_;
    }
    try {
      task();
    } catch (...) {
      // Tasks report through their call; one that throws anyway must not
      // take the thread (and every later task) with it.
    }
    std::lock_guard<std::mutex> lock(mu_);
    --running_;
  }
}

}  // namespace nfdt::service
