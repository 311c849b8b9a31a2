// nfdt-server: loads a model once and serves nfdt.v1 over gRPC. Prints
// "listening on HOST:PORT" on stdout once bound (so --listen 127.0.0.1:0
// works for tests); logs go to stderr. SIGTERM/SIGINT drain gracefully; the
// process exits at most kExitGraceSeconds after --drain-seconds whatever its
// calls are doing (exit 1 and a log line when it had to cut them short).
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <string>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/base/credentials.h"
#include "core/base/flags.h"
#include "core/nn/engine.h"
#include "server/service.h"

namespace {

// What a stop may take beyond --drain-seconds: the server's 1 s cancel grace,
// joins and logs.
constexpr double kExitGraceSeconds = 5;

int Run(int argc, char** argv) {
  nfdt::FlagSet flags(
      "nfdt-server",
      "Serves the NFDT retargeting API (proto/nfdt/v1/nfdt.proto) with the "
      "model resident.\nExit codes: 0 stopped cleanly, 1 failed (model, bind, "
      "TLS files), 2 bad flags.");
  std::string model, listen = "127.0.0.1:50051", device = "cpu";
  std::string tls_cert, tls_key, tls_client_ca, token_file;
  int threads = 0;
  nfdt::service::ServerOptions o;
  double cache_mb = 512, max_message_mb = 16, drain_seconds = 10;
  bool allow_insecure_remote = false;
  flags.String("model", &model, "model file (nfdt train)", /*required=*/true);
  flags.String("listen", &listen, "host:port to bind (port 0: any free port)");
  flags.String("device", &device, "cpu, cuda or cuda:N");
  flags.Int("threads", &threads, "CPU intra-op threads (0: all cores)");
  flags.Int("max-batch", &o.max_batch,
            "frames per engine batch (0: 1 on CPU, 8 on CUDA)");
  flags.Double("max-batch-wait-ms", &o.max_batch_wait_ms,
               "how long a batch waits to fill (ms)");
  flags.Int("max-in-flight", &o.max_in_flight,
            "queued frames per stream before the server stops reading it");
  flags.Int("max-streams", &o.max_streams, "concurrent Retarget streams");
  flags.Int("max-vertices", &o.max_vertices, "largest target vertex count");
  flags.Double("max-message-mb", &max_message_mb,
               "largest request message (MiB)");
  flags.Double("release-memory-idle-seconds", &o.release_memory_idle_seconds,
               "seconds without frames before kept heap memory goes back to "
               "the system (0: never)");
  flags.Double("stream-idle-seconds", &o.stream_idle_seconds,
               "end a stream silent this long (DEADLINE_EXCEEDED)");
  flags.Double("target-cache-mb", &cache_mb,
               "LRU budget for registered targets (MiB)");
  flags.Double("drain-seconds", &drain_seconds,
               "on SIGTERM, how long open streams may go on; the process "
               "exits at most 5 s later whatever its calls are doing");
  flags.Int("registration-threads", &o.registration_threads,
            "threads for registrations and rig transfers");
  flags.Int("registration-queue", &o.registration_queue,
            "registrations and rig transfers that may wait for a thread "
            "(beyond: UNAVAILABLE at once)");
  flags.Int("decode-threads", &o.decode_threads,
            "threads decoding frames and starting streams");
  flags.Int("decode-queue", &o.decode_queue,
            "frame decodes that may wait for a thread (one per stream at "
            "most; beyond: UNAVAILABLE)");
  flags.String("tls-cert", &tls_cert, "PEM server certificate (enables TLS)");
  flags.String("tls-key", &tls_key, "PEM private key of --tls-cert");
  flags.String("tls-client-ca", &tls_client_ca,
               "PEM CA; clients must present a certificate it signed (mTLS)");
  flags.String("token-file", &token_file,
               "file holding the bearer token every call must carry "
               "(default: env NFDT_TOKEN; none: no token check; an empty or "
               "blank file or variable refuses to start)");
  flags.String("metrics-listen", &o.metrics_listen,
               "IPV4:PORT of a Prometheus text endpoint (GET /metrics; port "
               "0: any free one, printed as \"metrics on HOST:PORT\"); "
               "default: none");
  flags.Bool("allow-insecure-remote", &allow_insecure_remote,
             "allow a non-loopback --listen without TLS and a token");
  absl::Status parsed = flags.Parse(argc, argv);
  if (flags.help_requested()) {
    std::cout << flags.Usage();
    return 0;
  }
  if (!parsed.ok()) {
    std::cerr << "nfdt-server: " << parsed.message() << "\n" << flags.Usage();
    return 2;
  }

  o.listen = listen;
  o.allow_insecure_remote = allow_insecure_remote;
  o.max_message_bytes = static_cast<int64_t>(max_message_mb * (1 << 20));
  o.target_cache_bytes = static_cast<int64_t>(cache_mb * (1 << 20));
  for (auto [path, out] : {std::pair{tls_cert, &o.tls_cert_pem},
                           std::pair{tls_key, &o.tls_key_pem},
                           std::pair{tls_client_ca, &o.tls_client_ca_pem}}) {
    absl::StatusOr<std::string> text = nfdt::ReadOptionalFile(path);
    if (!text.ok()) {
      std::cerr << "nfdt-server: " << text.status().message() << "\n";
      return 1;
    }
    *out = *std::move(text);
  }
  absl::StatusOr<std::string> token =
      nfdt::service::LoadServerToken(token_file);
  if (!token.ok()) {
    std::cerr << "nfdt-server: " << token.status().message() << "\n";
    return 1;
  }
  o.token = *std::move(token);
  o.log = [](const std::string& line) {
    std::cerr << "nfdt-server: " << line << std::endl;
  };
  absl::Status valid = o.Validate();
  if (!valid.ok()) {
    std::cerr << "nfdt-server: " << valid.message() << "\n";
    return 2;
  }

  // Block the signals before any thread starts so only sigwait sees them.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  nfdt::EngineOptions engine_options;
  engine_options.device = device;
  engine_options.threads = threads;
  engine_options.target_cache_bytes = o.target_cache_bytes;
  auto engine = nfdt::Engine::Load(model, engine_options);
  if (!engine.ok()) {
    std::cerr << "nfdt-server: " << engine.status().message() << "\n";
    return 1;
  }
  const std::string o_metrics_listen = o.metrics_listen;
  auto server =
      nfdt::service::RetargetServer::Start(std::move(*engine), std::move(o));
  if (!server.ok()) {
    std::cerr << "nfdt-server: " << server.status().message() << "\n";
    return 1;
  }
  const std::string host = listen.substr(0, listen.rfind(':'));
  std::cout << "listening on " << host << ":" << (*server)->port() << std::endl;
  if ((*server)->metrics_port() != 0) {
    const std::string& m = o_metrics_listen;
    std::cout << "metrics on " << m.substr(0, m.rfind(':')) << ":"
              << (*server)->metrics_port() << std::endl;
  }

  int signal_number = 0;
  sigwait(&signals, &signal_number);
  std::cerr << "nfdt-server: signal " << signal_number
            << ", draining for up to " << drain_seconds << "s" << std::endl;
  std::thread([limit = drain_seconds + kExitGraceSeconds] {
    std::this_thread::sleep_for(std::chrono::duration<double>(limit));
    std::cerr << "nfdt-server: still stopping " << limit
              << "s after the signal (work inside the engine); exiting"
              << std::endl;
    std::_Exit(1);
  }).detach();
  (*server)->Shutdown(drain_seconds);
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return Run(argc, argv); }
