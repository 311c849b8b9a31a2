#include <cmath>

#include "core/geometry/correspondence.h"
#include "core/geometry/deformation_transfer.h"
#include "core/geometry/delta_transfer.h"
#include "core/geometry/metrics.h"
#include "tests/geometry/test_meshes.h"
#include "tests/testing/status_matchers.h"

namespace nfdt {
namespace {

using ::nfdt::testing::BumpyGrid;
using ::nfdt::testing::RaiseBump;
using ::nfdt::testing::RotationXYZ;
using ::nfdt::testing::Sphere;
using ::nfdt::testing::StatusIs;
using ::testing::HasSubstr;

double MaxDiff(const Positions& a, const Positions& b) {
  return (a - b).rowwise().norm().maxCoeff();
}

// A target of the template's topology with another shape: stretched, bent.
Positions OtherIdentity(const Positions& p) {
  Positions out = p;
  for (int v = 0; v < p.rows(); ++v) {
    out(v, 0) = 1.1 * p(v, 0);
    out(v, 2) = 1.4 * p(v, 2) + 0.001 * p(v, 1) * p(v, 1);
  }
  return out;
}

TEST(DeltaTransferTest, AddsTheTemplateDisplacement) {
  const Mesh tmpl = BumpyGrid(8);
  const Positions target = OtherIdentity(tmpl.positions);
  const Positions frame = RaiseBump(tmpl.positions, 50, 50, 30, 8);
  ASSERT_OK_AND_ASSIGN(auto out,
                       DeltaTransfer(tmpl.positions, {frame}, target));
  ASSERT_EQ(out.size(), 1u);
  EXPECT_LT(MaxDiff(out[0], target + frame - tmpl.positions), 1e-12);
}

TEST(DeltaTransferTest, RejectsMismatchesAndNaN) {
  const Mesh tmpl = BumpyGrid(6);
  EXPECT_THAT(DeltaTransfer(tmpl.positions, {tmpl.positions},
                            tmpl.positions.topRows(10)),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("target neutral has 10 vertices")));
  Positions bad = tmpl.positions;
  bad(4, 2) = std::nan("");
  EXPECT_THAT(
      DeltaTransfer(tmpl.positions, {tmpl.positions, bad}, tmpl.positions),
      StatusIs(absl::StatusCode::kInvalidArgument,
               HasSubstr("template frame 1 vertex 4")));
}

TEST(DeltaTransferTest, CrossTopologyFollowsTheSurfaceDisplacement) {
  // Template coarse quads, target a finer triangle grid of the same surface
  // moved rigidly: the transferred bump must match the bump evaluated at the
  // target's own vertices (ground truth), rotated into the target's pose.
  const Mesh tmpl = BumpyGrid(25);
  Mesh target = BumpyGrid(37, 100.0, /*quads=*/false);
  const Eigen::Matrix3d r = RotationXYZ(0.0, 0.1, 0.05);
  const Positions original = target.positions;
  target.positions = original * r.transpose();
  ASSERT_OK_AND_ASSIGN(
      Correspondence c,
      ComputeCorrespondence(tmpl, target, CorrespondenceOptions()));
  const Positions frame = RaiseBump(tmpl.positions, 40, 55, 35, 10);
  ASSERT_OK_AND_ASSIGN(
      auto out, DeltaTransfer(c, tmpl.positions, {frame}, target.positions));
  const Positions truth =
      (RaiseBump(original, 40, 55, 35, 10) - original) * r.transpose() +
      target.positions;
  ASSERT_OK_AND_ASSIGN(Eigen::VectorXd err, PerVertexError(out[0], truth));
  EXPECT_LT(err.mean(), 0.1);
  EXPECT_LT(err.maxCoeff(), 0.6);
  EXPECT_TRUE(out[0].allFinite());
}

class DeformationTransferTest : public ::testing::Test {
 protected:
  Mesh tmpl_ = BumpyGrid(12);  // quads: triangulated internally
  Positions frame_ = RaiseBump(tmpl_.positions, 45, 60, 30, 9);
};

TEST_F(DeformationTransferTest, TargetEqualToTemplateReproducesTheFrame) {
  DeformationTransferSummary summary;
  ASSERT_OK_AND_ASSIGN(auto out,
                       DeformationTransfer(tmpl_, {frame_, tmpl_.positions},
                                           tmpl_.positions, {}, &summary));
  EXPECT_LT(MaxDiff(out[0], frame_), 1e-6);
  EXPECT_LT(MaxDiff(out[1], tmpl_.positions), 1e-6);
  EXPECT_EQ(summary.triangles, 2 * 11 * 11);
  EXPECT_EQ(summary.parts, 1);
  EXPECT_EQ(summary.degenerate_triangles, 0);
}

TEST_F(DeformationTransferTest, ClosedSurfaceReproducesTheFrame) {
  const Mesh sphere = Sphere(10, 14);
  Positions frame = sphere.positions;
  for (int v = 0; v < frame.rows(); ++v) {
    frame(v, 1) += 0.2 * frame(v, 0) * std::max(0.0, frame(v, 2)) / 80.0;
  }
  ASSERT_OK_AND_ASSIGN(auto out,
                       DeformationTransfer(sphere, {frame}, sphere.positions));
  EXPECT_LT(MaxDiff(out[0], frame), 1e-6);
}

TEST_F(DeformationTransferTest, RigidMotionOfTheTargetMovesTheResultRigidly) {
  const Positions target = OtherIdentity(tmpl_.positions);
  const Eigen::Matrix3d r = RotationXYZ(0.4, -0.3, 0.2);
  const Eigen::RowVector3d t(25, -40, 13);
  Positions moved = target * r.transpose();
  moved.rowwise() += t;
  ASSERT_OK_AND_ASSIGN(auto a, DeformationTransfer(tmpl_, {frame_}, target));
  ASSERT_OK_AND_ASSIGN(auto b, DeformationTransfer(tmpl_, {frame_}, moved));
  Positions expected = a[0] * r.transpose();
  expected.rowwise() += t;
  EXPECT_LT(MaxDiff(b[0], expected), 1e-6);
  // And the expression actually moved the target.
  EXPECT_GT(MaxDiff(a[0], target), 3.0);
}

// Checks out = target * A_target^T + c for one c (shape exactly affine) and
// the documented translation rule (all vertices move, so all are anchors).
void ExpectAffineTransfer(const Mesh& tmpl, const Positions& target,
                          const Eigen::Matrix3d& a,
                          const Eigen::RowVector3d& t) {
  Positions frame = tmpl.positions * a.transpose();
  frame.rowwise() += t;
  ASSERT_OK_AND_ASSIGN(auto solver,
                       DeformationTransferSolver::Create(tmpl, target, {}));
  ASSERT_OK_AND_ASSIGN(Positions out, solver->Solve(frame));
  const Eigen::Matrix3d r = solver->target_to_template_rotation();
  const Eigen::Matrix3d a_target = r.transpose() * a * r;
  for (int v = 1; v < target.rows(); ++v) {
    const Eigen::RowVector3d want =
        (target.row(v) - target.row(0)) * a_target.transpose();
    ASSERT_LT((out.row(v) - out.row(0) - want).norm(), 1e-6) << "vertex " << v;
  }
  const Eigen::RowVector3d mean_out = (out - target).colwise().mean();
  const Eigen::RowVector3d mean_tmpl =
      (frame - tmpl.positions).colwise().mean() * r;
  EXPECT_LT((mean_out - mean_tmpl).norm(), 1e-6);
}

TEST_F(DeformationTransferTest, SimilarityTemplateMotionTransfersExactly) {
  ExpectAffineTransfer(tmpl_, OtherIdentity(tmpl_.positions),
                       1.3 * RotationXYZ(0.2, -0.1, 0.3),
                       Eigen::RowVector3d(3, -2, 7));
}

TEST_F(DeformationTransferTest, AffineTemplateMotionTransfersExactly) {
  // Planar template and an in-plane reshaped target: any affine map,
  // shear and non-uniform scale included, transfers exactly.
  Mesh flat = tmpl_;
  flat.positions.col(2).setZero();
  Positions target = flat.positions;
  for (int v = 0; v < target.rows(); ++v) {
    target(v, 0) =
        1.3 * flat.positions(v, 0) + 0.002 * std::pow(flat.positions(v, 1), 2);
    target(v, 1) = 0.8 * flat.positions(v, 1);
  }
  Eigen::Matrix3d a;
  a << 1.2, 0.3, 0.1, -0.05, 0.9, 0.2, 0.1, 0.1, 1.1;
  ExpectAffineTransfer(flat, target, a, Eigen::RowVector3d(3, -2, 7));
}

TEST_F(DeformationTransferTest, StaticRegionStaysPut) {
  // The bump leaves most of the grid still: those vertices are anchors and
  // their mean displacement on the target is the template's, zero.
  const Positions target = OtherIdentity(tmpl_.positions);
  ASSERT_OK_AND_ASSIGN(auto out, DeformationTransfer(tmpl_, {frame_}, target));
  Eigen::RowVector3d sum = Eigen::RowVector3d::Zero();
  int n = 0;
  for (int v = 0; v < target.rows(); ++v) {
    if ((frame_.row(v) - tmpl_.positions.row(v)).norm() == 0) {
      sum += out[0].row(v) - target.row(v);
      ++n;
    }
  }
  ASSERT_GT(n, 10);
  EXPECT_LT((sum / n).norm(), 1e-6);
}

// The same energy, solved independently: per coordinate, a dense least-
// squares system over every free vertex and every triangle's fourth vertex
// (no elimination, no factor), the unmoved vertices substituted at the
// target's neutral, in the frame where the target is rigidly aligned to the
// template.
Positions DenseFixedVertexReference(const Mesh& tmpl, const Positions& target,
                                    const Positions& frame, double threshold) {
  auto edges = [](const Positions& p, int a, int b, int c) {
    const Eigen::Vector3d e1 = (p.row(b) - p.row(a)).transpose();
    const Eigen::Vector3d e2 = (p.row(c) - p.row(a)).transpose();
    const Eigen::Vector3d n = e1.cross(e2);
    Eigen::Matrix3d m;
    m << e1, e2, n / std::sqrt(n.norm());
    return m;
  };
  const Similarity fit =
      FitSimilarity(target, tmpl.positions, {}, /*with_scale=*/false).value();
  const Positions aligned = target * fit.rotation.transpose();
  const Triangles tris = Triangulate(tmpl.faces);
  const int nv = tmpl.num_vertices(), nt = static_cast<int>(tris.rows());
  std::vector<int> column(nv, -1);
  int free = 0;
  for (int v = 0; v < nv; ++v) {
    if ((frame.row(v) - tmpl.positions.row(v)).norm() > threshold)
      column[v] = free++;
  }
  Positions out = aligned;
  for (int i = 0; i < 3; ++i) {
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(3 * nt, free + nt);
    Eigen::VectorXd b = Eigen::VectorXd::Zero(3 * nt);
    for (int j = 0; j < nt; ++j) {
      const int c[3] = {tris(j, 0), tris(j, 1), tris(j, 2)};
      const Eigen::Matrix3d q =
          edges(frame, c[0], c[1], c[2]) *
          edges(tmpl.positions, c[0], c[1], c[2]).inverse();
      const Eigen::Matrix3d w_inv = edges(aligned, c[0], c[1], c[2]).inverse();
      for (int col = 0; col < 3; ++col) {
        const int row = 3 * j + col;
        b(row) = q(i, col);
        // Row i of [x2 - x1, x3 - x1, x4 - x1] W^-1, column `col`.
        const double coef[3] = {
            -(w_inv(0, col) + w_inv(1, col) + w_inv(2, col)), w_inv(0, col),
            w_inv(1, col)};
        for (int k = 0; k < 3; ++k) {
          if (column[c[k]] >= 0) {
            a(row, column[c[k]]) += coef[k];
          } else {
            b(row) -= coef[k] * aligned(c[k], i);
          }
        }
        a(row, free + j) += w_inv(2, col);  // the fourth vertex
      }
    }
    const Eigen::VectorXd x = a.colPivHouseholderQr().solve(b);
    for (int v = 0; v < nv; ++v) {
      if (column[v] >= 0) out(v, i) = x(column[v]);
    }
  }
  return out * fit.rotation;  // back to the target's frame
}

TEST_F(DeformationTransferTest, HeldVerticesMatchADenseLeastSquaresSolution) {
  const Mesh small = testing::BumpyGrid(7);
  const Positions frame = RaiseBump(small.positions, 40, 45, 35, 6);
  Positions target =
      OtherIdentity(small.positions) * RotationXYZ(0.2, -0.1, 0.15);
  const double threshold = 1e-3;
  ASSERT_OK_AND_ASSIGN(auto out, DeformationTransfer(small, {frame}, target));
  const Positions want =
      DenseFixedVertexReference(small, target, frame, threshold);
  int held = 0;
  for (int v = 0; v < small.num_vertices(); ++v) {
    if ((frame.row(v) - small.positions.row(v)).norm() <= threshold) {
      ++held;
      EXPECT_EQ(out[0].row(v), target.row(v)) << "held vertex " << v;
    }
  }
  ASSERT_GT(held, 5);
  ASSERT_LT(held, small.num_vertices() - 5);
  EXPECT_LT(MaxDiff(out[0], want), 1e-7);
  EXPECT_GT(MaxDiff(out[0], target), 1.0);  // the bump moved it
}

TEST_F(DeformationTransferTest, AnchorMeanPlacementRemainsAnOption) {
  // Sumner and Popovic's unconstrained solve places the part by the mean of
  // its unmoved vertices: their mean stays, but not each of them.
  const Positions target = OtherIdentity(tmpl_.positions);
  DeformationTransferOptions anchor;
  anchor.placement = DeformationTransferOptions::Placement::kAnchorMean;
  ASSERT_OK_AND_ASSIGN(auto mean_placed,
                       DeformationTransfer(tmpl_, {frame_}, target, anchor));
  ASSERT_OK_AND_ASSIGN(auto held, DeformationTransfer(tmpl_, {frame_}, target));
  double worst_anchor = 0, worst_held = 0;
  for (int v = 0; v < target.rows(); ++v) {
    if ((frame_.row(v) - tmpl_.positions.row(v)).norm() != 0) continue;
    worst_anchor =
        std::max(worst_anchor, (mean_placed[0].row(v) - target.row(v)).norm());
    worst_held = std::max(worst_held, (held[0].row(v) - target.row(v)).norm());
  }
  EXPECT_GT(worst_anchor, 1e-3);
  EXPECT_EQ(worst_held, 0);
}

TEST_F(DeformationTransferTest, SolveFramesMatchesSingleSolves) {
  const Positions target = OtherIdentity(tmpl_.positions);
  std::vector<Positions> frames;
  for (int k = 0; k < 5; ++k) {
    frames.push_back(RaiseBump(tmpl_.positions, 20 + 10 * k, 50, 25, 2.0 * k));
  }
  ASSERT_OK_AND_ASSIGN(auto solver,
                       DeformationTransferSolver::Create(tmpl_, target, {}));
  ASSERT_OK_AND_ASSIGN(auto all, solver->SolveFrames(frames));
  for (int k = 0; k < 5; ++k) {
    ASSERT_OK_AND_ASSIGN(Positions one, solver->Solve(frames[k]));
    EXPECT_LT(MaxDiff(one, all[k]), 1e-12);
  }
}

TEST_F(DeformationTransferTest, RejectsMismatchedCountsAndNaN) {
  EXPECT_THAT(
      DeformationTransferSolver::Create(tmpl_, tmpl_.positions.topRows(5), {}),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("same topology")));
  Positions nan_target = tmpl_.positions;
  nan_target(2, 0) = std::nan("");
  EXPECT_THAT(DeformationTransferSolver::Create(tmpl_, nan_target, {}),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("vertex 2 has a non-finite")));
  ASSERT_OK_AND_ASSIGN(auto solver, DeformationTransferSolver::Create(
                                        tmpl_, tmpl_.positions, {}));
  Positions nan_frame = frame_;
  nan_frame(7, 1) = std::nan("");
  EXPECT_THAT(
      solver->Solve(nan_frame),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("non-finite")));
  EXPECT_THAT(solver->SolveFrames({frame_, frame_.topRows(3)}),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("template frame 1 has 3 vertices")));
}

