// The service under many streams, each on its own target: a real nfdt-server
// process (so its memory is its own) on 127.0.0.1, driven through the client
// library (tests/service/load.h), with the committed default model and
// people of its synthetic world (half on the template's topology, half on
// the irregular tessellation, so batches mix token counts).
//
//   nfdt_bench_load [--mode batching] [--frames 48]
//     1, 8 and 32 streams, each on its own target, on a server with
//     --max-batch 1 (batching off) and 8 (on): frames per second, p50 / p99
//     latency, mean batch, and whether every frame has the bits it has
//     with batching off.
//   nfdt_bench_load --mode soak [--streams 64] [--frames 600] [--targets 8]
//     every stream sends the same sequence; each target first streams it
//     alone, then all streams run at once: frames answered in order and
//     bit-identical to the single-stream run, p50 / p99 latency, the
//     server's peak resident memory. --max-seconds bounds it (the server is
//     killed past it, and the run fails).
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/flags.h"
#include "core/synth/world.h"
#include "tests/service/load.h"
#include "tests/service/process.h"

namespace {

namespace fs = std::filesystem;
using nfdt::Mesh;
using nfdt::Positions;
using nfdt::testing::LoadOptions;
using nfdt::testing::LoadResult;
using nfdt::testing::Percentile;
using nfdt::testing::RunLoad;
using nfdt::testing::Sample;
using nfdt::testing::ServerProcess;

struct Scene {
  std::vector<Mesh> targets;        // people, alternately regular / irregular
  std::vector<Positions> sequence;  // template frames of one performance
};

// `targets` people of the default world (seed 1, the one the default model
// was trained on) and a `frames`-frame performance of its template.
Scene MakeScene(int targets, int frames) {
  nfdt::synth::WorldOptions o;
  o.subjects = std::max(targets, 1);
  o.heldout = 0;
  o.expressions = 0;
  o.sequences = 0;
  o.eval_subjects = 0;
  const nfdt::synth::World world(o);
  Scene scene;
  for (int t = 0; t < targets; ++t) {
    scene.targets.push_back(t % 2 == 0
                                ? world.GenerateSubject(t).neutral
                                : world.GenerateIrregularCaptures(t).neutral);
  }
  for (const nfdt::synth::Activations& a :
       nfdt::synth::RandomPerformance(/*seed=*/27, frames)) {
    scene.sequence.push_back(world.template_model().Evaluate(a));
  }
  return scene;
}

// The engine calls the server has made so far: frames and calls.
struct Batches {
  double frames = 0, calls = 0, single_target_calls = 0;
};

Batches ScrapeBatches(const ServerProcess& server) {
  const std::string page =
      nfdt::testing::HttpGet(server.MetricsPort(), "/metrics");
  return {std::max(0.0, Sample(page, "nfdt_batch_frames_sum")),
          std::max(0.0, Sample(page, "nfdt_batch_frames_count")),
          std::max(0.0, Sample(page, "nfdt_batch_targets_bucket{le=\"1\"}"))};
}

absl::Status StartServer(ServerProcess* server, const std::string& model,
                         const std::string& log_dir, int max_batch,
                         int threads) {
  absl::Status s = server->Start(
      model, log_dir,
      {"--max-batch", std::to_string(max_batch), "--threads",
       std::to_string(threads), "--metrics-listen", "127.0.0.1:0"});
  if (!s.ok()) return s;
  return server->WaitServing();
}

// Kills `server` if `Done` is not called within `seconds`.
class Watchdog {
 public:
  Watchdog(ServerProcess* server, double seconds)
      : thread_([this, server, seconds] {
          std::unique_lock<std::mutex> lock(mu_);
          if (!cv_.wait_for(lock, std::chrono::duration<double>(seconds),
                            [&] { return done_; })) {
            fired_ = true;
            server->Kill(SIGKILL);
          }
        }) {}
  ~Watchdog() { Done(); }
  void Done() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      done_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }
  bool fired() const { return fired_; }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  bool done_ = false, fired_ = false;
  std::thread thread_;
};

