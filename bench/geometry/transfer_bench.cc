// Deformation transfer against delta transfer: factor time once per target,
// per-frame solve time (one thread, and frames in parallel), at 1k, 5k and
// 20k vertices and on the ICT head (27k vertices) when ../shared/data has it.
// Then registering a target of another topology (alignment, template fit,
// closest points: ComputeCorrespondence), once per target, against delta
// transfer's per-frame time through it.
//   nfdt_bench_transfer [frames=24]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>
#include <vector>

#include "core/base/parallel.h"
#include "core/geometry/correspondence.h"
#include "core/geometry/deformation_transfer.h"
#include "core/geometry/delta_transfer.h"
#include "core/geometry/mesh.h"
#include "core/io/mesh_io.h"

namespace nfdt {
namespace {

double Now() {
  return std::chrono::duration<double>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// A curved open sheet (quads) of about `vertices` vertices, 200 mm wide.
Mesh Sheet(int vertices) {
  const int n = static_cast<int>(std::lround(std::sqrt(vertices)));
  Mesh m;
  m.positions.resize(n * n, 3);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const double x = 200.0 * i / (n - 1) - 100, y = 200.0 * j / (n - 1) - 100;
      m.positions.row(j * n + i) << x, y,
          60 * std::cos(x / 120) * std::cos(y / 150);
    }
  }
  for (int j = 0; j + 1 < n; ++j) {
    for (int i = 0; i + 1 < n; ++i) {
      const int a = j * n + i;
      m.faces.Add({a, a + 1, a + n + 1, a + n});
    }
  }
  return m;
}

// Expression-like frames: a moving smooth bump over part of the surface.
std::vector<Positions> Frames(const Positions& neutral, int count) {
  const Bounds b = ComputeBounds(neutral);
  const double radius = 0.25 * b.diagonal();
  std::vector<Positions> frames;
  for (int f = 0; f < count; ++f) {
    const double t = static_cast<double>(f) / std::max(count - 1, 1);
    const Eigen::RowVector3d c = b.min + (0.3 + 0.4 * t) * b.size();
    Positions p = neutral;
    for (int v = 0; v < p.rows(); ++v) {
      const double r = (p.row(v) - c).norm() / radius;
      if (r < 1)
        p.row(v) += Eigen::RowVector3d(1, 3, 2) * (1 - r * r) * (1 - r * r) * 4;
    }
    frames.push_back(std::move(p));
  }
  return frames;
}

// A target of the same topology with other proportions.
Positions OtherIdentity(const Positions& p) {
  Positions out = p;
  out.col(0) *= 1.08;
  out.col(2) = out.col(2) * 1.15 + 0.0005 * out.col(1).cwiseAbs2();
  return out;
}

void Run(const std::string& name, const Mesh& mesh, int frames_count) {
  const std::vector<Positions> frames = Frames(mesh.positions, frames_count);
  const Positions target = OtherIdentity(mesh.positions);

  double t0 = Now();
  auto solver = DeformationTransferSolver::Create(mesh, target, {});
  const double factor_s = Now() - t0;
  if (!solver.ok()) {
    std::printf("%-12s error: %s\n", name.c_str(),
                std::string(solver.status().message()).c_str());
    return;
  }
  // One frame at a time on one thread (latency); CPU time as well, since
  // the machine may be shared.
  t0 = Now();
  const std::clock_t c0 = std::clock();
  for (const Positions& f : frames) {
    auto r = (*solver)->Solve(f);
    if (!r.ok()) std::abort();
  }
  const double solve_ms = 1e3 * (Now() - t0) / frames.size();
  const double solve_cpu_ms =
      1e3 * (std::clock() - c0) / CLOCKS_PER_SEC / frames.size();
  // All frames in parallel (throughput).
  t0 = Now();
  auto all = (*solver)->SolveFrames(frames);
  if (!all.ok()) std::abort();
  const double parallel_ms = 1e3 * (Now() - t0) / frames.size();
  // Delta transfer per frame.
  const int reps = 20;
  t0 = Now();
  for (int k = 0; k < reps; ++k) {
    auto d = DeltaTransfer(mesh.positions, frames, target);
    if (!d.ok()) std::abort();
  }
  const double delta_ms = 1e3 * (Now() - t0) / (reps * frames.size());
  std::printf("%-12s %7d %8d %10.1f %12.2f %9.2f %14.2f %10.3f %9.0fx\n",
              name.c_str(), mesh.num_vertices(), (*solver)->summary().triangles,
              1e3 * factor_s, solve_ms, solve_cpu_ms, parallel_ms, delta_ms,
              solve_ms / delta_ms);
}

// Registration of `target` (another topology) onto `tmpl`.
void RunRegistration(const std::string& name, const Mesh& tmpl,
                     const Mesh& target, int frames_count) {
  const std::vector<Positions> frames = Frames(tmpl.positions, frames_count);
  double t0 = Now();
  CorrespondenceSummary summary;
  auto c = ComputeCorrespondence(tmpl, target, {}, &summary);
  const double register_ms = 1e3 * (Now() - t0);
  if (!c.ok()) {
    std::printf("%-22s error: %s\n", name.c_str(),
                std::string(c.status().message()).c_str());
    return;
  }
  const int reps = 5;
  t0 = Now();
  for (int k = 0; k < reps; ++k) {
    auto d = DeltaTransfer(*c, tmpl.positions, frames, target.positions);
    if (!d.ok()) std::abort();
  }
  const double delta_ms = 1e3 * (Now() - t0) / (reps * frames.size());
  std::printf("%-22s %9d %9d %12.1f %10.3f %12.0fx  %d/%d covered\n",
              name.c_str(), tmpl.num_vertices(), target.num_vertices(),
              register_ms, delta_ms, register_ms / delta_ms,
              summary.covered_vertices, target.num_vertices());
}

}  // namespace
}  // namespace nfdt