TEST_F(DeformationTransferTest, DegenerateTrianglesAreLeftOutNotNaN) {
  // Collapse one target quad to a point: its two triangles have zero area.
  Positions target = OtherIdentity(tmpl_.positions);
  const int a = 5 * 12 + 5;
  target.row(a + 1) = target.row(a);
  target.row(a + 12) = target.row(a);
  target.row(a + 13) = target.row(a);
  DeformationTransferSummary summary;
  ASSERT_OK_AND_ASSIGN(
      auto out, DeformationTransfer(tmpl_, {frame_}, target, {}, &summary));
  EXPECT_GE(summary.degenerate_triangles, 2);
  EXPECT_TRUE(out[0].allFinite());
  EXPECT_EQ(summary.unconstrained_vertices, 0);
}

TEST_F(DeformationTransferTest, DisconnectedPartsEachReproduceTheFrame) {
  // Two grids in one mesh, far apart: one translation per part.
  Mesh two = tmpl_;
  const int n = tmpl_.num_vertices();
  two.positions.conservativeResize(2 * n, 3);
  two.positions.bottomRows(n) = tmpl_.positions;
  two.positions.bottomRows(n).col(0).array() += 300;
  for (int f = 0; f < tmpl_.num_faces(); ++f) {
    std::vector<int32_t> face(tmpl_.faces.face(f), tmpl_.faces.face(f) + 4);
    for (int32_t& v : face) v += n;
    two.faces.Add(face.data(), 4);
  }
  // Plus one unreferenced vertex: it follows delta transfer.
  two.positions.conservativeResize(2 * n + 1, 3);
  two.positions.row(2 * n) << -50, -50, -50;
  Positions frame = two.positions;
  frame.topRows(n) = frame_;
  frame.middleRows(n, n) =
      RaiseBump(two.positions.middleRows(n, n), 345, 50, 30, -6);
  frame.row(2 * n) += Eigen::RowVector3d(1, 2, 3);
  DeformationTransferSummary summary;
  ASSERT_OK_AND_ASSIGN(
      auto out, DeformationTransfer(two, {frame}, two.positions, {}, &summary));
  EXPECT_EQ(summary.parts, 2);
  EXPECT_EQ(summary.unconstrained_vertices, 1);
  EXPECT_LT(MaxDiff(out[0], frame), 1e-6);
}

