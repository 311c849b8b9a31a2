#include "training/evaluation/evaluation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iterator>
#include <map>
#include <optional>
#include <utility>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/files.h"
#include "core/base/status_macros.h"
#include "core/datagen/dataset.h"
#include "core/geometry/correspondence.h"
#include "core/geometry/deformation_transfer.h"
#include "core/geometry/delta_transfer.h"
#include "core/io/mesh_io.h"
#include "nlohmann/json.hpp"

namespace nfdt {

namespace {
bool SameTopology(const Mesh& a, const Mesh& b) {
  return a.num_vertices() == b.num_vertices() &&
         TopologyHash(a.num_vertices(), a.faces) ==
             TopologyHash(b.num_vertices(), b.faces);
}
}  // namespace

Method DeltaMethod() {
  Method m;
  m.name = "delta";
  m.transfer = [](const Mesh& tmpl, const Mesh& target,
                  const std::vector<Positions>& frames,
                  bool delivered) -> absl::StatusOr<std::vector<Positions>> {
    if (SameTopology(tmpl, target)) {
      return DeltaTransfer(tmpl.positions, frames, target.positions);
    }
    // Evaluation targets are subjects of a registered database (in the
    // template's frame and millimetres) unless delivered as characters.
    CorrespondenceOptions options;
    options.keep_pose = !delivered;
    NFDT_ASSIGN_OR_RETURN(Correspondence c,
                          ComputeCorrespondence(tmpl, target, options));
    return DeltaTransfer(c, tmpl.positions, frames, target.positions);
  };
  return m;
}

Method DeformationTransferMethod(bool anchor_mean) {
  Method m;
  m.name = anchor_mean ? "dt-anchor" : "dt";
  DeformationTransferOptions options;
  options.placement =
      anchor_mean ? DeformationTransferOptions::Placement::kAnchorMean
                  : DeformationTransferOptions::Placement::kFixedVertices;
  m.transfer = [options](const Mesh& tmpl, const Mesh& target,
                         const std::vector<Positions>& frames,
                         bool) -> absl::StatusOr<std::vector<Positions>> {
    if (!SameTopology(tmpl, target)) {
      return absl::FailedPreconditionError("topology differs");
    }
    return DeformationTransfer(tmpl, frames, target.positions, options);
  };
  return m;
}

absl::Status EvalOptions::Validate() const {
  if (!(max_error_mm > 0)) {
    return absl::InvalidArgumentError("eval: max_error_mm must be > 0");
  }
  if (max_subjects < -1) {
    return absl::InvalidArgumentError("eval: max_subjects must be >= -1");
  }
  return render.Validate();
}

namespace {

const char* const kKindOrder[] = {"static",
                                  "sequence",
                                  "interpolation",
                                  "irregular",
                                  "body",
                                  "production",
                                  "creature",
                                  "pairs-static",
                                  "pairs-sequence",
                                  "pairs-static-retopo",
                                  "pairs-sequence-retopo"};
constexpr int kKinds = static_cast<int>(std::size(kKindOrder));

// Every method that checks templates accepts this one (before any case runs).
absl::Status CheckTemplates(const Mesh& template_neutral,
                            const std::string& source,
                            const std::vector<Method>& methods) {
  for (const Method& m : methods) {
    if (m.unavailable.empty() && m.check_template) {
      NFDT_RETURN_IF_ERROR(m.check_template(template_neutral, source));
    }
  }
  return absl::OkStatus();
}

int KindRank(const std::string& kind) {
  for (int i = 0; i < kKinds; ++i) {
    if (kind == kKindOrder[i]) return i;
  }
  return kKinds;
}

std::string Fmt(double v) { return absl::StrFormat("%.3f", v); }

// Per-frame errors (mm) of `out` against the case's ground truth over its
// scored vertices (all, or the first scored_vertices: a face on a body or a
// production head), in the case's units times unit_mm. Where the rest's
// ground truth is the neutral (a body) it must stay so: how far it moves
// goes into `note`.
absl::StatusOr<std::vector<Eigen::VectorXd>> ScoredErrors(
    const std::vector<Positions>& out, const EvalCaseData& data,
    std::string* note) {
  const int n = data.scored_vertices;
  auto in_mm = [&](absl::StatusOr<std::vector<Eigen::VectorXd>> e)
      -> absl::StatusOr<std::vector<Eigen::VectorXd>> {
    if (e.ok() && data.unit_mm != 1) {
      for (Eigen::VectorXd& frame : *e) frame *= data.unit_mm;
    }
    return e;
  };
  if (n < 0) return in_mm(PerFrameErrors(out, data.ground_truth));
  std::vector<Positions> head, truth;
  double body_moved = 0;
  bool rest_still = true;
  for (size_t f = 0; f < out.size() && f < data.ground_truth.size(); ++f) {
    if (out[f].rows() != data.ground_truth[f].rows()) break;
    head.push_back(out[f].topRows(n));
    truth.push_back(data.ground_truth[f].topRows(n));
    const Eigen::Index rest = out[f].rows() - n;
    if (rest > 0) {
      const Positions still = data.target_neutral.positions.bottomRows(rest);
      // Within float32 of the neutral: the rest is meant to hold still.
      rest_still = rest_still && (data.ground_truth[f].bottomRows(rest) - still)
                                         .cwiseAbs()
                                         .maxCoeff() <=
                                     1e-6 * (1 + still.cwiseAbs().maxCoeff());
      body_moved = std::max(
          body_moved,
          (out[f].bottomRows(rest) - still).rowwise().norm().maxCoeff());
    }
  }
  if (head.size() != out.size() || out.size() != data.ground_truth.size()) {
    return in_mm(PerFrameErrors(out, data.ground_truth));  // its error names it
  }
  if (body_moved > 0 && rest_still) {
    *note = absl::StrCat("the body moved (up to ",
                         absl::StrFormat("%.3g", body_moved * data.unit_mm),
                         " mm)");
  }
  return in_mm(PerFrameErrors(head, truth));
}

// Each scored vertex's share of the target's skin area (mm^2), from the
// faces whose corners are all scored (a production head's inner mouth
// shares the lips' edge vertices and does not count).
Eigen::VectorXd ScoredAreas(const EvalCaseData& data) {
  const Mesh& m = data.target_neutral;
  const int n =
      data.scored_vertices < 0 ? m.num_vertices() : data.scored_vertices;
  PolygonFaces scored;
  for (int f = 0; f < m.faces.num_faces(); ++f) {
    const int32_t* c = m.faces.face(f);
    if (std::all_of(c, c + m.faces.arity(f), [&](int v) { return v < n; }))
      scored.Add(c, m.faces.arity(f));
  }
  return VertexAreas(m.positions.topRows(n), scored) *
         (data.unit_mm * data.unit_mm);
}

class Evaluator {
 public:
  Evaluator(const Mesh& template_neutral, const std::vector<Method>& methods,
            const EvalOptions& options, int total_cases)
      : template_(template_neutral),
        methods_(methods),
        options_(options),
        total_(static_cast<long long>(total_cases) * methods.size()) {}

