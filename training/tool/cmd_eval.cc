// nfdt eval: errors of delta transfer, deformation transfer and the network
// against ground truth, as the paper's Table 1, on an evaluation set (the
// synthetic world's eval/ by default) or on one case given by files.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "core/base/files.h"
#include "core/io/mesh_io.h"
#include "core/nn/engine.h"
#include "training/evaluation/evaluation.h"
#include "training/tool/cli.h"
#include "training/tool/methods.h"

namespace nfdt::tool {

namespace {

void PrintTable(const EvalReport& r) {
  std::printf("%-9s %-21s %6s %7s %9s %9s %9s %9s\n", "method", "kind", "cases",
              "frames", "mean mm", "area mm", "median", "std");
  for (const TableRow& row : r.rows) {
    if (!row.note.empty()) {
      std::printf("%-9s %-21s %s\n", row.method.c_str(), row.kind.c_str(),
                  row.note.c_str());
    } else {
      std::printf("%-9s %-21s %6d %7d %9.3f %9.3f %9.3f %9.3f\n",
                  row.method.c_str(), row.kind.c_str(), row.cases,
                  row.stats.frames, row.stats.mean_mm, row.stats.area_mean_mm,
                  row.stats.median_mm, row.stats.std_mm);
    }
  }
  for (const CaseResult& c : r.cases) {
    if (c.note.rfind("failed", 0) == 0) {
      std::fprintf(stderr, "warning: %s / %s: %s\n", c.case_name.c_str(),
                   c.method.c_str(), c.note.c_str());
    }
  }
}

void PrintWorldsTable(const WorldsSummary& w) {
  std::printf("over %zu worlds:\n%-9s %-21s %6s %9s %8s %8s %8s %8s %8s %8s\n",
              w.sources.size(), "method", "kind", "worlds", "mean mm", "std",
              "min", "max", "/delta", "/dt", "area mm");
  for (const WorldsRow& r : w.rows) {
    if (r.worlds == 0) {
      std::printf("%-9s %-21s %s\n", r.method.c_str(), r.kind.c_str(),
                  r.note.c_str());
      continue;
    }
    auto ratio = [](double x) {
      return x > 0 ? absl::StrFormat("%8.3f", x) : std::string("       -");
    };
    std::printf("%-9s %-21s %6d %9.3f %8.3f %8.3f %8.3f %s %s %8.3f\n",
                r.method.c_str(), r.kind.c_str(), r.worlds, r.mean_mm, r.std_mm,
                r.min_mm, r.max_mm, ratio(r.to_delta).c_str(),
                ratio(r.to_dt).c_str(), r.area_mean_mm);
  }
}

// --worlds: each world's eval set into OUT/<world folder name>/, then the
// summary over worlds into OUT/summary.{md,json}.
int RunWorlds(const std::string& worlds, const std::vector<Method>& methods,
              const EvalOptions& options, const std::string& out) {
  std::vector<EvalReport> reports;
  for (absl::string_view part : absl::StrSplit(worlds, ',')) {
    const std::string world(part);
    absl::StatusOr<EvalReport> r =
        EvaluateEvalSet(world + "/eval", methods, options);
    if (!r.ok()) return Fail(r.status());
    std::string name = std::filesystem::path(world).filename().string();
    if (name.empty())
      name = std::filesystem::path(world).parent_path().filename().string();
    if (absl::Status s = WriteReport(*r, out + "/" + name); !s.ok())
      return Fail(s);
    std::printf("%s:\n", world.c_str());
    PrintTable(*r);
    reports.push_back(*std::move(r));
  }
  const WorldsSummary summary = SummarizeWorlds(reports);
  PrintWorldsTable(summary);
  absl::Status s = WriteFileAtomically(out + "/summary.md", summary.Markdown());
  if (s.ok()) s = WriteFileAtomically(out + "/summary.json", summary.Json());
  if (!s.ok()) return Fail(s);
  std::printf("wrote %s/summary.md, %s/summary.json and one folder per world\n",
              out.c_str(), out.c_str());
  return kExitOk;
}

int RunEval(const std::vector<std::string>& args) {
  FlagSet flags("nfdt eval",
                "Per-vertex errors (mm) of delta transfer, deformation "
                "transfer and nfdt against ground truth, per case kind.");
  std::string world = "world", eval_dir, out = "eval-results", render_dir;
  MethodFlags method_flags;
  std::string template_path, template_frames, target_neutral, ground_truth,
      kind = "static";
  double max_error_mm = 10;
  int subjects = -1, threads = 0;
  flags.String("world", &world, "synthetic world folder (its eval/ is used)");
  flags.String("eval", &eval_dir, "evaluation set folder (overrides --world)");
  std::string worlds;
  flags.String("worlds", &worlds,
               "comma-separated worlds (e.g. the test worlds of nfdt synth "
               "--test-world 1..3): each world's tables, then their mean "
               "and spread over the worlds (OUT/summary.md)");
  std::string dataset;
  flags.String("dataset", &dataset,
               "instead: the held-out subjects' pairs of a datagen dataset "
               "(the paper's protocol: T* in, captured S_P as truth)");
  std::string target_database;
  flags.String("target-database", &target_database,
               "with --dataset: the held-out subjects' captures on another "
               "topology (a database folder, e.g. WORLD/eval/"
               "irregular_captures); adds the pairs-*-retopo rows");
  flags.String("out", &out, "folder for eval.md and eval.json");
  flags.String("render", &render_dir,
               "folder for heat maps of the worst and median frames");
  method_flags.Add(flags);
  flags.String("template", &template_path,
               "template rig or neutral for a single case (default: the "
               "world's template/rig.glb)");
  flags.String("template-frames", &template_frames,
               "single case: template frames (pc2, folder, pattern, glb)");
  flags.String("target-neutral", &target_neutral,
               "single case: target neutral");
  flags.String("ground-truth", &ground_truth, "single case: target frames");
  flags.String("kind", &kind, "single case: its kind in the table");
  flags.Double("max-error-mm", &max_error_mm, "top of the heat-map scale");
  flags.Int("subjects", &subjects,
            "only the first N held-out subjects' cases (-1: all; the "
            "creature is always kept)");
  AddThreadsFlag(flags, &threads);
  if (int rc = ParseOrExit(flags, args); rc >= 0) return rc;
  if (absl::Status s = ApplyThreadsFlag(threads); !s.ok()) return Fail(s);
  if (!target_database.empty() && dataset.empty()) {
    return Fail(absl::InvalidArgumentError(
        "--target-database goes with --dataset (it holds the truth for the "
        "dataset's held-out pairs)"));
  }

  absl::StatusOr<std::vector<Method>> methods = SelectMethods(method_flags);
  if (!methods.ok()) return Fail(methods.status());
  EvalOptions options;
  options.render_dir = render_dir;
  options.max_error_mm = max_error_mm;
  options.max_subjects = subjects;
  options.target_database = target_database;
  options.progress = TerminalProgress();

  if (!worlds.empty()) {
    if (!dataset.empty() || !eval_dir.empty()) {
      return Fail(
          absl::InvalidArgumentError("--worlds: not with --dataset or --eval"));
    }
    return RunWorlds(worlds, *methods, options, out);
  }
  absl::StatusOr<EvalReport> report;
  const bool single = !template_frames.empty() || !target_neutral.empty() ||
                      !ground_truth.empty();
  if (single) {
    if (template_frames.empty() || target_neutral.empty() ||
        ground_truth.empty()) {
      return Fail(absl::InvalidArgumentError(
          "--template-frames, --target-neutral and --ground-truth go "
          "together"));
    }
    if (template_path.empty()) template_path = world + "/template/rig.glb";
    absl::StatusOr<Rig> rig = ReadRig(template_path);
    Mesh tmpl;
    if (rig.ok()) {
      tmpl = rig->neutral;
    } else {
      absl::StatusOr<Mesh> mesh = ReadMesh(template_path);
      if (!mesh.ok()) return Fail(rig.status());
      tmpl = *std::move(mesh);
    }
    NamedCase c;
    c.info.name = "case";
    c.info.kind = kind;
    absl::StatusOr<Mesh> target = ReadMesh(target_neutral);
    if (!target.ok()) return Fail(target.status());
    c.data.target_neutral = *std::move(target);
    absl::StatusOr<std::vector<Positions>> frames =
        ReadFrames(template_frames, tmpl.num_vertices());
    if (!frames.ok()) return Fail(frames.status());
    c.data.template_frames = *std::move(frames);
    absl::StatusOr<std::vector<Positions>> truth =
        ReadFrames(ground_truth, c.data.target_neutral.num_vertices());
    if (!truth.ok()) return Fail(truth.status());
    c.data.ground_truth = *std::move(truth);
    report = EvaluateCases(tmpl, {c}, *methods, options, template_path);
  } else if (!dataset.empty()) {
    report = EvaluateDatasetPairs(dataset, *methods, options);
  } else {
    if (eval_dir.empty()) eval_dir = world + "/eval";
    report = EvaluateEvalSet(eval_dir, *methods, options);
  }
  if (!report.ok()) return Fail(report.status());
  PrintTable(*report);
  if (absl::Status s = WriteReport(*report, out); !s.ok()) return Fail(s);
  std::printf("wrote %s/eval.md, %s/eval.json", out.c_str(), out.c_str());
  if (!report->images.empty()) {
    std::printf(" and %zu images under %s", report->images.size(),
                render_dir.c_str());
  }
  std::printf("\n");
  return kExitOk;
}

}  // namespace

NFDT_REGISTER_COMMAND("eval",
                      "errors of delta / dt / nfdt against ground truth "
                      "(Table 1), heat maps",
                      RunEval);

}  // namespace nfdt::tool
