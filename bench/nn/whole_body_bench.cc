// A whole body through the engine (issue 28): the MakeHuman character of
// ../shared/data (13,886 vertices, decimetres; argument 0), the same body
// with every face split 3 x 3 (124,666 vertices; 1), and split so below its
// head region only (the head as delivered; 2), registered and given the
// default model's rig. Per row: seconds (registration: locating the head,
// the correspondence of its region and the target encoding; transfer: the
// rig's 26 shapes as frames), the vertices that move and the peak resident
// memory of the row. The network sees the head region's vertices only, so
// row 2 costs what row 0 does per frame and row 1 what its denser head
// costs: the body outside the region is never computed.
//
// The correspondence, registration and transfer rows run each body with the
// fade beyond the face (second argument 0) and with the smooth extension
// (1, the default: its free vertices and memory are counted). The transfer
// rows run with the model's correction smoothed over the target (third
// argument 8, mm: TargetOptions::correction_smoothing_mm, the default) and
// without (0).
//
//   nfdt_bench_whole_body [--benchmark_filter=Transfer]
#include <array>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "bench/common/peak_memory.h"
#include "benchmark/benchmark.h"
#include "core/geometry/correspondence.h"
#include "core/geometry/head_region.h"
#include "core/io/mesh_io.h"
#include "core/nn/engine.h"