  absl::Status Run(const EvalCase& info, const EvalCaseData& data) {
    if (data.template_frames.size() != data.ground_truth.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat("case ", info.name, ": ", data.template_frames.size(),
                       " template frames but ", data.ground_truth.size(),
                       " ground-truth frames"));
    }
    std::vector<std::vector<Positions>> results(methods_.size());
    std::vector<std::vector<Eigen::VectorXd>> errors(methods_.size());
    const Eigen::VectorXd skin_areas = ScoredAreas(data);  // for every method
    for (size_t m = 0; m < methods_.size(); ++m) {
      const Method& method = methods_[m];
      CaseResult r;
      r.case_name = info.name;
      r.kind = info.kind;
      r.method = method.name;
      if (!method.unavailable.empty()) {
        r.note = "n/a: " + method.unavailable;
      } else {
        const auto start = std::chrono::steady_clock::now();
        absl::StatusOr<std::vector<Positions>> out =
            method.transfer(template_, data.target_neutral,
                            data.template_frames, data.delivered);
        r.seconds = std::chrono::duration<double>(
                        std::chrono::steady_clock::now() - start)
                        .count();
        if (!out.ok()) {
          r.note = (out.status().code() == absl::StatusCode::kFailedPrecondition
                        ? "n/a: "
                        : "failed: ") +
                   std::string(out.status().message());
        } else {
          absl::StatusOr<std::vector<Eigen::VectorXd>> e =
              ScoredErrors(*out, data, &r.note);
          if (!e.ok()) {
            r.note = "failed: " + std::string(e.status().message());
          } else {
            const std::vector<Eigen::VectorXd> areas(e->size(), skin_areas);
            r.stats = SummarizeErrors(*e, areas);
            r.frame_mean_mm = FrameMeans(*e);
            results[m] = *std::move(out);
            errors[m] = *e;
            auto& pool = pooled_[{method.name, info.kind}];
            pool.insert(pool.end(), e->begin(), e->end());
            auto& weights = pooled_areas_[{method.name, info.kind}];
            weights.insert(weights.end(), areas.begin(), areas.end());
            ++case_counts_[{method.name, info.kind}];
          }
        }
      }
      if (r.note.rfind("failed", 0) == 0) any_failed_ = true;
      notes_[{method.name, info.kind}] = r.note;
      report_.cases.push_back(std::move(r));
      ++done_;
      if (options_.progress) {
        options_.progress(
            clock_.Make("eval", done_, total_, info.name + " " + method.name));
      }
    }
    kinds_[info.kind] = true;
    if (!options_.render_dir.empty()) {
      NFDT_RETURN_IF_ERROR(RenderCase(info, data, results, errors));
    }
    return absl::OkStatus();
  }

