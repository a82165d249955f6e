// explain's figures: where the model misses, the residuals before and after the fit, and the curves,
// the platen's tilt and the profiles of the recording (with its sigma), the model and the fitted model
// (each the mean over its packings with a band of one standard deviation about it).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <tuple>

#include "ctdic/plots.hpp"
#include "explain/linear.hpp"
#include "explain_job/report.hpp"

namespace ctdic::explain_job {
namespace {

// A bar chart of the largest misfit shares.
fig::Canvas DrawShares(const std::vector<dem::MisfitShare>& shares) {
  std::vector<fig::BarRow> rows;
  for (std::size_t k = 0; k < shares.size() && k < 12; ++k) {
    const dem::MisfitShare& s = shares[k];
    char note[64];
    std::snprintf(note, sizeof note, "%.0f %%  (worst z %+.1f)", 100.0 * s.share, s.worst_z);
    rows.push_back({s.name + ", " + s.region + (s.increment.empty() ? "" : ", " + s.increment),
                    {100.0 * s.share},
                    note});
  }
  fig::BarSpec spec;
  spec.title = "Where the model misses the recording";
  spec.value_label = "share of the misfit (%)";
  spec.colours = {fig::SeriesColour(1)};
  return fig::BarChart(rows, spec);
}

// The residuals before and after the fit as pairs of bars against the line z = 1, where a residual is
// within the uncertainty.
fig::Canvas DrawResiduals(const dem::Misfit& before, const dem::Misfit& after,
                          const std::string& after_label) {
  std::vector<ResidualGroup> groups = ResidualGroups(before, after);
  if (groups.size() > 14) groups.resize(14);
  std::vector<fig::BarRow> rows;
  for (const ResidualGroup& g : groups) {
    char note[48];
    std::snprintf(note, sizeof note, "%.2g -> %.2g", g.before, g.after);
    rows.push_back({g.label, {g.before, g.after}, note});
  }
  fig::BarSpec spec;
  spec.title = "Residuals before and after the fit (RMS z)";
  spec.subtitle = "after: " + after_label;
  spec.series = {"before", "after"};
  spec.colours = {{170, 170, 170}, fig::SeriesColour(0)};
  spec.value_label = "RMS z (residual / its uncertainty)";
  spec.reference = fig::Mark{1.0, "z = 1"};
  return fig::BarChart(rows, spec);
}

// An observable's place in a figure: its name, increment, region and where along its axis.
using ObservableKey = std::tuple<std::string, std::string, std::string, double>;
ObservableKey KeyOf(const dem::Observable& o) { return {o.name, o.increment, o.region, o.at}; }

// The mean and standard deviation over packings of every observable and of the load curve.
struct Stats {
  double mean = 0.0, sd = NAN;
};
struct Ensemble {
  std::string label;
  int packings = 0;
  std::map<ObservableKey, Stats> observables;
  std::optional<dem::LoadCurve> curve;  // the mean curve, on the first packing's shear displacements
  std::vector<double> stress_sd, vertical_sd;
};

// The mean and the sample standard deviation of the finite values; no spread from fewer than two.
Stats StatsOf(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  if (v.empty()) return {};
  return {dem::explain::Mean(v), v.size() < 2 ? NAN : dem::explain::StandardDeviation(v)};
}

// The runs of `label` on every packing: the label itself and its "label seed+K".
Ensemble EnsembleOf(const std::map<std::string, Measured>& runs, const std::string& label) {
  std::vector<const Measured*> members;
  for (const auto& [name, m] : runs) {
    if (name == label || name.rfind(label + " seed+", 0) == 0) members.push_back(&m);
  }
  Ensemble e;
  e.label = label;
  e.packings = static_cast<int>(members.size());
  std::map<ObservableKey, std::vector<double>> values;
  for (const Measured* m : members) {
    for (const dem::Observable& o : m->observables) values[KeyOf(o)].push_back(o.value);
  }
  for (const auto& [key, v] : values) e.observables[key] = StatsOf(v);
  const Measured* first = nullptr;
  for (const Measured* m : members) {
    if (m->curve && (!first || m->curve->shear_mm.size() > first->curve->shear_mm.size())) first = m;
  }
  if (!first) return e;
  e.curve = *first->curve;
  for (std::size_t k = 0; k < e.curve->shear_mm.size(); ++k) {
    std::vector<double> stress, vertical;
    for (const Measured* m : members) {
      if (!m->curve) continue;
      stress.push_back(dem::Interpolate(m->curve->shear_mm, m->curve->stress_kpa, e.curve->shear_mm[k]));
      vertical.push_back(dem::Interpolate(m->curve->shear_mm, m->curve->vertical_mm, e.curve->shear_mm[k]));
    }
    const Stats a = StatsOf(stress), b = StatsOf(vertical);
    e.curve->stress_kpa[k] = a.mean;
    e.curve->vertical_mm[k] = b.mean;
    e.stress_sd.push_back(a.sd);
    e.vertical_sd.push_back(b.sd);
  }
  if (e.packings < 2) {
    e.stress_sd.clear();
    e.vertical_sd.clear();
  }
  return e;
}

// A model drawn in the figures: its ensemble, its name and style.
struct Drawn {
  Ensemble ensemble;
  std::string name;
  int colour = 0;
  bool dashed = false;
};

// What the lines, bands and bars are, for the figures' notes.
std::string SpreadNote(const std::vector<Drawn>& models) {
  int most = 0;
  for (const Drawn& d : models) most = std::max(most, d.ensemble.packings);
  const std::string bars = "bars: the recording's +/- 1 sigma.";
  if (most < 2) return "The models on one packing (no band); " + bars;
  return "The models' mean over " + std::to_string(most) + " packings; bands: +/- 1 SD over the packings; " +
         bars;
}

// One observable's figure: the recording with its sigma as bars, each model's mean with its band.
// `along_x`: the value on x and the position (height) on y, as profiles are drawn.
fig::Canvas ObservableFigure(const std::vector<dem::Observable>& recording, const std::vector<Drawn>& models,
                             const std::string& name, const std::string& increment, bool along_x,
                             const fig::AxesSpec& spec, fig::PlotLayout* layout) {
  std::vector<fig::Series> series;
  fig::Series rec;
  rec.label = "recording";
  rec.colour = fig::SeriesColour(7);
  rec.markers = true;
  rec.spread = fig::Series::Spread::kBars;
  rec.spread_along_x = along_x;
  std::vector<ObservableKey> keys;
  for (const dem::Observable& o : recording) {
    if (o.name != name || o.increment != increment) continue;
    keys.push_back(KeyOf(o));
    (along_x ? rec.x : rec.y).push_back(o.value);
    (along_x ? rec.y : rec.x).push_back(o.at);
    rec.spread_half.push_back(o.sigma);
  }
  for (const Drawn& d : models) {
    fig::Series s;
    s.label = d.name;
    s.colour = fig::SeriesColour(d.colour);
    s.dashed = d.dashed;
    s.markers = true;
    s.spread_along_x = along_x;
    s.spread = d.ensemble.packings > 1 ? fig::Series::Spread::kBand : fig::Series::Spread::kNone;
    for (const ObservableKey& key : keys) {
      const auto it = d.ensemble.observables.find(key);
      const Stats st = it == d.ensemble.observables.end() ? Stats{NAN, NAN} : it->second;
      (along_x ? s.x : s.y).push_back(st.mean);
      (along_x ? s.y : s.x).push_back(std::get<3>(key));
      s.spread_half.push_back(st.sd);
    }
    series.push_back(std::move(s));
  }
  series.push_back(std::move(rec));  // on top
  fig::AxesSpec with_note = spec;
  with_note.note = SpreadNote(models);
  return fig::LinePlot(series, with_note, layout);
}

// The platen's tilt in every scan, and a profile per increment of gamma_xz and, where measured, of the
// grains' rotations.
void ObservableFigures(const Measured& recording, const std::vector<Drawn>& models, const Experiment& e,
                       bool platen_tilts, std::vector<Figure>* out) {
  if (platen_tilts) {
    fig::AxesSpec p;
    p.title = "The platen's tilt in each scan (+: its +x end higher)";
    p.x_label = "shear displacement (mm)";
    p.y_label = "tilt (mrad)";
    p.width_pt = fig::kColumnWidthPt;
    Figure f{"platen_tilt.png", fig::Canvas(0, 0), {}};
    f.plots.resize(1);
    f.canvas = ObservableFigure(recording.observables, models, "platen_tilt", "", false, p, &f.plots[0]);
    out->push_back(std::move(f));
  }
  const std::vector<std::array<std::string, 4>> profiles = {
      {"gamma_xz", "gamma_xz over the shear area", "gamma_xz", "profile_"},
      {"grain_rotation", "the grains' rotation (mean angle their axes turn)", "rotation (deg)", "rotation_"}};
  for (const auto& [name, title, axis, prefix] : profiles) {
    for (std::size_t k = 1; k < e.scans.size(); ++k) {
      const std::string inc = e.scans[k - 1].name + "-" + e.scans[k].name;
      const bool measured =
          std::any_of(recording.observables.begin(), recording.observables.end(),
                      [&](const dem::Observable& o) { return o.name == name && o.increment == inc; });
      if (!measured) continue;
      fig::AxesSpec p;
      p.title = inc + ": " + title;
      p.x_label = axis;
      p.y_label = "z (mm)";
      p.width_pt = fig::kColumnWidthPt;
      p.height_pt = 1.1 * fig::kColumnWidthPt;
      Figure f{prefix + inc + ".png", fig::Canvas(0, 0), {}};
      f.plots.resize(1);
      f.canvas = ObservableFigure(recording.observables, models, name, inc, true, p, &f.plots[0]);
      out->push_back(std::move(f));
    }
  }
}

// The load curves: the recording with its sigma where it is compared, the models' means with bands.
Figure CurvesFigure(const Measured& recording, const std::vector<Drawn>& models) {
  std::vector<CurveLine> lines;
  CurveLine rec{"recording", &*recording.curve, {}, {}, fig::Series::Spread::kNone, {}, {}, 7, false};
  for (const dem::Observable& o : recording.observables) {
    if (o.name == "shear_stress") rec.stress_bars.push_back({o.at, o.value, o.sigma});
    if (o.name == "vertical_displacement") rec.vertical_bars.push_back({o.at, o.value, o.sigma});
  }
  for (const Drawn& d : models) {
    if (!d.ensemble.curve) continue;
    lines.push_back({d.name,
                     &*d.ensemble.curve,
                     d.ensemble.stress_sd,
                     d.ensemble.vertical_sd,
                     fig::Series::Spread::kBand,
                     {},
                     {},
                     d.colour,
                     d.dashed});
  }
  lines.push_back(rec);
  Figure f{"curves.png", fig::Canvas(0, 0), {}};
  f.canvas = DrawLoadCurves(lines, "Shear stress", SpreadNote(models), &f.plots);
  return f;
}

}  // namespace

std::vector<ResidualGroup> ResidualGroups(const dem::Misfit& before, const dem::Misfit& after) {
  std::map<std::string, ResidualGroup> groups;
  const auto label = [](const dem::MisfitTerm& t) {
    return t.recording.name + (t.recording.increment.empty() ? "" : ", " + t.recording.increment);
  };
  for (const auto& t : before.terms) {
    ResidualGroup& g = groups[label(t)];
    g.before += t.z * t.z;
    ++g.n_before;
  }
  for (const auto& t : after.terms) {
    ResidualGroup& g = groups[label(t)];
    g.after += t.z * t.z;
    ++g.n_after;
  }
  std::vector<ResidualGroup> rows;
  for (auto& [name, g] : groups) {
    g.label = name;
    g.before = g.n_before ? std::sqrt(g.before / g.n_before) : 0.0;
    g.after = g.n_after ? std::sqrt(g.after / g.n_after) : 0.0;
    rows.push_back(g);
  }
  std::stable_sort(rows.begin(), rows.end(),
                   [](const ResidualGroup& a, const ResidualGroup& b) { return a.before > b.before; });
  return rows;
}

std::vector<Figure> Figures(const dem::ExplainResult& r, const Measured& recording,
                            const std::map<std::string, Measured>& runs, const Experiment& e,
                            bool platen_tilts) {
  // The run "after" stands for: the fitted module's, or the nuisance parameters' alone.
  const bool fitted = r.after_label != "baseline" && runs.count(r.after_label) != 0;
  std::vector<Drawn> models = {{EnsembleOf(runs, "baseline"), "model", 1, true}};
  if (fitted) {
    models.push_back({EnsembleOf(runs, r.after_label),
                      r.fitted_module.empty() ? "model, friction refitted" : "model + " + r.fitted_module, 0,
                      false});
  }
  std::vector<Figure> figures;
  figures.push_back({"located.png", DrawShares(r.located), {}});
  figures.push_back({"residuals.png",
                     DrawResiduals(r.before, r.after,
                                   r.after_label == "baseline" ? "nothing fitted (the model as configured)"
                                                               : r.after_label),
                     {}});
  if (recording.curve && models.front().ensemble.curve) figures.push_back(CurvesFigure(recording, models));
  ObservableFigures(recording, models, e, platen_tilts, &figures);
  return figures;
}

std::vector<std::string> WriteFigures(const dem::ExplainResult& r, const Measured& recording,
                                      const std::map<std::string, Measured>& runs, const Experiment& e,
                                      bool platen_tilts, const fs::path& figures_dir) {
  std::vector<std::string> names;
  for (const Figure& f : Figures(r, recording, runs, e, platen_tilts)) {
    fig::WriteFigure(f.canvas, (figures_dir / f.name).string());
    names.push_back(f.name);
  }
  return names;
}

}  // namespace ctdic::explain_job
