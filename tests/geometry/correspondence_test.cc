#include "core/geometry/correspondence.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "core/geometry/aabb_tree.h"
#include "tests/geometry/shared_heads.h"
#include "tests/geometry/test_meshes.h"
#include "tests/testing/status_matchers.h"
#include "tests/testing/test_meshes.h"

namespace nfdt {
namespace {

using ::nfdt::testing::AppendPart;
using ::nfdt::testing::BumpyGrid;
using ::nfdt::testing::RotationXYZ;
using ::nfdt::testing::SlitGrid;
using ::nfdt::testing::Sphere;
using ::nfdt::testing::StatusIs;
using ::testing::HasSubstr;

TEST(ClosestPointOnTriangleTest, RegionsOfTheTriangle) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  Eigen::Vector3d w;
  // Above the face: projects straight down.
  Eigen::Vector3d q = ClosestPointOnTriangle({0.2, 0.3, 5}, a, b, c, &w);
  EXPECT_TRUE(q.isApprox(Eigen::Vector3d(0.2, 0.3, 0)));
  EXPECT_NEAR(w.sum(), 1, 1e-12);
  EXPECT_TRUE((w[0] * a + w[1] * b + w[2] * c).isApprox(q));
  // Beyond vertex b.
  q = ClosestPointOnTriangle({3, -1, 0}, a, b, c, &w);
  EXPECT_TRUE(q.isApprox(b));
  EXPECT_EQ(w, Eigen::Vector3d(0, 1, 0));
  // Beyond edge bc.
  q = ClosestPointOnTriangle({1, 1, 0}, a, b, c, &w);
  EXPECT_TRUE(q.isApprox(Eigen::Vector3d(0.5, 0.5, 0)));
  // Degenerate triangle (all corners on a line) still gives a point on it.
  q = ClosestPointOnTriangle({0.5, 1, 0}, a, b, Eigen::Vector3d(2, 0, 0), &w);
  EXPECT_NEAR(q.y(), 0, 1e-12);
  EXPECT_TRUE(q.allFinite());
}

TEST(TriangleAabbTreeTest, MatchesBruteForce) {
  const Mesh sphere = Sphere(12, 16);
  const Triangles tris = Triangulate(sphere.faces);
  TriangleAabbTree tree;
  tree.Build(sphere.positions, tris);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-120, 120);
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    double best = 1e300;
    for (int t = 0; t < tris.rows(); ++t) {
      Eigen::Vector3d w;
      const Eigen::Vector3d q = ClosestPointOnTriangle(
          p, sphere.positions.row(tris(t, 0)).transpose(),
          sphere.positions.row(tris(t, 1)).transpose(),
          sphere.positions.row(tris(t, 2)).transpose(), &w);
      best = std::min(best, (q - p).squaredNorm());
    }
    const TriangleAabbTree::Hit hit = tree.Closest(p);
    ASSERT_GE(hit.triangle, 0);
    EXPECT_NEAR(hit.squared_distance, best, 1e-9 * (1 + best));
  }
}

