#include "server/stream_reactor.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/status_macros.h"
#include "server/grpc_status.h"
#include "server/wire.h"

namespace nfdt::service {

grpc::ServerBidiReactor<v1::RetargetRequest, v1::RetargetResponse>*
RetargetServer::Impl::Retarget(grpc::CallbackServerContext* context) {
  return new RetargetReactor(this, context);
}

RetargetReactor::RetargetReactor(RetargetServer::Impl* impl,
                                 grpc::CallbackServerContext* context)
    : impl_(impl),
      context_(context),
      link_(std::make_shared<StreamLink>()),
      cancelled_(std::make_shared<std::atomic<bool>>(false)),
      number_(++impl->streams_opened_),
      started_at_(Clock::now()),
      last_progress_(started_at_) {
  link_->reactor = this;
  std::lock_guard<std::mutex> lock(mu_);
  absl::Status admitted = Guarded("Retarget", [&] { return Admit(); });
  if (!admitted.ok()) {
    Fail(admitted);
    return;
  }
  MaybeRead();
}

absl::Status RetargetReactor::Admit() {
  NFDT_RETURN_IF_ERROR(impl_->Admit(context_));
  std::lock_guard<std::mutex> lock(impl_->streams_mu_);
  if (impl_->active_streams_ >= impl_->options_.max_streams) {
    return absl::UnavailableError(absl::StrCat(
        "server at its stream limit (", impl_->options_.max_streams,
        "); retry later or on another server"));
  }
  impl_->streams_.insert(link_);
  ++impl_->active_streams_;
  counted_ = true;
  return absl::OkStatus();
}

void RetargetReactor::OnReadDone(bool ok) {
  std::lock_guard<std::mutex> lock(mu_);
  reading_ = false;
  last_progress_ = Clock::now();
  if (finish_called_) return;
  absl::Status s =
      Guarded(absl::StrCat("stream ", number_, " after frame ", last_index_),
              [&] { return ok ? HandleRequest() : HandleHalfClose(); });
  if (!s.ok()) {
    Fail(s);
    return;
  }
  MaybeRead();
  MaybeFinish();
}

void RetargetReactor::OnWriteDone(bool ok) {
  std::lock_guard<std::mutex> lock(mu_);
  writing_ = false;
  last_progress_ = Clock::now();
  if (!ok) {
    Fail(absl::CancelledError("client went away"));
    return;
  }
  if (finish_called_) return;
  if (current_write_.has_frame()) {
    impl_->metrics_.CountFrames("Retarget", 1);
    --window_;
    ++frames_done_;
    last_written_ = current_write_.frame().index();
  }
  current_write_.Clear();  // its displacements need not wait for the next
  StartNextWrite();
  MaybeRead();
  MaybeFinish();
}

void RetargetReactor::OnCancel() {
  std::lock_guard<std::mutex> lock(mu_);
  cancelled_->store(true);  // the batcher drops this stream's queued frames
  Fail(absl::CancelledError("cancelled by the client"));
}

void RetargetReactor::OnDone() {
  {
    std::lock_guard<std::mutex> lock(link_->mu);
    link_->reactor = nullptr;
  }
  cancelled_->store(true);
  {
    std::lock_guard<std::mutex> lock(impl_->streams_mu_);
    impl_->streams_.erase(link_);
  }
  const double seconds = Seconds(Clock::now() - started_at_);
  impl_->Log(absl::StrFormat(
      "stream %d ended peer=%s label=\"%s\" target=%s frames=%d "
      "seconds=%.3f fps=%.1f outcome=%s",
      number_, context_->peer(), label_, target_id_.empty() ? "-" : target_id_,
      frames_done_, seconds, seconds > 0 ? frames_done_ / seconds : 0.0,
      outcome_.ok() ? std::string("OK")
                    : absl::StrCat(absl::StatusCodeToString(outcome_.code()),
                                   ": ", outcome_.message())));
  delete this;
}

void RetargetReactor::OnStarted(absl::StatusOr<Started> started) {
  std::lock_guard<std::mutex> lock(mu_);
  last_progress_ = Clock::now();
  if (finish_called_) return;
  absl::Status s = Guarded("start message", [&]() -> absl::Status {
    NFDT_RETURN_IF_ERROR(started.status());
    phase_ = Phase::kStreaming;
    target_id_ = started->target_id;
    // Logged at the start too, so a server killed mid-stream still shows
    // what it was serving.
    impl_->Log(
        absl::StrFormat("stream %d started peer=%s label=\"%s\" target=%s",
                        number_, context_->peer(), label_, target_id_));
    v1::RetargetResponse response;
    v1::StreamStarted* s = response.mutable_started();
    s->set_target_id(target_id_);
    s->set_target_vertices(started->target_vertices);
    s->set_template_vertices(impl_->engine_->info().template_vertices);
    s->set_max_in_flight(impl_->options_.max_in_flight);
    Enqueue(std::move(response));
    return absl::OkStatus();
  });
  if (!s.ok()) {
    Fail(s);
    return;
  }
  MaybeRead();
  MaybeFinish();
}

void RetargetReactor::OnDecoded(const absl::Status& status) {
  std::lock_guard<std::mutex> lock(mu_);
  decoding_ = false;
  last_progress_ = Clock::now();
  if (finish_called_) return;
  if (!status.ok()) {
    Fail(status);
    return;
  }
  MaybeRead();
  MaybeFinish();
}

void RetargetReactor::OnResult(int64_t index,
                               absl::StatusOr<Positions> displacements) {
  std::lock_guard<std::mutex> lock(mu_);
  --unanswered_;
  last_progress_ = Clock::now();
  if (!read_at_.empty()) {  // frames are answered in the order read
    impl_->metrics_.ObserveFrameLatency(
        Seconds(last_progress_ - read_at_.front()));
    read_at_.pop_front();
  }
  if (finish_called_) return;
  const std::string what = absl::StrCat("frame ", index);
  absl::Status s = Guarded(what, [&]() -> absl::Status {
    if (!displacements.ok()) {
      return absl::Status(
          displacements.status().code(),
          absl::StrCat(what, ": ", displacements.status().message()));
    }
    NFDT_RETURN_IF_ERROR(CheckDisplacements(*displacements, what));
    v1::RetargetResponse response;
    v1::FrameResult* frame = response.mutable_frame();
    frame->set_index(index);
    EncodeDisplacements(*displacements, displacement_encoding_,
                        frame->mutable_displacements());
    Enqueue(std::move(response));
    return absl::OkStatus();
  });
  if (!s.ok()) {
    Fail(s);
    return;
  }
  MaybeFinish();
}

void RetargetReactor::CheckIdle(Clock::time_point now) {
  std::lock_guard<std::mutex> lock(mu_);
  const double limit = impl_->options_.stream_idle_seconds;
  if (finish_called_) {
    // A client that reads nothing never takes its status either.
    if (!cancel_sent_ && Seconds(now - finished_at_) >= limit) {
      cancel_sent_ = true;
      context_->TryCancel();
    }
    return;
  }
  // Waiting on the server (a registration, a decode, the batcher) is not
  // the client's idleness.
  if (phase_ == Phase::kStarting || decoding_ || unanswered_ > 0) return;
  if (Seconds(now - last_progress_) < limit) return;
  if (writing_) {
    Fail(absl::DeadlineExceededError(absl::StrFormat(
        "the client read no response for %gs (idle limit); answers after "
        "frame %d were not delivered",
        limit, last_written_)));
  } else if (phase_ == Phase::kAwaitStart) {
    Fail(absl::DeadlineExceededError(absl::StrFormat(
        "no start message within the stream idle limit of %gs", limit)));
  } else if (summary_queued_ && writes_.empty()) {
    FinishWith(absl::OkStatus());  // all delivered; the client never closed
  } else {
    Fail(absl::DeadlineExceededError(absl::StrFormat(
        "no message for %gs after frame %d (idle limit)", limit, last_index_)));
  }
}

void RetargetReactor::EndForDrain() {
  std::lock_guard<std::mutex> lock(mu_);
  Fail(absl::UnavailableError(
      last_written_ >= 0
          ? absl::StrCat("server shutting down; resume after frame ",
                         last_written_)
          : std::string("server shutting down; retry on another server")));
}

absl::Status RetargetReactor::HandleRequest() {
  const int64_t bytes = static_cast<int64_t>(request_.ByteSizeLong());
  const std::string what =
      request_.has_frame()
          ? absl::StrCat("frame ", request_.frame().index())
          : std::string(request_.has_start() ? "start message" : "message");
  if (bytes > impl_->options_.max_message_bytes) {
    return absl::ResourceExhaustedError(
        absl::StrCat(what, ": ", bytes, " bytes, over the limit of ",
                     impl_->options_.max_message_bytes));
  }
  switch (request_.message_case()) {
    case v1::RetargetRequest::kStart:
      return HandleStart(request_.mutable_start());
    case v1::RetargetRequest::kFrame:
      return HandleFrame(request_.mutable_frame());
    case v1::RetargetRequest::kEnd:
      return HandleEnd();
    default:
      return absl::InvalidArgumentError(
          "RetargetRequest carries neither start, frame nor end");
  }
}

absl::Status RetargetReactor::HandleHalfClose() {
  half_closed_ = true;  // the end of frames, with or without an end message
  if (phase_ == Phase::kAwaitStart) {
    return absl::FailedPreconditionError(
        "stream closed before its start message");
  }
  return absl::OkStatus();
}

absl::Status RetargetReactor::HandleStart(v1::StreamStart* start) {
  if (phase_ != Phase::kAwaitStart) {
    return absl::FailedPreconditionError(
        end_received_ ? "a start message after the end message"
                      : "a second start message");
  }
  label_ = start->label().substr(0, 200);
  const v1::RetargetOptions& o = start->options();
  if (!v1::DisplacementEncoding_IsValid(o.displacement_encoding()) ||
      !v1::FrameEncoding_IsValid(o.frame_encoding())) {
    return absl::InvalidArgumentError(
        "start message: unknown displacement or frame encoding");
  }
  displacement_encoding_ = o.displacement_encoding();
  frame_encoding_ = o.frame_encoding();
  const bool by_id = start->target_case() == v1::StreamStart::kTargetId;
  const bool inline_neutral =
      start->target_case() == v1::StreamStart::kNeutralDraco;
  // An inline neutral is a registration (the registration executor); an id
  // is a look-up (the light decode executor).
  BoundedExecutor& executor = inline_neutral ? *impl_->heavy_ : *impl_->decode_;
  // Moved out (mutable_ on a oneof member would switch the oneof).
  std::string id, neutral;
  if (by_id) id = std::move(*start->mutable_target_id());
  if (inline_neutral) neutral = std::move(*start->mutable_neutral_draco());
  auto task = [impl = impl_, link = link_, cancelled = cancelled_, by_id,
               inline_neutral, reading = ReadingOf(*start),
               face_sizes = FaceSizesOf(*start), id = std::move(id),
               neutral = std::move(neutral)] {
    absl::StatusOr<Started> started = absl::CancelledError("stream ended");
    if (!cancelled->load()) {
      absl::Status s = Guarded("start message", [&]() -> absl::Status {
        NFDT_ASSIGN_OR_RETURN(
            std::string target,
            impl->ResolveTarget(by_id ? &id : nullptr, reading,
                                inline_neutral ? &neutral : nullptr,
                                face_sizes));
        NFDT_ASSIGN_OR_RETURN(Mesh mesh, impl->engine_->TargetNeutral(target));
        started = Started{target, mesh.num_vertices()};
        return absl::OkStatus();
      });
      if (!s.ok()) started = s;
    }
    std::lock_guard<std::mutex> lock(link->mu);
    if (link->reactor != nullptr) link->reactor->OnStarted(std::move(started));
  };
  if (!executor.TrySubmit(std::move(task))) return ExecutorFull(executor);
  phase_ = Phase::kStarting;
  return absl::OkStatus();
}

absl::Status RetargetReactor::HandleFrame(v1::Frame* frame) {
  const int64_t index = frame->index();
  if (end_received_) {
    return absl::FailedPreconditionError(
        absl::StrCat("frame ", index, " after the end message"));
  }
  if (phase_ != Phase::kStreaming) {
    return absl::FailedPreconditionError(
        absl::StrCat("frame ", index, " before the start message"));
  }
  if (index < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame ", index, ": negative index"));
  }
  if (last_index_ >= 0 && index <= last_index_) {
    return absl::FailedPreconditionError(
        absl::StrCat("frame ", index, " out of order: after frame ",
                     last_index_, " indices must increase"));
  }
  // Decoded on the executor, then handed to the batcher from there: the
  // next read waits for it, so the stream's frames reach the batcher in
  // order.
  auto task = [impl = impl_, link = link_, cancelled = cancelled_,
               target = target_id_, encoding = frame_encoding_, index,
               bytes = std::move(*frame->mutable_positions_draco())] {
    absl::Status s = absl::CancelledError("stream ended");
    if (!cancelled->load()) {
      const std::string what = absl::StrCat("frame ", index);
      s = Guarded(what, [&]() -> absl::Status {
        NFDT_ASSIGN_OR_RETURN(
            Positions positions,
            DecodeTemplatePositions(
                bytes, encoding,
                impl->engine_->template_rig().neutral.positions, what));
        impl->worker_->Submit(
            FrameWork{target, std::move(positions), cancelled,
                      [link, index](absl::StatusOr<Positions> result) {
                        std::lock_guard<std::mutex> lock(link->mu);
                        if (link->reactor != nullptr) {
                          link->reactor->OnResult(index, std::move(result));
                        }
                      }});
        return absl::OkStatus();
      });
    }
    std::lock_guard<std::mutex> lock(link->mu);
    if (link->reactor != nullptr) link->reactor->OnDecoded(s);
  };
  if (!impl_->decode_->TrySubmit(std::move(task))) {
    return ExecutorFull(*impl_->decode_);
  }
  last_index_ = index;
  read_at_.push_back(Clock::now());
  decoding_ = true;
  ++window_;
  ++unanswered_;
  return absl::OkStatus();
}

absl::Status RetargetReactor::HandleEnd() {
  if (phase_ == Phase::kAwaitStart) {
    return absl::FailedPreconditionError(
        "end message before the start message");
  }
  if (end_received_) {
    return absl::FailedPreconditionError("a second end message");
  }
  end_received_ = true;  // reading goes on: only the half-close may follow
  return absl::OkStatus();
}

void RetargetReactor::MaybeRead() {
  if (reading_ || half_closed_ || finish_called_ ||
      phase_ == Phase::kStarting || decoding_ ||
      window_ >= impl_->options_.max_in_flight) {
    return;
  }
  reading_ = true;
  StartRead(&request_);
}

void RetargetReactor::Enqueue(v1::RetargetResponse response) {
  writes_.push_back(std::move(response));
  StartNextWrite();
}

void RetargetReactor::StartNextWrite() {
  if (writing_ || writes_.empty() || finish_called_) return;
  current_write_ = std::move(writes_.front());
  writes_.pop_front();
  writing_ = true;
  StartWrite(&current_write_);
}

void RetargetReactor::Fail(const absl::Status& status) {
  if (finish_called_) return;
  if (error_.ok()) error_ = status;
  cancelled_->store(true);
  MaybeFinish();
}

// Ends with the first error at once (answers not yet written are dropped:
// the client resumes after the last frame it got), or with OK once the
// summary is written and the client has half-closed.
void RetargetReactor::MaybeFinish() {
  if (finish_called_) return;
  if (!error_.ok()) {
    writes_.clear();
    FinishWith(error_);
    return;
  }
  if (!summary_queued_ && (end_received_ || half_closed_) &&
      phase_ == Phase::kStreaming && window_ == 0 && !decoding_) {
    summary_queued_ = true;
    v1::RetargetResponse response;
    response.mutable_end()->set_frames(frames_done_);
    response.mutable_end()->set_seconds(Seconds(Clock::now() - started_at_));
    Enqueue(std::move(response));
  }
  if (summary_queued_ && half_closed_ && !writing_ && writes_.empty()) {
    FinishWith(absl::OkStatus());
  }
}

void RetargetReactor::FinishWith(const absl::Status& status) {
  finish_called_ = true;
  outcome_ = status;
  finished_at_ = Clock::now();
  cancelled_->store(true);
  impl_->metrics_.CountRequest("Retarget", status.code(),
                               Seconds(finished_at_ - started_at_));
  if (counted_) {
    std::lock_guard<std::mutex> lock(impl_->streams_mu_);
    --impl_->active_streams_;
    counted_ = false;
    impl_->streams_cv_.notify_all();
  }
  Finish(ToGrpcStatus(status));
}

}  // namespace nfdt::service
