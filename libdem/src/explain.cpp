#include "dem/explain.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "dem/physics.hpp"

namespace dem {
namespace {

std::string Key(const Observable& o) { return o.name + "|" + o.region + "|" + o.increment; }

std::map<std::string, double> Residuals(const Misfit& m) {
  std::map<std::string, double> z;
  for (const MisfitTerm& t : m.terms) z[Key(t.recording)] = t.z;
  return z;
}

std::string Percent(double share) {
  char b[32];
  std::snprintf(b, sizeof b, "%.0f %%", 100.0 * share);
  return b;
}

std::string Number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}

}  // namespace

ExplainResult Explain(const std::vector<Observable>& recording, const MeasureModel& measure,
                      const ExplainOptions& options) {
  ExplainResult r;
  const std::vector<Observable> base = measure({}, "baseline");
  ++r.measurements;
  r.before = CompareObservables(recording, base);
  if (r.before.terms.empty()) throw ObservableError("explain: the recording and the model share no observable");
  r.after = r.before;
  r.located = RankMisfit(r.before);
  if (r.before.chi2 < options.significant_chi2) {
    r.verdict = "no significant mismatch";
    r.reason = "the model's misfit is " + Number(r.before.chi2) +
               " (mean squared residual in units of the recording's uncertainty), below " +
               Number(options.significant_chi2);
    return r;
  }

  // Attribution: each module's signature against the baseline residual.
  const std::map<std::string, double> rz = Residuals(r.before);
  double norm2 = 0.0;
  for (const auto& [k, z] : rz) norm2 += z * z;
  for (const ModuleInfo& info : PhysicsCatalogue()) {
    if (!options.modules.empty() &&
        std::find(options.modules.begin(), options.modules.end(), info.name) == options.modules.end()) {
      continue;
    }
    const ModuleParameter& p = info.parameters.front();
    Attribution a;
    a.module = info.name;
    a.parameter = p.name;
    a.probe = p.value;
    Misfit probe;
    try {
      probe = CompareObservables(recording, measure({{info.name, {{p.name, p.value}}}}, "probe " + info.name));
    } catch (const std::exception& e) {
      ++r.measurements;
      a.failure = e.what();
      a.chi2_probe = NAN;
      r.ranked.push_back(a);
      continue;
    }
    ++r.measurements;
    a.chi2_probe = probe.chi2;
    const std::map<std::string, double> pz = Residuals(probe);
    double ss = 0.0, rs = 0.0;
    for (const auto& [k, z] : rz) {
      const auto it = pz.find(k);
      if (it == pz.end()) continue;
      const double s = it->second - z;
      ss += s * s;
      rs += z * s;
    }
    a.step = ss > 0.0 ? std::max(0.0, -rs / ss) : 0.0;
    double left = 0.0;
    for (const auto& [k, z] : rz) {
      const auto it = pz.find(k);
      const double s = it == pz.end() ? 0.0 : it->second - z;
      left += (z + a.step * s) * (z + a.step * s);
    }
    a.explained = norm2 > 0.0 ? std::clamp(1.0 - left / norm2, 0.0, 1.0) : 0.0;
    a.estimate = std::clamp(a.probe * a.step, p.lo, p.hi);
    r.ranked.push_back(a);
  }
  std::stable_sort(r.ranked.begin(), r.ranked.end(),
                   [](const Attribution& x, const Attribution& y) { return x.explained > y.explained; });
  if (r.ranked.empty()) {
    r.verdict = "not explained by the catalogue";
    r.reason = "no module was tried";
    return r;
  }
  const Attribution& best = r.ranked.front();
  if (best.explained < options.min_explained) {
    r.verdict = "not explained by the catalogue";
    r.reason = "the best module, " + best.module + ", explains " + Percent(best.explained) + " of the residual (" +
               Percent(options.min_explained) + " needed)";
    return r;
  }

  // Fit the best module's parameter: golden-section search over its plausible range.
  const ModuleInfo* info = nullptr;
  for (const ModuleInfo& m : PhysicsCatalogue()) {
    if (m.name == best.module) info = &m;
  }
  const ModuleParameter& p = info->parameters.front();
  const auto to_u = [&p](double v) { return p.log_scale ? std::log(v) : v; };
  const auto from_u = [&p](double u) { return p.log_scale ? std::exp(u) : u; };
  const double u_lo = to_u(p.lo), u_hi = to_u(p.hi);
  std::vector<std::pair<double, Misfit>> tried;
  const auto evaluate = [&](double u) {
    const double v = from_u(u);
    Misfit m;
    try {
      m = CompareObservables(recording,
                             measure({{best.module, {{p.name, v}}}}, "fit " + best.module + " " + p.name + "=" + Number(v)));
    } catch (const std::exception&) {
      m.chi2 = std::numeric_limits<double>::infinity();  // a failed run fits nothing
    }
    ++r.measurements;
    r.fit_path.push_back({v, m.chi2});
    tried.emplace_back(u, m);
    return m.chi2;
  };
  constexpr double kGolden = 0.6180339887498949;
  double a = u_lo, b = u_hi;
  double c = b - kGolden * (b - a), d = a + kGolden * (b - a);
  double fc = evaluate(c), fd = evaluate(d);
  for (int k = 2; k < options.fit_evaluations; ++k) {
    if (fc <= fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - kGolden * (b - a);
      fc = evaluate(c);
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + kGolden * (b - a);
      fd = evaluate(d);
    }
  }
  const auto lowest = std::min_element(tried.begin(), tried.end(), [](const auto& x, const auto& y) {
    return x.second.chi2 < y.second.chi2;
  });
  r.fitted_module = best.module;
  r.fitted_parameter = p.name;
  r.fitted_value = from_u(lowest->first);
  r.after = lowest->second;
  const double t = (lowest->first - u_lo) / (u_hi - u_lo);
  if (t < options.edge || t > 1.0 - options.edge) {
    r.verdict = "not explained by the catalogue";
    r.reason = best.module + " explains " + Percent(best.explained) + " of the residual, but its fitted " + p.name +
               " = " + Number(r.fitted_value) + " sits at the edge of its plausible range (" + Number(p.lo) + "-" +
               Number(p.hi) + ")";
    return r;
  }
  if (!(r.after.chi2 < 0.75 * r.before.chi2)) {
    r.verdict = "not explained by the catalogue";
    r.reason = "fitting " + best.module + " lowers the misfit only from " + Number(r.before.chi2) + " to " +
               Number(r.after.chi2);
    return r;
  }
  r.verdict = best.module;
  r.reason = best.module + " explains " + Percent(best.explained) + " of the residual; with " + p.name + " = " +
             Number(r.fitted_value) + " the misfit falls from " + Number(r.before.chi2) + " to " +
             Number(r.after.chi2);
  return r;
}

}  // namespace dem
