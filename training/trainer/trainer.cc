#include "training/trainer/trainer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <random>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "core/base/files.h"
#include "core/base/hash.h"
#include "core/base/parallel.h"
#include "core/base/status_macros.h"
#include "core/base/version.h"
#include "core/datagen/dataset.h"
#include "core/io/image_io.h"
#include "core/nn/features.h"
#include "core/nn/identity_prior.h"
#include "core/nn/learner.h"
#include "core/nn/model_file.h"
#include "training/trainer/plot.h"

namespace nfdt::trainer {

absl::Status TrainerOptions::Validate() const {
  auto bad = [](const std::string& what) {
    return absl::InvalidArgumentError("trainer: " + what);
  };
  if (dataset_dir.empty()) return bad("dataset_dir is empty");
  if (output_path.empty()) return bad("output_path is empty");
  NFDT_RETURN_IF_ERROR(model.Validate());
  if (epochs < 0) return bad("epochs must be >= 0");
  if (stop_after_epochs < 0) return bad("stop_after_epochs must be >= 0");
  if (samples_per_epoch < 0) return bad("samples_per_epoch must be >= 0");
  if (batch_size < 1) return bad("batch_size must be >= 1");
  if (vertex_subset < 0) return bad("vertex_subset must be >= 0");
  if (!(vertex_subset_moving >= 0 && vertex_subset_moving <= 1))
    return bad("vertex_subset_moving must be in [0, 1]");
  if (vertex_subset_moving > 0 && vertex_subset == 0)
    return bad("vertex_subset_moving needs a vertex_subset");
  if (!(consensus_fraction >= 0 && consensus_fraction <= 1))
    return bad("consensus_fraction must be in [0, 1]");
  if (!(mirror_fraction >= 0 && mirror_fraction <= 1))
    return bad("mirror_fraction must be in [0, 1]");
  if (consensus_min_subjects < 2)
    return bad("consensus_min_subjects must be >= 2");
  if (!prompt_sheet.empty() && !(consensus_fraction > 0))
    return bad("a prompt sheet needs consensus_fraction > 0");
  if (!(identity_prior_ridge_mm2 > 0) ||
      !std::isfinite(identity_prior_ridge_mm2))
    return bad("identity_prior_ridge_mm2 must be finite and > 0");
  if (!(learning_rate > 0)) return bad("learning_rate must be > 0");
  if (final_learning_rate_fraction < 0 || final_learning_rate_fraction > 1)
    return bad("final_learning_rate_fraction must be in [0, 1]");
  if (warmup_steps < 0) return bad("warmup_steps must be >= 0");
  if (threads < 0) return bad("threads must be >= 0");
  if (validation_samples < 0 || validation_vertices < 0)
    return bad("validation_samples and validation_vertices must be >= 0");
  return absl::OkStatus();
}

std::string TrainerSummary::BriefReport() const {
  std::string report = absl::StrFormat(
      "trained %d epochs (%d in the model), %d steps, %.1fs, %.1f samples/s; "
      "%d train samples (%d subjects), %d held-out (%d subjects), %d template "
      "vertices, %d parameters; validation error %.3f mm (untrained %.3f mm)",
      epochs_run, epochs_total, steps, seconds, samples_per_second,
      train_samples, train_subjects, heldout_samples, heldout_subjects,
      template_vertices, parameters, final_validation_error_mm,
      initial_validation_error_mm);
  if (consensus_prompts > 0) {
    absl::StrAppendFormat(&report,
                          "; %d prompts with a consensus template side",
                          consensus_prompts);
    if (sheet_prompts > 0)
      absl::StrAppendFormat(&report, " (%d from the prompt sheet)",
                            sheet_prompts);
    if (!history.empty() && history.back().validation_own_mm >= 0)
      absl::StrAppendFormat(&report, ", validation with own T* %.3f mm",
                            history.back().validation_own_mm);
  }
  if (prior.rank > 0)
    absl::StrAppendFormat(
        &report,
        "; identity prior of rank %d (%.1f%% of the neutrals' variance) "
        "fitted in %.1fs: training samples at %.3f mm, delta transfer %.3f mm",
        prior.rank, 100 * prior.explained_variance, prior.seconds,
        prior.prior_error_mm, prior.delta_error_mm);
  return report;
}

namespace {

// Training samples held in memory; a subject's neutral is stored once.
struct Samples {
  std::vector<PositionsF> neutrals;  // per shard, S0
  struct Item {
    int shard;
    PositionsF template_expression;  // T*
    PositionsF subject_expression;   // S_P
    int consensus = -1;              // into `consensus`; -1: none
  };
  std::vector<Item> items;            // in dataset sample order
  std::vector<PositionsF> consensus;  // per prompt name, #Vt by 3 mm
  // With an identity prior: per shard, its map at every template vertex for
  // the shard's person and for the person mirrored (mirror_fraction only).
  std::vector<nn::VertexMaps> prior_maps, mirrored_prior_maps;
};

// Fills consensus and Item::consensus (TrainerOptions::consensus_fraction):
// per static sample name, the template rig posed by the prompt sheet when the
// sheet has the name (`posed`: name -> #Vt by 3 mm on the dataset's template
// neutral), else the mean T* over the training split's samples of that name
// for names held by at least `min_subjects` training subjects. Returns the
// number of prompts found; `from_sheet` receives how many came from `posed`.
int BuildConsensus(const DatasetReader& reader, int min_subjects,
                   const std::map<std::string, PositionsF>& posed, Samples* all,
                   int* from_sheet) {
  std::map<std::string, std::vector<int>> by_name;  // name -> train items
  const auto& refs = reader.samples();
  for (size_t i = 0; i < refs.size(); ++i) {
    const ShardInfo& info = reader.shards()[refs[i].shard];
    const std::string& name = info.sample_names[refs[i].index];
    if (!IsSequenceName(name) && (info.split == "train" || posed.count(name)))
      by_name[name].push_back(static_cast<int>(i));
  }
  std::map<std::string, int> index;
  *from_sheet = 0;
  for (const auto& [name, items] : by_name) {
    if (auto it = posed.find(name); it != posed.end()) {
      index[name] = static_cast<int>(all->consensus.size());
      all->consensus.push_back(it->second);
      ++*from_sheet;
      continue;
    }
    if (static_cast<int>(items.size()) < min_subjects) continue;
    Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(
        all->items[items[0]].template_expression.rows(), 3);
    for (int i : items) sum += all->items[i].template_expression.cast<double>();
    index[name] = static_cast<int>(all->consensus.size());
    all->consensus.push_back((sum / items.size()).cast<float>());
  }
  for (size_t i = 0; i < refs.size(); ++i) {
    const ShardInfo& info = reader.shards()[refs[i].shard];
    auto it = index.find(info.sample_names[refs[i].index]);
    if (it != index.end()) all->items[i].consensus = it->second;
  }
  return static_cast<int>(all->consensus.size());
}

// The prompt sheet's poses of the template rig as dataset template sides:
// "expressions/<prompt>" -> t0 + (posed - rig neutral), #Vt by 3 mm.
absl::StatusOr<std::map<std::string, PositionsF>> PosedPrompts(
    const PromptSheet& sheet, const Rig& rig, const Positions& t0) {
  std::map<std::string, PositionsF> posed;
  for (const Prompt& p : sheet) {
    absl::StatusOr<Positions> pose = PoseRig(rig, p);
    if (!pose.ok())
      return absl::InvalidArgumentError(
          absl::StrCat("prompt sheet: ", pose.status().message()));
    posed["expressions/" + p.name] =
        (t0 + (*pose - rig.neutral.positions)).cast<float>();
  }
  return posed;
}

absl::StatusOr<Samples> LoadAll(const DatasetReader& reader, int threads) {
  Samples all;
  const int shards = reader.num_shards();
  std::vector<absl::StatusOr<std::vector<DatasetSample>>> loaded(shards);
  ParallelFor(
      0, shards, [&](int s) { loaded[s] = reader.LoadShard(s); }, threads);
  all.neutrals.resize(shards);
  for (int s = 0; s < shards; ++s) {
    if (!loaded[s].ok()) return loaded[s].status();
    const ShardInfo& info = reader.shards()[s];
    if (info.subject_vertices != reader.template_vertices())
      return absl::FailedPreconditionError(
          absl::StrCat(reader.folder(), ": subject ", info.subject, " has ",
                       info.subject_vertices, " vertices, the template ",
                       reader.template_vertices(),
                       "; training needs subjects in the template topology"));
  }
  // Dataset sample order (samples()) is shard-major; keep it.
  for (const auto& ref : reader.samples()) {
    DatasetSample& d = (*loaded[ref.shard])[ref.index];
    if (all.neutrals[ref.shard].rows() == 0)
      all.neutrals[ref.shard] = d.subject_neutral;
    all.items.push_back({ref.shard, std::move(d.template_expression),
                         std::move(d.subject_expression)});
  }
  return all;
}

// The template's left-right vertex mirror map (TrainerOptions::
// mirror_fraction): for each vertex, the vertex nearest its image across the
// plane x = `mid_x` (mm). FAILED_PRECONDITION, with the figures, when the
// template is not symmetric: images farther than the median edge, or a map
// that is not its own inverse, on more than 1% of the vertices. (A sculpted
// or scanned template is never exactly symmetric: the synthetic one's mirror
// images are 1.3 mm off at the median, 4.5 mm at most, against 8.1 mm
// edges.)
absl::StatusOr<std::vector<int>> MirrorMap(const Mesh& neutral, double mid_x,
                                           int threads) {
  const Positions& p = neutral.positions;
  const int nv = neutral.num_vertices();
  std::vector<double> edges;
  for (const auto& [a, b] : Edges(neutral.faces).edges)
    edges.push_back((p.row(a) - p.row(b)).norm());
  if (edges.empty())
    return absl::FailedPreconditionError(
        "mirror augmentation: the template has no faces");
  std::nth_element(edges.begin(), edges.begin() + edges.size() / 2,
                   edges.end());
  const double tolerance = edges[edges.size() / 2];
  std::vector<int> map(nv);
  std::vector<double> distance(nv);
  ParallelFor(
      0, nv,
      [&](int v) {
        Eigen::RowVector3d image = p.row(v);
        image.x() = 2 * mid_x - image.x();
        Eigen::Index best = 0;
        distance[v] = std::sqrt(
            (p.rowwise() - image).rowwise().squaredNorm().minCoeff(&best));
        map[v] = static_cast<int>(best);
      },
      threads);
  int far = 0, not_inverse = 0;
  for (int v = 0; v < nv; ++v) {
    far += distance[v] > tolerance;
    not_inverse += map[map[v]] != v;
  }
  if (far > nv / 100 || not_inverse > nv / 100)
    return absl::FailedPreconditionError(absl::StrFormat(
        "mirror augmentation needs a left-right symmetric template (about x "
        "= %.3f mm): %d of %d vertices have no vertex within %.3f mm of "
        "their mirror image and %d are not their mirror's mirror",
        mid_x, far, nv, tolerance, not_inverse));
  return map;
}

// Appends one sample's features over `vertices` to the batch; with
// `consensus` its template side is its prompt's consensus (when it has one);
// with `mirror` (the template's mirror map) the sample is flipped left to
// right: at vertex v, the template side's and the subject's displacements
// and the subject's offset from the template are those at mirror[v], their x
// negated.
void AddToBatch(const nn::ModelConfig& config, const PositionsF& t0,
                const Samples& samples, int index,
                const std::vector<int>& vertices, nn::Batch* batch,
                bool consensus = false,
                const std::vector<int>* mirror = nullptr) {
  const Samples::Item& item = samples.items[index];
  const PositionsF& s0 = samples.neutrals[item.shard];
  const PositionsF& template_side = consensus && item.consensus >= 0
                                        ? samples.consensus[item.consensus]
                                        : item.template_expression;
  const int n = static_cast<int>(vertices.size());
  PositionsF t0s(n, 3), tss(n, 3), s0s(n, 3), ds(n, 3);
  const Eigen::RowVector3f flip(-1, 1, 1);
  for (int i = 0; i < n; ++i) {
    const int v = vertices[i];
    t0s.row(i) = t0.row(v);
    if (mirror == nullptr) {
      tss.row(i) = template_side.row(v);
      s0s.row(i) = s0.row(v);
      ds.row(i) = item.subject_expression.row(v) - s0.row(v);
    } else {
      const int w = (*mirror)[v];
      tss.row(i) =
          t0.row(v) + (template_side.row(w) - t0.row(w)).cwiseProduct(flip);
      s0s.row(i) = t0.row(v) + (s0.row(w) - t0.row(w)).cwiseProduct(flip);
      ds.row(i) =
          (item.subject_expression.row(w) - s0.row(w)).cwiseProduct(flip);
    }
  }
  nn::FeaturesF tf = nn::TemplateFeatures(config, t0s, tss);
  nn::FeaturesF gf = nn::TargetFeatures(config, s0s, t0s);
  batch->template_features.insert(batch->template_features.end(), tf.data(),
                                  tf.data() + tf.size());
  batch->target_features.insert(batch->target_features.end(), gf.data(),
                                gf.data() + gf.size());
  if (config.vertex_codes > 0)
    batch->template_vertex.insert(batch->template_vertex.end(),
                                  vertices.begin(), vertices.end());
  const float inv = static_cast<float>(1.0 / config.displacement_scale_mm);
  if (config.identity_prior > 0) {
    const nn::VertexMaps& all = mirror == nullptr
                                    ? samples.prior_maps[item.shard]
                                    : samples.mirrored_prior_maps[item.shard];
    nn::VertexMaps maps(n, 9);
    for (int i = 0; i < n; ++i) maps.row(i) = all.row(vertices[i]);
    const PositionsF prior = nn::PriorDisplacement(tss - t0s, maps) * inv;
    batch->prior_displacement.insert(batch->prior_displacement.end(),
                                     prior.data(), prior.data() + prior.size());
  }
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k)
      batch->target_displacement.push_back(ds(i, k) * inv);
  batch->samples += 1;
  batch->vertices = n;
}

std::vector<int> VertexSubset(int total, int count, std::mt19937_64& rng) {
  std::vector<int> all(total);
  std::iota(all.begin(), all.end(), 0);
  if (count <= 0 || count >= total) return all;
  for (int i = 0; i < count; ++i) {
    std::uniform_int_distribution<int> pick(i, total - 1);
    std::swap(all[i], all[pick(rng)]);
  }
  all.resize(count);
  std::sort(all.begin(), all.end());
  return all;
}

// TrainerOptions::vertex_subset_moving: `moving` of the `count` vertices
// drawn without replacement with probability in proportion to `motion`
// (#total, >= 0; keys log(u) / w, the largest win), the rest uniformly from
// the others. Ascending indices.
std::vector<int> MovingVertexSubset(const Eigen::VectorXf& motion, int count,
                                    double moving, std::mt19937_64& rng) {
  const int total = static_cast<int>(motion.size());
  if (count <= 0 || count >= total) return VertexSubset(total, count, rng);
  const int weighted = static_cast<int>(std::lround(moving * count));
  std::uniform_real_distribution<double> unit(0, 1);
  std::vector<std::pair<double, int>> keys;
  keys.reserve(total);
  for (int v = 0; v < total; ++v) {
    const double u = std::max(unit(rng), 1e-300);
    keys.push_back({motion[v] > 0 ? std::log(u) / motion[v]
                                  : -std::numeric_limits<double>::infinity(),
                    v});
  }
  std::partial_sort(keys.begin(), keys.begin() + weighted, keys.end(),
                    [](const auto& a, const auto& b) { return a > b; });
  std::vector<int> rest;
  std::vector<int> out;
  for (int i = 0; i < total; ++i) {
    if (i < weighted &&
        keys[i].first > -std::numeric_limits<double>::infinity())
      out.push_back(keys[i].second);
    else
      rest.push_back(keys[i].second);
  }
  const int remaining = count - static_cast<int>(out.size());
  if (remaining > 0) {
    for (int i : VertexSubset(static_cast<int>(rest.size()), remaining, rng))
      out.push_back(rest[i]);
  }
  std::sort(out.begin(), out.end());
  return out;
}

// Fits the identity prior (ModelConfig::identity_prior) on the training
// split: each training subject one person, each training sample with the
// template side the network trains on most (its prompt's consensus when
// consensus training is on and it has one, else its own T*); then fills
// Samples::prior_maps for every shard (and the mirrored people's with a
// mirror map).
absl::StatusOr<nn::IdentityPrior> FitPrior(
    const TrainerOptions& o, const DatasetReader& reader, const PositionsF& t0,
    const std::vector<int>& mirror, Samples* samples, TrainerSummary* summary) {
  nn::IdentityPriorData data;
  data.template_neutral = t0;
  std::map<int, int> person_of_shard;
  for (int shard = 0; shard < reader.num_shards(); ++shard) {
    if (reader.shards()[shard].split != "train") continue;
    person_of_shard[shard] = static_cast<int>(data.neutrals.size());
    data.neutrals.push_back(&samples->neutrals[shard]);
  }
  for (const Samples::Item& item : samples->items) {
    auto it = person_of_shard.find(item.shard);
    if (it == person_of_shard.end()) continue;
    const bool consensus = o.consensus_fraction > 0 && item.consensus >= 0;
    data.samples.push_back({it->second,
                            consensus ? &samples->consensus[item.consensus]
                                      : &item.template_expression,
                            &item.subject_expression});
  }
  nn::IdentityPriorOptions po;
  po.rank = o.model.identity_prior;
  po.ridge_mm2 = o.identity_prior_ridge_mm2;
  po.threads = o.threads;
  absl::StatusOr<nn::IdentityPrior> prior =
      nn::IdentityPrior::Fit(data, po, &summary->prior);
  if (!prior.ok())
    return absl::Status(
        prior.status().code(),
        absl::StrCat(o.dataset_dir, ": ", prior.status().message()));
  const int shards = reader.num_shards();
  samples->prior_maps.resize(shards);
  if (!mirror.empty()) samples->mirrored_prior_maps.resize(shards);
  const Eigen::RowVector3f flip(-1, 1, 1);
  for (int shard = 0; shard < shards; ++shard) {
    const PositionsF offsets = samples->neutrals[shard] - t0;
    samples->prior_maps[shard] = prior->Maps(prior->Code(offsets));
    if (mirror.empty()) continue;
    PositionsF mirrored(offsets.rows(), 3);
    for (int v = 0; v < offsets.rows(); ++v)
      mirrored.row(v) = offsets.row(mirror[v]).cwiseProduct(flip);
    samples->mirrored_prior_maps[shard] = prior->Maps(prior->Code(mirrored));
  }
  return prior;
}

double LearningRate(const TrainerOptions& o, long long step, long long total) {
  if (step < o.warmup_steps)
    return o.learning_rate * (step + 1) /
           static_cast<double>(o.warmup_steps + 1);
  const double t =
      total > o.warmup_steps
          ? std::min(1.0, (step - o.warmup_steps) /
                              static_cast<double>(total - o.warmup_steps))
          : 1.0;
  const double floor = o.final_learning_rate_fraction;
  return o.learning_rate *
         (floor + (1 - floor) * 0.5 * (1 + std::cos(M_PI * t)));
}

std::string HistoryCsv(const std::vector<EpochRecord>& history) {
  std::string csv =
      "epoch,steps,train_rms_mm,validation_error_mm,learning_rate,seconds,"
      "validation_own_mm\n";
  for (const EpochRecord& r : history)
    absl::StrAppendFormat(&csv, "%d,%d,%.6f,%.6f,%.6g,%.2f,%.6f\n", r.epoch,
                          r.steps, r.train_rms_mm, r.validation_error_mm,
                          r.learning_rate, r.seconds, r.validation_own_mm);
  return csv;
}

// The options that shape a run's trajectory (schedule, sampling, seed), as
// key=value lines: a checkpoint stores them and --resume must match, so a
// resumed run is the uninterrupted one. Device and threads may change.
std::vector<std::pair<std::string, std::string>> ScheduleOptions(
    const TrainerOptions& o) {
  std::vector<std::pair<std::string, std::string>> options = {
      {"epochs", absl::StrCat(o.epochs)},
      {"samples_per_epoch", absl::StrCat(o.samples_per_epoch)},
      {"batch_size", absl::StrCat(o.batch_size)},
      {"vertex_subset", absl::StrCat(o.vertex_subset)},
      {"consensus_fraction", absl::StrCat(o.consensus_fraction)},
      {"consensus_min_subjects", absl::StrCat(o.consensus_min_subjects)},
      {"mirror_fraction", absl::StrCat(o.mirror_fraction)},
      {"learning_rate", absl::StrCat(o.learning_rate)},
      {"final_learning_rate_fraction",
       absl::StrCat(o.final_learning_rate_fraction)},
      {"warmup_steps", absl::StrCat(o.warmup_steps)},
      {"weight_decay", absl::StrCat(o.weight_decay)},
      {"seed", absl::StrCat(o.seed)},
      {"validation_samples", absl::StrCat(o.validation_samples)},
      {"validation_vertices", absl::StrCat(o.validation_vertices)}};
  // Only when on, so checkpoints written before the option resume.
  if (o.weight_average_decay > 0)
    options.push_back(
        {"weight_average_decay", absl::StrCat(o.weight_average_decay)});
  if (o.vertex_subset_moving > 0)
    options.push_back(
        {"vertex_subset_moving", absl::StrCat(o.vertex_subset_moving)});
  if (o.model.identity_prior > 0)
    options.push_back(
        {"identity_prior_ridge_mm2", absl::StrCat(o.identity_prior_ridge_mm2)});
  if (!o.prompt_sheet.empty()) {
    Hasher h;
    for (const Prompt& p : o.prompt_sheet) {
      h.Add(p.name);
      for (const auto& [shape, w] : p.weights) {
        h.Add(shape);
        h.AddValue(w);
      }
    }
    options.push_back({"prompt_sheet", HashToHex(h.digest())});
  }
  return options;
}

std::string ScheduleText(const TrainerOptions& o) {
  std::string text;
  for (const auto& [key, value] : ScheduleOptions(o))
    absl::StrAppend(&text, key, "=", value, "\n");
  return text;
}

// OK when the checkpoint's stored schedule is `o`'s (or it predates stored
// schedules); otherwise names every option that differs.
absl::Status CheckResumeSchedule(const std::string& checkpoint,
                                 const std::string& stored,
                                 const TrainerOptions& o) {
  if (stored.empty()) return absl::OkStatus();
  std::map<std::string, std::string> then;
  for (absl::string_view line :
       absl::StrSplit(stored, '\n', absl::SkipEmpty())) {
    const size_t eq = line.find('=');
    if (eq == absl::string_view::npos)
      return absl::DataLossError(
          absl::StrCat(checkpoint, ": bad schedule entry '", line, "'"));
    then[std::string(line.substr(0, eq))] = std::string(line.substr(eq + 1));
  }
  std::vector<std::string> differ;
  for (const auto& [key, value] : ScheduleOptions(o)) {
    auto it = then.find(key);
    const std::string was = it == then.end() ? "(unset)" : it->second;
    if (was != value)
      differ.push_back(absl::StrCat(key, " ", was, " -> ", value));
  }
  if (differ.empty()) return absl::OkStatus();
  return absl::FailedPreconditionError(absl::StrCat(
      checkpoint, ": checkpoint was written with other training options (",
      absl::StrJoin(differ, ", "),
      "); resume needs the same schedule, or start afresh without --resume"));
}

absl::StatusOr<std::vector<EpochRecord>> ParseHistory(const std::string& csv) {
  std::vector<EpochRecord> out;
  bool header = true;
  for (absl::string_view line : absl::StrSplit(csv, '\n', absl::SkipEmpty())) {
    if (header) {
      header = false;
      continue;
    }
    std::vector<std::string> f = absl::StrSplit(line, ',');
    EpochRecord r;
    // Checkpoints written before validation_own_mm have 6 fields.
    if ((f.size() != 6 && f.size() != 7) ||
        (f.size() == 7 && !absl::SimpleAtod(f[6], &r.validation_own_mm)) ||
        !absl::SimpleAtoi(f[0], &r.epoch) ||
        !absl::SimpleAtoi(f[1], &r.steps) ||
        !absl::SimpleAtod(f[2], &r.train_rms_mm) ||
        !absl::SimpleAtod(f[3], &r.validation_error_mm) ||
        !absl::SimpleAtod(f[4], &r.learning_rate) ||
        !absl::SimpleAtod(f[5], &r.seconds))
      return absl::DataLossError(
          absl::StrCat("checkpoint history line '", line, "'"));
    out.push_back(r);
  }
  return out;
}

absl::Status WriteLogAndPlot(const TrainerOptions& o,
                             const std::vector<EpochRecord>& history) {
  const std::string csv =
      o.log_csv_path.empty() ? o.output_path + ".csv" : o.log_csv_path;
  const std::string png =
      o.plot_png_path.empty() ? o.output_path + ".png" : o.plot_png_path;
  NFDT_RETURN_IF_ERROR(WriteFileAtomically(csv, HistoryCsv(history)));
  Curve train, validation, own;
  train.color = {40, 90, 200};
  train.label = "train rms";
  validation.color = {210, 50, 40};
  validation.label =
      o.consensus_fraction > 0 ? "validation (consensus)" : "validation mean";
  own.color = {40, 150, 60};
  own.label = "validation (own T*)";
  for (const EpochRecord& r : history) {
    if (r.epoch > 0) {
      train.x.push_back(r.epoch);
      train.y.push_back(r.train_rms_mm);
    }
    validation.x.push_back(r.epoch);
    validation.y.push_back(r.validation_error_mm);
    if (r.validation_own_mm >= 0) {
      own.x.push_back(r.epoch);
      own.y.push_back(r.validation_own_mm);
    }
  }
  std::vector<Curve> curves = {train, validation};
  if (!own.x.empty()) curves.push_back(own);
  return WritePng(png, PlotCurves(curves, {"epoch", "mm"}));
}

}  // namespace

