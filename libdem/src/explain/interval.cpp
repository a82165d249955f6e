#include "explain/interval.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>

namespace dem::explain {
double NormalQuantile(double p) {
  // Acklam's rational approximation (relative error below 1.2e-9).
  const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,  -2.759285104469687e+02,
                      1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                      6.680131188771972e+01, -1.328068155288572e+01};
  const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                      -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                      3.754408661907416e+00};
  if (p < 0.02425) {
    const double q = std::sqrt(-2.0 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
  }
  if (p > 1.0 - 0.02425) return -NormalQuantile(1.0 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0);
}

double StudentQuantile(double p, double dof) {
  const double z = NormalQuantile(p);
  if (!std::isfinite(dof) || dof > 1e6) return z;
  if (dof <= 2.0) {
    // Exact at 1 (Cauchy) and 2 degrees of freedom, linear in 1 / dof between.
    const double one = std::tan(3.141592653589793 * (p - 0.5));
    const double two = (2.0 * p - 1.0) / std::sqrt(2.0 * p * (1.0 - p));
    const double w = std::clamp(2.0 / std::max(dof, 1.0) - 1.0, 0.0, 1.0);
    return two + w * (one - two);
  }
  const double z2 = z * z, z3 = z2 * z, z5 = z3 * z2, z7 = z5 * z2;
  const double g1 = (z3 + z) / 4.0, g2 = (5.0 * z5 + 16.0 * z3 + 3.0 * z) / 96.0;
  const double g3 = (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / 384.0;
  return z + g1 / dof + g2 / (dof * dof) + g3 / (dof * dof * dof);
}

Covariance EstimateCovariance(const CovarianceInputs& in) {
  Covariance c;
  const std::size_t p = in.columns.size(), n = in.residual.size();
  if (p == 0 || n == 0) return c;
  std::vector<Vector> ata(p, Vector(p, 0.0)), g;
  for (std::size_t a = 0; a < p; ++a) {
    for (std::size_t b = 0; b < p; ++b) ata[a][b] = Dot(in.columns[a], in.columns[b]);
  }
  if (!InvertSmall(ata, &g, 1e-12)) return c;
  // B = G J': each parameter's weight on each key's residual.
  std::vector<Vector> weights(p, Vector(n, 0.0));
  for (std::size_t a = 0; a < p; ++a) {
    for (std::size_t b = 0; b < p; ++b) {
      for (std::size_t k = 0; k < n; ++k) weights[a][k] += g[a][b] * in.columns[b][k];
    }
  }
  c.known.assign(p, Vector(p, 0.0));
  c.estimated.assign(p, Vector(p, 0.0));
  c.remaining.assign(p, 0.0);
  for (std::size_t a = 0; a < p; ++a) {
    c.remaining[a] = -Dot(weights[a], in.residual);
    for (std::size_t b = 0; b < p; ++b) {
      for (std::size_t k = 0; k < n; ++k) c.known[a][b] += weights[a][k] * weights[b][k] * in.measurement[k];
    }
  }
  std::size_t ensembles = 0;
  for (const auto& e : in.deviations) ensembles += e.size() > 1;
  for (const auto& e : in.deviations) {
    if (e.size() < 2) continue;
    c.dof = std::max(c.dof, static_cast<double>(e.size() - 1));
    const double factor =
        (1.0 + 1.0 / std::max(in.packings, 1)) / static_cast<double>((e.size() - 1) * ensembles);
    for (const Vector& d : e) {
      Vector bd(p);
      for (std::size_t a = 0; a < p; ++a) bd[a] = Dot(weights[a], d);
      for (std::size_t a = 0; a < p; ++a) {
        for (std::size_t b = 0; b < p; ++b) c.estimated[a][b] += factor * bd[a] * bd[b];
      }
    }
  }
  c.ok = std::isfinite(c.Total(0, 0));
  return c;
}

IntervalWidth WidthAt(const Covariance& c, double level, double excess) {
  IntervalWidth w;
  const double known = c.known[0][0] + c.remaining[0] * c.remaining[0], estimated = c.estimated[0][0];
  const double total = known + estimated;
  w.sd = std::sqrt(std::max(total, 0.0) * std::max(excess, 1.0));
  // Satterthwaite: only the packings' part is estimated, from c.dof degrees of freedom.
  w.dof = estimated > 0.0 && c.dof >= 1.0 ? total * total / (estimated * estimated / c.dof) : INFINITY;
  const double p = 0.5 * (1.0 + level), z = NormalQuantile(p);
  w.widening = StudentQuantile(p, w.dof) / z;
  w.half_width = z * w.widening * w.sd;
  return w;
}

FitTradeOff TradeOffWith(const Covariance& c, std::size_t j, const std::string& key, double du_dvalue,
                         double step, const std::vector<Vector>& columns,
                         const std::vector<std::string>& names) {
  FitTradeOff t;
  t.nuisance = key;
  // In the parameters' own units: value = u / du_dvalue near the fitted value, nuisance = step x steps.
  const double sv = 1.0 / du_dvalue, sn = step;
  const double vv = c.Total(0, 0) * sv * sv, nn = c.Total(j, j) * sn * sn, vn = c.Total(0, j) * sv * sn;
  t.value_sd = std::sqrt(std::max(vv, 0.0));
  t.nuisance_sd = std::sqrt(std::max(nn, 0.0));
  t.correlation = vv > 0.0 && nn > 0.0 ? vn / std::sqrt(vv * nn) : 0.0;
  // The best-determined combination value + k nuisance: the covariance's minor axis, scaled so the
  // module's coefficient is 1.
  const double half = 0.5 * (vv + nn), gap = std::sqrt(0.25 * (vv - nn) * (vv - nn) + vn * vn);
  const double minor = half - gap;
  // Its eigenvector is (vn, minor - vv); where the two are uncorrelated, the module alone.
  t.coefficient = std::abs(vn) > 1e-300 ? (minor - vv) / vn : 0.0;
  t.combination_sd =
      std::sqrt(std::max(vv + 2.0 * t.coefficient * vn + t.coefficient * t.coefficient * nn, 0.0));
  // The names that tell the two apart: the module's information on u once the nuisance is fitted on
  // that name alone, |m|^2 (1 - cos^2) with cos the angle between the two columns within the name.
  std::map<std::string, std::array<double, 3>> by_name;  // m.m, f.f, m.f
  for (std::size_t k = 0; k < names.size(); ++k) {
    auto& s = by_name[names[k]];
    s[0] += columns[0][k] * columns[0][k];
    s[1] += columns[j][k] * columns[j][k];
    s[2] += columns[0][k] * columns[j][k];
  }
  std::vector<std::pair<double, std::string>> info;
  double total = 0.0;
  for (const auto& [name, s] : by_name) {
    const double apart = s[1] > 0.0 ? s[0] - s[2] * s[2] / s[1] : s[0];
    info.emplace_back(apart, name);
    total += apart;
  }
  std::sort(info.begin(), info.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  for (const auto& [apart, name] : info) {
    if (total > 0.0 && apart >= 0.2 * total) t.separating.push_back(name);
  }
  return t;
}

}  // namespace dem::explain

namespace dem {

std::string TradeOffText(const std::string& parameter, const FitTradeOff& t) {
  char b[64];
  std::snprintf(b, sizeof b, " %s %.3g ", t.coefficient < 0.0 ? "-" : "+", std::abs(t.coefficient));
  return parameter + b + t.nuisance;
}

}  // namespace dem
