#include "server/service.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <climits>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <set>
#include <thread>
#include <utility>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/string_view.h"
#include "core/base/hash.h"
#include "core/base/status_macros.h"
#include "core/base/version.h"
#include "core/io/draco_codec.h"
#include "grpcpp/ext/proto_server_reflection_plugin.h"
#include "grpcpp/grpcpp.h"
#include "grpcpp/health_check_service_interface.h"
#include "nfdt/v1/nfdt.grpc.pb.h"
#include "server/grpc_status.h"
#include "server/inference_worker.h"
#include "server/wire.h"

namespace nfdt::service {

using Clock = std::chrono::steady_clock;

namespace {

// The batcher's part of the server options (max_batch 0, "by device",
// counts as 1 until Start resolves it).
BatcherOptions BatcherOf(const ServerOptions& o) {
  BatcherOptions b;
  b.max_batch = std::max(1, o.max_batch);
  b.max_wait_ms = o.max_batch_wait_ms;
  b.idle_release_s = o.release_memory_idle_seconds;
  return b;
}

}  // namespace

absl::Status ServerOptions::Validate() const {
  if (listen.empty()) return absl::InvalidArgumentError("--listen is empty");
  if (tls_cert_pem.empty() != tls_key_pem.empty()) {
    return absl::InvalidArgumentError(
        "TLS needs both a certificate and a key (--tls-cert, --tls-key)");
  }
  if (!tls_client_ca_pem.empty() && tls_cert_pem.empty()) {
    return absl::InvalidArgumentError(
        "--tls-client-ca (mTLS) needs --tls-cert and --tls-key");
  }
  if (max_in_flight < 1 || max_streams < 1 || max_vertices < 1 ||
      max_message_bytes < 1024) {
    return absl::InvalidArgumentError(absl::StrCat(
        "limits must be positive (max_in_flight ", max_in_flight,
        ", max_streams ", max_streams, ", max_vertices ", max_vertices,
        ", max_message_bytes >= 1024: ", max_message_bytes, ")"));
  }
  if (!(stream_idle_seconds > 0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "stream_idle_seconds must be > 0, got ", stream_idle_seconds));
  }
  if (max_batch < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_batch must be >= 0 (0: by device), got ", max_batch));
  }
  NFDT_RETURN_IF_ERROR(BatcherOf(*this).Validate());
  if (!allow_insecure_remote && !IsLoopbackAddress(listen) &&
      (tls_cert_pem.empty() || token.empty())) {
    return absl::FailedPreconditionError(absl::StrCat(
        "refusing to listen on ", listen,
        " without TLS and a token; use a loopback address, give --tls-cert, "
        "--tls-key and a token, or pass --allow-insecure-remote"));
  }
  return absl::OkStatus();
}

bool IsLoopbackAddress(const std::string& listen) {
  absl::string_view a(listen);
  if (absl::StartsWith(a, "unix:")) return true;
  if (absl::StartsWith(a, "ipv4:")) a.remove_prefix(5);
  if (absl::StartsWith(a, "ipv6:")) a.remove_prefix(5);
  return absl::StartsWith(a, "127.") || absl::StartsWith(a, "[::1]") ||
         absl::StartsWith(a, "localhost:");
}

namespace {

bool ConstantTimeEquals(absl::string_view a, absl::string_view b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= a[i] ^ b[i];
  return diff == 0;
}

double Seconds(Clock::duration d) {
  return std::chrono::duration<double>(d).count();
}

}  // namespace

class RetargetReactor;

class RetargetServer::Impl final : public v1::Retargeting::CallbackService {
 public:
  Impl(std::unique_ptr<Engine> engine, ServerOptions options)
      : engine_(std::move(engine)), options_(std::move(options)) {}

  ~Impl() override { Stop(0); }

  absl::Status Start();
  void Stop(double deadline_seconds);

