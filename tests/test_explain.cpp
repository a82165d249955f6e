// The explain loop's reasoning on a manufactured measurement, with what makes a DEM recording hard:
// every module of the catalogue moves 40 observables (four names) by its own pattern times a monotone
// function of its parameter; an ordinary parameter (a friction) moves them by another pattern; every
// packing (realisation) adds its own scatter, twice the measurement noise, and every run a little
// chaos. A recording made on another packing, with one module at a hidden value and the friction moved
// to hide part of it, must be attributed to the module, its parameter recovered within 25 % and the
// misfit more than halved; a residual outside the catalogue is "not explained"; the model itself (on
// another packing, plus noise) and a model that only has its friction wrong are "no significant
// mismatch".
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <tuple>

#include "dem/explain.hpp"
#include "dem/explain_report.hpp"
#include "dem/physics.hpp"
#include "detail/random.hpp"
#include "detail/refinement.hpp"
#include "manufactured_explain.hpp"

namespace {

using namespace ctdic_test;  // the manufactured measurement

TEST(Explain, NamesTheHiddenModuleRecoversItsParameterAndHalvesTheMisfit) {
  const auto& catalogue = dem::PhysicsCatalogue();
  for (std::size_t m = 0; m < catalogue.size(); ++m) {
    const dem::ModuleParameter& p = catalogue[m].parameters.front();
    // Hidden value: 60 % of the way from the default towards the strong end of the range (in the fit's
    // space); the friction 3 degrees lower, as if the model had been tuned to hide it.
    const auto u = [&p](double x) { return p.log_scale ? std::log(x) : x; };
    const double strong = p.grows > 0 ? p.hi : p.lo;
    const double hidden_u = u(p.value) + 0.6 * (u(strong) - u(p.value));
    const double hidden = p.log_scale ? std::exp(hidden_u) : hidden_u;
    SCOPED_TRACE(catalogue[m].name + " " + p.name + " = " + std::to_string(hidden));
    const auto recording = Observe(With(catalogue[m].name, p.name, hidden, kFriction - 3.0), 77 + m, {}, 7 + m);
    const dem::ExplainOptions options = Options();
    const dem::ExplainResult r = dem::Explain(recording, Model(), options);
    const double friction = r.fitted_nuisance.count(kFrictionKey) ? r.fitted_nuisance.at(kFrictionKey) : NAN;
    EXPECT_EQ(r.VerdictText(), catalogue[m].name) << r.reason;
    ASSERT_FALSE(r.ranked.empty());
    EXPECT_EQ(r.ranked.front().module, catalogue[m].name);
    // Every module is refined on the mean runs: a linear one off at zero on the secant from the
    // baseline, one in decades on the regression's slopes. There, a module's step within its standard
    // deviation is not taken: platen tilt's step (0.41 to 0.33, sd 0.29 in log) was kept on a mean run
    // 3.5 % lower and ended at -32 %.
    EXPECT_FALSE(r.refinement.empty());
    EXPECT_NEAR(r.fitted_value / hidden, 1.0, 0.25);
    EXPECT_FALSE(r.poorly_determined) << "the fit gains " << r.before.chi2 - r.after.chi2
                                      << ", a single run's misfit scatters by " << r.misfit_scatter;
    EXPECT_NEAR(friction, kFriction - 3.0, 1.0);
    EXPECT_LT(r.after.chi2, 0.5 * r.before.chi2);
    // The verdict's comparison: the fitted model on the baseline's 4 packings, its mean against theirs.
    ASSERT_EQ(r.fitted_misfits.size(), 4u);
    EXPECT_EQ(r.fitted_misfits.front(), r.after.chi2);
    EXPECT_LT(r.misfit_after_mean, 0.5 * r.misfit_before_mean);
    EXPECT_DOUBLE_EQ(r.explained_by_fit, 1.0 - Value(r.ensemble_after) / Value(r.ensemble_before));
    EXPECT_LT(Value(r.ensemble_after), 0.5 * Value(r.ensemble_before));
    // The baseline on 4 packings, the friction probed on each, 6 module probes, at most 5 fit runs, the
    // fitted run, the fitted model on the 3 other packings, and the refined model on all 4 per step
    // (Gauss-Newton's and the compass's).
    EXPECT_LE(r.measurements, 4 + 4 + static_cast<int>(catalogue.size()) + options.fit_evaluations + 1 + 3 +
                                  4 * (options.refinement_steps + options.compass_steps));
    EXPECT_EQ(r.realisations, 4);
  }
}

TEST(Explain, AValueTheRunsCannotPlaceIsSaidToBePoorlyDetermined) {
  // The packings scatter four times more than above, and wall friction is hidden at 0.35 (its default
  // is 0.2): the fit's gain is then a few times the scatter of a single run's misfit, as on the
  // full-size DEM model (whose three packings scored 1.69, 1.53 and 2.28 against one recording). These
  // mismatches (misfits 1.7-2.1) are not significant, by the mean or by one name alone, so the threshold
  // on the mean is lowered to 1.5 to fit them. A fit
  // whose gain is less than three times that scatter must say its value is poorly determined, and its
  // interval must hold the hidden value; one that does not say so must recover it within 25 %.
  constexpr double kWide = 4.0 * kPacking, kHidden = 0.35;
  int fitted = 0, flagged = 0;
  for (uint64_t k = 0; k < 6; ++k) {
    SCOPED_TRACE("recording " + std::to_string(k));
    const auto recording =
        Observe(With("wall_friction", "mu_w", kHidden, kFriction - 3.0), 500 + k, {}, 600 + k, kWide);
    dem::ExplainOptions options = Options();
    options.significant_chi2 = 1.5;
    const dem::ExplainResult r = dem::Explain(recording, Model(kWide), options);
    ASSERT_EQ(r.baseline_misfits.size(), 4u);
    EXPECT_GT(r.misfit_scatter, 0.0);
    if (r.fitted_module.empty()) continue;
    ++fitted;
    EXPECT_EQ(r.fitted_module, "wall_friction");
    if (r.poorly_determined) {
      ++flagged;
      ASSERT_TRUE(std::isfinite(Lo(r)));
      EXPECT_LE(Lo(r), kHidden);
      EXPECT_GE(Hi(r), kHidden);
      EXPECT_NE(r.reason.find("poorly determined"), std::string::npos) << r.reason;
    } else {
      EXPECT_NEAR(r.fitted_value / kHidden, 1.0, 0.25);
    }
  }
  EXPECT_GE(fitted, 3);
  EXPECT_GE(flagged, 1);
}

TEST(Explain, AFittedModelWhosePackingsScatterMoreIsJudgedOnTheirScatter) {
  // Wall friction makes the packings differ more (as on the full-size DEM model, whose fitted model's
  // misfits on three packings, 2.07-3.06, scattered by 0.53 against the baseline's 0.15): the
  // baseline's scatter understates a single run's near the recording. The fitted model's own scatter
  // must be reported, and a fit that gains less than three times it said to be poorly determined.
  // Such a model also biases the fit low: each run's chaos adds to its misfit, more the stronger the
  // module. Before the refinement on the mean runs, the six fits below gave 0.16-0.31 for 0.35 (mean
  // 0.25), three "not explained"; without the growth 0.32-0.37. The refinement must take most of that
  // bias away. (Its interval takes the fitted model's scatter for the recording's chaos, which is the
  // hidden model's and larger when the fit is low: it held 0.35 in 3 of 6, which is not checked.)
  constexpr double kHidden = 0.35, kGrowth = 2.0;
  int more = 0, judged_again = 0, fits = 0, kept = 0, within = 0;
  double sum = 0.0;
  for (uint64_t k = 0; k < 6; ++k) {
    SCOPED_TRACE("recording " + std::to_string(k));
    const auto recording = Observe(With("wall_friction", "mu_w", kHidden, kFriction - 3.0), 700 + k, {},
                                   800 + k, kPacking, kGrowth);
    dem::ExplainOptions options = Options();
    options.significant_chi2 = 1.5;
    const dem::ExplainResult r = dem::Explain(recording, Model(kPacking, kGrowth), options);
    if (r.fitted_misfits.size() < 2) continue;
    ++fits;
    EXPECT_EQ(r.fitted_module, "wall_friction");
    EXPECT_EQ(r.fitted_misfits.size(), 4u);
    more += r.fitted_scatter > r.misfit_scatter;
    kept += r.refined;
    within += std::abs(r.fitted_value / kHidden - 1.0) <= 0.25;
    sum += r.fitted_value;
    // Poorly determined on the fitted model's scatter: the gain is less than three times it, and the
    // reason quotes it.
    if (r.poorly_determined && r.fitted_scatter > r.misfit_scatter) {
      ++judged_again;
      char quoted[32];
      std::snprintf(quoted, sizeof quoted, "(%.3g)", r.fitted_scatter);
      EXPECT_NE(r.reason.find(quoted), std::string::npos) << r.reason;
    }
  }
  EXPECT_GE(fits, 5);
  EXPECT_GE(more, 4);
  EXPECT_GE(judged_again, 1);
  EXPECT_GE(kept, 4);
  EXPECT_GE(within, 4);
  EXPECT_NEAR(sum / fits / kHidden, 1.0, 0.15);
}

TEST(Explain, TheFrictionsSignatureIsSteadyWhenEachRunIsChaotic) {
  // Each run's chaos as large as the packings' scatter (on the full-size DEM model two runs of one
  // packing differ almost as two packings do). The friction's signature is the friction probe's
  // difference from the baseline on the same packing; from one packing it carries two runs' chaos,
  // more than the friction's step moves the observables, and every fit profiles the friction out
  // along it. Wall friction hidden at 0.2 (a weak effect), the friction 3 degrees lower to hide it, on
  // 8 recordings. With the probe on one packing the fitted friction was off by 1.33 degrees RMS (2.4 at
  // worst); probed on every packing, 0.73 (with the parabola's vertex; 0.94 with the regression, 1.04
  // with the mean runs on the baseline's sigma, where one refinement fewer is kept).
  constexpr double kHidden = 0.2;
  int named = 0, within = 0;
  double friction_error2 = 0.0;
  for (uint64_t k = 0; k < 8; ++k) {
    const auto recording = Observe(With("wall_friction", "mu_w", kHidden, kFriction - 3.0), 600 + k, {},
                                   650 + k, kPacking, 0.0, kPacking);
    const dem::ExplainResult r = dem::Explain(recording, Model(kPacking, 0.0, kPacking), Options());
    const double friction = r.fitted_nuisance.count(kFrictionKey) ? r.fitted_nuisance.at(kFrictionKey) : NAN;
    named += r.VerdictText() == "wall_friction";
    within += std::abs(r.fitted_value / kHidden - 1.0) <= 0.25;
    friction_error2 += (friction - (kFriction - 3.0)) * (friction - (kFriction - 3.0)) / 8.0;
  }
  EXPECT_GE(named, 7);
  EXPECT_GE(within, 7);
  EXPECT_LT(std::sqrt(friction_error2), 1.15);
}

TEST(Explain, TheFitsValueIsTheRegressionsOnItsRuns) {
  // The fit's estimate is the regression's on its runs (EstimateByRegression), in which an observable
  // counts as far as it moves with the module. Here wall friction moves only the first name's
  // observables, three times as much as Observe's modules do, and three observables of names of their
  // own (as the peak stress and where it is are) carry each run's chaos and nothing of the module:
  // each weighs as much as a whole name, so a single run's misfit scatters by them. Hidden at 0.5,
  // the friction 3 degrees lower, on 8 recordings: all within 6 %, 0.013 RMS (the parabola's vertex
  // does as well here, 0.014: these runs' misfits are steady enough for it; on the full-size
  // contact-creep case they were not, and the vertex was 29 % off where the regression is 1 %).
  const char* const kModule = "wall_friction";
  const dem::ModuleParameter& p = dem::FindModule(kModule)->parameters.front();
  const std::size_t m = static_cast<std::size_t>(dem::FindModule(kModule) - dem::PhysicsCatalogue().data());
  const double hidden = p.value + 0.6 * (p.hi - p.value);
  const auto observe = [&](const dem::ModelChange& c, uint64_t packing, uint64_t noise_seed) {
    std::vector<dem::Observable> out = Observe(c, packing, {}, noise_seed);
    const uint64_t chaos = Hash(c) ^ (packing * 0x2545f4914f6cdd1dull);
    for (int k = 1; k <= 3; ++k) {
      out[static_cast<std::size_t>(k)].name = "single" + std::to_string(k);
      out[static_cast<std::size_t>(k)].value += kPacking * Noise(chaos, k);
    }
    const auto it = c.modules.find(kModule);
    if (it == c.modules.end()) return out;
    const double g = Strength(p, it->second.at(p.name));
    for (int k = 0; k < kObservables; ++k) {
      out[static_cast<std::size_t>(k)].value += (k % 4 == 0 ? 1.0 : -0.5) * g * Pattern(m, k);
    }
    return out;
  };
  const dem::MeasureModel model = [&](const dem::ModelChange& c, const std::string&) {
    return observe(c, static_cast<uint64_t>(c.realisation), 0);
  };
  double error2 = 0.0, vertex_error2 = 0.0;
  int within = 0;
  for (uint64_t k = 0; k < 8; ++k) {
    const auto recording = observe(With(kModule, p.name, hidden, kFriction - 3.0), 900 + k, 950 + k);
    dem::ExplainOptions by_vertex = Options();
    by_vertex.regression_runs = 0;
    const dem::ExplainResult r = dem::Explain(recording, model, Options());
    const dem::ExplainResult v = dem::Explain(recording, model, by_vertex);
    EXPECT_EQ(r.VerdictText(), kModule) << r.reason;
    EXPECT_GE(r.estimate_runs, 3);  // the probe, the baseline and the fit's runs, at most 5
    EXPECT_LE(r.estimate_runs, 5);
    EXPECT_EQ(v.estimate_runs, 0);
    EXPECT_LE(Lo(r), r.fitted_value);
    EXPECT_GE(Hi(r), r.fitted_value);
    within += std::abs(r.fitted_value / hidden - 1.0) <= 0.25;
    error2 += std::pow(r.fitted_value - hidden, 2) / 8.0;
    vertex_error2 += std::pow(v.fitted_value - hidden, 2) / 8.0;
  }
  EXPECT_EQ(within, 8);
  EXPECT_LT(std::sqrt(error2), 0.05);
}

TEST(Explain, AModuleThatMostlyWidensTheScatterIsNotTakenForAnExplanation) {
  // Wall friction here moves the observables a fifth as much as elsewhere in this file, and makes the
  // packings differ three times more at its default. The recording has it at 0.3 and, twice as large,
  // an effect outside the catalogue. Most fits go to the range's edge (the wider scatter raises a run's
  // misfit on the baseline's sigma); where one does not, the fitted model's mean run must not come
  // nearer the recording by half, and the verdict must be "not explained". (Judged on its own, wider
  // scatter, the fitted model's single runs fell by half, 9.4 -> 3.5 on recording 3, in a trial of
  // that verdict.)
  constexpr double kGrowth = 2.0, kWeak = 0.2;
  const auto& catalogue = dem::PhysicsCatalogue();
  std::size_t wall = 0;
  while (catalogue[wall].name != "wall_friction") ++wall;
  const dem::ModuleParameter& p = catalogue[wall].parameters.front();
  const auto observe = [&](const dem::ModelChange& c, uint64_t packing, const std::vector<double>& extra,
                           uint64_t noise_seed) {
    dem::ModelChange d = c;
    double scatter = kPacking, g = 0.0;
    const auto it = d.modules.find("wall_friction");
    if (it != d.modules.end()) {
      g = Strength(p, it->second.at("mu_w"));
      scatter *= 1.0 + kGrowth * g;
      d.modules.erase(it);
    }
    std::vector<dem::Observable> o = Observe(d, packing, extra, noise_seed, scatter);
    for (int k = 0; k < kObservables; ++k) o[k].value += kWeak * 0.5 * g * Pattern(wall, k);
    return o;
  };
  const dem::MeasureModel model = [&](const dem::ModelChange& c, const std::string&) {
    return observe(c, static_cast<uint64_t>(c.realisation), {}, 0);
  };
  int fitted = 0, widened = 0;
  for (uint64_t k = 0; k < 24; ++k) {
    SCOPED_TRACE("recording " + std::to_string(k));
    std::vector<double> extra(kObservables);
    for (int i = 0; i < kObservables; ++i) extra[i] = 0.3 * std::cos(0.9 * i + static_cast<double>(k));
    dem::ModelChange hidden;
    hidden.modules["wall_friction"]["mu_w"] = 0.3;
    dem::ExplainOptions options = Options();
    options.modules = {"wall_friction"};
    options.min_attributed = 0.0;  // fitted whatever its share
    const dem::ExplainResult r = dem::Explain(observe(hidden, 900 + k, extra, 950 + k), model, options);
    EXPECT_NE(r.VerdictText(), "wall_friction") << r.reason;
    if (r.fitted_misfits.size() < 2) continue;
    ++fitted;
    widened += r.fitted_scatter > r.misfit_scatter;
    EXPECT_LT(r.explained_by_fit, 0.5);
    EXPECT_NE(r.reason.find("the mean runs over 4 packings"), std::string::npos) << r.reason;
  }
  EXPECT_GE(fitted, 3);
  EXPECT_GE(widened, 3);
}

TEST(Explain, AGivenProbeIsUsedInsideTheRange) {
  // Contact creep hidden at 0.9 ms, probed at 1.5 ms (as explain does, at half the model's pause), and
  // platen tilt at a stiffness below its range (clamped to it). (On this recording's packing the misfit
  // is nearly flat from 1.1 to 1.25 ms: the value is not what this test checks.)
  const auto recording = Observe(With("pause_relaxation", "tau_ms", 0.9, kFriction - 3.0), 31, {}, 5);
  dem::ExplainOptions options = Options();
  options.probes["pause_relaxation"] = 1.5;
  options.probes["platen_tilt"] = 1e-6;
  const dem::ExplainResult r = dem::Explain(recording, Model(), options);
  for (const dem::Attribution& a : r.ranked) {
    if (a.module == "pause_relaxation") {
      EXPECT_DOUBLE_EQ(a.probe, 1.5);
    } else if (a.module == "platen_tilt") {
      EXPECT_DOUBLE_EQ(a.probe, 0.1);  // the range's low end
    }
  }
  EXPECT_EQ(r.VerdictText(), "pause_relaxation") << r.reason;
}

TEST(Explain, TheModelsScatterBetweenPackingsIsInTheUncertainty) {
  const dem::ExplainResult r = dem::Explain(Observe({}, 99, {}, 11), Model(), Options());
  ASSERT_EQ(r.spread.size(), 4u);
  for (const dem::Spread& s : r.spread) {
    EXPECT_NEAR(s.measurement, kSigma, 1e-12) << s.name;
    EXPECT_NEAR(s.realisation, kPacking, 0.6 * kPacking) << s.name;  // from 4 packings, pooled over 10
  }
  for (const dem::Observable& o : r.recording) EXPECT_GT(o.sigma, 1.5 * kSigma);
}

// A residual orthogonal to every module's pattern and the friction's (Gram-Schmidt against all seven).
std::vector<double> OutsideTheCatalogue() {
  const auto& catalogue = dem::PhysicsCatalogue();
  std::vector<std::vector<double>> basis;
  for (std::size_t m = 0; m <= catalogue.size(); ++m) {
    std::vector<double> b(kObservables);
    for (int k = 0; k < kObservables; ++k) b[k] = m < catalogue.size() ? Pattern(m, k) : FrictionPattern(k);
    for (const auto& q : basis) {
      double d = 0.0;
      for (int k = 0; k < kObservables; ++k) d += b[k] * q[k];
      for (int k = 0; k < kObservables; ++k) b[k] -= d * q[k];
    }
    double n = 0.0;
    for (double x : b) n += x * x;
    for (double& x : b) x /= std::sqrt(n);
    basis.push_back(b);
  }
  std::vector<double> extra(kObservables);
  for (int k = 0; k < kObservables; ++k) extra[k] = (k % 3 == 0 ? 1.0 : -0.5) + 0.02 * k;
  for (const auto& q : basis) {
    double d = 0.0;
    for (int k = 0; k < kObservables; ++k) d += extra[k] * q[k];
    for (int k = 0; k < kObservables; ++k) extra[k] -= d * q[k];
  }
  return extra;
}

TEST(Explain, SaysNotExplainedWhenTheResidualIsOutsideTheCatalogue) {
  const std::vector<double> extra = OutsideTheCatalogue();
  const dem::ExplainResult r = dem::Explain(Observe({}, 55, extra, 3), Model(), Options());
  EXPECT_EQ(r.VerdictText(), "not explained by the catalogue") << r.reason;
  EXPECT_GT(r.before.chi2, 10.0);
  EXPECT_LT(r.ranked.front().explained, 0.3);
  EXPECT_GT(r.after.chi2, 0.5 * r.before.chi2);  // whatever was fitted removed little
}

TEST(Explain, SaysWhichObservablesNoRunReached) {
  // Six runs about zero: a recording far beyond them all is reported, with its distance in SDs of the
  // runs and the measurement together; one just beyond their range by less than its sigma is not, nor
  // is one that fewer than five runs have.
  const auto observable = [](const std::string& region, double value) {
    return dem::Observable{"oa", region, "", "", 0.0, value, 0.05};
  };
  const std::vector<double> values = {0.0, 0.1, -0.1, 0.05, -0.05, 0.02};
  std::vector<std::vector<dem::Observable>> runs;
  for (std::size_t k = 0; k < values.size(); ++k) {
    runs.push_back({observable("far", values[k]), observable("near", values[k])});
    if (k < 4) runs.back().push_back(observable("few", values[k]));
  }
  const std::vector<dem::Unreached> u = dem::UnreachedObservables(
      {observable("far", 1.0), observable("near", 0.14), observable("few", 5.0)}, runs, 4.0);
  ASSERT_EQ(u.size(), 1u);
  EXPECT_EQ(u[0].recording.region, "far");
  EXPECT_EQ(u[0].runs, 6);
  EXPECT_DOUBLE_EQ(u[0].runs_lo, -0.1);
  EXPECT_DOUBLE_EQ(u[0].runs_hi, 0.1);
  const double mean = 0.02 / 6.0;
  double ss = 0.0;
  for (double v : values) ss += (v - mean) * (v - mean);
  EXPECT_NEAR(u[0].distance, (1.0 - mean) / std::sqrt(ss / 5.0 + 0.05 * 0.05), 1e-12);
  // In the loop: wall friction hidden, and one observable moved by twelve times the packings' scatter,
  // where no module and no friction moves it: that one, and only that one, is beyond every run.
  std::vector<double> extra(kObservables, 0.0);
  extra[13] = 12.0 * kPacking;
  const dem::ExplainResult r = dem::Explain(
      Observe(With("wall_friction", "mu_w", 0.35, kFriction - 3.0), 61, extra, 62), Model(), Options());
  // Every run counted once: at most the measurements (a run asked for again is measured again).
  EXPECT_LE(r.runs_made, r.measurements);
  EXPECT_GE(r.runs_made, 20);
  ASSERT_EQ(r.unreached.size(), 1u);
  EXPECT_EQ(r.unreached[0].recording.region, "r13");
  EXPECT_GT(r.unreached[0].distance, 4.0);
  EXPECT_NE(r.reason.find("beyond every one of the " + std::to_string(r.runs_made) + " runs: ob r13 ("),
            std::string::npos)
      << r.reason;
  // Without it, nothing is.
  const dem::ExplainResult plain = dem::Explain(
      Observe(With("wall_friction", "mu_w", 0.35, kFriction - 3.0), 61, {}, 62), Model(), Options());
  EXPECT_EQ(plain.VerdictText(), "wall_friction") << plain.reason;
  EXPECT_TRUE(plain.unreached.empty()) << plain.unreached.front().recording.region;
}

TEST(Explain, AnEffectBeyondTheRangeIsNotExplained) {
  // Wall friction far beyond its plausible range (mu_w = 2.5 would be 3.6 times the top of 0.7): the
  // fit stops at the range's end, which the verdict refuses. The refinement's Gauss-Newton step, taken
  // from there, ends at the edge too and is not run; the compass step into the range (0.4 of the value
  // down, to 0.42) scores worse on the mean runs and is not kept.
  const dem::ExplainResult r =
      dem::Explain(Observe(With("wall_friction", "mu_w", 2.5, kFriction), 5, {}, 5), Model(), Options());
  EXPECT_EQ(r.ranked.front().module, "wall_friction");
  EXPECT_EQ(r.VerdictText(), "not explained by the catalogue") << r.reason;
  EXPECT_NE(r.reason.find("edge of its plausible range"), std::string::npos) << r.reason;
  ASSERT_EQ(r.refinement.size(), 4u);
  EXPECT_DOUBLE_EQ(r.refinement[0].value, 0.7);
  EXPECT_EQ(NotRunText(r.refinement[0]), "at the edge of the range");
  EXPECT_TRUE(std::isnan(Value(r.refinement[0].ensemble)));
  EXPECT_EQ(std::string(dem::ToString(r.refinement[1].kind)), "compass");
  EXPECT_NEAR(r.refinement[1].value, 0.42, 1e-9);
  EXPECT_TRUE(NotRunText(r.refinement[1]).empty());
  EXPECT_GT(Value(r.refinement[1].ensemble), Value(r.ensemble_after));
  EXPECT_FALSE(r.refinement[1].kept);
  // The friction stepped at the edge's value, then the step through the mean runs, beyond the range.
  EXPECT_EQ(std::string(dem::ToString(r.refinement[2].kind)), "ordinary compass");
  EXPECT_DOUBLE_EQ(r.refinement[2].value, 0.7);
  EXPECT_TRUE(std::isfinite(Value(r.refinement[2].ensemble)));
  EXPECT_EQ(std::string(dem::ToString(r.refinement[3].kind)), "through the mean runs");
  EXPECT_EQ(NotRunText(r.refinement[3]), "at the edge of the range");
  EXPECT_FALSE(r.refined);
}

TEST(Explain, AProbeThatFailsIsReportedAndTheOthersStillCount) {
  // Hertz compliance goes unstable in this model: it is reported, and wall friction is still found.
  const dem::MeasureModel model = [](const dem::ModelChange& c, const std::string&) {
    if (c.modules.count("hertz_compliance")) throw std::runtime_error("consolidation: unstable");
    return Observe(c, static_cast<uint64_t>(c.realisation));
  };
  const dem::ExplainResult r =
      dem::Explain(Observe(With("wall_friction", "mu_w", 0.4, kFriction), 9, {}, 9), model, Options());
  EXPECT_EQ(r.VerdictText(), "wall_friction") << r.reason;
  bool reported = false;
  for (const auto& a : r.ranked) {
    if (a.module == "hertz_compliance") reported = a.failure.find("unstable") != std::string::npos && a.explained == 0.0;
  }
  EXPECT_TRUE(reported);
}

TEST(Explain, TheModelItselfIsNoSignificantMismatch) {
  // Another packing of the same model, measured with noise: its scatter is in the uncertainty.
  const dem::ExplainResult r = dem::Explain(Observe({}, 11, {}, 11), Model(), Options());
  EXPECT_EQ(r.VerdictText(), "no significant mismatch") << r.reason;
  EXPECT_LT(r.before.chi2, 2.0);
  EXPECT_EQ(r.measurements, 4);
  // Without the model's spread the same recording is a mismatch of many sigma.
  dem::ExplainOptions blind = Options();
  blind.realisations = 1;
  EXPECT_GT(dem::Explain(Observe({}, 11, {}, 11), Model(), blind).before.chi2, 4.0);
}

TEST(Explain, OneNamesMismatchAloneRaisesFalseAlarmsAtTheTestsLevel) {
  // Packings of the model itself, against the model's three: the scatter in each sigma is estimated
  // from three packings (two degrees of freedom), so z's tails are far heavier than a normal's. The
  // per-name test alone (the mean's threshold set out of reach) must flag at most its level, 1 %, where
  // chi^2's quantile flags several packings of the model itself.
  dem::ExplainOptions options = Options();
  options.realisations = 3;
  options.nuisance.clear();
  options.significant_chi2 = 1e9;
  options.fit_evaluations = 1;
  int alarms = 0, beyond_chi2 = 0;
  dem::ExplainResult last;
  for (uint64_t k = 0; k < 60; ++k) {
    const dem::ExplainResult r = dem::Explain(Observe({}, 2000 + k, {}, 3000 + k), Model(), options);
    last = r;
    alarms += r.VerdictText() != "no significant mismatch";
    std::map<std::string, double> z2;
    for (const dem::MisfitTerm& t : r.before.terms) z2[t.recording.name] += t.z * t.z;
    double worst = 0.0;
    for (const auto& [name, sum] : z2) worst = std::max(worst, sum);
    beyond_chi2 += worst > 27.2;
    // Past chi^2's quantile only: the reason says that more packings would tell.
    EXPECT_EQ(r.reason.find("more packings of the baseline would tell") != std::string::npos,
              worst > 27.2 && r.VerdictText() == "no significant mismatch")
        << r.reason;
    for (const dem::Spread& g : r.spread) {
      EXPECT_GT(g.quantile, 27.2) << g.name;  // never below chi^2's
      EXPECT_LT(g.quantile, 100.0) << g.name;
    }
  }
  EXPECT_LE(alarms, 2);
  EXPECT_GE(beyond_chi2, 3);  // the old threshold's false alarms, which this test guards against
}

TEST(Explain, AModelThatOnlyHasItsFrictionWrongIsNoMissingPhysics) {
  dem::ModelChange c;
  c.settings[kFrictionKey] = kFriction + 8.0;
  const dem::ExplainResult r = dem::Explain(Observe(c, 13, {}, 13), Model(), Options());
  EXPECT_GT(r.before.chi2, 4.0);
  EXPECT_EQ(r.VerdictText(), "no significant mismatch") << r.reason;
  EXPECT_NEAR(r.nuisance_alone.at(kFrictionKey), kFriction + 8.0, 1.0);
  // The verdict rests on a run with the friction refitted, not on the linear prediction alone.
  EXPECT_LT(r.after.chi2, 2.0);
  EXPECT_DOUBLE_EQ(Value(r.nuisance_alone_misfit), r.after.chi2);
  EXPECT_EQ(r.after_label.rfind("ordinary ", 0), 0u) << r.after_label;
}

TEST(Explain, AFrictionThatOnlyLooksRightInTheLinearPredictionIsNotTakenForIt) {
  // The model's friction acts linearly up to its probe's 2 degrees and not at all beyond: the recording
  // (the friction 8 degrees up, on the linear law) looks explained by the friction in the linear
  // prediction, but the run with the friction refitted is still far off. That is no "no significant
  // mismatch"; nothing in the catalogue explains it either.
  const dem::MeasureModel saturating = [](const dem::ModelChange& c, const std::string&) {
    dem::ModelChange d = c;
    const auto f = d.settings.find(kFrictionKey);
    if (f != d.settings.end()) f->second = std::min(f->second, kFriction + 2.0);
    return Observe(d, static_cast<uint64_t>(c.realisation));
  };
  dem::ModelChange c;
  c.settings[kFrictionKey] = kFriction + 8.0;
  const dem::ExplainResult r = dem::Explain(Observe(c, 13, {}, 13), saturating, Options());
  EXPECT_NEAR(r.nuisance_alone.at(kFrictionKey), kFriction + 8.0, 1.0);
  EXPECT_GT(Value(r.nuisance_alone_misfit), 3.0);
  EXPECT_EQ(r.VerdictText(), "not explained by the catalogue") << r.reason;
}

TEST(Explain, AModuleWhoseFitGainsWhatTheFrictionAloneWouldIsNotNamed) {
  // The full-size stiffness control's situation: an effect outside the catalogue, hidden by a friction
  // far off (8 degrees), that a module's pattern resembles in part. The friction alone would remove
  // most of the mismatch; the module's fit, the friction refitted with it, halves the misfit too, but
  // only by the friction's work. Not named: it removes too little of what the friction alone leaves.
  const auto& catalogue = dem::PhysicsCatalogue();
  std::vector<double> outside = OutsideTheCatalogue();
  double norm = 0.0;
  for (double x : outside) norm += x * x;
  for (double& x : outside) x /= std::sqrt(norm);
  dem::ModelChange hidden;
  hidden.settings[kFrictionKey] = kFriction + 8.0;
  int named_without = 0, refused = 0, cases = 0;
  for (uint64_t seed : {55u, 56u, 57u, 58u}) {
    std::vector<double> extra(kObservables);
    for (int k = 0; k < kObservables; ++k) extra[k] = 1.6 * outside[k] + 0.17 * Pattern(0, k);
    const auto recording = Observe(hidden, seed, extra, seed + 100);
    const dem::ExplainResult r = dem::Explain(recording, Model(), Options());
    dem::ExplainOptions without = Options();
    without.min_beyond_nuisance = 0.0;
    const dem::ExplainResult w = dem::Explain(recording, Model(), without);
    ++cases;
    refused += r.VerdictText() == "not explained by the catalogue";
    named_without += w.VerdictText() == catalogue[0].name;
  }
  EXPECT_EQ(refused, cases);
  // Without the rule the module would be named (on one of these recordings it explains 9 % at its probe,
  // too little to be fitted at all): the rule is what decides.
  EXPECT_GE(named_without, cases - 1);
}

TEST(Explain, AModuleThatTradesOffAgainstTheFrictionIsProbedAgainConcealed) {
  // Rolling resistance's situation at full size: the module raises the stress as the friction does,
  // and with it on the friction counts for more, in a pattern of its own (here `Q`). The recording hid
  // it (at 1.6 times the probe's strength) by a friction 8 degrees lower, so its residual holds that
  // pattern, which the probe at the model's friction lacks: there the module's share is small. Probed
  // again where its first probe puts the friction, it explains most of the residual, and is named and
  // fitted; a module that pulls the friction little (the others) is not probed again. (Here the other
  // modules' patterns do not resemble the residual, so the module is named either way; at full size
  // three others outranked it.)
  const auto& catalogue = dem::PhysicsCatalogue();
  const dem::ModuleParameter& p = catalogue[0].parameters.front();
  const auto q = [](int k) { return std::sin(1.3 * k + 0.4); };
  // The module's terms beyond Observe's own: a friction-like rise, and the friction's extra pattern.
  const auto trading = [&](const dem::ModelChange& c, std::vector<dem::Observable> out) {
    return WithFirstModulesTerm(c, std::move(out), [&](double g, double moved, int k) {
      return 0.4 * g * FrictionPattern(k) + 0.1 * g * moved * q(k);
    });
  };
  const dem::MeasureModel model = [&](const dem::ModelChange& c, const std::string&) {
    return trading(c, Observe(c, static_cast<uint64_t>(c.realisation)));
  };
  const double hidden = p.value * 1.6;
  const dem::ModelChange truth = With(catalogue[0].name, p.name, hidden, kFriction - 8.0);
  const std::vector<dem::Observable> recording = trading(truth, Observe(truth, 91, {}, 91));
  const dem::ExplainResult r = dem::Explain(recording, model, Options());
  dem::ExplainOptions plain = Options();
  plain.conceal_pull = 1e9;
  const dem::ExplainResult w = dem::Explain(recording, model, plain);
  ASSERT_FALSE(r.ranked.empty());
  EXPECT_EQ(r.ranked.front().module, catalogue[0].name);
  EXPECT_EQ(r.VerdictText(), catalogue[0].name) << r.reason;
  EXPECT_NEAR(r.fitted_value / hidden, 1.0, 0.25);
  EXPECT_LT(Value(r.ensemble_after), 0.5 * Value(r.ensemble_before));
  ASSERT_EQ(r.ranked.front().probe_nuisance.count(kFrictionKey), 1u);
  EXPECT_LT(r.ranked.front().probe_nuisance.at(kFrictionKey), kFriction - 2.0);
  EXPECT_GT(r.ranked.front().explained, 0.8);
  EXPECT_LT(r.ranked.front().explained_at_model, 0.5);
  for (const auto& a : w.ranked) {
    if (a.module == catalogue[0].name) {
      EXPECT_DOUBLE_EQ(a.explained, r.ranked.front().explained_at_model);
    }
  }
  // Only the module that pulls the friction far is probed again.
  for (std::size_t k = 1; k < r.ranked.size(); ++k)
    EXPECT_TRUE(r.ranked[k].probe_nuisance.empty()) << r.ranked[k].module;
}

TEST(Explain, AFitPointRunFarFromItsFrictionIsMeasuredAgainWhereItsProfilePutsIt) {
  // Rolling resistance's valley at full size: with the module on, the friction counts for more the
  // stronger the module is (by 1 + 0.8 g here, g = 1 at the probe), so the friction that hides it falls
  // ever more slowly as it grows, and the module's own pattern is weak (a fifth of Observe's). The
  // fit's points are run far from their valley, which the profile on the friction's signature at the
  // model's value misjudges. Measured again where their profile puts the friction, and profiled on the
  // signature scaled by the gain the two runs show, they follow the valley.
  const auto& catalogue = dem::PhysicsCatalogue();
  const dem::ModuleParameter& p = catalogue[0].parameters.front();
  const double gain = 0.8, rise = 0.4;
  const auto valley = [&](const dem::ModelChange& c, std::vector<dem::Observable> out) {
    return WithFirstModulesTerm(c, std::move(out), [&](double g, double moved, int k) {
      return (rise * g + 0.05 * gain * g * moved) * FrictionPattern(k) - 0.8 * 0.5 * g * Pattern(0, k);
    });
  };
  const dem::MeasureModel model = [&](const dem::ModelChange& c, const std::string&) {
    return valley(c, Observe(c, static_cast<uint64_t>(c.realisation)));
  };
  const double hidden = p.value * 2.0;
  const double g = Strength(p, hidden);
  const double hiding = -rise * g / (0.05 * (1.0 + gain * g));  // the friction that cancels the rise
  const dem::ModelChange truth = With(catalogue[0].name, p.name, hidden, kFriction + hiding);
  const std::vector<dem::Observable> recording = valley(truth, Observe(truth, 91, {}, 91));
  const dem::ExplainResult r = dem::Explain(recording, model, Options());
  dem::ExplainOptions plain = Options();
  plain.recentre = 1e9;
  const dem::ExplainResult w = dem::Explain(recording, model, plain);
  int again = 0;
  for (const dem::FitPoint& f : r.fit_path) again += f.role == dem::FitRole::kAgain;
  // With the baseline's signature unscaled, the points measured again are overcorrected and the fit is
  // "not explained"; without measuring again, the fit misses by more than a quarter or does not halve
  // the misfit.
  EXPECT_EQ(r.VerdictText(), catalogue[0].name) << r.reason;
  EXPECT_NEAR(r.fitted_value / hidden, 1.0, 0.25);
  EXPECT_LT(Value(r.ensemble_after), 0.5 * Value(r.ensemble_before));
  EXPECT_GE(again, 1);
  EXPECT_TRUE(std::abs(w.fitted_value / hidden - 1.0) > 0.25 || !(Value(w.ensemble_after) < 0.5 * Value(w.ensemble_before)))
      << w.fitted_value << " " << Value(w.ensemble_after);
}

}  // namespace

