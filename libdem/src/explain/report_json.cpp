#include "dem/explain_report.hpp"

#include <cmath>

#include "dem/physics.hpp"

namespace dem {
namespace {

nlohmann::json OrNull(const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(); }

// The fit: the value, its interval and what the interval is made of, the trade-offs, the path.
nlohmann::json FitJson(const ExplainResult& r) {
  nlohmann::json fit = {
      {"module", r.fitted_module}, {"parameter", r.fitted_parameter}, {"value", r.fitted_value}};
  // The interval that holds the hidden value with probability `interval_level`; null when the runs
  // did not bracket the minimum. `interval_basis` says what it is made of where it is from the
  // ensembles (absent: from the fit's runs alone).
  fit["interval"] =
      r.fitted_interval ? nlohmann::json{r.fitted_interval->lo, r.fitted_interval->hi} : nlohmann::json();
  fit["interval_level"] = kIntervalLevel;
  if (r.interval_basis) {
    const IntervalBasis& b = *r.interval_basis;
    fit["interval_basis"] = {
        {"sd", b.sd},
        {"space", FindModule(r.fitted_module) && FindModule(r.fitted_module)->parameters.front().log_scale
                      ? "log"
                      : "linear"},
        {"packing_share", b.packing_share},
        {"remaining_step", b.remaining},
        {"degrees_of_freedom", std::isfinite(b.dof) ? nlohmann::json(b.dof) : nlohmann::json()},
        {"widening", b.widening},
        {"misfit_excess", b.excess}};
  }
  // Each ordinary parameter's trade-off with the module: their correlation, the combination the data
  // fix best, and the observables that tell the two apart.
  fit["trade_offs"] = nlohmann::json::array();
  for (const FitTradeOff& t : r.trade_offs) {
    fit["trade_offs"].push_back({{"ordinary", t.nuisance},
                                 {"correlation", t.correlation},
                                 {"strong", std::abs(t.correlation) >= kStrongTradeOff},
                                 {"combination", TradeOffText(r.fitted_parameter, t)},
                                 {"coefficient", t.coefficient},
                                 {"combination_sd", t.combination_sd},
                                 {"value_sd", t.value_sd},
                                 {"ordinary_sd", t.nuisance_sd},
                                 {"separating", t.separating}});
  }
  fit["poorly_determined"] = r.poorly_determined;
  // How the value was estimated: by the regression on the fit's runs (their number), or the
  // parabola's vertex (0); the vertex for comparison (null when the runs did not bracket one).
  fit["estimate_runs"] = r.estimate_runs;
  fit["vertex"] = OrNull(r.vertex_value);
  // The fit's start points (its probe, and the baseline for a module off at zero), then each of its
  // runs in order ("fit", or "again": a point measured again where its profile put the friction);
  // `refitted_at` is where each point's profile puts the ordinary parameters.
  fit["path"] = nlohmann::json::array();
  for (const auto& p : r.fit_path) {
    fit["path"].push_back({{"role", ToString(p.role)},
                           {"value", p.value},
                           {"misfit", p.chi2},
                           {"misfit_friction_refitted", p.profiled},
                           {"run_with", p.run_with},
                           {"refitted_at", p.refitted}});
  }
  return fit;
}

}  // namespace

nlohmann::json ObservableJson(const Observable& o) {
  return {{"observable", o.name}, {"region", o.region}, {"increment", o.increment}, {"value", o.value},
          {"sigma", o.sigma},     {"unit", o.unit}};
}

nlohmann::json ExplainJson(const ExplainResult& r) {
  nlohmann::json j;
  j["verdict"] = r.VerdictText();
  j["reason"] = r.reason;
  j["misfit_before"] = r.before.chi2;
  j["misfit_after"] = r.after.chi2;
  j["ranked"] = nlohmann::json::array();
  for (const Attribution& a : r.ranked) {
    nlohmann::json params = {{a.parameter, a.module == r.fitted_module ? r.fitted_value : a.estimate}};
    j["ranked"].push_back({{"module", a.module},
                           {"explained", a.explained},
                           {"params", params},
                           {"probe", {{a.parameter, a.probe}}},
                           {"misfit_at_probe", OrNull(a.misfit_at_probe)},
                           {"weight", a.weight}});
    if (!a.failure.empty()) j["ranked"].back()["failure"] = a.failure;
    if (!a.probe_nuisance.empty()) {
      // A concealed probe: the nuisance parameters it was run with, and what the first probe explained.
      j["ranked"].back()["probe_with"] = a.probe_nuisance;
      j["ranked"].back()["explained_at_model"] = a.explained_at_model;
    }
  }
  j["located"] = nlohmann::json::array();
  for (const MisfitShare& s : r.located) {
    j["located"].push_back({{"observable", s.name},
                            {"region", s.region},
                            {"increment", s.increment},
                            {"share", s.share},
                            {"worst_z", s.worst_z}});
  }
  // The recording's observables beyond every run the loop made (Unreached).
  j["unreached"] = nlohmann::json::array();
  for (const Unreached& u : r.unreached) {
    j["unreached"].push_back({{"observable", u.recording.name},
                              {"region", u.recording.region},
                              {"increment", u.recording.increment},
                              {"value", u.recording.value},
                              {"sigma", u.recording.sigma},
                              {"runs", u.runs},
                              {"runs_range", {u.runs_lo, u.runs_hi}},
                              {"runs_mean", u.runs_mean},
                              {"runs_sd", u.runs_sd},
                              {"distance", u.distance}});
  }
  j["runs_made"] = r.runs_made;
  if (!r.fitted_module.empty()) j["fit"] = FitJson(r);
  j["ordinary"] = {
      {"explained_alone", r.nuisance_explained},
      {"fitted_alone", r.nuisance_alone},
      {"misfit_run_alone", OrNull(r.nuisance_alone_misfit)},
      {"fitted_with_module", r.fitted_nuisance},
      {"mean_run_alone", OrNull(r.nuisance_ensemble)},
      {"mean_run_chaos_floor", OrNull(r.chaos_floor)},
      {"fit_removes_above_floor", OrNull(r.beyond_nuisance)}};
  j["spread"] = nlohmann::json::array();
  for (const Spread& s : r.spread) {
    j["spread"].push_back({{"observable", s.name},
                           {"measurement", s.measurement},
                           {"model_between_packings", s.realisation},
                           {"count", s.observables},
                           {"significant_alone_beyond", s.quantile}});
  }
  j["realisations"] = r.realisations;
  if (r.baseline_ensemble) j["baseline_mean_run_misfit"] = *r.baseline_ensemble;
  j["baseline_misfits"] = r.baseline_misfits;
  j["misfit_scatter"] = r.misfit_scatter;
  j["fitted_scatter"] = r.fitted_scatter;
  if (!r.fitted_misfits.empty()) {
    j["fitted_misfits"] = r.fitted_misfits;
    j["misfit_before_mean"] = r.misfit_before_mean;
    j["misfit_after_mean"] = r.misfit_after_mean;
    if (r.ensemble_before) {
      j["mean_run_misfit_before"] = *r.ensemble_before;
      j["mean_run_misfit_after"] = OrNull(r.ensemble_after);
    }
    if (!r.refinement.empty()) {
      // The last step kept (else the one tried), as before, and every step.
      const RefinementTry* last = &r.refinement.back();
      for (const RefinementTry& t : r.refinement) {
        if (t.kept) last = &t;
      }
      j["refinement"] = {{"value", last->value}, {"sd", last->sd}, {"kept", r.refined}};
      if (last->ensemble) j["refinement"]["mean_run_misfit"] = *last->ensemble;
      j["refinement"]["fitted_mean_run_misfit"] = OrNull(r.unrefined_ensemble);  // before any step
      if (last->not_run) j["refinement"]["not_run"] = ToString(*last->not_run);
      nlohmann::json steps = nlohmann::json::array();
      for (const RefinementTry& t : r.refinement) {
        nlohmann::json x = {{"how", ToString(t.kind)}, {"from", t.from},         {"value", t.value},
                            {"sd", t.sd},                {"run_with", t.nuisance}, {"kept", t.kept}};
        if (t.difference_sd) x["difference_sd"] = *t.difference_sd;
        if (t.profiled) {
          x["mean_run_misfit_refitted"] = *t.profiled;
          x["refitted_at"] = t.refitted;
        }
        if (t.margin > 0.0) x["margin"] = t.margin;
        x["mean_run_misfit"] = OrNull(t.ensemble);
        if (t.not_run) x["not_run"] = ToString(*t.not_run);
        steps.push_back(x);
      }
      j["refinement"]["steps"] = steps;
    }
  }
  j["fitted_run"] = r.after_label;
  j["explained_by_fit"] = r.explained_by_fit;
  j["measurements"] = r.measurements;
  j["recording_observables"] = nlohmann::json::array();
  for (const auto& o : r.recording) j["recording_observables"].push_back(ObservableJson(o));
  return j;
}

}  // namespace dem