  grpc::ServerUnaryReactor* GetInfo(grpc::CallbackServerContext* context,
                                    const v1::GetInfoRequest* request,
                                    v1::GetInfoResponse* response) override;
  grpc::ServerUnaryReactor* RegisterTarget(
      grpc::CallbackServerContext* context,
      const v1::RegisterTargetRequest* request,
      v1::RegisterTargetResponse* response) override;
  grpc::ServerBidiReactor<v1::RetargetRequest, v1::RetargetResponse>* Retarget(
      grpc::CallbackServerContext* context) override;
  grpc::ServerWriteReactor<v1::TransferBlendshapesResponse>*
  TransferBlendshapes(grpc::CallbackServerContext* context,
                      const v1::TransferBlendshapesRequest* request) override;

  // Token, warm-up and draining checks every nfdt.v1 call passes first.
  absl::Status Admit(grpc::CallbackServerContext* context) const;
  // The target named by a oneof (id or inline neutral), registered.
  absl::StatusOr<std::string> ResolveTarget(const std::string* target_id,
                                            int units,
                                            const std::string* neutral_draco);
  void Log(const std::string& line) const {
    if (options_.log) options_.log(line);
  }

  std::unique_ptr<Engine> engine_;
  ServerOptions options_;
  std::unique_ptr<InferenceWorker> worker_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  std::atomic<bool> ready_{false};
  std::atomic<bool> draining_{false};
  std::atomic<bool> stopped_{false};

  std::mutex warm_mu_;
  std::condition_variable warm_cv_;
  bool warm_done_ = false;
  absl::Status warm_status_;
  std::thread warmup_;

  // Live Retarget streams, for the idle monitor and draining.
  std::mutex streams_mu_;
  std::set<RetargetReactor*> streams_;
  // Numbers the Retarget streams in the log, from 1 in arrival order.
  std::atomic<long long> streams_opened_{0};
  std::condition_variable monitor_cv_;
  bool monitor_stop_ = false;
  std::thread monitor_;
};

// Links worker callbacks to a reactor that may already be gone.
struct StreamLink {
  std::mutex mu;
  RetargetReactor* reactor = nullptr;
};

