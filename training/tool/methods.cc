#include "training/tool/methods.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "core/base/files.h"
#include "core/geometry/template_match.h"

namespace nfdt::tool {

void MethodFlags::Add(FlagSet& flags) {
  flags.String("method", &methods,
               absl::StrCat("comma-separated methods or all: ",
                            absl::StrJoin(MethodNames(), ", ")));
  flags.String("model", &model, "nfdt model file (rows prior and nfdt)");
  flags.String("network-model", &network_model,
               "row network: a model trained without --identity-prior on "
               "the same data (the paper's form); n/a when not given");
  flags.String("device", &device, "model device (cpu, cuda)");
  flags.Bool("map-template", &map_template,
             "frames authored against another neutral of the model's "
             "topology: move them onto the model's template (frame - given "
             "neutral + model neutral) instead of refusing");
  flags.Double("correction-smoothing-mm", &correction_smoothing_mm,
               "rows prior, network and nfdt on targets of another "
               "topology: smooth what the model adds to delta transfer over "
               "the target's surface by a heat kernel of about this width in "
               "mm (0: off)");
}

const std::vector<std::string>& MethodNames() {
  static const auto* names = new std::vector<std::string>{
      "delta", "dt", "dt-anchor", "prior", "network", "nfdt"};
  return *names;
}

Method MakeModelMethod(const std::string& name, const std::string& model_path,
                       const std::string& device, EngineOptions::Output output,
                       bool map_template, double correction_smoothing_mm) {
  Method m;
  m.name = name;
  if (model_path.empty()) {
    m.unavailable = "no model given";
    return m;
  }
  if (!FileExists(model_path)) {
    m.unavailable = "no model at " + model_path;
    return m;
  }
  EngineOptions options;
  options.device = device;
  options.output = output;
  absl::StatusOr<std::unique_ptr<Engine>> engine =
      Engine::Load(model_path, options);
  if (!engine.ok()) {
    m.unavailable =
        absl::StrCat("model not loaded: ", engine.status().message());
    return m;
  }
  std::shared_ptr<Engine> shared(std::move(*engine));
  if (name == "network" && shared->info().identity_prior > 0) {
    m.unavailable = absl::StrCat(
        model_path,
        " has an identity prior: the network row is a model trained without "
        "--identity-prior");
    return m;
  }
  m.check_template = [shared, model_path, map_template](
                         const Mesh& tmpl, const std::string& source) {
    const Mesh& own = shared->template_rig().neutral;
    absl::Status s = CheckTemplateMatches(own, model_path, tmpl, source);
    // Mapping needs the model's topology; a farther neutral is mapped.
    if (!s.ok() && map_template && own.num_vertices() == tmpl.num_vertices() &&
        TopologyHash(own.num_vertices(), own.faces) ==
            TopologyHash(tmpl.num_vertices(), tmpl.faces)) {
      return absl::OkStatus();
    }
    return s;
  };
  m.transfer = [shared, map_template, correction_smoothing_mm](
                   const Mesh& tmpl, const Mesh& target,
                   const std::vector<Positions>& frames,
                   bool delivered) -> absl::StatusOr<std::vector<Positions>> {
    const Mesh& own = shared->template_rig().neutral;
    if (own.num_vertices() != tmpl.num_vertices()) {
      return absl::FailedPreconditionError(absl::StrCat(
          "model template has ", own.num_vertices(),
          " vertices, the evaluation template ", tmpl.num_vertices()));
    }
    std::vector<Positions> mapped;
    const std::vector<Positions>* input = &frames;
    if (map_template) {
      absl::StatusOr<std::vector<Positions>> m =
          MapFramesToTemplate(frames, tmpl.positions, own.positions);
      if (!m.ok()) return m.status();
      mapped = *std::move(m);
      input = &mapped;
    }
    TargetOptions registered;  // database subjects: the template's frame
    registered.keep_pose = !delivered;
    registered.correction_smoothing_mm = correction_smoothing_mm;
    absl::StatusOr<std::string> id = shared->RegisterTarget(target, registered);
    if (!id.ok()) return id.status();
    absl::StatusOr<std::vector<Positions>> d = shared->Transfer(*id, *input);
    if (!d.ok()) return d.status();
    for (Positions& p : *d) p += target.positions;
    return d;
  };
  return m;
}

absl::StatusOr<std::vector<Method>> SelectMethods(const MethodFlags& flags) {
  if (!(flags.correction_smoothing_mm >= 0) ||
      !std::isfinite(flags.correction_smoothing_mm))
    return absl::InvalidArgumentError(
        "--correction-smoothing-mm: must be finite and >= 0 (0: off)");
  std::vector<std::string> wanted;
  for (absl::string_view part : absl::StrSplit(flags.methods, ',')) {
    const std::string name(part);
    if (name == "all") {
      wanted = MethodNames();
      continue;
    }
    const auto& names = MethodNames();
    if (std::find(names.begin(), names.end(), name) == names.end()) {
      return absl::InvalidArgumentError(
          absl::StrCat("--method: '", name, "' is not one of all, ",
                       absl::StrJoin(names, ", ")));
    }
    wanted.push_back(name);
  }
  std::vector<Method> methods;
  for (const std::string& name : MethodNames()) {
    if (std::find(wanted.begin(), wanted.end(), name) == wanted.end()) continue;
    if (name == "delta") methods.push_back(DeltaMethod());
    if (name == "dt") methods.push_back(DeformationTransferMethod(false));
    if (name == "dt-anchor") methods.push_back(DeformationTransferMethod(true));
    if (name == "prior") {
      methods.push_back(
          MakeModelMethod(name, flags.model, flags.device,
                          EngineOptions::Output::kIdentityPriorOnly,
                          flags.map_template, flags.correction_smoothing_mm));
    }
    if (name == "network") {
      methods.push_back(MakeModelMethod(name, flags.network_model, flags.device,
                                        EngineOptions::Output::kModel,
                                        flags.map_template,
                                        flags.correction_smoothing_mm));
    }
    if (name == "nfdt") {
      methods.push_back(MakeModelMethod(
          name, flags.model, flags.device, EngineOptions::Output::kModel,
          flags.map_template, flags.correction_smoothing_mm));
    }
  }
  return methods;
}

}  // namespace nfdt::tool