  EvalReport Finish(std::string source) {
    report_.source = std::move(source);
    std::vector<std::string> kinds;
    for (const auto& [k, unused] : kinds_) kinds.push_back(k);
    std::stable_sort(kinds.begin(), kinds.end(),
                     [](const std::string& a, const std::string& b) {
                       return KindRank(a) < KindRank(b);
                     });
    for (const Method& m : methods_) {
      for (const std::string& k : kinds) {
        TableRow row;
        row.method = m.name;
        row.kind = k;
        auto it = pooled_.find({m.name, k});
        if (it == pooled_.end()) {
          row.note = notes_[{m.name, k}];
          if (row.note.empty()) row.note = "n/a";
        } else {
          row.stats = SummarizeErrors(it->second, pooled_areas_[{m.name, k}]);
          row.cases = case_counts_[{m.name, k}];
        }
        report_.rows.push_back(std::move(row));
      }
    }
    return std::move(report_);
  }

 private:
  absl::Status RenderCase(
      const EvalCase& info, const EvalCaseData& data,
      const std::vector<std::vector<Positions>>& results,
      const std::vector<std::vector<Eigen::VectorXd>>& errors) {
    // Frames chosen by the first method that ran (worst and median of its
    // per-frame mean errors).
    int lead = -1;
    for (size_t m = 0; m < methods_.size(); ++m) {
      if (!errors[m].empty()) {
        lead = static_cast<int>(m);
        break;
      }
    }
    if (lead < 0 || data.ground_truth.empty()) return absl::OkStatus();
    const std::vector<double> means = FrameMeans(errors[lead]);
    std::vector<int> order(means.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
    std::sort(order.begin(), order.end(),
              [&](int a, int b) { return means[a] < means[b]; });
    const std::pair<const char*, int> picks[] = {
        {"worst", order.back()}, {"median", order[order.size() / 2]}};
    NFDT_RETURN_IF_ERROR(MakeDirectories(options_.render_dir));
    ComparisonOptions copt;
    copt.render = options_.render;
    copt.max_error_mm = options_.max_error_mm;
    for (const auto& [label, frame] : picks) {
      std::vector<TargetView> views;
      views.push_back({"GROUND TRUTH", data.ground_truth[frame], {}});
      for (size_t m = 0; m < methods_.size(); ++m) {
        if (errors[m].empty()) continue;
        std::string title = methods_[m].name;
        for (char& c : title) c = static_cast<char>(std::toupper(c));
        views.push_back(
            {absl::StrFormat("%s %.2f", title, errors[m][frame].mean()),
             results[m][frame], errors[m][frame]});
      }
      NFDT_ASSIGN_OR_RETURN(
          ImageRgb image,
          RenderComparison(template_.faces, data.template_frames[frame],
                           data.target_neutral.faces, views, copt));
      const std::string path = absl::StrFormat(
          "%s/%s_%s_f%04d.png", options_.render_dir, info.name, label, frame);
      NFDT_RETURN_IF_ERROR(WritePng(path, image));
      report_.images.push_back(path);
    }
    return absl::OkStatus();
  }

  const Mesh& template_;
  const std::vector<Method>& methods_;
  const EvalOptions& options_;
  long long total_ = 0, done_ = 0;
  ProgressClock clock_;
  EvalReport report_;
  std::map<std::pair<std::string, std::string>, std::vector<Eigen::VectorXd>>
      pooled_;
  std::map<std::pair<std::string, std::string>, std::vector<Eigen::VectorXd>>
      pooled_areas_;  // VertexAreas of each pooled frame's target
  std::map<std::pair<std::string, std::string>, int> case_counts_;
  std::map<std::pair<std::string, std::string>, std::string> notes_;
  std::map<std::string, bool> kinds_;
  bool any_failed_ = false;
};

}  // namespace

absl::StatusOr<EvalReport> EvaluateCases(const Mesh& template_neutral,
                                         const std::vector<NamedCase>& cases,
                                         const std::vector<Method>& methods,
                                         const EvalOptions& options,
                                         const std::string& template_source) {
  NFDT_RETURN_IF_ERROR(options.Validate());
  if (methods.empty()) return absl::InvalidArgumentError("eval: no method");
  NFDT_RETURN_IF_ERROR(
      CheckTemplates(template_neutral, template_source, methods));
  Evaluator evaluator(template_neutral, methods, options,
                      static_cast<int>(cases.size()));
  for (const NamedCase& c : cases) {
    NFDT_RETURN_IF_ERROR(evaluator.Run(c.info, c.data));
  }
  return evaluator.Finish("command line");
}

absl::StatusOr<EvalReport> EvaluateEvalSet(const std::string& eval_dir,
                                           const std::vector<Method>& methods,
                                           const EvalOptions& options) {
  NFDT_RETURN_IF_ERROR(options.Validate());
  if (methods.empty()) return absl::InvalidArgumentError("eval: no method");
  NFDT_ASSIGN_OR_RETURN(EvalSet set, ReadEvalSet(eval_dir));
  if (options.max_subjects >= 0) {
    std::vector<std::string> kept;
    std::vector<EvalCase> cases;
    for (const EvalCase& c : set.cases) {
      const bool per_subject = !c.subject.empty() && c.kind != "creature";
      if (per_subject &&
          std::find(kept.begin(), kept.end(), c.subject) == kept.end()) {
        if (static_cast<int>(kept.size()) >= options.max_subjects) continue;
        kept.push_back(c.subject);
      }
      cases.push_back(c);
    }
    set.cases = std::move(cases);
  }
  NFDT_ASSIGN_OR_RETURN(Rig rig, ReadRig(set.template_rig_path));
  NFDT_RETURN_IF_ERROR(
      CheckTemplates(rig.neutral, set.template_rig_path, methods));
  Evaluator evaluator(rig.neutral, methods, options,
                      static_cast<int>(set.cases.size()));
  for (const EvalCase& c : set.cases) {
    NFDT_ASSIGN_OR_RETURN(EvalCaseData data, ReadEvalCase(c));
    for (const Positions& f : data.template_frames) {
      if (f.rows() != rig.neutral.num_vertices()) {
        return absl::InvalidArgumentError(absl::StrCat(
            c.folder, ": template frames have ", f.rows(),
            " vertices, the template rig ", rig.neutral.num_vertices()));
      }
    }
    NFDT_RETURN_IF_ERROR(evaluator.Run(c, data));
  }
  return evaluator.Finish(eval_dir);
}

namespace {

// One held-out subject's captures on another topology (a folder of the
// target database), looked up by dataset sample name: "expressions/<stem>" is
// expressions/<stem>.<ext>, "sequences/<stem>#NNNN" frame NNNN of
// sequences/<stem>.pc2 (each point cache read once).
class RetopoCaptures {
 public:
  static absl::StatusOr<RetopoCaptures> Open(SubjectEntry entry) {
    RetopoCaptures c;
    NFDT_ASSIGN_OR_RETURN(c.neutral_, ReadMesh(entry.neutral_path));
    c.entry_ = std::move(entry);
    return c;
  }
  const Mesh& neutral() const { return neutral_; }

