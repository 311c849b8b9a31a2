// nfdt transfer / nfdt transfer-rig: a trained model applied to one target.

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/files.h"
#include "core/geometry/correspondence.h"
#include "core/geometry/head_region.h"
#include "core/geometry/shape_checks.h"
#include "core/geometry/template_match.h"
#include "core/io/mesh_io.h"
#include "core/nn/engine.h"
#include "training/tool/cli.h"

namespace nfdt::tool {
namespace {

struct EngineFlags {
  std::string model, target, device = "cpu", units = "auto", up = "auto",
                             front = "auto", method = "nfdt";
  int threads = 0;
  double correction_smoothing_mm = TargetOptions().correction_smoothing_mm;
  bool keep_pose = false, map_template = false, lid_travel = true,
       smooth_extension = true, prior_placement = true;
  void Add(FlagSet& flags) {
    flags.String("model", &model, "model file (nfdt train)", true);
    flags.String("target", &target, "target neutral mesh (any topology)", true);
    flags.String("target-units", &units,
                 "units of the target's coordinates (another topology): auto, "
                 "mm, cm, dm, in or m; the output keeps them");
    flags.String("target-up", &up,
                 "the target's up axis (+x, -x, +y, -y, +z, -z) or auto "
                 "(found from its neck; +y when it has none)");
    flags.String("target-front", &front,
                 "the axis the target's face looks along, or auto (found "
                 "from the face's side; +z when it has no neck)");
    flags.Bool("keep-pose", &keep_pose,
               "the target is in the template's frame and millimetres "
               "already (a registered subject): use it as it is");
    flags.String("device", &device, "cpu, cuda or cuda:N");
    flags.Int("threads", &threads, "CPU threads (0: all)");
    flags.String("method", &method,
                 "nfdt (the model as trained), prior (its identity prior "
                 "alone) or delta (delta transfer through the same "
                 "registration, no model): to compare what the network adds");
    flags.Bool("lid-travel", &lid_travel,
               "scale the lids' travel to the target's eye opening (the gap "
               "between its lids' front edges against the template's); "
               "--lid-travel=false moves them by the template's millimetres");
    flags.Bool("smooth-extension", &smooth_extension,
               "move the target's skin beyond the template's face (under the "
               "jaw, the neck, the scalp) by the smooth extension of the "
               "face's motion, still from 80 mm off it; "
               "--smooth-extension=false fades the motion out from 5 to 40 "
               "mm instead");
    flags.Bool("prior-placement", &prior_placement,
               "with a model that has an identity prior: shift and turn the "
               "target (another topology) where the prior's model of "
               "neutrals puts it before the model reads it; "
               "--prior-placement=false keeps the alignment's placement");
    flags.Double("correction-smoothing-mm", &correction_smoothing_mm,
                 "a target of another topology: smooth what the model adds "
                 "to delta transfer over the target's surface by a heat "
                 "kernel of about this width in mm, so a dense head gets no "
                 "creases at its vertices' spacing (methods nfdt and prior); "
                 "0 keeps it as the model gives it");
    flags.Bool("map-template", &map_template,
               "frames authored against another neutral of the model's "
               "topology: move them onto the model's template (frame - given "
               "neutral + model neutral) instead of refusing");
  }
};

// Frames authored against `given` (named `source`), ready for the engine:
// refused when `given` is not the model's template, unless --map-template
// moves them onto it (core/geometry/template_match.h).
absl::StatusOr<std::vector<Positions>> ForModel(const Engine& engine,
                                                const EngineFlags& f,
                                                const Mesh& given,
                                                const std::string& source,
                                                std::vector<Positions> frames) {
  const Mesh& own = engine.template_rig().neutral;
  absl::Status match = CheckTemplateMatches(own, f.model, given, source);
  if (match.ok()) return frames;
  if (!f.map_template || own.num_vertices() != given.num_vertices())
    return match;
  return MapFramesToTemplate(frames, given.positions, own.positions);
}

// How the flags say the target is read; INVALID_ARGUMENT naming the flag.
absl::StatusOr<TargetOptions> ReadTargetFlags(const EngineFlags& f) {
  TargetOptions to;
  absl::StatusOr<double> unit_mm = ParseUnits(f.units);
  if (!unit_mm.ok())
    return absl::InvalidArgumentError(
        absl::StrCat("--target-units: ", unit_mm.status().message()));
  absl::StatusOr<Eigen::RowVector3d> up = ParseDirection(f.up);
  if (!up.ok())
    return absl::InvalidArgumentError(
        absl::StrCat("--target-up: ", up.status().message()));
  absl::StatusOr<Eigen::RowVector3d> front = ParseDirection(f.front);
  if (!front.ok())
    return absl::InvalidArgumentError(
        absl::StrCat("--target-front: ", front.status().message()));
  if (!up->isZero() && up->cwiseAbs() == front->cwiseAbs())
    return absl::InvalidArgumentError(
        "--target-front: must not lie along --target-up");
  to.unit_mm = *unit_mm;
  to.keep_pose = f.keep_pose;
  to.up = *up;
  to.front = *front;
  to.lid_travel = f.lid_travel;
  to.smooth_extension = f.smooth_extension;
  to.prior_placement = f.prior_placement;
  if (!(f.correction_smoothing_mm >= 0) ||
      !std::isfinite(f.correction_smoothing_mm))
    return absl::InvalidArgumentError(
        "--correction-smoothing-mm: must be finite and >= 0 (0: off)");
  to.correction_smoothing_mm = f.correction_smoothing_mm;
  return to;
}

// Loads the engine and registers the target; prints what it does.
absl::StatusOr<std::unique_ptr<Engine>> Open(const EngineFlags& f,
                                             Mesh* neutral, std::string* id) {
  absl::StatusOr<TargetOptions> to = ReadTargetFlags(f);
  if (!to.ok()) return to.status();
  EngineOptions eo;
  if (f.method == "prior") {
    eo.output = EngineOptions::Output::kIdentityPriorOnly;
  } else if (f.method == "delta") {
    eo.output = EngineOptions::Output::kDeltaTransfer;
  } else if (f.method != "nfdt") {
    return absl::InvalidArgumentError(absl::StrCat(
        "--method: \"", f.method, "\" is not nfdt, prior or delta"));
  }
  eo.device = f.device;
  eo.threads = f.threads;
  absl::StatusOr<std::unique_ptr<Engine>> engine = Engine::Load(f.model, eo);
  if (!engine.ok()) return engine.status();
  absl::StatusOr<Mesh> mesh = ReadMesh(f.target);
  if (!mesh.ok()) return mesh.status();
  *neutral = *std::move(mesh);
  absl::StatusOr<std::string> registered =
      (*engine)->RegisterTarget(*neutral, *to);
  if (!registered.ok())
    return absl::Status(
        registered.status().code(),
        absl::StrCat(f.target, ": ", registered.status().message()));
  *id = *registered;
  absl::StatusOr<std::string> report = (*engine)->TargetReport(*id);
  if (report.ok()) std::printf("%s: %s\n", f.target.c_str(), report->c_str());
  return engine;
}

int RunTransfer(const std::vector<std::string>& args) {
  EngineFlags ef;
  std::string frames_path, out, format = "obj", template_path;
  FlagSet flags(
      "nfdt transfer",
      "Transfers template frames onto a target neutral; writes one "
      "mesh per frame (or a .pc2 point cache when --out ends in .pc2).");
  ef.Add(flags);
  flags.String(
      "frames", &frames_path,
      "template frames: .pc2, folder of meshes, printf pattern or .glb", true);
  flags.String("out", &out, "output folder (or .pc2 file)", true);
  flags.String("format", &format, "per-frame mesh format: obj, ply, ...");
  flags.String("template", &template_path,
               "the template neutral (rig or mesh) the frames were authored "
               "against, checked against the model's (default: a .glb "
               "frames file's own neutral; else the model's template)");
  if (int rc = ParseOrExit(flags, args); rc >= 0) return rc;
  Mesh neutral;
  std::string id;
  auto engine = Open(ef, &neutral, &id);
  if (!engine.ok()) return Fail(engine.status());
  auto frames = ReadFrames(frames_path, (*engine)->info().template_vertices);
  if (!frames.ok()) return Fail(frames.status());
  if (template_path.empty() && FileExtension(frames_path) == "glb")
    template_path = frames_path;
  if (!template_path.empty()) {
    absl::StatusOr<Mesh> given = ReadTemplateNeutral(template_path);
    if (!given.ok()) return Fail(given.status());
    frames = ForModel(**engine, ef, *given, template_path, *std::move(frames));
    if (!frames.ok()) return Fail(frames.status());
  }
  auto displacements = (*engine)->Transfer(id, *frames);
  if (!displacements.ok()) return Fail(displacements.status());
  std::vector<Positions> result;
  for (const Positions& d : *displacements)
    result.push_back(neutral.positions + d);
  if (FileExtension(out) == "pc2") {
    if (absl::Status s = WritePointCache(out, result); !s.ok()) return Fail(s);
  } else {
    if (absl::Status s = MakeDirectories(out); !s.ok()) return Fail(s);
    for (size_t f = 0; f < result.size(); ++f) {
      Mesh m = neutral;
      m.positions = result[f];
      const std::string path =
          absl::StrFormat("%s/frame_%04d.%s", out, f, format);
      if (absl::Status s = WriteMesh(path, m); !s.ok()) return Fail(s);
    }
  }
  std::printf("transferred %zu frames onto %s (%d vertices) -> %s\n",
              result.size(), ef.target.c_str(), neutral.num_vertices(),
              out.c_str());
  return kExitOk;
}

int RunTransferRig(const std::vector<std::string>& args) {
  EngineFlags ef;
  std::string out, rig_path;
  FlagSet flags("nfdt transfer-rig",
                "Transfers the model's template rig (or --rig) onto a target "
                "neutral; writes a GLB with morph targets or an OBJ folder.");
  ef.Add(flags);
  flags.String("out", &out,
               "RIG.glb or a folder (neutral.obj + one OBJ per shape)", true);
  flags.String("rig", &rig_path,
               "template rig to transfer (default: the model's)");
  if (int rc = ParseOrExit(flags, args); rc >= 0) return rc;
  Mesh neutral;
  std::string id;
  auto engine = Open(ef, &neutral, &id);
  if (!engine.ok()) return Fail(engine.status());
  Rig source = (*engine)->template_rig();
  if (!rig_path.empty()) {
    auto rig = ReadRig(rig_path);
    if (!rig.ok()) return Fail(rig.status());
    source = *std::move(rig);
  }
  std::vector<Positions> frames;
  for (const Blendshape& s : source.shapes) frames.push_back(s.positions);
  if (!rig_path.empty()) {
    auto checked =
        ForModel(**engine, ef, source.neutral, rig_path, std::move(frames));
    if (!checked.ok()) return Fail(checked.status());
    frames = *std::move(checked);
  }
  if (frames.empty())
    return Fail(
        absl::FailedPreconditionError("the template rig has no shapes"));
  auto displacements = (*engine)->Transfer(id, frames);
  if (!displacements.ok()) return Fail(displacements.status());
  Rig target;
  target.neutral = neutral;
  for (size_t i = 0; i < frames.size(); ++i)
    target.shapes.push_back(
        {source.shapes[i].name, neutral.positions + (*displacements)[i]});
  if (absl::Status s = WriteRig(out, target); !s.ok()) return Fail(s);
  std::printf("transferred %d shapes onto %s -> %s\n", target.num_shapes(),
              ef.target.c_str(), out.c_str());
  // Shape checks (core/geometry/shape_checks.h) on a target of another
  // topology: lips that do not part, lids that do not meet, flips, tears.
  const bool same_topology =
      neutral.num_vertices() == source.neutral.num_vertices() &&
      TopologyHash(neutral.num_vertices(), neutral.faces) ==
          TopologyHash(source.neutral.num_vertices(), source.neutral.faces);
  if (!same_topology && !ef.keep_pose) {
    const TargetOptions to = *ReadTargetFlags(ef);  // parsed by Open
    ShapeCheckOptions co;
    co.registration.alignment.target_unit_mm = to.unit_mm;
    co.registration.head.up = to.up;
    co.registration.head.front = to.front;
    absl::StatusOr<ShapeCheckSummary> checks = CheckShapes(source, target, co);
    if (!checks.ok()) {
      std::printf("shape checks: not run (%s)\n",
                  std::string(checks.status().message()).c_str());
    } else {
      std::printf(
          "shape checks (lip opening and lid closure against the "
          "template's at the target's size):\n");
      for (const ShapeCheck& c : checks->shapes)
        std::printf("  %s\n", c.BriefReport().c_str());
      std::printf("%d of %zu shapes flagged\n", checks->flagged,
                  checks->shapes.size());
    }
  }
  return kExitOk;
}

}  // namespace

NFDT_REGISTER_COMMAND("transfer", "transfer template frames onto a target",
                      RunTransfer);
NFDT_REGISTER_COMMAND("transfer-rig",
                      "transfer a whole template rig onto a target",
                      RunTransferRig);

}  // namespace nfdt::tool
