#include "client/client.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <random>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "client/wire.h"
#include "core/base/status_macros.h"
#include "core/io/draco_codec.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "nfdt/v1/nfdt.grpc.pb.h"

namespace nfdt::client {

using Clock = std::chrono::steady_clock;

absl::Status ClientOptions::Validate() const {
  if (servers.empty()) return absl::InvalidArgumentError("no --server given");
  for (const std::string& s : servers) {
    if (s.empty()) return absl::InvalidArgumentError("an empty --server");
  }
  if (tls_client_cert_pem.empty() != tls_client_key_pem.empty()) {
    return absl::InvalidArgumentError(
        "mTLS needs both a client certificate and its key");
  }
  if (!(call_timeout_s > 0) || !(frame_timeout_s > 0)) {
    return absl::InvalidArgumentError("timeouts must be > 0 seconds");
  }
  if (max_attempts < 1) {
    return absl::InvalidArgumentError("max_attempts must be >= 1");
  }
  if (!(initial_backoff_s >= 0) || !(max_backoff_s >= initial_backoff_s)) {
    return absl::InvalidArgumentError(
        "backoff: need 0 <= initial_backoff_s <= max_backoff_s");
  }
  if (frame_position_bits < 0 || frame_position_bits > 30) {
    return absl::InvalidArgumentError(absl::StrCat(
        "frame_position_bits is ", frame_position_bits, ", expected 0..30"));
  }
  if (window < 0) return absl::InvalidArgumentError("window must be >= 0");
  return absl::OkStatus();
}

bool IsRetryable(const absl::Status& status) {
  switch (status.code()) {
    case absl::StatusCode::kUnavailable:
    case absl::StatusCode::kDeadlineExceeded:
    case absl::StatusCode::kAborted:
    case absl::StatusCode::kCancelled:  // e.g. a server past its drain deadline
      return true;
    default:
      return false;
  }
}

namespace {

std::chrono::system_clock::time_point After(double seconds) {
  return std::chrono::system_clock::now() +
         std::chrono::duration_cast<std::chrono::system_clock::duration>(
             std::chrono::duration<double>(seconds));
}

struct Server {
  std::string target;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::Retargeting::Stub> stub;
  std::unique_ptr<grpc::health::v1::Health::Stub> health;
};

}  // namespace

class Client::Impl {
 public:
  explicit Impl(ClientOptions options) : options_(std::move(options)) {
    std::shared_ptr<grpc::ChannelCredentials> credentials;
    if (options_.tls) {
      grpc::SslCredentialsOptions ssl;
      ssl.pem_root_certs = options_.tls_root_ca_pem;
      ssl.pem_cert_chain = options_.tls_client_cert_pem;
      ssl.pem_private_key = options_.tls_client_key_pem;
      credentials = grpc::SslCredentials(ssl);
    } else {
      credentials = grpc::InsecureChannelCredentials();
    }
    for (const std::string& target : options_.servers) {
      grpc::ChannelArguments args;
      args.SetLoadBalancingPolicyName("round_robin");
      args.SetMaxReceiveMessageSize(-1);
      args.SetMaxSendMessageSize(-1);
      // Notice a dead server quickly and reconnect soon after it returns.
      args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, 10000);
      args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 5000);
      args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 200);
      args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, 200);
      args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 2000);
      if (!options_.tls_server_name.empty()) {
        args.SetSslTargetNameOverride(options_.tls_server_name);
      }
      Server s;
      s.target = target;
      s.channel = grpc::CreateCustomChannel(target, credentials, args);
      s.stub = v1::Retargeting::NewStub(s.channel);
      s.health = grpc::health::v1::Health::NewStub(s.channel);
      servers_.push_back(std::move(s));
    }
    std::random_device rd;
    next_server_ = rd() % servers_.size();
  }

  void Prepare(grpc::ClientContext* context, bool with_deadline) const {
    if (!options_.token.empty()) {
      context->AddMetadata("authorization", "Bearer " + options_.token);
    }
    if (with_deadline) context->set_deadline(After(options_.call_timeout_s));
  }

  // Runs `call(server)` on servers in turn until it succeeds or fails with a
  // status that is not retryable, with exponential backoff between rounds.
  template <typename Fn>
  absl::Status WithRetries(Fn call) {
    double backoff = options_.initial_backoff_s;
    absl::Status last;
    for (int attempt = 0; attempt < options_.max_attempts; ++attempt) {
      const size_t i = next_server_.fetch_add(1) % servers_.size();
      last = call(servers_[i]);
      if (last.ok() || !IsRetryable(last)) return last;
      if (attempt + 1 < options_.max_attempts) Sleep(backoff);
      backoff = std::min(options_.max_backoff_s, backoff * 2);
    }
    return last;
  }

  void Sleep(double seconds) {
    std::uniform_real_distribution<double> jitter(0.8, 1.2);
    double s;
    {
      std::lock_guard<std::mutex> lock(rng_mu_);
      s = seconds * jitter(rng_);
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(s));
  }

  absl::StatusOr<ServerInfo> GetInfo(bool include_template) {
    ServerInfo info;
    absl::Status s = WithRetries([&](Server& server) -> absl::Status {
      grpc::ClientContext context;
      Prepare(&context, true);
      v1::GetInfoRequest request;
      request.set_include_template_neutral(include_template);
      v1::GetInfoResponse response;
      NFDT_RETURN_IF_ERROR(
          FromGrpcStatus(server.stub->GetInfo(&context, request, &response)));
      info = ServerInfo{};
      info.address = server.target;
      return FillServerInfo(response, &info);
    });
    if (!s.ok()) return s;
    return info;
  }

  absl::StatusOr<Health> CheckHealth() {
    Health result = Health::kServing;
    for (Server& server : servers_) {
      grpc::ClientContext context;
      context.set_deadline(After(options_.call_timeout_s));
      grpc::health::v1::HealthCheckRequest request;
      grpc::health::v1::HealthCheckResponse response;
      absl::Status s =
          FromGrpcStatus(server.health->Check(&context, request, &response));
      if (!s.ok()) {
        return absl::Status(s.code(),
                            absl::StrCat(server.target, ": ", s.message()));
      }
      if (response.status() != grpc::health::v1::HealthCheckResponse::SERVING) {
        result = Health::kNotServing;
      }
    }
    return result;
  }

  absl::StatusOr<std::string> RegisterTarget(const Mesh& neutral,
                                             const TargetReading& reading,
                                             std::string* registration) {
    NFDT_ASSIGN_OR_RETURN(const EncodedReading encoded,
                          EncodeTargetReading(reading));
    NFDT_ASSIGN_OR_RETURN(const EncodedNeutral encoded_neutral,
                          EncodeNeutral(neutral));
    std::string id;
    NFDT_RETURN_IF_ERROR(WithRetries([&](Server& server) -> absl::Status {
      grpc::ClientContext context;
      Prepare(&context, true);
      v1::RegisterTargetRequest request;
      SetNeutral(encoded_neutral, &request);
      SetReading(encoded, &request);
      v1::RegisterTargetResponse response;
      NFDT_RETURN_IF_ERROR(FromGrpcStatus(
          server.stub->RegisterTarget(&context, request, &response)));
      id = response.target_id();
      if (registration != nullptr) *registration = response.registration();
      return absl::OkStatus();
    }));
    return id;
  }

  absl::StatusOr<Rig> TransferRig(const Mesh& target_neutral,
                                  const TargetReading& reading) {
    NFDT_ASSIGN_OR_RETURN(const EncodedReading encoded,
                          EncodeTargetReading(reading));
    NFDT_ASSIGN_OR_RETURN(const EncodedNeutral encoded_neutral,
                          EncodeNeutral(target_neutral));
    Rig rig;
    NFDT_RETURN_IF_ERROR(WithRetries([&](Server& server) -> absl::Status {
      rig = Rig{};
      rig.neutral = target_neutral;
      grpc::ClientContext context;
      Prepare(&context, true);
      v1::TransferBlendshapesRequest request;
      SetNeutral(encoded_neutral, &request);
      SetReading(encoded, &request);
      request.set_displacement_encoding(
          options_.int16_displacements ? v1::DISPLACEMENT_ENCODING_INT16
                                       : v1::DISPLACEMENT_ENCODING_FLOAT32);
      auto reader = server.stub->TransferBlendshapes(&context, request);
      v1::TransferBlendshapesResponse response;
      absl::Status decode_error;
      while (reader->Read(&response)) {
        absl::StatusOr<Positions> d = DecodeDisplacements(
            response.displacements(), target_neutral.num_vertices());
        if (!d.ok()) {
          decode_error = absl::Status(
              d.status().code(), absl::StrCat("shape '", response.name(),
                                              "': ", d.status().message()));
          context.TryCancel();
          break;
        }
        rig.shapes.push_back(
            Blendshape{response.name(), target_neutral.positions + *d});
      }
      absl::Status s = FromGrpcStatus(reader->Finish());
      if (!decode_error.ok()) return decode_error;
      return s;
    }));
    return rig;
  }

  absl::StatusOr<RetargetSummary> Retarget(const RetargetJob& job);

 private:
  struct Chunk {
    std::vector<int64_t> indices;
    size_t done = 0;             // frames answered (and sunk)
    bool local_failure = false;  // the frame source or sink failed: no retry
    int retries = 0;
    int64_t bytes_sent = 0, bytes_received = 0;
  };
  struct Shared {
    const RetargetJob* job;
    EncodedNeutral neutral;
    EncodedReading reading;
    std::optional<DracoFrameCodec> codec;
    std::atomic<int64_t> frames_done{0};
    int64_t total = 0;
    ProgressClock clock;
    std::mutex mu;  // progress calls and streams_per_server
    std::map<std::string, int> streams_per_server;
  };

  absl::Status RunChunk(Shared& shared, Chunk& chunk, size_t first_server);
  absl::Status RunStream(Shared& shared, Chunk& chunk, Server& server);

  ClientOptions options_;
  std::vector<Server> servers_;
  std::atomic<size_t> next_server_{0};
  std::mutex rng_mu_;
  std::mt19937 rng_{std::random_device{}()};
};