TEST(MeasureRuns, KeepsTheOrderCarriesFailuresAndSharesTheThreadsBetweenTheRunsAtOnce) {
  // Five runs two at a time on two threads: two rounds of two on one thread each, the fifth alone on
  // both; a run on disk already ("kept") first and alone; a failure carried to its place.
  std::mutex m;
  std::map<std::string, int> threads;
  std::vector<std::string> order;
  int running = 0, most = 0;
  const dem::MeasureModel measure = [&](const dem::ModelChange& c, const std::string& label) {
    {
      const std::lock_guard<std::mutex> lock(m);
      threads[label] = omp_get_max_threads();
      order.push_back(label);
      most = std::max(most, ++running);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(label == "kept" ? 1 : 40));
    {
      const std::lock_guard<std::mutex> lock(m);
      --running;
    }
    if (label == "bad") throw std::runtime_error("consolidation: unstable");
    return Observe(c, static_cast<uint64_t>(c.realisation));
  };
  std::vector<dem::RunRequest> requests = dem::OnPackings({}, "baseline", {0, 1, 2});
  requests.push_back({{}, "bad"});
  requests.push_back({{}, "kept"});
  requests.push_back({With("wall_friction", "mu_w", 0.3, kFriction), "probe"});
  dem::RunSchedule schedule;
  schedule.at_once = 2;
  schedule.threads = 2;
  schedule.kept = [](const dem::RunRequest& q) { return q.label == "kept"; };
  const int caller = omp_get_max_threads();
  const std::vector<dem::RunOutcome> out = dem::MeasureRuns(measure, requests, schedule);
  ASSERT_EQ(out.size(), requests.size());
  EXPECT_EQ(requests[1].label, "baseline seed+1");
  EXPECT_EQ(requests[2].change.realisation, 2);
  for (std::size_t k = 0; k < out.size(); ++k) {
    SCOPED_TRACE(requests[k].label);
    if (requests[k].label == "bad") {
      EXPECT_TRUE(out[k].error);
      EXPECT_EQ(out[k].failure, "consolidation: unstable");
      continue;
    }
    EXPECT_FALSE(out[k].error);
    // Each outcome is its own request's.
    const auto expected = Observe(requests[k].change, static_cast<uint64_t>(requests[k].change.realisation));
    ASSERT_EQ(out[k].observables.size(), expected.size());
    EXPECT_EQ(out[k].observables[3].value, expected[3].value);
  }
  EXPECT_EQ(order.front(), "kept");
  EXPECT_EQ(threads.at("kept"), 2);
  EXPECT_EQ(most, 2);
  for (const char* label : {"baseline", "baseline seed+1", "baseline seed+2", "bad"})
    EXPECT_EQ(threads.at(label), 1) << label;
  EXPECT_EQ(threads.at("probe"), 2);
  // The caller's own setting is as it was.
  EXPECT_EQ(omp_get_max_threads(), caller);
}

