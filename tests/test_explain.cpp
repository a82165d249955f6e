// The explain loop's reasoning on a manufactured measurement: every module of the catalogue moves 40
// observables by its own pattern times a monotone function of its parameter. A recording made with one
// module at a hidden value (and noise) must be attributed to it, its parameter recovered within 25 % and
// the misfit more than halved; a residual outside the catalogue is "not explained"; the model itself
// (plus noise) is "no significant mismatch".
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "dem/explain.hpp"
#include "dem/physics.hpp"
#include "detail/random.hpp"

namespace {

constexpr int kObservables = 40;
constexpr double kSigma = 0.05;

// The module's pattern over the observables.
double Pattern(std::size_t module, int k) {
  return std::cos(1.7 * static_cast<double>(module + 1) * k + 0.9 * static_cast<double>(module));
}

// The module's strength: 0 at the low end of its range, 1 at its default, monotone (log where the range
// spans decades).
double Strength(const dem::ModuleParameter& p, double v) {
  const auto u = [&p](double x) { return p.log_scale ? std::log(x) : x; };
  return (u(v) - u(p.lo)) / (u(p.value) - u(p.lo));
}

double Noise(uint64_t seed, int k) {
  const double u1 = std::max(dem::detail::ToUnit(dem::detail::SplitMix64(seed * 1000 + 2 * k)), 1e-300);
  const double u2 = dem::detail::ToUnit(dem::detail::SplitMix64(seed * 1000 + 2 * k + 1));
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

std::vector<dem::Observable> Observe(const dem::ModuleSettings& modules, const std::vector<double>& extra = {},
                                     uint64_t noise_seed = 0) {
  std::vector<double> value(kObservables);
  for (int k = 0; k < kObservables; ++k) value[static_cast<std::size_t>(k)] = std::sin(0.37 * k);
  const auto& catalogue = dem::PhysicsCatalogue();
  for (std::size_t m = 0; m < catalogue.size(); ++m) {
    const auto it = modules.find(catalogue[m].name);
    if (it == modules.end()) continue;
    const dem::ModuleParameter& p = catalogue[m].parameters.front();
    const double g = Strength(p, it->second.at(p.name));
    for (int k = 0; k < kObservables; ++k) value[static_cast<std::size_t>(k)] += 0.5 * g * Pattern(m, k);
  }
  std::vector<dem::Observable> out;
  for (int k = 0; k < kObservables; ++k) {
    double v = value[static_cast<std::size_t>(k)];
    if (!extra.empty()) v += extra[static_cast<std::size_t>(k)];
    if (noise_seed) v += kSigma * Noise(noise_seed, k);
    out.push_back({"o", "r" + std::to_string(k), "", "", static_cast<double>(k), v, kSigma});
  }
  return out;
}

dem::MeasureModel Model() {
  return [](const dem::ModuleSettings& modules, const std::string&) { return Observe(modules); };
}

TEST(Explain, NamesTheHiddenModuleRecoversItsParameterAndHalvesTheMisfit) {
  const auto& catalogue = dem::PhysicsCatalogue();
  for (std::size_t m = 0; m < catalogue.size(); ++m) {
    const dem::ModuleParameter& p = catalogue[m].parameters.front();
    // Hidden value: 60 % of the way from the default to the top of the range (in the fit's space).
    const auto u = [&p](double x) { return p.log_scale ? std::log(x) : x; };
    const double hidden_u = u(p.value) + 0.6 * (u(p.hi) - u(p.value));
    const double hidden = p.log_scale ? std::exp(hidden_u) : hidden_u;
    SCOPED_TRACE(catalogue[m].name + " " + p.name + " = " + std::to_string(hidden));
    const auto recording = Observe({{catalogue[m].name, {{p.name, hidden}}}}, {}, 7 + m);
    dem::ExplainOptions options;
    options.fit_evaluations = 12;
    const dem::ExplainResult r = dem::Explain(recording, Model(), options);
    std::printf("%s: hidden %s = %.4g, fitted %.4g (%+.1f %%); explained %.0f %%; misfit %.1f -> %.2f\n",
                catalogue[m].name.c_str(), p.name.c_str(), hidden, r.fitted_value, 100.0 * (r.fitted_value / hidden - 1.0),
                100.0 * (r.ranked.empty() ? 0.0 : r.ranked.front().explained), r.before.chi2, r.after.chi2);
    EXPECT_EQ(r.verdict, catalogue[m].name) << r.reason;
    ASSERT_FALSE(r.ranked.empty());
    EXPECT_EQ(r.ranked.front().module, catalogue[m].name);
    EXPECT_NEAR(r.fitted_value / hidden, 1.0, 0.25);
    EXPECT_LT(r.after.chi2, 0.5 * r.before.chi2);
    EXPECT_EQ(r.measurements, 1 + static_cast<int>(catalogue.size()) + options.fit_evaluations);
  }
}

TEST(Explain, SaysNotExplainedWhenTheResidualIsOutsideTheCatalogue) {
  // A residual orthogonal to every module's pattern (Gram-Schmidt against all six).
  const auto& catalogue = dem::PhysicsCatalogue();
  std::vector<std::vector<double>> basis;
  for (std::size_t m = 0; m < catalogue.size(); ++m) {
    std::vector<double> b(kObservables);
    for (int k = 0; k < kObservables; ++k) b[static_cast<std::size_t>(k)] = Pattern(m, k);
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
  for (int k = 0; k < kObservables; ++k) extra[static_cast<std::size_t>(k)] = (k % 3 == 0 ? 1.0 : -0.5) + 0.02 * k;
  for (const auto& q : basis) {
    double d = 0.0;
    for (int k = 0; k < kObservables; ++k) d += extra[k] * q[k];
    for (int k = 0; k < kObservables; ++k) extra[k] -= d * q[k];
  }
  const dem::ExplainResult r = dem::Explain(Observe({}, extra, 3), Model());
  EXPECT_EQ(r.verdict, "not explained by the catalogue") << r.reason;
  EXPECT_GT(r.before.chi2, 10.0);
  EXPECT_LT(r.ranked.front().explained, 0.2);
  EXPECT_EQ(r.after.chi2, r.before.chi2);  // nothing was fitted
}

TEST(Explain, AnEffectBeyondTheRangeIsNotExplained) {
  // Wall friction far beyond its plausible range (mu_w = 2.5 would be 3.6 times the top of 0.7): the
  // fit stops at the range's end, which the verdict refuses.
  const dem::ExplainResult r = dem::Explain(Observe({{"wall_friction", {{"mu_w", 2.5}}}}, {}, 5), Model());
  EXPECT_EQ(r.ranked.front().module, "wall_friction");
  EXPECT_EQ(r.verdict, "not explained by the catalogue") << r.reason;
  EXPECT_NE(r.reason.find("edge of its plausible range"), std::string::npos) << r.reason;
}

TEST(Explain, AProbeThatFailsIsReportedAndTheOthersStillCount) {
  // Hertz compliance goes unstable in this model: it is reported, and wall friction is still found.
  const dem::MeasureModel model = [](const dem::ModuleSettings& modules, const std::string&) {
    if (modules.count("hertz_compliance")) throw std::runtime_error("consolidation: unstable");
    return Observe(modules);
  };
  const dem::ExplainResult r = dem::Explain(Observe({{"wall_friction", {{"mu_w", 0.4}}}}, {}, 9), model);
  EXPECT_EQ(r.verdict, "wall_friction") << r.reason;
  bool reported = false;
  for (const auto& a : r.ranked) {
    if (a.module == "hertz_compliance") reported = a.failure.find("unstable") != std::string::npos && a.explained == 0.0;
  }
  EXPECT_TRUE(reported);
}

TEST(Explain, TheModelItselfIsNoSignificantMismatch) {
  const dem::ExplainResult r = dem::Explain(Observe({}, {}, 11), Model());
  EXPECT_EQ(r.verdict, "no significant mismatch") << r.reason;
  EXPECT_LT(r.before.chi2, 2.0);
  EXPECT_EQ(r.measurements, 1);
}

}  // namespace
