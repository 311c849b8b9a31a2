// The datagen job over a subject database: every expression and sequence
// frame of every subject is projected onto the template's patch model and
// written as one shard per subject (see dataset.h). Resumable: whole shards
// of an earlier run are verified and kept when they were made from the same
// rig, settings and capture files (the dataset's shards.tsv records a key of
// them per shard).
#ifndef NFDT_CORE_DATAGEN_PIPELINE_H_
#define NFDT_CORE_DATAGEN_PIPELINE_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/base/progress.h"
#include "core/datagen/patch_model.h"
#include "core/datagen/projection.h"

namespace nfdt {

struct DatagenOptions {
  std::string template_path;  // rig: .glb with morph targets or OBJ folder
  std::string database_dir;   // subject database (core/io/eval_set.h layout)
  std::string out_dir;        // dataset folder to write
  // Folder of true template expressions (WORLD/truth layout); "" = the
  // database's sibling "truth" folder when it exists, else none.
  std::string truth_dir;
  bool use_truth = true;  // false: never look for truth
  // Only these subjects of the database, by folder name (empty: all); a name
  // the database lacks is an error naming it. Then only those of this split
  // ("train" or "heldout"; "": any). The dataset lists what it holds, so a
  // dataset of the held-out people alone serves `nfdt eval --dataset`.
  std::vector<std::string> subjects;
  std::string split;
  PatchOptions patches;
  ProjectionOptions projection;
  int threads = 0;     // <= 0: all hardware threads
  bool resume = true;  // keep verified shards of an earlier run, same inputs
  ProgressCallback progress;  // called after every sample (may be empty)

  absl::Status Validate() const;
};

// Per subject figures (only for subjects computed in this run).
struct SubjectReport {
  std::string name;
  std::string split;
  int samples = 0;
  bool resumed = false;            // shard kept from an earlier run
  double mean_residual_mm = 0;     // |T* - T~|
  double mean_rigid_deg = 0;       // head rotation removed
  int truth_samples = 0;           // samples with a true template expression
  double mean_delta_error_mm = 0;  // |T~ - truth|
  double mean_patch_error_mm = 0;  // |T* - truth|
};

struct DatagenSummary {
  int subjects = 0;
  int subjects_resumed = 0;
  long long samples = 0;        // written in this run
  long long samples_total = 0;  // in the dataset, resumed included
  int patches = 0;
  int shapes = 0;
  double time_s = 0;
  double samples_per_second = 0;
  double mean_solver_iterations = 0;
  double mean_residual_mm = 0;
  std::string truth_dir;  // "" when no truth was used
  long long truth_samples = 0;
  double mean_delta_error_mm = 0;  // T~ vs truth, over truth_samples
  double mean_patch_error_mm = 0;  // T* vs truth
  std::vector<SubjectReport> per_subject;

  // A few lines for a terminal.
  std::string Report() const;
};

// Runs the job. Refuses a subject whose meshes do not match the template's
// vertex count or connectivity, naming the file (FAILED_PRECONDITION).
absl::StatusOr<DatagenSummary> RunDatagen(const DatagenOptions& options);

}  // namespace nfdt

#endif  // NFDT_CORE_DATAGEN_PIPELINE_H_