// One Retarget stream. All state is guarded by mu_; gRPC reactions, worker
// results and the idle monitor arrive on different threads.
class RetargetReactor final
    : public grpc::ServerBidiReactor<v1::RetargetRequest,
                                     v1::RetargetResponse> {
 public:
  RetargetReactor(RetargetServer::Impl* impl,
                  grpc::CallbackServerContext* context)
      : impl_(impl),
        context_(context),
        link_(std::make_shared<StreamLink>()),
        cancelled_(std::make_shared<std::atomic<bool>>(false)),
        number_(++impl->streams_opened_),
        started_at_(Clock::now()),
        last_activity_(started_at_) {
    link_->reactor = this;
    std::lock_guard<std::mutex> lock(mu_);
    absl::Status admit = impl_->Admit(context);
    bool registered = false;
    if (admit.ok()) {
      std::lock_guard<std::mutex> streams_lock(impl_->streams_mu_);
      if (static_cast<int>(impl_->streams_.size()) >=
          impl_->options_.max_streams) {
        admit = absl::UnavailableError(absl::StrCat(
            "server at its stream limit (", impl_->options_.max_streams,
            "); retry later or on another server"));
      } else {
        impl_->streams_.insert(this);
        registered = true;
      }
    }
    registered_ = registered;
    if (!admit.ok()) {
      Fail(admit);
      return;
    }
    reading_ = true;
    StartRead(&request_);
  }

  void OnReadDone(bool ok) override {
    std::lock_guard<std::mutex> lock(mu_);
    reading_ = false;
    last_activity_ = Clock::now();
    if (finish_called_ || !error_.ok()) return;
    if (!ok) {  // half-close (or cancel): treat as the end of frames
      reads_done_ = true;
      if (!started_) {
        Fail(absl::FailedPreconditionError(
            "stream closed before its start message"));
        return;
      }
      MaybeFinish();
      return;
    }
    absl::Status s = HandleRequest();
    if (!s.ok()) {
      Fail(s);
      return;
    }
    if (!reads_done_ && !finish_called_ && error_.ok()) {
      if (in_flight_ < impl_->options_.max_in_flight && !draining_) {
        reading_ = true;
        StartRead(&request_);
      } else {
        read_paused_ = true;  // flow control: resumes as results return
      }
    }
    MaybeFinish();
  }

  void OnWriteDone(bool ok) override {
    std::lock_guard<std::mutex> lock(mu_);
    writing_ = false;
    last_activity_ = Clock::now();
    if (!ok) {
      writes_.clear();
      if (error_.ok()) error_ = absl::CancelledError("client went away");
      cancelled_->store(true);
    }
    StartNextWrite();
    MaybeFinish();
  }

  void OnCancel() override {
    std::lock_guard<std::mutex> lock(mu_);
    cancelled_->store(true);  // the worker drops this stream's queued frames
    writes_.clear();
    if (error_.ok()) error_ = absl::CancelledError("cancelled by the client");
    MaybeFinish();
  }

  void OnDone() override {
    {
      std::lock_guard<std::mutex> lock(link_->mu);
      link_->reactor = nullptr;
    }
    cancelled_->store(true);
    if (registered_) {
      std::lock_guard<std::mutex> lock(impl_->streams_mu_);
      impl_->streams_.erase(this);
    }
    const double seconds = Seconds(Clock::now() - started_at_);
    impl_->Log(absl::StrFormat(
        "stream %d ended peer=%s label=\"%s\" target=%s frames=%d "
        "seconds=%.3f fps=%.1f outcome=%s",
        number_, context_->peer(), label_,
        target_id_.empty() ? "-" : target_id_, frames_done_, seconds,
        seconds > 0 ? frames_done_ / seconds : 0.0,
        outcome_.ok() ? std::string("OK")
                      : absl::StrCat(absl::StatusCodeToString(outcome_.code()),
                                     ": ", outcome_.message())));
    delete this;
  }

  // From the worker thread, in submission order.
  void OnResult(int64_t index, absl::StatusOr<Positions> displacements) {
    std::lock_guard<std::mutex> lock(mu_);
    --in_flight_;
    last_activity_ = Clock::now();
    if (finish_called_ || !error_.ok()) return;
    if (!displacements.ok()) {
      Fail(absl::Status(displacements.status().code(),
                        absl::StrCat("frame ", index, ": ",
                                     displacements.status().message())));
      return;
    }
    v1::RetargetResponse response;
    v1::FrameResult* frame = response.mutable_frame();
    frame->set_index(index);
    EncodeDisplacements(*displacements, displacement_encoding_,
                        frame->mutable_displacements());
    ++frames_done_;
    last_answered_ = index;
    Enqueue(std::move(response));
    if (read_paused_ && !reads_done_ && !draining_) {
      read_paused_ = false;
      reading_ = true;
      StartRead(&request_);
    }
    MaybeFinish();
  }

  // From the idle monitor.
  void CheckIdle(Clock::time_point now) {
    std::lock_guard<std::mutex> lock(mu_);
    if (finish_called_ || !error_.ok() || !reading_ || in_flight_ > 0 ||
        writing_) {
      return;
    }
    const double idle = Seconds(now - last_activity_);
    if (idle < impl_->options_.stream_idle_seconds) return;
    cancelled_->store(true);
    if (!started_) {
      Fail(absl::DeadlineExceededError(absl::StrFormat(
          "no start message within the stream idle limit of %gs",
          impl_->options_.stream_idle_seconds)));
    } else {
      Fail(absl::DeadlineExceededError(
          absl::StrFormat("no message for %gs after frame %d (idle limit)",
                          impl_->options_.stream_idle_seconds, last_index_)));
    }
  }

  // From Shutdown: answer what is queued, read nothing more, then end with
  // UNAVAILABLE so the client resumes elsewhere.
  void Drain() {
    std::lock_guard<std::mutex> lock(mu_);
    draining_ = true;
    MaybeFinish();
  }

 private:
  absl::Status HandleRequest() {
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
        return HandleStart(request_.start());
      case v1::RetargetRequest::kFrame:
        return HandleFrame(request_.frame());
      case v1::RetargetRequest::kEnd:
        if (!started_) {
          return absl::FailedPreconditionError(
              "end message before the start message");
        }
        reads_done_ = true;
        return absl::OkStatus();
      default:
        return absl::InvalidArgumentError(
            "RetargetRequest carries neither start, frame nor end");
    }
  }

  absl::Status HandleStart(const v1::StreamStart& start) {
    if (started_) {
      return absl::FailedPreconditionError("a second start message");
    }
    label_ = start.label().substr(0, 200);
    const v1::RetargetOptions& o = start.options();
    if (!v1::DisplacementEncoding_IsValid(o.displacement_encoding()) ||
        !v1::FrameEncoding_IsValid(o.frame_encoding())) {
      return absl::InvalidArgumentError(
          "start message: unknown displacement or frame encoding");
    }
    displacement_encoding_ = o.displacement_encoding();
    frame_encoding_ = o.frame_encoding();
    NFDT_ASSIGN_OR_RETURN(
        target_id_, impl_->ResolveTarget(
                        start.target_case() == v1::StreamStart::kTargetId
                            ? &start.target_id()
                            : nullptr,
                        start.target_units(),
                        start.target_case() == v1::StreamStart::kNeutralDraco
                            ? &start.neutral_draco()
                            : nullptr));
    NFDT_ASSIGN_OR_RETURN(Mesh neutral,
                          impl_->engine_->TargetNeutral(target_id_));
    started_ = true;
    // Logged at the start too, so a server killed mid-stream still shows
    // what it was serving.
    impl_->Log(
        absl::StrFormat("stream %d started peer=%s label=\"%s\" target=%s",
                        number_, context_->peer(), label_, target_id_));
    v1::RetargetResponse response;
    v1::StreamStarted* started = response.mutable_started();
    started->set_target_id(target_id_);
    started->set_target_vertices(neutral.num_vertices());
    started->set_template_vertices(impl_->engine_->info().template_vertices);
    started->set_max_in_flight(impl_->options_.max_in_flight);
    Enqueue(std::move(response));
    return absl::OkStatus();
  }

  absl::Status HandleFrame(const v1::Frame& frame) {
    const int64_t index = frame.index();
    if (!started_) {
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
    if (draining_) {
      return absl::UnavailableError(
          absl::StrCat("server shutting down; resume from frame ", index));
    }
    NFDT_ASSIGN_OR_RETURN(Positions positions,
                          DecodeTemplatePositions(
                              frame.positions_draco(), frame_encoding_,
                              impl_->engine_->template_rig().neutral.positions,
                              absl::StrCat("frame ", index)));
    last_index_ = index;
    ++in_flight_;
    std::shared_ptr<StreamLink> link = link_;
    impl_->worker_->Submit(
        FrameWork{target_id_, std::move(positions), cancelled_,
                  [link, index](absl::StatusOr<Positions> result) {
                    std::lock_guard<std::mutex> lock(link->mu);
                    if (link->reactor != nullptr) {
                      link->reactor->OnResult(index, std::move(result));
                    }
                  }});
    return absl::OkStatus();
  }

  void Enqueue(v1::RetargetResponse response) {
    writes_.push_back(std::move(response));
    StartNextWrite();
  }

  void StartNextWrite() {
    if (writing_ || writes_.empty() || finish_called_) return;
    current_write_ = std::move(writes_.front());
    writes_.pop_front();
    writing_ = true;
    StartWrite(&current_write_);
  }

  void Fail(const absl::Status& status) {
    if (error_.ok()) error_ = status;
    cancelled_->store(true);
    MaybeFinish();
  }

  // Finishes once nothing is left to write: with the first error, or after
  // the summary when every frame has been answered.
  void MaybeFinish() {
    if (finish_called_) return;
    if (error_.ok() && draining_ && in_flight_ == 0) {
      error_ = absl::UnavailableError(
          last_answered_ >= 0
              ? absl::StrCat("server shutting down; resume after frame ",
                             last_answered_)
              : std::string("server shutting down; retry on another server"));
    }
    if (error_.ok() && reads_done_ && in_flight_ == 0 && !summary_queued_) {
      summary_queued_ = true;
      v1::RetargetResponse response;
      response.mutable_end()->set_frames(frames_done_);
      response.mutable_end()->set_seconds(Seconds(Clock::now() - started_at_));
      Enqueue(std::move(response));
    }
    if (writing_ || !writes_.empty()) return;
    if (!error_.ok()) {
      finish_called_ = true;
      outcome_ = error_;
      Finish(ToGrpcStatus(error_));
    } else if (summary_queued_) {
      finish_called_ = true;
      Finish(grpc::Status::OK);
    }
  }

  RetargetServer::Impl* impl_;
  grpc::CallbackServerContext* context_;
  std::shared_ptr<StreamLink> link_;
  std::shared_ptr<std::atomic<bool>> cancelled_;
  const long long number_;
  const Clock::time_point started_at_;

  std::mutex mu_;
  bool registered_ = false;
  v1::RetargetRequest request_;
  v1::RetargetResponse current_write_;
  std::deque<v1::RetargetResponse> writes_;
  bool reading_ = false, writing_ = false, read_paused_ = false;
  bool started_ = false, reads_done_ = false, draining_ = false;
  bool summary_queued_ = false, finish_called_ = false;
  absl::Status error_, outcome_;
  int in_flight_ = 0;
  int64_t last_index_ = -1, last_answered_ = -1;
  long long frames_done_ = 0;
  Clock::time_point last_activity_;
  std::string target_id_, label_;
  v1::DisplacementEncoding displacement_encoding_ =
      v1::DISPLACEMENT_ENCODING_FLOAT32;
  v1::FrameEncoding frame_encoding_ = v1::FRAME_ENCODING_ABSOLUTE;
};

