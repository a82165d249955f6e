// The explain loop's reasoning, apart from how observables are measured: given the recording's
// observables and a way to measure the model with any physics modules switched on, it locates the
// mismatch, attributes it to the catalogue's modules, fits the best one and says what the fit gained.
//
// 1. Baseline: the model as configured. If its misfit (mean z^2, z = (model - recording) / sigma) is
//    below `significant_chi2`, the verdict is "no significant mismatch".
// 2. Locate: the misfit's shares by observable x region x increment (RankMisfit).
// 3. Attribute: each module is switched on at its default ("probe") value; its signature is how the
//    observables move, s = z_probe - z_base. The part of the baseline residual r = z_base it explains is
//    that of the best step along s: alpha = -(r . s)/(s . s) (>= 0: the module can only be added),
//    explained = 1 - |r + alpha s|^2 / |r|^2. Modules are ranked by it.
// 4. Model: the best module's first parameter is fitted by golden-section search over its plausible
//    range (in log space where the range spans decades), every evaluation a full measurement.
//    A measurement that fails (an unstable simulation) is reported and counts as no improvement.
// 5. Verdict: the module, if it explains at least `min_explained` of the residual, its fitted value is
//    not at the edge of the range, and the misfit falls; otherwise "not explained by the catalogue".
#pragma once

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "dem/observables.hpp"

namespace dem {

// Physics modules as a simulate config holds them: module -> parameter -> value.
using ModuleSettings = std::map<std::string, std::map<std::string, double>>;

// Measures the model with `modules` switched on (on top of those the model has), as the recording was
// measured; `label` names the run for progress and files ("baseline", "probe rolling_resistance", ...).
using MeasureModel = std::function<std::vector<Observable>(const ModuleSettings& modules, const std::string& label)>;

struct ExplainOptions {
  std::vector<std::string> modules;  // the catalogue's names to try; empty: all
  double significant_chi2 = 2.0;     // below: no significant mismatch
  double min_explained = 0.5;        // the least share of the residual a verdict needs
  int fit_evaluations = 8;           // golden-section steps
  double edge = 0.03;                // a fit this close to a range's end (share of the range) is at its edge
};

struct Attribution {
  std::string module;
  std::string parameter;
  double probe = 0.0;      // the value the signature was taken at
  double explained = 0.0;  // share of the baseline residual, 0..1
  double step = 0.0;       // alpha: the best multiple of the signature
  double estimate = 0.0;   // the parameter the linear step suggests (probe * alpha, in the range)
  double chi2_probe = 0.0;
  std::string failure;     // the probe's run failed (an unstable simulation): why; the module explains nothing
};

struct FitPoint {
  double value = 0.0;
  double chi2 = 0.0;
};

struct ExplainResult {
  std::string verdict;   // a module's name, "not explained by the catalogue" or "no significant mismatch"
  std::string reason;    // one sentence
  Misfit before;
  Misfit after;          // the fitted model's (equal to before when nothing was fitted)
  std::vector<MisfitShare> located;
  std::vector<Attribution> ranked;
  std::string fitted_module;
  std::string fitted_parameter;
  double fitted_value = 0.0;
  std::vector<FitPoint> fit_path;  // every evaluation of the fit, in order
  int measurements = 0;
};

ExplainResult Explain(const std::vector<Observable>& recording, const MeasureModel& measure,
                      const ExplainOptions& options = {});

}  // namespace dem
