#include "training/trainer/plot.h"

#include <array>

#include "gtest/gtest.h"

namespace nfdt::trainer {
namespace {

int CountColor(const ImageRgb& img, const std::array<uint8_t, 3>& c, int x0,
               int y0, int x1, int y1) {
  int n = 0;
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) {
      const uint8_t* p =
          &img.pixels[(static_cast<size_t>(y) * img.width + x) * 3];
      n += p[0] == c[0] && p[1] == c[1] && p[2] == c[2];
    }
  return n;
}

Curve Falling(const std::array<uint8_t, 3>& color, const std::string& label) {
  Curve c;
  for (int e = 0; e <= 20; ++e) {
    c.x.push_back(e);
    c.y.push_back(1.0 / (1 + e));
  }
  c.color = color;
  c.label = label;
  return c;
}

TEST(PlotTest, LegendAndAxisTitlesAreDrawn) {
  const std::array<uint8_t, 3> red{210, 50, 40};
  const ImageRgb plain = PlotCurves({Falling(red, "")});
  const ImageRgb labelled =
      PlotCurves({Falling(red, "validation")}, {"epoch", "mm"});
  ASSERT_EQ(plain.width, 800);
  ASSERT_EQ(plain.height, 400);
  // The legend sits in the top band, right of centre, in the curve's colour.
  EXPECT_EQ(CountColor(plain, red, 400, 0, 800, 30), 0);
  EXPECT_GT(CountColor(labelled, red, 400, 0, 800, 30), 200);
  // Axis titles in black: "epoch" under the x axis, "mm" top-left.
  const std::array<uint8_t, 3> black{0, 0, 0};
  EXPECT_EQ(CountColor(plain, black, 300, 375, 500, 400), 0);
  EXPECT_GT(CountColor(labelled, black, 300, 375, 500, 400), 60);
  EXPECT_GT(CountColor(labelled, black, 0, 0, 60, 30), 20);
}

TEST(PlotTest, TickValuesAreDrawnBesideTheAxes) {
  const ImageRgb img = PlotCurves({Falling({40, 90, 200}, "")});
  const std::array<uint8_t, 3> ink{60, 60, 60};
  EXPECT_GT(CountColor(img, ink, 0, 36, 64, 360), 40);     // y values
  EXPECT_GT(CountColor(img, ink, 60, 352, 790, 375), 40);  // x values
}

TEST(PlotTest, TextWidthCountsTheGapBetweenCharacters) {
  EXPECT_EQ(TextWidth("", 2), 0);
  EXPECT_EQ(TextWidth("A", 1), 5);
  EXPECT_EQ(TextWidth("AB", 2), 22);
}

}  // namespace
}  // namespace nfdt::trainer
