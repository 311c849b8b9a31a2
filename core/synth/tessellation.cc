#include "core/synth/tessellation.h"

#include <algorithm>
#include <cmath>

#include "core/synth/random.h"

namespace nfdt::synth {
namespace {

bool IsCutRow(double v) {
  return std::abs(v - DomainCuts::kMouthV) < 1e-12 ||
         std::abs(v - DomainCuts::kEyeV) < 1e-12;
}

// Row values in [0, 1] that hit both cut rows exactly.
std::vector<double> Rows(int count) {
  const int intervals = count - 1;
  const int n1 = static_cast<int>(std::lround(intervals * DomainCuts::kMouthV));
  const int n2 = static_cast<int>(
      std::lround(intervals * (DomainCuts::kEyeV - DomainCuts::kMouthV)));
  const int n3 = intervals - n1 - n2;
  std::vector<double> v;
  for (int j = 0; j < n1; ++j) v.push_back(DomainCuts::kMouthV * j / n1);
  for (int j = 0; j < n2; ++j) {
    v.push_back(DomainCuts::kMouthV +
                (DomainCuts::kEyeV - DomainCuts::kMouthV) * j / n2);
  }
  for (int j = 0; j <= n3; ++j) {
    v.push_back(DomainCuts::kEyeV + (1 - DomainCuts::kEyeV) * j / n3);
  }
  return v;
}

enum class FaceStyle {
  kMirroredDiagonals,  // triangles, diagonals mirror-symmetric about u = 0.5
  kRandomDiagonals,    // triangles, each quad's diagonal drawn at random
  kQuadDominant,       // quads, a few split into triangles at random
};

// Connects a grid of `nu` columns by `nv` rows of domain points (row-major
// `u_of`, `v_of`): cut vertices are duplicated (main copy side -1, then the
// upper copies), each cell becomes faces in `style`.
Tessellation Connect(const std::string& name, int nu, int nv,
                     const std::vector<double>& u_of,
                     const std::vector<double>& v_of, FaceStyle style,
                     Rng& rng) {
  Tessellation t;
  t.name = name;
  t.columns = nu;
  t.rows = nv;
  // Main copies (side -1 on a cut), then the upper copies of cut vertices.
  std::vector<int> upper(nu * nv, -1);
  for (int k = 0; k < nu * nv; ++k) {
    const bool cut = OnCut(u_of[k], v_of[k]);
    t.samples.push_back({u_of[k], v_of[k], cut ? -1 : 0});
  }
  for (int k = 0; k < nu * nv; ++k) {
    if (t.samples[k].side == -1) {
      upper[k] = static_cast<int>(t.samples.size());
      t.samples.push_back({u_of[k], v_of[k], +1});
    }
  }
  auto id = [&](int i, int j, bool above_cut) {
    const int k = j * nu + i;
    return above_cut && upper[k] >= 0 ? upper[k] : k;
  };
  // Production meshes keep most cells as quads; one in eight is split.
  constexpr double kSplitFraction = 0.125;
  for (int j = 0; j + 1 < nv; ++j) {
    for (int i = 0; i + 1 < nu; ++i) {
      // The quad lies above row j: on a cut row it takes the upper copies.
      const int a = id(i, j, true), b = id(i + 1, j, true);
      const int c = id(i + 1, j + 1, false), d = id(i, j + 1, false);
      if (style == FaceStyle::kQuadDominant &&
          rng.Uniform() >= kSplitFraction) {
        t.faces.Add({a, b, c, d});
        continue;
      }
      bool diag_ac;
      if (style == FaceStyle::kMirroredDiagonals) {
        diag_ac = (i + 0.5) / (nu - 1) < 0.5;
      } else {
        diag_ac = rng.Uniform() < 0.5;
      }
      if (diag_ac) {
        t.faces.Add({a, b, c});
        t.faces.Add({a, c, d});
      } else {
        t.faces.Add({a, b, d});
        t.faces.Add({b, c, d});
      }
    }
  }
  return t;
}

// Builds a grid tessellation: `nu` columns, `nv` rows, optional jitter (a
// fraction of the local spacing) and random diagonals.
Tessellation Grid(const std::string& name, int nu, int nv, double jitter,
                  bool random_diagonals, uint64_t seed) {
  Rng rng(seed);
  const std::vector<double> rows = Rows(nv);
  std::vector<double> u_of(nu * nv), v_of(nu * nv);
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nu; ++i) {
      double u = static_cast<double>(i) / (nu - 1);
      double v = rows[j];
      if (jitter > 0) {
        const double du = 1.0 / (nu - 1);
        const double dv = std::min(j > 0 ? rows[j] - rows[j - 1] : 1.0,
                                   j + 1 < nv ? rows[j + 1] - rows[j] : 1.0);
        const double ju = jitter * du * rng.Uniform(-1, 1);
        const double jv = jitter * dv * rng.Uniform(-1, 1);
        if (i > 0 && i + 1 < nu) u += ju;
        if (j > 0 && j + 1 < nv && !IsCutRow(v)) v += jv;
      }
      u_of[j * nu + i] = u;
      v_of[j * nu + i] = v;
    }
  }
  return Connect(name, nu, nv, u_of, v_of,
                 random_diagonals ? FaceStyle::kRandomDiagonals
                                  : FaceStyle::kMirroredDiagonals,
                 rng);
}

