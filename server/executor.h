// A fixed pool of threads with a bounded queue, for the service's heavy work
// (registrations, rig transfers, frame decoding) so gRPC's callback threads
// only hand work over and return. TrySubmit refuses at once when the queue is
// full; the caller answers its call with UNAVAILABLE.
#ifndef NFDT_SERVER_EXECUTOR_H_
#define NFDT_SERVER_EXECUTOR_H_

#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace nfdt::service {

class BoundedExecutor {
 public:
  // `threads` >= 1 run tasks; at most `queue_capacity` >= 1 wait beside them.
  BoundedExecutor(std::string name, int threads, int queue_capacity);
  // Stops taking tasks, runs those already queued (each task must end
  // quickly once its call is cancelled), then joins.
  ~BoundedExecutor();
  BoundedExecutor(const BoundedExecutor&) = delete;
  BoundedExecutor& operator=(const BoundedExecutor&) = delete;

  // Queues `task`; false when `queue_capacity` tasks already wait or the
  // executor is stopping. A task's exception is caught and dropped (tasks
  // report through their own call).
  bool TrySubmit(std::function<void()> task);

  const std::string& name() const { return name_; }
  int threads() const { return static_cast<int>(threads_.size()); }
  int capacity() const { return capacity_; }
  int queued() const;   // waiting, not yet started
  int running() const;  // started, not yet done
  long long refused() const;

 private:
  void Loop();

  const std::string name_;
  const int capacity_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> queue_;
  bool stopping_ = false;
  int running_ = 0;
  long long refused_ = 0;
  std::vector<std::thread> threads_;
};

}  // namespace nfdt::service

#endif  // NFDT_SERVER_EXECUTOR_H_