absl::Status RetargetServer::Impl::Admit(
    grpc::CallbackServerContext* context) const {
  if (!options_.token.empty()) {
    const auto& metadata = context->client_metadata();
    auto it = metadata.find("authorization");
    if (it == metadata.end()) {
      return absl::UnauthenticatedError(
          "missing 'authorization: Bearer <token>' metadata");
    }
    const absl::string_view given(it->second.data(), it->second.size());
    if (!ConstantTimeEquals(given, "Bearer " + options_.token)) {
      return absl::UnauthenticatedError("wrong bearer token");
    }
  }
  if (draining_.load()) {
    return absl::UnavailableError("server shutting down");
  }
  if (!ready_.load()) {
    return absl::UnavailableError("server warming up; retry shortly");
  }
  return absl::OkStatus();
}

absl::StatusOr<std::string> RetargetServer::Impl::ResolveTarget(
    const std::string* target_id, int units, const std::string* neutral_draco) {
  if (target_id != nullptr) {
    if (!engine_->HasTarget(*target_id)) {
      return absl::NotFoundError(absl::StrCat(
          "target ", *target_id,
          " is not registered here (unknown or evicted): register it again"));
    }
    return *target_id;
  }
  if (neutral_draco != nullptr) {
    NFDT_ASSIGN_OR_RETURN(
        Mesh neutral,
        DecodeNeutral(*neutral_draco, options_.max_vertices, "neutral_draco"));
    NFDT_ASSIGN_OR_RETURN(TargetOptions target_options,
                          DecodeTargetUnits(units, "target_units"));
    return engine_->RegisterTarget(neutral, target_options);
  }
  return absl::InvalidArgumentError(
      "no target: set target_id or neutral_draco");
}

