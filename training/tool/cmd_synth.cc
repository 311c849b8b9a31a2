// nfdt synth: writes the synthetic face world (template rig, subject database,
// true template expressions, evaluation set, manifest) in the layout of
// notes/world_layout.md. Deterministic for a seed; uses every core.

#include <chrono>
#include <cstdio>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/base/files.h"
#include "core/base/flags.h"
#include "core/base/hash.h"
#include "core/base/parallel.h"
#include "core/base/progress.h"
#include "core/base/status_macros.h"
#include "core/io/eval_set.h"
#include "core/io/mesh_io.h"
#include "core/io/prompt_sheet.h"
#include "core/synth/world.h"
#include "nlohmann/json.hpp"
#include "training/tool/cli.h"
#include "training/tool/command.h"

namespace nfdt::tool {
namespace {

using json = nlohmann::json;
using synth::World;

// Non-zero activations by unit name.
json ActivationsJson(const synth::Activations& a, synth::UnitSet set) {
  json out = json::object();
  for (int k = 0; k < a.size(); ++k) {
    if (a(k) != 0) out[synth::ActionUnitNames(set)[k]] = a(k);
  }
  return out;
}

json FramesJson(const std::vector<synth::Activations>& frames,
                synth::UnitSet set) {
  json out = json::array();
  for (const auto& a : frames) out.push_back(ActivationsJson(a, set));
  return out;
}

// A subject's expressions (OBJ with the given faces: positions and faces
// only, UVs are on the neutral) and sequences (PC2) under `dir`, named as in
// the database layout (core/io/eval_set.h).
absl::Status WriteShapes(const std::string& dir, const synth::Subject& subject,
                         const PolygonFaces& faces,
                         const std::vector<Positions>& expressions,
                         const std::vector<std::vector<Positions>>& sequences) {
  NFDT_RETURN_IF_ERROR(MakeDirectories(dir + "/expressions"));
  NFDT_RETURN_IF_ERROR(MakeDirectories(dir + "/sequences"));
  Mesh mesh;
  mesh.faces = faces;
  for (size_t e = 0; e < expressions.size(); ++e) {
    mesh.positions = expressions[e];
    NFDT_RETURN_IF_ERROR(WriteMesh(
        dir + "/expressions/" + subject.expressions[e].name + ".obj", mesh));
  }
  for (size_t q = 0; q < sequences.size(); ++q) {
    NFDT_RETURN_IF_ERROR(WritePointCache(
        dir + "/sequences/" + subject.sequences[q].name + ".pc2",
        sequences[q]));
  }
  return absl::OkStatus();
}

// A database subject folder: neutral, split and the captures.
absl::Status WriteDatabaseSubject(const std::string& dir,
                                  const synth::Subject& subject,
                                  const synth::SubjectData& data) {
  NFDT_RETURN_IF_ERROR(WriteShapes(dir, subject, data.neutral.faces,
                                   data.expressions, data.sequences));
  NFDT_RETURN_IF_ERROR(WriteMesh(dir + "/neutral.obj", data.neutral));
  return WriteFileAtomically(dir + "/split", subject.split + "\n");
}

absl::Status WriteSubject(const World& world, int index,
                          const std::string& out) {
  const synth::Subject& subject = world.subjects()[index];
  const synth::SubjectData data = world.GenerateSubject(index);
  NFDT_RETURN_IF_ERROR(
      WriteDatabaseSubject(out + "/database/" + subject.name, subject, data));
  return WriteShapes(out + "/truth/" + subject.name, subject,
                     world.template_topology().faces, data.truth_expressions,
                     data.truth_sequences);
}

// The capture session's prompt sheet (core/io/prompt_sheet.h): each shared
// prompt's nominal activations as weights of the template rig's shapes, one
// shape per action unit of the same name.
absl::Status WriteWorldPromptSheet(const World& world,
                                   const std::string& path) {
  PromptSheet sheet;
  for (const synth::Expression& e : world.prompts()) {
    Prompt p;
    p.name = e.name;
    for (int k = 0; k < e.activations.size(); ++k) {
      if (e.activations(k) != 0)
        p.weights.emplace_back(synth::ActionUnitNames(world.options().units)[k],
                               e.activations(k));
    }
    sheet.push_back(std::move(p));
  }
  return WritePromptSheet(path, sheet);
}

// A held-out subject's captures on the irregular tessellation, in the
// database layout, without head motion: the ground truth of
// `nfdt eval --dataset D --target-database WORLD/eval/irregular_captures`.
absl::Status WriteIrregularCaptures(const World& world, int index,
                                    const std::string& out) {
  const synth::Subject& subject = world.subjects()[index];
  return WriteDatabaseSubject(out + "/eval/irregular_captures/" + subject.name,
                              subject, world.GenerateIrregularCaptures(index));
}

// Subjects with an irregular eval case (the held-out subjects in eval/).
std::vector<int> IrregularlyCapturedSubjects(const World& world) {
  std::vector<int> out;
  for (const synth::EvalCaseSpec& c : world.eval_cases()) {
    if (c.irregular && c.subject_index >= 0) out.push_back(c.subject_index);
  }
  return out;
}

absl::Status WriteManifest(const World& world, int test_world,
                           const std::string& out) {
  const auto& o = world.options();
  json m;
  m["units"] = "mm";
  m["seed"] = o.seed;
  m["people_seed"] = o.people_seed != 0 ? o.people_seed : o.seed;
  if (test_world > 0) m["test_world"] = test_world;
  m["resolution"] = synth::ResolutionName(o.resolution);
  m["action_units"] = synth::ActionUnitNames(o.units);
  m["action_unit_set"] = synth::UnitSetName(o.units);
  auto topo = [](const synth::Topology& t) {
    return json{{"name", t.name},
                {"id", HashToHex(TopologyHash(t.vertices, t.faces))},
                {"vertices", t.vertices},
                {"faces", t.faces.num_faces()}};
  };
  m["topologies"] = {{"template", topo(world.template_topology())},
                     {"irregular", topo(world.irregular_topology())}};
  m["whole_head"] = o.whole_head;
  m["template"] = {{"rig_glb", "template/rig.glb"},
                   {"rig_folder", "template/rig"},
                   {"topology", "template"}};
  m["head_motion"] = o.head_motion;
  m["shared_prompts"] = o.shared_prompts;
  m["unit_prompts"] = o.unit_prompts;
  if (!world.prompts().empty()) m["prompt_sheet"] = "database/prompts.json";
  json subjects = json::array();
  for (const synth::Subject& s : world.subjects()) {
    json e = json::array(), q = json::array();
    for (const auto& x : s.expressions) {
      e.push_back(
          {{"name", x.name},
           {"path", "database/" + s.name + "/expressions/" + x.name + ".obj"},
           {"truth", "truth/" + s.name + "/expressions/" + x.name + ".obj"},
           {"activations", ActivationsJson(x.activations, o.units)}});
    }
    for (const auto& x : s.sequences) {
      q.push_back(
          {{"name", x.name},
           {"path", "database/" + s.name + "/sequences/" + x.name + ".pc2"},
           {"truth", "truth/" + s.name + "/sequences/" + x.name + ".pc2"},
           {"frames", x.frames.size()},
           {"activations", FramesJson(x.frames, o.units)}});
    }
    subjects.push_back({{"name", s.name},
                        {"split", s.split},
                        {"topology", "template"},
                        {"neutral", "database/" + s.name + "/neutral.obj"},
                        {"expressions", e},
                        {"sequences", q}});
  }
  m["subjects"] = subjects;
  json cases = json::array();
  for (const auto& c : world.eval_cases()) {
    cases.push_back(
        {{"name", c.name},
         {"kind", c.kind},
         {"subject", c.subject},
         {"folder", "eval/" + c.name},
         {"target_topology", c.production  ? "production"
                             : c.irregular ? "irregular"
                             : c.on_body   ? "template, on a body"
                                           : "template"},
         {"template_frames", c.linear_template ? "linear_blend" : "model"},
         {"frames", c.frames.size()},
         {"activations", FramesJson(c.frames, o.units)}});
  }
  json captured = json::array();
  for (int s : IrregularlyCapturedSubjects(world))
    captured.push_back(world.subjects()[s].name);
  m["eval"] = {{"manifest", "eval/manifest.json"},
               {"cases", cases},
               {"irregular_captures",
                {{"folder", "eval/irregular_captures"},
                 {"topology", "irregular"},
                 {"head_motion", false},
                 {"subjects", captured}}}};
  return WriteFileAtomically(out + "/manifest.json", m.dump(1) + "\n");
}

int RunSynth(const std::vector<std::string>& args) {
  FlagSet flags("nfdt synth",
                "Generates the synthetic face world: template rig, subject "
                "database, true template expressions, evaluation set.");
  std::string out, res = "lo", units = "core";
  int seed = 1, subjects = 120, heldout = -1, expressions = 40, sequences = 2,
      frames = 60, eval_subjects = -1, threads = 0, test_world = 0;
  bool head_motion = true, shared_prompts = true, unit_prompts = false,
       whole_head = false;
  flags.String("out", &out, "output folder (the world)", /*required=*/true);
  flags.Int("seed", &seed,
            "random seed (same seed, same world), in [0, 999999]");
  flags.Int("test-world", &test_world,
            "K >= 1: test world K of the --seed world: its template, "
            "new people (people seed K * 2^32 + 1000000) who are all held "
            "out; "
            "report on these, choose nothing on them");
  flags.Int("subjects", &subjects, "database subjects (train + held out)");
  flags.Int("heldout", &heldout, "held-out subjects (-1: subjects / 6)");
  flags.String("res", &res, "template resolution: lo (1k), mid (5k), hi (20k)");
  flags.Int("expressions", &expressions, "static expressions per subject");
  flags.Int("sequences", &sequences, "sequences per subject");
  flags.Int("frames", &frames, "frames per sequence");
  flags.Int("eval-subjects", &eval_subjects,
            "held-out subjects in eval/ (-1: all); small for tests and CI");
  flags.Bool("head-motion", &head_motion,
             "small rigid head motion on database captures");
  flags.Bool("shared-prompts", &shared_prompts,
             "database expressions from one prompt list for every subject "
             "(each performing it with their own intensities)");
  flags.Bool("unit-prompts", &unit_prompts,
             "the shared prompt list opens with every action unit alone at "
             "full activation (a FACS session), then the combinations; "
             "--expressions counts both");
  flags.Bool("whole-head", &whole_head,
             "whole heads (core/synth/world.h): the face with its lips "
             "together, an inner mouth, eyeballs, teeth and the skin round "
             "the head and down the neck, for the template, the database "
             "and the eval targets (no body cases); the default model is "
             "not trained for them");
  flags.String("units", &units,
               "the template rig's action units: core (26, the default "
               "model's) or arkit (ARKit's 52 names but tongueOut, 51; "
               "core/synth/face_model.h)");
  flags.Int("threads", &threads,
            "worker threads (0: three per core, writing waits on the disk)");
  if (int rc = ParseOrExit(flags, args); rc >= 0) return rc;

  if (seed < 0 || seed > 999999) {
    return Fail(absl::InvalidArgumentError(
        absl::StrCat("--seed: must be in [0, 999999], got ", seed,
                     " (test worlds: --test-world)")));
  }
  synth::WorldOptions options;
  options.seed = static_cast<uint64_t>(seed);
  options.subjects = subjects;
  options.heldout = heldout;
  if (test_world != 0) {
    absl::StatusOr<uint64_t> people = synth::TestWorldPeopleSeed(test_world);
    if (!people.ok()) return Fail(people.status());
    // Everyone in a test world is held out: a training run on its
    // database finds no training subject.
    options.people_seed = *people;
    options.heldout = subjects;
  }
  absl::StatusOr<synth::Resolution> r = synth::ParseResolution(res);
  if (!r.ok()) return Fail(r.status());
  options.resolution = *r;
  options.expressions = expressions;
  options.shared_prompts = shared_prompts;
  options.unit_prompts = unit_prompts;
  options.whole_head = whole_head;
  absl::StatusOr<synth::UnitSet> unit_set = synth::ParseUnitSet(units);
  if (!unit_set.ok()) return Fail(unit_set.status());
  options.units = *unit_set;
  options.sequences = sequences;
  options.sequence_frames = frames;
  options.eval_subjects = eval_subjects;
  options.head_motion = head_motion;
  if (absl::Status s = options.Validate(); !s.ok()) return Fail(s);

  const auto start = std::chrono::steady_clock::now();
  const World world(options);
  absl::Status status = MakeDirectories(out + "/template");
  if (status.ok()) {
    const Rig rig = world.TemplateRig();
    status = WriteRig(out + "/template/rig.glb", rig);
    if (status.ok()) status = WriteRig(out + "/template/rig", rig);
  }
  if (!status.ok()) return Fail(status);

  // Writing waits on the disk more than on the CPU: a few workers per core
  // keep every core busy.
  const int workers = threads > 0 ? threads : 3 * HardwareThreads();
  std::mutex mu;
  const ProgressCallback progress = TerminalProgress();
  const ProgressClock clock;
  const std::vector<int> captured = IrregularlyCapturedSubjects(world);
  const long long total = static_cast<long long>(
      world.subjects().size() + world.eval_cases().size() + captured.size());
  long long done = 0;
  auto finish = [&](const absl::Status& s) {
    std::lock_guard<std::mutex> lock(mu);
    if (!s.ok() && status.ok()) status = s;
    progress(clock.Make("synth", ++done, total));
  };
  ParallelFor(
      0, static_cast<int>(world.subjects().size()),
      [&](int i) { finish(WriteSubject(world, i, out)); }, workers);
  if (status.ok() && !world.prompts().empty())
    status = WriteWorldPromptSheet(world, out + "/database/prompts.json");
  if (!status.ok()) return Fail(status);

  const std::string eval_dir = out + "/eval";
  ParallelFor(
      0, static_cast<int>(world.eval_cases().size()),
      [&](int c) {
        absl::StatusOr<synth::EvalCaseResult> made = world.GenerateEvalCase(c);
        if (!made.ok()) {
          finish(made.status());
          return;
        }
        const synth::EvalCaseResult& r = *made;
        EvalCaseData data;
        data.target_neutral = r.target_neutral;
        data.template_frames = r.template_frames;
        data.ground_truth = r.ground_truth;
        data.scored_vertices = r.scored_vertices;
        data.delivered =
            world.eval_cases()[c].on_body || world.eval_cases()[c].production;
        data.unit_mm = r.unit_mm;
        absl::Status s =
            MakeDirectories(eval_dir + "/" + world.eval_cases()[c].name);
        if (s.ok())
          s = WriteEvalCase(eval_dir + "/" + world.eval_cases()[c].name, data);
        finish(s);
      },
      workers);
  if (!status.ok()) return Fail(status);
  ParallelFor(
      0, static_cast<int>(captured.size()),
      [&](int i) { finish(WriteIrregularCaptures(world, captured[i], out)); },
      workers);
  if (!status.ok()) return Fail(status);
  EvalSet set;
  set.folder = eval_dir;
  set.template_rig_path = out + "/template/rig.glb";
  for (const auto& c : world.eval_cases()) {
    set.cases.push_back({c.name, c.kind, c.subject, eval_dir + "/" + c.name});
  }
  status = WriteEvalSetManifest(set);
  if (status.ok()) status = WriteManifest(world, test_world, out);
  if (!status.ok()) return Fail(status);

  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  std::printf(
      "wrote %s: %zu subjects (%d vertices, topology %s), %zu eval cases, "
      "resolution %s, seed %d in %.1f s (%d workers)\n",
      out.c_str(), world.subjects().size(), world.template_topology().vertices,
      HashToHex(TopologyHash(world.template_topology().vertices,
                             world.template_topology().faces))
          .c_str(),
      world.eval_cases().size(), synth::ResolutionName(options.resolution),
      seed, seconds, workers);
  return kExitOk;
}

}  // namespace

NFDT_REGISTER_COMMAND("synth", "generate the synthetic face world", RunSynth);

}  // namespace nfdt::tool
