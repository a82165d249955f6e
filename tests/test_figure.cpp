// The drawing module every figure is made of: plots whose axes hold all that is drawn, legends that
// cover no data, bands where there is a spread, type at print size, and a PNG and an SVG of the same
// shapes. Checked on what the figures contain (their layouts and shapes), not on pixels compared.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "dic/plot.hpp"
#include "dic/png_io.hpp"
#include "dic/volume_io.hpp"
#include "test_support.hpp"

namespace {

namespace fig = dic::fig;

// Every point of the series' lines (width 1 pt, the series' own), sampled every half point; the
// legend's samples of them (lines wholly inside `legend`) are left out.
std::vector<fig::Pt> SeriesLinePoints(const fig::Canvas& c, const fig::Box& legend) {
  std::vector<fig::Pt> out;
  for (const fig::Shape& s : c.shapes()) {
    if (s.kind != fig::Shape::Kind::kLine || s.width_pt < 0.99) continue;
    if (std::all_of(s.points.begin(), s.points.end(), [&](const fig::Pt& p) { return legend.Contains(p); }))
      continue;
    for (std::size_t k = 1; k < s.points.size(); ++k) {
      const fig::Pt a = s.points[k - 1], b = s.points[k];
      const int n = 1 + static_cast<int>(2.0 * std::hypot(b.x - a.x, b.y - a.y));
      for (int j = 0; j <= n; ++j) out.push_back({a.x + (b.x - a.x) * j / n, a.y + (b.y - a.y) * j / n});
    }
  }
  return out;
}

// What every line plot must satisfy: all that is drawn inside the frame with a margin, no data under
// the legend, no text below print size or outside the figure.
void ExpectReadable(const fig::Canvas& c, const fig::PlotLayout& l, const std::string& what) {
  ASSERT_FALSE(l.drawn.empty()) << what;
  const double margin = 0.02 * std::min(l.frame.width(), l.frame.height());
  for (const fig::Pt& p : l.drawn) {
    EXPECT_TRUE(p.x >= l.frame.x0 + margin && p.x <= l.frame.x1 - margin && p.y >= l.frame.y0 + margin &&
                p.y <= l.frame.y1 - margin)
        << what << ": a point at " << p.x << ", " << p.y << " lies on or outside the frame's margin";
  }
  if (l.legend.width() > 0) {
    for (const fig::Pt& p : l.drawn)
      EXPECT_FALSE(l.legend.Contains(p, 1.0)) << what << ": the legend covers a point";
    for (const fig::Pt& p : SeriesLinePoints(c, l.legend)) {
      EXPECT_FALSE(l.legend.Contains(p) && l.frame.Contains(p)) << what << ": the legend covers a line";
    }
  }
  for (const fig::Shape& s : c.shapes()) {
    if (s.kind != fig::Shape::Kind::kText) continue;
    EXPECT_GE(s.size_pt, 6.5) << what << ": " << s.text;
    if (s.vertical) continue;
    const fig::Box b = fig::TextBox(s.text, s.points[0], s.size_pt, s.align);
    EXPECT_TRUE(b.x0 >= 0.0 && b.x1 <= c.width() + 1e-6 && b.y0 >= 0.0 && b.y1 <= c.height() + 1e-6)
        << what << ": \"" << s.text << "\" runs off the figure";
  }
}

// A profile as explain draws one: the value on x against the height on y, a recording with bars and
// two models with bands, the fitted one peaking at the edge of the others' range.
std::vector<fig::Series> Profile(std::mt19937& rng, double peak_shift) {
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<fig::Series> out(3);
  for (int m = 0; m < 3; ++m) {
    fig::Series& s = out[static_cast<std::size_t>(m)];
    s.label = m == 0 ? "recording" : m == 1 ? "model" : "model + a module";
    s.colour = fig::SeriesColour(m == 0 ? 7 : m);
    s.markers = true;
    s.spread_along_x = true;
    s.spread = m == 0 ? fig::Series::Spread::kBars : fig::Series::Spread::kBand;
    for (int k = 0; k < 12; ++k) {
      const double z = 0.5 + k;
      const double centre = 6.0 + (m == 2 ? peak_shift : 0.0);
      const double peak = m == 2 ? -0.09 : -0.05;
      s.y.push_back(z);
      s.x.push_back(peak * std::exp(-0.5 * std::pow((z - centre) / 1.3, 2)) + 0.002 * noise(rng));
      s.spread_half.push_back(m == 0 ? 0.003 : 0.004 + 0.002 * std::abs(noise(rng)));
    }
  }
  return out;
}

TEST(Figure, APlotHoldsEverythingDrawnAndItsLegendCoversNoData) {
  std::mt19937 rng(7);
  // Profiles, a peak moved to the bottom and to the top (where legends go first), and load curves
  // rising into the top right corner with a band.
  for (double shift : {0.0, -5.5, 5.5}) {
    fig::AxesSpec spec;
    spec.title = "A-B: gamma_xz over the shear area";
    spec.x_label = "gamma_xz";
    spec.y_label = "z (mm)";
    spec.note = "Bands: +/- 1 SD over 4 packings; bars: the recording's sigma.";
    fig::PlotLayout layout;
    const fig::Canvas c = fig::LinePlot(Profile(rng, shift), spec, &layout);
    ExpectReadable(c, layout, "profile, peak moved " + std::to_string(shift));
    EXPECT_EQ(layout.bands, 2);
    EXPECT_EQ(layout.bars, 1);
  }
  fig::Series rise, flat;
  for (int k = 0; k <= 60; ++k) {
    const double x = 0.01 * k;
    rise.x.push_back(x);
    rise.y.push_back(150.0 * (1.0 - std::exp(-x / 0.12)));
    rise.spread_half.push_back(4.0 + 10.0 * x);
    flat.x.push_back(x);
    flat.y.push_back(20.0 * std::sin(12.0 * x) + 80.0);
  }
  rise.label = "model";
  rise.spread = fig::Series::Spread::kBand;
  flat.label = "a line across the middle";
  flat.colour = fig::SeriesColour(2);
  fig::PlotLayout layout;
  const fig::Canvas c = fig::LinePlot({rise, flat}, fig::AxesSpec{}, &layout);
  ExpectReadable(c, layout, "curves");
  EXPECT_EQ(layout.bands, 1);
}

TEST(Figure, ALegendWithNowhereFreeGoesAboveTheFrame) {
  // Level lines a tenth of the range apart, closer than the legend is tall: no place inside is free.
  std::vector<fig::Series> series;
  for (int k = 0; k <= 10; ++k) {
    fig::Series s;
    if (k < 4) s.label = "series " + std::to_string(k);
    s.colour = fig::SeriesColour(k);
    s.x = {0.0, 0.5, 1.0};
    s.y = {0.1 * k, 0.1 * k + 0.01, 0.1 * k};
    series.push_back(s);
  }
  fig::PlotLayout layout;
  const fig::Canvas c = fig::LinePlot(series, fig::AxesSpec{}, &layout);
  EXPECT_TRUE(layout.legend_outside);
  EXPECT_LE(layout.legend.y1, layout.frame.y0);
  ExpectReadable(c, layout, "crowded");
}

TEST(Figure, ABandIsDrawnWhereThereIsASpreadAndNotWhereThereIsNone) {
  fig::Series s;
  s.label = "model";
  s.spread = fig::Series::Spread::kBand;
  for (int k = 0; k < 8; ++k) {
    s.x.push_back(k);
    s.y.push_back(k * k);
    s.spread_half.push_back(NAN);  // one packing: no spread known
  }
  fig::PlotLayout one;
  fig::LinePlot({s}, fig::AxesSpec{}, &one);
  EXPECT_EQ(one.bands, 0);
  for (double& h : s.spread_half) h = 3.0;
  fig::PlotLayout several;
  const fig::Canvas c = fig::LinePlot({s}, fig::AxesSpec{}, &several);
  EXPECT_EQ(several.bands, 1);
  // The band is a translucent fill of the series' colour, and it tints the pixels between the line and
  // its edge at 300 dpi.
  int fills = 0;
  for (const fig::Shape& shape : c.shapes()) {
    if (shape.kind == fig::Shape::Kind::kFill && shape.opacity < 1.0 && shape.colour == s.colour) ++fills;
  }
  EXPECT_GE(fills, 2);  // the band and its sample in the legend
  const fig::Raster r = fig::Rasterise(c);
  const double x_mid =
      several.frame.x0 + (5.0 - several.x.lo) / (several.x.hi - several.x.lo) * several.frame.width();
  const double y_in =
      several.frame.y1 - (25.0 + 2.0 - several.y.lo) / (several.y.hi - several.y.lo) * several.frame.height();
  const std::size_t at =
      3 * (static_cast<std::size_t>(y_in * 300 / 72) * r.width + static_cast<std::size_t>(x_mid * 300 / 72));
  EXPECT_LT(r.rgb[at], 250);  // not white: Okabe-Ito blue at 22 %
  EXPECT_GT(r.rgb[at + 2], r.rgb[at]);
}

TEST(Figure, FixedRangesAndSingleValuesStillGiveAFrameThatHoldsTheData) {
  fig::Series s;
  s.x = {1.0, 1.0, 1.0};
  s.y = {2.0, 2.0, 2.0};
  s.markers = true;
  s.label = "a single value";
  fig::PlotLayout layout;
  const fig::Canvas c = fig::LinePlot({s}, fig::AxesSpec{}, &layout);
  EXPECT_LT(layout.x.lo, 1.0);
  EXPECT_GT(layout.x.hi, 1.0);
  ExpectReadable(c, layout, "single");
}

TEST(Figure, TicksReadAsRoundNumbersAndLongTitlesWrap) {
  EXPECT_EQ(fig::TickLabel(0.1 + 0.2, 0.1), "0.3");
  EXPECT_EQ(fig::TickLabel(-1e-17, 0.05), "0.00");
  EXPECT_EQ(fig::TickLabel(150.0, 50.0), "150");
  EXPECT_EQ(fig::TickLabel(2.5e-5, 1e-5), "2.5e-05");
  EXPECT_DOUBLE_EQ(fig::NiceStep(0.6, 6), 0.1);
  EXPECT_DOUBLE_EQ(fig::NiceStep(175.0, 4), 50.0);
  // A narrow plot still has three ticks or more on each axis.
  {
    fig::AxesSpec narrow;
    narrow.width_pt = 110.0;
    narrow.height_pt = 90.0;
    fig::Series s;
    s.x = {2.0, 18.0};
    s.y = {2.0, 18.0};
    fig::PlotLayout l;
    const fig::Canvas c = fig::LinePlot({s}, narrow, &l);
    int below = 0, left = 0;
    for (const fig::Shape& t : c.shapes()) {
      if (t.kind != fig::Shape::Kind::kText || t.size_pt != fig::kTickPt) continue;
      below += t.points[0].y > l.frame.y1 && t.points[0].y < l.frame.y1 + 12.0;
      left += t.points[0].x < l.frame.x0 && t.points[0].x > l.frame.x0 - 8.0;
    }
    EXPECT_GE(below, 3);
    EXPECT_GE(left, 3);
  }
  const std::string title =
      "The grains' rotation (mean angle their axes turn) in the increment C-D of a long series";
  const auto lines = fig::Wrap(title, 200.0, fig::kTitlePt);
  ASSERT_GE(lines.size(), 2u);
  std::string joined;
  for (const std::string& l : lines) {
    EXPECT_LE(fig::TextWidth(l, fig::kTitlePt), 200.0) << l;
    joined += (joined.empty() ? "" : " ") + l;
  }
  EXPECT_EQ(joined, title);
  fig::AxesSpec spec;
  spec.title = title;
  fig::Series s;
  s.x = {0, 1};
  s.y = {0, 1};
  fig::PlotLayout layout;
  ExpectReadable(fig::LinePlot({s}, spec, &layout), layout, "long title");
}

TEST(Figure, BarChartsAndMapsKeepTheirTextInsideAndAtPrintSize) {
  std::vector<fig::BarRow> rows;
  for (int k = 0; k < 10; ++k)
    rows.push_back({"observable " + std::to_string(k) + ", A-B", {30.0 / (k + 1), 2.0}, "30 -> 2"});
  fig::BarSpec bars;
  bars.title = "Residuals before and after the fit";
  bars.series = {"before", "after"};
  bars.colours = {fig::kGrey, fig::SeriesColour(0)};
  bars.reference = fig::Mark{1.0, "z = 1"};
  const fig::Canvas chart = fig::BarChart(rows, bars);
  fig::MapSpec map;
  map.title = "Maximum shear strain";
  map.cols = 30;
  map.rows = 12;
  map.values.assign(360, 0.5);
  map.values[7] = NAN;
  map.scale = {0.0, 3.9, false, "%"};
  map.x_mm = {-15.0, 15.0};
  map.y_mm = {0.0, 12.0};
  fig::MapLayout layout;
  const fig::Canvas m = fig::ScalarMap(map, &layout);
  EXPECT_NEAR(layout.frame.height() / layout.frame.width(), 12.0 / 30.0, 1e-9);
  EXPECT_LE(layout.colour_bar.x1, m.width());
  // The map's cells and its colour bar's, high values at the top; and a colour bar across.
  std::vector<const fig::Shape*> cells;
  for (const fig::Shape& s : m.shapes()) {
    if (s.kind == fig::Shape::Kind::kCells) cells.push_back(&s);
  }
  ASSERT_EQ(cells.size(), 2u);
  EXPECT_EQ(cells[1]->cols, 1);
  EXPECT_GT(cells[1]->rows, 16);
  // Each step of the bar is the colour at its middle.
  const double step = (map.scale.hi - map.scale.lo) / cells[1]->rows;
  EXPECT_EQ(cells[1]->cells.front(), fig::ColourOf(map.scale, map.scale.hi - 0.5 * step));
  EXPECT_EQ(cells[1]->cells.back(), fig::ColourOf(map.scale, map.scale.lo + 0.5 * step));
  fig::Canvas across(200.0, 40.0);
  fig::ColourBarAcross(across, {10.0, 10.0, 150.0, 16.0}, map.scale);
  ASSERT_EQ(across.shapes().front().kind, fig::Shape::Kind::kCells);
  EXPECT_EQ(across.shapes().front().rows, 1);
  EXPECT_EQ(across.shapes().front().cells.front(), fig::ColourOf(map.scale, map.scale.lo + 0.5 * step));
  for (const fig::Canvas* c : {&chart, &m}) {
    for (const fig::Shape& s : c->shapes()) {
      if (s.kind != fig::Shape::Kind::kText) continue;
      EXPECT_GE(s.size_pt, 6.5) << s.text;
      const fig::Box b = fig::TextBox(s.text, s.points[0], s.size_pt, s.align);
      if (!s.vertical) {
        EXPECT_TRUE(b.x0 >= 0.0 && b.x1 <= c->width() + 1e-6) << s.text;
      }
    }
  }
  // The map's no-data cell is grey: ColourOf of NaN.
  EXPECT_EQ(fig::ColourOf(map.scale, NAN), fig::kNoData);
}

TEST(Figure, ThePngAndTheSvgAreTheSameShapes) {
  ctdic_test::TempDir tmp;
  std::mt19937 rng(3);
  fig::AxesSpec spec;
  spec.title = "x < y & \"quoted\"";
  spec.width_pt = fig::kColumnWidthPt;
  const fig::Canvas c = fig::LinePlot(Profile(rng, 0.0), spec);
  const std::vector<std::string> paths = fig::WriteFigure(c, tmp.file("p.png"));
  ASSERT_EQ(paths.size(), 2u);
  EXPECT_EQ(paths[1], tmp.file("p.svg"));
  const dic::PngImage png = dic::ReadPng(paths[0]);
  EXPECT_EQ(png.width, static_cast<int>(std::ceil(fig::kColumnWidthPt * 300.0 / 72.0)));
  std::ifstream in(paths[1]);
  std::stringstream svg;
  svg << in.rdbuf();
  const std::string text = svg.str();
  const auto count = [&](const std::string& what) {
    int n = 0;
    for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
    return n;
  };
  int texts = 0, lines = 0, fills = 0;
  for (const fig::Shape& s : c.shapes()) {
    texts += s.kind == fig::Shape::Kind::kText;
    lines += s.kind == fig::Shape::Kind::kLine;
    fills += s.kind == fig::Shape::Kind::kFill;
  }
  EXPECT_EQ(count("<text "), texts);
  EXPECT_EQ(count("<polyline "), lines);
  EXPECT_EQ(count("<polygon "), fills);
  EXPECT_NE(text.find("x &lt; y &amp; &quot;quoted&quot;"), std::string::npos);
  EXPECT_NE(text.find("width=\"241pt\""), std::string::npos);
  // Nothing half-written is left beside them.
  EXPECT_EQ(ctdic_test::ListDir(tmp.path()).size(), 2u);
}

TEST(Figure, AFigureThatCannotBeWrittenNamesItsFile) {
  const fig::Canvas c(100.0, 50.0);
  try {
    fig::WriteFigure(c, "/nonexistent-folder/f.png");
    FAIL() << "no error";
  } catch (const dic::VolumeIoError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-folder/f."), std::string::npos) << e.what();
  }
}

}  // namespace
