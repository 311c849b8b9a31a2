#include "core/datagen/pipeline.h"

#include <atomic>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "core/base/files.h"
#include "core/base/hash.h"
#include "core/base/parallel.h"
#include "core/base/status_macros.h"
#include "core/datagen/dataset.h"
#include "core/io/eval_set.h"
#include "core/io/mesh_io.h"

namespace nfdt {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// Frame count from a .pc2 header (12-byte signature, version, points, start,
// rate, samples), for the progress total before the frames are read.
long long PointCacheFrames(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char head[32];
  if (!in.read(head, sizeof(head))) return 0;
  int32_t samples = 0;
  std::memcpy(&samples, head + 28, 4);
  return samples > 0 ? samples : 0;
}

// What made each finished shard and how it compared with the truth, one row
// per subject in shards.tsv beside the shards: subject, inputs key and the
// shard's whole-file checksum (hex), truth samples, summed |T~ - truth| and
// |T* - truth| in mm, truth folder. A shard is resumed only when this run's
// inputs key for its subject is the recorded one and the shard on disk is
// the one recorded: the key covers the template rig, every patch and
// projection setting and the bytes of each of the subject's capture files,
// so a re-exported capture (same name, new contents), another rig or other
// datagen flags redo the shard instead of mixing old T* into the dataset; a
// shard without a row is redone. The truth columns let a resumed run report
// the whole dataset, not only the subjects it wrote.
struct ShardRow {
  uint64_t inputs_key = 0;
  uint64_t checksum = 0;
  int truth_samples = 0;
  double delta_sum_mm = 0;
  double patch_sum_mm = 0;
  std::string truth_dir;
};
using ShardLedger = std::map<std::string, ShardRow>;

fs::path ShardLedgerPath(const std::string& out_dir) {
  return fs::path(out_dir) / "shards.tsv";
}

// A missing file is an empty ledger; a malformed line is no row (its shard is
// redone).
ShardLedger ReadShardLedger(const fs::path& path) {
  ShardLedger ledger;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> f = absl::StrSplit(line, '\t');
    ShardRow row;
    if (f.size() != 7 || !absl::SimpleHexAtoi(f[1], &row.inputs_key) ||
        !absl::SimpleHexAtoi(f[2], &row.checksum) ||
        !absl::SimpleAtoi(f[3], &row.truth_samples) ||
        !absl::SimpleAtod(f[4], &row.delta_sum_mm) ||
        !absl::SimpleAtod(f[5], &row.patch_sum_mm))
      continue;
    row.truth_dir = f[6];
    ledger[f[0]] = row;
  }
  return ledger;
}

absl::Status WriteShardLedger(const fs::path& path, const ShardLedger& ledger) {
  std::string text;
  for (const auto& [subject, row] : ledger) {
    if (subject.find_first_of("\t\n") != std::string::npos ||
        row.truth_dir.find_first_of("\t\n") != std::string::npos)
      continue;
    absl::StrAppendFormat(&text, "%s\t%s\t%s\t%d\t%.17g\t%.17g\t%s\n", subject,
                          HashToHex(row.inputs_key), HashToHex(row.checksum),
                          row.truth_samples, row.delta_sum_mm, row.patch_sum_mm,
                          row.truth_dir);
  }
  return WriteFileAtomically(path.string(), text);
}

