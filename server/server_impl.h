// Internal to nfdt_service: the server object every part of the service
// shares (unary handlers, the Retarget reactor, auth, lifecycle). Not
// installed; service.h is the public face.
#ifndef NFDT_SERVER_SERVER_IMPL_H_
#define NFDT_SERVER_SERVER_IMPL_H_

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/nn/engine.h"
#include "grpcpp/grpcpp.h"
#include "nfdt/v1/nfdt.grpc.pb.h"
#include "server/executor.h"
#include "server/inference_worker.h"
#include "server/metrics.h"
#include "server/service.h"
#include "server/wire.h"

namespace nfdt::service {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::duration d);

// Runs `body`; an exception it throws becomes a status (std::bad_alloc:
// RESOURCE_EXHAUSTED, anything else: INTERNAL), naming `what`. Every gRPC
// reaction, handler and server thread runs its work through this, so no
// exception reaches gRPC (which would leave the call unfinished).
absl::Status Guarded(absl::string_view what,
                     const std::function<absl::Status()>& body);

// `text` as it may appear inside an error message: at most 64 characters,
// non-printable bytes escaped, and its length when it was cut.
std::string Echo(absl::string_view text);

// UNAVAILABLE for a call arriving at a full executor queue.
absl::Status ExecutorFull(const BoundedExecutor& executor);

class RetargetReactor;
struct StreamLink;

class RetargetServer::Impl final : public v1::Retargeting::CallbackService {
 public:
  Impl(std::unique_ptr<Engine> engine, ServerOptions options)
      : engine_(std::move(engine)), options_(std::move(options)) {}
  ~Impl() override { Stop(0); }

  // lifecycle.cc
  absl::Status Start();
  void Stop(double deadline_seconds);

  // unary_handlers.cc
  grpc::ServerUnaryReactor* GetInfo(grpc::CallbackServerContext* context,
                                    const v1::GetInfoRequest* request,
                                    v1::GetInfoResponse* response) override;
  grpc::ServerUnaryReactor* RegisterTarget(
      grpc::CallbackServerContext* context,
      const v1::RegisterTargetRequest* request,
      v1::RegisterTargetResponse* response) override;
  grpc::ServerWriteReactor<v1::TransferBlendshapesResponse>*
  TransferBlendshapes(grpc::CallbackServerContext* context,
                      const v1::TransferBlendshapesRequest* request) override;

  // stream_reactor.cc
  grpc::ServerBidiReactor<v1::RetargetRequest, v1::RetargetResponse>* Retarget(
      grpc::CallbackServerContext* context) override;

  // auth.cc: token, warm-up and draining checks every nfdt.v1 call passes
  // first (UNAUTHENTICATED, UNAVAILABLE).
  absl::Status Admit(grpc::CallbackServerContext* context) const;

  // targets.cc
  // The target named by a oneof (id or inline neutral with its
  // neutral_face_sizes), registered; the registration runs on the calling
  // thread (callers run it on an executor). Errors: NOT_FOUND,
  // INVALID_ARGUMENT (also face sizes given with an id), RESOURCE_EXHAUSTED.
  absl::StatusOr<std::string> ResolveTarget(
      const std::string* target_id, const TargetReadingFields& reading,
      const std::string* neutral_draco,
      const std::vector<uint32_t>& face_sizes);
  struct Registered {
    std::string id;
    bool already_registered = false;
  };
  // Registers a decoded neutral; a resident id whose stored neutral differs
  // (a hash collision) is INTERNAL, never the other mesh's answers.
  absl::StatusOr<Registered> Register(const Mesh& neutral,
                                      const TargetOptions& options);
  // Targets resident in the engine that this server registered.
  int RegisteredTargets();

  // lifecycle.cc: the metrics page, counters and the gauges read now.
  std::string RenderMetrics();

  void Log(const std::string& line) const {
    if (options_.log) options_.log(line);
  }

  std::unique_ptr<Engine> engine_;
  ServerOptions options_;
  std::unique_ptr<InferenceWorker> worker_;
  // Registrations and rig transfers; frame decoding (lifecycle.cc sizes
  // them from the options).
  std::unique_ptr<BoundedExecutor> heavy_, decode_;
  std::unique_ptr<grpc::Server> server_;
  Metrics metrics_;
  std::unique_ptr<MetricsEndpoint> metrics_endpoint_;
  int port_ = 0;
  std::atomic<bool> ready_{false};
  std::atomic<bool> draining_{false};
  std::atomic<bool> stopped_{false};

  std::mutex warm_mu_;
  std::condition_variable warm_cv_;
  bool warm_done_ = false;
  absl::Status warm_status_;
  std::thread warmup_;

  // Ids this server registered (some may have been evicted since).
  std::mutex targets_mu_;
  std::set<std::string> target_ids_;

  // Live Retarget streams, for the idle monitor and draining. Links stay
  // valid after their reactor is gone (link->reactor is then null).
  std::mutex streams_mu_;
  std::condition_variable streams_cv_;  // notified when a stream leaves
  std::set<std::shared_ptr<StreamLink>> streams_;
  int active_streams_ = 0;  // not yet finished: what --max-streams counts
  // Numbers the Retarget streams in the log, from 1 in arrival order.
  std::atomic<long long> streams_opened_{0};
  std::condition_variable monitor_cv_;
  bool monitor_stop_ = false;
  std::thread monitor_;
};

}  // namespace nfdt::service

#endif  // NFDT_SERVER_SERVER_IMPL_H_
