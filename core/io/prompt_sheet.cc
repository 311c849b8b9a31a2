#include "core/io/prompt_sheet.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/base/files.h"
#include "core/base/status_macros.h"
#include "core/io/io_internal.h"
#include "nlohmann/json.hpp"

namespace nfdt {
namespace {

using json = nlohmann::json;

// Unique non-empty names, shapes named, weights finite in [0, 1]; `where`
// prefixes every message (the file).
absl::Status CheckSheet(const std::string& where, const PromptSheet& sheet) {
  for (size_t i = 0; i < sheet.size(); ++i) {
    const Prompt& p = sheet[i];
    if (p.name.empty())
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": prompt ", i, " has an empty name"));
    if (i > 0 && sheet[i - 1].name == p.name)
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": prompt '", p.name, "' appears twice"));
    for (const auto& [shape, w] : p.weights) {
      if (shape.empty())
        return absl::InvalidArgumentError(absl::StrCat(
            where, ": prompt '", p.name, "' has an empty shape name"));
      if (!std::isfinite(w) || w < 0 || w > 1)
        return absl::InvalidArgumentError(
            absl::StrCat(where, ": prompt '", p.name, "' shape '", shape,
                         "': weight ", w, " is not in [0, 1]"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<PromptSheet> ReadPromptSheet(const std::string& path) {
  NFDT_ASSIGN_OR_RETURN(json doc, io_internal::ReadJsonFile(path));
  if (!doc.is_object() || !doc.contains("prompts") ||
      !doc["prompts"].is_object())
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": expected an object with a \"prompts\" object"));
  PromptSheet sheet;
  for (const auto& [name, weights] : doc["prompts"].items()) {
    if (!weights.is_object())
      return absl::InvalidArgumentError(absl::StrCat(
          path, ": prompt '", name, "' must map shape names to weights"));
    Prompt p;
    p.name = name;
    for (const auto& [shape, w] : weights.items()) {
      if (!w.is_number())
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": prompt '", name, "' shape '", shape,
                         "': the weight is not a number"));
      p.weights.emplace_back(shape, w.get<double>());
    }
    sheet.push_back(std::move(p));
  }
  // nlohmann's object keeps keys sorted and unique.
  NFDT_RETURN_IF_ERROR(CheckSheet(path, sheet));
  return sheet;
}

absl::Status WritePromptSheet(const std::string& path,
                              const PromptSheet& sheet) {
  PromptSheet sorted = sheet;
  std::sort(sorted.begin(), sorted.end(),
            [](const Prompt& a, const Prompt& b) { return a.name < b.name; });
  NFDT_RETURN_IF_ERROR(CheckSheet(path, sorted));
  json prompts = json::object();
  for (const Prompt& p : sorted) {
    json w = json::object();
    for (const auto& [shape, weight] : p.weights) w[shape] = weight;
    prompts[p.name] = w;
  }
  const json doc = {{"units", "rig weights"}, {"prompts", prompts}};
  return WriteFileAtomically(path, doc.dump(1) + "\n");
}

absl::StatusOr<Positions> PoseRig(const Rig& rig, const Prompt& prompt) {
  Positions posed = rig.neutral.positions;
  for (const auto& [shape, w] : prompt.weights) {
    const int k = rig.FindShape(shape);
    if (k < 0)
      return absl::InvalidArgumentError(
          absl::StrCat("prompt '", prompt.name,
                       "': the template rig has no "
                       "shape '",
                       shape, "'"));
    posed += w * (rig.shapes[k].positions - rig.neutral.positions);
  }
  return posed;
}

}  // namespace nfdt
