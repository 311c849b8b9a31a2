#include "core/geometry/motion_extension.h"

#include <cmath>
#include <vector>

#include "Eigen/Geometry"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/geometry/test_meshes.h"
#include "tests/testing/status_matchers.h"

namespace nfdt {
namespace {

using ::testing::HasSubstr;

// A flat strip of nx by ny vertices, 1 mm apart (quads).
Mesh Strip(int nx, int ny) {
  Mesh m;
  m.positions.resize(nx * ny, 3);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) m.positions.row(j * nx + i) << i, j, 0;
  for (int j = 0; j + 1 < ny; ++j)
    for (int i = 0; i + 1 < nx; ++i)
      m.faces.Add(
          {j * nx + i, j * nx + i + 1, (j + 1) * nx + i + 1, (j + 1) * nx + i});
  return m;
}

// Columns [0, known_end) known, [still_begin, nx) still, the rest free.
std::vector<ExtensionRole> StripRoles(int nx, int ny, int known_end,
                                      int still_begin) {
  std::vector<ExtensionRole> roles(nx * ny);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      roles[j * nx + i] = i < known_end      ? ExtensionRole::kKnown
                          : i >= still_begin ? ExtensionRole::kStill
                                             : ExtensionRole::kFree;
    }
  }
  return roles;
}

// Whatever the free vertices' start values, a motion that is the same at
// every known vertex is taken by every free one (the field of least bending
// is the rigid translation), and the known rows are untouched.
TEST(MotionExtensionTest, CarriesATranslationUnchanged) {
  const Mesh grid = testing::BumpyGrid(15);
  std::vector<ExtensionRole> roles(grid.num_vertices(), ExtensionRole::kKnown);
  for (int j = 4; j < 11; ++j)
    for (int i = 3; i < 12; ++i) roles[j * 15 + i] = ExtensionRole::kFree;
  ASSERT_OK_AND_ASSIGN(
      MotionExtension e,
      MotionExtension::Build(grid.positions, grid.faces, roles));
  EXPECT_EQ(e.free_vertices().size(), 63u);
  EXPECT_EQ(e.still_islands(), 0);
  Positions d(grid.num_vertices(), 3);
  for (int v = 0; v < grid.num_vertices(); ++v)
    d.row(v) = roles[v] == ExtensionRole::kKnown
                   ? Eigen::RowVector3d(1.5, -2.0, 0.25)
                   : Eigen::RowVector3d(99, 99, 99);
  ASSERT_OK(e.Apply(&d));
  for (int v = 0; v < grid.num_vertices(); ++v)
    EXPECT_LT((d.row(v) - Eigen::RowVector3d(1.5, -2.0, 0.25)).norm(), 1e-9)
        << v;
}

// Between a moving and a still region the motion falls as the least-bending
// curve between two flat ends does (1 - 3t^2 + 2t^3): it leaves the known
// vertices with their slope (flat), passes half-way in the middle and
// arrives flat at the still ones. A fade (or a harmonic extension) would
// leave with a kink: the first free column would already be 1/27 lower.
TEST(MotionExtensionTest, LeavesTheMovingRegionWithoutAKinkAndDiesOut) {
  const int nx = 46, ny = 5;
  const Mesh strip = Strip(nx, ny);
  ASSERT_OK_AND_ASSIGN(MotionExtension e,
                       MotionExtension::Build(strip.positions, strip.faces,
                                              StripRoles(nx, ny, 10, 36)));
  Positions d = Positions::Zero(nx * ny, 3);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < 10; ++i) d.row(j * nx + i) << 0, 0, 1;
  for (int j = 0; j < ny; ++j)
    for (int i = 36; i < nx; ++i) d.row(j * nx + i) << 0, 0, 7;  // zeroed
  ASSERT_OK(e.Apply(&d));
  const int mid = 2 * nx;
  for (int i = 36; i < nx; ++i) EXPECT_EQ(d(mid + i, 2), 0.0) << i;
  for (int i = 10; i < 36; ++i) {
    EXPECT_LT(d(mid + i, 2), d(mid + i - 1, 2)) << "column " << i;
    EXPECT_GT(d(mid + i, 2), 0.0) << i;
    EXPECT_LT(std::abs(d(mid + i, 0)) + std::abs(d(mid + i, 1)), 1e-12);
  }
  EXPECT_GT(d(mid + 10, 2), 0.985);  // a linear fall would give 0.963
  EXPECT_LT(d(mid + 35, 2), 0.015);
  // Half-way between column 9 (the last moving) and 36 (the first still).
  EXPECT_NEAR(0.5 * (d(mid + 22, 2) + d(mid + 23, 2)), 0.5, 0.03);
  for (int i = 10; i < 36; ++i) {  // the same along the strip's width
    for (int j = 0; j < ny; ++j)
      EXPECT_NEAR(d(j * nx + i, 2), d(mid + i, 2), 0.02) << i << "," << j;
  }
}