// `count` nodes from `a` to `b` (both included) spaced inversely to
// `density` (> 0 on [a, b]): the inverse of its cumulative integral.
template <typename Density>
std::vector<double> GradedNodes(double a, double b, int count,
                                const Density& density) {
  constexpr int kSteps = 2000;
  std::vector<double> cdf(kSteps + 1, 0.0);
  for (int s = 0; s < kSteps; ++s) {
    const double x = a + (b - a) * (s + 0.5) / kSteps;
    cdf[s + 1] = cdf[s] + density(x);
  }
  std::vector<double> nodes = {a};
  for (int j = 1; j + 1 < count; ++j) {
    const double want = cdf[kSteps] * j / (count - 1);
    const int s = static_cast<int>(
        std::upper_bound(cdf.begin(), cdf.end(), want) - cdf.begin() - 1);
    const double f = (want - cdf[s]) / (cdf[s + 1] - cdf[s]);
    nodes.push_back(a + (b - a) * (s + f) / kSteps);
  }
  nodes.push_back(b);
  return nodes;
}

// Rows through both cut rows, denser near the mouth and the eyes, as artists
// grade a head: about three times the density at the cuts as at the chin
// and the hairline.
std::vector<double> GradedRows(int count) {
  const auto density = [](double v) {
    return 1 + 2.2 * std::exp(-std::pow((v - DomainCuts::kMouthV) / 0.07, 2)) +
           2.2 * std::exp(-std::pow((v - DomainCuts::kEyeV) / 0.07, 2));
  };
  const double cuts[] = {0, DomainCuts::kMouthV, DomainCuts::kEyeV, 1};
  double mass[3], total = 0;
  for (int k = 0; k < 3; ++k) {
    mass[k] = 0;
    for (int s = 0; s < 200; ++s)
      mass[k] += density(cuts[k] + (cuts[k + 1] - cuts[k]) * (s + 0.5) / 200) *
                 (cuts[k + 1] - cuts[k]) / 200;
    total += mass[k];
  }
  std::vector<double> rows;
  int left = count - 1;
  for (int k = 0; k < 3; ++k) {
    const int intervals =
        k == 2 ? left
               : std::max(2, static_cast<int>(
                                 std::lround((count - 1) * mass[k] / total)));
    left -= intervals;
    std::vector<double> seg =
        GradedNodes(cuts[k], cuts[k + 1], intervals + 1, density);
    if (k < 2) seg.pop_back();  // the next segment starts there
    rows.insert(rows.end(), seg.begin(), seg.end());
  }
  return rows;
}

int RegularSide(Resolution res) {
  switch (res) {
    case Resolution::kLo:
      return 32;
    case Resolution::kMid:
      return 71;
    case Resolution::kHi:
      return 141;
  }
  return 32;
}

}  // namespace

absl::StatusOr<Resolution> ParseResolution(const std::string& text) {
  if (text == "lo") return Resolution::kLo;
  if (text == "mid") return Resolution::kMid;
  if (text == "hi") return Resolution::kHi;
  return absl::InvalidArgumentError("--res: expected lo, mid or hi, got '" +
                                    text + "'");
}

const char* ResolutionName(Resolution res) {
  switch (res) {
    case Resolution::kLo:
      return "lo";
    case Resolution::kMid:
      return "mid";
    case Resolution::kHi:
      return "hi";
  }
  return "lo";
}

Tessellation RegularTessellation(Resolution res) {
  const int n = RegularSide(res);
  return Grid(std::string("regular_") + ResolutionName(res), n, n, 0, false, 0);
}

Tessellation IrregularTessellation(Resolution res, uint64_t seed) {
  const int n = RegularSide(res);
  const int nu = static_cast<int>(std::lround(n * 1.13)) | 1;
  const int nv = static_cast<int>(std::lround(n * 1.07));
  return Grid(std::string("irregular_") + ResolutionName(res), nu, nv, 0.22,
              true, seed ^ 0x1EE7ull);
}

Tessellation ProductionTessellation(Resolution res, uint64_t seed) {
  const int n = RegularSide(res);
  const int nu = static_cast<int>(std::lround(n * 1.15)) | 1;
  const int nv = static_cast<int>(std::lround(n * 1.1));
  const std::vector<double> rows = GradedRows(nv);
  // Columns: denser over the middle of the face (mouth, eyes, nose).
  const std::vector<double> columns = GradedNodes(0, 1, nu, [](double u) {
    return 1 + 1.6 * std::exp(-std::pow((u - 0.5) / 0.22, 2));
  });
  std::vector<double> u_of(nu * nv), v_of(nu * nv);
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nu; ++i) {
      u_of[j * nu + i] = columns[i];
      v_of[j * nu + i] = rows[j];
    }
  }
  Rng rng(seed ^ 0x9E0D0C7ull);
  return Connect(std::string("production_") + ResolutionName(res), nu, nv, u_of,
                 v_of, FaceStyle::kQuadDominant, rng);
}

Mesh MakeMesh(const Tessellation& tess, const Positions& positions) {
  Mesh mesh;
  mesh.positions = positions;
  mesh.faces = tess.faces;
  mesh.uvs.resize(static_cast<int>(tess.samples.size()), 2);
  for (int i = 0; i < static_cast<int>(tess.samples.size()); ++i) {
    mesh.uvs(i, 0) = tess.samples[i].u;
    mesh.uvs(i, 1) = tess.samples[i].v;
  }
  mesh.uv_corners = tess.faces.corners;
  return mesh;
}

}  // namespace nfdt::synth