absl::StatusOr<TrainerSummary> Train(const TrainerOptions& options_in) {
  NFDT_RETURN_IF_ERROR(options_in.Validate());
  TrainerOptions o = options_in;
  const std::string checkpoint =
      o.checkpoint_path.empty() ? o.output_path + ".ckpt" : o.checkpoint_path;
  NFDT_ASSIGN_OR_RETURN(DatasetReader reader,
                        DatasetReader::Open(o.dataset_dir));
  const Mesh& dataset_template = reader.template_neutral();
  if (o.template_rig.neutral.num_vertices() == 0) {
    o.template_rig = Rig();
    o.template_rig.neutral = dataset_template;
  } else if (TopologyHash(o.template_rig.neutral.num_vertices(),
                          o.template_rig.neutral.faces) !=
             reader.template_topology()) {
    return absl::FailedPreconditionError(
        absl::StrCat("template rig (", o.template_rig.neutral.num_vertices(),
                     " vertices) is not the dataset's template (",
                     reader.template_vertices(), " vertices, topology ",
                     HashToHex(reader.template_topology()), ")"));
  }
  const Bounds bounds = ComputeBounds(dataset_template.positions);
  const Eigen::RowVector3d center = 0.5 * (bounds.min + bounds.max);
  for (int k = 0; k < 3; ++k) o.model.center_mm[k] = center[k];

  std::vector<int> train = reader.SamplesInSplit("train");
  std::vector<int> heldout = reader.SamplesInSplit("heldout");
  if (train.empty())
    return absl::FailedPreconditionError(
        absl::StrCat(o.dataset_dir, ": no training samples (split 'train')"));
  NFDT_ASSIGN_OR_RETURN(Samples samples, LoadAll(reader, o.threads));
  TrainerSummary summary;
  if (o.consensus_fraction > 0) {
    NFDT_ASSIGN_OR_RETURN(const auto posed,
                          PosedPrompts(o.prompt_sheet, o.template_rig,
                                       dataset_template.positions));
    summary.consensus_prompts =
        BuildConsensus(reader, o.consensus_min_subjects, posed, &samples,
                       &summary.sheet_prompts);
    if (!o.prompt_sheet.empty() && summary.sheet_prompts == 0)
      return absl::FailedPreconditionError(absl::StrCat(
          o.dataset_dir, ": none of the prompt sheet's ", o.prompt_sheet.size(),
          " prompts names a static expression of the dataset (expected "
          "sample names \"expressions/<prompt>\")"));
    if (summary.consensus_prompts == 0)
      return absl::FailedPreconditionError(absl::StrCat(
          o.dataset_dir, ": consensus_fraction ", o.consensus_fraction,
          " needs static expressions of the same name from at least ",
          o.consensus_min_subjects,
          " training subjects (a shared prompt list); none found"));
  }
  const PositionsF t0 = dataset_template.positions.cast<float>();
  const int nv = reader.template_vertices();
  if (o.vertex_codes) o.model.vertex_codes = nv;
  if (o.model.vertex_codes != 0 && o.model.vertex_codes != nv)
    return absl::InvalidArgumentError(
        absl::StrCat("model vertex_codes ", o.model.vertex_codes,
                     " is not the template's vertex count ", nv));
  std::vector<int> mirror_map;
  if (o.mirror_fraction > 0) {
    absl::StatusOr<std::vector<int>> map =
        MirrorMap(dataset_template, o.model.center_mm[0], o.threads);
    if (!map.ok())
      return absl::FailedPreconditionError(
          absl::StrCat(o.dataset_dir, ": ", map.status().message()));
    mirror_map = *std::move(map);
  }

  nn::IdentityPrior prior;
  if (o.model.identity_prior > 0) {
    NFDT_ASSIGN_OR_RETURN(
        prior, FitPrior(o, reader, t0, mirror_map, &samples, &summary));
  }

  summary.train_samples = static_cast<int>(train.size());
  summary.heldout_samples = static_cast<int>(heldout.size());
  for (const ShardInfo& s : reader.shards())
    (s.split == "heldout" ? summary.heldout_subjects
                          : summary.train_subjects) += 1;
  summary.template_vertices = nv;

  nn::LearnerOptions lo;
  lo.config = o.model;
  lo.device = o.device;
  lo.threads = o.threads;
  lo.seed = o.seed;
  lo.weight_decay = o.weight_decay;
  lo.weight_average_decay = o.weight_average_decay;
  NFDT_ASSIGN_OR_RETURN(std::unique_ptr<nn::Learner> learner,
                        nn::Learner::Create(lo));
  summary.parameters = learner->num_parameters();

  nn::ModelFile model;
  model.config = o.model;
  model.template_rig = o.template_rig;
  model.template_topology = reader.template_topology();
  model.prior = std::move(prior);
  model.provenance.build = NFDT_BUILD_ID;
  model.provenance.dataset_hash = HashToHex(reader.dataset_hash());
  model.provenance.train_samples = static_cast<long long>(train.size());
  model.provenance.notes = o.notes;

  int start_epoch = 0;
  long long step = 0;
  std::vector<EpochRecord> history;
  if (o.resume && FileExists(checkpoint)) {
    NFDT_ASSIGN_OR_RETURN(
        nn::ModelFile ck,
        nn::ReadModelFile(checkpoint, reader.template_topology()));
    if (ck.config.Serialize() != o.model.Serialize())
      return absl::FailedPreconditionError(absl::StrCat(
          checkpoint,
          ": checkpoint has another model config; resume needs the "
          "same --width/--blocks/... as the run that wrote it"));
    if (ck.provenance.dataset_hash != model.provenance.dataset_hash)
      return absl::FailedPreconditionError(absl::StrCat(
          checkpoint, ": checkpoint was trained on dataset ",
          ck.provenance.dataset_hash, ", not ", model.provenance.dataset_hash));
    NFDT_RETURN_IF_ERROR(
        CheckResumeSchedule(checkpoint, ck.extra["schedule"], o));
    NFDT_RETURN_IF_ERROR(learner->SetWeights(ck.weights));
    NFDT_RETURN_IF_ERROR(learner->SetOptimizerState(ck.extra["optimizer"]));
    absl::Status average = learner->SetAverageState(ck.extra["average"]);
    if (!average.ok())
      return absl::FailedPreconditionError(
          absl::StrCat(checkpoint, ": ", average.message()));
    if (!absl::SimpleAtoi(ck.extra["step"], &step))
      return absl::DataLossError(absl::StrCat(checkpoint, ": bad step entry"));
    start_epoch = ck.provenance.epochs;
    NFDT_ASSIGN_OR_RETURN(history, ParseHistory(ck.extra["history"]));
  }

  // Validation set: fixed held-out samples and vertex subsets for every epoch.
  // With consensus training their template side is the consensus too (the
  // held-out people doing what the template does, as at inference), and
  // `validation_own` holds the same samples with their own T*.
  std::vector<nn::Batch> validation, validation_own;
  {
    std::mt19937_64 rng(o.seed * 7919 + 17);
    std::vector<int> pick = heldout;
    std::shuffle(pick.begin(), pick.end(), rng);
    if (o.validation_samples > 0 &&
        static_cast<int>(pick.size()) > o.validation_samples)
      pick.resize(o.validation_samples);
    std::sort(pick.begin(), pick.end());
    for (size_t i = 0; i < pick.size(); ++i) {
      if (i % o.batch_size == 0) validation.emplace_back();
      const std::vector<int> vertices =
          VertexSubset(nv, o.validation_vertices, rng);
      AddToBatch(o.model, t0, samples, pick[i], vertices, &validation.back(),
                 o.consensus_fraction > 0);
      if (o.consensus_fraction > 0) {
        if (i % o.batch_size == 0) validation_own.emplace_back();
        AddToBatch(o.model, t0, samples, pick[i], vertices,
                   &validation_own.back());
      }
    }
  }
  auto mean_error =
      [&](const std::vector<nn::Batch>& batches) -> absl::StatusOr<double> {
    if (batches.empty()) return -1.0;
    double sum = 0;
    int count = 0;
    for (const nn::Batch& b : batches) {
      NFDT_ASSIGN_OR_RETURN(double e, learner->MeanErrorMm(b));
      sum += e * b.samples;
      count += b.samples;
    }
    return sum / count;
  };

  const int per_epoch = o.samples_per_epoch > 0
                            ? std::min<int>(o.samples_per_epoch, train.size())
                            : static_cast<int>(train.size());
  const long long steps_per_epoch =
      (per_epoch + o.batch_size - 1) / o.batch_size;
  const long long total_steps = steps_per_epoch * std::max(1, o.epochs);
  ProgressClock clock;
  NFDT_ASSIGN_OR_RETURN(summary.initial_validation_error_mm,
                        mean_error(validation));
  if (history.empty()) {
    EpochRecord r;
    r.validation_error_mm = summary.initial_validation_error_mm;
    NFDT_ASSIGN_OR_RETURN(r.validation_own_mm, mean_error(validation_own));
    r.learning_rate = LearningRate(o, 0, total_steps);
    history.push_back(r);
  }
  long long samples_seen = 0;
  const long long steps_this_run =
      steps_per_epoch *
      std::max(
          0, (o.stop_after_epochs > 0 ? std::min(o.epochs, o.stop_after_epochs)
                                      : o.epochs) -
                 start_epoch);
  long long steps_done_run = 0;
  const int last_epoch = o.stop_after_epochs > 0
                             ? std::min(o.epochs, o.stop_after_epochs)
                             : o.epochs;
  for (int epoch = start_epoch; epoch < last_epoch; ++epoch) {
    // Seeded per epoch, so a resumed run draws what the uninterrupted one
    // would.
    std::mt19937_64 rng(o.seed * 1000003 + epoch);
    std::vector<int> order = train;
    std::shuffle(order.begin(), order.end(), rng);
    order.resize(per_epoch);
    double loss_sum = 0;
    int loss_count = 0;
    double lr = 0;
    for (int begin = 0; begin < per_epoch; begin += o.batch_size) {
      nn::Batch batch;
      const int end = std::min(per_epoch, begin + o.batch_size);
      for (int i = begin; i < end; ++i) {
        // Drawn only when asked for, so runs without it keep their stream.
        const bool consensus =
            o.consensus_fraction > 0 && std::uniform_real_distribution<double>(
                                            0, 1)(rng) < o.consensus_fraction;
        const bool mirror = o.mirror_fraction > 0 &&
                            std::uniform_real_distribution<double>(0, 1)(rng) <
                                o.mirror_fraction;
        std::vector<int> subset;
        if (o.vertex_subset_moving > 0) {
          const Samples::Item& item = samples.items[order[i]];
          const PositionsF& side = consensus && item.consensus >= 0
                                       ? samples.consensus[item.consensus]
                                       : item.template_expression;
          Eigen::VectorXf motion = (side - t0).rowwise().norm();
          if (mirror) {
            const Eigen::VectorXf own = motion;
            for (int v = 0; v < nv; ++v) motion[v] = own[mirror_map[v]];
          }
          subset = MovingVertexSubset(motion, o.vertex_subset,
                                      o.vertex_subset_moving, rng);
        } else {
          subset = VertexSubset(nv, o.vertex_subset, rng);
        }
        AddToBatch(o.model, t0, samples, order[i], subset, &batch, consensus,
                   mirror ? &mirror_map : nullptr);
      }
      lr = LearningRate(o, step, total_steps);
      NFDT_ASSIGN_OR_RETURN(double loss, learner->Step(batch, lr));
      loss_sum += loss * batch.samples;
      loss_count += batch.samples;
      samples_seen += batch.samples;
      ++step;
      ++steps_done_run;
      if (o.progress && (steps_done_run % 10 == 0 || end == per_epoch)) {
        Progress p = clock.Make("train", steps_done_run, steps_this_run);
        p.detail = absl::StrFormat("epoch %d/%d loss %.3f mm rms, val %.3f mm",
                                   epoch + 1, o.epochs,
                                   std::sqrt(3 * loss_sum / loss_count) *
                                       o.model.displacement_scale_mm,
                                   history.back().validation_error_mm);
        o.progress(p);
      }
    }
    EpochRecord r;
    r.epoch = epoch + 1;
    r.steps = step;
    // mse is per coordinate, normalised: rms vertex error = sqrt(3 mse) * ds.
    r.train_rms_mm =
        std::sqrt(3 * loss_sum / loss_count) * o.model.displacement_scale_mm;
    NFDT_ASSIGN_OR_RETURN(r.validation_error_mm, mean_error(validation));
    NFDT_ASSIGN_OR_RETURN(r.validation_own_mm, mean_error(validation_own));
    r.learning_rate = lr;
    r.seconds = clock.Make("", 0, 0).elapsed_s;
    history.push_back(r);
    ++summary.epochs_run;

    model.provenance.epochs = epoch + 1;
    model.provenance.validation_error_mm = r.validation_error_mm;
    model.weights = learner->Weights();
    model.extra.clear();
    NFDT_ASSIGN_OR_RETURN(model.extra["optimizer"], learner->OptimizerState());
    if (o.weight_average_decay > 0) {
      NFDT_ASSIGN_OR_RETURN(model.extra["average"], learner->AverageState());
    }
    model.extra["step"] = absl::StrCat(step);
    model.extra["history"] = HistoryCsv(history);
    model.extra["schedule"] = ScheduleText(o);
    NFDT_RETURN_IF_ERROR(nn::WriteModelFile(checkpoint, model));
    NFDT_RETURN_IF_ERROR(WriteLogAndPlot(o, history));
  }

  model.provenance.epochs = std::max(start_epoch, last_epoch);
  model.provenance.validation_error_mm = history.back().validation_error_mm;
  model.weights = learner->AveragedWeights();
  model.extra.clear();
  NFDT_RETURN_IF_ERROR(nn::WriteModelFile(o.output_path, model));
  NFDT_RETURN_IF_ERROR(WriteLogAndPlot(o, history));

  summary.epochs_total = model.provenance.epochs;
  summary.steps = step;
  summary.final_validation_error_mm = history.back().validation_error_mm;
  summary.seconds = clock.Make("", 0, 0).elapsed_s;
  summary.samples_per_second =
      summary.seconds > 0 ? samples_seen / summary.seconds : 0;
  summary.history = std::move(history);
  return summary;
}

}  // namespace nfdt::trainer
