// Evaluation sets and subject databases on disk: plain folders of meshes and
// point caches with a JSON manifest, so a studio can build its own from real
// captures and the synthetic world writes the same layout.
//
// Subject database (datagen input):
//   DB/<subject>/neutral.obj                 the subject's neutral
//   DB/<subject>/expressions/<name>.obj      static expressions (same topology)
//   DB/<subject>/sequences/<name>.pc2        animated sequences (point caches)
//   DB/<subject>/split                       optional: one word, "train" or
//   "heldout"
//   DB/prompts.json                          optional: the capture session's
//   prompt sheet (core/io/prompt_sheet.h), for `nfdt train --prompt-sheet`
//
// Evaluation set (nfdt eval input): EVAL/manifest.json lists cases; each case
// is
//   EVAL/<case>/target_neutral.obj           the target character (any
//   topology) EVAL/<case>/template_frames.pc2          the template performing
//   (template topology) EVAL/<case>/ground_truth.pc2             the target
//   performing (target topology)
//   EVAL/<case>/case.json                    optional: {"scored_vertices":
//   N (only the target's first N vertices are scored), "delivered": true (the
//   target is a character as delivered, registered with its head found, not
//   a subject in the template's frame), "units": "cm" (the target's and the
//   ground truth's: mm, cm, dm, in or m; errors are reported in mm)}
// and manifest.json: {"template": "<path to template rig, relative to EVAL>",
//   "units": "mm", "cases": [{"name": "...", "kind": "static|sequence|
//   interpolation|irregular|creature|body|production", "subject": "...",
//   "frames": N},
//   ...]}
#ifndef NFDT_CORE_IO_EVAL_SET_H_
#define NFDT_CORE_IO_EVAL_SET_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace nfdt {

struct SubjectEntry {
  std::string name;
  std::string folder;
  std::string neutral_path;
  std::vector<std::string> expression_paths;  // sorted by name
  std::vector<std::string> sequence_paths;    // sorted by name
  std::string split;                          // "train", "heldout" or ""
};

// Lists the subjects of a database folder (sorted by name) without reading
// meshes. Errors name the folder or the subject missing its neutral.
absl::StatusOr<std::vector<SubjectEntry>> ListSubjects(
    const std::string& database_dir);

struct EvalCase {
  std::string name;
  std::string kind;     // static, sequence, interpolation, irregular, creature
  std::string subject;  // "" when not from a subject
  std::string folder;   // absolute or relative to the working directory
};

struct EvalSet {
  std::string folder;
  std::string template_rig_path;  // resolved path of the template rig
  std::vector<EvalCase> cases;
};

absl::StatusOr<EvalSet> ReadEvalSet(const std::string& eval_dir);
absl::Status WriteEvalSetManifest(const EvalSet& set);

struct EvalCaseData {
  Mesh target_neutral;
  std::vector<Positions> template_frames;  // template topology
  std::vector<Positions> ground_truth;     // target topology, same count
  int scored_vertices = -1;  // the first N target vertices scored; -1: all
  bool delivered = false;    // a whole character as delivered (case.json)
  // Millimetres per unit of target_neutral and ground_truth (case.json
  // "units"); template_frames are millimetres.
  double unit_mm = 1;
};
absl::StatusOr<EvalCaseData> ReadEvalCase(const EvalCase& eval_case);
absl::Status WriteEvalCase(const std::string& folder, const EvalCaseData& data);

}  // namespace nfdt

#endif  // NFDT_CORE_IO_EVAL_SET_H_