absl::StatusOr<RetargetSummary> Client::Impl::Retarget(const RetargetJob& job) {
  if (!job.frame || !job.sink) {
    return absl::InvalidArgumentError("RetargetJob needs frame and sink");
  }
  if (job.target_neutral.num_vertices() == 0) {
    return absl::InvalidArgumentError("RetargetJob: empty target neutral");
  }
  for (size_t i = 1; i < job.indices.size(); ++i) {
    if (job.indices[i] <= job.indices[i - 1]) {
      return absl::InvalidArgumentError(
          absl::StrCat("RetargetJob: frame indices must increase (",
                       job.indices[i - 1], " then ", job.indices[i], ")"));
    }
  }
  Shared shared;
  shared.job = &job;
  shared.total = static_cast<int64_t>(job.indices.size());
  NFDT_ASSIGN_OR_RETURN(shared.reading,
                        EncodeTargetReading(job.target_reading));
  NFDT_ASSIGN_OR_RETURN(shared.neutral, EncodeNeutral(job.target_neutral));
  // Frames travel relative to the template neutral: far finer quantisation
  // at the same bits.
  NFDT_ASSIGN_OR_RETURN(ServerInfo info, GetInfo(/*include_template=*/true));
  if (info.template_neutral.num_vertices() != info.template_vertices) {
    return absl::InternalError("server sent no template neutral");
  }
  shared.codec.emplace(info.template_neutral.positions,
                       DracoOptions{options_.frame_position_bits, 5});

  const int streams = std::max<int>(
      1, std::min<int64_t>(job.streams, std::max<int64_t>(1, shared.total)));
  std::vector<Chunk> chunks(streams);
  for (int c = 0; c < streams; ++c) {
    const size_t begin = job.indices.size() * c / streams;
    const size_t end = job.indices.size() * (c + 1) / streams;
    chunks[c].indices.assign(job.indices.begin() + begin,
                             job.indices.begin() + end);
  }
  const Clock::time_point start = Clock::now();
  const size_t first = next_server_.fetch_add(streams);
  std::vector<absl::Status> results(streams);
  std::vector<std::thread> threads;
  for (int c = 1; c < streams; ++c) {
    threads.emplace_back(
        [&, c] { results[c] = RunChunk(shared, chunks[c], first + c); });
  }
  results[0] = RunChunk(shared, chunks[0], first);
  for (std::thread& t : threads) t.join();

  RetargetSummary summary;
  summary.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  for (const Chunk& chunk : chunks) {
    summary.frames += static_cast<int64_t>(chunk.done);
    summary.retries += chunk.retries;
    summary.bytes_sent += chunk.bytes_sent;
    summary.bytes_received += chunk.bytes_received;
  }
  summary.fps = summary.seconds > 0 ? summary.frames / summary.seconds : 0;
  summary.streams_per_server = shared.streams_per_server;
  for (const absl::Status& s : results) {
    if (!s.ok()) return s;
  }
  return summary;
}