TEST(Explain, RunsMeasuredSeveralAtATimeGiveTheSameExplanationAsOneByOne) {
  // The explanation does not depend on the schedule: the same runs are asked for, and each result is
  // the same to the bit. Wall friction (refined on the mean runs) and contact creep (log-scaled).
  for (const auto& [module, parameter, value] : std::vector<std::tuple<std::string, std::string, double>>{
           {"wall_friction", "mu_w", 0.35}, {"pause_relaxation", "tau_ms", 2.0}}) {
    SCOPED_TRACE(module);
    const auto recording = Observe(With(module, parameter, value, kFriction - 2.0), 31, {}, 31);
    std::mutex m;
    std::vector<std::string> asked;
    const dem::MeasureModel model = [&](const dem::ModelChange& c, const std::string& label) {
      {
        const std::lock_guard<std::mutex> lock(m);
        asked.push_back(label);
      }
      return Observe(c, static_cast<uint64_t>(c.realisation));
    };
    dem::ExplainOptions one = Options();
    const dem::ExplainResult a = dem::Explain(recording, model, one);
    std::vector<std::string> asked_one = asked;
    asked.clear();
    dem::ExplainOptions three = Options();
    three.schedule.at_once = 3;
    three.schedule.threads = 3;
    const dem::ExplainResult b = dem::Explain(recording, model, three);
    EXPECT_EQ(a.VerdictText(), module) << a.reason;
    EXPECT_EQ(b.VerdictText(), a.VerdictText());
    EXPECT_EQ(b.reason, a.reason);
    EXPECT_EQ(b.fitted_value, a.fitted_value);
    EXPECT_EQ(Value(b.ensemble_after), Value(a.ensemble_after));
    EXPECT_EQ(b.measurements, a.measurements);
    ASSERT_EQ(b.ranked.size(), a.ranked.size());
    for (std::size_t k = 0; k < a.ranked.size(); ++k) EXPECT_EQ(b.ranked[k].explained, a.ranked[k].explained);
    std::sort(asked_one.begin(), asked_one.end());
    std::sort(asked.begin(), asked.end());
    EXPECT_EQ(asked, asked_one);
  }
}

