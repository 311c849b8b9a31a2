// The identity prior's closed-form fit (core/nn/identity_prior.h) on people
// whose way of moving is, by construction, a per-vertex map linear in two
// identity numbers that also shape their neutral.
#include "core/nn/identity_prior.h"

#include <cmath>
#include <cstdio>
#include <random>

#include "Eigen/Geometry"
#include "core/geometry/correspondence.h"
#include "gtest/gtest.h"
#include "tests/testing/status_matchers.h"
#include "tests/testing/test_meshes.h"

namespace nfdt::nn {
namespace {

constexpr double kPi = 3.14159265358979323846;

using ::nfdt::testing::GridPatch;
using ::nfdt::testing::StatusIs;
using ::testing::HasSubstr;

// A person's neutral offset from the template at a point (mm): identity
// numbers c scale two smooth fields.
Eigen::RowVector3d Offset(const Eigen::RowVector3d& p,
                          const Eigen::Vector2d& c) {
  return {0.05 * c[1] * p.x(), 0,
          4 * c[0] * std::exp(-(p.x() * p.x() + p.y() * p.y()) / 900) +
              2 * c[1] * std::sin(p.y() / 30)};
}

// The true per-vertex map (3 by 3, row-major as VertexMaps): a constant part
// and parts linear in c, varying over the face.
Eigen::Matrix<float, 1, 9> TrueMap(const Eigen::RowVector3d& p,
                                   const Eigen::Vector2d& c) {
  Eigen::Matrix3d a = 0.1 * Eigen::Matrix3d::Identity();
  a(0, 0) += 0.3 * c[0];
  a(2, 2) += 0.2 * c[1] * std::cos(p.x() / 20);
  a(2, 0) += 0.15 * c[0] * p.y() / 40;
  Eigen::Matrix<float, 1, 9> out;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) out(r * 3 + k) = static_cast<float>(a(r, k));
  return out;
}

struct People {
  PositionsF t0;
  std::vector<PositionsF> neutrals, sides, expressions;
  IdentityPriorData data;
};

// `count` people with random c, each performing `per_person` random
// template displacements through its true maps.
void MakePeople(const Mesh& tmpl, int count, int per_person, People* out) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  out->t0 = tmpl.positions.cast<float>();
  const int nv = tmpl.num_vertices();
  out->neutrals.resize(count);
  out->sides.resize(count * per_person);
  out->expressions.resize(count * per_person);
  for (int p = 0; p < count; ++p) {
    const Eigen::Vector2d c(u(rng), u(rng));
    PositionsF& s0 = out->neutrals[p];
    s0.resize(nv, 3);
    VertexMaps maps(nv, 9);
    for (int v = 0; v < nv; ++v) {
      const Eigen::RowVector3d x = tmpl.positions.row(v);
      s0.row(v) = (x + Offset(x, c)).cast<float>();
      maps.row(v) = TrueMap(x, c);
    }
    for (int e = 0; e < per_person; ++e) {
      PositionsF d(nv, 3);
      const double a = 5 * u(rng), b = 3 * u(rng);
      for (int v = 0; v < nv; ++v)
        d.row(v) << static_cast<float>(a * std::sin(tmpl.positions(v, 1) / 25) +
                                       0.2 * u(rng)),
            static_cast<float>(b + 0.2 * u(rng)),
            static_cast<float>(a * b / 5 + 0.2 * u(rng));
      const int s = p * per_person + e;
      out->sides[s] = out->t0 + d;
      out->expressions[s] = s0 + PriorDisplacement(d, maps);
    }
  }
  out->data.template_neutral = out->t0;
  for (const PositionsF& n : out->neutrals) out->data.neutrals.push_back(&n);
  for (int s = 0; s < count * per_person; ++s)
    out->data.samples.push_back(
        {s / per_person, &out->sides[s], &out->expressions[s]});
}

// The prior of 12 people (8 samples each) on `tmpl`, rank 2.
absl::StatusOr<IdentityPrior> TwelvePeoplesPrior(
    const Mesh& tmpl, People* people, IdentityPriorSummary* summary) {
  MakePeople(tmpl, 12, 8, people);
  IdentityPriorOptions o;
  o.rank = 2;
  o.ridge_mm2 = 1e-9;
  o.threads = 1;
  return IdentityPrior::Fit(people->data, o, summary);
}