absl::Status Client::Impl::RunChunk(Shared& shared, Chunk& chunk,
                                    size_t first_server) {
  double backoff = options_.initial_backoff_s;
  int attempts_without_progress = 0;
  size_t server = first_server;
  while (chunk.done < chunk.indices.size()) {
    const size_t done_before = chunk.done;
    absl::Status s =
        RunStream(shared, chunk, servers_[server % servers_.size()]);
    if (s.ok() && chunk.done == chunk.indices.size()) return s;
    if (s.ok()) {
      s = absl::UnavailableError(
          "stream ended before every frame was answered");
    }
    if (chunk.local_failure || !IsRetryable(s)) return s;
    if (chunk.done > done_before) {
      attempts_without_progress = 0;
      backoff = options_.initial_backoff_s;
    }
    if (++attempts_without_progress >= options_.max_attempts) {
      return absl::Status(
          s.code(), absl::StrCat("giving up after ", attempts_without_progress,
                                 " attempts without progress: ", s.message()));
    }
    ++chunk.retries;
    ++server;  // fail over to the next server
    Sleep(backoff);
    backoff = std::min(options_.max_backoff_s, backoff * 2);
  }
  return absl::OkStatus();
}

absl::Status Client::Impl::RunStream(Shared& shared, Chunk& chunk,
                                     Server& server) {
  const RetargetJob& job = *shared.job;
  grpc::ClientContext context;
  Prepare(&context, /*with_deadline=*/false);
  {
    std::lock_guard<std::mutex> lock(shared.mu);
    ++shared.streams_per_server[server.target];
  }
  auto stream = server.stub->Retarget(&context);

  // The writer runs ahead of the answers by at most `window` frames.
  std::mutex mu;
  std::condition_variable cv;
  size_t answered = chunk.done;  // next frame position to be answered
  size_t window = options_.window > 0 ? options_.window : 4;
  bool stop = false;
  absl::Status local_error;  // a client-side failure (frame source, sink)
  Clock::time_point last_progress = Clock::now();
  bool timed_out = false;

  v1::RetargetRequest start_request;
  v1::StreamStart* start = start_request.mutable_start();
  SetNeutral(shared.neutral, start);
  SetReading(shared.reading, start);
  start->mutable_options()->set_frame_encoding(
      v1::FRAME_ENCODING_RELATIVE_TO_TEMPLATE);
  start->mutable_options()->set_displacement_encoding(
      options_.int16_displacements ? v1::DISPLACEMENT_ENCODING_INT16
                                   : v1::DISPLACEMENT_ENCODING_FLOAT32);
  start->set_label(job.label);
  const size_t first = chunk.done;

  std::thread writer([&] {
    if (!stream->Write(start_request)) return;
    for (size_t i = first; i < chunk.indices.size(); ++i) {
      {
        std::unique_lock<std::mutex> lock(mu);
        cv.wait(lock, [&] { return stop || i < answered + window; });
        if (stop) return;
      }
      const int64_t index = chunk.indices[i];
      absl::StatusOr<Positions> frame = job.frame(index);
      absl::StatusOr<std::string> bytes =
          frame.ok() ? shared.codec->Encode(*frame)
                     : absl::StatusOr<std::string>(frame.status());
      if (!bytes.ok()) {
        std::lock_guard<std::mutex> lock(mu);
        local_error = absl::Status(
            bytes.status().code(),
            absl::StrCat("frame ", index, ": ", bytes.status().message()));
        stop = true;
        context.TryCancel();
        return;
      }
      v1::RetargetRequest request;
      request.mutable_frame()->set_index(index);
      chunk.bytes_sent += static_cast<int64_t>(bytes->size());
      request.mutable_frame()->set_positions_draco(std::move(*bytes));
      if (!stream->Write(request)) return;
    }
    v1::RetargetRequest end;
    end.mutable_end();
    if (stream->Write(end)) stream->WritesDone();
  });

  // A stalled server (no answer in frame_timeout_s) is treated as gone.
  std::thread watchdog([&] {
    std::unique_lock<std::mutex> lock(mu);
    while (!stop) {
      cv.wait_for(lock, std::chrono::milliseconds(100));
      if (stop) break;
      if (std::chrono::duration<double>(Clock::now() - last_progress).count() >
          options_.frame_timeout_s) {
        timed_out = true;
        context.TryCancel();
        break;
      }
    }
  });

  v1::RetargetResponse response;
  const int target_vertices = job.target_neutral.num_vertices();
  while (stream->Read(&response)) {
    if (response.has_started()) {
      if (response.started().target_vertices() != target_vertices) {
        std::lock_guard<std::mutex> lock(mu);
        local_error = absl::InternalError(
            absl::StrCat("server registered the target with ",
                         response.started().target_vertices(),
                         " vertices, not ", target_vertices));
        context.TryCancel();
        break;
      }
      std::lock_guard<std::mutex> lock(mu);
      if (options_.window == 0 && response.started().max_in_flight() > 0) {
        window = response.started().max_in_flight();
      }
      last_progress = Clock::now();
      cv.notify_all();
      continue;
    }
    if (response.has_end()) continue;
    if (!response.has_frame()) continue;
    const v1::FrameResult& result = response.frame();
    absl::Status s;
    if (chunk.done >= chunk.indices.size() ||
        result.index() != chunk.indices[chunk.done]) {
      s = absl::InternalError(absl::StrCat(
          "server answered frame ", result.index(), ", expected frame ",
          chunk.done < chunk.indices.size() ? chunk.indices[chunk.done] : -1));
    } else {
      chunk.bytes_received +=
          static_cast<int64_t>(result.displacements().data().size());
      absl::StatusOr<Positions> d =
          DecodeDisplacements(result.displacements(), target_vertices);
      s = d.ok() ? job.sink(result.index(), *d) : d.status();
      if (!s.ok()) {
        s = absl::Status(s.code(), absl::StrCat("frame ", result.index(), ": ",
                                                s.message()));
      }
    }
    if (!s.ok()) {
      std::lock_guard<std::mutex> lock(mu);
      local_error = s;
      context.TryCancel();
      break;
    }
    ++chunk.done;
    const int64_t total_done = ++shared.frames_done;
    {
      std::lock_guard<std::mutex> lock(mu);
      answered = chunk.done;
      last_progress = Clock::now();
    }
    cv.notify_all();
    if (job.progress) {
      std::lock_guard<std::mutex> lock(shared.mu);
      job.progress(shared.clock.Make("retarget", total_done, shared.total));
    }
  }
  {
    std::lock_guard<std::mutex> lock(mu);
    stop = true;
  }
  cv.notify_all();
  // The writer ends by itself: Write fails once the call is over. (Cancelling
  // here would mask the server's status, e.g. UNAVAILABLE, with CANCELLED.)
  writer.join();
  watchdog.join();
  absl::Status status = FromGrpcStatus(stream->Finish());
  if (!local_error.ok()) {
    chunk.local_failure = true;
    return local_error;
  }
  if (timed_out) {
    return absl::DeadlineExceededError(absl::StrCat(
        server.target, ": no answer for ", options_.frame_timeout_s, "s"));
  }
  if (status.ok() || chunk.done == chunk.indices.size()) {
    return chunk.done == chunk.indices.size()
               ? absl::OkStatus()
               : absl::UnavailableError("stream ended early");
  }
  return absl::Status(status.code(),
                      absl::StrCat(server.target, ": ", status.message()));
}

Client::Client(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Client::~Client() = default;

absl::StatusOr<std::unique_ptr<Client>> Client::Create(ClientOptions options) {
  NFDT_RETURN_IF_ERROR(options.Validate());
  return std::unique_ptr<Client>(
      new Client(std::make_unique<Impl>(std::move(options))));
}

absl::StatusOr<ServerInfo> Client::GetInfo(bool include_template_neutral) {
  return impl_->GetInfo(include_template_neutral);
}
absl::StatusOr<Health> Client::CheckHealth() { return impl_->CheckHealth(); }
absl::StatusOr<std::string> Client::RegisterTarget(const Mesh& neutral,
                                                   const TargetReading& reading,
                                                   std::string* registration) {
  return impl_->RegisterTarget(neutral, reading, registration);
}
absl::StatusOr<RetargetSummary> Client::Retarget(const RetargetJob& job) {
  return impl_->Retarget(job);
}
absl::StatusOr<Rig> Client::TransferRig(const Mesh& target_neutral,
                                        const TargetReading& reading) {
  return impl_->TransferRig(target_neutral, reading);
}

}  // namespace nfdt::client
