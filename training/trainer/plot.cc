#include "training/trainer/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "absl/strings/str_format.h"
#include "core/render/render.h"

namespace nfdt::trainer {
namespace {

void Set(ImageRgb& img, int x, int y, const std::array<uint8_t, 3>& c) {
  if (x < 0 || y < 0 || x >= img.width || y >= img.height) return;
  uint8_t* p = &img.pixels[(static_cast<size_t>(y) * img.width + x) * 3];
  p[0] = c[0];
  p[1] = c[1];
  p[2] = c[2];
}

// Bresenham, two pixels thick.
void Line(ImageRgb& img, int x0, int y0, int x1, int y1,
          const std::array<uint8_t, 3>& c) {
  int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0);
  int sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1, err = dx + dy;
  while (true) {
    Set(img, x0, y0, c);
    Set(img, x0, y0 + 1, c);
    if (x0 == x1 && y0 == y1) break;
    const int e2 = 2 * err;
    if (e2 >= dy) err += dy, x0 += sx;
    if (e2 <= dx) err += dx, y0 += sy;
  }
}

// Text in the render layer's 5x7 font.
void Text(ImageRgb& img, int x, int y, const std::string& text, int scale,
          const std::array<uint8_t, 3>& color) {
  DrawText(img, x, y, text, scale, color.data());
}

// A tick value with as few digits as the axis range needs.
std::string TickLabel(double v, double range) {
  const int decimals = range >= 50 ? 0 : range >= 5 ? 1 : range >= 0.5 ? 2 : 3;
  return absl::StrFormat("%.*f", decimals, v);
}

}  // namespace

int TextWidth(const std::string& text, int scale) {
  return text.empty() ? 0 : (6 * static_cast<int>(text.size()) - 1) * scale;
}

ImageRgb PlotCurves(const std::vector<Curve>& curves, const PlotLabels& labels,
                    int width, int height) {
  ImageRgb img;
  img.width = width;
  img.height = height;
  img.pixels.assign(static_cast<size_t>(width) * height * 3, 255);
  const int left = 70, right = width - 20, top = 36, bottom = height - 50;
  double x_min = INFINITY, x_max = -INFINITY, y_max = 0;
  for (const Curve& c : curves)
    for (size_t i = 0; i < c.x.size(); ++i) {
      if (!std::isfinite(c.y[i]) || c.y[i] < 0) continue;
      x_min = std::min(x_min, c.x[i]);
      x_max = std::max(x_max, c.x[i]);
      y_max = std::max(y_max, c.y[i]);
    }
  if (!(x_max > x_min)) x_min = 0, x_max = std::max(1.0, x_max);
  if (!(y_max > 0)) y_max = 1;
  y_max *= 1.05;
  const std::array<uint8_t, 3> grid{225, 225, 225}, axis{0, 0, 0};
  for (int k = 1; k <= 10; ++k) {
    const int y = bottom - (bottom - top) * k / 10;
    const int x = left + (right - left) * k / 10;
    Line(img, left, y, right, y, grid);
    Line(img, x, top, x, bottom, grid);
  }
  Line(img, left, bottom, right, bottom, axis);
  Line(img, left, top, left, bottom, axis);
  auto px = [&](double x) {
    return left + static_cast<int>(std::lround((x - x_min) / (x_max - x_min) *
                                               (right - left)));
  };
  auto py = [&](double y) {
    return bottom - static_cast<int>(std::lround(y / y_max * (bottom - top)));
  };
  for (const Curve& c : curves) {
    bool have = false;
    int lx = 0, ly = 0;
    for (size_t i = 0; i < c.x.size(); ++i) {
      if (!std::isfinite(c.y[i]) || c.y[i] < 0) continue;
      const int x = px(c.x[i]), y = py(c.y[i]);
      if (have) Line(img, lx, ly, x, y, c.color);
      for (int d = -2; d <= 2; ++d)
        Set(img, x + d, y, c.color), Set(img, x, y + d, c.color);
      lx = x, ly = y, have = true;
    }
  }
  // Tick values at every fifth grid line, axis titles, legend.
  const std::array<uint8_t, 3> ink{60, 60, 60};
  const int scale = 2;
  for (int k = 0; k <= 10; k += 5) {
    const std::string yl = TickLabel(y_max * k / 10, y_max);
    const int y = bottom - (bottom - top) * k / 10;
    Text(img, left - 8 - TextWidth(yl, scale), y - 7, yl, scale, ink);
    const std::string xl =
        TickLabel(x_min + (x_max - x_min) * k / 10, x_max - x_min);
    const int x = left + (right - left) * k / 10;
    Text(img, x - TextWidth(xl, scale) / 2, bottom + 8, xl, scale, ink);
  }
  Text(img, (left + right - TextWidth(labels.x, scale)) / 2, bottom + 30,
       labels.x, scale, axis);
  Text(img, 8, top - 26, labels.y, scale, axis);
  int legend_x = right;
  for (auto c = curves.rbegin(); c != curves.rend(); ++c) {
    if (c->label.empty()) continue;
    legend_x -= TextWidth(c->label, scale) + 44;
    for (int dy = 0; dy < 10; ++dy)
      Line(img, legend_x, top - 24 + dy, legend_x + 14, top - 24 + dy,
           c->color);
    Text(img, legend_x + 20, top - 26, c->label, scale, c->color);
  }
  return img;
}

}  // namespace nfdt::trainer