// The extension depends on the shape of the surface, not on its units or
// where it stands.
TEST(MotionExtensionTest, IsTheSameInAnyUnitsAndPlacement) {
  const Mesh grid = testing::BumpyGrid(13);
  // Rows 0-2 known, 3-9 free, 10-12 still.
  std::vector<ExtensionRole> roles(13 * 3, ExtensionRole::kKnown);
  roles.resize(13 * 10, ExtensionRole::kFree);
  roles.resize(13 * 13, ExtensionRole::kStill);
  Positions d0 = Positions::Zero(grid.num_vertices(), 3);
  for (int v = 0; v < 13 * 3; ++v)
    d0.row(v) << std::sin(0.3 * v), 1.0, 0.1 * (v % 13);
  ASSERT_OK_AND_ASSIGN(
      MotionExtension a,
      MotionExtension::Build(grid.positions, grid.faces, roles));
  Positions da = d0;
  ASSERT_OK(a.Apply(&da));
  const Eigen::Matrix3d turn = testing::RotationXYZ(0.4, -1.1, 2.0);
  const Positions moved = (0.1 * grid.positions * turn.transpose()).rowwise() +
                          Eigen::RowVector3d(-30, 12, 800);
  ASSERT_OK_AND_ASSIGN(MotionExtension b,
                       MotionExtension::Build(moved, grid.faces, roles));
  Positions db = d0;
  ASSERT_OK(b.Apply(&db));
  EXPECT_LT((da - db).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_GT(da.block(13 * 5, 0, 13, 3).cwiseAbs().maxCoeff(), 0.05);
}

// A free piece with nothing known or still around it has nothing to follow
// and is held still; vertices outside are left alone.
TEST(MotionExtensionTest, HoldsStillAPieceWithNothingToFollow) {
  Mesh two = testing::BumpyGrid(6);
  const Mesh other = testing::BumpyGrid(4);
  const int offset = two.num_vertices();
  two.positions.conservativeResize(offset + other.num_vertices(), 3);
  two.positions.bottomRows(other.num_vertices()) = other.positions;
  for (int f = 0; f < other.faces.num_faces(); ++f) {
    const int32_t* face = other.faces.face(f);
    two.faces.Add({face[0] + offset, face[1] + offset, face[2] + offset,
                   face[3] + offset});
  }
  std::vector<ExtensionRole> roles(two.num_vertices(), ExtensionRole::kFree);
  for (int v = 0; v < 6; ++v) roles[v] = ExtensionRole::kKnown;
  roles[offset] = ExtensionRole::kOutside;
  ASSERT_OK_AND_ASSIGN(MotionExtension e,
                       MotionExtension::Build(two.positions, two.faces, roles));
  EXPECT_EQ(e.still_islands(), 1);
  EXPECT_EQ(e.free_vertices().size(), 30u);
  EXPECT_EQ(e.still_vertices().size(), 15u);
  Positions d = Positions::Constant(two.num_vertices(), 3, 2.0);
  ASSERT_OK(e.Apply(&d));
  EXPECT_LT((d.topRows(offset).array() - 2.0).abs().maxCoeff(), 1e-9);
  EXPECT_EQ(d.row(offset), Eigen::RowVector3d(2, 2, 2));  // outside
  for (int v = offset + 1; v < two.num_vertices(); ++v)
    EXPECT_EQ(d.row(v).norm(), 0.0) << v;
}

TEST(MotionExtensionTest, RefusesMismatchedInput) {
  const Mesh grid = testing::BumpyGrid(5);
  std::vector<ExtensionRole> roles(grid.num_vertices(), ExtensionRole::kKnown);
  EXPECT_THAT(MotionExtension::Build(grid.positions, grid.faces,
                                     std::vector<ExtensionRole>(3))
                  .status()
                  .message(),
              HasSubstr("3 roles for 25 vertices"));
  Mesh bad = grid;
  bad.faces.Add({0, 1, 40});
  EXPECT_THAT(MotionExtension::Build(bad.positions, bad.faces, roles)
                  .status()
                  .message(),
              HasSubstr("corner 40 out of range"));
  roles[12] = ExtensionRole::kFree;
  ASSERT_OK_AND_ASSIGN(
      MotionExtension e,
      MotionExtension::Build(grid.positions, grid.faces, roles));
  Positions wrong(24, 3);
  EXPECT_EQ(e.Apply(&wrong).code(), absl::StatusCode::kInvalidArgument);
}

// Built on a piece of a larger mesh (a head region inside a body), then
// renumbered into it: the same values land on the mapped rows.
TEST(MotionExtensionTest, RenumberedIntoALargerMesh) {
  const Mesh grid = testing::BumpyGrid(9);
  const int n = grid.num_vertices();
  std::vector<ExtensionRole> roles(n, ExtensionRole::kFree);
  for (int v = 0; v < 18; ++v) roles[v] = ExtensionRole::kKnown;
  for (int v = n - 9; v < n; ++v) roles[v] = ExtensionRole::kStill;
  ASSERT_OK_AND_ASSIGN(
      MotionExtension e,
      MotionExtension::Build(grid.positions, grid.faces, roles));
  Positions local = Positions::Zero(n, 3);
  for (int v = 0; v < 18; ++v) local.row(v) << 0, -3, 0.1 * v;
  std::vector<int> index(n);
  for (int v = 0; v < n; ++v) index[v] = 2 * v + 1;
  const MotionExtension there = e.Renumbered(index, 2 * n + 1);
  Positions whole = Positions::Constant(2 * n + 1, 3, 5.0);
  for (int v = 0; v < 18; ++v) whole.row(index[v]) = local.row(v);
  ASSERT_OK(e.Apply(&local));
  ASSERT_OK(there.Apply(&whole));
  for (int v = 0; v < n; ++v)
    EXPECT_LT((whole.row(index[v]) - local.row(v)).norm(), 1e-12) << v;
  for (int v = 0; v < 2 * n + 1; v += 2)
    EXPECT_EQ(whole.row(v), Eigen::RowVector3d(5, 5, 5));
}

}  // namespace
}  // namespace nfdt