grpc::ServerUnaryReactor* RetargetServer::Impl::GetInfo(
    grpc::CallbackServerContext* context, const v1::GetInfoRequest* request,
    v1::GetInfoResponse* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  absl::Status s = Admit(context);
  if (s.ok()) {
    FillInfo(engine_->info(), response);
    response->set_server_version(NFDT_BUILD_ID);
    v1::ServerLimits* limits = response->mutable_limits();
    limits->set_max_message_bytes(options_.max_message_bytes);
    limits->set_max_vertices(options_.max_vertices);
    limits->set_max_streams(options_.max_streams);
    limits->set_stream_idle_seconds(options_.stream_idle_seconds);
    limits->set_max_batch(options_.max_batch);
    limits->set_max_batch_wait_ms(options_.max_batch_wait_ms);
    limits->set_max_in_flight(options_.max_in_flight);
    limits->set_target_cache_bytes(options_.target_cache_bytes);
    {
      std::lock_guard<std::mutex> lock(streams_mu_);
      response->set_active_streams(static_cast<int>(streams_.size()));
    }
    if (request->include_template_neutral()) {
      absl::StatusOr<std::string> draco = EncodeMeshDraco(
          engine_->template_rig().neutral, DracoOptions{/*position_bits=*/0});
      if (draco.ok()) {
        response->set_template_neutral_draco(std::move(*draco));
      } else {
        s = draco.status();
      }
    }
  }
  reactor->Finish(ToGrpcStatus(s));
  return reactor;
}

