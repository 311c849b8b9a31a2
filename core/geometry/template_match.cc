#include "core/geometry/template_match.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace nfdt {

absl::StatusOr<TemplateDistance> MeasureTemplateDistance(const Mesh& a,
                                                         const Mesh& b) {
  for (const Mesh* m : {&a, &b}) {
    const auto bad = FindNonFinite(m->positions);
    if (bad.first >= 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("template neutral vertex ", bad.first,
                       " has a non-finite coordinate"));
    }
  }
  TemplateDistance d;
  d.same_topology = a.num_vertices() == b.num_vertices() &&
                    TopologyHash(a.num_vertices(), a.faces) ==
                        TopologyHash(b.num_vertices(), b.faces);
  if (a.num_vertices() != b.num_vertices() || a.num_vertices() == 0) return d;
  const Eigen::VectorXd dist = (a.positions - b.positions).rowwise().norm();
  d.mean_mm = dist.mean();
  Eigen::Index at = 0;
  d.max_mm = dist.maxCoeff(&at);
  d.max_vertex = static_cast<int>(at);
  return d;
}

absl::Status CheckTemplateMatches(const Mesh& model_template,
                                  const std::string& model_name,
                                  const Mesh& given,
                                  const std::string& given_name,
                                  double tolerance_mm) {
  absl::StatusOr<TemplateDistance> d =
      MeasureTemplateDistance(model_template, given);
  if (!d.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat(given_name, ": ", d.status().message()));
  }
  if (model_template.num_vertices() != given.num_vertices()) {
    return absl::FailedPreconditionError(absl::StrCat(
        given_name, ": template neutral has ", given.num_vertices(),
        " vertices, the template of ", model_name, " has ",
        model_template.num_vertices(),
        ": frames of another template cannot go through this model"));
  }
  if (!d->same_topology) {
    return absl::FailedPreconditionError(
        absl::StrCat(given_name, ": template neutral has the vertex count of ",
                     model_name, "'s template but other faces"));
  }
  if (d->max_mm <= tolerance_mm) return absl::OkStatus();
  return absl::FailedPreconditionError(absl::StrFormat(
      "%s: template neutral differs from the template %s was trained for by "
      "up to %.3f mm (vertex %d; mean %.3f mm, tolerance %.3f mm): the model "
      "would read the difference as expression on every frame. Map the "
      "frames onto the model's template (--map-template: frame - given "
      "neutral + the model's neutral) or use the model trained for this "
      "template",
      given_name, model_name, d->max_mm, d->max_vertex, d->mean_mm,
      tolerance_mm));
}

absl::StatusOr<std::vector<Positions>> MapFramesToTemplate(
    const std::vector<Positions>& frames, const Positions& given,
    const Positions& model_template) {
  if (given.rows() != model_template.rows()) {
    return absl::InvalidArgumentError(
        absl::StrCat("map template: the given neutral has ", given.rows(),
                     " vertices, the model's ", model_template.rows()));
  }
  std::vector<Positions> out;
  out.reserve(frames.size());
  for (size_t f = 0; f < frames.size(); ++f) {
    if (frames[f].rows() != given.rows()) {
      return absl::InvalidArgumentError(
          absl::StrCat("map template: frame ", f, " has ", frames[f].rows(),
                       " vertices, the template ", given.rows()));
    }
    out.push_back(frames[f] - given + model_template);
  }
  return out;
}

}  // namespace nfdt