// Digest of what every shard of this run depends on besides its subject's
// captures: the rig (neutral, connectivity, each shape) and every option
// that changes T*. A new field of PatchOptions or ProjectionOptions that
// changes the result belongs here.
uint64_t SettingsKey(const Rig& rig, const PatchOptions& patches,
                     const ProjectionOptions& p) {
  Hasher h;
  h.Add("nfdt datagen inputs 1");
  h.AddValue(ContentHash(rig.neutral));
  for (const Blendshape& shape : rig.shapes) {
    h.Add(shape.name);
    h.AddValue(PositionsHash(shape.positions));
  }
  h.AddValue(patches.num_patches);
  h.AddValue(patches.overlap_rings);
  h.AddValue(patches.min_shape_motion);
  for (double v :
       {p.data_weight, p.consistency_weight, p.regularization,
        p.temporal_weight, p.lower_bound, p.upper_bound, p.stable_fraction,
        p.function_tolerance, p.gradient_tolerance, p.parameter_tolerance})
    h.AddValue(v);
  for (int v :
       {static_cast<int>(p.bounded), static_cast<int>(p.remove_rigid_motion),
        p.rigid_refinements, p.max_iterations, p.max_active_set_rounds})
    h.AddValue(v);
  h.Add(p.linear_solver);
  return h.digest();
}

// The settings key extended with the name and bytes of each capture file of
// the subject; 0 (never recorded) when one cannot be read, so the shard is
// redone and the read error reported there.
uint64_t InputsKey(uint64_t settings, const SubjectEntry& entry) {
  Hasher h;
  h.AddValue(settings);
  std::vector<std::string> files = {entry.neutral_path};
  files.insert(files.end(), entry.expression_paths.begin(),
               entry.expression_paths.end());
  files.insert(files.end(), entry.sequence_paths.begin(),
               entry.sequence_paths.end());
  for (const std::string& file : files) {
    absl::StatusOr<std::string> bytes = ReadFileToString(file);
    if (!bytes.ok()) return 0;
    h.Add(fs::path(file).filename().string());
    h.AddValue(bytes->size());
    h.Add(*bytes);
  }
  return h.digest() == 0 ? 1 : h.digest();
}

absl::Status CheckTopology(const std::string& path, const Mesh& mesh,
                           const Mesh& template_neutral) {
  if (mesh.num_vertices() != template_neutral.num_vertices()) {
    return absl::FailedPreconditionError(absl::StrCat(
        path, ": ", mesh.num_vertices(), " vertices, the template has ",
        template_neutral.num_vertices(),
        " (database meshes must share the template's topology)"));
  }
  if (!(mesh.faces == template_neutral.faces)) {
    return absl::FailedPreconditionError(absl::StrCat(
        path, ": face connectivity differs from the template's (topology ",
        HashToHex(TopologyHash(mesh.num_vertices(), mesh.faces)), " vs ",
        HashToHex(TopologyHash(template_neutral.num_vertices(),
                               template_neutral.faces)),
        ")"));
  }
  return absl::OkStatus();
}

// One unit of parallel work: an expression, or a sequence (one frame, or a
// whole sequence when frames are coupled by the temporal term).
struct Job {
  std::string name;               // sample name (frames get "#NNNN")
  std::vector<Positions> frames;  // subject expression(s), #Vt by 3
  std::vector<Positions> truth;   // same count or empty
  int first_sample = 0;           // index of its first sample in the shard
};

std::string FrameName(const std::string& base, int f) {
  return absl::StrFormat("%s#%04d", base, f);
}

// The database's subjects that DatagenOptions::subjects and ::split keep, in
// database order; the names of the others go to `left_out`.
absl::StatusOr<std::vector<SubjectEntry>> SelectSubjects(
    std::vector<SubjectEntry> all, const DatagenOptions& options,
    std::vector<std::string>* left_out) {
  std::set<std::string> wanted(options.subjects.begin(),
                               options.subjects.end());
  std::vector<SubjectEntry> kept;
  for (SubjectEntry& e : all) {
    const bool named = options.subjects.empty() || wanted.erase(e.name) > 0;
    if (named && (options.split.empty() || e.split == options.split)) {
      kept.push_back(std::move(e));
    } else {
      left_out->push_back(e.name);
    }
  }
  if (!wanted.empty()) {
    return absl::NotFoundError(
        absl::StrCat(options.database_dir, ": no subject ",
                     absl::StrJoin(wanted, ", "), " (--subjects)"));
  }
  if (kept.empty() && !options.split.empty()) {
    return absl::NotFoundError(absl::StrCat(options.database_dir,
                                            ": no subject of split '",
                                            options.split, "' (--split)"));
  }
  return kept;
}

}  // namespace

