#include "server/inference_worker.h"

#include <exception>
#include <new>
#include <set>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/base/host_memory.h"

namespace nfdt::service {

absl::Status BatcherOptions::Validate() const {
  if (max_batch < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_batch must be >= 1, got ", max_batch));
  }
  if (!(max_wait_ms >= 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_batch_wait_ms must be >= 0, got ", max_wait_ms));
  }
  if (!(idle_release_s >= 0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "release_memory_idle_seconds must be >= 0, got ", idle_release_s));
  }
  return absl::OkStatus();
}

InferenceWorker::InferenceWorker(Engine* engine, BatcherOptions options)
    : engine_(engine), options_(options), thread_([this] { Loop(); }) {}

InferenceWorker::~InferenceWorker() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void InferenceWorker::Submit(FrameWork work) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    queue_.emplace_back(std::chrono::steady_clock::now(), std::move(work));
  }
  cv_.notify_all();
}

BatcherStats InferenceWorker::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stats_;
}

void InferenceWorker::Loop() {
  std::vector<FrameWork> batch;
  while (NextBatch(&batch)) {
    if (!batch.empty()) Run(batch);
  }
}

bool InferenceWorker::NextBatch(std::vector<FrameWork>* batch) {
  const auto max_wait =
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double, std::milli>(options_.max_wait_ms));
  const auto idle =
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double>(options_.idle_release_s));
  batch->clear();
  std::unique_lock<std::mutex> lock(mu_);
  const auto has_work = [&] { return stopping_ || !queue_.empty(); };
  while (!has_work()) {
    if (options_.idle_release_s > 0 && worked_since_release_) {
      if (cv_.wait_for(lock, idle, has_work)) break;
      // Idle since the last batch: hand the kept heap back.
      worked_since_release_ = false;
      ++stats_.memory_releases;
      lock.unlock();
      const long long bytes = ReleaseFreedMemory();
      if (options_.on_release) options_.on_release(bytes);
      lock.lock();
    } else {
      cv_.wait(lock, has_work);
    }
  }
  if (queue_.empty()) return false;  // stopping and drained
  // Wait for the batch to fill, at most max_wait after its first frame.
  const auto deadline = queue_.front().first + max_wait;
  cv_.wait_until(lock, deadline, [&] {
    return stopping_ || static_cast<int>(queue_.size()) >= options_.max_batch;
  });
  while (!queue_.empty() &&
         static_cast<int>(batch->size()) < options_.max_batch) {
    FrameWork work = std::move(queue_.front().second);
    queue_.pop_front();
    if (work.cancelled && work.cancelled->load()) {
      ++stats_.dropped;
      continue;
    }
    batch->push_back(std::move(work));
  }
  if (batch->empty()) return true;
  std::set<std::string> targets;
  for (const FrameWork& work : *batch) targets.insert(work.target_id);
  worked_since_release_ = true;
  stats_.frames += batch->size();
  ++stats_.batches;
  if (targets.size() > 1) ++stats_.multi_target_batches;
  lock.unlock();
  if (options_.on_batch)
    options_.on_batch(static_cast<int>(batch->size()),
                      static_cast<int>(targets.size()));
  return true;
}

void InferenceWorker::Run(std::vector<FrameWork>& batch) {
  // One call for every target in the batch: the engine computes each frame
  // on its own, so a frame's answer does not depend on its company.
  std::vector<TargetFrame> frames;
  frames.reserve(batch.size());
  for (FrameWork& work : batch)
    frames.push_back({work.target_id, std::move(work.template_frame)});
  std::vector<absl::StatusOr<Positions>> results;
  absl::Status failed;
  try {
    results = engine_->TransferBatch(frames);
  } catch (const std::bad_alloc&) {
    failed = absl::ResourceExhaustedError("engine: out of memory");
  } catch (const std::exception& e) {
    failed = absl::InternalError(
        absl::StrCat("engine: unexpected exception: ", e.what()));
  }
  if (failed.ok() && results.size() != frames.size()) {
    failed = absl::InternalError(absl::StrCat(
        "engine returned ", results.size(), " frames for ", frames.size()));
  }
  for (size_t k = 0; k < batch.size(); ++k) {
    FrameWork& work = batch[k];
    if (work.cancelled && work.cancelled->load()) continue;
    if (failed.ok()) {
      work.done(std::move(results[k]));
    } else {
      work.done(failed);
    }
  }
}

}  // namespace nfdt::service
