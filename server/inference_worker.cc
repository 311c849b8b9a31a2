#include "server/inference_worker.h"

#include <exception>
#include <new>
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
  const auto max_wait =
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double, std::milli>(options_.max_wait_ms));
  const auto idle =
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double>(options_.idle_release_s));
  while (true) {
    std::vector<FrameWork> batch;
    {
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
      if (queue_.empty()) return;  // stopping and drained
      // Wait for the batch to fill, at most max_wait after its first frame.
      const auto deadline = queue_.front().first + max_wait;
      cv_.wait_until(lock, deadline, [&] {
        return stopping_ ||
               static_cast<int>(queue_.size()) >= options_.max_batch;
      });
      while (!queue_.empty() &&
             static_cast<int>(batch.size()) < options_.max_batch) {
        FrameWork work = std::move(queue_.front().second);
        queue_.pop_front();
        if (work.cancelled && work.cancelled->load()) {
          ++stats_.dropped;
          continue;
        }
        batch.push_back(std::move(work));
      }
      if (batch.empty()) continue;
      worked_since_release_ = true;
      stats_.frames += batch.size();
      ++stats_.batches;
    }
    // The engine takes one target per call: group the batch by target,
    // keeping each stream's frames in order (a stream has one target).
    std::vector<bool> taken(batch.size(), false);
    for (size_t i = 0; i < batch.size(); ++i) {
      if (taken[i]) continue;
      std::vector<size_t> members;
      std::vector<Positions> frames;
      for (size_t j = i; j < batch.size(); ++j) {
        if (!taken[j] && batch[j].target_id == batch[i].target_id) {
          taken[j] = true;
          members.push_back(j);
          frames.push_back(std::move(batch[j].template_frame));
        }
      }
      absl::StatusOr<std::vector<Positions>> result =
          absl::InternalError("engine call did not run");
      try {
        result = engine_->Transfer(batch[i].target_id, frames);
      } catch (const std::bad_alloc&) {
        result = absl::ResourceExhaustedError("engine: out of memory");
      } catch (const std::exception& e) {
        result = absl::InternalError(
            absl::StrCat("engine: unexpected exception: ", e.what()));
      }
      if (result.ok() && result->size() != frames.size()) {
        result = absl::InternalError(absl::StrCat(
            "engine returned ", result->size(), " frames for ", frames.size()));
      }
      for (size_t k = 0; k < members.size(); ++k) {
        FrameWork& work = batch[members[k]];
        if (work.cancelled && work.cancelled->load()) continue;
        if (result.ok()) {
          work.done(std::move((*result)[k]));
        } else {
          work.done(result.status());
        }
      }
    }
  }
}

}  // namespace nfdt::service
