#include "tests/service/load.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <thread>

#include "absl/strings/str_cat.h"
#include "client/client.h"

namespace nfdt::testing {
namespace {

using Clock = std::chrono::steady_clock;

bool SameBits(const Positions& a, const Positions& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         (a.array() == b.array()).all();
}

// One stream's bookkeeping; its sink runs on one client thread.
struct StreamState {
  int64_t next = 0;  // the index its next answer must have
  std::vector<Clock::time_point> taken;
  std::vector<double> latency_ms;
  std::vector<Positions> answers;
  int64_t out_of_order = 0, mismatched = 0, frames = 0;
  absl::Status status;
};

}  // namespace

absl::StatusOr<LoadResult> RunLoad(const LoadOptions& options) {
  if (options.targets.empty() || options.sequence.empty() ||
      options.streams < 1)
    return absl::InvalidArgumentError("load: no targets, frames or streams");
  client::ClientOptions co;
  co.servers = {options.address};
  co.window = options.window;
  co.max_attempts = 1;  // a failure shows, it is not retried away
  absl::StatusOr<std::unique_ptr<client::Client>> client =
      client::Client::Create(co);
  if (!client.ok()) return client.status();

  const int64_t n = static_cast<int64_t>(options.sequence.size());
  std::vector<StreamState> states(options.streams);
  std::vector<std::thread> threads;
  const Clock::time_point start = Clock::now();
  for (int s = 0; s < options.streams; ++s) {
    threads.emplace_back([&, s] {
      StreamState& st = states[s];
      const size_t target = s % options.targets.size();
      st.taken.resize(n);
      std::mutex mu;  // frame() and sink() may run on different threads
      client::RetargetJob job;
      job.target_neutral = options.targets[target];
      for (int64_t i = 0; i < n; ++i) job.indices.push_back(i);
      job.label = absl::StrCat("load stream ", s);
      job.frame = [&](int64_t i) -> absl::StatusOr<Positions> {
        std::lock_guard<std::mutex> lock(mu);
        st.taken[i] = Clock::now();
        return options.sequence[i];
      };
      job.sink = [&](int64_t i, const Positions& d) {
        std::lock_guard<std::mutex> lock(mu);
        st.latency_ms.push_back(std::chrono::duration<double, std::milli>(
                                    Clock::now() - st.taken[i])
                                    .count());
        if (i != st.next) ++st.out_of_order;
        st.next = i + 1;
        ++st.frames;
        if (options.expected.empty()) {
          st.answers.push_back(d);
        } else if (!SameBits(d, options.expected[target][i])) {
          ++st.mismatched;
        }
        return absl::OkStatus();
      };
      absl::StatusOr<client::RetargetSummary> summary =
          (*client)->Retarget(job);
      st.status = summary.status();
    });
  }
  for (std::thread& t : threads) t.join();
  LoadResult result;
  result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  for (StreamState& st : states) {
    result.frames += st.frames;
    result.out_of_order += st.out_of_order;
    result.mismatched += st.mismatched;
    if (!st.status.ok()) result.failures.push_back(st.status);
    result.latency_ms.insert(result.latency_ms.end(), st.latency_ms.begin(),
                             st.latency_ms.end());
    if (options.expected.empty())
      result.answers.push_back(std::move(st.answers));
  }
  return result;
}

absl::StatusOr<std::vector<std::vector<Positions>>> SingleStreamAnswers(
    const LoadOptions& options) {
  std::vector<std::vector<Positions>> answers;
  for (const Mesh& target : options.targets) {
    LoadOptions alone;
    alone.address = options.address;
    alone.targets = {target};
    alone.sequence = options.sequence;
    alone.window = options.window;
    absl::StatusOr<LoadResult> r = RunLoad(alone);
    if (!r.ok()) return r.status();
    if (!r->failures.empty()) return r->failures[0];
    if (r->out_of_order > 0 || r->answers[0].size() != options.sequence.size())
      return absl::InternalError(absl::StrCat(
          "single stream of target ", answers.size(), ": ", r->out_of_order,
          " answers out of order, ", r->answers[0].size(), " of ",
          options.sequence.size(), " answered"));
    answers.push_back(std::move(r->answers[0]));
  }
  return answers;
}

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const size_t rank = static_cast<size_t>(p * (values.size() - 1) + 0.5);
  return values[std::min(values.size() - 1, rank)];
}

std::string HttpGet(int port, const std::string& path) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return "";
  sockaddr_in address = {};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<uint16_t>(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  std::string reply;
  if (connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) ==
      0) {
    const std::string request =
        absl::StrCat("GET ", path, " HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n");
    if (write(fd, request.data(), request.size()) ==
        static_cast<ssize_t>(request.size())) {
      char buffer[4096];
      for (ssize_t got; (got = read(fd, buffer, sizeof(buffer))) > 0;) {
        reply.append(buffer, got);
      }
    }
  }
  close(fd);
  return reply;
}

double Sample(const std::string& page, const std::string& series) {
  const std::string key = "\n" + series + " ";
  const size_t at = page.find(key);
  if (at == std::string::npos) return -1;
  return std::atof(page.c_str() + at + key.size());
}

}  // namespace nfdt::testing