absl::Status DatagenOptions::Validate() const {
  if (template_path.empty()) {
    return absl::InvalidArgumentError("--template: a template rig is required");
  }
  if (database_dir.empty()) {
    return absl::InvalidArgumentError(
        "--database: a database folder is required");
  }
  if (out_dir.empty()) {
    return absl::InvalidArgumentError("--out: an output folder is required");
  }
  if (!split.empty() && split != "train" && split != "heldout") {
    return absl::InvalidArgumentError(
        absl::StrCat("--split: 'train' or 'heldout', got '", split, "'"));
  }
  NFDT_RETURN_IF_ERROR(patches.Validate());
  return projection.Validate();
}

std::string DatagenSummary::Report() const {
  std::string out = absl::StrFormat(
      "datagen: %d subjects (%d resumed), %lld samples written (%lld in the "
      "dataset), %d patches x %d shapes\n"
      "  %.1f s, %.1f samples/s, %.1f solver iterations/sample, mean "
      "|T* - T~| %.3f mm\n",
      subjects, subjects_resumed, samples, samples_total, patches, shapes,
      time_s, samples_per_second, mean_solver_iterations, mean_residual_mm);
  if (truth_samples > 0) {
    absl::StrAppendFormat(
        &out,
        "  against truth (%s, %lld samples): T~ %.3f mm, T* %.3f mm "
        "(%.1f%% less)\n",
        truth_dir, truth_samples, mean_delta_error_mm, mean_patch_error_mm,
        mean_delta_error_mm > 0
            ? 100.0 * (1.0 - mean_patch_error_mm / mean_delta_error_mm)
            : 0.0);
  }
  return out;
}