namespace nfdt {
namespace {

using ::nfdt::bench::PeakRssMiB;
using ::nfdt::bench::ResetPeak;

// Every quad and triangle split into 9 (edges in thirds, on the flat
// faces): the same surface with about 9 times the faces. Other polygons,
// and faces `keep` says so of, are kept whole (where a kept face meets a
// split one, the split face's edge points are T-junctions).
Mesh SplitFaces3x3(const Mesh& m,
                   const std::function<bool(int face)>& keep = nullptr) {
  Mesh out;
  std::vector<Eigen::RowVector3d> p;
  for (int v = 0; v < m.num_vertices(); ++v) p.push_back(m.positions.row(v));
  // The two inner points of each edge, shared by its faces, from a to b.
  std::map<std::pair<int, int>, int> edge_points;
  auto along = [&](int a, int b, int k) {  // k = 1, 2: a third, two thirds
    const auto key = std::make_pair(std::min(a, b), std::max(a, b));
    auto it = edge_points.find(key);
    if (it == edge_points.end()) {
      const Eigen::RowVector3d pa = p[key.first], pb = p[key.second];
      it = edge_points.emplace(key, static_cast<int>(p.size())).first;
      p.push_back((2 * pa + pb) / 3);
      p.push_back((pa + 2 * pb) / 3);
    }
    const int first = a == key.first ? k : 3 - k;
    return it->second + first - 1;
  };
  auto add = [&](const Eigen::RowVector3d& x) {
    p.push_back(x);
    return static_cast<int>(p.size()) - 1;
  };
  for (int f = 0; f < m.num_faces(); ++f) {
    const int32_t* c = m.faces.face(f);
    const int n = m.faces.arity(f);
    if (keep && keep(f)) {
      out.faces.Add(c, n);
    } else if (n == 4) {
      // Grid (i, j), i along c0 -> c1, j along c0 -> c3.
      int g[4][4];
      g[0][0] = c[0], g[3][0] = c[1], g[3][3] = c[2], g[0][3] = c[3];
      for (int k = 1; k <= 2; ++k) {
        g[k][0] = along(c[0], c[1], k);
        g[3][k] = along(c[1], c[2], k);
        g[3 - k][3] = along(c[2], c[3], k);
        g[0][3 - k] = along(c[3], c[0], k);
      }
      for (int i = 1; i <= 2; ++i)
        for (int j = 1; j <= 2; ++j)
          g[i][j] = add(((3 - j) * p[g[i][0]] + j * p[g[i][3]]) / 3);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
          out.faces.Add({g[i][j], g[i + 1][j], g[i + 1][j + 1], g[i][j + 1]});
    } else if (n == 3) {
      const int a = c[0], b = c[1], d = c[2];
      const int ab1 = along(a, b, 1), ab2 = along(a, b, 2);
      const int bd1 = along(b, d, 1), bd2 = along(b, d, 2);
      const int da1 = along(d, a, 1), da2 = along(d, a, 2);
      const int mid = add((p[a] + p[b] + p[d]) / 3);
      for (const auto& t : std::vector<std::array<int, 3>>{{a, ab1, da2},
                                                           {ab1, ab2, mid},
                                                           {ab1, mid, da2},
                                                           {ab2, b, bd1},
                                                           {ab2, bd1, mid},
                                                           {mid, bd1, bd2},
                                                           {mid, bd2, da1},
                                                           {da2, mid, da1},
                                                           {da1, bd2, d}})
        out.faces.Add({t[0], t[1], t[2]});
    } else {
      out.faces.Add(c, n);
    }
  }
  out.positions.resize(static_cast<Eigen::Index>(p.size()), 3);
  for (size_t v = 0; v < p.size(); ++v)
    out.positions.row(static_cast<Eigen::Index>(v)) = p[v];
  return out;
}

struct Bodies {
  std::string error;  // why the rows cannot run
  std::unique_ptr<Engine> engine;
  // MakeHuman as delivered; split 3 x 3; split 3 x 3 below its head region
  // only (the head as delivered).
  Mesh body[3];
};

const Bodies& Data() {
  static Bodies* data = [] {
    auto* d = new Bodies;
    const std::string path = std::string(NFDT_SHARED_DATA_DIR) +
                             "/makehuman/makehuman_character.obj";
    absl::StatusOr<Mesh> mesh = ReadMesh(path);
    if (!mesh.ok()) {
      d->error =
          absl::StrCat("no MakeHuman character: ", mesh.status().message());
      return d;
    }
    d->body[0] = *mesh;
    d->body[1] = SplitFaces3x3(*mesh);
    absl::StatusOr<HeadRegion> head = LocateHead(*mesh, HeadOptions());
    if (!head.ok()) {
      d->error = std::string(head.status().message());
      return d;
    }
    std::vector<bool> in_region(mesh->num_vertices(), false);
    for (int v : head->vertices) in_region[v] = true;
    d->body[2] = SplitFaces3x3(*mesh, [&](int f) {
      for (int i = 0; i < mesh->faces.arity(f); ++i)
        if (in_region[mesh->faces.face(f)[i]]) return true;
      return false;
    });
    EngineOptions options;
    options.target_cache_bytes = 1;  // each registration evicts the last
    absl::StatusOr<std::unique_ptr<Engine>> engine = Engine::Load(
        std::string(NFDT_SOURCE_DIR) + "/models/default.nfdt", options);
    if (!engine.ok()) {
      d->error = std::string(engine.status().message());
      return d;
    }
    d->engine = *std::move(engine);
    return d;
  }();
  return *data;
}

// Registering alternates two ids (units detected, units given) for the same
// work, so that no row reads the cache.
TargetOptions Registration(
    int iteration, bool smooth_extension,
    double correction_smoothing_mm = TargetOptions().correction_smoothing_mm) {
  TargetOptions options;
  options.unit_mm = iteration % 2 == 0 ? 0 : kDecimetre;
  options.smooth_extension = smooth_extension;
  options.correction_smoothing_mm = correction_smoothing_mm;
  return options;
}

// The second argument of the rows that take one: 1 for the smooth extension
// beyond the face (the default), 0 for the fade.
bool Smooth(const benchmark::State& state) { return state.range(1) != 0; }

// The row's body (labelled with its vertex count), or nullptr with the row
// skipped and the reason said.
const Mesh* RowBody(benchmark::State& state) {
  const Bodies& d = Data();
  if (!d.error.empty()) {
    state.SkipWithError(d.error.c_str());
    return nullptr;
  }
  const Mesh& body = d.body[state.range(0)];
  state.SetLabel(absl::StrCat(body.num_vertices(), " vertices"));
  return &body;
}

void BM_LocateHead(benchmark::State& state) {
  const Mesh* row = RowBody(state);
  if (row == nullptr) return;
  const Mesh& body = *row;
  ResetPeak();
  for (auto _ : state) {
    absl::StatusOr<HeadRegion> head = LocateHead(body, HeadOptions());
    if (!head.ok()) return state.SkipWithError("LocateHead failed");
    benchmark::DoNotOptimize(head->vertices.data());
    state.counters["region"] = static_cast<double>(head->vertices.size());
  }
  state.counters["peak_MiB"] = PeakRssMiB();
}

void BM_Correspondence(benchmark::State& state) {
  const Mesh* row = RowBody(state);
  if (row == nullptr) return;
  const Mesh& body = *row;
  const Bodies& d = Data();
  const Mesh& tmpl = d.engine->template_rig().neutral;
  CorrespondenceOptions options;
  options.smooth_extension = Smooth(state);
  ResetPeak();
  for (auto _ : state) {
    absl::StatusOr<Correspondence> c =
        ComputeCorrespondence(tmpl, body, options);
    if (!c.ok()) return state.SkipWithError("ComputeCorrespondence failed");
    state.counters["covered"] =
        static_cast<double>(c->CoveredVertices().size());
    state.counters["extended"] =
        static_cast<double>(c->extension.free_vertices().size());
    state.counters["extension_MiB"] =
        static_cast<double>(c->extension.bytes()) / (1 << 20);
  }
  state.counters["peak_MiB"] = PeakRssMiB();
}

void BM_RegisterTarget(benchmark::State& state) {
  const Mesh* row = RowBody(state);
  if (row == nullptr) return;
  const Mesh& body = *row;
  const Bodies& d = Data();
  ResetPeak();
  int iteration = 0;
  for (auto _ : state) {
    absl::StatusOr<std::string> id = d.engine->RegisterTarget(
        body, Registration(iteration++, Smooth(state)));
    if (!id.ok()) return state.SkipWithError(id.status().ToString().c_str());
  }
  state.counters["peak_MiB"] = PeakRssMiB();
}

// The model's rig (26 shapes) as frames, one Transfer call per iteration.
void BM_Transfer(benchmark::State& state) {
  const Mesh* row = RowBody(state);
  if (row == nullptr) return;
  const Mesh& body = *row;
  const Bodies& d = Data();
  std::vector<Positions> frames;
  for (const Blendshape& s : d.engine->template_rig().shapes)
    frames.push_back(s.positions);
  absl::StatusOr<std::string> id = d.engine->RegisterTarget(
      body,
      Registration(0, Smooth(state), static_cast<double>(state.range(2))));
  if (!id.ok()) return state.SkipWithError(id.status().ToString().c_str());
  ResetPeak();
  int moved = 0;
  for (auto _ : state) {
    absl::StatusOr<std::vector<Positions>> out =
        d.engine->Transfer(*id, frames);
    if (!out.ok()) return state.SkipWithError("Transfer failed");
    moved = 0;
    for (int v = 0; v < body.num_vertices(); ++v)
      moved += (*out)[0].row(v).squaredNorm() > 0;
  }
  state.counters["peak_MiB"] = PeakRssMiB();
  state.counters["frames/s"] =
      benchmark::Counter(static_cast<double>(frames.size()),
                         benchmark::Counter::kIsIterationInvariantRate);
  state.counters["moved"] = moved;  // vertices the first shape moves
}

// The three bodies; wall time, and the CPU time of every thread (LibTorch's
// and ParallelFor's included). A row's peak is read after the rows before
// it in the same process: run one row a process (--benchmark_filter) for
// its own peak.
void Bodies3(benchmark::internal::Benchmark* b) {
  b->DenseRange(0, 2)->MeasureProcessCPUTime()->UseRealTime();
}
// The same rows with the fade (0) and the smooth extension (1).
void Bodies3Extension(benchmark::internal::Benchmark* b) {
  b->ArgsProduct({{0, 1, 2}, {0, 1}})->MeasureProcessCPUTime()->UseRealTime();
}
BENCHMARK(BM_LocateHead)->Apply(Bodies3)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Correspondence)
    ->Apply(Bodies3Extension)
    ->Iterations(2)
    ->Unit(benchmark::kSecond);
BENCHMARK(BM_RegisterTarget)
    ->Apply(Bodies3Extension)
    ->Iterations(2)
    ->Unit(benchmark::kSecond);
// The same with the correction smoothed (8 mm) and not (0).
void Bodies3ExtensionSmoothing(benchmark::internal::Benchmark* b) {
  b->ArgsProduct({{0, 1, 2}, {0, 1}, {0, 8}})
      ->MeasureProcessCPUTime()
      ->UseRealTime();
}
BENCHMARK(BM_Transfer)
    ->Apply(Bodies3ExtensionSmoothing)
    ->Iterations(2)
    ->Unit(benchmark::kSecond);

}  // namespace
}  // namespace nfdt

BENCHMARK_MAIN();
