// Attribution: the nuisance parameters' signatures, each module's signature at its probe, the share of
// the residual each explains, and the modules that trade off against a nuisance parameter probed again
// where a recording that hid them would be made.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <tuple>

#include "explain/fit.hpp"
#include "explain/format.hpp"
#include "explain/misfit.hpp"
#include "explain/state.hpp"
#include "explain/verdict.hpp"

namespace dem::explain {
namespace {

// A module's probe: its first parameter at the value given (kept in its range), or its default.
double ProbeOf(const ExplainOptions& options, const ModuleInfo& info) {
  const ModuleParameter& p = info.parameters.front();
  const auto given = options.probes.find(info.name);
  return given != options.probes.end() ? std::clamp(given->second, p.lo, p.hi) : p.value;
}

// The requests of the nuisance parameters' probes (one step up, on every baseline packing: one pair's
// difference carries two runs' chaos, and every module's fit profiles the friction out along the
// signature) and of each module's probe, which do not depend on them: all measured together.
std::vector<RunRequest> ProbeRequests(ExplainState& s) {
  std::vector<RunRequest> requests;
  for (const NuisanceParameter& p : s.options.nuisance) {
    ModelChange c;
    c.settings[p.key] = p.value + p.step;
    for (RunRequest& q : OnPackings(c, "probe " + p.key, s.base_packings)) requests.push_back(std::move(q));
  }
  for (const ModuleInfo* info : s.tried) {
    const ModuleParameter& p = info->parameters.front();
    ModelChange c;
    c.modules[info->name][p.name] = ProbeOf(s.options, *info);
    // A given probe is named by its value, so probes of one model at other values keep their own runs.
    requests.push_back({c, s.options.probes.count(info->name) != 0
                               ? "probe " + info->name + " " + p.name + "=" + Number(ProbeOf(s.options, *info))
                               : "probe " + info->name});
    s.probe_runs[info->name] = requests.back();
  }
  return requests;
}

// A nuisance parameter's signature per step: the mean over the packings of its probe's residual less
// the baseline's on the same packing.
Vector NuisanceSignature(ExplainState& s, const NuisanceParameter& p, std::vector<RunOutcome> outcomes) {
  std::vector<int> ran;
  const auto runs = s.Ran(std::move(outcomes), s.base_packings, "the probe of " + p.key, &ran);
  Vector signature(s.keys.size(), 0.0);
  for (std::size_t j = 0; j < runs.size(); ++j) {
    const std::size_t k = static_cast<std::size_t>(
        std::find(s.base_packings.begin(), s.base_packings.end(), ran[j]) - s.base_packings.begin());
    const Vector on = Residual(CompareObservables(s.recording(), runs[j]), s.keys, &s.base);
    const Vector& off = s.base_residuals[k];
    for (std::size_t i = 0; i < s.keys.size(); ++i) {
      signature[i] += (on[i] - off[i]) / static_cast<double>(runs.size());
    }
  }
  if (runs.empty()) std::fprintf(stderr, "explain: every probe of %s failed; it is not fitted\n", p.key.c_str());
  return signature;
}

// A module's attribution from its probe's outcome (failed: it explains nothing).
Attribution Attribute(ExplainState& s, const ModuleInfo& info, const RunOutcome& outcome) {
  const ModuleParameter& p = info.parameters.front();
  Attribution a;
  a.module = info.name;
  a.parameter = p.name;
  a.probe = ProbeOf(s.options, info);
  ++s.result.measurements;
  Misfit probe;
  try {
    if (outcome.error) std::rethrow_exception(outcome.error);
    probe = CompareObservables(s.recording(), outcome.observables);
  } catch (const std::exception& e) {
    a.failure = e.what();
    std::fprintf(stderr, "explain: the probe of %s failed (%s); it explains nothing\n", info.name.c_str(),
                 a.failure.c_str());
    return a;
  }
  a.misfit_at_probe = probe.chi2;
  const Vector z = Residual(probe, s.keys, &s.base);
  s.probes[info.name] = {z, probe, Vector(s.nuisance.size(), 0.0)};
  a.explained = s.ShareOf(z, &a.step);
  a.estimate = StepEstimate(p, a.probe, a.step);
  return a;
}

// A module whose probe pulls a nuisance parameter far from where the baseline's residual puts it.
struct Pull {
  double steps;       // the farthest pull, in steps
  std::size_t index;  // into the ranking
  Vector pulled;      // the nuisance steps the probe's residual asks for
};

// The modules that pull farther than `conceal_pull`, the farthest first, at most `conceal_probes`.
std::vector<Pull> PullingModules(const ExplainState& s) {
  std::vector<Pull> pulling;
  const std::vector<Attribution>& ranked = s.result.ranked;
  for (std::size_t i = 0; i < ranked.size(); ++i) {
    const Attribution& a = ranked[i];
    if (!a.failure.empty()) continue;
    const Vector pulled = LeastSquares(s.probes.at(a.module).z, s.nuisance, false, nullptr);
    double pull = 0.0;
    for (std::size_t j = 0; j < pulled.size(); ++j) pull = std::max(pull, std::abs(pulled[j] - s.nuisance_steps[j]));
    if (pull > s.options.conceal_pull) pulling.push_back({pull, i, pulled});
  }
  std::stable_sort(pulling.begin(), pulling.end(), [](const Pull& x, const Pull& y) { return x.steps > y.steps; });
  const std::size_t keep = static_cast<std::size_t>(std::max(0, s.options.conceal_probes));
  for (std::size_t k = keep; k < pulling.size(); ++k) {
    std::fprintf(stderr, "explain: %s's probe pulls the ordinary parameters by %s steps, but only %d are probed again\n",
                 ranked[pulling[k].index].module.c_str(), Number(pulling[k].steps).c_str(), s.options.conceal_probes);
  }
  if (pulling.size() > keep) pulling.resize(keep);
  return pulling;
}

// What the nuisance parameters leave of the baseline, as a misfit (the weighted residual back to z).
Misfit AfterNuisance(const ExplainState& s) {
  Misfit after = s.result.before;
  Vector left = s.base;
  for (std::size_t j = 0; j < s.nuisance.size(); ++j) {
    for (std::size_t k = 0; k < s.keys.size(); ++k) left[k] += s.nuisance_steps[j] * s.nuisance[j][k];
  }
  after.chi2 = 0.0;
  for (std::size_t k = 0; k < s.keys.size(); ++k) {
    MisfitTerm& t = after.terms[k];
    t.z = left[k] / std::sqrt(t.weight);
    after.chi2 += t.weight * t.z * t.z;
  }
  return after;
}

// The nuisance parameters alone may explain it (linear prediction): the model is run with them to
// see. A signature from one step carries the run's chaos, so the prediction alone can be optimistic;
// only the measured misfit decides. True when it is no significant mismatch.
bool NuisanceAloneExplains(ExplainState& s) {
  ExplainResult& r = s.result;
  const Misfit predicted = AfterNuisance(s);
  if (s.options.nuisance.empty() || !(predicted.chi2 < s.options.significant_chi2) ||
      !SignificantName(predicted, s.quantiles).empty()) {
    return false;
  }
  std::string values;
  for (const auto& [k, v] : r.nuisance_alone) values += (values.empty() ? "" : ", ") + k + " = " + Number(v);
  ModelChange c;
  c.settings = r.nuisance_alone;
  const std::string label = "ordinary " + values;
  bool confirmed = false;
  try {
    const Misfit m = CompareObservables(s.recording(), s.MeasureOne(c, label));
    confirmed = m.chi2 < s.options.significant_chi2 && SignificantName(m, s.quantiles).empty();
    r.nuisance_alone_misfit = m.chi2;
    if (confirmed) {
      r.after = m;
      r.after_label = label;
      r.fitted_nuisance = r.nuisance_alone;
    } else {
      std::fprintf(stderr, "explain: with %s alone the misfit is %s (predicted %s): still significant\n",
                   values.c_str(), Number(m.chi2).c_str(), Number(predicted.chi2).c_str());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "explain: the run with %s failed (%s)\n", values.c_str(), e.what());
  }
  ++r.measurements;
  if (confirmed) SayNuisanceAlone(s, values, predicted.chi2);
  return confirmed;
}

}  // namespace

void ProbeSignatures(ExplainState& s) {
  for (const ModuleInfo& info : PhysicsCatalogue()) {
    if (s.options.modules.empty() ||
        std::find(s.options.modules.begin(), s.options.modules.end(), info.name) != s.options.modules.end()) {
      s.tried.push_back(&info);
    }
  }
  std::vector<RunOutcome> outcomes = s.executor.Run(s.measure, ProbeRequests(s));
  auto next = outcomes.begin();
  const auto packings = static_cast<std::ptrdiff_t>(s.base_packings.size());
  for (const NuisanceParameter& p : s.options.nuisance) {
    s.nuisance.push_back(NuisanceSignature(
        s, p, std::vector<RunOutcome>(std::make_move_iterator(next), std::make_move_iterator(next + packings))));
    next += packings;
  }
  ExplainResult& r = s.result;
  s.nuisance_left = s.norm2;
  s.nuisance_steps = LeastSquares(s.base, s.nuisance, false, &s.nuisance_left);
  r.nuisance_explained = s.norm2 > 0.0 ? std::clamp(1.0 - s.nuisance_left / s.norm2, 0.0, 1.0) : 0.0;
  r.nuisance_alone = s.NuisanceValues(s.nuisance_steps);
  for (const ModuleInfo* info : s.tried) r.ranked.push_back(Attribute(s, *info, *next++));
}

void ProbeConcealed(ExplainState& s) {
  if (s.nuisance.empty()) return;
  const std::vector<Pull> pulling = PullingModules(s);
  std::vector<RunRequest> requests;
  std::vector<Vector> applied_of;  // the nuisance steps each request is run with
  for (const Pull& pull : pulling) {
    const Attribution& a = s.result.ranked[pull.index];
    ModelChange c;
    c.modules[a.module][a.parameter] = a.probe;
    std::string label = "probe " + a.module + " " + a.parameter + "=" + Number(a.probe) + " concealed";
    applied_of.push_back(s.WithNuisance(pull.pulled, &c, &label));
    std::fprintf(stderr, "explain: %s's probe pulls the ordinary parameters by %s steps: probed again concealed\n",
                 a.module.c_str(), Number(pull.steps).c_str());
    requests.push_back({c, label});
  }
  const std::vector<RunOutcome> outcomes = s.executor.Run(s.measure, requests);
  for (std::size_t q = 0; q < outcomes.size(); ++q) {
    Attribution& a = s.result.ranked[pulling[q].index];
    ++s.result.measurements;
    Misfit concealed;
    try {
      if (outcomes[q].error) std::rethrow_exception(outcomes[q].error);
      concealed = CompareObservables(s.recording(), outcomes[q].observables);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "explain: %s's concealed probe failed (%s); its first probe counts\n", a.module.c_str(),
                   e.what());
      continue;
    }
    const Vector z = Residual(concealed, s.keys, &s.base);
    double step = 0.0;
    const double explained = s.ShareOf(z, &step);
    std::fprintf(stderr, "explain: %s explains %s concealed, %s at the model's parameters\n", a.module.c_str(),
                 Percent(explained).c_str(), Percent(a.explained).c_str());
    if (explained <= a.explained) continue;
    a.explained_at_model = a.explained;
    a.explained = explained;
    a.step = step;
    a.misfit_at_probe = concealed.chi2;
    for (const auto& [key, value] : requests[q].change.settings) a.probe_nuisance[key] = value;
    a.estimate = StepEstimate(FindModule(a.module)->parameters.front(), a.probe, a.step);
    s.probes[a.module] = {z, concealed, applied_of[q]};
    s.probe_runs[a.module] = requests[q];
  }
}