grpc::ServerUnaryReactor* RetargetServer::Impl::RegisterTarget(
    grpc::CallbackServerContext* context,
    const v1::RegisterTargetRequest* request,
    v1::RegisterTargetResponse* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  absl::Status s = Admit(context);
  if (s.ok()) {
    absl::StatusOr<Mesh> neutral = DecodeNeutral(
        request->neutral_draco(), options_.max_vertices, "neutral_draco");
    absl::StatusOr<TargetOptions> target_options =
        DecodeTargetUnits(request->target_units(), "target_units");
    if (!neutral.ok()) {
      s = neutral.status();
    } else if (!target_options.ok()) {
      s = target_options.status();
    } else {
      const std::string expected = Engine::TargetId(*neutral, *target_options);
      const bool had = engine_->HasTarget(expected);
      absl::StatusOr<std::string> id =
          engine_->RegisterTarget(*neutral, *target_options);
      if (!id.ok()) {
        s = id.status();
      } else {
        response->set_target_id(*id);
        response->set_vertices(neutral->num_vertices());
        response->set_already_registered(had && *id == expected);
        absl::StatusOr<std::string> report = engine_->TargetReport(*id);
        if (report.ok()) response->set_registration(*report);
      }
    }
  }
  reactor->Finish(ToGrpcStatus(s));
  return reactor;
}

grpc::ServerBidiReactor<v1::RetargetRequest, v1::RetargetResponse>*
RetargetServer::Impl::Retarget(grpc::CallbackServerContext* context) {
  return new RetargetReactor(this, context);
}

namespace {

// Writes precomputed shapes one by one.
class ShapeWriter final
    : public grpc::ServerWriteReactor<v1::TransferBlendshapesResponse> {
 public:
  ShapeWriter(std::vector<v1::TransferBlendshapesResponse> shapes,
              absl::Status status)
      : shapes_(std::move(shapes)), status_(std::move(status)) {
    Next();
  }
  void OnWriteDone(bool ok) override {
    if (!ok) {
      Finish(grpc::Status(grpc::StatusCode::CANCELLED, "client went away"));
      return;
    }
    Next();
  }
  void OnDone() override { delete this; }

 private:
  void Next() {
    if (!status_.ok() || next_ >= shapes_.size()) {
      Finish(ToGrpcStatus(status_));
      return;
    }
    StartWrite(&shapes_[next_++]);
  }
  std::vector<v1::TransferBlendshapesResponse> shapes_;
  absl::Status status_;
  size_t next_ = 0;
};

}  // namespace

