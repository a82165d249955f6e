// The load-frame curves as a figure, built from dic/plot.hpp's parts like every other figure.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "dem/observables.hpp"
#include "dic/plot.hpp"

namespace ctdic {

namespace fig = dic::fig;

// One curve of the figure: a load curve, or its mean over packings with the spread beside it.
struct CurveLine {
  std::string label;
  const dem::LoadCurve* curve = nullptr;
  // Half-widths at each of the curve's points (empty: none), drawn as `spread` says.
  std::vector<double> stress_half, vertical_half;
  fig::Series::Spread spread = fig::Series::Spread::kBand;
  // Points drawn with error bars on the curve (the recording's sigma where it is compared): shear
  // displacement (mm), value and sigma, for the stress and the vertical displacement.
  std::vector<std::array<double, 3>> stress_bars, vertical_bars;
  int colour = 0;  // fig::SeriesColour index
  bool dashed = false;
};

// Shear stress and vertical displacement against the shear displacement, side by side at page width;
// `note` says under both what the bands and bars are. `layouts`, when given, gets both plots' layouts
// in the figure's coordinates.
fig::Canvas DrawLoadCurves(const std::vector<CurveLine>& lines, const std::string& stress_title,
                           const std::string& note = "", std::vector<fig::PlotLayout>* layouts = nullptr);

}  // namespace ctdic