TEST(IdentityPriorTest, FitRecoversAMapLinearInTheNeutralsComponents) {
  const Mesh tmpl = GridPatch(7);
  People people;
  IdentityPriorSummary summary;
  ASSERT_OK_AND_ASSIGN(IdentityPrior prior,
                       TwelvePeoplesPrior(tmpl, &people, &summary));
  std::printf(
      "fit: %.6f of the variance, training error %.2g mm against delta "
      "transfer's %.3f mm, %.3fs\n",
      summary.explained_variance, summary.prior_error_mm,
      summary.delta_error_mm, summary.seconds);
  EXPECT_EQ(summary.people, 12);
  EXPECT_EQ(summary.samples, 96);
  EXPECT_EQ(prior.rank(), 2);
  EXPECT_EQ(prior.vertices(), 49);
  EXPECT_OK(prior.Validate(49, 2));
  EXPECT_GT(summary.explained_variance, 0.999999);
  EXPECT_GT(summary.delta_error_mm, 0.3);
  EXPECT_LT(summary.prior_error_mm, 1e-3);

  // A new person: the code of their neutral gives their maps.
  const Eigen::Vector2d c(0.35, -0.6);
  PositionsF offsets(49, 3);
  VertexMaps truth(49, 9);
  for (int v = 0; v < 49; ++v) {
    const Eigen::RowVector3d x = tmpl.positions.row(v);
    offsets.row(v) = Offset(x, c).cast<float>();
    truth.row(v) = TrueMap(x, c);
  }
  const Eigen::VectorXf code = prior.Code(offsets);
  const VertexMaps maps = prior.Maps(code);
  EXPECT_LT((maps - truth).cwiseAbs().maxCoeff(), 1e-3);

  // The same person on another tessellation: the code by least squares
  // through the correspondence, close to the direct one (the offsets are
  // smooth; the grid interpolates them to a fraction of a millimetre).
  const Mesh other = GridPatch(12);
  ASSERT_OK_AND_ASSIGN(Correspondence corr,
                       ComputeCorrespondence(tmpl, other, {}));
  Positions other_offsets(other.num_vertices(), 3);
  for (int v = 0; v < other.num_vertices(); ++v)
    other_offsets.row(v) = Offset(other.positions.row(v), c);
  ASSERT_OK_AND_ASSIGN(Eigen::VectorXf through,
                       prior.CodeThrough(corr, other_offsets, tmpl.positions));
  std::printf(
      "code direct (%.4f, %.4f), through the correspondence (%.4f, "
      "%.4f)\n",
      code[0], code[1], through[0], through[1]);
  EXPECT_LT((through - code).cwiseAbs().maxCoeff(), 0.05);
  EXPECT_THAT(prior.CodeThrough(corr, other_offsets.topRows(5), tmpl.positions),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("5 offsets for 144")));
}