namespace {

// Each ranked module's weight (Attribution::weight).
void WeighModules(ExplainState& s) {
  ExplainResult& r = s.result;
  // sum_k w_k z_k^2 with independent unit z is chi^2 over n_eff = 1 / sum_k w_k^2 degrees of freedom,
  // divided by n_eff: the log-likelihood of a module at its best step is -n_eff left / 2.
  double w2 = 0.0;
  for (const MisfitTerm& t : r.before.terms) w2 += t.weight * t.weight;
  const double n_eff = w2 > 0.0 ? 1.0 / w2 : 0.0;
  double least = INFINITY;
  std::vector<double> left(r.ranked.size(), INFINITY);
  for (std::size_t i = 0; i < r.ranked.size(); ++i) {
    if (!r.ranked[i].failure.empty()) continue;
    left[i] = (1.0 - r.ranked[i].explained) * s.nuisance_left;
    least = std::min(least, left[i]);
  }
  double total = 0.0;
  for (std::size_t i = 0; i < r.ranked.size(); ++i) {
    r.ranked[i].weight = std::isfinite(left[i]) ? std::exp(-0.5 * n_eff * (left[i] - least)) : 0.0;
    total += r.ranked[i].weight;
  }
  for (Attribution& a : r.ranked) a.weight = total > 0.0 ? a.weight / total : 0.0;
}

}  // namespace

bool RankModules(ExplainState& s) {
  ExplainResult& r = s.result;
  std::stable_sort(r.ranked.begin(), r.ranked.end(),
                   [](const Attribution& x, const Attribution& y) { return x.explained > y.explained; });
  WeighModules(s);
  if (r.ranked.empty()) {
    SayNothingTried(s);
    return true;
  }
  if (NuisanceAloneExplains(s)) return true;
  if (r.ranked.front().explained < s.options.min_attributed) {
    SayTooWeak(s);
    return true;
  }
  return false;
}

}  // namespace dem::explain