TEST(FitSimilarityTest, RecoversAKnownSimilarity) {
  const Mesh grid = BumpyGrid(6);
  Similarity truth;
  truth.scale = 1.7;
  truth.rotation = RotationXYZ(0.3, -0.2, 0.5);
  truth.translation << 10, -20, 5;
  ASSERT_OK_AND_ASSIGN(
      Similarity fit,
      FitSimilarity(grid.positions, truth.Apply(grid.positions)));
  EXPECT_NEAR(fit.scale, 1.7, 1e-10);
  EXPECT_TRUE(fit.rotation.isApprox(truth.rotation, 1e-10));
  EXPECT_TRUE(fit.translation.isApprox(truth.translation, 1e-10));
  // Inverse undoes it.
  const Positions back = fit.Inverse().Apply(fit.Apply(grid.positions));
  EXPECT_LT((back - grid.positions).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(FitSimilarityTest, RejectsDegenerateInput) {
  Positions line(4, 3);
  line << 0, 0, 0, 1, 0, 0, 2, 0, 0, 3, 0, 0;
  EXPECT_THAT(
      FitSimilarity(line, line),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("collinear")));
  EXPECT_THAT(FitSimilarity(line, line.topRows(3)),
              StatusIs(absl::StatusCode::kInvalidArgument));
}

TEST(AlignToTemplateTest, UndoesASimilarityOfTheSameSurface) {
  const Mesh tmpl = BumpyGrid(15);
  Similarity moved;
  moved.scale = 0.8;
  moved.rotation = RotationXYZ(0.1, 0.15, -0.1);
  moved.translation << 30, 12, -40;
  const Positions target = moved.Apply(tmpl.positions);
  AlignmentSummary summary;
  ASSERT_OK_AND_ASSIGN(
      Alignment a,
      AlignToTemplate(tmpl.positions, Triangulate(tmpl.faces), target,
                      Triangulate(tmpl.faces), AlignmentOptions(), &summary));
  const Positions aligned = a.target_to_template.Apply(target);
  EXPECT_LT((aligned - tmpl.positions).rowwise().norm().maxCoeff(), 0.05)
      << summary.BriefReport();
  EXPECT_LT(summary.final_rms_mm, summary.initial_rms_mm);
}

TEST(CorrespondenceTest, SameMeshMapsEveryVertexOntoItself) {
  const Mesh tmpl = BumpyGrid(9);
  ASSERT_OK_AND_ASSIGN(
      Correspondence c,
      ComputeCorrespondence(tmpl, tmpl, CorrespondenceOptions()));
  ASSERT_EQ(c.num_target_vertices(), tmpl.num_vertices());
  ASSERT_OK_AND_ASSIGN(Positions p, c.InterpolatePositions(tmpl.positions));
  EXPECT_LT((p - tmpl.positions).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT(c.distance_mm.maxCoeff(), 1e-6);
}

TEST(CorrespondenceTest, OtherTessellationInterpolatesSmoothFields) {
  // Template: coarse quads; target: a finer triangle grid of the same
  // surface, moved rigidly and scaled. A linear field of the template's
  // positions, carried over, must match the field at the target's points.
  const Mesh tmpl = BumpyGrid(21);
  Mesh target = BumpyGrid(33, 100.0, /*quads=*/false);
  Similarity pose;
  pose.scale = 1.2;
  pose.rotation = RotationXYZ(0.05, -0.08, 0.04);
  pose.translation << 5, -3, 8;
  const Positions original = target.positions;
  target.positions = pose.Apply(original);
  CorrespondenceSummary summary;
  ASSERT_OK_AND_ASSIGN(
      Correspondence c,
      ComputeCorrespondence(tmpl, target, CorrespondenceOptions(), &summary));
  EXPECT_LT(summary.mean_distance_mm, 0.2) << summary.BriefReport();
  Eigen::MatrixXd field(tmpl.num_vertices(), 2);
  field.col(0) = tmpl.positions.col(0) * 0.5 + tmpl.positions.col(2);
  field.col(1) = tmpl.positions.col(1) - tmpl.positions.col(0);
  ASSERT_OK_AND_ASSIGN(Eigen::MatrixXd carried, c.Interpolate(field));
  Eigen::MatrixXd expected(target.num_vertices(), 2);
  expected.col(0) = original.col(0) * 0.5 + original.col(2);
  expected.col(1) = original.col(1) - original.col(0);
  EXPECT_LT((carried - expected).cwiseAbs().maxCoeff(), 0.5);
  EXPECT_LT((carried - expected).cwiseAbs().mean(), 0.1);

  // The sparse matrix, float and raw-buffer forms agree.
  const Eigen::MatrixXd via_matrix = c.InterpolationMatrix() * field;
  EXPECT_LT((via_matrix - carried).cwiseAbs().maxCoeff(), 1e-9);
  ASSERT_OK_AND_ASSIGN(Eigen::MatrixXf carried_f,
                       c.Interpolate(Eigen::MatrixXf(field.cast<float>())));
  EXPECT_LT((carried_f.cast<double>() - carried).cwiseAbs().maxCoeff(), 1e-3);
  for (int i = 0; i < c.num_target_vertices(); ++i) {
    EXPECT_NEAR(c.barycentric.row(i).sum(), 1.0, 1e-9);
    EXPECT_GE(c.barycentric.row(i).minCoeff(), -1e-12);
  }
}

// A jaw on a SlitGrid: the lower side moves down and forward, most at the
// middle of the slit, fading below it and to nothing at the slit's ends; the
// upper side stays. #V by 3 mm, from each vertex's (u, v) on the grid.
Positions JawMotion(const Eigen::MatrixX2d& uv,
                    const std::vector<bool>& lower) {
  Positions d = Positions::Zero(uv.rows(), 3);
  for (int v = 0; v < uv.rows(); ++v) {
    if (!lower[v]) continue;
    const double across =
        std::max(0.0, 1 - std::pow((uv(v, 0) - 0.5) / 0.2, 2));
    const double fall = std::exp(-std::pow((0.5 - uv(v, 1)) / 0.25, 2));
    d.row(v) << 0, -6 * across * fall, 2 * across * fall;
  }
  return d;
}

// Delta transfer of the jaw through the correspondence against the jaw of
// the target's own grid positions: per-vertex errors (mm).
Eigen::VectorXd JawErrors(const Mesh& tmpl, const Eigen::MatrixX2d& tmpl_uv,
                          const std::vector<bool>& tmpl_lower,
                          const Mesh& target, const Eigen::MatrixX2d& target_uv,
                          const std::vector<bool>& target_lower,
                          const CorrespondenceOptions& options) {
  absl::StatusOr<Correspondence> c =
      ComputeCorrespondence(tmpl, target, options);
  EXPECT_TRUE(c.ok()) << c.status();
  if (!c.ok()) return {};
  absl::StatusOr<Positions> carried =
      c->InterpolatePositions(JawMotion(tmpl_uv, tmpl_lower));
  EXPECT_TRUE(carried.ok());
  return (*carried - JawMotion(target_uv, target_lower)).rowwise().norm();
}

// Closed lips (the two sides of the slit coincide at rest): every target
// vertex on the slit is as close to the template's upper lip as to its lower
// one. Each must follow its own side, or the jaw drags the upper lip down.
// A studio asset around the template's face: the same surface carrying on
// 30 mm past the template's edge (a head going on to the ears and neck), an
// eyeball behind it, a back-of-head shell, all in centimetres and turned as
// a DCC might deliver it. The face must map as the bare surface does; what
// the template lacks must not move.
TEST(CorrespondenceTest, AStudioHeadInCentimetresMapsItsFaceAndLeavesTheRest) {
  const Mesh tmpl = BumpyGrid(21);
  Mesh head = BumpyGrid(41, 100.0, /*quads=*/false, -30, 130);
  const int face_vertices = head.num_vertices();
  Mesh eyeball = Sphere(8, 12, 6.0);
  eyeball.positions.rowwise() += Eigen::RowVector3d(50, 60, -12);
  const int eyeball_begin = head.num_vertices();
  AppendPart(eyeball, &head);
  Mesh shell = Sphere(10, 16, 80.0);
  shell.positions.rowwise() += Eigen::RowVector3d(50, 50, -110);
  AppendPart(shell, &head);
  const Positions original = head.positions;  // mm, template frame
  Similarity pose;                            // mm -> the delivered centimetres
  pose.scale = 0.1;
  pose.rotation = RotationXYZ(0.12, -0.15, 0.06);
  pose.translation << 3, -2, 5;
  head.positions = pose.Apply(original);

  CorrespondenceSummary summary;
  // The head goes on 30 mm past the template: a fade to zero at 15 mm (the
  // default is wider) leaves a band of it still.
  CorrespondenceOptions options;
  options.zero_coverage_mm = 15.0;
  ASSERT_OK_AND_ASSIGN(Correspondence c,
                       ComputeCorrespondence(tmpl, head, options, &summary));
  std::printf("%s\n", summary.BriefReport().c_str());
  EXPECT_EQ(c.target_unit_mm, kCentimetre);
  EXPECT_EQ(summary.parts, 3);
  EXPECT_EQ(summary.parts_covered, 1);
  // The placement undoes the pose (the face is the template's own size; ICP
  // stops within about 0.1% of scale, 0.1 mm at 100 mm from the centre).
  EXPECT_LT((c.placement.Apply(head.positions) - original)
                .topRows(face_vertices)
                .rowwise()
                .norm()
                .maxCoeff(),
            0.2);

  Eigen::MatrixXd field(tmpl.num_vertices(), 2);
  field.col(0) = tmpl.positions.col(0) * 0.5 + tmpl.positions.col(2);
  field.col(1) = tmpl.positions.col(1) - tmpl.positions.col(0);
  ASSERT_OK_AND_ASSIGN(Eigen::MatrixXd carried, c.Interpolate(field));
  int inside = 0, outside = 0;
  for (int i = 0; i < head.num_vertices(); ++i) {
    const double x = original(i, 0), y = original(i, 1);
    const double beyond = std::max({-x, x - 100, -y, y - 100, 0.0});
    if (i >= face_vertices) {
      EXPECT_EQ(c.coverage[i], 0.0)
          << "vertex " << i << " of "
          << (i >= eyeball_begin + eyeball.num_vertices() ? "the shell"
                                                          : "the eyeball");
    } else if (beyond == 0) {
      ++inside;
      EXPECT_EQ(c.coverage[i], 1.0) << "face vertex " << i;
      EXPECT_NEAR(carried(i, 0), 0.5 * x + original(i, 2), 0.5);
      EXPECT_NEAR(carried(i, 1), y - x, 0.5);
    } else if (beyond > options.zero_coverage_mm + 0.5) {
      ++outside;
      EXPECT_EQ(c.coverage[i], 0.0)
          << "vertex " << i << ", " << beyond << " mm past the template";
    }
  }
  EXPECT_GT(inside, 500);
  EXPECT_GT(outside, 500);

  // A template-frame displacement comes back in the delivered frame and
  // units: rotated, in centimetres, nothing for the uncovered parts.
  Positions d = Positions::Zero(head.num_vertices(), 3);
  d.rowwise() += Eigen::RowVector3d(1, 2, 3);
  ASSERT_OK_AND_ASSIGN(Positions back, c.ToTargetDisplacements(d));
  const Eigen::RowVector3d expected =
      0.1 * Eigen::RowVector3d(1, 2, 3) * pose.rotation.transpose();
  const int centre = 20 * 41 + 20;  // (50, 50) mm
  EXPECT_LT((back.row(centre) - expected).norm(), 1e-3);
  EXPECT_EQ(back.row(eyeball_begin).norm(), 0.0);

  // The units may be given; wrong ones are refused where they are parsed.
  CorrespondenceOptions given;
  given.alignment.target_unit_mm = kCentimetre;
  ASSERT_OK_AND_ASSIGN(Correspondence c2,
                       ComputeCorrespondence(tmpl, head, given));
  EXPECT_LT((c2.placement.Apply(head.positions) - original)
                .topRows(face_vertices)
                .rowwise()
                .norm()
                .maxCoeff(),
            0.2);
  // A target declared in the template's frame keeps its pose.
  CorrespondenceOptions as_is;
  as_is.keep_pose = true;
  ASSERT_OK_AND_ASSIGN(Correspondence c3,
                       ComputeCorrespondence(tmpl, head, as_is));
  EXPECT_EQ(c3.placement.scale, 1.0);
  EXPECT_EQ(c3.placement.rotation, Eigen::Matrix3d::Identity());
  EXPECT_EQ(c3.triangle, c.triangle);
  EXPECT_THAT(ParseUnits("feet"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("auto, mm, cm, dm, in, m")));
  ASSERT_OK_AND_ASSIGN(double inch, ParseUnits("in"));
  EXPECT_EQ(inch, kInch);
  ASSERT_OK_AND_ASSIGN(double decimetre, ParseUnits("dm"));
  EXPECT_EQ(decimetre, kDecimetre);
  EXPECT_EQ(UnitsName(kDecimetre), "dm");
}

// A target and its float32 re-export (every coordinate rounded to the
// nearest float, as a DCC or the wire stores it) register bit for bit the
// same: the target is registered at float32 precision. Registered as given
// (float32_target false), the two differ.
TEST(CorrespondenceTest, AFloat32ReexportRegistersBitForBitTheSame) {
  const testing::Faces faces;
  const Rig rig = faces.TemplateRig();
  const synth::FaceModel person(synth::SampleIdentity(77),
                                faces.irregular.samples);
  Mesh target = synth::MakeMesh(faces.irregular, person.neutral());
  Similarity pose;  // millimetres -> a head delivered in centimetres, turned
  pose.scale = 0.1;
  pose.rotation = RotationXYZ(0.03, -0.11, 0.02);
  pose.translation << 0.31, 17.2, -4.7;
  target.positions = pose.Apply(target.positions);
  Mesh reexport = target;
  reexport.positions = target.positions.cast<float>().cast<double>();
  ASSERT_NE(reexport.positions, target.positions);
  const auto same = [](const Correspondence& a, const Correspondence& b) {
    return a.triangle == b.triangle && a.barycentric == b.barycentric &&
           a.coverage == b.coverage && a.travel == b.travel &&
           a.target_to_template.rotation == b.target_to_template.rotation &&
           a.target_to_template.translation == b.target_to_template.translation;
  };
  for (const bool float32 : {true, false}) {
    CorrespondenceOptions options;
    options.float32_target = float32;
    ASSERT_OK_AND_ASSIGN(const Correspondence a,
                         ComputeCorrespondence(rig.neutral, target, options));
    ASSERT_OK_AND_ASSIGN(const Correspondence b,
                         ComputeCorrespondence(rig.neutral, reexport, options));
    EXPECT_EQ(same(a, b), float32) << "float32_target " << float32;
    EXPECT_EQ(a.target_unit_mm, kCentimetre);
  }
}

TEST(CorrespondenceTest, LipsOfAClosedSlitFollowTheirOwnSide) {
  std::vector<bool> tmpl_lower, target_lower;
  Eigen::MatrixX2d tmpl_uv, target_uv;
  const Mesh tmpl = SlitGrid(11, 100.0, /*quads=*/true, &tmpl_lower, &tmpl_uv);
  const Mesh target =
      SlitGrid(21, 100.0, /*quads=*/false, &target_lower, &target_uv);
  const Eigen::VectorXd e =
      JawErrors(tmpl, tmpl_uv, tmpl_lower, target, target_uv, target_lower,
                CorrespondenceOptions());
  ASSERT_GT(e.size(), 0);
  EXPECT_LT(e.maxCoeff(), 1.0);
  EXPECT_LT(e.mean(), 0.1);
}

// Another face: the target's mouth sits 8 mm lower and its surface is
// deeper. The closest point alone maps the target's lower lip onto the
// template's upper one; the template fit brings the slits together first.
TEST(CorrespondenceTest, TemplateFitBringsTheFeaturesTogether) {
  std::vector<bool> tmpl_lower, target_lower;
  Eigen::MatrixX2d tmpl_uv, target_uv;
  const Mesh tmpl = SlitGrid(11, 100.0, /*quads=*/true, &tmpl_lower, &tmpl_uv);
  Mesh target = SlitGrid(21, 100.0, /*quads=*/false, &target_lower, &target_uv);
  for (int v = 0; v < target.num_vertices(); ++v) {
    const double x = target.positions(v, 0), y = target.positions(v, 1);
    target.positions(v, 1) -= 8 * std::exp(-std::pow((x - 50) / 35, 2)) *
                              std::exp(-std::pow((y - 50) / 30, 2));
    target.positions(v, 2) *= 1.15;
  }
  CorrespondenceOptions plain;
  plain.fit = false;
  const Eigen::VectorXd fitted =
      JawErrors(tmpl, tmpl_uv, tmpl_lower, target, target_uv, target_lower,
                CorrespondenceOptions());
  const Eigen::VectorXd nearest = JawErrors(tmpl, tmpl_uv, tmpl_lower, target,
                                            target_uv, target_lower, plain);
  ASSERT_GT(fitted.size(), 0);
  ASSERT_GT(nearest.size(), 0);
  std::printf(
      "jaw error through the correspondence, mean / max mm: closest "
      "point %.3f / %.2f, with the template fit %.3f / %.2f\n",
      nearest.mean(), nearest.maxCoeff(), fitted.mean(), fitted.maxCoeff());
  EXPECT_LT(fitted.mean(), 0.5 * nearest.mean());
  EXPECT_LT(fitted.maxCoeff(), 0.5 * nearest.maxCoeff());
}

TEST(CorrespondenceTest, ErrorsNameTheProblem) {
  const Mesh tmpl = BumpyGrid(5);
  ASSERT_OK_AND_ASSIGN(
      Correspondence c,
      ComputeCorrespondence(tmpl, tmpl, CorrespondenceOptions()));
  EXPECT_THAT(
      c.Interpolate(Eigen::MatrixXd(Eigen::MatrixXd::Zero(7, 2))),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("7 rows")));
  Mesh flat = tmpl;
  flat.positions.setZero();
  EXPECT_THAT(ComputeCorrespondence(flat, tmpl, CorrespondenceOptions()),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("template neutral")));
  Mesh nan = tmpl;
  nan.positions(3, 1) = std::nan("");
  EXPECT_THAT(ComputeCorrespondence(tmpl, nan, CorrespondenceOptions()),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("target neutral")));
  // A face turned away from the template's (its faces wound the other way):
  // nothing of it lies on the template's face, and the error says what to
  // check.
  Mesh away = BumpyGrid(9);
  PolygonFaces flipped;
  for (int f = 0; f < away.faces.num_faces(); ++f) {
    std::vector<int32_t> face(away.faces.face(f),
                              away.faces.face(f) + away.faces.arity(f));
    std::reverse(face.begin(), face.end());
    flipped.Add(face.data(), static_cast<int>(face.size()));
  }
  away.faces = flipped;
  EXPECT_THAT(
      ComputeCorrespondence(BumpyGrid(9), away, CorrespondenceOptions()),
      StatusIs(absl::StatusCode::kFailedPrecondition,
               HasSubstr("no part of it lies on the template's face")));
  CorrespondenceOptions bad;
  bad.zero_coverage_mm = 1;  // below full_coverage_mm
  EXPECT_THAT(ComputeCorrespondence(tmpl, tmpl, bad),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("zero_coverage_mm")));
}

}  // namespace
}  // namespace nfdt
