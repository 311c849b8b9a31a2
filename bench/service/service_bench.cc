// End-to-end throughput and latency of the retargeting service against the
// in-process engine on the same frames: a real nfdt_service server and the
// nfdt_client library in one process, talking gRPC over 127.0.0.1 TCP.
//
//   nfdt_bench_service [--frames 120] [--width 16] [--blocks 1]
//                      [--attention full|induced] [--max-batch 0]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "client/client.h"
#include "core/base/flags.h"
#include "core/nn/engine.h"
#include "server/service.h"
#include "tests/service/test_world.h"

namespace {

using Clock = std::chrono::steady_clock;

double Ms(Clock::duration d) {
  return std::chrono::duration<double, std::milli>(d).count();
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1,
                    static_cast<size_t>(p * (v.size() - 1) + 0.5))];
}

struct Run {
  double fps = 0, p50 = 0, p99 = 0, sent = 0, received = 0;
};

Run Stream(nfdt::client::Client& client, const nfdt::testing::TestWorld& w,
           int streams, int frames) {
  std::mutex mu;
  std::map<int64_t, Clock::time_point> sent_at;
  std::vector<double> latency;
  nfdt::client::RetargetJob job;
  job.target_neutral = w.target_neutral;
  for (int f = 0; f < frames; ++f) job.indices.push_back(f);
  job.frame = [&](int64_t i) -> absl::StatusOr<nfdt::Positions> {
    std::lock_guard<std::mutex> lock(mu);
    sent_at[i] = Clock::now();
    return w.frames[i % w.frames.size()];
  };
  job.sink = [&](int64_t i, const nfdt::Positions&) {
    std::lock_guard<std::mutex> lock(mu);
    latency.push_back(Ms(Clock::now() - sent_at[i]));
    return absl::OkStatus();
  };
  job.streams = streams;
  auto summary = client.Retarget(job);
  Run r;
  if (!summary.ok()) {
    std::cerr << "retarget failed: " << summary.status() << "\n";
    return r;
  }
  r.fps = summary->fps;
  r.p50 = Percentile(latency, 0.5);
  r.p99 = Percentile(latency, 0.99);
  r.sent = 1.0 * summary->bytes_sent / summary->frames;
  r.received = 1.0 * summary->bytes_received / summary->frames;
  return r;
}

int Bench(int side, int frames, int max_batch,
          const nfdt::testing::TestModelOptions& mo) {
  const nfdt::testing::TestWorld world =
      nfdt::testing::MakeTestWorld(side, side - 3, 30);
  const int vt = world.template_rig.neutral.num_vertices();
  const int vs = world.target_neutral.num_vertices();
  const std::string model =
      absl::StrFormat("/tmp/nfdt_bench_service_%d.nfdt", side);
  if (auto s = nfdt::testing::WriteTestModel(world, model, mo); !s.ok()) {
    std::cerr << s << "\n";
    return 1;
  }
  nfdt::EngineOptions eo;
  eo.threads = 1;  // the other core runs gRPC and the client
  // In-process engine: per-frame time in batches of 1 and 8.
  auto engine = nfdt::Engine::Load(model, eo);
  if (!engine.ok()) {
    std::cerr << engine.status() << "\n";
    return 1;
  }
  auto id = (*engine)->RegisterTarget(world.target_neutral);
  if (!id.ok()) {
    std::cerr << id.status() << "\n";
    return 1;
  }
  double engine_ms[2];
  for (int b : {1, 8}) {
    std::vector<nfdt::Positions> batch(world.frames.begin(),
                                       world.frames.begin() + b);
    (void)(*engine)->Transfer(*id, batch);  // warm
    const int reps = std::max(1, frames / b);
    const auto t0 = Clock::now();
    for (int r = 0; r < reps; ++r) (void)(*engine)->Transfer(*id, batch);
    engine_ms[b == 8] = Ms(Clock::now() - t0) / (reps * b);
  }
  engine->reset();

  nfdt::service::ServerOptions so;
  so.listen = "127.0.0.1:0";
  so.max_batch = max_batch;
  so.max_batch_wait_ms = 2;
  auto served = nfdt::Engine::Load(model, eo);
  if (!served.ok()) return 1;
  auto server = nfdt::service::RetargetServer::Start(std::move(*served), so);
  if (!server.ok() || !(*server)->WaitUntilServing().ok()) {
    std::cerr << "server failed\n";
    return 1;
  }
  for (bool int16 : {false, true}) {
    nfdt::client::ClientOptions co;
    co.servers = {absl::StrFormat("127.0.0.1:%d", (*server)->port())};
    co.int16_displacements = int16;
    auto client = nfdt::client::Client::Create(co);
    if (!client.ok()) return 1;
    for (int streams : {1, 8}) {
      const Run r = Stream(**client, world, streams, frames);
      const double per_frame = r.fps > 0 ? 1000.0 / r.fps : 0;
      // The batch the server uses (0 resolves to 1 on this CPU engine).
      const double base = engine_ms[max_batch > 1];
      std::printf(
          "V=%5d->%5d %-7s streams=%d  %7.1f fps  p50 %7.2f ms  p99 %7.2f ms  "
          "sent %6.0f B/frame (raw f32 %6d, %4.1fx)  received %6.0f B/frame "
          "(raw f32 %6d)  engine %6.2f ms/frame (b1 %6.2f)  service cost "
          "%+5.1f%%\n",
          vt, vs, int16 ? "int16" : "float32", streams, r.fps, r.p50, r.p99,
          r.sent, vt * 12, r.sent > 0 ? vt * 12 / r.sent : 0, r.received,
          vs * 12, base, engine_ms[0],
          base > 0 ? 100.0 * (per_frame - base) / base : 0);
      std::fflush(stdout);
    }
  }
  (*server)->Shutdown(5);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  nfdt::FlagSet flags("nfdt_bench_service",
                      "Service fps, latency and bytes vs the engine.");
  int frames = 120;
  nfdt::testing::TestModelOptions mo;
  flags.Int("frames", &frames, "frames per run");
  flags.Int("width", &mo.width, "model width");
  flags.Int("blocks", &mo.blocks, "model blocks");
  flags.String("attention", &mo.attention, "full or induced");
  int max_batch = 0;
  flags.Int("max-batch", &max_batch,
            "server: frames per engine call (0: the server's default, 1 on "
            "CPU)");
  if (auto s = flags.Parse(argc, argv); !s.ok() || flags.help_requested()) {
    std::cout << flags.Usage();
    return s.ok() ? 0 : 2;
  }
  std::printf(
      "model width %d, %d blocks, %s attention; %d frames per run; server "
      "max batch %d\n",
      mo.width, mo.blocks, mo.attention.c_str(), frames, max_batch);
  for (int side : {32, 71}) {  // 1024 and 5041 template vertices
    if (int rc = Bench(side, frames, max_batch, mo); rc != 0) return rc;
  }
  return 0;
}
