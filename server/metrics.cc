#include "server/metrics.h"

#include <arpa/inet.h>
#include <microhttpd.h>
#include <netinet/in.h>

#include <cstdlib>
#include <cstring>
#include <fstream>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace nfdt::service {
namespace {

std::string Number(double v) { return absl::StrFormat("%.17g", v); }

MHD_Result Answer(void* cls, MHD_Connection* connection, const char* url,
                  const char* method, const char* /*version*/,
                  const char* /*upload_data*/, size_t* /*upload_data_size*/,
                  void** /*con_cls*/) {
  const auto* self = static_cast<const MetricsEndpoint*>(cls);
  unsigned int status = MHD_HTTP_OK;
  std::string body;
  if (std::strcmp(method, "GET") != 0) {
    status = MHD_HTTP_METHOD_NOT_ALLOWED;
    body = "GET /metrics\n";
  } else if (std::strcmp(url, "/metrics") != 0) {
    status = MHD_HTTP_NOT_FOUND;
    body = "see /metrics\n";
  } else {
    body = self->Render();
  }
  MHD_Response* response = MHD_create_response_from_buffer(
      body.size(), body.data(), MHD_RESPMEM_MUST_COPY);
  if (response == nullptr) return MHD_NO;
  MHD_add_response_header(response, "Content-Type",
                          "text/plain; version=0.0.4; charset=utf-8");
  const MHD_Result result = MHD_queue_response(connection, status, response);
  MHD_destroy_response(response);
  return result;
}

}  // namespace

void Metrics::Histogram::Observe(double value) {
  size_t b = 0;
  while (b < bounds.size() && value > bounds[b]) ++b;
  ++counts[b];
  sum += value;
  ++count;
}

void Metrics::CountRequest(absl::string_view method, absl::StatusCode code,
                           double seconds) {
  std::lock_guard<std::mutex> lock(mu_);
  ++requests_[{std::string(method), absl::StatusCodeToString(code)}];
  request_seconds_[std::string(method)].Observe(seconds);
}

void Metrics::CountFrames(absl::string_view method, long long n) {
  std::lock_guard<std::mutex> lock(mu_);
  frames_[std::string(method)] += n;
}

void Metrics::ObserveFrameLatency(double seconds) {
  std::lock_guard<std::mutex> lock(mu_);
  frame_seconds_.Observe(seconds);
}

void Metrics::ObserveBatch(int frames, int targets) {
  std::lock_guard<std::mutex> lock(mu_);
  batch_frames_.Observe(frames);
  batch_targets_.Observe(targets);
}

void Metrics::RenderHistogram(const std::string& name,
                              const std::string& labels, const Histogram& h,
                              std::string* out) {
  const std::string sep = labels.empty() ? "" : ",";
  long long cumulative = 0;
  for (size_t b = 0; b <= h.bounds.size(); ++b) {
    cumulative += h.counts[b];
    absl::StrAppend(out, name, "_bucket{", labels, sep, "le=\"",
                    b < h.bounds.size() ? Number(h.bounds[b]) : "+Inf", "\"} ",
                    cumulative, "\n");
  }
  const std::string braces =
      labels.empty() ? "" : absl::StrCat("{", labels, "}");
  absl::StrAppend(out, name, "_sum", braces, " ", Number(h.sum), "\n", name,
                  "_count", braces, " ", h.count, "\n");
}

