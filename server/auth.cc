// Who may call: the bearer token check, the server's token sources, and the
// warning an exposed listener logs.
#include <cstdlib>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "core/base/credentials.h"
#include "core/base/status_macros.h"
#include "server/server_impl.h"

namespace nfdt::service {
namespace {

bool ConstantTimeEquals(absl::string_view a, absl::string_view b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= a[i] ^ b[i];
  return diff == 0;
}

}  // namespace

absl::StatusOr<std::string> LoadServerToken(const std::string& token_file) {
  NFDT_ASSIGN_OR_RETURN(std::string token, ReadBearerToken(token_file));
  const bool given =
      !token_file.empty() || std::getenv("NFDT_TOKEN") != nullptr;
  if (given && absl::StripAsciiWhitespace(token).empty()) {
    return absl::FailedPreconditionError(absl::StrCat(
        token_file.empty() ? std::string("NFDT_TOKEN")
                           : absl::StrCat("token file ", token_file),
        " is empty or blank: refusing to start without authentication (unset "
        "it to run without a token)"));
  }
  return token;
}

std::string SecurityWarning(const ServerOptions& options) {
  if (IsLoopbackAddress(options.listen)) return "";
  if (options.tls_cert_pem.empty() && options.token.empty()) {
    return absl::StrCat("WARNING: listening on ", options.listen,
                        " without TLS and without a token "
                        "(--allow-insecure-remote): anyone who reaches this "
                        "port can use the API");
  }
  if (options.tls_cert_pem.empty()) {
    return absl::StrCat("WARNING: listening on ", options.listen,
                        " in plaintext (--allow-insecure-remote): the bearer "
                        "token travels unencrypted");
  }
  if (options.token.empty() && options.tls_client_ca_pem.empty()) {
    return absl::StrCat("WARNING: listening on ", options.listen,
                        " without a token or client certificates "
                        "(--allow-insecure-remote): anyone who reaches this "
                        "port can use the API");
  }
  return "";
}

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

}  // namespace nfdt::service