TEST_F(DeformationTransferTest, NonManifoldEdgeIsHandled) {
  // A fin: a third triangle on an interior edge of the grid.
  Mesh fin = tmpl_;
  const int n = fin.num_vertices();
  fin.positions.conservativeResize(n + 1, 3);
  const int a = 3 * 12 + 3, b = a + 1;
  fin.positions.row(n) = 0.5 * (fin.positions.row(a) + fin.positions.row(b)) +
                         Eigen::RowVector3d(0, 0, 8);
  fin.faces.Add({a, b, n});
  Positions frame = RaiseBump(fin.positions, 45, 60, 30, 9);
  ASSERT_OK_AND_ASSIGN(auto out,
                       DeformationTransfer(fin, {frame}, fin.positions));
  EXPECT_LT(MaxDiff(out[0], frame), 1e-6);
}

TEST(MetricsTest, StatisticsOverAllVertexFrames) {
  Positions a = Positions::Zero(4, 3), b = Positions::Zero(4, 3);
  b.col(0) << 1, 2, 3, 4;  // errors 1, 2, 3, 4
  Positions c = Positions::Zero(2, 3), d = Positions::Zero(2, 3);
  d.col(1) << 10, 0;  // errors 10, 0
  ASSERT_OK_AND_ASSIGN(auto e1, PerFrameErrors({a}, {b}));
  ASSERT_OK_AND_ASSIGN(auto e2, PerFrameErrors({c}, {d}));
  const ErrorStats s = SummarizeErrors({e1[0], e2[0]});
  EXPECT_EQ(s.samples, 6);
  EXPECT_EQ(s.frames, 2);
  EXPECT_DOUBLE_EQ(s.mean_mm, 20.0 / 6);
  EXPECT_DOUBLE_EQ(s.median_mm, 2.5);
  EXPECT_DOUBLE_EQ(s.max_mm, 10);
  double var = 0;
  for (double v : {1.0, 2.0, 3.0, 4.0, 10.0, 0.0})
    var += std::pow(v - 20.0 / 6, 2);
  EXPECT_NEAR(s.std_mm, std::sqrt(var / 6), 1e-12);
  EXPECT_EQ(FrameMeans({e1[0], e2[0]}), (std::vector<double>{2.5, 5.0}));
}

TEST(MetricsTest, RejectsMismatchAndNaN) {
  Positions a = Positions::Zero(3, 3);
  EXPECT_THAT(
      PerFrameErrors({a}, {a, a}),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("frames")));
  Positions nan = a;
  nan(1, 1) = std::nan("");
  EXPECT_THAT(
      PerFrameErrors({a, a}, {a, nan}),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("frame 1")));
  EXPECT_THAT(PerVertexError(a, a.topRows(2)),
              StatusIs(absl::StatusCode::kInvalidArgument));
}

}  // namespace
}  // namespace nfdt
