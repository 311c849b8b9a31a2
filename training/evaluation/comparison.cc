#include "training/evaluation/comparison.h"

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"

namespace nfdt {
namespace {

constexpr double kUnscoredGrey = 0.72;

}  // namespace

absl::StatusOr<ImageRgb> RenderComparison(const PolygonFaces& template_faces,
                                          const Positions& template_frame,
                                          const PolygonFaces& target_faces,
                                          const std::vector<TargetView>& views,
                                          const ComparisonOptions& options) {
  if (!(options.max_error_mm > 0)) {
    return absl::InvalidArgumentError("render: max_error_mm must be > 0");
  }
  std::vector<Panel> panels;
  const Triangles template_triangles = Triangulate(template_faces);
  if (template_frame.rows() > 0) {
    const Framing f = FrameAll({&template_frame}, options.render);
    NFDT_ASSIGN_OR_RETURN(
        ImageRgb im,
        RenderMesh(template_frame, template_triangles, {}, f, options.render));
    panels.push_back({"TEMPLATE", std::move(im)});
  }
  const Triangles target_triangles = Triangulate(target_faces);
  std::vector<const Positions*> all;
  for (const TargetView& v : views) all.push_back(&v.positions);
  const Framing framing = FrameAll(all, options.render);
  bool any_heat = false;
  for (const TargetView& v : views) {
    Positions colors;
    if (v.error_mm.size() > 0) {
      if (v.error_mm.size() > v.positions.rows()) {
        return absl::InvalidArgumentError(
            absl::StrCat("render: ", v.title, ": ", v.error_mm.size(),
                         " errors for ", v.positions.rows(), " vertices"));
      }
      // Vertices past the scored ones: the grey of an unscored surface.
      colors = Positions::Constant(v.positions.rows(), 3, kUnscoredGrey);
      colors.topRows(v.error_mm.size()) =
          HeatColors(v.error_mm, options.max_error_mm);
      any_heat = true;
    }
    NFDT_ASSIGN_OR_RETURN(
        ImageRgb im, RenderMesh(v.positions, target_triangles, colors, framing,
                                options.render));
    panels.push_back({v.title, std::move(im)});
  }
  if (any_heat) {
    panels.push_back(
        {"", ColorBar(options.render.height, options.max_error_mm)});
  }
  return SideBySide(panels);
}

}  // namespace nfdt