int main(int argc, char** argv) {
  const int frames = argc > 1 ? std::atoi(argv[1]) : 24;
  std::printf("deformation transfer vs delta transfer, %d frames, %d threads\n",
              frames, nfdt::HardwareThreads());
  std::printf("%-12s %7s %8s %10s %12s %9s %14s %10s %10s\n", "mesh", "verts",
              "tris", "factor ms", "DT ms/frame", "cpu ms", "DT par ms/frm",
              "delta ms", "DT/delta");
  for (int v : {1000, 5000, 20000}) {
    nfdt::Run("sheet-" + std::to_string(v / 1000) + "k", nfdt::Sheet(v),
              frames);
  }
  const std::string ict = std::string(NFDT_SHARED_DATA_DIR) +
                          "/ict-facekit/generic_neutral_mesh.obj";
  auto mesh = nfdt::ReadMesh(ict);
  if (mesh.ok()) {
    nfdt::Run("ict-head", *mesh, frames);
  } else {
    std::printf("ict-head     skipped: %s\n",
                std::string(mesh.status().message()).c_str());
  }
  std::printf("\nregistering a target of another topology (once per target)\n");
  std::printf("%-22s %9s %9s %12s %10s %13s\n", "template -> target", "tmpl v",
              "target v", "register ms", "delta ms", "reg/delta");
  for (int v : {1000, 5000, 20000}) {
    nfdt::Mesh target = nfdt::Sheet(v * 13 / 10);
    target.positions = nfdt::OtherIdentity(target.positions);
    nfdt::RunRegistration("sheet-" + std::to_string(v / 1000) + "k -> 1.3x",
                          nfdt::Sheet(v), target, frames);
  }
  if (mesh.ok()) {
    nfdt::Mesh cm = *mesh;  // the ICT head is in centimetres
    nfdt::RunRegistration("sheet-5k -> ict-head", nfdt::Sheet(5000), cm,
                          frames);
  }
  return 0;
}
