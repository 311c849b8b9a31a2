// A capture session's prompt sheet: what every person of a subject database
// was asked to perform, as weights of the template rig's named shapes. A
// studio that captures its people from one FACS-style list (and built the
// template's rig from the same list) knows how the template performs each
// prompt: its rig posed by the prompt's weights. `nfdt synth` writes the
// synthetic world's sheet as DATABASE/prompts.json; `nfdt train
// --prompt-sheet` puts the posed rig on the template side of the database's
// expressions of those names (TrainerOptions::prompt_sheet).
//
// File (JSON): {"units": "rig weights",
//               "prompts": {"<expression name>": {"<shape>": w, ...}, ...}}
// The expression name is the database file's stem ("expr_00" for
// DB/<subject>/expressions/expr_00.obj); each weight is finite, in [0, 1].
#ifndef NFDT_CORE_IO_PROMPT_SHEET_H_
#define NFDT_CORE_IO_PROMPT_SHEET_H_

#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace nfdt {

struct Prompt {
  std::string name;  // the database expression's stem
  std::vector<std::pair<std::string, double>> weights;  // shape, weight
};
using PromptSheet = std::vector<Prompt>;  // sorted by name, names unique

// INVALID_ARGUMENT naming the file, the prompt and the field for anything
// malformed (not JSON, no "prompts" object, a weight not a number in [0, 1],
// an empty shape name); NOT_FOUND when the file is missing.
absl::StatusOr<PromptSheet> ReadPromptSheet(const std::string& path);
// Written atomically; names and weights checked as ReadPromptSheet does.
absl::Status WritePromptSheet(const std::string& path,
                              const PromptSheet& sheet);

// The rig posed by a prompt: neutral + sum of w (shape - neutral), #V by 3
// mm. INVALID_ARGUMENT naming the prompt and the shape the rig lacks.
absl::StatusOr<Positions> PoseRig(const Rig& rig, const Prompt& prompt);

}  // namespace nfdt

#endif  // NFDT_CORE_IO_PROMPT_SHEET_H_