// An executor as a cluster back end would be: it runs each batch in its own order (last first here),
// and counts what it was handed.
class ReversingExecutor : public dem::RunExecutor {
 public:
  std::vector<dem::RunOutcome> Run(const dem::MeasureModel& measure,
                                   const std::vector<dem::RunRequest>& requests) override {
    ++batches;
    largest = std::max(largest, requests.size());
    std::vector<dem::RunOutcome> out(requests.size());
    for (std::size_t k = requests.size(); k-- > 0;) {
      try {
        out[k].observables = measure(requests[k].change, requests[k].label);
      } catch (const std::exception& e) {
        out[k].error = std::current_exception();
        out[k].failure = e.what();
      }
    }
    return out;
  }
  int batches = 0;
  std::size_t largest = 0;
};

TEST(Explain, AnExecutorOtherThanThreadsGivesTheSameExplanation) {
  // The method hands its runs to the executor it is given: one that runs each batch in another order
  // gives the same explanation, field by field, and is handed the baseline's packings and the probes
  // together.
  const auto recording = Observe(With("wall_friction", "mu_w", 0.35, kFriction - 2.0), 31, {}, 31);
  const dem::ExplainResult a = dem::Explain(recording, Model(), Options());
  ReversingExecutor executor;
  const dem::ExplainResult b = dem::Explain(recording, Model(), Options(), executor);
  EXPECT_EQ(dem::ExplainJson(b).dump(), dem::ExplainJson(a).dump());
  // The 4 friction probes and the 6 modules' in one batch; every run was handed over.
  EXPECT_EQ(executor.largest, 4u + dem::PhysicsCatalogue().size());
  EXPECT_GT(executor.batches, 5);
  EXPECT_LE(executor.batches, b.measurements);
}

