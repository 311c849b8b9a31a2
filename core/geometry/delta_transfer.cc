#include "core/geometry/delta_transfer.h"

#include "absl/strings/str_cat.h"
#include "core/base/parallel.h"
#include "core/base/status_macros.h"

namespace nfdt {
namespace {

absl::Status CheckFrames(const Positions& template_neutral,
                         const std::vector<Positions>& template_frames) {
  if (FindNonFinite(template_neutral).first >= 0) {
    return absl::InvalidArgumentError(
        "delta transfer: template neutral has a non-finite coordinate");
  }
  for (size_t f = 0; f < template_frames.size(); ++f) {
    if (template_frames[f].rows() != template_neutral.rows()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "delta transfer: template frame ", f, " has ",
          template_frames[f].rows(), " vertices, the template neutral ",
          template_neutral.rows()));
    }
    const auto bad = FindNonFinite(template_frames[f]);
    if (bad.first >= 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("delta transfer: template frame ", f, " vertex ",
                       bad.first, " has a non-finite coordinate"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::vector<Positions>> DeltaTransfer(
    const Positions& template_neutral,
    const std::vector<Positions>& template_frames,
    const Positions& target_neutral) {
  if (target_neutral.rows() != template_neutral.rows()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "delta transfer: target neutral has ", target_neutral.rows(),
        " vertices, the template ", template_neutral.rows(),
        " (use the correspondence overload for another topology)"));
  }
  if (FindNonFinite(target_neutral).first >= 0) {
    return absl::InvalidArgumentError(
        "delta transfer: target neutral has a non-finite coordinate");
  }
  NFDT_RETURN_IF_ERROR(CheckFrames(template_neutral, template_frames));
  std::vector<Positions> out(template_frames.size());
  ParallelFor(0, static_cast<int>(template_frames.size()), [&](int f) {
    out[f] = target_neutral + (template_frames[f] - template_neutral);
  });
  return out;
}

absl::StatusOr<std::vector<Positions>> DeltaTransfer(
    const Correspondence& correspondence, const Positions& template_neutral,
    const std::vector<Positions>& template_frames,
    const Positions& target_neutral) {
  if (template_neutral.rows() != correspondence.num_template_vertices) {
    return absl::InvalidArgumentError(absl::StrCat(
        "delta transfer: template neutral has ", template_neutral.rows(),
        " vertices, the correspondence was built for ",
        correspondence.num_template_vertices));
  }
  if (target_neutral.rows() != correspondence.num_target_vertices()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "delta transfer: target neutral has ", target_neutral.rows(),
        " vertices, the correspondence was built for ",
        correspondence.num_target_vertices()));
  }
  if (FindNonFinite(target_neutral).first >= 0) {
    return absl::InvalidArgumentError(
        "delta transfer: target neutral has a non-finite coordinate");
  }
  NFDT_RETURN_IF_ERROR(CheckFrames(template_neutral, template_frames));
  // The leading vertices take the template's motion at their points; the
  // rest of the covered ones are completed from them, and the vertices the
  // template does not cover (a body below a head) are the neutral.
  const std::vector<int> moving = correspondence.LeadingVertices();
  const Correspondence at_moving = correspondence.Rows(moving);
  const bool complete =
      !correspondence.follows.empty() || !correspondence.extension.empty();
  std::vector<Positions> out(template_frames.size());
  std::vector<absl::Status> status(template_frames.size());
  ParallelFor(0, static_cast<int>(template_frames.size()), [&](int f) {
    absl::StatusOr<Positions> d =
        at_moving.InterpolatePositions(template_frames[f] - template_neutral);
    if (!d.ok()) {
      status[f] = d.status();
      return;
    }
    absl::StatusOr<Positions> moved = at_moving.ToTargetDisplacements(*d);
    if (!moved.ok()) {
      status[f] = moved.status();
      return;
    }
    out[f] = target_neutral;
    if (!complete) {
      for (size_t k = 0; k < moving.size(); ++k)
        out[f].row(moving[k]) += moved->row(static_cast<Eigen::Index>(k));
      return;
    }
    Positions all = Positions::Zero(target_neutral.rows(), 3);
    for (size_t k = 0; k < moving.size(); ++k)
      all.row(moving[k]) = moved->row(static_cast<Eigen::Index>(k));
    status[f] = correspondence.Complete(&all);
    out[f] += all;
  });
  for (const absl::Status& s : status) NFDT_RETURN_IF_ERROR(s);
  return out;
}

}  // namespace nfdt
