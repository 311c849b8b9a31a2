// The retargeting service as a library: a gRPC server (callback API) over a
// resident Engine, with the dynamic batcher, limits, TLS and bearer tokens,
// health and reflection. nfdt-server's main() parses flags and calls this.
//
//   NFDT_ASSIGN_OR_RETURN(auto engine, Engine::Load(model, engine_options));
//   NFDT_ASSIGN_OR_RETURN(auto server,
//                         RetargetServer::Start(std::move(engine), options));
//   std::cout << server->port();   ...   server->Shutdown(deadline);
#ifndef NFDT_SERVER_SERVICE_H_
#define NFDT_SERVER_SERVICE_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "core/nn/engine.h"

namespace nfdt::service {

struct ServerOptions {
  // host:port; port 0 picks a free one (see RetargetServer::port()).
  std::string listen = "127.0.0.1:50051";

  // TLS: PEM file contents (not paths). Empty cert: plaintext.
  std::string tls_cert_pem, tls_key_pem;
  // When set, clients must present a certificate signed by this CA (mTLS).
  std::string tls_client_ca_pem;
  // When non-empty, every nfdt.v1 call must carry
  // `authorization: Bearer <token>` (health and reflection stay open for
  // probes).
  std::string token;
  // Without TLS and a token the server binds loopback addresses only.
  bool allow_insecure_remote = false;

  // Frames per engine call, of any streams and targets (a frame's result is
  // the same whatever its batch); 0: 1 on a CPU engine, 8 on CUDA (figures
  // in server/README.md).
  int max_batch = 0;
  double max_batch_wait_ms = 2.0;
  // A stream's window: frames read but whose answers are not yet written to
  // the client (decoding, queued, computed or waiting for the client to
  // read). Reading pauses while it is full, so a stream holds at most this
  // many decoded frames and answers.
  int max_in_flight = 8;
  int64_t max_message_bytes = int64_t{16} << 20;
  int max_vertices = 200000;
  int max_streams = 64;
  // A stream waiting this long on its client (no message while the server
  // reads, or a response the client does not read) ends with
  // DEADLINE_EXCEEDED and frees its slot.
  double stream_idle_seconds = 30;
  // After this long without frames the heap kept from inference goes back
  // to the kernel (logged); 0: never.
  double release_memory_idle_seconds = 10;
  int64_t target_cache_bytes = int64_t{512} << 20;  // shown in GetInfo

  // Executors that keep heavy work off gRPC's callback threads. Registrations
  // (RegisterTarget, inline neutrals of Retarget and TransferBlendshapes) and
  // rig transfers share `registration_threads`, with at most
  // `registration_queue` more waiting; frame decoding and stream starts run
  // on `decode_threads` with `decode_queue` waiting (a stream has at most one
  // frame decoding). A call arriving at a full queue gets UNAVAILABLE at once.
  // nfdt-client sends the target neutral inline at every stream's start (any
  // server can then take a stream over), so a job opening N streams at once
  // puts N starts on the registration queue: its default lets max_streams
  // starts wait (a repeat neutral is a cache hit once decoded).
  int registration_threads = 1;
  int registration_queue = 64;
  int decode_threads = 2;
  int decode_queue = 64;

  // host:port of a Prometheus text endpoint (GET /metrics, HTTP; IPv4 or
  // localhost, port 0: a free one, see RetargetServer::metrics_port());
  // "": none. It shows counts and timings only, no names or ids.
  std::string metrics_listen;

  // One line per finished stream and lifecycle events; null: silent.
  std::function<void(const std::string&)> log;

  absl::Status Validate() const;
};

class RetargetServer {
 public:
  // Binds, serves (health NOT_SERVING), then runs a warm-up frame on a
  // background thread and turns health SERVING. Errors: bad options,
  // a non-loopback address without TLS+token, a port that cannot be bound.
  static absl::StatusOr<std::unique_ptr<RetargetServer>> Start(
      std::unique_ptr<Engine> engine, ServerOptions options);
  ~RetargetServer();

  int port() const;
  // The metrics endpoint's port; 0 without ServerOptions::metrics_listen.
  int metrics_port() const;
  // True once the warm-up frame has run.
  bool serving() const;
  // Blocks until warm-up finished; returns its status.
  absl::Status WaitUntilServing();
  // Graceful stop: health NOT_SERVING, new calls refused with UNAVAILABLE,
  // open streams go on until they end or `deadline_seconds` pass; then each
  // ends with UNAVAILABLE ("resume after frame N") and calls still running
  // 1 s later are cancelled. Returns once every call has finished: work
  // already inside the engine (a registration, a batch) is not interrupted,
  // so an executable that must exit by a deadline keeps its own watchdog
  // (nfdt-server: --drain-seconds + 5 s).
  void Shutdown(double deadline_seconds);

  class Impl;

 private:
  explicit RetargetServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The server's bearer token: ReadBearerToken (core/base/credentials.h) of
// `token_file`, else NFDT_TOKEN. A file or variable that is given but empty
// or blank is FAILED_PRECONDITION (never "no token"); neither given: "".
absl::StatusOr<std::string> LoadServerToken(const std::string& token_file);

// The warning line a listener reachable from other machines without TLS or
// without a token logs at start ("" when there is nothing to warn about).
std::string SecurityWarning(const ServerOptions& options);

// True when `listen` ("host:port", "[::1]:port", "localhost:port",
// "unix:...") only accepts connections from this machine.
bool IsLoopbackAddress(const std::string& listen);

}  // namespace nfdt::service

#endif  // NFDT_SERVER_SERVICE_H_
