// Many Retarget streams at once against a running server, through the client
// library: for the soak test and the load benchmark (bench/service). Each
// stream sends the same sequence on its own thread; answers are checked for
// order and, against given answers, bit for bit, as they arrive.
#ifndef NFDT_TESTS_SERVICE_LOAD_H_
#define NFDT_TESTS_SERVICE_LOAD_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace nfdt::testing {

struct LoadOptions {
  std::string address;              // the server, host:port
  std::vector<Mesh> targets;        // stream s runs on targets[s % size]
  std::vector<Positions> sequence;  // every stream's frames (#Vtemplate by 3)
  int streams = 1;
  int window = 0;  // frames in flight per stream (0: the server's maximum)
  // Per target, the displacements each frame must have, bit for bit; empty:
  // nothing to compare, LoadResult::answers keeps what came back.
  std::vector<std::vector<Positions>> expected;
};

struct LoadResult {
  int64_t frames = 0;        // answered
  int64_t out_of_order = 0;  // answers that were not their stream's next
  int64_t mismatched = 0;    // answers differing from LoadOptions::expected
  // Streams that did not finish with OK: their status, in stream order.
  std::vector<absl::Status> failures;
  // Per stream, with nothing expected: its answers in sequence order.
  std::vector<std::vector<Positions>> answers;
  // Per frame, ms from the client taking the frame to send to its answer.
  std::vector<double> latency_ms;
  double seconds = 0;  // from the first stream's start to the last's end
};

// Runs options.streams streams at once, one RetargetJob each, and waits for
// all of them. Errors: a client that cannot be created; a stream's failure
// is in LoadResult::failures.
absl::StatusOr<LoadResult> RunLoad(const LoadOptions& options);

// Each of options.targets streaming options.sequence alone, one after
// another (one stream, options.window): the answers per target, to be the
// `expected` of a run with many streams. Errors: RunLoad's, a stream's
// failure, an answer out of order.
absl::StatusOr<std::vector<std::vector<Positions>>> SingleStreamAnswers(
    const LoadOptions& options);

// The `p` quantile (0..1) of `values` by nearest rank; 0 when empty.
double Percentile(std::vector<double> values, double p);

// GET `path` from 127.0.0.1:`port` over HTTP/1.0: the whole reply, headers
// included ("" when the connection fails).
std::string HttpGet(int port, const std::string& path);

// The value of `series` (a name with its labels, as printed) on a Prometheus
// text page; -1 when absent.
double Sample(const std::string& page, const std::string& series);

}  // namespace nfdt::testing

#endif  // NFDT_TESTS_SERVICE_LOAD_H_
