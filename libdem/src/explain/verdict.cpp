// The verdict: a module names the mismatch only if its fit halves the ensemble mean's misfit, its value
// is inside its range, and it removes what the nuisance parameters alone would not. Every verdict after
// a fit says when the value is poorly determined.
#include "explain/verdict.hpp"

#include <algorithm>
#include <cmath>

#include "explain/format.hpp"

namespace dem::explain {
namespace {

// Every verdict after a fit says when its value is poorly determined.
ExplainResult& Qualified(ExplainResult& r) {
  if (r.verdict == Verdict::kExplained && r.ranked.size() > 1 && r.ranked[1].weight >= kToldApart) {
    r.reason += "; " + r.ranked[1].module + " cannot be told apart from it (weights " +
                Number(r.ranked.front().weight) + " and " + Number(r.ranked[1].weight) + ")";
  }
  for (const FitTradeOff& t : r.trade_offs) {
    if (std::abs(t.correlation) < kStrongTradeOff || r.verdict != Verdict::kExplained) continue;
    r.reason += "; " + r.fitted_parameter + " trades off against " + t.nuisance + " (correlation " +
                Number(t.correlation) + "): the data fix " + TradeOffText(r.fitted_parameter, t) + " better than " +
                r.fitted_parameter + " alone";
  }
  if (r.poorly_determined) {
    r.reason +=
        "; the value is poorly determined: the fit gains less than three times the scatter of a single run's "
        "misfit between the model's packings (" +
        Number(std::max(r.misfit_scatter, r.fitted_scatter)) + ")";
  }
  return r;
}

}  // namespace

void SayNoSignificantMismatch(ExplainState& s) {
  ExplainResult& r = s.result;
  r.verdict = Verdict::kNoSignificantMismatch;
  r.reason = "the model's misfit is " + Number(r.before.chi2) +
             " (mean squared residual in units of the uncertainty, the model's own scatter included), below " +
             Number(s.options.significant_chi2) + ", and no observable's mismatch is significant alone";
  // A name that only the few packings keep from being significant: more of them would tell.
  double z2 = 0.0;
  const std::map<std::string, double> known = KnownScatterQuantiles(s.variances);
  const std::string hint = SignificantName(r.before, known, &z2);
  if (!hint.empty()) {
    r.reason += "; but " + hint + "'s sum of z^2 (" + Number(z2) +
                ") would be significant were the model's scatter known (beyond " + Number(known.at(hint)) +
                "; " + Number(s.quantiles.at(hint)) + " for a scatter from " + std::to_string(r.realisations) +
                " packings): more packings of the baseline would tell";
  }
}

void SayNuisanceAlone(ExplainState& s, const std::string& values, double predicted) {
  ExplainResult& r = s.result;
  r.verdict = Verdict::kNoSignificantMismatch;
  r.reason = "the ordinary parameters alone (" + values + ") bring the misfit from " + Number(r.before.chi2) +
             " to " + Number(r.after.chi2) + " (run, " + Number(predicted) + " predicted); no physics is missing";
}

void SayNothingTried(ExplainState& s) {
  s.result.verdict = Verdict::kNotExplained;
  s.result.reason = "no module was tried";
}

void SayTooWeak(ExplainState& s) {
  ExplainResult& r = s.result;
  const Attribution& best = r.ranked.front();
  r.verdict = Verdict::kNotExplained;
  r.reason = "the best module, " + best.module + ", explains " + Percent(best.explained) +
             " of the residual at its probe (" + Percent(s.options.min_attributed) + " needed to fit it)";
}


ExplainResult& EdgeVerdict(ExplainState& s, const ModuleSpace& space, const std::string& how) {
  ExplainResult& r = s.result;
  const Attribution& best = r.ranked.front();
  const ModuleParameter& p = *space.parameter;
  r.verdict = Verdict::kNotExplained;
  r.reason = best.module + " explains " + Percent(best.explained) + " of the residual, but its " + how + " " +
             p.name + " = " + Number(r.fitted_value) + " sits at the edge of its plausible range (" + Number(p.lo) +
             "-" + Number(p.hi) + ")";
  return Qualified(r);
}

void Judge(ExplainState& s, const ModuleSpace& space, int fitted_packings) {
  ExplainResult& r = s.result;
  const ExplainOptions& options = s.options;
  const Attribution& best = r.ranked.front();
  // The ensemble means when they ran, on the baseline's sigma: a single run's misfit carries that run's
  // chaos, and the fit's best run is the least of several such draws.
  const bool on_ensembles = r.ensemble_before && *r.ensemble_before > 0.0;
  const std::string over =
      on_ensembles ? " (the mean runs over " + std::to_string(fitted_packings) + " packings, on the baseline's scatter)"
                   : "";
  const double before_v = on_ensembles ? *r.ensemble_before : r.misfit_before_mean;
  const double after_v = on_ensembles ? *r.ensemble_after : r.misfit_after_mean;
  r.explained_by_fit = 1.0 - after_v / before_v;
  // What the fit removed of what the nuisance parameters alone would leave above the chaos floor, the
  // misfit even the recording's own physics would score (detail::ChaosFloor): no module removes that.
  const double floor = r.chaos_floor.value_or(0.0);
  if (on_ensembles && r.nuisance_ensemble) {
    const double above = *r.nuisance_ensemble - floor;
    r.beyond_nuisance = above > 0.0 ? (*r.nuisance_ensemble - after_v) / above : 0.0;
  }
  // A value still at the edge after the refinement (or put there by it) is the same as a fit there.
  if (space.AtEdge(r.fitted_value, options.edge)) {
    EdgeVerdict(s, space, r.refined ? "refined" : "fitted");
    return;
  }
  if (r.explained_by_fit < options.min_explained) {
    r.verdict = Verdict::kNotExplained;
    r.reason = "fitting " + best.module + " lowers the misfit only from " + Number(before_v) + " to " +
               Number(after_v) + over + " (" + Percent(options.min_explained) + " of it needed)";
    Qualified(r);
    return;
  }
  // The friction is not missing physics: a module must halve what the friction alone would leave
  // above the floor, as it must halve the misfit.
  if (r.beyond_nuisance && *r.beyond_nuisance < options.min_beyond_nuisance) {
    r.verdict = Verdict::kNotExplained;
    r.reason = "the grains' friction alone would lower the misfit from " + Number(before_v) + " to " +
               Number(*r.nuisance_ensemble) +
               " (its linear prediction; the measurement and the packings' chaos alone would leave " + Number(floor) +
               "), and fitting " + best.module + " with it lowers it to " + Number(after_v) + over + ": it removes " +
               Percent(std::max(*r.beyond_nuisance, 0.0)) + " of what the friction alone leaves above that floor, " +
               Percent(options.min_beyond_nuisance) + " needed";
    Qualified(r);
    return;
  }
  r.verdict = Verdict::kExplained;
  r.reason = best.module + " explains " + Percent(best.explained) + " of the residual at its probe; with " +
             space.parameter->name + " = " + Number(r.fitted_value) + " the misfit falls from " + Number(before_v) +
             " to " + Number(after_v) + over;
  Qualified(r);
}

}  // namespace dem::explain