void PrintFailures(const LoadResult& r) {
  for (size_t i = 0; i < std::min<size_t>(r.failures.size(), 3); ++i)
    std::printf("  stream failed: %s\n", r.failures[i].ToString().c_str());
}

int Batching(const std::string& model, const std::string& dir, int frames,
             int threads) {
  const std::vector<int> stream_counts = {1, 8, 32};
  const Scene scene = MakeScene(stream_counts.back(), frames);
  std::printf(
      "default model, %d-frame sequence per stream, each stream on its own "
      "target (even: template topology, odd: irregular), server --threads "
      "%d\n",
      frames, threads);
  std::vector<std::vector<Positions>> batch_one;  // per target, batching off
  for (int max_batch : {1, 8}) {
    ServerProcess server;
    if (absl::Status s = StartServer(&server, model, dir, max_batch, threads);
        !s.ok()) {
      std::cerr << s << "\n";
      return 1;
    }
    for (int streams : stream_counts) {
      LoadOptions load;
      load.address = server.address();
      load.targets.assign(scene.targets.begin(),
                          scene.targets.begin() + streams);
      load.sequence = scene.sequence;
      load.streams = streams;
      if (!batch_one.empty())
        load.expected.assign(batch_one.begin(), batch_one.begin() + streams);
      // Registered before the clock starts: each stream's start is then a
      // cache hit, and the figures are frames only.
      LoadOptions warm = load;
      warm.sequence.resize(1);
      warm.expected.clear();
      absl::StatusOr<LoadResult> warmed = RunLoad(warm);
      const Batches before = ScrapeBatches(server);
      absl::StatusOr<LoadResult> r = RunLoad(load);
      const Batches after = ScrapeBatches(server);
      if (!warmed.ok() || !r.ok()) {
        std::cerr << (warmed.ok() ? r.status() : warmed.status()) << "\n";
        return 1;
      }
      const double calls = after.calls - before.calls;
      const double mixed =
          calls - (after.single_target_calls - before.single_target_calls);
      std::printf(
          "max-batch %d  streams %2d  %6.1f fps  p50 %7.1f ms  p99 %7.1f ms  "
          "mean batch %5.2f  calls with several targets %4.0f%%  %s\n",
          max_batch, streams, r->frames / r->seconds,
          Percentile(r->latency_ms, 0.5), Percentile(r->latency_ms, 0.99),
          calls > 0 ? (after.frames - before.frames) / calls : 0,
          calls > 0 ? 100 * mixed / calls : 0,
          batch_one.empty()
              ? ""
              : absl::StrFormat("frames differing from max-batch 1: %d",
                                r->mismatched)
                    .c_str());
      PrintFailures(*r);
      std::fflush(stdout);
      if (!r->failures.empty() || r->out_of_order > 0) return 1;
      if (streams == stream_counts.back() && batch_one.empty())
        batch_one = std::move(r->answers);
    }
  }
  return 0;
}