TEST(Explain, OptionsThatCannotRunAreRefusedNamingTheOption) {
  const auto recording = Observe({}, 11, {}, 11);
  std::string why;
  EXPECT_TRUE(Options().IsValid(&why)) << why;
  const auto refused = [&](const std::function<void(dem::ExplainOptions&)>& change, const std::string& named) {
    dem::ExplainOptions o = Options();
    change(o);
    std::string error;
    EXPECT_FALSE(o.IsValid(&error)) << named;
    EXPECT_NE(error.find(named), std::string::npos) << error;
    try {
      dem::Explain(recording, Model(), o);
      ADD_FAILURE() << named << ": explained";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(named), std::string::npos) << e.what();
    }
  };
  refused([](dem::ExplainOptions& o) { o.modules = {"grain_crushing"}; }, "grain_crushing");
  refused([](dem::ExplainOptions& o) { o.probes["rolling_resistance"] = NAN; }, "rolling_resistance");
  refused([](dem::ExplainOptions& o) { o.nuisance[0].step = 0.0; }, "sand.friction_deg");
  refused([](dem::ExplainOptions& o) { o.nuisance[0].value = 80.0; }, "outside its range");
  refused([](dem::ExplainOptions& o) { o.realisations = 0; }, "realisations");
  refused([](dem::ExplainOptions& o) { o.min_explained = 1.5; }, "min_explained");
  refused([](dem::ExplainOptions& o) { o.edge = 0.5; }, "edge");
  refused([](dem::ExplainOptions& o) { o.compass_step = 0.0; }, "compass_step");
  refused([](dem::ExplainOptions& o) { o.schedule.at_once = 0; }, "at_once");
  // A probe outside its module's range is taken at the range's end, not refused.
  dem::ExplainOptions clamped = Options();
  clamped.probes["platen_tilt"] = 1e-6;
  EXPECT_TRUE(clamped.IsValid(nullptr));
}

