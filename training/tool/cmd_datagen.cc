// nfdt datagen: turns a subject database into a training dataset (paper
// Section 3.1): delta transfer, then projection onto the template's patch
// blendshape model; one shard per subject, resumable.

#include <cstdio>
#include <string>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_split.h"
#include "core/base/flags.h"
#include "core/datagen/pipeline.h"
#include "training/tool/cli.h"
#include "training/tool/command.h"

namespace nfdt::tool {
namespace {

int RunDatagenCommand(const std::vector<std::string>& args) {
  DatagenOptions o;
  bool no_truth = false, unbounded = false, no_rigid = false, no_resume = false;
  bool quiet = false;
  FlagSet flags("nfdt datagen",
                "Projects every expression and sequence frame of every subject "
                "onto the template's patch blendshape model and writes a "
                "training dataset (one shard per subject; resumes).");
  flags.String("template", &o.template_path,
               "template rig: .glb with morph targets or OBJ folder", true);
  flags.String("database", &o.database_dir, "subject database folder", true);
  flags.String("out", &o.out_dir, "dataset folder to write", true);
  flags.String(
      "truth", &o.truth_dir,
      "true template expressions (default: DATABASE/../truth if present)");
  flags.Bool("no-truth-report", &no_truth, "do not look for truth");
  std::string subjects;
  flags.String("subjects", &subjects,
               "only these subjects, comma-separated folder names (default: "
               "all)");
  flags.String("split", &o.split,
               "only the subjects of this split: train or heldout (default: "
               "any)");
  flags.Int("patches", &o.patches.num_patches, "number of patches K");
  flags.Int("overlap-rings", &o.patches.overlap_rings,
            "vertex rings by which neighbouring patches overlap");
  flags.Double("consistency", &o.projection.consistency_weight,
               "weight of agreement between overlapping patches");
  flags.Double("regularization", &o.projection.regularization,
               "L2 weight on patch weights (mm^2 per unit weight^2)");
  flags.Double("temporal", &o.projection.temporal_weight,
               "temporal smoothness of sequences (0 = frames independent)");
  flags.Double("lower-bound", &o.projection.lower_bound, "lower weight bound");
  flags.Double("upper-bound", &o.projection.upper_bound, "upper weight bound");
  flags.Bool("unbounded", &unbounded, "solve without weight bounds");
  flags.Bool("no-rigid", &no_rigid, "keep the captures' rigid head motion");
  flags.Double("stable-fraction", &o.projection.stable_fraction,
               "fraction of least-moving vertices used to remove head motion");
  flags.String(
      "linear-solver", &o.projection.linear_solver,
      "sparse_normal_cholesky | dense_normal_cholesky | dense_qr | cgnr");
  flags.Int("max-iterations", &o.projection.max_iterations,
            "Ceres iterations per sample");
  flags.Int("threads", &o.threads, "worker threads (0 = all cores)");
  flags.Bool("no-resume", &no_resume, "recompute shards of an earlier run");
  flags.Bool("quiet", &quiet, "no progress line");
  if (int code = ParseOrExit(flags, args); code >= 0) return code;
  o.use_truth = !no_truth;
  for (absl::string_view name :
       absl::StrSplit(subjects, ',', absl::SkipWhitespace())) {
    o.subjects.emplace_back(absl::StripAsciiWhitespace(name));
  }
  o.projection.bounded = !unbounded;
  o.projection.remove_rigid_motion = !no_rigid;
  o.resume = !no_resume;
  if (absl::Status v = o.Validate(); !v.ok()) return FailFlags(v, "datagen");
  if (!quiet) o.progress = TerminalProgress();
  absl::StatusOr<DatagenSummary> s = RunDatagen(o);
  if (!s.ok()) {
    std::fputc('\n', stderr);
    return Fail(s.status());
  }
  std::fputs(s->Report().c_str(), stdout);
  for (const SubjectReport& r : s->per_subject) {
    if (r.resumed) {
      std::printf("  %-16s %-8s kept from an earlier run\n", r.name.c_str(),
                  r.split.c_str());
      continue;
    }
    std::printf("  %-16s %-8s %5d samples, |T*-T~| %.3f mm, head %.2f deg",
                r.name.c_str(), r.split.c_str(), r.samples, r.mean_residual_mm,
                r.mean_rigid_deg);
    if (r.truth_samples > 0) {
      std::printf(", vs truth T~ %.3f mm T* %.3f mm", r.mean_delta_error_mm,
                  r.mean_patch_error_mm);
    }
    std::printf("\n");
  }
  std::printf("wrote %s\n", o.out_dir.c_str());
  return kExitOk;
}

}  // namespace

NFDT_REGISTER_COMMAND("datagen",
                      "training data: project a subject database onto the "
                      "template's patch blendshape model",
                      RunDatagenCommand);

}  // namespace nfdt::tool
