// The public face of the service: option checks and RetargetServer, over the
// parts in server_impl.h (auth.cc, targets.cc, unary_handlers.cc,
// stream_reactor.cc, lifecycle.cc).
#include "server/service.h"

#include <algorithm>
#include <exception>
#include <new>
#include <utility>

#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "server/server_impl.h"

namespace nfdt::service {

double Seconds(Clock::duration d) {
  return std::chrono::duration<double>(d).count();
}

absl::Status Guarded(absl::string_view what,
                     const std::function<absl::Status()>& body) {
  try {
    return body();
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError(absl::StrCat(what, ": out of memory"));
  } catch (const std::exception& e) {
    return absl::InternalError(
        absl::StrCat(what, ": unexpected exception: ", Echo(e.what())));
  } catch (...) {
    return absl::InternalError(absl::StrCat(what, ": unexpected exception"));
  }
}

std::string Echo(absl::string_view text) {
  constexpr size_t kMax = 64;
  if (text.size() <= kMax) return absl::CHexEscape(text);
  return absl::StrCat(absl::CHexEscape(text.substr(0, kMax)), "... (",
                      text.size(), " bytes)");
}

absl::Status ExecutorFull(const BoundedExecutor& executor) {
  return absl::UnavailableError(
      absl::StrCat("server busy: the ", executor.name(), " queue is full (",
                   executor.threads(), " running, ", executor.capacity(),
                   " waiting); retry shortly or on another server"));
}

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
  if (registration_threads < 1 || registration_queue < 1 ||
      decode_threads < 1 || decode_queue < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("executor sizes must be >= 1 (registration_threads ",
                     registration_threads, ", registration_queue ",
                     registration_queue, ", decode_threads ", decode_threads,
                     ", decode_queue ", decode_queue, ")"));
  }
  if (!(stream_idle_seconds > 0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "stream_idle_seconds must be > 0, got ", stream_idle_seconds));
  }
  if (max_batch < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_batch must be >= 0 (0: by device), got ", max_batch));
  }
  BatcherOptions batcher;
  batcher.max_batch = std::max(1, max_batch);
  batcher.max_wait_ms = max_batch_wait_ms;
  batcher.idle_release_s = release_memory_idle_seconds;
  NFDT_RETURN_IF_ERROR(batcher.Validate());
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
int RetargetServer::metrics_port() const {
  return impl_->metrics_endpoint_ != nullptr ? impl_->metrics_endpoint_->port()
                                             : 0;
}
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