TEST(Explain, TheResultsWordsReadBackAsTheirValues) {
  for (dem::Verdict v : {dem::Verdict::kNoSignificantMismatch, dem::Verdict::kExplained, dem::Verdict::kNotExplained}) {
    EXPECT_EQ(dem::VerdictFromString(dem::ToString(v)), v);
  }
  for (dem::StepKind k : {dem::StepKind::kGaussNewton, dem::StepKind::kCompass, dem::StepKind::kNuisanceCompass,
                          dem::StepKind::kThroughEnsembles}) {
    EXPECT_EQ(dem::StepKindFromString(dem::ToString(k)), k);
  }
  for (dem::NotRun n : {dem::NotRun::kTooNear, dem::NotRun::kAtEdge, dem::NotRun::kWithinDeviation,
                        dem::NotRun::kRunFailed}) {
    EXPECT_EQ(dem::NotRunFromString(dem::ToString(n)), n);
  }
  for (dem::FitRole r : {dem::FitRole::kProbe, dem::FitRole::kBaseline, dem::FitRole::kFit, dem::FitRole::kAgain}) {
    EXPECT_EQ(dem::FitRoleFromString(dem::ToString(r)), r);
  }
  // explain.json's words, which results already written use.
  EXPECT_STREQ(dem::ToString(dem::Verdict::kNotExplained), "not explained by the catalogue");
  EXPECT_STREQ(dem::ToString(dem::StepKind::kThroughEnsembles), "through the mean runs");
  EXPECT_FALSE(dem::VerdictFromString("explained by the catalogue"));
  dem::ExplainResult r;
  r.verdict = dem::Verdict::kExplained;
  r.fitted_module = "wall_friction";
  EXPECT_EQ(r.VerdictText(), "wall_friction");
}