absl::StatusOr<DatagenSummary> RunDatagen(const DatagenOptions& options) {
  const auto start = Clock::now();
  NFDT_RETURN_IF_ERROR(options.Validate());
  NFDT_ASSIGN_OR_RETURN(Rig rig, ReadRig(options.template_path));
  NFDT_ASSIGN_OR_RETURN(PatchModel model,
                        PatchModel::Build(rig, options.patches));
  NFDT_ASSIGN_OR_RETURN(PatchProjector projector,
                        PatchProjector::Create(&model, options.projection));
  NFDT_ASSIGN_OR_RETURN(std::vector<SubjectEntry> subjects,
                        ListSubjects(options.database_dir));
  std::vector<std::string> left_out;
  NFDT_ASSIGN_OR_RETURN(
      subjects, SelectSubjects(std::move(subjects), options, &left_out));

  std::string truth_dir;
  if (options.use_truth) {
    if (!options.truth_dir.empty()) {
      if (!fs::is_directory(options.truth_dir)) {
        return absl::NotFoundError(
            absl::StrCat(options.truth_dir, ": truth folder not found"));
      }
      truth_dir = options.truth_dir;
    } else {
      fs::path db = fs::path(options.database_dir).lexically_normal();
      if (db.filename().empty()) db = db.parent_path();  // "db/" -> "db"
      const fs::path sibling = db.parent_path() / "truth";
      if (fs::is_directory(sibling)) truth_dir = sibling.string();
    }
  }

  DatasetWriter writer;
  NFDT_RETURN_IF_ERROR(writer.Open(options.out_dir, rig.neutral));
  writer.SetProvenance("template", options.template_path);
  writer.SetProvenance("database", options.database_dir);
  writer.SetProvenance("patches", std::to_string(model.num_patches()));
  writer.SetProvenance("template_shapes", std::to_string(model.num_shapes()));

  DatagenSummary summary;
  summary.subjects = static_cast<int>(subjects.size());
  summary.patches = model.num_patches();
  summary.shapes = model.num_shapes();
  summary.truth_dir = truth_dir;

  // Progress total: expressions plus sequence frames of every subject.
  long long total = 0;
  std::vector<bool> resumed(subjects.size(), false);
  // The sample names each subject's shard will hold: a finished shard from
  // an earlier run is kept only when it holds exactly these.
  std::vector<std::vector<std::string>> expected_samples(subjects.size());
  for (size_t s = 0; s < subjects.size(); ++s) {
    for (const std::string& p : subjects[s].expression_paths)
      expected_samples[s].push_back("expressions/" + FileStem(p));
    for (const std::string& p : subjects[s].sequence_paths) {
      const std::string base = "sequences/" + FileStem(p);
      const long long frames = PointCacheFrames(p);
      for (long long f = 0; f < frames; ++f)
        expected_samples[s].push_back(FrameName(base, static_cast<int>(f)));
    }
  }
  const uint64_t settings =
      SettingsKey(rig, options.patches, options.projection);
  std::vector<uint64_t> inputs_key(subjects.size());
  // Read even without resume: the rows of subjects this run leaves alone stay.
  ShardLedger ledger = ReadShardLedger(ShardLedgerPath(options.out_dir));
  // Every capture file is read once for its key: in parallel, as the reads
  // and the hashing (2.3 GB for the recipe's 400 people) dominate a resume.
  ParallelFor(
      0, static_cast<int>(subjects.size()),
      [&](int s) { inputs_key[s] = InputsKey(settings, subjects[s]); },
      options.threads);
  for (size_t s = 0; s < subjects.size(); ++s) {
    auto made = ledger.find(subjects[s].name);
    if (options.resume && made != ledger.end() &&
        made->second.inputs_key == inputs_key[s] &&
        writer.AdoptFinishedShard(subjects[s].name, &expected_samples[s],
                                  made->second.checksum)) {
      resumed[s] = true;
      continue;
    }
    total += subjects[s].expression_paths.size();
    for (const std::string& p : subjects[s].sequence_paths) {
      total += PointCacheFrames(p);
    }
  }
  ProgressClock clock;
  std::atomic<long long> done{0};
  std::mutex progress_mutex;
  double iterations_sum = 0, residual_sum = 0;
  double delta_err_sum = 0, patch_err_sum = 0;

  for (size_t s = 0; s < subjects.size(); ++s) {
    const SubjectEntry& entry = subjects[s];
    SubjectReport report;
    report.name = entry.name;
    report.split = entry.split.empty() ? "train" : entry.split;
    if (resumed[s]) {
      report.resumed = true;
      ++summary.subjects_resumed;
      auto known = ledger.find(entry.name);
      if (!truth_dir.empty() && known != ledger.end() &&
          known->second.truth_dir == truth_dir &&
          known->second.truth_samples > 0) {
        const ShardRow& row = known->second;
        report.truth_samples = row.truth_samples;
        report.mean_delta_error_mm = row.delta_sum_mm / row.truth_samples;
        report.mean_patch_error_mm = row.patch_sum_mm / row.truth_samples;
        summary.truth_samples += row.truth_samples;
        delta_err_sum += row.delta_sum_mm;
        patch_err_sum += row.patch_sum_mm;
      }
      summary.per_subject.push_back(report);
      continue;
    }
    ShardData shard;
    shard.subject = entry.name;
    shard.split = report.split;
    NFDT_ASSIGN_OR_RETURN(shard.subject_neutral, ReadMesh(entry.neutral_path));
    NFDT_RETURN_IF_ERROR(
        CheckTopology(entry.neutral_path, shard.subject_neutral, rig.neutral));
    const fs::path truth_subject =
        truth_dir.empty() ? fs::path() : fs::path(truth_dir) / entry.name;

    // Read everything of the subject first so a bad file fails early.
    std::vector<Job> jobs;
    int samples = 0;
    for (const std::string& path : entry.expression_paths) {
      NFDT_ASSIGN_OR_RETURN(Mesh mesh, ReadMesh(path));
      NFDT_RETURN_IF_ERROR(CheckTopology(path, mesh, rig.neutral));
      Job job;
      job.name = "expressions/" + FileStem(path);
      job.frames.push_back(std::move(mesh.positions));
      if (!truth_subject.empty()) {
        const fs::path t =
            truth_subject / "expressions" / (FileStem(path) + ".obj");
        if (fs::exists(t)) {
          NFDT_ASSIGN_OR_RETURN(Mesh truth, ReadMesh(t.string()));
          NFDT_RETURN_IF_ERROR(CheckTopology(t.string(), truth, rig.neutral));
          job.truth.push_back(std::move(truth.positions));
        }
      }
      job.first_sample = samples++;
      jobs.push_back(std::move(job));
    }
    const bool coupled = options.projection.temporal_weight > 0;
    for (const std::string& path : entry.sequence_paths) {
      NFDT_ASSIGN_OR_RETURN(std::vector<Positions> frames,
                            ReadFrames(path, rig.neutral.num_vertices()));
      std::vector<Positions> truth;
      if (!truth_subject.empty()) {
        const fs::path t =
            truth_subject / "sequences" / (FileStem(path) + ".pc2");
        if (fs::exists(t)) {
          NFDT_ASSIGN_OR_RETURN(
              truth, ReadFrames(t.string(), rig.neutral.num_vertices()));
          if (truth.size() != frames.size()) {
            return absl::FailedPreconditionError(absl::StrCat(
                t.string(), ": ", truth.size(), " frames, the capture ", path,
                " has ", frames.size()));
          }
        }
      }
      const std::string base = "sequences/" + FileStem(path);
      if (coupled) {
        Job job;
        job.name = base;
        job.frames = std::move(frames);
        job.truth = std::move(truth);
        job.first_sample = samples;
        samples += static_cast<int>(job.frames.size());
        jobs.push_back(std::move(job));
      } else {
        for (size_t f = 0; f < frames.size(); ++f) {
          Job job;
          job.name = FrameName(base, static_cast<int>(f));
          job.frames.push_back(std::move(frames[f]));
          if (!truth.empty()) job.truth.push_back(std::move(truth[f]));
          job.first_sample = samples++;
          jobs.push_back(std::move(job));
        }
      }
    }

    shard.samples.resize(samples);
    std::vector<absl::Status> errors(jobs.size());
    double s_residual = 0, s_rigid = 0, s_delta = 0, s_patch = 0;
    int s_truth = 0;
    ParallelFor(
        0, static_cast<int>(jobs.size()),
        [&](int j) {
          const Job& job = jobs[j];
          std::vector<ProjectionResult> results;
          if (job.frames.size() == 1 && !coupled) {
            absl::StatusOr<ProjectionResult> r = projector.Project(
                shard.subject_neutral.positions, job.frames[0]);
            if (!r.ok()) {
              errors[j] = r.status();
              return;
            }
            results.push_back(*std::move(r));
          } else {
            absl::StatusOr<std::vector<ProjectionResult>> r =
                projector.ProjectSequence(shard.subject_neutral.positions,
                                          job.frames);
            if (!r.ok()) {
              errors[j] = r.status();
              return;
            }
            results = *std::move(r);
          }
          double it = 0, res = 0, rigid = 0, de = 0, pe = 0;
          for (size_t f = 0; f < results.size(); ++f) {
            ProjectionResult& r = results[f];
            it += r.summary.iterations;
            res += r.summary.residual_mm;
            rigid += r.summary.rigid_rotation_deg;
            if (!job.truth.empty()) {
              de += MeanVertexError(r.estimate, job.truth[f]);
              pe += MeanVertexError(r.template_expression, job.truth[f]);
            }
            ShardSample& sample = shard.samples[job.first_sample + f];
            sample.name = coupled && IsSequenceName(job.name)
                              ? FrameName(job.name, static_cast<int>(f))
                              : job.name;
            sample.template_expression = std::move(r.template_expression);
            sample.subject_expression = std::move(r.subject_expression);
          }
          const long long n = static_cast<long long>(results.size());
          const long long now = done += n;
          std::lock_guard<std::mutex> lock(progress_mutex);
          iterations_sum += it;
          s_residual += res;
          s_rigid += rigid;
          if (!job.truth.empty()) {
            s_truth += static_cast<int>(n);
            s_delta += de;
            s_patch += pe;
          }
          if (options.progress) {
            options.progress(clock.Make("datagen", now, total,
                                        absl::StrCat("subject ", entry.name)));
          }
        },
        options.threads);
    for (size_t j = 0; j < jobs.size(); ++j) {
      if (!errors[j].ok()) {
        return absl::Status(errors[j].code(),
                            absl::StrCat(entry.name, " ", jobs[j].name, ": ",
                                         errors[j].message()));
      }
    }
    NFDT_RETURN_IF_ERROR(writer.WriteShard(shard));
    NFDT_ASSIGN_OR_RETURN(
        const ShardInfo written,
        ReadShardInfo(
            (fs::path(options.out_dir) / ShardFileName(entry.name)).string(),
            /*verify_checksum=*/false));
    ShardRow row;
    row.inputs_key = inputs_key[s];
    row.checksum = written.checksum;
    if (s_truth > 0) {
      row.truth_samples = s_truth;
      row.delta_sum_mm = s_delta;
      row.patch_sum_mm = s_patch;
      row.truth_dir = truth_dir;
    }
    ledger[entry.name] = row;
    NFDT_RETURN_IF_ERROR(
        WriteShardLedger(ShardLedgerPath(options.out_dir), ledger));

    report.samples = samples;
    if (samples > 0) {
      report.mean_residual_mm = s_residual / samples;
      report.mean_rigid_deg = s_rigid / samples;
    }
    report.truth_samples = s_truth;
    if (s_truth > 0) {
      report.mean_delta_error_mm = s_delta / s_truth;
      report.mean_patch_error_mm = s_patch / s_truth;
    }
    summary.samples += samples;
    residual_sum += s_residual;
    summary.truth_samples += s_truth;
    delta_err_sum += s_delta;
    patch_err_sum += s_patch;
    summary.per_subject.push_back(report);
  }
  // Subjects left out by --subjects / --split keep their finished shards of
  // an earlier run in the manifest: a run for a few new people adds them to
  // a dataset instead of dropping the others.
  for (const std::string& name : left_out) writer.AdoptFinishedShard(name);
  NFDT_RETURN_IF_ERROR(writer.Finish());
  // For people and tools that open meshes; the reader uses the manifest's.
  NFDT_RETURN_IF_ERROR(
      WriteMesh((fs::path(options.out_dir) / "template_neutral.obj").string(),
                rig.neutral));
  NFDT_ASSIGN_OR_RETURN(DatasetReader check,
                        DatasetReader::Open(options.out_dir));
  summary.samples_total = check.num_samples();
  summary.time_s = std::chrono::duration<double>(Clock::now() - start).count();
  if (summary.samples > 0) {
    summary.samples_per_second = summary.samples / summary.time_s;
    summary.mean_solver_iterations = iterations_sum / summary.samples;
    summary.mean_residual_mm = residual_sum / summary.samples;
  }
  if (summary.truth_samples > 0) {
    summary.mean_delta_error_mm = delta_err_sum / summary.truth_samples;
    summary.mean_patch_error_mm = patch_err_sum / summary.truth_samples;
  }
  return summary;
}

}  // namespace nfdt
