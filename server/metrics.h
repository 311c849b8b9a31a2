// The service's Prometheus metrics: counters and latency histograms the
// handlers feed, gauges read at each scrape, rendered in the text
// exposition format 0.0.4 and served over HTTP (libmicrohttpd) at /metrics.
// Thread-safe.
#ifndef NFDT_SERVER_METRICS_H_
#define NFDT_SERVER_METRICS_H_

#include <array>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

struct MHD_Daemon;

namespace nfdt::service {

// A value read at scrape time: `labels` is "" or `key="value",...`.
struct Gauge {
  std::string name, help;
  std::vector<std::pair<std::string, double>> values;  // labels, value
};

class Metrics {
 public:
  // One finished call of `method` ("GetInfo", "Retarget", ...) with `code`;
  // its duration in seconds joins the method's histogram.
  void CountRequest(absl::string_view method, absl::StatusCode code,
                    double seconds);
  // Frames (Retarget) or shapes (TransferBlendshapes) answered.
  void CountFrames(absl::string_view method, long long n);
  // Seconds from reading a frame to its answer being queued for the client.
  void ObserveFrameLatency(double seconds);
  // One engine call of the batcher: its frames and distinct targets.
  void ObserveBatch(int frames, int targets);

  // Everything in the text format, then `gauges`.
  std::string Render(const std::vector<Gauge>& gauges) const;

 private:
  // Upper bounds of the latency buckets, seconds (+Inf is implied).
  static constexpr std::array<double, 14> kBuckets = {
      0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1,
      0.25,  0.5,    1,     2.5,  5,     10,   30};
  // Of the batch histograms: frames or targets per engine call.
  static constexpr std::array<double, 7> kBatchBuckets = {1,  2,  4, 8,
                                                          16, 32, 64};
  struct Histogram {
    // Upper bounds of the buckets (+Inf is implied).
    explicit Histogram(const double* bounds = kBuckets.data(),
                       size_t size = kBuckets.size())
        : bounds(bounds, bounds + size), counts(size + 1, 0) {}
    std::vector<double> bounds;
    std::vector<long long> counts;  // last: +Inf
    double sum = 0;
    long long count = 0;
    void Observe(double value);
  };
  static void RenderHistogram(const std::string& name,
                              const std::string& labels, const Histogram& h,
                              std::string* out);

  mutable std::mutex mu_;
  std::map<std::pair<std::string, std::string>, long long> requests_;
  std::map<std::string, long long> frames_;
  std::map<std::string, Histogram> request_seconds_;
  Histogram frame_seconds_;
  Histogram batch_frames_{kBatchBuckets.data(), kBatchBuckets.size()};
  Histogram batch_targets_{kBatchBuckets.data(), kBatchBuckets.size()};
};

// The resident set of this process (VmRSS), bytes; 0 where unknown.
double ResidentMemoryBytes();

// GET /metrics over HTTP/1.1 on its own thread; `render` runs per scrape.
class MetricsEndpoint {
 public:
  // `listen` is "IPV4:PORT" or "localhost:PORT" (port 0: a free one).
  // Errors: INVALID_ARGUMENT for an address it cannot read, UNAVAILABLE when
  // the port cannot be bound.
  static absl::StatusOr<std::unique_ptr<MetricsEndpoint>> Start(
      const std::string& listen, std::function<std::string()> render);
  ~MetricsEndpoint();  // stops serving; no render runs after it returns
  MetricsEndpoint(const MetricsEndpoint&) = delete;
  MetricsEndpoint& operator=(const MetricsEndpoint&) = delete;

  int port() const { return port_; }
  std::string Render() const { return render_(); }

 private:
  MetricsEndpoint() = default;
  std::function<std::string()> render_;
  MHD_Daemon* daemon_ = nullptr;
  int port_ = 0;
};

}  // namespace nfdt::service

#endif  // NFDT_SERVER_METRICS_H_