// A new person delivered shifted and turned from where the training people
// stood (as the alignment of two different faces leaves one): the
// placement fitted with the code puts them back, and the code is the one of
// their neutral in place, where the code alone reads part of the
// misplacement as identity.
TEST(IdentityPriorTest, FitPlacementPutsBackAShiftedAndTurnedPerson) {
  const Mesh tmpl = GridPatch(7);
  People people;
  ASSERT_OK_AND_ASSIGN(IdentityPrior prior,
                       TwelvePeoplesPrior(tmpl, &people, nullptr));
  const Eigen::Vector2d c(0.35, -0.6);
  const Mesh other = GridPatch(12);
  ASSERT_OK_AND_ASSIGN(Correspondence corr,
                       ComputeCorrespondence(tmpl, other, {}));
  Positions offsets(other.num_vertices(), 3);
  for (int v = 0; v < other.num_vertices(); ++v)
    offsets.row(v) = Offset(other.positions.row(v), c);
  ASSERT_OK_AND_ASSIGN(const Eigen::VectorXf in_place,
                       prior.CodeThrough(corr, offsets, tmpl.positions));
  ASSERT_OK_AND_ASSIGN(const Positions at,
                       corr.InterpolatePositions(tmpl.positions));
  // Misplaced: turned 1.5 degrees about x and y through the patch's middle,
  // then shifted.
  const Eigen::Matrix3d turn =
      (Eigen::AngleAxisd(1.5 * kPi / 180, Eigen::Vector3d::UnitX()) *
       Eigen::AngleAxisd(-1.0 * kPi / 180, Eigen::Vector3d::UnitY()))
          .toRotationMatrix();
  const Eigen::RowVector3d shift(0.4, -0.3, 1.5);
  const Eigen::RowVector3d middle = (offsets + at).colwise().mean();
  Positions misplaced(offsets.rows(), 3);
  for (Eigen::Index v = 0; v < offsets.rows(); ++v)
    misplaced.row(v) =
        (turn * (offsets.row(v) + at.row(v) - middle).transpose()).transpose() +
        middle + shift - at.row(v);
  ASSERT_OK_AND_ASSIGN(const Eigen::VectorXf naive,
                       prior.CodeThrough(corr, misplaced, tmpl.positions));
  Eigen::VectorXf fitted;
  PlacementPrior free_placement;
  free_placement.shift_sd_mm = 0;   // free
  free_placement.turn_sd_deg = 10;  // far wider than the turn
  ASSERT_OK_AND_ASSIGN(const PlacementCorrection back,
                       prior.FitPlacement(corr, misplaced, tmpl.positions,
                                          free_placement, &fitted));
  // Where the correction puts the person against where they stood.
  double worst = 0;
  for (Eigen::Index v = 0; v < offsets.rows(); ++v) {
    const Eigen::RowVector3d p = misplaced.row(v) + at.row(v);
    const Eigen::RowVector3d put =
        (back.turn * (p - back.pivot).transpose()).transpose() + back.pivot +
        back.shift;
    worst = std::max(worst, (put - offsets.row(v) - at.row(v)).norm());
  }
  const double turned = Eigen::AngleAxisd(back.turn * turn).angle() * 180 / kPi;
  std::printf(
      "misplaced by 1.5 / 1 degrees and %.2f mm: put back to within %.3f mm "
      "(%.3f degrees left); code in place (%.4f, %.4f), misplaced (%.4f, "
      "%.4f), with the placement fitted (%.4f, %.4f)\n",
      shift.norm(), worst, turned, in_place[0], in_place[1], naive[0], naive[1],
      fitted[0], fitted[1]);
  // Measured: within 0.149 mm, 0.129 degrees left (the prior's two people
  // numbers tilt the patch a little too), the code within 0.026.
  EXPECT_LT(worst, 0.3);
  EXPECT_LT(turned, 0.3);
  EXPECT_LT((fitted - in_place).cwiseAbs().maxCoeff(), 0.05);
  EXPECT_GT((naive - in_place).cwiseAbs().maxCoeff(), 0.3);
  // A shift alone (no turn fitted): put back as well.
  PlacementPrior shift_only;
  shift_only.shift_sd_mm = 0;
  const Positions shifted = offsets.rowwise() + shift;
  ASSERT_OK_AND_ASSIGN(
      const PlacementCorrection unshifted,
      prior.FitPlacement(corr, shifted, tmpl.positions, shift_only, nullptr));
  EXPECT_LT((unshifted.shift + shift).norm(), 0.1);
  EXPECT_TRUE(unshifted.turn.isIdentity());
  // With priors much narrower than the fit's noise allows (the noise here
  // is tiny: the people are exactly the prior's), the correction is held
  // near none.
  PlacementPrior narrow;
  narrow.shift_sd_mm = 1e-5;
  narrow.turn_sd_deg = 1e-5;
  ASSERT_OK_AND_ASSIGN(
      const PlacementCorrection held,
      prior.FitPlacement(corr, misplaced, tmpl.positions, narrow, nullptr));
  EXPECT_LT(held.shift.norm(), 0.5 * shift.norm());
  EXPECT_LT(Eigen::AngleAxisd(held.turn).angle() * 180 / kPi, 0.5);
  PlacementPrior bad;
  bad.turn_sd_deg = -1;
  EXPECT_THAT(prior.FitPlacement(corr, misplaced, tmpl.positions, bad, nullptr)
                  .status()
                  .code(),
              absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(prior.FitPlacement(corr, misplaced.topRows(3), tmpl.positions,
                                 free_placement, nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("3 offsets for 144")));
}

TEST(IdentityPriorTest, BadDataAndBadPartsAreClearErrors) {
  const Mesh tmpl = GridPatch(5);
  People people;
  MakePeople(tmpl, 4, 3, &people);
  IdentityPriorOptions o;
  o.rank = 4;
  EXPECT_THAT(IdentityPrior::Fit(people.data, o, nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("rank 4 needs more than 4 training people")));
  o.rank = 3;  // the people vary in two numbers only
  EXPECT_THAT(IdentityPrior::Fit(people.data, o, nullptr),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("component 3 has no variance")));
  o.rank = 2;
  o.ridge_mm2 = -1;
  EXPECT_THAT(
      IdentityPrior::Fit(people.data, o, nullptr),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("ridge_mm2")));
  o.ridge_mm2 = 0.01;
  IdentityPriorData wrong = people.data;
  PositionsF small = people.sides[0].topRows(3);
  wrong.samples[2].template_side = &small;
  EXPECT_THAT(
      IdentityPrior::Fit(wrong, o, nullptr),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("sample 2")));
  wrong = people.data;
  wrong.samples.clear();
  EXPECT_THAT(
      IdentityPrior::Fit(wrong, o, nullptr),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("no samples")));

  ASSERT_OK_AND_ASSIGN(IdentityPrior prior,
                       IdentityPrior::Fit(people.data, o, nullptr));
  EXPECT_OK(prior.Validate(25, 2));
  EXPECT_THAT(prior.Validate(26, 2),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("mean")));
  EXPECT_THAT(
      prior.Validate(25, 3),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("directions")));
  IdentityPrior broken = prior;
  broken.maps(3, 4) = std::nanf("");
  EXPECT_THAT(
      broken.Validate(25, 2),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("not finite")));
  broken = prior;
  broken.sd[1] = 0;
  EXPECT_THAT(broken.Validate(25, 2),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("sd")));
}

}  // namespace
}  // namespace nfdt::nn
