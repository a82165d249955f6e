// Explain's interval, trade-offs and weights: the covariance of a linear least-squares fit against the
// coverage it claims, on problems these tests draw (not explain's manufactured measurement); the
// trade-off's combination on a covariance given; and, on the coverage harness's recordings, intervals
// that hold the hidden value at their level and weights that name a look-alike runner-up.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "dem/explain.hpp"
#include "detail/random.hpp"
#include "explain/interval.hpp"
#include "explain_coverage.hpp"

namespace {

using dem::explain::Vector;

TEST(ExplainInterval, StudentsQuantileIsTheExactOneForTwoDegreesOfFreedom) {
  EXPECT_NEAR(dem::explain::NormalQuantile(0.8413447460685429), 1.0, 1e-8);
  EXPECT_NEAR(dem::explain::NormalQuantile(0.975), 1.959963984540054, 1e-8);
  EXPECT_NEAR(dem::explain::NormalQuantile(0.001), -3.090232306167813, 1e-7);
  for (double p : {0.8413447460685429, 0.9, 0.977}) {
    const double exact = (2.0 * p - 1.0) / std::sqrt(2.0 * p * (1.0 - p));  // t with 2 degrees of freedom
    EXPECT_NEAR(dem::explain::StudentQuantile(p, 2.0) / exact, 1.0, 1e-12) << p;
  }
  // Three degrees of freedom (R's qt(0.8413447, 3) = 1.196749, qt(0.9, 3) = 1.637744).
  EXPECT_NEAR(dem::explain::StudentQuantile(0.8413447460685429, 3.0), 1.196749, 0.005);
  EXPECT_NEAR(dem::explain::StudentQuantile(0.9, 3.0), 1.637744, 0.01);
  EXPECT_NEAR(dem::explain::StudentQuantile(0.8413447460685429, 1.0),
              std::tan(3.141592653589793 * 0.3413447460685429),
              1e-12);  // Cauchy
  // Just above two degrees of freedom, the series meets the exact value at two.
  EXPECT_NEAR(dem::explain::StudentQuantile(0.8413447460685429, 2.0001) /
                  dem::explain::StudentQuantile(0.8413447460685429, 2.0),
              1.0, 0.005);
  EXPECT_NEAR(dem::explain::StudentQuantile(0.9, 1e9), dem::explain::NormalQuantile(0.9), 1e-8);
  EXPECT_GT(dem::explain::StudentQuantile(0.8413447460685429, 3.0),
            dem::explain::StudentQuantile(0.8413447460685429, 6.0));
}

// A linear fit of two parameters to 40 residuals: the recording is one packing plus measurement noise,
// the model's ensemble mean four packings, every key's packing scatter either its own or in `modes`
// smooth modes. The covariance from those four packings' deviations (two ensembles on the same
// packings, a little chaos apart) must give intervals that hold the true value at their level.
struct Coverage {
  double at_level = 0.0, wide = 0.0, without_t = 0.0;
};

Coverage LinearFitCoverage(int modes, int draws) {
  constexpr int kKeys = 40, kPackings = 4;
  constexpr double kPack = 0.1, kNoise = 0.05, kChaos = 0.01;
  const double sigma = std::sqrt(kNoise * kNoise + 2.0 * kPack * kPack);
  std::vector<Vector> columns(2, Vector(kKeys));
  for (int k = 0; k < kKeys; ++k) {
    columns[0][k] = 0.5 * std::cos(2.3 * k + 0.4) / sigma;
    columns[1][k] = (0.8 + 0.3 * std::sin(0.5 * k)) * 0.1 / sigma;
  }
  const auto packing = [&](uint64_t seed, int k) {
    if (modes == 0) return kPack * dem::detail::NormalAt(seed, k);
    double v = 0.0;
    for (int m = 0; m < modes; ++m) {
      v += dem::detail::NormalAt(seed, 100 + m) *
           std::cos(3.14159 * (m + 1) * k / kKeys + dem::detail::UniformAt(seed, m));
    }
    return kPack * v * std::sqrt(2.0 / modes);
  };
  Coverage c;
  for (int d = 0; d < draws; ++d) {
    const uint64_t seed = 1000 * static_cast<uint64_t>(d) + 17;
    std::vector<Vector> fitted(kPackings, Vector(kKeys)), base(kPackings, Vector(kKeys));
    Vector residual(kKeys, 0.0);
    for (int i = 0; i < kPackings; ++i) {
      for (int k = 0; k < kKeys; ++k) {
        const double p = packing(seed + 1 + i, k);
        fitted[i][k] = (p + kChaos * dem::detail::NormalAt(seed + 50 + i, k)) / sigma;
        base[i][k] = (p + kChaos * dem::detail::NormalAt(seed + 90 + i, k)) / sigma;
      }
    }
    for (int k = 0; k < kKeys; ++k) {
      double mean = 0.0;
      for (int i = 0; i < kPackings; ++i) mean += fitted[i][k] / kPackings;
      const double recording = (packing(seed, k) + kNoise * dem::detail::NormalAt(seed + 7, k)) / sigma;
      residual[k] = mean - recording;  // at the true parameters
    }
    dem::explain::CovarianceInputs in;
    in.columns = columns;
    in.residual = residual;
    in.measurement.assign(kKeys, kNoise * kNoise / (sigma * sigma));
    in.deviations = {dem::explain::AboutTheirMean(fitted), dem::explain::AboutTheirMean(base)};
    in.packings = kPackings;
    const dem::explain::Covariance cov = dem::explain::EstimateCovariance(in);
    EXPECT_TRUE(cov.ok);
    // The residual is at the true parameters (0), so the least-squares estimate is the remaining step,
    // and its interval is the one about it (no step left).
    const double error = std::abs(cov.remaining[0]);
    dem::explain::Covariance at_estimate = cov;
    at_estimate.remaining.assign(2, 0.0);
    const dem::explain::IntervalWidth w = dem::explain::WidthAt(at_estimate, dem::kIntervalLevel);
    const dem::explain::IntervalWidth w95 = dem::explain::WidthAt(at_estimate, 0.9545);
    c.at_level += error <= w.half_width;
    c.wide += error <= w95.half_width;
    c.without_t += error <= w.half_width / w.widening;
  }
  c.at_level /= draws, c.wide /= draws, c.without_t /= draws;
  return c;
}

TEST(ExplainInterval, TheCovarianceOfALinearFitCoversAtItsLevel) {
  for (int modes : {0, 2}) {
    SCOPED_TRACE(modes == 0 ? "each key's own scatter" : "scatter in two smooth modes");
    const Coverage c = LinearFitCoverage(modes, 3000);
    std::printf("linear fit, %d modes: %.3f at 68.3 %%, %.3f at 95.4 %%, %.3f without the t widening\n",
                modes, c.at_level, c.wide, c.without_t);
    EXPECT_NEAR(c.at_level, dem::kIntervalLevel, 0.03);
    EXPECT_NEAR(c.wide, 0.9545, 0.02);
    // The packings' scatter is known from four of them: without the t widening the interval is short
    // where that scatter dominates (the smooth modes hardly move this module's estimate).
    if (modes == 0) {
      EXPECT_LT(c.without_t, c.at_level - 0.02);
    }
  }
}

TEST(ExplainInterval, ATradeOffIsTheCovariancesMinorAxisInTheParametersUnits) {
  dem::explain::Covariance c;
  c.ok = true;
  // u's variance 4 (value = u / 2: the value's is 1), the nuisance step's 1/9 (3 units a step: 1),
  // their covariance in units 0.9.
  c.known = {{4.0, 0.9 * 2.0 / 3.0}, {0.9 * 2.0 / 3.0, 1.0 / 9.0}};
  c.estimated = {{0.0, 0.0}, {0.0, 0.0}};
  c.remaining = {0.0, 0.0};
  // The module's column and the friction's: parallel on "a", orthogonal on "b".
  const std::vector<Vector> columns = {{1.0, 2.0, 1.0, 0.0}, {2.0, 4.0, 0.0, 1.0}};
  const dem::FitTradeOff t =
      dem::explain::TradeOffWith(c, 1, "sand.friction_deg", 2.0, 3.0, columns, {"a", "a", "b", "b"});
  EXPECT_NEAR(t.correlation, 0.9, 1e-12);
  EXPECT_NEAR(t.value_sd, 1.0, 1e-12);
  EXPECT_NEAR(t.nuisance_sd, 1.0, 1e-12);
  // Equal variances: the minor axis is value - nuisance, its variance 1 - 2 (0.9) + 1.
  EXPECT_NEAR(t.coefficient, -1.0, 1e-9);
  EXPECT_NEAR(t.combination_sd, std::sqrt(0.2), 1e-9);
  EXPECT_EQ(t.separating, std::vector<std::string>{"b"});
  EXPECT_EQ(dem::TradeOffText("mu_w", t), "mu_w - 1 sand.friction_deg");
}

TEST(ExplainInterval, AMisfitBeyondTheChaosFloorWidensTheIntervalByItsRoot) {
  dem::explain::Covariance c;
  c.ok = true;
  c.known = {{0.01}};
  c.estimated = {{0.03}};
  c.remaining = {0.0};
  c.dof = 3.0;
  const dem::explain::IntervalWidth plain = dem::explain::WidthAt(c, dem::kIntervalLevel);
  EXPECT_NEAR(plain.sd, 0.2, 1e-12);
  // Satterthwaite: (0.04)^2 / (0.03^2 / 3).
  EXPECT_NEAR(plain.dof, 0.0016 / 0.0003, 1e-9);
  const dem::explain::IntervalWidth wide = dem::explain::WidthAt(c, dem::kIntervalLevel, 4.0);
  EXPECT_NEAR(wide.sd, 2.0 * plain.sd, 1e-12);
  EXPECT_NEAR(wide.half_width, 2.0 * plain.half_width, 1e-12);
  EXPECT_EQ(dem::explain::WidthAt(c, dem::kIntervalLevel, 0.5).sd, plain.sd);  // never narrower
}

using namespace ctdic_test;

// Every scene of the harness, every module, three recordings each (cases the calibration of nothing
// saw: numbered from 500).
TEST(ExplainInterval, TheIntervalsHoldTheHiddenValueAtTheirLevelOnTheHarness) {
  const auto scenes = CoverageScenes();
  const auto& catalogue = dem::PhysicsCatalogue();
  int intervals = 0, within = 0, within_wide = 0;
  for (std::size_t s = 0; s < scenes.size(); ++s) {
    for (std::size_t m = 0; m < catalogue.size(); ++m) {
      const dem::ModuleParameter& p = catalogue[m].parameters.front();
      const auto u = [&p](double x) { return p.log_scale ? std::log(x) : x; };
      for (uint64_t k = 500; k < 503; ++k) {
        std::vector<dem::Observable> recording;
        const CoverageCase c = MakeCoverageCase(scenes[s], s, m, k, &recording);
        const dem::ExplainResult r = dem::Explain(recording, ModelIn(scenes[s], c.first_packing), Options());
        if (r.VerdictText() != c.module || !r.fitted_interval) continue;
        SCOPED_TRACE(c.scene + " " + c.module + " case " + std::to_string(k));
        EXPECT_LE(r.fitted_interval->lo, r.fitted_value);
        EXPECT_GE(r.fitted_interval->hi, r.fitted_value);
        ASSERT_TRUE(r.interval_basis.has_value());
        EXPECT_GE(r.interval_basis->widening, 1.0);
        const double lo = u(r.fitted_interval->lo), hi = u(r.fitted_interval->hi), centre = u(r.fitted_value);
        ++intervals;
        within += lo <= u(c.hidden) && u(c.hidden) <= hi;
        within_wide += 2.0 * lo - centre <= u(c.hidden) && u(c.hidden) <= 2.0 * hi - centre;
      }
    }
  }
  ASSERT_GE(intervals, 85);
  // 90 cases: the binomial's standard deviation at 68 % is 5 %.
  EXPECT_NEAR(static_cast<double>(within) / intervals, dem::kIntervalLevel, 0.12)
      << within << " of " << intervals;
  EXPECT_GE(static_cast<double>(within_wide) / intervals, 0.86) << within_wide << " of " << intervals;
}

TEST(ExplainInterval, WeightsAreProbabilityLikeAndALookAlikeRunnerUpIsNamed) {
  const auto scenes = CoverageScenes();
  const auto& catalogue = dem::PhysicsCatalogue();
  int runners_up = 0;
  for (std::size_t s : {std::size_t{0}, scenes.size() - 1}) {  // independent, look-alike
    for (std::size_t m = 0; m < catalogue.size(); ++m) {
      for (uint64_t k = 600; k < 606; ++k) {
        std::vector<dem::Observable> recording;
        const CoverageCase c = MakeCoverageCase(scenes[s], s, m, k, &recording);
        const dem::ExplainResult r = dem::Explain(recording, ModelIn(scenes[s], c.first_packing), Options());
        SCOPED_TRACE(c.scene + " " + c.module + " case " + std::to_string(k));
        double total = 0.0;
        for (std::size_t i = 0; i < r.ranked.size(); ++i) {
          total += r.ranked[i].weight;
          // Ranked by the share explained, which the weight follows.
          if (i > 0) {
            EXPECT_LE(r.ranked[i].weight, r.ranked[i - 1].weight + 1e-12);
          }
        }
        EXPECT_NEAR(total, 1.0, 1e-12);
        const bool close = r.ranked.size() > 1 && r.ranked[1].weight >= dem::kToldApart;
        const bool said = r.reason.find(r.ranked[1].module + " cannot be told apart") != std::string::npos;
        EXPECT_EQ(said, close && r.verdict == dem::Verdict::kExplained) << r.reason;
        if (scenes[s].alike == 0.0) {
          EXPECT_GT(r.ranked.front().weight, 0.99);  // patterns far apart: the data leave no doubt
        } else {
          runners_up += close;
        }
      }
    }
  }
  EXPECT_GE(runners_up, 2);
}

TEST(ExplainInterval, AStrongTradeOffIsReportedWithTheCombinationTheDataFix) {
  // Rolling resistance hidden as the explain goldens hide it: its signature and the friction's are
  // near parallel on the manufactured measurement.
  const dem::ModuleParameter& p = dem::FindModule("rolling_resistance")->parameters.front();
  const auto recording = Observe(With("rolling_resistance", p.name, 0.34, kFriction - 3.0), 77, {}, 7);
  const dem::ExplainResult r = dem::Explain(recording, Model(), Options());
  ASSERT_EQ(r.VerdictText(), "rolling_resistance");
  ASSERT_EQ(r.trade_offs.size(), 1u);
  const dem::FitTradeOff& t = r.trade_offs.front();
  EXPECT_EQ(t.nuisance, kFrictionKey);
  EXPECT_GE(std::abs(t.correlation), dem::kStrongTradeOff);
  EXPECT_LT(t.combination_sd, 0.8 * t.value_sd);
  EXPECT_FALSE(t.separating.empty());
  EXPECT_NE(r.reason.find("the data fix " + dem::TradeOffText(p.name, t)), std::string::npos) << r.reason;
}

}  // namespace
