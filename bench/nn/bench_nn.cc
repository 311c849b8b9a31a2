// Inference and training speed of the shape transformer: frames/s and peak
// RSS at 1k / 5k / 20k vertices for full and induced attention, batch 1 and
// 8; FLOPs per frame against the measured fp32 matmul rate; training
// samples/s. Prints a table; never a test.
//
//   nfdt_bench_nn [--width 256 --blocks 4 --device cpu --threads 2
//                  --budget_s 60 --train_vertices 512]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "bench/common/peak_memory.h"
#include "core/base/flags.h"
#include "core/nn/engine.h"
#include "core/nn/features.h"
#include "core/nn/learner.h"
#include "core/nn/model_file.h"

namespace nfdt::nn {
namespace {

double Now() {
  return std::chrono::duration<double>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

using ::nfdt::bench::PeakRssMiB;
using ::nfdt::bench::ResetPeak;

Mesh Grid(int n) {
  Mesh m;
  m.positions.resize(n * n, 3);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double x = -80 + 160.0 * j / (n - 1),
                   y = -100 + 200.0 * i / (n - 1);
      m.positions.row(i * n + j) << x, y,
          30 * std::exp(-(x * x + y * y) / 5000);
    }
  for (int i = 0; i + 1 < n; ++i)
    for (int j = 0; j + 1 < n; ++j)
      m.faces.Add(
          {i * n + j, i * n + j + 1, (i + 1) * n + j + 1, (i + 1) * n + j});
  return m;
}

int Run(int argc, char** argv) {
  int width = 256, blocks = 4, threads = 0, train_vertices = 512, inducing = 64;
  double budget_s = 60;
  std::string device = "cpu";
  FlagSet flags("nfdt_bench_nn", "Shape transformer inference/training speed.");
  flags.Int("width", &width, "token width");
  flags.Int("blocks", &blocks, "blocks");
  flags.Int("inducing", &inducing, "inducing tokens of the induced attention");
  flags.Int("threads", &threads, "CPU threads (0: all)");
  flags.Int("train_vertices", &train_vertices,
            "vertex subset per training sample");
  flags.Double("budget_s", &budget_s,
               "skip a configuration estimated slower than this");
  flags.String("device", &device, "cpu or cuda");
  if (absl::Status s = flags.Parse(argc, argv);
      !s.ok() || flags.help_requested()) {
    std::fputs(flags.Usage().c_str(), stdout);
    return s.ok() ? 0 : 2;
  }
  // The benchmarked model for one attention kind, from the flags.
  auto config = [&](const std::string& attention) {
    ModelConfig c;
    c.width = width;
    c.blocks = blocks;
    c.attention = attention;
    c.inducing = inducing;
    return c;
  };
  const double gflops = MeasureMatmulGflops(1024, 10);
  std::printf("fp32 matmul 1024^3: %.1f GFLOP/s (threads %d, device cpu)\n",
              gflops, threads);
  std::printf("model: width %d, blocks %d, device %s\n\n", width, blocks,
              device.c_str());
  std::printf("%-8s %-12s %5s %10s %10s %10s %12s %8s\n", "vertices",
              "attention", "batch", "frames/s", "ms/frame", "GFLOP/fr",
              "% of matmul", "peakMiB");
  const std::string dir =
      std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp";
  for (int n : {32, 71, 141}) {  // 1024, 5041, 19881 vertices
    Rig rig;
    rig.neutral = Grid(n);
    const int nv = rig.neutral.num_vertices();
    for (const std::string attention : {"full", "induced"}) {
      ModelConfig c = config(attention);
      c.delta_skip = true;
      LearnerOptions lo;
      lo.config = c;
      lo.threads = threads;
      auto learner = Learner::Create(lo);
      if (!learner.ok()) {
        std::printf("error: %s\n",
                    std::string(learner.status().message()).c_str());
        return 1;
      }
      ModelFile m;
      m.config = c;
      m.template_rig = rig;
      m.template_topology = TopologyHash(nv, rig.neutral.faces);
      m.weights = (*learner)->Weights();
      const std::string path = dir + "/nfdt_bench_nn.nfdt";
      if (!WriteModelFile(path, m).ok()) return 1;
      for (int batch : {1, 8}) {  // frames per engine call
        const double flops = ForwardFlops(c, nv);
        const double estimate = flops * batch / (gflops * 1e9) * 1.5;
        const std::string label = c.AttentionLabel();
        if (estimate > budget_s) {
          std::printf("%-8d %-12s %5d   skipped (estimated %.0f s > budget)\n",
                      nv, label.c_str(), batch, estimate);
          continue;
        }
        ResetPeak();
        EngineOptions eo;
        eo.device = device;
        eo.threads = threads;
        auto engine = Engine::Load(path, eo);
        if (!engine.ok()) {
          std::printf("error: %s\n",
                      std::string(engine.status().message()).c_str());
          return 1;
        }
        Mesh target = rig.neutral;
        target.positions *= 1.05;
        auto id = (*engine)->RegisterTarget(target);
        std::vector<Positions> frames(batch, rig.neutral.positions);
        (void)(*engine)->Transfer(*id, frames);  // warm-up
        int repeats = 0;
        const double start = Now();
        do {
          (void)(*engine)->Transfer(*id, frames);
          ++repeats;
        } while (Now() - start < std::min(3.0, budget_s / 4));
        const double per_frame = (Now() - start) / (repeats * batch);
        std::printf("%-8d %-12s %5d %10.2f %10.1f %10.2f %11.1f%% %8.0f\n", nv,
                    label.c_str(), batch, 1 / per_frame, per_frame * 1e3,
                    flops / 1e9, 100 * flops / per_frame / (gflops * 1e9),
                    PeakRssMiB());
      }
    }
  }
  // Training throughput at the recipe's vertex subset size.
  for (const std::string attention : {"full", "induced"}) {
    const ModelConfig c = config(attention);
    LearnerOptions lo;
    lo.config = c;
    lo.threads = threads;
    lo.device = device;
    auto learner = Learner::Create(lo);
    Batch b;
    b.samples = 8;
    b.vertices = train_vertices;
    b.template_features.assign(8 * train_vertices * kFeatureChannels, 0.1f);
    b.target_features.assign(8 * train_vertices * kFeatureChannels, 0.2f);
    b.target_displacement.assign(8 * train_vertices * 3, 0.3f);
    (void)(*learner)->Step(b, 1e-4);
    int steps = 0;
    const double start = Now();
    do {
      (void)(*learner)->Step(b, 1e-4);
      ++steps;
    } while (Now() - start < 5);
    const double s = (Now() - start) / steps;
    std::printf(
        "training %-12s batch 8 x %d vertices: %.2f samples/s (%.0f ms/step, "
        "%.1f%% of matmul at 3x forward FLOPs)\n",
        c.AttentionLabel().c_str(), train_vertices, 8 / s, s * 1e3,
        100 * 3 * 8 * ForwardFlops(c, train_vertices) / s / (gflops * 1e9));
  }
  return 0;
}

}  // namespace
}  // namespace nfdt::nn

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // figures appear as measured
  return nfdt::nn::Run(argc, argv);
}