grpc::ServerWriteReactor<v1::TransferBlendshapesResponse>*
RetargetServer::Impl::TransferBlendshapes(
    grpc::CallbackServerContext* context,
    const v1::TransferBlendshapesRequest* request) {
  std::vector<v1::TransferBlendshapesResponse> out;
  absl::Status s = [&]() -> absl::Status {
    NFDT_RETURN_IF_ERROR(Admit(context));
    if (request->ByteSizeLong() >
        static_cast<size_t>(options_.max_message_bytes)) {
      return absl::ResourceExhaustedError(absl::StrCat(
          "request of ", request->ByteSizeLong(), " bytes, over the limit of ",
          options_.max_message_bytes));
    }
    NFDT_ASSIGN_OR_RETURN(
        std::string target,
        ResolveTarget(
            request->target_case() == v1::TransferBlendshapesRequest::kTargetId
                ? &request->target_id()
                : nullptr,
            request->target_units(),
            request->target_case() ==
                    v1::TransferBlendshapesRequest::kNeutralDraco
                ? &request->neutral_draco()
                : nullptr));
    std::vector<std::string> names;
    std::vector<Positions> shapes;
    const Rig& rig = engine_->template_rig();
    if (request->shapes().empty()) {
      for (const Blendshape& shape : rig.shapes) {
        names.push_back(shape.name);
        shapes.push_back(shape.positions);
      }
    } else {
      for (int i = 0; i < request->shapes_size(); ++i) {
        const v1::TemplateShape& shape = request->shapes(i);
        const std::string what =
            absl::StrCat("shapes[", i, "] '", shape.name(), "'");
        if (shape.name().empty()) {
          return absl::InvalidArgumentError(absl::StrCat(what, ": no name"));
        }
        NFDT_ASSIGN_OR_RETURN(
            Positions p, DecodeTemplatePositions(shape.positions_draco(),
                                                 v1::FRAME_ENCODING_ABSOLUTE,
                                                 rig.neutral.positions, what));
        names.push_back(shape.name());
        shapes.push_back(std::move(p));
      }
    }
    NFDT_ASSIGN_OR_RETURN(std::vector<Positions> displacements,
                          engine_->Transfer(target, shapes));
    for (size_t i = 0; i < displacements.size(); ++i) {
      v1::TransferBlendshapesResponse& r = out.emplace_back();
      r.set_name(names[i]);
      r.set_shape_index(static_cast<int>(i));
      r.set_shape_count(static_cast<int>(displacements.size()));
      EncodeDisplacements(displacements[i], request->displacement_encoding(),
                          r.mutable_displacements());
    }
    return absl::OkStatus();
  }();
  return new ShapeWriter(std::move(out), s);
}

