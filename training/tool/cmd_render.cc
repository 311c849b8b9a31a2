// nfdt render: headless PNG images. A shaded mesh (--mesh), or for chosen
// frames the template, the ground truth and each method's result side by
// side, results coloured by their error (0-10 mm, colour bar), from an eval
// case (--case) or from files.
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "core/base/files.h"
#include "core/geometry/head_region.h"
#include "core/geometry/metrics.h"
#include "core/io/eval_set.h"
#include "core/io/image_io.h"
#include "core/io/mesh_io.h"
#include "core/render/render.h"
#include "training/evaluation/evaluation.h"
#include "training/tool/cli.h"
#include "training/tool/methods.h"

namespace nfdt::tool {

namespace {

absl::StatusOr<std::vector<int>> ParseFrames(const std::string& text,
                                             int count) {
  std::vector<int> frames;
  if (text.empty()) {
    frames.push_back(0);
    if (count > 2) frames.push_back(count / 2);
    if (count > 1) frames.push_back(count - 1);
    return frames;
  }
  for (absl::string_view part : absl::StrSplit(text, ',')) {
    int f;
    if (!absl::SimpleAtoi(part, &f) || f < 0 || f >= count) {
      return absl::InvalidArgumentError(absl::StrCat(
          "--frames: '", part, "' is not a frame index in [0, ", count, ")"));
    }
    frames.push_back(f);
  }
  return frames;
}

int RunRender(const std::vector<std::string>& args) {
  FlagSet flags("nfdt render",
                "Headless PNG renders: a shaded mesh, or template / ground "
                "truth / methods side by side with error heat maps.");
  std::string mesh_path, world = "world", case_name, template_path,
                         template_frames, target_neutral, ground_truth,
                         frames_text, out, shading = "gouraud";
  MethodFlags method_flags;
  method_flags.methods = "delta,dt,nfdt";
  int width = 400, height = 480, threads = 0;
  double max_error_mm = 10, yaw_degrees = 0;
  bool head = false;
  std::string frame_path;
  std::string titles;
  flags.String("mesh", &mesh_path,
               "render this mesh, shaded, to --out (a .png); several, "
               "comma-separated, render side by side at one scale (shapes "
               "of one character: the kit's own and a transfer's)");
  flags.String("titles", &titles,
               "with several --mesh: comma-separated panel titles (default: "
               "the files' names)");
  flags.Bool("head", &head,
             "with --mesh: frame the head (found as registration finds it "
             "on a whole body, core/geometry/head_region.h), face to the "
             "camera");
  flags.String("frame-mesh", &frame_path,
               "with --mesh: frame (and find the head on) this mesh instead, "
               "e.g. the neutral, so that shapes render at one scale");
  flags.Double("yaw", &yaw_degrees,
               "with --mesh: turn the camera about the up axis by this many "
               "degrees (90: the face's left side)");
  flags.String("world", &world,
               "synthetic world (for --case and the template)");
  flags.String("case", &case_name, "an eval case of the world's eval set");
  flags.String("template", &template_path, "template rig or neutral");
  flags.String("template-frames", &template_frames, "template frames");
  flags.String("target-neutral", &target_neutral, "target neutral");
  flags.String("ground-truth", &ground_truth, "target frames (optional)");
  flags.String("frames", &frames_text,
               "comma-separated frame indices (default: first, middle, last)");
  flags.String("out", &out, "output folder (or .png with --mesh)", true);
  method_flags.Add(flags);
  flags.String("shading", &shading, "gouraud | flat");
  flags.Int("width", &width, "panel width in pixels");
  flags.Int("height", &height, "panel height in pixels");
  flags.Double("max-error-mm", &max_error_mm, "top of the heat-map scale");
  AddThreadsFlag(flags, &threads);
  if (int rc = ParseOrExit(flags, args); rc >= 0) return rc;
  if (absl::Status s = ApplyThreadsFlag(threads); !s.ok()) return Fail(s);

  RenderOptions render;
  render.width = width;
  render.height = height;
  if (shading == "flat") {
    render.shading = Shading::kFlat;
  } else if (shading != "gouraud") {
    return Fail(
        absl::InvalidArgumentError("--shading must be gouraud or flat"));
  }
  if (absl::Status s = render.Validate(); !s.ok()) return Fail(s);

  if (!mesh_path.empty()) {
    const std::vector<std::string> paths = absl::StrSplit(mesh_path, ',');
    std::vector<std::string> names;
    if (!titles.empty()) names = absl::StrSplit(titles, ',');
    if (!names.empty() && names.size() != paths.size()) {
      return Fail(absl::InvalidArgumentError(
          absl::StrCat("--titles: ", names.size(), " titles for ", paths.size(),
                       " meshes")));
    }
    std::vector<Mesh> meshes;
    for (const std::string& path : paths) {
      absl::StatusOr<Mesh> mesh = ReadMesh(path);
      if (!mesh.ok()) return Fail(mesh.status());
      meshes.push_back(*std::move(mesh));
    }
    absl::StatusOr<Mesh> frame_mesh =
        frame_path.empty() ? meshes[0] : ReadMesh(frame_path);
    if (!frame_mesh.ok()) return Fail(frame_mesh.status());
    Positions framed = frame_mesh->positions;
    if (head) {
      absl::StatusOr<HeadRegion> h = LocateHead(*frame_mesh, HeadOptions());
      if (!h.ok()) return Fail(h.status());
      render.view = h->rotation;
      // Crown to a little below the neck.
      const double from = h->neck - 0.1 * h->head_height;
      std::vector<int> rows;
      for (int v = 0; v < frame_mesh->num_vertices(); ++v)
        if (frame_mesh->positions.row(v).dot(h->up) >= from) rows.push_back(v);
      framed.resize(static_cast<Eigen::Index>(rows.size()), 3);
      for (size_t k = 0; k < rows.size(); ++k)
        framed.row(static_cast<Eigen::Index>(k)) =
            frame_mesh->positions.row(rows[k]);
    }
    const double yaw = yaw_degrees * M_PI / 180.0;
    Eigen::Matrix3d turn;
    turn << std::cos(yaw), 0, -std::sin(yaw), 0, 1, 0, std::sin(yaw), 0,
        std::cos(yaw);
    render.view = turn * render.view;
    const Framing f = FrameAll({&framed}, render);
    std::vector<Panel> panels;
    for (size_t k = 0; k < meshes.size(); ++k) {
      absl::StatusOr<ImageRgb> im = RenderMesh(
          meshes[k].positions, Triangulate(meshes[k].faces), {}, f, render);
      if (!im.ok()) return Fail(im.status());
      std::string title = names.empty()
                              ? std::filesystem::path(paths[k]).stem().string()
                              : names[k];
      for (char& c : title) {
        c = c == '_' ? ' ' : static_cast<char>(std::toupper(c));
      }
      panels.push_back({title, *std::move(im)});
    }
    // One mesh: the render alone, as before; several: titled panels.
    const ImageRgb image =
        panels.size() == 1 ? panels[0].image : SideBySide(panels);
    if (absl::Status s = WritePng(out, image); !s.ok()) return Fail(s);
    std::printf("wrote %s\n", out.c_str());
    return kExitOk;
  }

  Mesh tmpl;
  std::string template_source;
  EvalCaseData data;
  std::string label = "frame";
  if (!case_name.empty()) {
    absl::StatusOr<EvalSet> set = ReadEvalSet(world + "/eval");
    if (!set.ok()) return Fail(set.status());
    const EvalCase* found = nullptr;
    for (const EvalCase& c : set->cases) {
      if (c.name == case_name) found = &c;
    }
    if (found == nullptr) {
      return Fail(absl::NotFoundError("no case '" + case_name + "' in " +
                                      world + "/eval"));
    }
    template_source = set->template_rig_path;
    absl::StatusOr<Mesh> t = ReadTemplateNeutral(template_source);
    if (!t.ok()) return Fail(t.status());
    tmpl = *std::move(t);
    absl::StatusOr<EvalCaseData> d = ReadEvalCase(*found);
    if (!d.ok()) return Fail(d.status());
    data = *std::move(d);
    label = case_name;
  } else {
    if (template_frames.empty() || target_neutral.empty()) {
      return Fail(absl::InvalidArgumentError(
          "--mesh, --case, or --template-frames with --target-neutral is "
          "needed"));
    }
    if (template_path.empty()) template_path = world + "/template/rig.glb";
    template_source = template_path;
    absl::StatusOr<Mesh> t = ReadTemplateNeutral(template_path);
    if (!t.ok()) return Fail(t.status());
    tmpl = *std::move(t);
    absl::StatusOr<Mesh> n = ReadMesh(target_neutral);
    if (!n.ok()) return Fail(n.status());
    data.target_neutral = *std::move(n);
    absl::StatusOr<std::vector<Positions>> f =
        ReadFrames(template_frames, tmpl.num_vertices());
    if (!f.ok()) return Fail(f.status());
    data.template_frames = *std::move(f);
    if (!ground_truth.empty()) {
      absl::StatusOr<std::vector<Positions>> g =
          ReadFrames(ground_truth, data.target_neutral.num_vertices());
      if (!g.ok()) return Fail(g.status());
      data.ground_truth = *std::move(g);
    }
  }
  absl::StatusOr<std::vector<int>> frames =
      ParseFrames(frames_text, static_cast<int>(data.template_frames.size()));
  if (!frames.ok()) return Fail(frames.status());
  absl::StatusOr<std::vector<Method>> methods = SelectMethods(method_flags);
  if (!methods.ok()) return Fail(methods.status());
  for (const Method& m : *methods) {
    if (!m.unavailable.empty() || !m.check_template) continue;
    if (absl::Status s = m.check_template(tmpl, template_source); !s.ok())
      return Fail(s);
  }
  const bool has_truth = !data.ground_truth.empty();
  if (has_truth && data.ground_truth.size() != data.template_frames.size()) {
    return Fail(absl::InvalidArgumentError(
        absl::StrCat(data.ground_truth.size(), " ground-truth frames for ",
                     data.template_frames.size(), " template frames")));
  }
  std::vector<Positions> chosen;
  for (int f : *frames) chosen.push_back(data.template_frames[f]);
  // Results of each method on the chosen frames only.
  std::vector<std::vector<Positions>> results(methods->size());
  for (size_t m = 0; m < methods->size(); ++m) {
    const Method& mt = (*methods)[m];
    if (!mt.unavailable.empty()) {
      std::fprintf(stderr, "%s: n/a: %s\n", mt.name.c_str(),
                   mt.unavailable.c_str());
      continue;
    }
    absl::StatusOr<std::vector<Positions>> r =
        mt.transfer(tmpl, data.target_neutral, chosen, data.delivered);
    if (!r.ok()) {
      std::fprintf(stderr, "%s: n/a: %s\n", mt.name.c_str(),
                   std::string(r.status().message()).c_str());
      continue;
    }
    results[m] = *std::move(r);
  }
  if (absl::Status s = MakeDirectories(out); !s.ok()) return Fail(s);
  ComparisonOptions copt;
  copt.render = render;
  copt.max_error_mm = max_error_mm;
  for (size_t k = 0; k < frames->size(); ++k) {
    const int f = (*frames)[k];
    std::vector<TargetView> views;
    if (has_truth) views.push_back({"GROUND TRUTH", data.ground_truth[f], {}});
    for (size_t m = 0; m < methods->size(); ++m) {
      if (results[m].empty()) continue;
      std::string title = (*methods)[m].name;
      for (char& c : title) c = static_cast<char>(std::toupper(c));
      Eigen::VectorXd err;
      if (has_truth) {
        absl::StatusOr<Eigen::VectorXd> e =
            PerVertexError(results[m][k], data.ground_truth[f]);
        if (!e.ok()) return Fail(e.status());
        err = *std::move(e);
        title = absl::StrFormat("%s %.2f", title, err.mean());
      }
      views.push_back({title, results[m][k], err});
    }
    absl::StatusOr<ImageRgb> im =
        RenderComparison(tmpl.faces, data.template_frames[f],
                         data.target_neutral.faces, views, copt);
    if (!im.ok()) return Fail(im.status());
    const std::string path = absl::StrFormat("%s/%s_f%04d.png", out, label, f);
    if (absl::Status s = WritePng(path, *im); !s.ok()) return Fail(s);
    std::printf("wrote %s\n", path.c_str());
  }
  return kExitOk;
}

}  // namespace

NFDT_REGISTER_COMMAND("render",
                      "headless PNG: shaded meshes, error heat maps side by "
                      "side (template, ground truth, methods)",
                      RunRender);

}  // namespace nfdt::tool