int Soak(const std::string& model, const std::string& dir, int streams,
         int frames, int targets, int max_batch, int threads,
         double max_seconds) {
  const Scene scene = MakeScene(targets, frames);
  ServerProcess server;
  if (absl::Status s = StartServer(&server, model, dir, max_batch, threads);
      !s.ok()) {
    std::cerr << s << "\n";
    return 1;
  }
  const long long rss_start = server.ResidentBytes();
  Watchdog watchdog(&server, max_seconds);
  LoadOptions load;
  load.address = server.address();
  load.sequence = scene.sequence;
  const auto start = std::chrono::steady_clock::now();
  load.targets = scene.targets;
  absl::StatusOr<std::vector<std::vector<Positions>>> expected =
      nfdt::testing::SingleStreamAnswers(load);
  if (!expected.ok()) {
    std::printf("single-stream runs failed%s: %s\n",
                watchdog.fired() ? " (past --max-seconds)" : "",
                expected.status().ToString().c_str());
    return 1;
  }
  load.expected = *std::move(expected);
  const double reference_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  const long long rss_before = server.ResidentBytes();
  load.streams = streams;
  const Batches before = ScrapeBatches(server);
  absl::StatusOr<LoadResult> r = RunLoad(load);
  const Batches after = ScrapeBatches(server);
  const long long rss_end = server.ResidentBytes();
  const long long rss_peak = server.PeakResidentBytes();
  watchdog.Done();
  if (!r.ok()) {
    std::cerr << r.status() << "\n";
    return 1;
  }
  const int64_t expected_frames = int64_t{streams} * frames;
  const double calls = after.calls - before.calls;
  std::printf(
      "soak: %d streams x %d frames on %d targets (default model, server "
      "--max-batch %d --threads %d)\n"
      "  single-stream runs: %.1f s\n"
      "  all streams: %.1f s, %lld of %lld frames answered, %.1f fps, "
      "latency p50 %.1f ms p99 %.1f ms max %.1f ms\n"
      "  out of order %lld, differing from the single-stream run %lld, "
      "streams failed %zu%s\n"
      "  mean batch %.2f over %.0f engine calls\n"
      "  server RSS: %.1f MiB at start, %.1f before the streams, %.1f at the "
      "end, peak %.1f MiB\n",
      streams, frames, targets, max_batch, threads, reference_s, r->seconds,
      static_cast<long long>(r->frames),
      static_cast<long long>(expected_frames), r->frames / r->seconds,
      Percentile(r->latency_ms, 0.5), Percentile(r->latency_ms, 0.99),
      Percentile(r->latency_ms, 1.0), static_cast<long long>(r->out_of_order),
      static_cast<long long>(r->mismatched), r->failures.size(),
      watchdog.fired() ? " (past --max-seconds: server killed)" : "",
      calls > 0 ? (after.frames - before.frames) / calls : 0, calls,
      rss_start / 1048576.0, rss_before / 1048576.0, rss_end / 1048576.0,
      rss_peak / 1048576.0);
  PrintFailures(*r);
  const bool ok = r->failures.empty() && r->out_of_order == 0 &&
                  r->mismatched == 0 && r->frames == expected_frames;
  std::printf("soak %s\n", ok ? "passed" : "FAILED");
  return ok ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  nfdt::FlagSet flags("nfdt_bench_load",
                      "Many streams on many targets against nfdt-server.");
  std::string mode = "batching";
  std::string model = std::string(NFDT_SOURCE_DIR) + "/models/default.nfdt";
  int frames = 0, streams = 64, targets = 8, max_batch = 8, threads = 1;
  double max_seconds = 1800;
  flags.String("mode", &mode, "batching or soak");
  flags.String("model", &model, "model file");
  flags.Int("frames", &frames,
            "frames per stream (0: 48 for batching, 600 for soak)");
  flags.Int("streams", &streams, "soak: concurrent streams");
  flags.Int("targets", &targets, "soak: targets the streams share");
  flags.Int("max-batch", &max_batch, "soak: the server's --max-batch");
  flags.Int("threads", &threads, "the server's engine --threads");
  flags.Double("max-seconds", &max_seconds,
               "soak: kill the server and fail past this");
  if (auto s = flags.Parse(argc, argv); !s.ok() || flags.help_requested()) {
    std::cout << flags.Usage();
    return s.ok() ? 0 : 2;
  }
  const std::string dir =
      (fs::temp_directory_path() / absl::StrCat("nfdt_bench_load_", getpid()))
          .string();
  fs::create_directories(dir);
  int rc = 2;
  if (mode == "batching") {
    rc = Batching(model, dir, frames > 0 ? frames : 48, threads);
  } else if (mode == "soak") {
    rc = Soak(model, dir, streams, frames > 0 ? frames : 600, targets,
              max_batch, threads, max_seconds);
  } else {
    std::cerr << "--mode: batching or soak, got '" << mode << "'\n";
  }
  fs::remove_all(dir);
  return rc;
}
