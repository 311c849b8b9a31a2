// The transfer methods `nfdt eval` and `nfdt render` run, chosen by flag:
// the baselines (delta, dt, dt-anchor) and the model's rows (prior: the
// model's identity prior alone; network: a model trained without a prior,
// the paper's form; nfdt: the shipped model), each refusing a template
// other than its model's unless --map-template.
#ifndef NFDT_TRAINING_TOOL_METHODS_H_
#define NFDT_TRAINING_TOOL_METHODS_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/base/flags.h"
#include "core/nn/engine.h"
#include "training/evaluation/evaluation.h"

namespace nfdt::tool {

struct MethodFlags {
  // Comma-separated names, or "all" (every method; a model row without its
  // model file says "n/a" and why).
  std::string methods = "all";
  std::string model = "models/default.nfdt";
  std::string network_model;  // the "network" row's model (no prior)
  std::string device = "cpu";
  // Frames authored against another neutral of the model's topology are
  // moved onto the model's template (frame - given + model neutral) instead
  // of being refused.
  bool map_template = false;
  // TargetOptions::correction_smoothing_mm for targets of another topology.
  double correction_smoothing_mm = TargetOptions().correction_smoothing_mm;

  void Add(FlagSet& flags);
};

// Every method name --method accepts, in table order.
const std::vector<std::string>& MethodNames();

// The methods `flags.methods` names, in table order. INVALID_ARGUMENT
// (starting with "--method") naming an unknown one, or starting with
// "--correction-smoothing-mm" for a negative or non-finite width.
absl::StatusOr<std::vector<Method>> SelectMethods(const MethodFlags& flags);

// One model through the engine as a method named `name`: unavailable (with
// the reason) when the model is missing or does not load. Its
// check_template refuses (FAILED_PRECONDITION, core/geometry/
// template_match.h) a template neutral that is not the model's, unless
// `map_template`, when its transfer maps the frames onto the model's.
// Targets of another topology are registered with
// `correction_smoothing_mm` (TargetOptions).
Method MakeModelMethod(const std::string& name, const std::string& model_path,
                       const std::string& device, EngineOptions::Output output,
                       bool map_template, double correction_smoothing_mm);

}  // namespace nfdt::tool

#endif  // NFDT_TRAINING_TOOL_METHODS_H_