TEST(Explain, BroydensUpdatePredictsTheStepItWasGivenWithTheLeastScaledChange) {
  // A module's column of norm about 30 per unit (as rolling resistance's per unit of mu_r) and a
  // friction's of about 1 per step: after a step, the updated Jacobian predicts exactly what it did
  // (J dx = dr), and each column changes by miss * s_j^2 dx_j / sum_k s_k^2 dx_k^2 (the least change
  // with each column scaled to unit norm). A parameter that did not move keeps its column.
  const std::size_t keys = 12;
  std::vector<std::vector<double>> j(3, std::vector<double>(keys));
  for (std::size_t k = 0; k < keys; ++k) {
    j[0][k] = 30.0 * std::cos(0.7 * static_cast<double>(k));
    j[1][k] = std::sin(0.4 * static_cast<double>(k) + 0.3);
    j[2][k] = 0.5 + 0.1 * static_cast<double>(k);
  }
  const std::vector<std::vector<double>> before = j;
  const std::vector<double> dx = {0.02, -0.9, 0.0};
  std::vector<double> dr(keys);
  for (std::size_t k = 0; k < keys; ++k) dr[k] = 0.3 * std::sin(1.3 * static_cast<double>(k)) + 0.1;
  dem::detail::BroydenUpdate(&j, dx, dr);
  std::vector<double> s(3, 0.0);
  for (std::size_t c = 0; c < 3; ++c) {
    for (double v : before[c]) s[c] += v * v;
    s[c] = std::sqrt(s[c]);
  }
  const double yy = s[0] * s[0] * dx[0] * dx[0] + s[1] * s[1] * dx[1] * dx[1];
  for (std::size_t k = 0; k < keys; ++k) {
    double predicted = 0.0, miss = dr[k];
    for (std::size_t c = 0; c < 3; ++c) {
      predicted += j[c][k] * dx[c];
      miss -= before[c][k] * dx[c];
    }
    EXPECT_NEAR(predicted, dr[k], 1e-12) << k;
    for (std::size_t c = 0; c < 2; ++c) {
      EXPECT_NEAR(j[c][k] - before[c][k], miss * s[c] * s[c] * dx[c] / yy, 1e-12) << c << " " << k;
    }
    EXPECT_EQ(j[2][k], before[2][k]);
  }
  // No step, no change.
  std::vector<std::vector<double>> same = before;
  dem::detail::BroydenUpdate(&same, {0.0, 0.0, 0.0}, dr);
  EXPECT_EQ(same, before);
}

TEST(Explain, TheChaosFloorIsWhatTheRecordingsOwnPhysicsScoresOnAverage) {
  // Observables of two names, with the measurement's share of the yardstick from nothing to most: a
  // recording and three packings drawn with the recording's own physics (the same mean; the packings'
  // chaos s, the recording's own chaos s and its measurement m) score, as a mean run on sigma^2 = m^2 +
  // 2 s^2, the floor on average: within 2 % over 4,000 draws (the mean's own standard error is about
  // 0.5 %). A formula with 1/K left out (chaos alone 0.5, not 0.67) or with m counted twice is off by
  // 10 % or more.
  const int packings = 3;
  std::vector<dem::Observable> measured, yardstick;
  for (int k = 0; k < 24; ++k) {
    dem::Observable o;
    o.name = k < 8 ? "shear_stress" : "gamma_xz";
    o.region = "bin " + std::to_string(k);
    o.sigma = 0.02 * k;  // the measurement's
    measured.push_back(o);
    const double s = 0.1 + 0.01 * (k % 5);  // the packings' chaos
    o.sigma = std::sqrt(o.sigma * o.sigma + 2.0 * s * s);
    yardstick.push_back(o);
  }
  double sum = 0.0, floor = 0.0;
  const int draws = 4000;
  for (int d = 0; d < draws; ++d) {
    const uint64_t seed = 1000 + 7 * static_cast<uint64_t>(d);
    std::vector<dem::Observable> recording = yardstick;
    std::vector<std::vector<dem::Observable>> runs(packings, yardstick);
    for (std::size_t k = 0; k < yardstick.size(); ++k) {
      const double m = measured[k].sigma;
      const double s = std::sqrt(0.5 * (yardstick[k].sigma * yardstick[k].sigma - m * m));
      const int i = static_cast<int>(k);
      recording[k].value = s * Noise(seed, i) + m * Noise(seed + 1, i);
      for (int p = 0; p < packings; ++p)
        runs[static_cast<std::size_t>(p)][k].value = s * Noise(seed + 2 + p, i);
    }
    const dem::Misfit misfit = dem::CompareObservables(recording, dem::EnsembleMean(runs));
    sum += misfit.chi2;
    if (d == 0) floor = dem::detail::ChaosFloor(measured, yardstick, misfit, packings);
  }
  const double mean = sum / draws;
  EXPECT_NEAR(mean / floor, 1.0, 0.02);
  // Its limits: chaos alone (1 + 1/K) / 2, measurement alone 1.
  std::vector<dem::Observable> quiet = measured, loud = measured;
  for (auto& o : quiet) o.sigma = 0.0;
  for (auto& o : loud) o.sigma = 1.0;
  const dem::Misfit terms = dem::CompareObservables(yardstick, yardstick);
  EXPECT_NEAR(dem::detail::ChaosFloor(quiet, yardstick, terms, packings), (1.0 + 1.0 / packings) / 2.0,
              1e-12);
  EXPECT_NEAR(dem::detail::ChaosFloor(loud, loud, dem::CompareObservables(loud, loud), packings), 1.0, 1e-12);
}

