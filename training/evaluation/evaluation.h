// The evaluation harness: runs transfer methods on evaluation cases and
// measures them as the paper's Table 1 does (per-frame, per-vertex Euclidean
// error against ground truth, millimetres; mean, median and standard
// deviation pooled over all vertices of all frames), per method and case
// kind. Methods are functions, so the harness does not depend on the network
// (nfdt is passed in by the tool).
//
//   std::vector<Method> methods = {DeltaMethod(), DeformationTransferMethod()};
//   NFDT_ASSIGN_OR_RETURN(EvalReport r, EvaluateEvalSet("world/eval", methods,
//   {})); NFDT_RETURN_IF_ERROR(WriteReport(r, "results"));
#ifndef NFDT_TRAINING_EVALUATION_EVALUATION_H_
#define NFDT_TRAINING_EVALUATION_EVALUATION_H_

#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/base/progress.h"
#include "core/geometry/mesh.h"
#include "core/geometry/metrics.h"
#include "core/io/eval_set.h"
#include "training/evaluation/comparison.h"

namespace nfdt {

// Transfers template frames (each #Vtemplate by 3, mm) onto the target
// neutral; returns the target frames (absolute positions, #Vtarget by 3).
// `delivered` (EvalCaseData::delivered): the target is a whole character as
// a studio delivers it (its head found, aligned, units detected); else a
// subject of a registered database, in the template's frame and mm, kept as
// it is. A method that does not apply to a case returns FAILED_PRECONDITION
// with the reason ("topology differs"); the report shows "n/a: <reason>".
using TransferFn = std::function<absl::StatusOr<std::vector<Positions>>(
    const Mesh& template_neutral, const Mesh& target_neutral,
    const std::vector<Positions>& template_frames, bool delivered)>;

struct Method {
  std::string name;  // "delta", "dt", "nfdt"
  TransferFn transfer;
  // Non-empty: the method cannot run at all (e.g. "no model at
  // models/default.nfdt"); every row of it says so.
  std::string unavailable;
  // Optional: whether the method may run against this template neutral
  // (named `source` in messages: the rig's path); a model refuses a template
  // other than the one it was trained for. An error here fails the whole
  // evaluation before any case runs.
  std::function<absl::Status(const Mesh& template_neutral,
                             const std::string& source)>
      check_template;
};

// Delta transfer: per vertex for a target of the template's topology,
// through the surface correspondence (alignment + closest point) otherwise.
Method DeltaMethod();
// Deformation transfer (Sumner and Popovic 2004); n/a for another topology.
// "dt": the template's unmoved vertices hold the target's neutral, as
// practice runs it on blendshapes (the baseline of the tables); "dt-anchor"
// (anchor_mean): the unconstrained solve placed by those vertices' mean.
Method DeformationTransferMethod(bool anchor_mean = false);

struct EvalOptions {
  double max_error_mm = 10.0;  // heat-map scale
  std::string render_dir;      // non-empty: write worst/median frame images
  RenderOptions render;
  ProgressCallback progress;  // one unit per (case, method)
  // EvaluateEvalSet only: keep the cases of the first `max_subjects` subjects
  // in manifest order (-1: all). Cases of no subject or of the creature are
  // always kept, so a quick run still has every row.
  int max_subjects = -1;
  // EvaluateDatasetPairs only: a subject database (core/io/eval_set.h
  // layout) holding the held-out subjects' captures on another topology
  // (the synthetic world's eval/irregular_captures). Each held-out subject
  // then also gets cases of kinds "pairs-static-retopo" and
  // "pairs-sequence-retopo": the same T* in, the target neutral and ground
  // truth from that database, matched by subject and sample name.
  std::string target_database;
  absl::Status Validate() const;
};

struct CaseResult {
  std::string case_name, kind, method;
  std::string note;  // "" when it ran, else "n/a: ..." or "failed: ..."
  ErrorStats stats;
  std::vector<double> frame_mean_mm;  // per frame
  double seconds = 0;                 // transfer time for all frames
};

struct TableRow {
  std::string method, kind;
  std::string note;  // set when no case of this kind could run
  ErrorStats stats;  // pooled over the kind's cases
  int cases = 0;
};

struct EvalReport {
  std::string source;  // eval folder or "command line"
  std::vector<CaseResult> cases;
  std::vector<TableRow> rows;  // per method, per kind (kinds in fixed order)
  std::vector<std::string> images;  // files written under render_dir

  std::string Markdown() const;
  std::string Json() const;
};

struct NamedCase {
  EvalCase info;  // name and kind used; folder informative
  EvalCaseData data;
};

// Runs every method on every case. The template neutral is the template
// rig's neutral (named `template_source` in messages). Per-vertex error vectors
// stay in memory per kind, so very large sets should be split.
absl::StatusOr<EvalReport> EvaluateCases(
    const Mesh& template_neutral, const std::vector<NamedCase>& cases,
    const std::vector<Method>& methods, const EvalOptions& options,
    const std::string& template_source = "the evaluation template");

// Reads an evaluation set (core/io/eval_set.h layout) and its template rig,
// then evaluates case by case (one case's frames in memory at a time).
absl::StatusOr<EvalReport> EvaluateEvalSet(const std::string& eval_dir,
                                           const std::vector<Method>& methods,
                                           const EvalOptions& options);

// The paper's protocol on a dataset made by `nfdt datagen`: each held-out
// subject's static samples form one case of kind "pairs-static" and its
// sequence frames one of kind "pairs-sequence" (template frames T*, target
// neutral S0, ground truth the captured expressions S_P with rigid motion
// removed). Unlike the eval set, whose template frames are the template's own
// performance, T* carries the part of the subject's motion the template's
// blendshapes can imitate, so this measures what training optimises.
// max_subjects keeps the first N held-out subjects. With
// options.target_database, a held-out subject or sample missing there, or a
// capture whose vertex count is not its neutral's, is an error naming it.
absl::StatusOr<EvalReport> EvaluateDatasetPairs(
    const std::string& dataset_dir, const std::vector<Method>& methods,
    const EvalOptions& options);

// Writes eval.md and eval.json into out_dir (created), atomically.
absl::Status WriteReport(const EvalReport& report, const std::string& out_dir);

// Several test worlds' reports (the same methods) as one table: per method
// and kind the mean over worlds of each world's pooled mean error, its
// spread (sample standard deviation over worlds, min, max) and the ratio of
// that mean to delta's and dt's. A row a world could not run (n/a) is left
// out of that world's figures; `worlds` counts the worlds in it.
struct WorldsRow {
  std::string method, kind, note;  // note: every world n/a (the first note)
  int worlds = 0;
  double mean_mm = 0, std_mm = 0, min_mm = 0, max_mm = 0;
  double area_mean_mm = 0;         // mean over worlds of ErrorStats's
  double to_delta = 0, to_dt = 0;  // 0: no such baseline row
};
struct WorldsSummary {
  std::vector<std::string> sources;  // one per world
  std::vector<WorldsRow> rows;       // method then kind, in report order
  std::string Markdown() const;
  std::string Json() const;
};
WorldsSummary SummarizeWorlds(const std::vector<EvalReport>& reports);

}  // namespace nfdt

#endif  // NFDT_TRAINING_EVALUATION_EVALUATION_H_