  absl::StatusOr<Positions> Sample(const std::string& sample_name) {
    const size_t slash = sample_name.find('/');
    const std::string group = sample_name.substr(0, slash);
    std::string stem =
        slash == std::string::npos ? "" : sample_name.substr(slash + 1);
    const int vertices = neutral_.num_vertices();
    if (group == "expressions") {
      for (const std::string& path : entry_.expression_paths) {
        if (std::filesystem::path(path).stem() != stem) continue;
        NFDT_ASSIGN_OR_RETURN(Mesh mesh, ReadMesh(path));
        if (mesh.num_vertices() != vertices) {
          return absl::FailedPreconditionError(absl::StrCat(
              path, ": ", mesh.num_vertices(), " vertices, its neutral ",
              entry_.neutral_path, " has ", vertices));
        }
        return std::move(mesh.positions);
      }
      return absl::NotFoundError(
          absl::StrCat(entry_.folder, ": no expressions/", stem,
                       ".* for sample '", sample_name, "' of the dataset"));
    }
    const size_t hash = stem.find('#');
    int frame = -1;
    if (group == "sequences" && hash != std::string::npos &&
        absl::SimpleAtoi(stem.substr(hash + 1), &frame) && frame >= 0) {
      stem.resize(hash);
      auto cached = sequences_.find(stem);
      if (cached == sequences_.end()) {
        for (const std::string& path : entry_.sequence_paths) {
          if (std::filesystem::path(path).stem() != stem) continue;
          NFDT_ASSIGN_OR_RETURN(std::vector<Positions> frames,
                                ReadFrames(path, vertices));
          cached = sequences_.emplace(stem, std::move(frames)).first;
          break;
        }
        if (cached == sequences_.end()) {
          return absl::NotFoundError(absl::StrCat(
              entry_.folder, ": no sequences/", stem, ".pc2 for sample '",
              sample_name, "' of the dataset"));
        }
      }
      if (frame >= static_cast<int>(cached->second.size())) {
        return absl::NotFoundError(absl::StrCat(
            entry_.folder, "/sequences/", stem, ": ", cached->second.size(),
            " frames, the dataset's sample '", sample_name, "' needs frame ",
            frame));
      }
      return cached->second[frame];
    }
    return absl::InvalidArgumentError(absl::StrCat(
        "dataset sample '", sample_name,
        "': not an expressions/<name> or sequences/<name>#<frame> name, so "
        "it has no capture in ",
        entry_.folder));
  }

