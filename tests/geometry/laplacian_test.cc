#include "core/geometry/laplacian.h"

#include <cmath>

#include "gtest/gtest.h"
#include "tests/testing/status_matchers.h"

namespace nfdt {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A flat plate of width x height mm in the z = 0 plane, vertices every
// `spacing` mm, two triangles per square.
struct Plate {
  Positions positions;
  Triangles triangles;
};
Plate MakePlate(double width, double height, double spacing) {
  const int nx = static_cast<int>(std::lround(width / spacing)) + 1;
  const int ny = static_cast<int>(std::lround(height / spacing)) + 1;
  Plate p;
  p.positions.resize(nx * ny, 3);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      p.positions.row(j * nx + i) << i * spacing, j * spacing, 0;
  p.triangles.resize(2 * (nx - 1) * (ny - 1), 3);
  int t = 0;
  for (int j = 0; j + 1 < ny; ++j)
    for (int i = 0; i + 1 < nx; ++i) {
      const int a = j * nx + i, b = a + 1, c = a + nx, d = c + 1;
      p.triangles.row(t++) << a, b, d;
      p.triangles.row(t++) << a, d, c;
    }
  return p;
}

// cos(m pi x / width): a field the plate's free edges keep the shape of.
Eigen::MatrixXd Wave(const Plate& p, double width, int m) {
  Eigen::MatrixXd f(p.positions.rows(), 1);
  for (Eigen::Index v = 0; v < f.rows(); ++v)
    f(v, 0) = std::cos(m * kPi * p.positions(v, 0) / width);
  return f;
}

// The factor a smoothed wave keeps (least squares against the wave).
double Kept(const Eigen::MatrixXd& smoothed, const Eigen::MatrixXd& wave) {
  return smoothed.col(0).dot(wave.col(0)) / wave.col(0).squaredNorm();
}

TEST(SurfaceSmootherTest, KeepsLongWavesDampsShortOnesWhateverTheDensity) {
  const double width = 60, height = 20, sigma = 8;
  double kept_long[2], kept_short[2];
  const double spacing[2] = {2, 1};
  for (int d = 0; d < 2; ++d) {
    const Plate plate = MakePlate(width, height, spacing[d]);
    ASSERT_OK_AND_ASSIGN(
        const SurfaceSmoother s,
        SurfaceSmoother::Build(plate.positions, plate.triangles, sigma));
    EXPECT_EQ(s.num_vertices(), plate.positions.rows());
    EXPECT_GT(s.bytes(), 0u);
    for (int m : {1, 10}) {
      const Eigen::MatrixXd wave = Wave(plate, width, m);
      Eigen::MatrixXd f = wave;
      ASSERT_OK(s.Apply(&f));
      (m == 1 ? kept_long : kept_short)[d] = Kept(f, wave);
      // A wave stays that wave, up to the plate's edges (lumped areas).
      EXPECT_LT((f - Kept(f, wave) * wave).cwiseAbs().maxCoeff(), 0.02) << m;
    }
  }
  // One implicit heat step keeps 1 / (1 + sigma^2 k^2 / 2) of a wave of
  // wavenumber k: 0.919 at a 120 mm wavelength, 0.102 at 12 mm (a little
  // more on the coarse plate, 3 mm a sample: 0.111).
  const double k_long = kPi / width, k_short = 10 * kPi / width;
  for (int d = 0; d < 2; ++d) {
    EXPECT_NEAR(kept_long[d], 1 / (1 + 0.5 * sigma * sigma * k_long * k_long),
                0.005);
    EXPECT_NEAR(kept_short[d],
                1 / (1 + 0.5 * sigma * sigma * k_short * k_short), 0.012);
  }
  EXPECT_NEAR(kept_long[0], kept_long[1], 0.002);
  EXPECT_NEAR(kept_short[0], kept_short[1], 0.01);
}

TEST(SurfaceSmootherTest, AConstantStaysAndALooseVertexKeepsItsValue) {
  Plate plate = MakePlate(10, 10, 1);
  const Eigen::Index loose = plate.positions.rows();
  plate.positions.conservativeResize(loose + 1, 3);
  plate.positions.row(loose) << 50, 50, 50;
  ASSERT_OK_AND_ASSIGN(
      const SurfaceSmoother s,
      SurfaceSmoother::Build(plate.positions, plate.triangles, 3));
  Eigen::MatrixXd f = Eigen::MatrixXd::Constant(loose + 1, 2, 2.5);
  f(loose, 0) = -7;
  f(loose, 1) = 11;
  ASSERT_OK(s.Apply(&f));
  EXPECT_LT((f.topRows(loose).array() - 2.5).abs().maxCoeff(), 1e-9);
  EXPECT_DOUBLE_EQ(f(loose, 0), -7);
  EXPECT_DOUBLE_EQ(f(loose, 1), 11);
}

TEST(SurfaceSmootherTest, RefusesABadWidthAnIndexOutOfRangeAndAWrongField) {
  const Plate plate = MakePlate(4, 4, 1);
  for (double sigma : {0.0, -1.0, std::nan(""), double{INFINITY}}) {
    EXPECT_THAT(SurfaceSmoother::Build(plate.positions, plate.triangles, sigma)
                    .status(),
                testing::StatusIs(absl::StatusCode::kInvalidArgument,
                                  ::testing::HasSubstr("sigma")));
  }
  Triangles bad = plate.triangles;
  bad(3, 1) = static_cast<int>(plate.positions.rows());
  EXPECT_THAT(SurfaceSmoother::Build(plate.positions, bad, 2).status(),
              testing::StatusIs(absl::StatusCode::kInvalidArgument,
                                ::testing::HasSubstr("triangle 3")));
  ASSERT_OK_AND_ASSIGN(
      const SurfaceSmoother s,
      SurfaceSmoother::Build(plate.positions, plate.triangles, 2));
  Eigen::MatrixXd wrong(plate.positions.rows() - 1, 3);
  EXPECT_THAT(s.Apply(&wrong),
              testing::StatusIs(absl::StatusCode::kInvalidArgument,
                                ::testing::HasSubstr("rows")));
  Eigen::MatrixXd any(5, 3);
  EXPECT_OK(SurfaceSmoother().Apply(&any));  // empty: changes nothing
}

}  // namespace
}  // namespace nfdt
