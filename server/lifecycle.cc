// Start (bind, executors, idle monitor, warm-up) and Stop (drain, deadline,
// cancel, join).
#include <algorithm>
#include <climits>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/status_macros.h"
#include "grpcpp/ext/proto_server_reflection_plugin.h"
#include "grpcpp/health_check_service_interface.h"
#include "server/server_impl.h"
#include "server/stream_reactor.h"

namespace nfdt::service {
namespace {

// The batcher's part of the server options.
BatcherOptions BatcherOf(const ServerOptions& o) {
  BatcherOptions b;
  b.max_batch = std::max(1, o.max_batch);
  b.max_wait_ms = o.max_batch_wait_ms;
  b.idle_release_s = o.release_memory_idle_seconds;
  return b;
}

std::shared_ptr<grpc::ServerCredentials> Credentials(const ServerOptions& o) {
  if (o.tls_cert_pem.empty()) return grpc::InsecureServerCredentials();
  grpc::SslServerCredentialsOptions ssl(
      o.tls_client_ca_pem.empty()
          ? GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE
          : GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
  ssl.pem_root_certs = o.tls_client_ca_pem;
  ssl.pem_key_cert_pairs.push_back({o.tls_key_pem, o.tls_cert_pem});
  return grpc::SslServerCredentials(ssl);
}

std::chrono::system_clock::time_point SystemIn(double seconds) {
  return std::chrono::system_clock::now() +
         std::chrono::duration_cast<std::chrono::system_clock::duration>(
             std::chrono::duration<double>(std::max(0.0, seconds)));
}

// Calls still running this long after the drain deadline are cancelled.
constexpr double kCancelGraceSeconds = 1.0;

}  // namespace

absl::Status RetargetServer::Impl::Start() {
  NFDT_RETURN_IF_ERROR(options_.Validate());
  if (options_.max_batch == 0)
    options_.max_batch = engine_->info().device.rfind("cpu", 0) == 0 ? 1 : 8;
  const std::string warning = SecurityWarning(options_);
  if (!warning.empty()) Log(warning);

  BatcherOptions batcher = BatcherOf(options_);
  batcher.on_release = [this](long long bytes) {
    Log(absl::StrFormat("idle: released %.1f MiB of kept heap",
                        bytes / 1048576.0));
  };
  batcher.on_batch = [this](int frames, int targets) {
    metrics_.ObserveBatch(frames, targets);
  };
  worker_ = std::make_unique<InferenceWorker>(engine_.get(), batcher);
  heavy_ = std::make_unique<BoundedExecutor>("registration",
                                             options_.registration_threads,
                                             options_.registration_queue);
  decode_ = std::make_unique<BoundedExecutor>("decode", options_.decode_threads,
                                              options_.decode_queue);

  if (!options_.metrics_listen.empty()) {
    NFDT_ASSIGN_OR_RETURN(
        metrics_endpoint_,
        MetricsEndpoint::Start(options_.metrics_listen,
                               [this] { return RenderMetrics(); }));
  }

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(options_.listen, Credentials(options_), &port_);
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

  // The monitor takes a snapshot of the streams and visits each without
  // holding streams_mu_, so a stream's lock is never taken under it.
  monitor_ = std::thread([this] {
    while (true) {
      std::vector<std::shared_ptr<StreamLink>> links;
      {
        std::unique_lock<std::mutex> lock(streams_mu_);
        monitor_cv_.wait_for(lock, std::chrono::milliseconds(100));
        if (monitor_stop_) return;
        links.assign(streams_.begin(), streams_.end());
      }
      const Clock::time_point now = Clock::now();
      for (const std::shared_ptr<StreamLink>& link : links) {
        std::lock_guard<std::mutex> lock(link->mu);
        if (link->reactor == nullptr) continue;
        absl::Status s = Guarded("idle monitor", [&] {
          link->reactor->CheckIdle(now);
          return absl::OkStatus();
        });
        if (!s.ok()) Log(s.ToString());
      }
    }
  });

  // Warm-up: register the template as a target and run one frame, so the
  // first client does not pay for lazy initialisation.
  warmup_ = std::thread([this] {
    absl::Status s = Guarded("warm-up", [&]() -> absl::Status {
      NFDT_ASSIGN_OR_RETURN(
          Registered id,
          Register(engine_->template_rig().neutral, TargetOptions()));
      NFDT_ASSIGN_OR_RETURN(
          auto d, engine_->Transfer(
                      id.id, {engine_->template_rig().neutral.positions}));
      (void)d;
      return absl::OkStatus();
    });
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
  draining_.store(true);  // Admit refuses new calls from here on
  const Clock::time_point deadline =
      Clock::now() +
      std::chrono::duration_cast<Clock::duration>(
          std::chrono::duration<double>(std::max(0.0, deadline_seconds)));
  if (server_ != nullptr) {
    server_->GetHealthCheckService()->SetServingStatus(false);
    // Open streams go on until they end or the deadline passes.
    std::vector<std::shared_ptr<StreamLink>> links;
    {
      std::unique_lock<std::mutex> lock(streams_mu_);
      Log(absl::StrCat("draining ", active_streams_, " streams for up to ",
                       deadline_seconds, "s"));
      streams_cv_.wait_until(lock, deadline,
                             [&] { return active_streams_ == 0; });
      if (active_streams_ > 0) {
        Log(absl::StrCat("drain deadline: ending ", active_streams_,
                         " streams with UNAVAILABLE"));
      }
      links.assign(streams_.begin(), streams_.end());
    }
    for (const std::shared_ptr<StreamLink>& link : links) {
      std::lock_guard<std::mutex> lock(link->mu);
      if (link->reactor != nullptr) link->reactor->EndForDrain();
    }
    // Unary calls get what is left of the deadline; then gRPC cancels.
    server_->Shutdown(SystemIn(std::max(0.0, Seconds(deadline - Clock::now())) +
                               kCancelGraceSeconds));
  }
  {
    std::lock_guard<std::mutex> lock(streams_mu_);
    monitor_stop_ = true;
  }
  monitor_cv_.notify_all();
  if (monitor_.joinable()) monitor_.join();
  if (server_ != nullptr) server_->Wait();
  metrics_endpoint_.reset();  // it reads the executors
  heavy_.reset();  // runs what is queued: cancelled calls end at once
  decode_.reset();
  worker_.reset();  // after the decoders, which submit to it
  if (warmup_.joinable()) warmup_.join();
  if (server_ != nullptr) Log("stopped");
}

std::string RetargetServer::Impl::RenderMetrics() {
  std::vector<Gauge> gauges;
  {
    std::lock_guard<std::mutex> lock(streams_mu_);
    gauges.push_back({"nfdt_streams_open",
                      "Retarget streams not yet finished.",
                      {{"", double(active_streams_)}}});
  }
  gauges.push_back({"nfdt_registered_targets",
                    "Resident targets this server registered.",
                    {{"", double(RegisteredTargets())}}});
  Gauge queued{
      "nfdt_executor_queued", "Tasks waiting for an executor thread.", {}};
  Gauge running{"nfdt_executor_running", "Tasks running on an executor.", {}};
  Gauge refused{"nfdt_executor_refused",
                "Calls refused since start because the queue was full.",
                {}};
  for (const BoundedExecutor* e : {heavy_.get(), decode_.get()}) {
    if (e == nullptr) continue;
    const std::string label = absl::StrCat("executor=\"", e->name(), "\"");
    queued.values.push_back({label, double(e->queued())});
    running.values.push_back({label, double(e->running())});
    refused.values.push_back({label, double(e->refused())});
  }
  gauges.push_back(std::move(queued));
  gauges.push_back(std::move(running));
  gauges.push_back(std::move(refused));
  gauges.push_back({"nfdt_serving",
                    "1 once warmed up, 0 while draining.",
                    {{"", ready_.load() && !draining_.load() ? 1.0 : 0.0}}});
  gauges.push_back({"process_resident_memory_bytes",
                    "Resident memory of the server process.",
                    {{"", ResidentMemoryBytes()}}});
  return metrics_.Render(gauges);
}

}  // namespace nfdt::service
