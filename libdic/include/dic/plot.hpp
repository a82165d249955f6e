// The parts every ct-dic figure is made of, drawn on a fig::Canvas: axes with ticks, line plots with
// bands and error bars, legends placed where they cover no data, colour maps with their colour bar
// and scale bar, bar charts, and figures set side by side. Each command composes its figures from
// these, so axes, bands, legends and colour bars look and behave alike everywhere.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "dic/figure.hpp"

namespace dic::fig {

// Colours that tell apart in print and for colour-blind readers (Okabe-Ito).
Rgb SeriesColour(int index);

struct Interval {
  double lo = 0.0, hi = 1.0;
};
struct Mark {
  double at = 0.0;
  std::string label;
};

// A data series: a line through (x, y) with, optionally, a spread about each point.
struct Series {
  std::string label;         // empty: left out of the legend
  std::vector<double> x, y;  // NaN breaks the line
  enum class Spread { kNone, kBand, kBars };
  Spread spread = Spread::kNone;
  std::vector<double> spread_half;  // half-width at each point (>= 0; NaN: none there)
  bool spread_along_x = false;      // profiles: the value is on x, the height on y
  Rgb colour = SeriesColour(0);
  bool line = true;
  bool dashed = false;
  bool markers = false;
  double width_pt = 1.0;
};

struct AxesSpec {
  std::string title;
  std::string x_label, y_label;
  double width_pt = kColumnWidthPt;
  double height_pt = 0.8 * kColumnWidthPt;
  std::optional<Interval> x_range, y_range;  // given: exactly these; else fitted to all that is drawn
  std::vector<Mark> x_marks, y_marks;        // dashed lines across the axes, labelled
  std::vector<Interval> x_shades, y_shades;  // shaded stripes
  std::string note;                          // a line under the axes: what the bands and bars are
};

// Where a plot put things (pt, in the canvas it returned): for tests and for composing figures.
struct PlotLayout {
  Box frame;
  Interval x, y;  // the data values at the frame's edges
  Box legend;     // zero width: no legend
  bool legend_outside = false;
  std::vector<Pt> drawn;  // every data point drawn, the ends of bands and bars included
  int bands = 0;          // series drawn with a band
  int bars = 0;           // series drawn with error bars
};

Canvas LinePlot(const std::vector<Series>& series, const AxesSpec& spec, PlotLayout* layout = nullptr);
// A layout moved by `by`, as Canvas::Place moves the plot.
PlotLayout Shifted(PlotLayout layout, Pt by);

// Ticks, tick labels, grid lines (optional) and axis labels about `frame` for the values x and y at
// its edges (x left to right, y bottom to top).
void DrawAxes(Canvas& canvas, const Box& frame, Interval x, Interval y, const std::string& x_label,
              const std::string& y_label, bool grid);
// A round step (1, 2 or 5 times a power of ten) giving about `count` steps over `span`.
double NiceStep(double span, int count);
// A tick's label with as many decimals as its step needs.
std::string TickLabel(double value, double step);

// `text` broken at spaces into lines no wider than `width_pt` (a word wider than that stands alone).
std::vector<std::string> Wrap(const std::string& text, double width_pt, double size_pt);

// Colour maps: viridis for magnitudes, blue-white-red about zero for signed values.
struct ColourScale {
  double lo = 0.0, hi = 1.0;
  bool diverging = false;
  std::string unit;
};
Rgb ColourOf(const ColourScale& scale, double value);  // NaN: kNoData
// A vertical colour bar in `bar` with five labelled ticks, the unit above, and a "no data" key below
// when `no_data_key`.
void ColourBar(Canvas& canvas, const Box& bar, const ColourScale& scale, bool no_data_key);
// The same across `bar`, the labels under it and the unit after it: for maps sharing one scale.
void ColourBarAcross(Canvas& canvas, const Box& bar, const ColourScale& scale);
// A scale bar of a round length near a fifth of `span_mm`, its left end at `at`.
void ScaleBar(Canvas& canvas, Pt at, double pt_per_mm, double span_mm);

// A map of cells (row 0 at the bottom) spanning x_mm by y_mm, with axes in mm, a colour bar and a
// scale bar; cells keep their physical aspect ratio.
struct MapSpec {
  std::string title, subtitle;
  int cols = 0, rows = 0;
  std::vector<double> values;  // cols x rows, row 0 at the bottom, NaN: no data
  ColourScale scale;
  Interval x_mm, y_mm;
  std::string x_label = "x (mm)", y_label = "z (mm)";
  double width_pt = kPageWidthPt;
  double max_height_pt = 0.9 * kPageWidthPt;
  std::vector<Mark> y_marks;  // dashed horizontal lines at these y (mm)
  bool scale_bar = true;
  bool no_data_key = true;
  bool colour_bar = true;  // false: a larger figure gives the scale once (ColourBarAcross)
};
struct MapLayout {
  Box frame;
  Interval x, y;  // mm at the frame's edges
  Box colour_bar;
  ColourScale scale;
  double bottom = 0.0;  // the lowest thing drawn below the frame
};
Canvas ScalarMap(const MapSpec& spec, MapLayout* layout = nullptr);
// Where (x, y) in mm lands on a map.
Pt MapPoint(const MapLayout& layout, double x_mm, double y_mm);

// Horizontal bars: a row per label, one bar per value, the note after the longest.
struct BarRow {
  std::string label;
  std::vector<double> values;
  std::string note;
};
struct BarSpec {
  std::string title, subtitle;
  std::vector<std::string> series;  // what each value of a row is (the legend)
  std::vector<Rgb> colours;
  std::string value_label;        // the axis under the bars
  std::optional<Mark> reference;  // a vertical line at this value, labelled
  double width_pt = kPageWidthPt;
};
Canvas BarChart(const std::vector<BarRow>& rows, const BarSpec& spec);

// Figures set side by side (top-aligned) or one under another (left-aligned), `gap_pt` apart.
// Beside's second figure starts at the first's width plus the gap.
Canvas Beside(const std::vector<Canvas>& figures, double gap_pt = 6.0);
Canvas Below(const std::vector<Canvas>& figures, double gap_pt = 6.0);

}  // namespace dic::fig
