#include "core/nn/identity_prior.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "Eigen/Cholesky"
#include "Eigen/Eigenvalues"
#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "core/base/parallel.h"
#include "core/base/status_macros.h"

namespace nfdt::nn {

absl::Status IdentityPriorOptions::Validate() const {
  if (rank < 1)
    return absl::InvalidArgumentError("identity prior: rank must be >= 1");
  if (!(ridge_mm2 > 0) || !std::isfinite(ridge_mm2))
    return absl::InvalidArgumentError(
        "identity prior: ridge_mm2 must be finite and > 0");
  if (threads < 0)
    return absl::InvalidArgumentError("identity prior: threads must be >= 0");
  return absl::OkStatus();
}

absl::Status IdentityPrior::Validate(int v, int k) const {
  auto bad = [](const std::string& what) {
    return absl::InvalidArgumentError("identity prior: " + what);
  };
  if (mean.size() != 3 * v)
    return bad(absl::StrCat("mean has ", mean.size(), " values, expected ",
                            3 * v, " (3 per template vertex)"));
  if (directions.rows() != k || directions.cols() != 3 * v)
    return bad(absl::StrCat("directions are ", directions.rows(), " by ",
                            directions.cols(), ", expected ", k, " by ",
                            3 * v));
  if (sd.size() != k)
    return bad(absl::StrCat("sd has ", sd.size(), " values, expected ", k));
  if (maps.rows() != v || maps.cols() != (k + 1) * 9)
    return bad(absl::StrCat("maps are ", maps.rows(), " by ", maps.cols(),
                            ", expected ", v, " by ", (k + 1) * 9));
  if (!mean.allFinite() || !directions.allFinite() || !maps.allFinite())
    return bad("a value is not finite");
  if (!(sd.array() > 0).all() || !sd.allFinite())
    return bad("sd must be finite and > 0");
  if (!(residual_mm2 > 0) || !std::isfinite(residual_mm2))
    return bad("residual_mm2 must be finite and > 0");
  return absl::OkStatus();
}

Eigen::VectorXf IdentityPrior::Code(const PositionsF& offsets) const {
  const Eigen::Map<const Eigen::VectorXf> o(offsets.data(), offsets.size());
  return ((directions * (o - mean)).array() / sd.array()).matrix();
}

namespace {

// CodeThrough's equations: one per token, its offset along the template's
// normal there against the components' (e: #tokens by K, b: #tokens), for
// the tokens the template covers fully (the others weigh 0: past the
// template's face a real head's scalp, jaw and neck continue, and their
// offsets from the template's edge are not the face's shape);
// `weighted_normals` (#tokens by 3) gets that weight times the normal (a
// shift t of the tokens adds weighted_normals * t to b).
void NormalOffsetEquations(const IdentityPrior& prior, const Correspondence& c,
                           const Positions& offsets,
                           const Positions& template_neutral,
                           Eigen::MatrixXd* e, Eigen::VectorXd* b,
                           Positions* weighted_normals) {
  const int n = c.num_target_vertices();
  const int k = prior.rank();
  const Positions normals =
      VertexNormals(template_neutral, c.template_triangles);
  *e = Eigen::MatrixXd::Zero(n, k);
  *b = Eigen::VectorXd::Zero(n);
  *weighted_normals = Positions::Zero(n, 3);
  for (int j = 0; j < n; ++j) {
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    for (int corner = 0; corner < 3; ++corner)
      normal +=
          c.barycentric(j, corner) *
          normals.row(c.template_triangles(c.triangle[j], corner)).transpose();
    if (!(normal.norm() > 0)) continue;  // a degenerate spot: no equation
    normal.normalize();
    const double w =
        c.coverage.size() == n ? (c.coverage[j] >= 1 ? 1.0 : 0.0) : 1.0;
    double m = 0;
    for (int corner = 0; corner < 3; ++corner) {
      const int vertex = c.template_triangles(c.triangle[j], corner);
      const double weight = w * c.barycentric(j, corner);
      for (int a = 0; a < 3; ++a) {
        m += weight * normal[a] * prior.mean[3 * vertex + a];
        e->row(j) += weight * normal[a] *
                     prior.directions.col(3 * vertex + a)
                         .cast<double>()
                         .cwiseProduct(prior.sd.cast<double>())
                         .transpose();
      }
    }
    (*b)[j] = w * normal.dot(offsets.row(j).transpose()) - m;
    weighted_normals->row(j) = w * normal.transpose();
  }
}

// Least squares of e x = b against the prior x_0..k-1 ~ N(0, 1) (the
// unknowns past k, a shift, free), the noise taken from a first fit's
// residual: correspondence errors are smooth over the face, not independent
// per token, so the first fit's residual energy is weighed as that of k
// independent numbers (its variance per token times n / k), which shrinks
// the components the correspondence cannot resolve.
// `extra_variance`: the prior variance of each unknown past k (> 0), or
// empty / <= 0 for free ones.
Eigen::VectorXd SolveCode(const Eigen::MatrixXd& e, const Eigen::VectorXd& b,
                          int k, double residual_mm2,
                          const Eigen::VectorXd& extra_variance = {}) {
  const Eigen::Index n = e.rows(), unknowns = e.cols();
  const Eigen::MatrixXd normal_eq = e.transpose() * e;
  const Eigen::VectorXd rhs = e.transpose() * b;
  const double free_damping = 1e-9 * (normal_eq.trace() / unknowns + 1e-12);
  auto solve = [&](double lambda) -> Eigen::VectorXd {
    Eigen::MatrixXd a = normal_eq;
    a.diagonal().head(k).array() += lambda;
    for (Eigen::Index u = k; u < unknowns; ++u) {
      const double var =
          u - k < extra_variance.size() ? extra_variance[u - k] : 0.0;
      a(u, u) += var > 0 ? lambda / var : free_damping;
    }
    return a.llt().solve(rhs);
  };
  Eigen::VectorXd x = solve(residual_mm2);
  if (n > unknowns) {
    const double per_token = (e * x - b).squaredNorm() / n;
    x = solve(std::max<double>(residual_mm2, per_token * n / k));
  }
  return x;
}

absl::Status CheckCodeInput(const IdentityPrior& prior, const Correspondence& c,
                            const Positions& offsets,
                            const Positions& template_neutral) {
  const int n = c.num_target_vertices();
  if (offsets.rows() != n)
    return absl::InvalidArgumentError(
        absl::StrCat("identity prior: ", offsets.rows(), " offsets for ", n,
                     " corresponding vertices"));
  if (template_neutral.rows() * 3 != prior.mean.size())
    return absl::InvalidArgumentError(absl::StrCat(
        "identity prior: a template neutral of ", template_neutral.rows(),
        " vertices, the prior has ", prior.mean.size() / 3));
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<Eigen::VectorXf> IdentityPrior::CodeThrough(
    const Correspondence& c, const Positions& offsets,
    const Positions& template_neutral) const {
  NFDT_RETURN_IF_ERROR(CheckCodeInput(*this, c, offsets, template_neutral));
  Eigen::MatrixXd e;
  Eigen::VectorXd b;
  Positions weighted_normals;
  NormalOffsetEquations(*this, c, offsets, template_neutral, &e, &b,
                        &weighted_normals);
  return SolveCode(e, b, rank(), residual_mm2).cast<float>();
}

absl::StatusOr<PlacementCorrection> IdentityPrior::FitPlacement(
    const Correspondence& c, const Positions& offsets,
    const Positions& template_neutral, const PlacementPrior& placement_prior,
    Eigen::VectorXf* code) const {
  NFDT_RETURN_IF_ERROR(CheckCodeInput(*this, c, offsets, template_neutral));
  const double shift_sd = placement_prior.shift_sd_mm;
  const double turn_sd_deg = placement_prior.turn_sd_deg;
  if (!(shift_sd >= 0) || !(turn_sd_deg >= 0) || !std::isfinite(shift_sd) ||
      !std::isfinite(turn_sd_deg) || placement_prior.rounds < 1)
    return absl::InvalidArgumentError(
        "identity prior: the placement's standard deviations must be finite "
        "and >= 0, and its rounds >= 1");
  NFDT_ASSIGN_OR_RETURN(const Positions at,
                        c.InterpolatePositions(template_neutral));
  const int k = rank();
  const Eigen::Index n = offsets.rows();
  // Only the tokens the template covers fully take part: past its face (a
  // real head's neck, scalp and ears, where coverage fades) the offsets
  // along the template's normals are tens of millimetres and say nothing
  // of where the face stands.
  auto takes_part = [&](Eigen::Index j) {
    return c.coverage.size() != n || c.coverage[j] >= 1;
  };
  PlacementCorrection out;
  double count = 0;
  for (Eigen::Index j = 0; j < n; ++j) {
    if (!takes_part(j)) continue;
    out.pivot += offsets.row(j) + at.row(j);
    count += 1;
  }
  if (count > 0) out.pivot /= count;
  const bool turns = turn_sd_deg > 0;
  const int extra = turns ? 6 : 3;
  const double turn_sd = turn_sd_deg * 3.14159265358979323846 / 180;
  Eigen::VectorXd variance(extra);
  variance.head(3).setConstant(shift_sd * shift_sd);  // 0: free
  if (turns) variance.tail(3).setConstant(turn_sd * turn_sd);
  const int rounds = turns ? placement_prior.rounds : 1;  // linear without
  Eigen::VectorXd x;
  for (int round = 0; round < rounds; ++round) {
    // The tokens where the correction so far puts them.
    Positions placed = offsets + at;
    for (Eigen::Index j = 0; j < n; ++j)
      placed.row(j) =
          (out.turn * (placed.row(j) - out.pivot).transpose()).transpose() +
          out.pivot + out.shift;
    Eigen::MatrixXd e;
    Eigen::VectorXd b;
    Positions weighted_normals;
    NormalOffsetEquations(*this, c, placed - at, template_neutral, &e, &b,
                          &weighted_normals);
    // Per token: its normal offset moves by n.(shift + turn x (p - pivot)).
    Eigen::MatrixXd joint = Eigen::MatrixXd::Zero(n, k + extra);
    for (Eigen::Index j = 0; j < n; ++j) {
      if (!takes_part(j)) {
        b[j] = 0;
        continue;
      }
      const Eigen::Vector3d wn = weighted_normals.row(j).transpose();
      joint.block(j, 0, 1, k) = e.row(j);
      joint.block<1, 3>(j, k) = -wn.transpose();
      if (turns) {
        const Eigen::Vector3d r = (placed.row(j) - out.pivot).transpose();
        joint.block<1, 3>(j, k + 3) = -r.cross(wn).transpose();
      }
    }
    // The prior is on the whole correction: solve for it (the step plus
    // what the earlier rounds moved), then take the step.
    Eigen::VectorXd so_far(extra);
    so_far.head(3) = out.shift.transpose();
    if (turns) {
      const Eigen::AngleAxisd turned(out.turn);
      so_far.tail(3) = turned.angle() * turned.axis();
    }
    b += joint.rightCols(extra) * so_far;
    x = SolveCode(joint, b, k, residual_mm2, variance);
    const Eigen::VectorXd step = x.tail(extra) - so_far;
    out.shift += step.head<3>().transpose();
    if (turns && step.tail<3>().norm() > 0) {
      const Eigen::Vector3d omega = step.tail<3>();
      out.turn = Eigen::AngleAxisd(omega.norm(), omega.normalized())
                     .toRotationMatrix() *
                 out.turn;
    }
  }
  if (code != nullptr) *code = x.head(k).cast<float>();
  return out;
}

VertexMaps IdentityPrior::Maps(const Eigen::VectorXf& code) const {
  const int v = vertices(), k = rank();
  VertexMaps out(v, 9);
  for (int i = 0; i < v; ++i) {
    Eigen::Matrix<float, 1, 9> a = maps.row(i).segment<9>(0);
    for (int j = 0; j < k; ++j)
      a += code[j] * maps.row(i).segment<9>(9 * (j + 1));
    out.row(i) = a;
  }
  return out;
}

absl::StatusOr<IdentityPrior> IdentityPrior::Fit(
    const IdentityPriorData& data, const IdentityPriorOptions& options,
    IdentityPriorSummary* summary) {
  const auto start = std::chrono::steady_clock::now();
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  const int nv = static_cast<int>(data.template_neutral.rows());
  const int people = static_cast<int>(data.neutrals.size());
  const int k = options.rank;
  auto bad = [](const std::string& what) {
    return absl::InvalidArgumentError("identity prior: " + what);
  };
  if (nv < 1) return bad("the template neutral is empty");
  if (people <= k)
    return bad(absl::StrCat("rank ", k, " needs more than ", k,
                            " training people, the data has ", people));
  for (int p = 0; p < people; ++p)
    if (data.neutrals[p] == nullptr || data.neutrals[p]->rows() != nv)
      return bad(absl::StrCat("person ", p, "'s neutral does not have the ", nv,
                              " template vertices"));
  std::vector<std::vector<int>> by_person(people);
  for (size_t s = 0; s < data.samples.size(); ++s) {
    const IdentityPriorData::Sample& x = data.samples[s];
    if (x.person < 0 || x.person >= people || x.template_side == nullptr ||
        x.expression == nullptr || x.template_side->rows() != nv ||
        x.expression->rows() != nv)
      return bad(absl::StrCat("sample ", s,
                              " names no person or has the wrong vertex "
                              "count"));
    by_person[x.person].push_back(static_cast<int>(s));
  }
  if (data.samples.empty()) return bad("no samples");

  // Principal components of the offsets S0 - T0 through the people's Gram
  // matrix (people << 3V).
  IdentityPrior prior;
  const Eigen::Map<const Eigen::VectorXf> t0(data.template_neutral.data(),
                                             3 * nv);
  Eigen::MatrixXd x(people, 3 * nv);
  for (int p = 0; p < people; ++p)
    x.row(p) =
        (Eigen::Map<const Eigen::VectorXf>(data.neutrals[p]->data(), 3 * nv) -
         t0)
            .cast<double>()
            .transpose();
  const Eigen::RowVectorXd mean = x.colwise().mean();
  x.rowwise() -= mean;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(x * x.transpose());
  const Eigen::VectorXd values = eigen.eigenvalues().reverse();  // descending
  const double total = values.sum();
  if (!(total > 0)) return bad("the training neutrals do not vary");
  if (values[k - 1] <= 1e-9 * total)
    return bad(absl::StrCat("rank ", k, " exceeds the training neutrals' ",
                            "variation (component ", k, " has no variance)"));
  prior.mean = mean.transpose().cast<float>();
  prior.directions.resize(k, 3 * nv);
  prior.sd.resize(k);
  for (int j = 0; j < k; ++j) {
    const double singular = std::sqrt(values[j]);
    const Eigen::VectorXd u = eigen.eigenvectors().col(people - 1 - j);
    prior.directions.row(j) = (u.transpose() * x / singular).cast<float>();
    prior.sd[j] = static_cast<float>(singular / std::sqrt(people));
  }
  const double kept = values.head(k).sum();
  prior.residual_mm2 = static_cast<float>(
      std::max(1e-6, (total - kept) / (static_cast<double>(people) * 3 * nv)));

  // u_p = [1, z_p] per person.
  Eigen::MatrixXd u(people, k + 1);
  for (int p = 0; p < people; ++p) {
    PositionsF offsets = *data.neutrals[p] - data.template_neutral;
    u(p, 0) = 1;
    u.row(p).tail(k) = prior.Code(offsets).cast<double>().transpose();
  }

  // Per vertex: the normal equations of the 3 (K + 1) by 3 map over every
  // sample, x = d (x) u_p, y = S - S0 - d, assembled per person (u is the
  // same for all of a person's samples).
  const int m = 3 * (k + 1);
  const double lambda = options.ridge_mm2 * data.samples.size();
  prior.maps.resize(nv, (k + 1) * 9);
  ParallelFor(
      0, nv,
      [&](int v) {
        Eigen::MatrixXd dd = Eigen::MatrixXd::Zero(people, 9);  // d d^T
        Eigen::MatrixXd dy = Eigen::MatrixXd::Zero(people, 9);  // d y^T
        for (int p = 0; p < people; ++p) {
          for (int s : by_person[p]) {
            const IdentityPriorData::Sample& sample = data.samples[s];
            const PositionsF& s0 = *data.neutrals[p];
            const Eigen::Vector3d d =
                (sample.template_side->row(v) - data.template_neutral.row(v))
                    .cast<double>()
                    .transpose();
            const Eigen::Vector3d y = (sample.expression->row(v) - s0.row(v))
                                          .cast<double>()
                                          .transpose() -
                                      d;
            for (int a = 0; a < 3; ++a)
              for (int b = 0; b < 3; ++b) {
                dd(p, 3 * a + b) += d[a] * d[b];
                dy(p, 3 * a + b) += d[a] * y[b];
              }
          }
        }
        Eigen::MatrixXd g(m, m);
        Eigen::MatrixXd r(m, 3);
        for (int a = 0; a < 3; ++a) {
          for (int b = a; b < 3; ++b) {
            const Eigen::MatrixXd block =
                u.transpose() *
                (u.array().colwise() * dd.col(3 * a + b).array()).matrix();
            g.block(a * (k + 1), b * (k + 1), k + 1, k + 1) = block;
            g.block(b * (k + 1), a * (k + 1), k + 1, k + 1) = block.transpose();
          }
          for (int c = 0; c < 3; ++c)
            r.block(a * (k + 1), c, k + 1, 1) =
                u.transpose() * dy.col(3 * a + c);
        }
        g.diagonal().array() += lambda;
        const Eigen::MatrixXd w = g.llt().solve(r);  // [(a, j), c]
        for (int j = 0; j <= k; ++j)
          for (int c = 0; c < 3; ++c)
            for (int a = 0; a < 3; ++a)
              prior.maps(v, 9 * j + 3 * c + a) =
                  static_cast<float>(w(a * (k + 1) + j, c));
      },
      options.threads);
  if (!prior.maps.allFinite())
    return absl::InternalError("identity prior: the fit is not finite");

  if (summary != nullptr) {
    std::vector<double> delta(people, 0), fitted(people, 0);
    ParallelFor(
        0, people,
        [&](int p) {
          if (by_person[p].empty()) return;
          const VertexMaps a =
              prior.Maps(u.row(p).tail(k).transpose().cast<float>());
          for (int s : by_person[p]) {
            const IdentityPriorData::Sample& sample = data.samples[s];
            const PositionsF d = *sample.template_side - data.template_neutral;
            const PositionsF truth = *sample.expression - *data.neutrals[p];
            delta[p] += (truth - d).rowwise().norm().mean();
            fitted[p] +=
                (truth - PriorDisplacement(d, a)).rowwise().norm().mean();
          }
        },
        options.threads);
    *summary = IdentityPriorSummary();
    summary->people = people;
    summary->samples = static_cast<int>(data.samples.size());
    summary->vertices = nv;
    summary->rank = k;
    summary->explained_variance = kept / total;
    for (int p = 0; p < people; ++p) {
      summary->delta_error_mm += delta[p] / data.samples.size();
      summary->prior_error_mm += fitted[p] / data.samples.size();
    }
    summary->seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
            .count();
  }
  return prior;
}

}  // namespace nfdt::nn