 private:
  SubjectEntry entry_;
  Mesh neutral_;
  std::map<std::string, std::vector<Positions>> sequences_;
};

}  // namespace

absl::StatusOr<EvalReport> EvaluateDatasetPairs(
    const std::string& dataset_dir, const std::vector<Method>& methods,
    const EvalOptions& options) {
  NFDT_RETURN_IF_ERROR(options.Validate());
  if (methods.empty()) return absl::InvalidArgumentError("eval: no method");
  NFDT_ASSIGN_OR_RETURN(DatasetReader reader, DatasetReader::Open(dataset_dir));
  std::vector<int> shards;
  for (int s = 0; s < reader.num_shards(); ++s) {
    if (reader.shards()[s].split != "heldout") continue;
    if (options.max_subjects >= 0 &&
        static_cast<int>(shards.size()) >= options.max_subjects)
      break;
    shards.push_back(s);
  }
  if (shards.empty())
    return absl::FailedPreconditionError(
        absl::StrCat(dataset_dir, ": no held-out subject to evaluate"));
  const Mesh& tmpl = reader.template_neutral();
  NFDT_RETURN_IF_ERROR(
      CheckTemplates(tmpl, absl::StrCat(dataset_dir, "'s template"), methods));
  std::map<std::string, SubjectEntry> retopo;
  if (!options.target_database.empty()) {
    NFDT_ASSIGN_OR_RETURN(std::vector<SubjectEntry> entries,
                          ListSubjects(options.target_database));
    for (SubjectEntry& e : entries) retopo[e.name] = std::move(e);
    for (int s : shards) {
      if (retopo.count(reader.shards()[s].subject) == 0) {
        return absl::NotFoundError(absl::StrCat(
            options.target_database, ": no folder for held-out subject '",
            reader.shards()[s].subject, "' of ", dataset_dir));
      }
    }
  }
  // Cases: one per held-out subject and sample kind present (twice with a
  // target database).
  int total_cases = 0;
  for (int s : shards) {
    const std::vector<std::string>& names = reader.shards()[s].sample_names;
    const long long seq =
        std::count_if(names.begin(), names.end(), IsSequenceName);
    total_cases += ((seq > 0) + (seq < static_cast<long long>(names.size()))) *
                   (retopo.empty() ? 1 : 2);
  }
  Evaluator evaluator(tmpl, methods, options, total_cases);
  for (int s : shards) {
    const ShardInfo& info = reader.shards()[s];
    if (info.subject_vertices != tmpl.num_vertices())
      return absl::FailedPreconditionError(
          absl::StrCat(dataset_dir, "/", info.file,
                       ": subject topology differs from the "
                       "template's (pairs need the database topology)"));
    NFDT_ASSIGN_OR_RETURN(std::vector<DatasetSample> samples,
                          reader.LoadShard(s));
    if (samples.empty()) continue;
    std::optional<RetopoCaptures> captures;
    if (!retopo.empty()) {
      NFDT_ASSIGN_OR_RETURN(RetopoCaptures opened,
                            RetopoCaptures::Open(retopo[info.subject]));
      captures = std::move(opened);
    }
    // Static expressions and sequence frames as separate cases and kinds;
    // then, with a target database, the same T* against the subject's
    // captures on the other topology.
    for (const bool other : {false, true}) {
      if (other && !captures) break;
      for (const bool sequence : {false, true}) {
        EvalCase c;
        c.name = absl::StrCat(info.subject, sequence ? "_pairs_seq" : "_pairs",
                              other ? "_retopo" : "");
        c.kind = absl::StrCat(sequence ? "pairs-sequence" : "pairs-static",
                              other ? "-retopo" : "");
        c.subject = info.subject;
        c.folder = other ? retopo[info.subject].folder
                         : absl::StrCat(dataset_dir, "/", info.file);
        EvalCaseData data;
        if (other) {
          data.target_neutral = captures->neutral();
        } else {
          data.target_neutral = tmpl;
          data.target_neutral.positions =
              samples[0].subject_neutral.cast<double>();
        }
        for (const DatasetSample& sample : samples) {
          if (IsSequenceName(sample.name) != sequence) continue;
          data.template_frames.push_back(
              sample.template_expression.cast<double>());
          if (other) {
            NFDT_ASSIGN_OR_RETURN(Positions truth,
                                  captures->Sample(sample.name));
            data.ground_truth.push_back(std::move(truth));
          } else {
            data.ground_truth.push_back(
                sample.subject_expression.cast<double>());
          }
        }
        if (!data.template_frames.empty())
          NFDT_RETURN_IF_ERROR(evaluator.Run(c, data));
      }
    }
  }
  return evaluator.Finish(dataset_dir);
}

std::string EvalReport::Markdown() const {
  std::string md = absl::StrCat(
      "# NFDT evaluation\n\nSource: `", source,
      "`. Per-frame per-vertex Euclidean error to ground truth, millimetres; "
      "statistics pooled over all vertices of all frames (as Table 1 of "
      "Chandran et al. 2025). Area mean: weighted by each vertex's share of "
      "the skin's area, so it does not change with where a mesher put the "
      "vertices.\n\n| method | kind | cases | frames | mean | area mean | "
      "median | std |\n|---|---|---:|---:|---:|---:|---:|---:|\n");
  for (const TableRow& r : rows) {
    if (!r.note.empty()) {
      absl::StrAppend(&md, "| ", r.method, " | ", r.kind, " | - | - | ", r.note,
                      " | | | |\n");
    } else {
      absl::StrAppend(&md, "| ", r.method, " | ", r.kind, " | ", r.cases, " | ",
                      r.stats.frames, " | ", Fmt(r.stats.mean_mm), " | ",
                      Fmt(r.stats.area_mean_mm), " | ", Fmt(r.stats.median_mm),
                      " | ", Fmt(r.stats.std_mm), " |\n");
    }
  }
  absl::StrAppend(&md,
                  "\n## Cases\n\n| case | kind | method | frames | mean | "
                  "median | std | max | seconds | note |\n|---|---|---|---:|"
                  "---:|---:|---:|---:|---:|---|\n");
  for (const CaseResult& c : cases) {
    if (c.stats.frames == 0) {
      absl::StrAppend(&md, "| ", c.case_name, " | ", c.kind, " | ", c.method,
                      " | | | | | | | ", c.note, " |\n");
    } else {  // figures, and a note such as "the body moved"
      absl::StrAppend(&md, "| ", c.case_name, " | ", c.kind, " | ", c.method,
                      " | ", c.stats.frames, " | ", Fmt(c.stats.mean_mm), " | ",
                      Fmt(c.stats.median_mm), " | ", Fmt(c.stats.std_mm), " | ",
                      Fmt(c.stats.max_mm), " | ",
                      absl::StrFormat("%.2f", c.seconds), " | ", c.note,
                      " |\n");
    }
  }
  if (!images.empty()) {
    absl::StrAppend(&md, "\n## Heat maps\n\n");
    for (const std::string& i : images) absl::StrAppend(&md, "- ", i, "\n");
  }
  return md;
}

namespace {
nlohmann::json StatsJson(const ErrorStats& s) {
  return {{"mean_mm", s.mean_mm},     {"area_mean_mm", s.area_mean_mm},
          {"median_mm", s.median_mm}, {"std_mm", s.std_mm},
          {"max_mm", s.max_mm},       {"frames", s.frames},
          {"samples", s.samples}};
}
}  // namespace

std::string EvalReport::Json() const {
  nlohmann::json j;
  j["source"] = source;
  j["units"] = "mm";
  j["rows"] = nlohmann::json::array();
  for (const TableRow& r : rows) {
    nlohmann::json row = {{"method", r.method}, {"kind", r.kind}};
    if (!r.note.empty()) {
      row["note"] = r.note;
    } else {
      row["cases"] = r.cases;
      row.update(StatsJson(r.stats));
    }
    j["rows"].push_back(row);
  }
  j["cases"] = nlohmann::json::array();
  for (const CaseResult& c : cases) {
    nlohmann::json row = {
        {"case", c.case_name}, {"kind", c.kind}, {"method", c.method}};
    if (!c.note.empty()) {
      row["note"] = c.note;
    } else {
      row.update(StatsJson(c.stats));
      row["seconds"] = c.seconds;
      row["frame_mean_mm"] = c.frame_mean_mm;
    }
    j["cases"].push_back(row);
  }
  j["images"] = images;
  return j.dump(2) + "\n";
}

absl::Status WriteReport(const EvalReport& report, const std::string& out_dir) {
  NFDT_RETURN_IF_ERROR(MakeDirectories(out_dir));
  NFDT_RETURN_IF_ERROR(
      WriteFileAtomically(out_dir + "/eval.md", report.Markdown()));
  return WriteFileAtomically(out_dir + "/eval.json", report.Json());
}

WorldsSummary SummarizeWorlds(const std::vector<EvalReport>& reports) {
  WorldsSummary summary;
  std::vector<std::pair<std::string, std::string>> order;
  std::map<std::pair<std::string, std::string>, std::vector<double>> means,
      area_means;
  std::map<std::pair<std::string, std::string>, std::string> notes;
  for (const EvalReport& r : reports) {
    summary.sources.push_back(r.source);
    for (const TableRow& row : r.rows) {
      const auto key = std::make_pair(row.method, row.kind);
      if (std::find(order.begin(), order.end(), key) == order.end())
        order.push_back(key);
      if (row.note.empty()) {
        means[key].push_back(row.stats.mean_mm);
        area_means[key].push_back(row.stats.area_mean_mm);
      } else if (notes[key].empty()) {
        notes[key] = row.note;
      }
    }
  }
  auto mean_of = [&](const std::string& method, const std::string& kind) {
    auto it = means.find({method, kind});
    if (it == means.end() || it->second.empty()) return 0.0;
    double sum = 0;
    for (double v : it->second) sum += v;
    return sum / it->second.size();
  };
  for (const auto& key : order) {
    WorldsRow row;
    row.method = key.first;
    row.kind = key.second;
    const std::vector<double>& v = means[key];
    row.worlds = static_cast<int>(v.size());
    if (v.empty()) {
      row.note = notes[key];
      summary.rows.push_back(row);
      continue;
    }
    row.mean_mm = mean_of(key.first, key.second);
    for (double a : area_means[key]) row.area_mean_mm += a / v.size();
    row.min_mm = *std::min_element(v.begin(), v.end());
    row.max_mm = *std::max_element(v.begin(), v.end());
    double ss = 0;
    for (double x : v) ss += (x - row.mean_mm) * (x - row.mean_mm);
    row.std_mm = v.size() > 1 ? std::sqrt(ss / (v.size() - 1)) : 0;
    const double delta = mean_of("delta", key.second);
    const double dt = mean_of("dt", key.second);
    row.to_delta = delta > 0 ? row.mean_mm / delta : 0;
    row.to_dt = dt > 0 ? row.mean_mm / dt : 0;
    summary.rows.push_back(row);
  }
  return summary;
}

std::string WorldsSummary::Markdown() const {
  std::string md = absl::StrCat(
      "# NFDT evaluation over ", sources.size(),
      " worlds\n\nPer world: the pooled per-vertex error (mm) of each method "
      "and kind; here their mean over the worlds, the standard deviation "
      "over worlds, the range, and the ratio of the mean to delta's and "
      "dt's; area mean: the mean over worlds of the mean weighted by each "
      "vertex's share of the skin's area.\n\n");
  for (const std::string& s : sources) absl::StrAppend(&md, "- `", s, "`\n");
  absl::StrAppend(
      &md,
      "\n| method | kind | worlds | mean | std | min | max | / "
      "delta | / dt | area mean |\n|---|---|---:|---:|---:|---:|---:"
      "|---:|---:|---:|\n");
  auto ratio = [](double r) { return r > 0 ? Fmt(r) : std::string("-"); };
  for (const WorldsRow& r : rows) {
    if (r.worlds == 0) {
      absl::StrAppend(&md, "| ", r.method, " | ", r.kind, " | 0 | ", r.note,
                      " | | | | | | |\n");
      continue;
    }
    absl::StrAppend(&md, "| ", r.method, " | ", r.kind, " | ", r.worlds, " | ",
                    Fmt(r.mean_mm), " | ", Fmt(r.std_mm), " | ", Fmt(r.min_mm),
                    " | ", Fmt(r.max_mm), " | ", ratio(r.to_delta), " | ",
                    ratio(r.to_dt), " | ", Fmt(r.area_mean_mm), " |\n");
  }
  return md;
}

std::string WorldsSummary::Json() const {
  nlohmann::json j;
  j["sources"] = sources;
  j["units"] = "mm";
  j["rows"] = nlohmann::json::array();
  for (const WorldsRow& r : rows) {
    nlohmann::json row = {
        {"method", r.method}, {"kind", r.kind}, {"worlds", r.worlds}};
    if (r.worlds == 0) {
      row["note"] = r.note;
    } else {
      row.update({{"mean_mm", r.mean_mm},
                  {"area_mean_mm", r.area_mean_mm},
                  {"std_mm", r.std_mm},
                  {"min_mm", r.min_mm},
                  {"max_mm", r.max_mm},
                  {"to_delta", r.to_delta},
                  {"to_dt", r.to_dt}});
    }
    j["rows"].push_back(row);
  }
  return j.dump(2) + "\n";
}

}  // namespace nfdt