TEST(Explain, CompassStepsOnTheMeanRunsMoveAStalledModuleTowardsTheHiddenValue) {
  // Each run's chaos as large as the packings' scatter. For a module whose parameter spans decades the
  // refinement's column is the regression's slopes through single chaotic runs; its Gauss-Newton step
  // is within its own standard deviation and the module is held, however far the fit is. The compass
  // steps on the mean runs (a factor 1.4 each, kept if their mean run scores lower by one standard
  // deviation of two mean runs' difference) move it. Every module hidden 60 % of the way to its strong
  // end, on 6 recordings: contact creep's values (fitted at +150 % to +308 %, as the full-size case's
  // fit stayed near its probe) come nearer, and no kept step moves a value away from the hidden one.
  // With no margin, more are kept (14), creep's come nearer still (0.571 against 1.157 without the
  // compass, 0.876 with one deviation's margin), and one moves Hertz compliance from +6 % to +48 % on a
  // mean run 0.003 lower (0.556 against 0.559). After the compass, the friction's compass step and the
  // Gauss-Newton step through the mean runs (step 7c): 5 of the latter kept, none away, and contact
  // creep's mean |log error| falls from 0.876 (the module's compass alone) to 0.701.
  const dem::MeasureModel model = Model(kPacking, 0.0, kPacking);
  double creep_before = 0.0, creep_compass = 0.0, creep_after = 0.0;
  int kept = 0, planes = 0, away = 0, reckless_away = 0, within_margin = 0;
  const auto hidden_of = [](const dem::ModuleParameter& p) {
    const auto u = [&p](double x) { return p.log_scale ? std::log(x) : x; };
    const double strong = p.grows > 0 ? p.hi : p.lo;
    const double hidden_u = u(p.value) + 0.6 * (u(strong) - u(p.value));
    return p.log_scale ? std::exp(hidden_u) : hidden_u;
  };
  // The kept compass steps of `r` that end farther from the hidden value than they started.
  const auto steps_away = [](const dem::ModuleParameter& p, const dem::ExplainResult& r, double hidden) {
    const auto u = [&p](double x) { return p.log_scale ? std::log(x) : x; };
    int n = 0;
    for (const dem::RefinementTry& t : r.refinement) {
      if (std::string(dem::ToString(t.kind)) == "gauss-newton" || !t.kept) continue;
      if (std::string(dem::ToString(t.kind)) != "through the mean runs") {
        EXPECT_GT(Value(t.difference_sd), 0.0);
      }
      if (std::abs(u(t.value) - u(hidden)) > std::abs(u(t.from) - u(hidden))) {
        ++n;
      }
    }
    return n;
  };
  for (const dem::ModuleInfo& info : dem::PhysicsCatalogue()) {
    const dem::ModuleParameter& p = info.parameters.front();
    const double hidden = hidden_of(p);
    for (uint64_t k = 0; k < 6; ++k) {
      SCOPED_TRACE(info.name + " on recording " + std::to_string(k));
      const auto recording = Observe(With(info.name, p.name, hidden, kFriction - 3.0), 700 + k, {}, 750 + k,
                                     kPacking, 0.0, kPacking);
      const dem::ExplainResult r = dem::Explain(recording, model, Options());
      for (const dem::RefinementTry& t : r.refinement) {
        planes += std::string(dem::ToString(t.kind)) == "through the mean runs" && t.kept;
        if (std::string(dem::ToString(t.kind)) != "compass") continue;
        kept += t.kept;
        // One not kept that the mean runs cannot tell from the fitted model (by one standard deviation
        // of their difference: not the interval's level, which is calibrated on its own).
        within_margin += !t.kept && Value(t.ensemble) <= Value(r.ensemble_after) + t.margin;
      }
      away += steps_away(p, r, hidden);
      EXPECT_LE(Value(r.ensemble_after), Value(r.unrefined_ensemble));
      if (info.name == "hertz_compliance") {
        dem::ExplainOptions reckless = Options();
        reckless.compass_margin = 0.0;
        reckless_away += steps_away(p, dem::Explain(recording, model, reckless), hidden);
      }
      if (info.name != "pause_relaxation") continue;
      dem::ExplainOptions without = Options();
      without.compass_steps = 0;
      const dem::ExplainResult w = dem::Explain(recording, model, without);
      dem::ExplainOptions along = Options();  // the module's compass alone
      along.compass_nuisance = 0.0;
      const dem::ExplainResult a = dem::Explain(recording, model, along);
      creep_before += std::abs(std::log(w.fitted_value / hidden)) / 6.0;
      creep_compass += std::abs(std::log(a.fitted_value / hidden)) / 6.0;
      creep_after += std::abs(std::log(r.fitted_value / hidden)) / 6.0;
    }
  }
  EXPECT_GT(within_margin, 0);
  EXPECT_GE(kept, 4);
  EXPECT_EQ(away, 0);
  EXPECT_EQ(reckless_away, 1);
  EXPECT_GE(planes, 3);
  EXPECT_LT(creep_compass, 0.85 * creep_before);
  EXPECT_LT(creep_after, 0.85 * creep_compass);
}

TEST(Explain, ACompassStepThatWouldCrossTheRangesEdgeIsShortenedInsideIt) {
  // Asperity wear hidden at 0.6 in its range of 0-0.8, each run as chaotic as the packings differ. The
  // fits end at 0.55-0.61 and their Gauss-Newton steps stall (too near); the compass's 40 % step up
  // would cross the range's top. It is shortened to twice the edge's width inside (0.752), not turned
  // the other way, and no compass step ends at an edge; none is kept, the hidden value lying below them.
  const dem::MeasureModel model = Model(kPacking, 0.0, kPacking);
  const dem::ModuleParameter& p = dem::FindModule("asperity_wear")->parameters.front();
  const dem::ExplainOptions options = Options();
  const double inside = 2.0 * options.edge * (p.hi - p.lo);
  int compass = 0, shortened = 0;
  for (uint64_t k = 0; k < 8; ++k) {
    SCOPED_TRACE("recording " + std::to_string(k));
    const auto recording = Observe(With("asperity_wear", p.name, 0.6, kFriction - 3.0), 900 + k, {}, 950 + k,
                                   kPacking, 0.0, kPacking);
    const dem::ExplainResult r = dem::Explain(recording, model, options);
    for (const dem::RefinementTry& t : r.refinement) {
      if (std::string(dem::ToString(t.kind)) != "compass" || !NotRunText(t).empty()) continue;
      ++compass;
      EXPECT_GE(t.value, p.lo + inside - 1e-12);
      EXPECT_LE(t.value, p.hi - inside + 1e-12);
      const double full = options.compass_step * t.from;
      if (t.sd < full - 1e-12) {
        ++shortened;
        EXPECT_NEAR(t.value, p.hi - inside, 1e-12);
        EXPECT_GE(t.sd, 0.5 * full);
        EXPECT_GT(t.value, t.from);
        EXPECT_FALSE(t.kept);
      }
    }
  }
  EXPECT_GT(shortened, 0);
}
