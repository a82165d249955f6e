#include "ctdic/plots.hpp"

namespace ctdic {

fig::Canvas DrawLoadCurves(const std::vector<CurveLine>& lines, const std::string& stress_title,
                           const std::string& note, std::vector<fig::PlotLayout>* layouts) {
  const auto series = [&](bool stress) {
    std::vector<fig::Series> out;
    for (const CurveLine& c : lines) {
      fig::Series s;
      s.label = c.label;
      s.colour = fig::SeriesColour(c.colour);
      s.dashed = c.dashed;
      s.x = c.curve->shear_mm;
      s.y = stress ? c.curve->stress_kpa : c.curve->vertical_mm;
      s.spread_half = stress ? c.stress_half : c.vertical_half;
      if (!s.spread_half.empty()) s.spread = c.spread;
      out.push_back(std::move(s));
      const auto& bars = stress ? c.stress_bars : c.vertical_bars;
      if (bars.empty()) continue;
      fig::Series b;
      b.colour = fig::SeriesColour(c.colour);
      b.line = false;
      b.markers = true;
      b.spread = fig::Series::Spread::kBars;
      for (const auto& [at, value, sigma] : bars) {
        b.x.push_back(at);
        b.y.push_back(value);
        b.spread_half.push_back(sigma);
      }
      out.push_back(std::move(b));
    }
    return out;
  };
  fig::AxesSpec a, b;
  a.title = stress_title;
  a.x_label = "shear displacement (mm)";
  a.y_label = "shear stress (kPa)";
  b.title = "Vertical displacement (up +)";
  b.x_label = a.x_label;
  b.y_label = "vertical displacement (mm)";
  a.width_pt = b.width_pt = 0.5 * (fig::kPageWidthPt - 6.0);
  a.height_pt = b.height_pt = 0.8 * a.width_pt;
  fig::PlotLayout la, lb;
  const fig::Canvas left = fig::LinePlot(series(true), a, &la);
  fig::Canvas out = fig::Beside({left, fig::LinePlot(series(false), b, &lb)});
  if (layouts) *layouts = {la, fig::Shifted(lb, {left.width() + 6.0, 0.0})};
  const std::vector<std::string> lines_of_note = fig::Wrap(note, out.width() - 12.0, fig::kNotePt);
  for (const std::string& line : lines_of_note) {
    out.Extend(out.width(), out.height() + fig::kNotePt + 1.5);
    out.Text(line, {6.0, out.height() - 2.0}, fig::kNotePt, fig::Align::kLeft, {90, 90, 90});
  }
  return out;
}

}  // namespace ctdic