absl::Status RetargetServer::Impl::Start() {
  NFDT_RETURN_IF_ERROR(options_.Validate());
  if (options_.max_batch == 0)
    options_.max_batch = engine_->info().device.rfind("cpu", 0) == 0 ? 1 : 8;
  BatcherOptions batcher = BatcherOf(options_);
  batcher.on_release = [this](long long bytes) {
    Log(absl::StrFormat("idle: released %.1f MiB of kept heap",
                        bytes / 1048576.0));
  };
  worker_ = std::make_unique<InferenceWorker>(engine_.get(), batcher);

  std::shared_ptr<grpc::ServerCredentials> credentials;
  if (!options_.tls_cert_pem.empty()) {
    grpc::SslServerCredentialsOptions ssl(
        options_.tls_client_ca_pem.empty()
            ? GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE
            : GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
    ssl.pem_root_certs = options_.tls_client_ca_pem;
    ssl.pem_key_cert_pairs.push_back(
        {options_.tls_key_pem, options_.tls_cert_pem});
    credentials = grpc::SslServerCredentials(ssl);
  } else {
    credentials = grpc::InsecureServerCredentials();
  }

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(options_.listen, credentials, &port_);
  builder.RegisterService(this);
  // gRPC's own hard limit sits above ours so our check can name the frame.
  const int64_t hard_limit =
      std::min<int64_t>(INT_MAX, options_.max_message_bytes * 2 + (1 << 20));
  builder.SetMaxReceiveMessageSize(static_cast<int>(hard_limit));
  server_ = builder.BuildAndStart();
  if (server_ == nullptr || port_ == 0) {
    return absl::UnavailableError(
        absl::StrCat("cannot listen on ", options_.listen));
  }
  server_->GetHealthCheckService()->SetServingStatus(false);

  monitor_ = std::thread([this] {
    std::unique_lock<std::mutex> lock(streams_mu_);
    while (!monitor_stop_) {
      monitor_cv_.wait_for(lock, std::chrono::milliseconds(100));
      const Clock::time_point now = Clock::now();
      for (RetargetReactor* r : streams_) r->CheckIdle(now);
    }
  });

  // Warm-up: register the template as a target and run one frame, so the
  // first client does not pay for lazy initialisation.
  warmup_ = std::thread([this] {
    absl::Status s = [&]() -> absl::Status {
      NFDT_ASSIGN_OR_RETURN(
          std::string id,
          engine_->RegisterTarget(engine_->template_rig().neutral));
      NFDT_ASSIGN_OR_RETURN(
          auto d,
          engine_->Transfer(id, {engine_->template_rig().neutral.positions}));
      (void)d;
      return absl::OkStatus();
    }();
    if (s.ok() && !draining_.load()) {
      ready_.store(true);
      server_->GetHealthCheckService()->SetServingStatus(true);
      Log(absl::StrCat("serving on port ", port_, " (model ",
                       engine_->info().model_id, ", ", engine_->info().device,
                       ")"));
    } else if (!s.ok()) {
      Log(absl::StrCat("warm-up failed: ", s.ToString()));
    }
    std::lock_guard<std::mutex> lock(warm_mu_);
    warm_done_ = true;
    warm_status_ = s;
    warm_cv_.notify_all();
  });
  return absl::OkStatus();
}

void RetargetServer::Impl::Stop(double deadline_seconds) {
  if (stopped_.exchange(true)) return;
  draining_.store(true);
  if (warmup_.joinable()) warmup_.join();
  if (server_ != nullptr) {
    server_->GetHealthCheckService()->SetServingStatus(false);
    {
      std::lock_guard<std::mutex> lock(streams_mu_);
      Log(absl::StrCat("draining ", streams_.size(), " streams"));
      for (RetargetReactor* r : streams_) r->Drain();
    }
    server_->Shutdown(
        std::chrono::system_clock::now() +
        std::chrono::duration_cast<std::chrono::system_clock::duration>(
            std::chrono::duration<double>(std::max(0.0, deadline_seconds))));
  }
  {
    std::lock_guard<std::mutex> lock(streams_mu_);
    monitor_stop_ = true;
  }
  monitor_cv_.notify_all();
  if (monitor_.joinable()) monitor_.join();
  if (server_ != nullptr) server_->Wait();
  worker_.reset();
  if (server_ != nullptr) Log("stopped");
}

RetargetServer::RetargetServer(std::unique_ptr<Impl> impl)
    : impl_(std::move(impl)) {}
RetargetServer::~RetargetServer() = default;

absl::StatusOr<std::unique_ptr<RetargetServer>> RetargetServer::Start(
    std::unique_ptr<Engine> engine, ServerOptions options) {
  if (engine == nullptr) return absl::InvalidArgumentError("no engine");
  auto impl = std::make_unique<Impl>(std::move(engine), std::move(options));
  NFDT_RETURN_IF_ERROR(impl->Start());
  return std::unique_ptr<RetargetServer>(new RetargetServer(std::move(impl)));
}

int RetargetServer::port() const { return impl_->port_; }
bool RetargetServer::serving() const { return impl_->ready_.load(); }

absl::Status RetargetServer::WaitUntilServing() {
  std::unique_lock<std::mutex> lock(impl_->warm_mu_);
  impl_->warm_cv_.wait(lock, [&] { return impl_->warm_done_; });
  return impl_->warm_status_;
}

void RetargetServer::Shutdown(double deadline_seconds) {
  impl_->Stop(deadline_seconds);
}

}  // namespace nfdt::service