std::string Metrics::Render(const std::vector<Gauge>& gauges) const {
  std::string out;
  {
    std::lock_guard<std::mutex> lock(mu_);
    out +=
        "# HELP nfdt_requests_total Finished calls by method and status "
        "code.\n# TYPE nfdt_requests_total counter\n";
    for (const auto& [key, n] : requests_) {
      absl::StrAppend(&out, "nfdt_requests_total{method=\"", key.first,
                      "\",code=\"", key.second, "\"} ", n, "\n");
    }
    out +=
        "# HELP nfdt_frames_total Frames (Retarget) and shapes "
        "(TransferBlendshapes) answered.\n# TYPE nfdt_frames_total counter\n";
    for (const auto& [method, n] : frames_) {
      absl::StrAppend(&out, "nfdt_frames_total{method=\"", method, "\"} ", n,
                      "\n");
    }
    out +=
        "# HELP nfdt_request_duration_seconds Duration of finished calls "
        "(a Retarget call: the whole stream).\n"
        "# TYPE nfdt_request_duration_seconds histogram\n";
    for (const auto& [method, h] : request_seconds_) {
      RenderHistogram("nfdt_request_duration_seconds",
                      absl::StrCat("method=\"", method, "\""), h, &out);
    }
    out +=
        "# HELP nfdt_frame_latency_seconds From reading a frame to its "
        "answer being queued for the client.\n"
        "# TYPE nfdt_frame_latency_seconds histogram\n";
    RenderHistogram("nfdt_frame_latency_seconds", "", frame_seconds_, &out);
    out +=
        "# HELP nfdt_batch_frames Frames per engine call of the batcher "
        "(sum / count: the mean batch).\n"
        "# TYPE nfdt_batch_frames histogram\n";
    RenderHistogram("nfdt_batch_frames", "", batch_frames_, &out);
    out +=
        "# HELP nfdt_batch_targets Distinct targets per engine call of the "
        "batcher.\n# TYPE nfdt_batch_targets histogram\n";
    RenderHistogram("nfdt_batch_targets", "", batch_targets_, &out);
  }
  for (const Gauge& g : gauges) {
    absl::StrAppend(&out, "# HELP ", g.name, " ", g.help, "\n# TYPE ", g.name,
                    " gauge\n");
    for (const auto& [labels, value] : g.values) {
      absl::StrAppend(&out, g.name,
                      labels.empty() ? "" : absl::StrCat("{", labels, "}"), " ",
                      Number(value), "\n");
    }
  }
  return out;
}

double ResidentMemoryBytes() {
  std::ifstream in("/proc/self/status");  // procfs: no size, read a stream
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) {
      return std::atof(line.c_str() + 6) * 1024;
    }
  }
  return 0;
}

absl::StatusOr<std::unique_ptr<MetricsEndpoint>> MetricsEndpoint::Start(
    const std::string& listen, std::function<std::string()> render) {
  const size_t colon = listen.rfind(':');
  int port = -1;
  if (colon == std::string::npos ||
      !absl::SimpleAtoi(listen.substr(colon + 1), &port) || port < 0 ||
      port > 65535) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--metrics-listen: expected IPV4:PORT or localhost:PORT, got \"",
        listen, "\""));
  }
  std::string host = listen.substr(0, colon);
  if (host == "localhost") host = "127.0.0.1";
  sockaddr_in address = {};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<uint16_t>(port));
  if (inet_pton(AF_INET, host.c_str(), &address.sin_addr) != 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--metrics-listen: \"", host, "\" is not an IPv4 address"));
  }
  std::unique_ptr<MetricsEndpoint> endpoint(new MetricsEndpoint());
  endpoint->render_ = std::move(render);
  endpoint->daemon_ = MHD_start_daemon(
      MHD_USE_INTERNAL_POLLING_THREAD, static_cast<uint16_t>(port), nullptr,
      nullptr, &Answer, endpoint.get(), MHD_OPTION_SOCK_ADDR, &address,
      MHD_OPTION_CONNECTION_LIMIT, 16u, MHD_OPTION_CONNECTION_TIMEOUT, 10u,
      MHD_OPTION_END);
  if (endpoint->daemon_ == nullptr) {
    return absl::UnavailableError(
        absl::StrCat("--metrics-listen: cannot listen on ", listen));
  }
  const MHD_DaemonInfo* info =
      MHD_get_daemon_info(endpoint->daemon_, MHD_DAEMON_INFO_BIND_PORT);
  endpoint->port_ = info != nullptr ? info->port : port;
  return endpoint;
}

MetricsEndpoint::~MetricsEndpoint() {
  if (daemon_ != nullptr) MHD_stop_daemon(daemon_);
}

}  // namespace nfdt::service
