// Generation speed of the synthetic world in memory (no disk): model build
// and expression evaluation per resolution, and the default world at lo on
// all cores. Prints figures; never a test.
#include <atomic>
#include <chrono>
#include <cstdio>

#include "core/base/parallel.h"
#include "core/synth/world.h"

namespace {

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
      .count();
}

}  // namespace

int main() {
  using namespace nfdt::synth;
  for (Resolution res : {Resolution::kLo, Resolution::kMid, Resolution::kHi}) {
    const Tessellation t = RegularTessellation(res);
    auto start = std::chrono::steady_clock::now();
    const FaceModel model(SampleIdentity(1), t.samples);
    const double build = Seconds(start);
    start = std::chrono::steady_clock::now();
    const int frames = 200;
    double sink = 0;
    for (int f = 0; f < frames; ++f)
      sink += model.Evaluate(RandomCombination(f))(0, 0);
    const double eval = Seconds(start) / frames;
    std::printf(
        "%-3s %6zu vertices: model build %7.1f ms, one expression %6.3f ms "
        "(%g)\n",
        ResolutionName(res), t.samples.size(), 1e3 * build, 1e3 * eval,
        sink * 0);
  }
  WorldOptions options;  // the default world: 120 subjects, lo
  auto start = std::chrono::steady_clock::now();
  const World world(options);
  std::atomic<long> meshes{0};
  nfdt::ParallelFor(0, static_cast<int>(world.subjects().size()), [&](int i) {
    const SubjectData d = world.GenerateSubject(i);
    meshes += 1 + 2 * d.expressions.size() +
              2 * d.sequences.size() * options.sequence_frames;
  });
  nfdt::ParallelFor(0, static_cast<int>(world.eval_cases().size()), [&](int c) {
    const absl::StatusOr<EvalCaseResult> r = world.GenerateEvalCase(c);
    if (r.ok())
      meshes += 1 + r->template_frames.size() + r->ground_truth.size();
  });
  std::printf(
      "default world (lo, %zu subjects, %zu eval cases): %ld meshes in %.2f s "
      "on %d threads (in memory, no disk)\n",
      world.subjects().size(), world.eval_cases().size(), meshes.load(),
      Seconds(start), nfdt::HardwareThreads());
  return 0;
}
