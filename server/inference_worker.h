// The dynamic batcher between all Retarget streams and the engine: one worker
// thread per device takes frames from every stream, whatever their targets,
// forms batches (up to `max_batch` frames, waiting at most `max_wait` for a
// batch to fill, like Triton's dynamic batcher), makes one engine call per
// batch (Engine::TransferBatch: each frame's result the same whatever the
// batch) and answers each frame through its callback, in submission order.
// Frames of a cancelled stream are dropped unanswered.
#ifndef NFDT_SERVER_INFERENCE_WORKER_H_
#define NFDT_SERVER_INFERENCE_WORKER_H_

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/nn/engine.h"

namespace nfdt::service {

struct BatcherOptions {
  int max_batch = 8;         // frames per engine call
  double max_wait_ms = 2.0;  // how long the first frame waits for more
  // After this long without frames, the heap the engine kept from its work
  // goes back to the kernel (core/base/host_memory.h), so a burst of large
  // meshes does not hold the process at its peak; 0: never.
  double idle_release_s = 10;
  // Told how many bytes each idle release gave back; may be null.
  std::function<void(long long bytes)> on_release;
  // Told the frames and distinct targets of each engine call, before it
  // runs; may be null.
  std::function<void(int frames, int targets)> on_batch;
  absl::Status Validate() const;
};

// One frame of work. `done` runs on the worker thread with the target
// displacements (#Vtarget by 3, millimetres) or the engine's error.
struct FrameWork {
  std::string target_id;
  Positions template_frame;                      // #Vtemplate by 3, millimetres
  std::shared_ptr<std::atomic<bool>> cancelled;  // set: drop unanswered
  std::function<void(absl::StatusOr<Positions>)> done;
};

struct BatcherStats {
  long long frames = 0;   // sent to the engine
  long long batches = 0;  // engine calls; frames / batches: the mean batch
  long long multi_target_batches = 0;  // calls carrying several targets
  long long dropped = 0;               // frames of cancelled streams
  long long memory_releases = 0;
};

class InferenceWorker {
 public:
  InferenceWorker(Engine* engine, BatcherOptions options);
  ~InferenceWorker();  // finishes queued work, then joins
  InferenceWorker(const InferenceWorker&) = delete;
  InferenceWorker& operator=(const InferenceWorker&) = delete;

  // Queues one frame. The caller bounds how many it has queued (per-stream
  // flow control), so the queue is bounded by streams x in-flight frames.
  void Submit(FrameWork work);
  BatcherStats stats() const;

 private:
  void Loop();
  // Waits for work (releasing kept memory when idle long enough), then
  // takes up to max_batch frames of live streams into `batch` (maybe none,
  // when all were cancelled); false once stopping and drained.
  bool NextBatch(std::vector<FrameWork>* batch);
  // One engine call for the batch; answers every frame not cancelled.
  void Run(std::vector<FrameWork>& batch);

  Engine* engine_;
  BatcherOptions options_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::pair<std::chrono::steady_clock::time_point, FrameWork>>
      queue_;
  bool stopping_ = false;
  bool worked_since_release_ = false;
  BatcherStats stats_;
  std::thread thread_;
};

}  // namespace nfdt::service

#endif  // NFDT_SERVER_INFERENCE_WORKER_H_
