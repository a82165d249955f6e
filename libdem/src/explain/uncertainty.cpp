#include "explain/uncertainty.hpp"

#include <algorithm>
#include <cmath>

#include "detail/random.hpp"
#include "detail/refinement.hpp"
#include "explain/format.hpp"
#include "explain/interval.hpp"

namespace dem {

namespace detail {

using explain::Key;

double ChaosFloor(const std::vector<Observable>& recording_in, const std::vector<Observable>& recording,
                  const Misfit& measured, int packings) {
  std::map<std::string, std::pair<double, double>> sigma;  // key -> the measurement's, the yardstick's
  for (const Observable& o : recording_in) sigma[Key(o)].first = o.sigma;
  for (const Observable& o : recording) sigma[Key(o)].second = o.sigma;
  const double k = std::max(packings, 1);
  double floor = 0.0;
  for (const MisfitTerm& t : measured.terms) {
    const auto it = sigma.find(Key(t.recording));
    if (it == sigma.end() || !(it->second.second > 0.0)) continue;
    const double m2 = it->second.first * it->second.first, c2 = it->second.second * it->second.second;
    const double s2 = std::max(0.5 * (c2 - m2), 0.0);
    floor += t.weight * (m2 + s2 * (1.0 + 1.0 / k)) / c2;
  }
  return floor;
}

}  // namespace detail

namespace explain {
namespace {

// The upper tail quantile of chi^2 with n degrees of freedom at probability p (Wilson-Hilferty).
double ChiSquareQuantile(double n, double p) {
  const double a = 2.0 / (9.0 * n);
  const double c = 1.0 - a - NormalQuantile(p) * std::sqrt(a);
  return n * c * c * c;
}

// The sum of z^2 over a name's observables beyond which its mismatch is significant alone: the upper
// quantile at probability p of that sum when the model is right, drawn. The model's scatter in each
// sigma is estimated from a few packings (three: two degrees of freedom), so z has far heavier tails
// than a normal's where that scatter dominates (one name's single observable, as the peak), and chi^2's
// quantile would give false alarms for packings of the model itself. Each draw takes the residual from
// the true variance (the estimate taken for it) and the sigma from a new estimate of the scatter, from
// as many packings (per observable, and the name's mean of them), as sigma was made. Observables of a
// name are drawn independently (a profile's are correlated, which the test does not know).
double NameQuantile(const std::string& name, const std::vector<Variances>& terms, double p) {
  bool spread = false;
  for (const Variances& t : terms) spread = spread || (t.packings > 1 && t.model > 0.0);
  if (!spread) return ChiSquareQuantile(static_cast<double>(terms.size()), p);
  uint64_t key = 1469598103934665603ull;  // FNV-1a of the name: a stream of its own
  for (unsigned char c : name) key = (key ^ c) * 1099511628211ull;
  const uint64_t residuals = detail::SplitMix64(key), estimates = detail::SplitMix64(key + 1);
  constexpr int kDraws = 50000;
  std::vector<double> sums(kDraws);
  std::vector<double> estimate(terms.size());
  uint64_t ne = 0, nc = 0;  // counters of the two streams
  for (int d = 0; d < kDraws; ++d) {
    double with = 0.0;  // the name's mean of the new estimates, over those with a scatter
    int count = 0;
    for (std::size_t i = 0; i < terms.size(); ++i) {
      const Variances& t = terms[i];
      estimate[i] = 0.0;
      if (t.packings < 2) continue;
      // chi^2 with packings - 1 degrees of freedom: -2 ln U per pair, a squared normal for an odd one.
      const int dof = t.packings - 1;
      double chi2 = 0.0;
      for (int k = 0; k < dof / 2; ++k) {
        chi2 -= 2.0 * std::log(std::max(detail::UniformAt(estimates, nc++), 1e-300));
      }
      if (dof % 2) {
        const double n = detail::NormalAt(estimates, nc++);
        chi2 += n * n;
      }
      estimate[i] = t.model * chi2 / dof;
      with += estimate[i];
      ++count;
    }
    if (count > 0) with /= count;
    double sum = 0.0;
    for (std::size_t i = 0; i < terms.size(); ++i) {
      const Variances& t = terms[i];
      const double e = detail::NormalAt(residuals, ne++) * std::sqrt(t.measurement + 2.0 * t.model);
      const double sigma2 = t.measurement + (t.packings > 1 ? estimate[i] + with : 0.0);
      sum += e * e / std::max(sigma2, 1e-300);
    }
    sums[d] = sum;
  }
  const auto at = static_cast<std::size_t>(std::ceil((1.0 - p) * kDraws)) - 1;
  std::nth_element(sums.begin(), sums.begin() + static_cast<std::ptrdiff_t>(at), sums.end());
  return sums[at];
}

double PerNameLevel(const VariancesByName& variances) {
  return kSignificanceLevel / static_cast<double>(std::max<std::size_t>(1, variances.size()));
}

}  // namespace

std::vector<Observable> WithModelSpread(const std::vector<Observable>& recording,
                                        const std::vector<std::vector<Observable>>& runs,
                                        std::vector<Spread>* spread, VariancesByName* variances) {
  std::map<std::string, std::vector<double>> values;
  for (const auto& run : runs) {
    for (const Observable& o : run) values[Key(o)].push_back(o.value);
  }
  std::map<std::string, std::pair<double, int>> variance;  // per observable: sample variance, packings
  std::map<std::string, std::pair<double, int>> by_name;   // sum of variances, count
  for (const Observable& o : recording) {
    const auto it = values.find(Key(o));
    if (it == values.end() || it->second.size() < 2) continue;
    const std::vector<double>& v = it->second;
    double mean = 0.0;
    for (double x : v) mean += x;
    mean /= static_cast<double>(v.size());
    double ss = 0.0;
    for (double x : v) ss += (x - mean) * (x - mean);
    const double var = ss / static_cast<double>(v.size() - 1);
    variance[Key(o)] = {var, static_cast<int>(v.size())};
    by_name[o.name].first += var;
    by_name[o.name].second += 1;
  }
  std::map<std::string, Spread> s;
  std::vector<Observable> out = recording;
  variances->clear();
  for (Observable& o : out) {
    Spread& g = s[o.name];
    g.name = o.name;
    g.measurement += o.sigma * o.sigma;
    ++g.observables;
    Variances& x = (*variances)[o.name].emplace_back();
    x.measurement = o.sigma * o.sigma;
    const auto v = variance.find(Key(o));
    if (v == variance.end()) continue;
    const auto& n = by_name.at(o.name);
    const double real = 0.5 * (v->second.first + n.first / n.second);
    x.model = real;
    x.packings = v->second.second;
    g.realisation += real;
    o.sigma = std::sqrt(o.sigma * o.sigma + 2.0 * real);
  }
  spread->clear();
  for (auto& [name, g] : s) {
    (void)name;
    g.measurement = std::sqrt(g.measurement / g.observables);
    g.realisation = std::sqrt(g.realisation / g.observables);
    spread->push_back(g);
  }
  return out;
}

std::map<std::string, double> NameQuantiles(const VariancesByName& variances) {
  const double p = PerNameLevel(variances);
  std::map<std::string, double> q;
  for (const auto& [name, terms] : variances) q[name] = NameQuantile(name, terms, p);
  return q;
}

std::map<std::string, double> KnownScatterQuantiles(const VariancesByName& variances) {
  const double p = PerNameLevel(variances);
  std::map<std::string, double> q;
  for (const auto& [name, terms] : variances) {
    q[name] = ChiSquareQuantile(static_cast<double>(terms.size()), p);
  }
  return q;
}

std::string SignificantName(const Misfit& m, const std::map<std::string, double>& quantiles,
                            double* sum) {
  std::map<std::string, double> by_name;
  for (const MisfitTerm& t : m.terms) by_name[t.recording.name] += t.z * t.z;
  std::string worst;
  double excess = 0.0;
  for (const auto& [name, z2] : by_name) {
    const auto q = quantiles.find(name);
    if (q == quantiles.end()) continue;
    const double ratio = z2 / q->second;
    if (ratio > 1.0 && ratio > excess) {
      excess = ratio;
      worst = name;
      if (sum) *sum = z2;
    }
  }
  return worst;
}

EnsembleComparison CompareEnsembles(const std::vector<Observable>& recording_in,
                                    const std::vector<Observable>& recording,
                                    const std::vector<std::vector<Observable>>& base_runs,
                                    const std::vector<std::vector<Observable>>& fitted_runs) {
  EnsembleComparison m;
  std::vector<Spread> fitted_spread;
  VariancesByName fitted_variances;
  const std::vector<Observable> with_fitted =
      WithModelSpread(recording_in, fitted_runs, &fitted_spread, &fitted_variances);
  m.common = recording;
  const double runs = static_cast<double>(fitted_runs.size());
  for (std::size_t k = 0; k < m.common.size(); ++k) {
    const double f = with_fitted[k].sigma, b = recording[k].sigma, rec = recording_in[k].sigma;
    const double c2 = b * b;
    const std::string key = Key(m.common[k]);
    // The recording's measurement and chaos, and the ensemble mean's chaos, with the fitted model's
    // scatter taken for both (it is the model the refinement is about): s_f^2 (1 + 1/K).
    const double s2 = 0.5 * (f * f - rec * rec);
    m.noise[key] = (rec * rec + s2 * (1.0 + 1.0 / runs)) / c2;
    m.secant[key] = (s2 + 0.5 * (b * b - rec * rec)) / runs / c2;
    m.chaos[key] = s2 / runs / c2;
  }
  m.before = CompareObservables(m.common, EnsembleMean(base_runs));
  m.after = CompareObservables(m.common, EnsembleMean(fitted_runs));
  for (const MisfitTerm& term : m.after.terms) {  // as sqrt(w) z is
    m.noise[Key(term.recording)] *= term.weight;
    m.secant[Key(term.recording)] *= term.weight;
    m.chaos[Key(term.recording)] *= term.weight;
  }
  return m;
}

double EnsembleDifferenceDeviation(const EnsembleComparison& m, const std::vector<std::string>& keys,
                                   const Vector& r) {
  double v = 0.0;
  for (std::size_t k = 0; k < keys.size(); ++k) {
    const auto it = m.chaos.find(keys[k]);
    if (it == m.chaos.end()) continue;
    v += 8.0 * r[k] * r[k] * it->second + 8.0 * it->second * it->second;
  }
  return std::sqrt(v);
}

}  // namespace explain
}  // namespace dem
