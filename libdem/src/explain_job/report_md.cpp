// explain's report.md: the verdict and the reasoning behind it, section by section, in plain words.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "explain_job/report.hpp"

namespace ctdic::explain_job {
namespace {

// A fitted model whose mean run scores this many times the chaos floor is said to leave a mismatch.
constexpr double kMissesBeyond = 2.0;

// " 4.41, 4.49, 4.70": misfits as the report lists them.
std::string Scores(const std::vector<double>& misfits) {
  char line[64];
  std::string listed;
  for (std::size_t k = 0; k < misfits.size(); ++k) {
    std::snprintf(line, sizeof line, "%s %.3g", k == 0 ? "" : ",", misfits[k]);
    listed += line;
  }
  return listed;
}

// The verdict and its reason, the misfit, where the time went, and what was left out.
void MdHead(const ReportContext& c, std::string& md) {
  const dem::ExplainResult& r = c.r;
  char line[512];
  md += "**Verdict: " + r.VerdictText() + "**. " + r.reason + ".\n\n";
  std::snprintf(line, sizeof line,
                "Misfit (mean squared residual, in units of the recording's uncertainty): %.3g before, %.3g after; %d "
                "measurements of the model (each simulated, rendered and correlated as the recording was).\n\n",
                r.before.chi2, r.after.chi2, r.measurements);
  md += line;
  std::snprintf(
      line, sizeof line,
      "Time: %.0f s in all; simulation %.0f s (%d runs, %d reused from the work folder), rendering %.0f s, "
      "correlation %.0f s, the recording's correlation %.0f s, finding the grains and the platen's tilt in "
      "every scan %.0f s.\n\n",
      c.seconds, c.time.simulate, c.time.simulated, c.time.reused, c.time.render, c.time.correlate,
      c.time.recording, c.time.grains);
  md += line;
  if (c.time.ranks > 1) {
    md += "The model's runs were dealt over " + std::to_string(c.time.ranks) +
          " MPI ranks, each batch of runs that did not depend on each other shared between them: each "
          "stage's time is summed over the runs and ranks, so together they come to more than the whole.\n\n";
  } else if (c.options.schedule.at_once > 1) {
    md += "Runs that did not depend on each other were measured " + std::to_string(c.options.schedule.at_once) +
          " at a time, sharing the threads: each stage's time is summed over the runs, so together they "
          "come to more than the whole.\n\n";
  }
  if (!c.scans.rotations_left_out.empty())
    md += "The grains' rotations were left out: " + c.scans.rotations_left_out + ".\n\n";
  if (!c.scans.platen_left_out.empty()) md += "The platen's tilt was left out: " + c.scans.platen_left_out + ".\n\n";
}

// Where the model misses, and what no run reached.
void MdWhere(const ReportContext& c, std::string& md) {
  const dem::ExplainResult& r = c.r;
  char line[512];
  md += "## Where\n\n| observable | region | increment | share of the misfit | worst z |\n|---|---|---|---|---|\n";
  for (std::size_t k = 0; k < std::min<std::size_t>(r.located.size(), 10); ++k) {
    const auto& s = r.located[k];
    std::snprintf(line, sizeof line, "| %s | %s | %s | %.0f %% | %+.1f |\n", s.name.c_str(), s.region.c_str(),
                  s.increment.empty() ? "-" : s.increment.c_str(), 100.0 * s.share, s.worst_z);
    md += line;
  }
  if (!r.unreached.empty()) {
    std::snprintf(
        line, sizeof line,
        "\nBeyond every run: of the %d runs this explain made (the baseline's packings, the probes, "
        "the fit and the refinement), none came within the measurement's sigma of these, at least "
        "%.3g SD (of the runs and the measurement together) from the runs' mean. ",
        r.runs_made, c.options.unreached_distance);
    md += line;
    md +=
        "What no module tried, no friction and no packing reached is either physics beyond what was tried "
        "or the recording's own chaos beyond the model's packings' scatter.\n\n"
        "| observable | region | increment | recording | the runs | their mean (SD) | distance |\n"
        "|---|---|---|---|---|---|---|\n";
    for (const dem::Unreached& u : r.unreached) {
      std::snprintf(line, sizeof line,
                    "| %s | %s | %s | %.4g ± %.2g | %.4g to %.4g | %.4g (%.2g) | %+.1f |\n",
                    u.recording.name.c_str(), u.recording.region.c_str(),
                    u.recording.increment.empty() ? "-" : u.recording.increment.c_str(), u.recording.value,
                    u.recording.sigma, u.runs_lo, u.runs_hi, u.runs_mean, u.runs_sd, u.distance);
      md += line;
    }
  }
}

// The catalogue ranked by the share of the residual each module explains at its probe.
void MdPhysics(const ReportContext& c, std::string& md) {
  const dem::ExplainResult& r = c.r;
  char line[512];
  md += "\n## Which physics\n\nThe weight is the probability-like share of each module's likelihood at its best "
        "multiple of its probe's signature, the observables taken as independent on their sigma (which holds "
        "the packings' scatter); a runner-up with at least " +
        std::to_string(static_cast<int>(100.0 * dem::kToldApart)) +
        " % of it cannot be told apart from the best.\n\n"
        "| module | explains | weight | parameter at the probe | misfit at the probe |\n|---|---|---|---|---|\n";
  for (const auto& a : r.ranked) {
    std::string with;
    for (const auto& [key, value] : a.probe_nuisance) {
      char v[96];
      std::snprintf(v, sizeof v, "%s%s = %.3g", with.empty() ? " (concealed: " : ", ", key.c_str(), value);
      with += v;
    }
    if (!with.empty()) {
      char v[64];
      std::snprintf(v, sizeof v, "; %.0f %% at the model's)", 100.0 * a.explained_at_model);
      with += v;
    }
    std::snprintf(line, sizeof line, "| %s | %.0f %% | %.2g | %s = %.3g%s | %.3g |\n", a.module.c_str(),
                  100.0 * a.explained, a.weight, a.parameter.c_str(), a.probe, with.c_str(),
                  a.misfit_at_probe.value_or(NAN));
    md += line;
  }
  for (const auto& a : r.ranked) {
    if (!a.failure.empty())
      md += "\nThe probe of " + a.module + " failed, so it explains nothing: " + a.failure + "\n";
  }
}

// The interval from the mean runs: its level and what it is made of.
void MdInterval(const dem::ExplainResult& r, std::string& md) {
  const dem::IntervalBasis& b = *r.interval_basis;
  char line[1024];
  std::snprintf(line, sizeof line,
                "Fitted %s = %.3g, interval %.3g-%.3g, meant to hold the value the recording's physics has "
                "with probability %.0f %% (one standard deviation either side, widened %.2f times for the %.3g "
                "degrees of freedom the packings' scatter is known to); on manufactured recordings it does "
                "about that often. It is from the mean runs the "
                "refinement ended with: the scatter between packings (the recording's specimen is one, the "
                "mean run %d of them; %.0f %% of the variance), the measurement's own noise, the ordinary "
                "parameters fitted alongside, and the linear step still left to the mean runs' best.",
                r.fitted_parameter.c_str(), r.fitted_value, r.fitted_interval->lo, r.fitted_interval->hi,
                100.0 * dem::kIntervalLevel, b.widening, b.dof, r.realisations, 100.0 * b.packing_share);
  md += line;
  if (b.excess > 1.0) {
    std::snprintf(line, sizeof line,
                  " The fitted model's mean run still scores %.3g times what the recording's own physics "
                  "would (the chaos floor), so the interval is %.2f times wider again.",
                  b.excess, std::sqrt(b.excess));
    md += line;
  }
  if (b.excess >= kMissesBeyond) {
    md += " **A mismatch is left that the fitted module does not explain**: a value fitted to a model that "
          "still misses the recording may be off by more than its interval says.";
  }
  md += "\n\n";
}

// "a", "a and b", "a, b and c".
std::string Listed(const std::vector<std::string>& names) {
  std::string out;
  for (std::size_t k = 0; k < names.size(); ++k) {
    out += (k == 0 ? "" : k + 1 == names.size() ? " and " : ", ") + names[k];
  }
  return out;
}

// How the fitted module and each ordinary parameter trade off, in words.
void MdTradeOffs(const ReportContext& c, std::string& md) {
  const dem::ExplainResult& r = c.r;
  char line[1024];
  for (const dem::FitTradeOff& t : r.trade_offs) {
    const std::string apart = t.separating.empty() ? "none of the recording's observables" : Listed(t.separating);
    if (std::abs(t.correlation) >= dem::kStrongTradeOff) {
      std::snprintf(line, sizeof line,
                    "**%s trades off against %s** (correlation %.2f along the misfit's valley): the data fix "
                    "%s (standard deviation %.3g), not %s alone (%.3g). A different %s with %s moved to match "
                    "fits almost as well; the interval above is that of %s with %s fitted alongside, and is "
                    "wide for it. What tells the two apart here is %s; a recording with more of it, or the "
                    "friction measured on its own (a shear test of the soil without the module's effect), "
                    "would separate them.\n\n",
                    r.fitted_parameter.c_str(), t.nuisance.c_str(), t.correlation,
                    dem::TradeOffText(r.fitted_parameter, t).c_str(), t.combination_sd, r.fitted_parameter.c_str(),
                    t.value_sd, r.fitted_parameter.c_str(), t.nuisance.c_str(), r.fitted_parameter.c_str(),
                    t.nuisance.c_str(), apart.c_str());
    } else {
      std::snprintf(line, sizeof line,
                    "%s and %s are fitted together with a correlation of %.2f: the data tell them apart, "
                    "most of all through %s.\n\n",
                    r.fitted_parameter.c_str(), t.nuisance.c_str(), t.correlation, apart.c_str());
    }
    md += line;
  }
}

// The fit's path, the fitted value and its interval, how it was estimated.
void MdFit(const ReportContext& c, std::string& md) {
  const dem::ExplainResult& r = c.r;
  char line[1024];
  if (!r.fitted_module.empty()) {
    md += "\n## Fit\n\n" + r.fitted_module + "." + r.fitted_parameter + ":";
    for (const auto& p : r.fit_path) {
      std::string with;
      for (const auto& [k, v] : p.run_with) {
        std::snprintf(line, sizeof line, ", run with %s = %.3g", k.c_str(), v);
        with += line;
      }
      std::string role = p.role == dem::FitRole::kFit     ? ""
                         : p.role == dem::FitRole::kAgain ? "measured again, "
                                                          : std::string(dem::ToString(p.role)) + ", ";
      std::snprintf(line, sizeof line, " %.3g (%smisfit %.3g%s; %.3g with the friction refitted);", p.value,
                    role.c_str(), p.chi2, with.c_str(), p.profiled);
      md += line;
    }
    md += "\n\n";
    if (r.fitted_interval && r.interval_basis) {
      MdInterval(r, md);
    } else if (r.fitted_interval) {
      std::snprintf(
          line, sizeof line,
          "Fitted %s = %.3g, interval %.3g-%.3g: one standard deviation either side of where the "
          "misfit's minimum lies on the fit's runs, as the scatter between packings and the chaos of "
          "each run's misfit move it. The mean runs did not give an interval of their own, and this one "
          "is not calibrated: read it as a rough guide.\n\n",
          r.fitted_parameter.c_str(), r.fitted_value, r.fitted_interval->lo, r.fitted_interval->hi);
    } else {
      std::snprintf(
          line, sizeof line,
          "Fitted %s = %.3g: the runs do not bracket the minimum (or the model ran on one packing), so "
          "there is no interval.\n\n",
          r.fitted_parameter.c_str(), r.fitted_value);
    }
    md += line;
    if (r.estimate_runs > 0) {
      std::snprintf(line, sizeof line,
                    "The fit's estimate is the regression's on %d of its runs: each observable's residual "
                    "fitted by a line in %s, and the value that brings them nearest zero, so that an "
                    "observable counts as far as it moves with the module",
                    r.estimate_runs, r.fitted_parameter.c_str());
      md += line;
      if (r.vertex_value) {
        std::snprintf(line, sizeof line,
                      " (the parabola through the best run's misfit and its neighbours' "
                      "has its vertex at %.3g)",
                      *r.vertex_value);
        md += line;
      }
      md += ".\n\n";
    }
    if (r.poorly_determined) {
      std::snprintf(
          line, sizeof line,
          "**The value is poorly determined**: the fit gains less than three times the scatter of a "
          "single run's misfit between the model's packings (%.3g), so the runs cannot place the "
          "minimum; the interval is at least the values whose misfit lies within that of it.\n\n",
          std::max(r.misfit_scatter, r.fitted_scatter));
      md += line;
    }
    MdTradeOffs(c, md);
    md += "The fitted run: " + r.after_label + ".\n";
  }
}

// Against the answer, when one was given.
void MdAnswer(const ReportContext& c, std::string& md) {
  const dem::ExplainResult& r = c.r;
  char line[512];
  if (c.answer.is_object()) {
    const nlohmann::json& a = c.answer;
    md += "\n## Against the answer (" + c.job.answer + ")\n\nHidden: " + a["hidden"].dump() + "; expected verdict " +
          a["expected"].get<std::string>() + "; ";
    if (a.contains("fitted_value")) {
      std::snprintf(line, sizeof line, "fitted %.4g against %.4g (%+.1f %%); ", a["fitted_value"].get<double>(),
                    a["hidden_value"].get<double>(), 100.0 * a["error"].get<double>());
      md += line;
    }
    std::snprintf(line, sizeof line, "misfit after / before %.2f; **%s**.\n", a["misfit_ratio"].get<double>(),
                  a["pass"].get<bool>() ? "pass" : "fail");
    md += line;
    if (a["misfit_of_answer"].is_number()) {
      std::snprintf(line, sizeof line,
                    "\nThe answer itself (the hidden physics and the friction that hid it, on the model's "
                    "packing) scores %.3g, against %.3g before and %.3g after the fit.\n",
                    a["misfit_of_answer"].get<double>(), r.before.chi2, r.after.chi2);
      md += line;
    }
    if (a["mean_run_misfit_of_answer"].is_number()) {
      std::snprintf(line, sizeof line,
                    "On the baseline's %d packings its mean run scores %.3g, against the model's %.3g",
                    r.realisations, a["mean_run_misfit_of_answer"].get<double>(), r.baseline_ensemble.value_or(NAN));
      md += line;
      if (r.ensemble_after) {
        std::snprintf(line, sizeof line, " and the fitted model's %.3g (the verdict's comparison)",
                      *r.ensemble_after);
        md += line;
      }
      md += ".\n";
    }
  }
}

// The residuals before and after the fit, by observable.
void MdBeforeAfter(const ReportContext& c, std::string& md) {
  const dem::ExplainResult& r = c.r;
  char line[512];
  md +=
      "\n## Before and after, by observable\n\nRMS z (residual over uncertainty) of the model as configured\n"
      "and of the fitted run (" +
      (r.after_label == "baseline" ? std::string("nothing fitted") : r.after_label) +
      "); within the uncertainty below 1.\n\n| observable | count | before | after |\n|---|---|---|---|\n";
  for (const ResidualGroup& g : ResidualGroups(r.before, r.after)) {
    std::snprintf(line, sizeof line, "| %s | %d | %.2f | %.2f |\n", g.label.c_str(), g.n_before, g.before,
                  g.after);
    md += line;
  }
}

// The packing, when the model starts from the recording's grains.
void MdPacking(const ReportContext& c, std::string& md) {
  char line[512];
  if (c.recording.grains) {
    std::snprintf(
        line, sizeof line,
        "\n## Packing\n\nThe model starts from the recording's own grains: %zu clumps found in scan %s "
        "(`grains.csv`; %lld sphere centres left unpaired; their volume %.0f mm3 against %.0f mm3 of "
        "solid in the soil's space). Each of its packings moves them by %.3g mm (SD per axis), for what "
        "their positions are known to.\n",
        c.recording.grains->clumps.size(), c.recording.experiment.scans[0].name.c_str(), static_cast<long long>(c.recording.grains->unpaired),
        c.recording.grains->clumps_mm3, c.recording.grains->solid_mm3, c.jitter_mm);
    md += line;
  }
}

// The uncertainty: the model's scatter between packings in every observable's sigma.
void MdUncertainty(const ReportContext& c, std::string& md) {
  const dem::ExplainResult& r = c.r;
  char line[512];
  md += "\n## Uncertainty\n\nThe model's own scatter between " + std::to_string(r.realisations) +
        " packings is part of every observable's uncertainty (sigma^2 = measurement^2 + 2 scatter^2). An "
        "observable's mismatch is significant alone when its sum of z^2 lies beyond the last column, drawn "
        "for a scatter estimated from that many packings.\n\n"
        "| observable | count | measurement (RMS) | model between packings (RMS) | sum of z^2 before | "
        "significant alone beyond |\n|---|---|---|---|---|---|\n";
  std::map<std::string, double> z2_before;
  for (const dem::MisfitTerm& t : r.before.terms) z2_before[t.recording.name] += t.z * t.z;
  for (const dem::Spread& s : r.spread) {
    std::snprintf(line, sizeof line, "| %s | %d | %.3g | %.3g | %.3g | %.3g |\n", s.name.c_str(),
                  s.observables, s.measurement, s.realisation, z2_before[s.name], s.quantile);
    md += line;
  }
  if (r.baseline_misfits.size() > 1) {
    md += "\nThe model on each of its packings scores" + Scores(r.baseline_misfits) +
          " against the recording: a single run's misfit is this uncertain.\n";
  }
}

// The fitted model on the baseline's packings, the ensemble means the verdict compares, and each
// refinement step.
void MdEnsembles(const ReportContext& c, std::string& md) {
  const dem::ExplainResult& r = c.r;
  char line[512];
  if (r.fitted_misfits.size() > 1) {
    md += "The fitted model on the same packings scores" + Scores(r.fitted_misfits);
    std::snprintf(line, sizeof line,
                  ": a mean of %.3g against the model's %.3g (standard deviation %.3g, against the model's "
                  "%.3g). ",
                  r.misfit_after_mean, r.misfit_before_mean, r.fitted_scatter, r.misfit_scatter);
    md += line;
    if (r.ensemble_before) {
      std::snprintf(
          line, sizeof line,
          "The verdict compares the mean runs (each observable's mean over the packings), on the "
          "baseline's scatter: the fitted model's scores %.3g against the model's %.3g, a gain of %.0f "
          "%%.\n",
          *r.ensemble_after, *r.ensemble_before, 100.0 * r.explained_by_fit);
      md += line;
      double compared = r.unrefined_ensemble.value_or(NAN);  // the model each step stepped from
      for (std::size_t s = 0; s < r.refinement.size(); ++s) {
        const dem::RefinementTry& t = r.refinement[s];
        if (t.kind == dem::StepKind::kCompass) {
          std::snprintf(line, sizeof line,
                        "A compass step on the mean runs (a step of %.2g in the fit's space) put %s at %.4g",
                        t.sd, r.fitted_parameter.c_str(), t.value);
        } else if (t.kind == dem::StepKind::kNuisanceCompass) {
          std::snprintf(line, sizeof line,
                        "A compass step of the ordinary parameters on the mean runs (%.2g of a step) left %s "
                        "at %.4g",
                        t.sd, r.fitted_parameter.c_str(), t.value);
        } else if (t.kind == dem::StepKind::kThroughEnsembles) {
          std::snprintf(
              line, sizeof line,
              "A Gauss-Newton step on the Jacobian fitted through the refinement's mean runs put %s "
              "at %.4g (standard deviation %.2g)",
              r.fitted_parameter.c_str(), t.value, t.sd);
        } else {
          std::snprintf(line, sizeof line,
                        "%s Gauss-Newton step on the mean runs' residuals put %s at %.4g (standard deviation "
                        "%.2g)",
                        s == 0 ? "A" : "A further", r.fitted_parameter.c_str(), t.value, t.sd);
        }
        md += line;
        for (const auto& [key, value] : t.nuisance) {
          std::snprintf(line, sizeof line, ", %s at %.4g", key.c_str(), value);
          md += line;
        }
        if (t.ensemble) {
          if (t.margin > 0.0) {
            std::snprintf(line, sizeof line,
                          "; the model run there scored %.3g as a mean run, against %.3g for the model it "
                          "stepped from (%.2g lower needed; two mean runs' difference has a standard "
                          "deviation of %.2g there): %s.\n",
                          *t.ensemble, compared, t.margin, t.difference_sd.value_or(NAN),
                          t.kept ? "lower by more, so it is kept" : "not so much lower, so it is not kept");
          } else {
            std::snprintf(line, sizeof line,
                          "; the model run there scored %.3g as a mean run, against %.3g for the model it "
                          "stepped from: %s.\n",
                          *t.ensemble, compared,
                          t.kept ? "lower, so it is kept" : "not lower, so it is not kept");
          }
          if (t.kept) compared = *t.ensemble;
          std::string sentence = line;
          if (t.profiled) {
            sentence.erase(sentence.size() - 2);  // ".\n": the sentence goes on
            sentence += "; with the ordinary parameters refitted about it (linearly), at";
            for (const auto& [key, value] : t.refitted) {
              std::snprintf(line, sizeof line, " %s %.4g", key.c_str(), value);
              sentence += line;
            }
            std::snprintf(line, sizeof line, ", its mean run would score %.3g.\n", *t.profiled);
            sentence += line;
          }
          md += sentence;
        } else {
          const bool ran = t.not_run == dem::NotRun::kRunFailed;  // ran, but not on every packing
          std::snprintf(line, sizeof line,
                        ran ? ", but %s: it is not kept.\n" : ", %s, so the model was not run there.\n",
                        t.not_run ? dem::ToString(*t.not_run) : "");
          md += line;
        }
      }
      if (r.nuisance_ensemble && r.beyond_nuisance) {
        std::snprintf(line, sizeof line,
                      "The grains' friction alone would take the model's mean run to %.3g (its linear "
                      "prediction), and a model with the recording's own physics would be expected to score "
                      "%.3g (the measurement and the packings' chaos alone): the fit removes %.0f %% of what "
                      "the friction alone leaves above that floor.\n",
                      *r.nuisance_ensemble, r.chaos_floor.value_or(NAN), 100.0 * *r.beyond_nuisance);
        md += line;
      }
    } else {
      md += "\n";
    }
  }
}

// What the grains' friction alone explains.
void MdNuisance(const ReportContext& c, std::string& md) {
  const dem::ExplainResult& r = c.r;
  char line[512];
  if (!r.nuisance_alone.empty()) {
    std::snprintf(
        line, sizeof line,
        "\nThe grains' friction (probed %.3g° up on each of the %d packings) alone explains %.0f %% of the "
        "residual (linear prediction).\n",
        c.options.nuisance.front().step, r.realisations, 100.0 * r.nuisance_explained);
    md += line;
  }
}

}  // namespace

std::string ReportMarkdown(const ReportContext& c) {
  std::string md = "# Explain: " + c.job.model + " against " + c.recording.experiment_path + "\n\n";
  for (const auto& section : {MdHead, MdWhere, MdPhysics, MdFit, MdAnswer, MdBeforeAfter, MdPacking, MdUncertainty,
                              MdEnsembles, MdNuisance}) {
    section(c, md);
  }
  md += "\n";
  for (const std::string& f : c.figures) md += "![" + f + "](figures/" + f + ")\n\n";
  return md;
}

}  // namespace ctdic::explain_job
