// Line plots of training curves rasterised into an RGB image, with tick
// values, axis titles and a legend in the render layer's 5x7 pixel font.
#ifndef NFDT_TRAINING_TRAINER_PLOT_H_
#define NFDT_TRAINING_TRAINER_PLOT_H_

#include <array>
#include <string>
#include <vector>

#include "core/io/image_io.h"

namespace nfdt::trainer {

struct Curve {
  std::vector<double> x, y;  // same length; non-finite or negative y skipped
  std::array<uint8_t, 3> color{0, 0, 0};
  std::string label;  // legend entry (empty: not in the legend)
};

struct PlotLabels {
  std::string x;  // under the x axis, e.g. "epoch"
  std::string y;  // above the y axis, e.g. "error (mm)"
};

// Plots the curves on shared axes: x from the smallest to the largest x, y
// from 0 to the largest y; light grid lines at tenths, values at every fifth.
// Text is drawn upper-case; characters the font lacks are left blank.
ImageRgb PlotCurves(const std::vector<Curve>& curves,
                    const PlotLabels& labels = {}, int width = 800,
                    int height = 400);

// Pixel width of `text` drawn at `scale` (core/render's DrawText: 5x7
// glyphs, 6 wide with the gap between characters).
int TextWidth(const std::string& text, int scale);

}  // namespace nfdt::trainer

#endif  // NFDT_TRAINING_TRAINER_PLOT_H_
