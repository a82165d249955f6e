#include "dem/explain.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <tuple>

#include "dem/physics.hpp"
#include "detail/random.hpp"
#include "detail/refinement.hpp"

namespace dem {
namespace {

using Vector = std::vector<double>;

std::string Key(const Observable& o) { return o.name + "|" + o.region + "|" + o.increment; }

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

// The mean of misfits (each divided by the count first).
double Mean(const std::vector<double>& values) {
  double sum = 0.0;
  for (double x : values) sum += x / static_cast<double>(values.size());
  return sum;
}

// The sample standard deviation of misfits (0 for fewer than two).
double StandardDeviation(const std::vector<double>& values) {
  if (values.size() < 2) return 0.0;
  const double n = static_cast<double>(values.size()), mean = Mean(values);
  double var = 0.0;
  for (double x : values) var += (x - mean) * (x - mean) / (n - 1.0);
  return std::sqrt(var);
}

double Norm2(const Vector& v) {
  double s = 0.0;
  for (double x : v) s += x * x;
  return s;
}

// The model's side of a comparison, as observables (those the recording lacks are not in it).
std::vector<Observable> Simulated(const Misfit& m) {
  std::vector<Observable> out;
  for (const MisfitTerm& t : m.terms) {
    out.push_back(t.recording);
    out.back().value = t.simulation;
  }
  return out;
}

}  // namespace

namespace detail {

// Broyden's update of the Jacobian `columns` with a step `dx` that changed the mean residual by `dr`
// (see refinement.hpp). Where the module and the friction trade off, the first step's friction
// signature (taken at the baseline) is what is wrong, and the step along it shows by how much. In the
// scaled parameters y_j = s_j dx_j (s_j the column's norm) the columns are c_j / s_j, and the least
// change that predicts `dr` adds miss y_j / |y|^2 to each, with miss = dr - J dx: back in x, c_j gains
// miss s_j y_j / |y|^2. (An earlier version added miss y_j / (s_j |y|^2), which makes up only
// |dx|^2 / |y|^2 of the miss: with columns of norms far from 1 it barely moved the Jacobian. The
// full-size second steps in the README up to 243298e were taken with it.)
void BroydenUpdate(std::vector<Vector>* columns, const Vector& dx, const Vector& dr) {
  std::vector<Vector>& c = *columns;
  const std::size_t n = c.size(), keys = dr.size();
  Vector scale(n, 1.0), y(n, 0.0);  // the columns' norms; the step in the scaled parameters
  double yy = 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    const double norm = std::sqrt(Norm2(c[j]));
    if (norm > 0.0) scale[j] = norm;
    y[j] = dx[j] * scale[j];
    yy += y[j] * y[j];
  }
  if (!(yy > 0.0)) return;
  for (std::size_t k = 0; k < keys; ++k) {
    double miss = dr[k];  // what the step did, less what the Jacobian predicted
    for (std::size_t j = 0; j < n; ++j) miss -= c[j][k] * dx[j];
    for (std::size_t j = 0; j < n; ++j) c[j][k] += miss * y[j] * scale[j] / yy;
  }
}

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

std::vector<Observable> MeanRun(const std::vector<std::vector<Observable>>& runs) {
  std::map<std::string, std::pair<Observable, int>> sum;
  std::vector<std::string> order;
  for (const auto& run : runs) {
    for (const Observable& o : run) {
      auto [it, fresh] = sum.try_emplace(Key(o), o, 0);
      if (fresh) {
        order.push_back(Key(o));
        it->second.first.value = 0.0;
      }
      it->second.first.value += o.value;
      ++it->second.second;
    }
  }
  std::vector<Observable> out;
  for (const std::string& k : order) {
    out.push_back(sum.at(k).first);
    out.back().value /= static_cast<double>(sum.at(k).second);
  }
  return out;
}

namespace {

// The weighted residual sqrt(w) z of each of the recording's observables, in the order of `keys`; one
// the run lacks takes `fallback`'s (no change).
Vector Residual(const Misfit& m, const std::vector<std::string>& keys, const Vector* fallback) {
  std::map<std::string, double> by_key;
  for (const MisfitTerm& t : m.terms) by_key[Key(t.recording)] = std::sqrt(t.weight) * t.z;
  Vector v(keys.size(), 0.0);
  for (std::size_t k = 0; k < keys.size(); ++k) {
    const auto it = by_key.find(keys[k]);
    v[k] = it != by_key.end() ? it->second : fallback ? (*fallback)[k] : 0.0;
  }
  return v;
}

// min over x of |r + sum_j x_j c_j|^2 (normal equations, at most a few columns); x_0 >= 0 when
// `first_nonnegative` (a module can only be added). Returns x; `left` gets the residual's norm^2.
// `first_noise`, the expected part of |c_0|^2 that is c_0's noise, is taken out of the normal equations
// (errors in the variables: the noise would shrink x_0), down to at most half of |c_0|^2.
Vector LeastSquares(const Vector& r, const std::vector<Vector>& columns, bool first_nonnegative, double* left,
                    double first_noise = 0.0) {
  const std::size_t m = columns.size();
  Vector x(m, 0.0);
  const auto solve = [&](std::size_t from) {
    const std::size_t n = m - from;
    std::vector<Vector> a(n, Vector(n + 1, 0.0));
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t j = 0; j < n; ++j) {
        for (std::size_t k = 0; k < r.size(); ++k) a[i][j] += columns[from + i][k] * columns[from + j][k];
      }
      for (std::size_t k = 0; k < r.size(); ++k) a[i][n] -= columns[from + i][k] * r[k];
      a[i][i] += 1e-12 * (1.0 + a[i][i]);
    }
    if (from == 0 && n > 0 && first_noise > 0.0) a[0][0] -= std::min(first_noise, 0.5 * a[0][0]);
    for (std::size_t i = 0; i < n; ++i) {  // Gauss-Jordan with partial pivoting
      std::size_t p = i;
      for (std::size_t q = i + 1; q < n; ++q) {
        if (std::abs(a[q][i]) > std::abs(a[p][i])) p = q;
      }
      std::swap(a[i], a[p]);
      if (a[i][i] == 0.0) continue;
      for (std::size_t q = 0; q < n; ++q) {
        if (q == i) continue;
        const double f = a[q][i] / a[i][i];
        for (std::size_t c = i; c <= n; ++c) a[q][c] -= f * a[i][c];
      }
    }
    std::fill(x.begin(), x.end(), 0.0);
    for (std::size_t i = 0; i < n; ++i) x[from + i] = a[i][i] != 0.0 ? a[i][n] / a[i][i] : 0.0;
  };
  if (m > 0) solve(0);
  if (m > 0 && first_nonnegative && x[0] < 0.0) solve(1);
  Vector res = r;
  for (std::size_t j = 0; j < m; ++j) {
    for (std::size_t k = 0; k < r.size(); ++k) res[k] += x[j] * columns[j][k];
  }
  if (left) *left = Norm2(res);
  return x;
}

// `v` less its least-squares part along the ordinary parameters' signatures (what they cannot take up).
Vector WithoutOrdinary(Vector v, const std::vector<Vector>& ordinary) {
  if (ordinary.empty()) return v;
  const Vector x = LeastSquares(v, ordinary, false, nullptr);
  for (std::size_t c = 0; c < ordinary.size(); ++c) {
    for (std::size_t k = 0; k < v.size(); ++k) v[k] += x[c] * ordinary[c][k];
  }
  return v;
}

// The standard deviation of the first coefficient x_0 of the least-squares step min |r + A x|^2, to
// first order, when r's noise is independent with the variance `noise` gives each key, and the first
// column's with the variance `column_noise` gives it: from r, [(A'A)^-1 A'CA (A'A)^-1]_00; from the
// column, a change d of it moves x_0 by -sum_k d_k (G_00 left_k + x_0 p_k), with G = (A'A)^-1, p the
// first row of G A' and `left` the residual after the step.
double StepDeviation(const std::vector<Vector>& columns, const std::map<std::string, double>& noise,
                     const std::map<std::string, double>& column_noise, const std::vector<std::string>& keys,
                     const Vector& left, double x0) {
  const std::size_t n = columns.size();
  std::vector<Vector> ata(n, Vector(n, 0.0)), atca(n, Vector(n, 0.0));
  for (std::size_t a = 0; a < n; ++a) {
    for (std::size_t b = 0; b < n; ++b) {
      for (std::size_t k = 0; k < keys.size(); ++k) {
        ata[a][b] += columns[a][k] * columns[b][k];
        atca[a][b] += columns[a][k] * columns[b][k] * noise.at(keys[k]);
      }
    }
  }
  // The first row of (A'A)^-1: min |e + sum_b y_b M_b|^2 with M_b A'A's columns and e = -e_0 gives
  // y = (A'A)^-1 e_0, which (A'A being symmetric) is that row.
  Vector e(n, 0.0);
  e[0] = -1.0;
  const Vector row = LeastSquares(e, ata, false, nullptr);
  double var = 0.0;
  for (std::size_t a = 0; a < n; ++a) {
    for (std::size_t b = 0; b < n; ++b) var += row[a] * atca[a][b] * row[b];
  }
  for (std::size_t k = 0; k < keys.size(); ++k) {
    double pk = 0.0;
    for (std::size_t a = 0; a < n; ++a) pk += row[a] * columns[a][k];
    const double g = row[0] * left[k] + x0 * pk;
    var += column_noise.at(keys[k]) * g * g;
  }
  return std::sqrt(std::max(var, 0.0));
}

// One observable's uncertainty as the per-name test draws it: the measurement's variance, the model's
// scatter's (half its own sample variance and half its name's mean, as sigma takes it), and the
// packings that sample variance is from (0: none).
struct Variances {
  double measurement = 0.0;
  double model = 0.0;
  int packings = 0;
};

// The recording's observables with the model's scatter between the packings `runs` in their sigma
// (see the header), the spread by name, and each observable's variances by name.
std::vector<Observable> WithModelSpread(const std::vector<Observable>& recording,
                                        const std::vector<std::vector<Observable>>& runs,
                                        std::vector<Spread>* spread,
                                        std::map<std::string, std::vector<Variances>>* variances) {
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

// The standard normal's upper quantile at probability p (Acklam's rational approximation, tail branch;
// p < 0.02 here).
double NormalUpperQuantile(double p) {
  const double q = std::sqrt(-2.0 * std::log(p));
  const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                      -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00, 3.754408661907416e+00};
  return -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
         ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
}

// The upper tail quantile of chi^2 with n degrees of freedom at probability p (Wilson-Hilferty).
double ChiSquareQuantile(double n, double p) {
  const double a = 2.0 / (9.0 * n);
  const double c = 1.0 - a + NormalUpperQuantile(p) * std::sqrt(a);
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

// The per-name test's probability: 1 % over the number of names (a localised effect, say in the
// pauses only, which the mean over all names dilutes, is still seen).
double PerNameLevel(const std::map<std::string, std::vector<Variances>>& variances) {
  return 0.01 / static_cast<double>(std::max<std::size_t>(1, variances.size()));
}

// Each name's quantile (NameQuantile) at the per-name level.
std::map<std::string, double> NameQuantiles(const std::map<std::string, std::vector<Variances>>& variances) {
  const double p = PerNameLevel(variances);
  std::map<std::string, double> q;
  for (const auto& [name, terms] : variances) q[name] = NameQuantile(name, terms, p);
  return q;
}

// chi^2's quantiles for the same names at the same probability: what the test would be were the
// model's scatter known.
std::map<std::string, double> KnownScatterQuantiles(
    const std::map<std::string, std::vector<Variances>>& variances) {
  const double p = PerNameLevel(variances);
  std::map<std::string, double> q;
  for (const auto& [name, terms] : variances) {
    q[name] = ChiSquareQuantile(static_cast<double>(terms.size()), p);
  }
  return q;
}

// The name whose sum of z^2 lies furthest beyond its quantile (`sum` gets it). Empty if none.
std::string SignificantName(const Misfit& m, const std::map<std::string, double>& quantiles,
                            double* sum = nullptr) {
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

// The parameter a step `step` along a module's signature at `probe` suggests: for a range from 0 (the
// module's off state), step times the probe. For a range in decades, a step above 1 (more effect than
// the probe gave) moves the value the way the effect grows, by log(step), at most a third of the range.
double StepEstimate(const ModuleParameter& p, double probe, double step) {
  const auto to_u = [&p](double v) { return p.log_scale ? std::log(v) : v; };
  const auto from_u = [&p](double u) { return p.log_scale ? std::exp(u) : u; };
  const double third = (to_u(p.hi) - to_u(p.lo)) / 3.0;
  const double u = p.log_scale
                       ? to_u(probe) + p.grows * std::clamp(std::log(std::max(step, 1e-300)), -third, third)
                       : step * probe;
  return std::clamp(from_u(u), p.lo, p.hi);
}

// A measured point of the fit (step 6): the module at u (in the fit's space), the ordinary parameters
// as it was run with them.
struct FitRun {
  double u;
  Vector z;         // the weighted residual sqrt(w) z
  double profiled;  // the misfit with the ordinary parameters refitted about those it was run with
  Vector steps;     // the ordinary parameters' fitted steps (those it was run with included)
  Vector applied;   // the ordinary parameters' steps it was run with
  Misfit misfit;    // measured, the ordinary parameters as it was run with them
  std::string label;
  ModelChange change;  // what it was run with
  // The ordinary parameters' signatures its profile is on: the baseline's, each scaled by the gain a
  // point measured again showed (see recentring in Explain).
  std::vector<Vector> columns;
};

// The parabola through three points of the profiled misfit (a < b < c in u), if it opens upwards:
// its vertex u, and optionally its curvature k (misfit = k (u - vertex)^2 + its minimum).
bool Vertex(const FitRun& a, const FitRun& b, const FitRun& c, double* u, double* curvature = nullptr) {
  const double m = (b.u - a.u) * (b.profiled - c.profiled), n = (b.u - c.u) * (b.profiled - a.profiled);
  const double den = m - n;
  // Upwards: b below the chord from a to c.
  const double chord = a.profiled + (c.profiled - a.profiled) * (b.u - a.u) / (c.u - a.u);
  if (den == 0.0 || !(b.profiled < chord)) return false;
  *u = b.u - 0.5 * ((b.u - a.u) * m - (b.u - c.u) * n) / den;
  if (curvature) {
    *curvature =
        ((c.profiled - b.profiled) / (c.u - b.u) - (b.profiled - a.profiled) / (b.u - a.u)) / (c.u - a.u);
  }
  return std::isfinite(*u);
}

// The standard deviation, in u, of the vertex of the parabola through q[b] and its neighbours (its
// curvature `curvature`), from two sources. How far the misfit's minimum moves when the recording's
// packing and the model's are other ones: with r(u) = r0 + J (u - u0), a change e of the residual
// moves the minimum of |r|^2 (curvature k = |J|^2) by -J.e / k, where J's direction is `signature`
// (the module's, the ordinary parameters projected out), its size sqrt(k) from the parabola, and e
// scatters as twice the baseline packings' residuals `deviations` about their mean (the recording's
// packing and the model's). And the runs' own chaos, which moves each of the three measured misfits:
// M = |r + e|^2 with e's covariance C (at most the packings' scatter) scatters by
// var M = 4 r.C.r + 2 tr(C^2), and the vertex moves with each (linearised). NaN for a zero signature.
double VertexDeviation(const std::vector<FitRun>& q, std::size_t b, double curvature, const Vector& signature,
                       const std::vector<Vector>& deviations) {
  const double norm = std::sqrt(Norm2(signature));
  if (!(norm > 0.0)) return NAN;
  const auto dot = [](const Vector& x, const Vector& y) {
    double sum = 0.0;
    for (std::size_t k = 0; k < x.size(); ++k) sum += x[k] * y[k];
    return sum;
  };
  const double n1 = static_cast<double>(deviations.size() - 1);
  double along_j = 0.0, r_c_r = 0.0, tr_c2 = 0.0;
  for (const Vector& d : deviations) {
    const double dj = dot(signature, d), dr = dot(q[b].z, d);
    along_j += dj * dj / n1;
    r_c_r += dr * dr / n1;
    for (const Vector& other : deviations) {
      const double g = dot(d, other);
      tr_c2 += g * g / (n1 * n1);
    }
  }
  const double sigma_m = std::sqrt(4.0 * r_c_r + 2.0 * tr_c2);
  double chaos_var = 0.0, v0 = 0.0;
  if (sigma_m > 0.0 && Vertex(q[b - 1], q[b], q[b + 1], &v0)) {
    const double eps = 1e-3 * sigma_m;
    for (std::size_t i = b - 1; i <= b + 1; ++i) {
      FitRun a = q[b - 1], m = q[b], c = q[b + 1];
      (i == b - 1 ? a : i == b ? m : c).profiled += eps;
      double v = 0.0;
      const double shift = Vertex(a, m, c, &v) ? (v - v0) / eps * sigma_m : q[b + 1].u - q[b - 1].u;
      chaos_var += shift * shift;
    }
  }
  return std::sqrt(2.0 * along_j / (norm * norm * curvature) + chaos_var);
}

// The module's value from the fit's runs by regression, observable by observable: each run's weighted
// residual, less the ordinary parameters' steps it was run with (along their signatures), is fitted by
// a straight line in u over the `keep` runs nearest the best in u; the estimate is the u and the
// ordinary steps that bring those lines nearest zero (least squares). A run's misfit sums the chaos of
// every observable, and the parabola through three runs' misfits moves with all of it; here each
// observable counts as far as it moves with the module, and one that only carries chaos drops out. (On
// the full-size contact-creep case the four pause drops were 23-26 % at tau = 1 ms, 29-33 % at 0.65
// and 36-37 % in the recording, at 0.5; the fit's runs at 0.55-0.70 ms scored 0.48-0.83 in no order,
// and the vertex was 0.646, the regression 0.505.)
// Its standard deviation, to first order: from each line's noise (its scatter about the line, in the
// intercept and the slope), and, as in VertexDeviation, from the recording's packing and the model's
// (`deviations`, the baseline packings' residuals about their mean) along the slopes' direction.
struct RegressionEstimate {
  bool ok = false;
  double u = 0.0;
  Vector steps;               // the ordinary parameters' steps at u
  double sd = NAN;            // u's standard deviation
  double lo = 0.0, hi = 0.0;  // the span of u the runs it is from cover
  std::size_t runs = 0;
  Vector slope;        // each observable's line's slope in u (the module's column, the ordinary held)
  Vector slope_noise;  // and its variance
};

RegressionEstimate EstimateByRegression(const std::vector<FitRun>& q, std::size_t best,
                                        const std::vector<Vector>& ordinary,
                                        const std::vector<Vector>& deviations, std::size_t keep) {
  RegressionEstimate e;
  std::vector<const FitRun*> near;
  for (const FitRun& x : q) near.push_back(&x);
  const double ub = q[best].u;
  std::stable_sort(near.begin(), near.end(), [ub](const FitRun* a, const FitRun* b) {
    return std::abs(a->u - ub) < std::abs(b->u - ub);
  });
  if (near.size() > keep) near.resize(keep);
  const std::size_t n = near.size();
  if (n < 3) return e;
  double mean_u = 0.0;
  e.lo = e.hi = near.front()->u;
  for (const FitRun* x : near) {
    mean_u += x->u / static_cast<double>(n);
    e.lo = std::min(e.lo, x->u);
    e.hi = std::max(e.hi, x->u);
  }
  double sxx = 0.0;
  for (const FitRun* x : near) sxx += (x->u - mean_u) * (x->u - mean_u);
  if (!(sxx > 0.0)) return e;
  const std::size_t m = near.front()->z.size();
  Vector a(m, 0.0), slope(m, 0.0), scatter(m, 0.0);
  std::vector<Vector> y(n, Vector(m, 0.0));
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t k = 0; k < m; ++k) {
      double v = near[i]->z[k];
      for (std::size_t j = 0; j < ordinary.size(); ++j) v -= ordinary[j][k] * near[i]->applied[j];
      y[i][k] = v;
      a[k] += v / static_cast<double>(n);
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t k = 0; k < m; ++k) slope[k] += (near[i]->u - mean_u) * (y[i][k] - a[k]) / sxx;
  }
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t k = 0; k < m; ++k) {
      const double r = y[i][k] - a[k] - slope[k] * (near[i]->u - mean_u);
      scatter[k] += r * r / static_cast<double>(n - 2);
    }
  }
  std::vector<Vector> columns = {slope};
  columns.insert(columns.end(), ordinary.begin(), ordinary.end());
  // The slopes' noise adds sum s^2 / Sxx to |slope|^2 on average, which would pull the estimate towards
  // the runs' mean u: it is taken out.
  double slope_noise = 0.0;
  for (std::size_t k = 0; k < m; ++k) slope_noise += scatter[k] / sxx;
  Vector x = LeastSquares(a, columns, false, nullptr, slope_noise);
  // The ordinary parameters' steps are kept within the steps the runs were made with, and half their
  // span (at least one step) beyond: where the module trades off against the friction (rolling
  // resistance moves it by tens of degrees), the module's slope and the friction's signature are nearly
  // parallel, and the joint step can run far along them (on the full-size rolling-resistance case, to
  // the friction's lower bound). A step held at its bound is moved into the target, and the others
  // (the module's among them) are fitted again.
  {
    Vector held(ordinary.size(), NAN);
    bool any = false;
    for (std::size_t j = 0; j < ordinary.size(); ++j) {
      double lo = near.front()->applied[j], hi = lo;
      for (const FitRun* r : near) {
        lo = std::min(lo, r->applied[j]);
        hi = std::max(hi, r->applied[j]);
      }
      const double reach = std::max(0.5 * (hi - lo), 1.0);
      const double s = x[1 + j];
      if (s < lo - reach || s > hi + reach) {
        held[j] = std::clamp(s, lo - reach, hi + reach);
        any = true;
      }
    }
    if (any) {
      Vector target = a;
      std::vector<Vector> free_columns = {slope};
      std::vector<std::size_t> free;
      for (std::size_t j = 0; j < ordinary.size(); ++j) {
        if (std::isnan(held[j])) {
          free_columns.push_back(ordinary[j]);
          free.push_back(j);
        } else {
          for (std::size_t k = 0; k < m; ++k) target[k] += held[j] * ordinary[j][k];
        }
      }
      const Vector refit = LeastSquares(target, free_columns, false, nullptr, slope_noise);
      x[0] = refit[0];
      for (std::size_t j = 0; j < ordinary.size(); ++j) x[1 + j] = held[j];
      for (std::size_t f = 0; f < free.size(); ++f) x[1 + free[f]] = refit[1 + f];
    }
  }
  Vector left = a;
  for (std::size_t j = 0; j < columns.size(); ++j) {
    for (std::size_t k = 0; k < m; ++k) left[k] += x[j] * columns[j][k];
  }
  // The lines' noise: the intercept's variance s^2 / n, the slope's s^2 / Sxx (independent about the
  // mean u), by key as StepDeviation takes them.
  std::vector<std::string> keys(m);
  std::map<std::string, double> noise, column_noise;
  e.slope_noise.resize(m);
  for (std::size_t k = 0; k < m; ++k) {
    keys[k] = std::to_string(k);
    noise[keys[k]] = scatter[k] / static_cast<double>(n);
    e.slope_noise[k] = scatter[k] / sxx;
    column_noise[keys[k]] = e.slope_noise[k];
  }
  const double sd_lines = StepDeviation(columns, noise, column_noise, keys, left, x[0]);
  // The packings': the slopes with the ordinary parameters projected out are J.
  const Vector j = WithoutOrdinary(slope, ordinary);
  const double jj = Norm2(j);
  if (!(jj > 0.0)) return e;
  double along_j = 0.0;
  if (deviations.size() > 1) {
    for (const Vector& d : deviations) {
      double dj = 0.0;
      for (std::size_t k = 0; k < m; ++k) dj += j[k] * d[k];
      along_j += dj * dj / static_cast<double>(deviations.size() - 1);
    }
  }
  e.ok = std::isfinite(x[0]);
  e.u = mean_u + x[0];
  e.steps.assign(x.begin() + 1, x.end());
  e.sd = std::sqrt(sd_lines * sd_lines + 2.0 * along_j / (jj * jj));
  e.runs = n;
  e.slope = slope;
  return e;
}

// The baseline's and the fitted model's mean runs (each observable's mean over their packings) on one
// yardstick, the baseline's: sigma^2 = sigma_recording^2 + 2 s_baseline^2, the recording's sigma in
// every per-run comparison. It does not move with the fit: the baseline's mean run scores the same
// whichever module is fitted. (It took the fitted model's scatter too, sigma^2 = sigma_recording^2 +
// s_baseline^2 + s_fitted^2; the fitted model's scatter from three packings is known only to a factor
// of several, and on the full-size rolling-resistance case the same baseline runs scored 3.43 in one
// explain and 4.81 in the next.) A module that only widens the scatter is not helped by it: its mean
// run carries more chaos on the same sigma. With what the refinement's step needs of them, per key.
struct MeanRuns {
  std::vector<Observable> common;           // the recording on that sigma
  Misfit before, after;                     // the two mean runs against it
  std::map<std::string, double> noise;      // the variance of the fitted mean run's sqrt(w) z
  std::map<std::string, double> secant;     // and of the difference of the two mean runs'
  std::map<std::string, double> chaos;      // and of the fitted mean run's from its packings' chaos alone
};

// `recording_in` is the recording as measured, `recording` with the baseline's scatter in its sigma
// (the same order).
MeanRuns CompareMeanRuns(const std::vector<Observable>& recording_in,
                         const std::vector<Observable>& recording,
                         const std::vector<std::vector<Observable>>& base_runs,
                         const std::vector<std::vector<Observable>>& fitted_runs) {
  MeanRuns m;
  std::vector<Spread> fitted_spread;
  std::map<std::string, std::vector<Variances>> fitted_variances;
  const std::vector<Observable> with_fitted =
      WithModelSpread(recording_in, fitted_runs, &fitted_spread, &fitted_variances);
  m.common = recording;
  const double runs = static_cast<double>(fitted_runs.size());
  for (std::size_t k = 0; k < m.common.size(); ++k) {
    const double f = with_fitted[k].sigma, b = recording[k].sigma, rec = recording_in[k].sigma;
    const double c2 = b * b;
    const std::string key = Key(m.common[k]);
    // The recording's measurement and chaos, and the mean run's chaos, with the fitted model's
    // scatter taken for both (it is the model the refinement is about): s_f^2 (1 + 1/K).
    const double s2 = 0.5 * (f * f - rec * rec);
    m.noise[key] = (rec * rec + s2 * (1.0 + 1.0 / runs)) / c2;
    m.secant[key] = (s2 + 0.5 * (b * b - rec * rec)) / runs / c2;
    m.chaos[key] = s2 / runs / c2;
  }
  m.before = CompareObservables(m.common, MeanRun(base_runs));
  m.after = CompareObservables(m.common, MeanRun(fitted_runs));
  for (const MisfitTerm& term : m.after.terms) {  // as sqrt(w) z is
    m.noise[Key(term.recording)] *= term.weight;
    m.secant[Key(term.recording)] *= term.weight;
    m.chaos[Key(term.recording)] *= term.weight;
  }
  return m;
}

// The standard deviation of the difference between the misfits of two mean runs near the fitted model of
// `m` (its mean residual `r`), each with the fitted mean run's chaos c_k per key and the recording's noise
// common to both: d = sum_k (r_k + e_k)^2 - (r_k + e'_k)^2, var d = sum_k 8 r_k^2 c_k + 8 c_k^2.
double MeanRunDifferenceDeviation(const MeanRuns& m, const std::vector<std::string>& keys, const Vector& r) {
  double v = 0.0;
  for (std::size_t k = 0; k < keys.size(); ++k) {
    const auto it = m.chaos.find(keys[k]);
    if (it == m.chaos.end()) continue;
    v += 8.0 * r[k] * r[k] * it->second + 8.0 * it->second * it->second;
  }
  return std::sqrt(v);
}

// The refinement's Gauss-Newton steps (step 7 in the header), in the parameters x = [u, the ordinary
// parameters' steps], on the mean runs' residuals (on the baseline's sigma).
struct RefinementStep {
  double du = 0.0;  // the module's step in u
  Vector ordinary;  // the ordinary parameters' steps
  double sd = 0.0;  // the step's standard deviation (StepDeviation)
};

// The first step's Jacobian: the secant from the baseline's mean run (the module off, at a distance
// `du` in u) to the fitted model's, with the ordinary parameters' signatures `ordinary` (per step, on
// the baseline's sigma) as their columns; `applied` are the ordinary steps the fitted model was run
// with, taken out of the secant.
std::vector<Vector> FirstJacobian(const MeanRuns& m, const std::vector<std::string>& keys,
                                  const std::vector<Vector>& ordinary, const Vector& applied, double du) {
  const Vector rb = Residual(m.before, keys, nullptr);
  const Vector rf = Residual(m.after, keys, nullptr);
  std::vector<Vector> columns = ordinary;
  columns.insert(columns.begin(), Vector(keys.size(), 0.0));
  for (std::size_t k = 0; k < keys.size(); ++k) {
    double d = rf[k] - rb[k];
    for (std::size_t j = 0; j < ordinary.size(); ++j) d -= columns[1 + j][k] * applied[j];
    columns[0][k] = d / du;
  }
  return columns;
}

// The variance of the secant's column per unit of u, per key: the secant over a distance `du` in u.
std::map<std::string, double> SecantNoise(const MeanRuns& m, double du) {
  std::map<std::string, double> column_noise;
  for (const auto& [key, v] : m.secant) column_noise[key] = v / (du * du);
  return column_noise;
}

// One Gauss-Newton step min |r + J x|^2 from the model whose mean residual is `r`, J's columns
// `columns` (the module's per unit of u first). The standard deviation is from the mean residual's
// noise (`m`) and the module column's, `column_noise` per key (SecantNoise, or the regression's).
RefinementStep GaussNewtonStep(const MeanRuns& m, const std::vector<std::string>& keys, const Vector& r,
                               const std::vector<Vector>& columns,
                               const std::map<std::string, double>& column_noise) {
  const Vector x = LeastSquares(r, columns, false, nullptr);
  Vector left = r;
  for (std::size_t j = 0; j < columns.size(); ++j) {
    for (std::size_t k = 0; k < keys.size(); ++k) left[k] += x[j] * columns[j][k];
  }
  RefinementStep step;
  step.du = x[0];
  step.ordinary.assign(x.begin() + 1, x.end());
  step.sd = StepDeviation(columns, m.noise, column_noise, keys, left, x[0]);
  return step;
}

// The Jacobian fitted through the refinement's mean runs (step 7 in the header): each key's residual a
// plane in the parameters, r_k(x) = a_k + sum_j J_jk (x_j - x0_j), by least squares over `points` (the
// parameters each mean run was run with, and its residual) about `x0`. Every key's fit has the same
// design D (a row [1, x_i - x0] per point), so (D'D)^-1 is taken once; `variance` gets its diagonal's
// parameter part, what a point's residual variance becomes in each column's. Returns false when the
// points do not determine the plane (fewer than the parameters and one, or not spanning them).
struct MeanRunPlane {
  Vector intercept;
  std::vector<Vector> columns;
  Vector variance;
};

bool FitMeanRunPlane(const std::vector<std::pair<Vector, Vector>>& points, const Vector& x0,
                     MeanRunPlane* out) {
  const std::size_t n = x0.size() + 1, keys = points.empty() ? 0 : points.front().second.size();
  if (points.size() < n || keys == 0) return false;
  std::vector<Vector> rows;
  for (const auto& [x, residual] : points) {
    Vector d(n, 1.0);
    for (std::size_t j = 0; j + 1 < n; ++j) d[j + 1] = x[j] - x0[j];
    rows.push_back(d);
  }
  // (D'D)^-1 by Gauss-Jordan; a pivot below 1e-9 of its diagonal's is a direction the points do not span.
  std::vector<Vector> a(n, Vector(2 * n, 0.0));
  for (std::size_t i = 0; i < n; ++i) {
    for (const Vector& d : rows) {
      for (std::size_t j = 0; j < n; ++j) a[i][j] += d[i] * d[j];
    }
    a[i][n + i] = 1.0;
  }
  for (std::size_t i = 0; i < n; ++i) {
    std::size_t pivot = i;
    for (std::size_t q = i + 1; q < n; ++q) {
      if (std::abs(a[q][i]) > std::abs(a[pivot][i])) pivot = q;
    }
    const double diagonal = a[i][i];
    std::swap(a[i], a[pivot]);
    if (!(std::abs(a[i][i]) > 1e-9 * std::max(diagonal, 1e-300))) return false;
    const double inv = 1.0 / a[i][i];
    for (double& v : a[i]) v *= inv;
    for (std::size_t q = 0; q < n; ++q) {
      if (q == i) continue;
      const double f = a[q][i];
      for (std::size_t c = 0; c < 2 * n; ++c) a[q][c] -= f * a[i][c];
    }
  }
  out->intercept.assign(keys, 0.0);
  out->columns.assign(n - 1, Vector(keys, 0.0));
  out->variance.assign(n - 1, 0.0);
  for (std::size_t j = 0; j + 1 < n; ++j) out->variance[j] = a[j + 1][n + j + 1];
  for (std::size_t i = 0; i < points.size(); ++i) {
    // Point i's weight in each coefficient: (D'D)^-1 d_i.
    Vector w(n, 0.0);
    for (std::size_t b = 0; b < n; ++b) {
      for (std::size_t c = 0; c < n; ++c) w[b] += a[b][n + c] * rows[i][c];
    }
    const Vector& residual = points[i].second;
    for (std::size_t k = 0; k < keys; ++k) {
      out->intercept[k] += w[0] * residual[k];
      for (std::size_t j = 0; j + 1 < n; ++j) out->columns[j][k] += w[j + 1] * residual[k];
    }
  }
  return true;
}

// What the ordinary parameters alone would leave of the baseline's mean run (their signatures `ordinary`,
// per step on the baseline's sigma, fitted to its mean residual by least squares): their linear
// prediction.
double OrdinaryOnMeanRun(const MeanRuns& m, const std::vector<std::string>& keys,
                         const std::vector<Vector>& ordinary) {
  const Vector rb = Residual(m.before, keys, nullptr);
  double left = Norm2(rb);
  if (!ordinary.empty()) LeastSquares(rb, ordinary, false, &left);
  return left;
}

}  // namespace

std::vector<Unreached> UnreachedObservables(const std::vector<Observable>& recording,
                                            const std::vector<std::vector<Observable>>& runs,
                                            double min_distance) {
  std::map<std::string, std::vector<double>> values;
  for (const auto& run : runs) {
    for (const Observable& o : run) values[Key(o)].push_back(o.value);
  }
  std::vector<Unreached> out;
  for (const Observable& o : recording) {
    const auto it = values.find(Key(o));
    if (it == values.end() || it->second.size() < 5) continue;
    const std::vector<double>& v = it->second;
    Unreached u;
    u.recording = o;
    u.runs = static_cast<int>(v.size());
    u.runs_lo = *std::min_element(v.begin(), v.end());
    u.runs_hi = *std::max_element(v.begin(), v.end());
    u.runs_mean = Mean(v);
    u.runs_sd = StandardDeviation(v);
    u.distance = (o.value - u.runs_mean) / std::sqrt(u.runs_sd * u.runs_sd + o.sigma * o.sigma);
    const bool beyond = o.value < u.runs_lo - o.sigma || o.value > u.runs_hi + o.sigma;
    if (beyond && std::abs(u.distance) >= min_distance) out.push_back(u);
  }
  std::stable_sort(out.begin(), out.end(), [](const Unreached& a, const Unreached& b) {
    return std::abs(a.distance) > std::abs(b.distance);
  });
  return out;
}

namespace {

ExplainResult ExplainOn(const std::vector<Observable>& recording_in, const MeasureModel& measure,
                        const ExplainOptions& options) {
  ExplainResult r;
  // The outcomes of runs on `packings` (OnPackings's requests, measured together). A run that fails is
  // reported as `what`'s and left out: the result holds the runs that ran, and `ran` (if given) gets
  // their packings.
  const auto ran_on_packings = [&](std::vector<RunOutcome> outcomes, const std::vector<int>& packings,
                                   const std::string& what, std::vector<int>* ran) {
    std::vector<std::vector<Observable>> runs;
    for (std::size_t j = 0; j < outcomes.size(); ++j) {
      if (outcomes[j].error) {
        std::fprintf(stderr, "explain: %s on packing %d failed (%s); it is left out\n", what.c_str(),
                     packings[j], outcomes[j].failure.c_str());
      } else {
        runs.push_back(std::move(outcomes[j].observables));
        if (ran) ran->push_back(packings[j]);
      }
      ++r.measurements;
    }
    return runs;
  };
  // The model with `change` on each of `packings` (OnPackings's labels).
  const auto on_packings = [&](const ModelChange& change, const std::string& label,
                               const std::vector<int>& packings, const std::string& what,
                               std::vector<int>* ran) {
    return ran_on_packings(MeasureRuns(measure, OnPackings(change, label, packings), options.schedule),
                           packings, what, ran);
  };
  // 1. Baseline on its packings (the first must run).
  std::vector<std::vector<Observable>> base_runs;
  std::vector<int> base_packings;  // the realisation each of base_runs is on
  {
    std::vector<int> all;
    for (int k = 0; k < std::max(1, options.realisations); ++k) all.push_back(k);
    std::vector<RunOutcome> outcomes =
        MeasureRuns(measure, OnPackings({}, "baseline", all), options.schedule);
    if (outcomes.front().error) std::rethrow_exception(outcomes.front().error);
    base_runs = ran_on_packings(std::move(outcomes), all, "the baseline", &base_packings);
  }
  r.realisations = static_cast<int>(base_runs.size());
  std::map<std::string, std::vector<Variances>> variances;
  r.recording = WithModelSpread(recording_in, base_runs, &r.spread, &variances);
  const std::map<std::string, double> quantiles = NameQuantiles(variances);
  for (Spread& g : r.spread) g.quantile = quantiles.at(g.name);
  const std::vector<Observable>& recording = r.recording;
  if (base_runs.size() > 1) r.baseline_mean_run = CompareObservables(recording, MeanRun(base_runs)).chi2;
  // Each packing's misfit, compared once: the first is "before", and all of them give the misfit's
  // scatter and (in the fit's interval) the residual's.
  std::vector<Misfit> base_misfits;
  for (const auto& run : base_runs) {
    base_misfits.push_back(CompareObservables(recording, run));
    r.baseline_misfits.push_back(base_misfits.back().chi2);
  }
  r.before = base_misfits.front();
  r.misfit_scatter = StandardDeviation(r.baseline_misfits);
  if (r.before.terms.empty()) throw ObservableError("explain: the recording and the model share no observable");
  r.after = r.before;
  r.after_label = "baseline";
  r.located = RankMisfit(r.before);
  if (r.before.chi2 < options.significant_chi2 && SignificantName(r.before, quantiles).empty()) {
    r.verdict = "no significant mismatch";
    r.reason = "the model's misfit is " + Number(r.before.chi2) +
               " (mean squared residual in units of the uncertainty, the model's own scatter included), below " +
               Number(options.significant_chi2) + ", and no observable's mismatch is significant alone";
    // A name that only the few packings keep from being significant: more of them would tell.
    double z2 = 0.0;
    const std::map<std::string, double> known = KnownScatterQuantiles(variances);
    const std::string hint = SignificantName(r.before, known, &z2);
    if (!hint.empty()) {
      r.reason += "; but " + hint + "'s sum of z^2 (" + Number(z2) +
                  ") would be significant were the model's scatter known (beyond " + Number(known.at(hint)) +
                  "; " + Number(quantiles.at(hint)) + " for a scatter from " +
                  std::to_string(r.realisations) + " packings): more packings of the baseline would tell";
    }
    return r;
  }
  std::vector<std::string> keys;
  for (const MisfitTerm& t : r.before.terms) keys.push_back(Key(t.recording));
  const Vector base = Residual(r.before, keys, nullptr);
  const double norm2 = Norm2(base);
  std::vector<Vector> base_residuals;  // each baseline packing's, in the order of base_runs
  for (const Misfit& m : base_misfits) base_residuals.push_back(Residual(m, keys, &base));

  // 4. The ordinary parameters' signatures (per step) and what they explain alone. Each is probed on
  // every baseline packing, and its signature is the mean of the pairs' differences: one pair carries
  // two runs' chaos, every module's fit profiles the friction out along the signature, and a concealed
  // effect is hidden by the friction. (On the full-size wall case on other packings, the refined value
  // went from 0.401, not kept, to 0.596 for 0.6.)
  // The modules' probes (step 5) do not depend on these: both are measured together.
  const auto& catalogue = PhysicsCatalogue();
  std::vector<const ModuleInfo*> tried;  // the modules probed, in the catalogue's order
  for (const ModuleInfo& info : catalogue) {
    if (options.modules.empty() ||
        std::find(options.modules.begin(), options.modules.end(), info.name) != options.modules.end()) {
      tried.push_back(&info);
    }
  }
  // A module's probe: its first parameter at the value given, or its default.
  const auto probe_of = [&](const ModuleInfo& info) {
    const ModuleParameter& p = info.parameters.front();
    const auto given = options.probes.find(info.name);
    return given != options.probes.end() ? std::clamp(given->second, p.lo, p.hi) : p.value;
  };
  std::vector<RunOutcome> probe_outcomes;  // the friction's probes on every packing, then each module's
  std::map<std::string, RunRequest> probe_runs;  // module -> the run its counted probe is
  {
    std::vector<RunRequest> requests;
    for (const OrdinaryParameter& p : options.ordinary) {
      ModelChange c;
      c.settings[p.key] = p.value + p.step;
      for (RunRequest& q : OnPackings(c, "probe " + p.key, base_packings)) requests.push_back(std::move(q));
    }
    for (const ModuleInfo* info : tried) {
      const ModuleParameter& p = info->parameters.front();
      ModelChange c;
      c.modules[info->name][p.name] = probe_of(*info);
      // A given probe is named by its value, so probes of one model at other values keep their own runs.
      requests.push_back({c, options.probes.count(info->name) != 0
                                 ? "probe " + info->name + " " + p.name + "=" + Number(probe_of(*info))
                                 : "probe " + info->name});
      probe_runs[info->name] = requests.back();
    }
    probe_outcomes = MeasureRuns(measure, requests, options.schedule);
  }
  std::size_t next_outcome = 0;
  std::vector<Vector> ordinary;
  for (const OrdinaryParameter& p : options.ordinary) {
    std::vector<int> ran;
    std::vector<RunOutcome> outcomes(
        std::make_move_iterator(probe_outcomes.begin() + static_cast<std::ptrdiff_t>(next_outcome)),
        std::make_move_iterator(probe_outcomes.begin() +
                                static_cast<std::ptrdiff_t>(next_outcome + base_packings.size())));
    next_outcome += base_packings.size();
    const auto runs = ran_on_packings(std::move(outcomes), base_packings, "the probe of " + p.key, &ran);
    Vector s(keys.size(), 0.0);
    for (std::size_t j = 0; j < runs.size(); ++j) {
      const std::size_t k = static_cast<std::size_t>(
          std::find(base_packings.begin(), base_packings.end(), ran[j]) - base_packings.begin());
      const Vector on = Residual(CompareObservables(recording, runs[j]), keys, &base);
      const Vector& off = base_residuals[k];
      for (std::size_t i = 0; i < keys.size(); ++i) {
        s[i] += (on[i] - off[i]) / static_cast<double>(runs.size());
      }
    }
    if (runs.empty()) {
      std::fprintf(stderr, "explain: every probe of %s failed; it is not fitted\n", p.key.c_str());
    }
    ordinary.push_back(s);
  }
  // Steps are kept within the ordinary parameters' ranges by clamping the fitted values.
  const auto ordinary_values = [&](const Vector& steps) {
    std::map<std::string, double> v;
    for (std::size_t j = 0; j < options.ordinary.size(); ++j) {
      const OrdinaryParameter& p = options.ordinary[j];
      v[p.key] = std::clamp(p.value + steps[j] * p.step, p.lo, p.hi);
    }
    return v;
  };
  // A run's change with the ordinary parameters moved by `steps` (kept in their ranges), written as
  // its label says them, so that a run kept under this label is the run; a zero step keeps the
  // model's value. Returns the steps as written.
  const auto with_ordinary = [&](Vector steps, ModelChange* c, std::string* label) {
    for (std::size_t j = 0; j < steps.size(); ++j) {
      if (steps[j] == 0.0) continue;
      const OrdinaryParameter& o = options.ordinary[j];
      const std::string written = Number(std::clamp(o.value + steps[j] * o.step, o.lo, o.hi));
      c->settings[o.key] = std::stod(written);
      steps[j] = (c->settings[o.key] - o.value) / o.step;
      *label += " " + o.key + "=" + written;
    }
    return steps;
  };
  double ordinary_left = norm2;
  const Vector ordinary_steps = LeastSquares(base, ordinary, false, &ordinary_left);
  r.ordinary_explained = norm2 > 0.0 ? std::clamp(1.0 - ordinary_left / norm2, 0.0, 1.0) : 0.0;
  r.ordinary_fit = ordinary_values(ordinary_steps);

  // 5. Attribution: each module's signature against the residual the ordinary parameters leave.
  // The share of that residual a probe whose residual is `z` explains, and (`step`) the best
  // non-negative multiple of its signature z - base, the ordinary parameters refitted with it.
  const auto share_of = [&](const Vector& z, double* step) {
    std::vector<Vector> columns = {Vector(keys.size())};
    for (std::size_t k = 0; k < keys.size(); ++k) columns[0][k] = z[k] - base[k];
    columns.insert(columns.end(), ordinary.begin(), ordinary.end());
    double left = 0.0;
    *step = LeastSquares(base, columns, true, &left)[0];
    return ordinary_left > 0.0 ? std::clamp(1.0 - left / ordinary_left, 0.0, 1.0) : 0.0;
  };
  std::map<std::string, std::pair<Vector, Misfit>> probes;  // module -> its probe's residual and misfit
  for (const ModuleInfo* module : tried) {
    const ModuleInfo& info = *module;
    const ModuleParameter& p = info.parameters.front();
    Attribution a;
    a.module = info.name;
    a.parameter = p.name;
    a.probe = probe_of(info);
    const RunOutcome& outcome = probe_outcomes[next_outcome++];
    ++r.measurements;
    Misfit probe;
    try {
      if (outcome.error) std::rethrow_exception(outcome.error);
      probe = CompareObservables(recording, outcome.observables);
    } catch (const std::exception& e) {
      a.failure = e.what();
      a.chi2_probe = NAN;
      std::fprintf(stderr, "explain: the probe of %s failed (%s); it explains nothing\n", info.name.c_str(),
                   a.failure.c_str());
      r.ranked.push_back(a);
      continue;
    }
    a.chi2_probe = probe.chi2;
    const Vector z = Residual(probe, keys, &base);
    probes[info.name] = {z, probe};
    a.explained = share_of(z, &a.step);
    a.estimate = StepEstimate(p, a.probe, a.step);
    r.ranked.push_back(a);
  }
  // 5b. Concealed probes (see the header): a module whose probe pulls an ordinary parameter far is
  // probed again at the same value with the ordinary parameters where that probe's residual puts them.
  std::map<std::string, Vector> probe_applied;  // module -> the ordinary steps its counted probe was run with
  if (!ordinary.empty()) {
    // The modules that pull far, the farthest first, at most `conceal_probes` of them (each is a run).
    std::vector<std::tuple<double, std::size_t, Vector>> pulling;  // pull, index into r.ranked, steps
    for (std::size_t i = 0; i < r.ranked.size(); ++i) {
      const Attribution& a = r.ranked[i];
      if (!a.failure.empty()) continue;
      const Vector pulled = LeastSquares(probes.at(a.module).first, ordinary, false, nullptr);
      double pull = 0.0;
      for (std::size_t j = 0; j < pulled.size(); ++j)
        pull = std::max(pull, std::abs(pulled[j] - ordinary_steps[j]));
      if (pull > options.conceal_pull) pulling.emplace_back(pull, i, pulled);
    }
    std::stable_sort(pulling.begin(), pulling.end(),
                     [](const auto& x, const auto& y) { return std::get<0>(x) > std::get<0>(y); });
    const std::size_t keep = static_cast<std::size_t>(std::max(0, options.conceal_probes));
    if (pulling.size() > keep) {
      for (std::size_t k = keep; k < pulling.size(); ++k) {
        std::fprintf(stderr,
                     "explain: %s's probe pulls the ordinary parameters by %s steps, but only %d are probed "
                     "again\n",
                     r.ranked[std::get<1>(pulling[k])].module.c_str(),
                     Number(std::get<0>(pulling[k])).c_str(), options.conceal_probes);
      }
      pulling.resize(keep);
    }
    std::vector<RunRequest> requests;
    std::vector<std::size_t> which;  // into r.ranked
    std::vector<Vector> applied_of;  // the ordinary steps each request is run with
    for (const auto& [pull, i, pulled] : pulling) {
      const Attribution& a = r.ranked[i];
      ModelChange c;
      c.modules[a.module][a.parameter] = a.probe;
      std::string label = "probe " + a.module + " " + a.parameter + "=" + Number(a.probe) + " concealed";
      const Vector applied = with_ordinary(pulled, &c, &label);
      std::fprintf(stderr,
                   "explain: %s's probe pulls the ordinary parameters by %s steps: probed again concealed\n",
                   a.module.c_str(), Number(pull).c_str());
      requests.push_back({c, label});
      which.push_back(i);
      applied_of.push_back(applied);
    }
    const std::vector<RunOutcome> outcomes = MeasureRuns(measure, requests, options.schedule);
    for (std::size_t q = 0; q < outcomes.size(); ++q) {
      Attribution& a = r.ranked[which[q]];
      ++r.measurements;
      Misfit concealed;
      try {
        if (outcomes[q].error) std::rethrow_exception(outcomes[q].error);
        concealed = CompareObservables(recording, outcomes[q].observables);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "explain: %s's concealed probe failed (%s); its first probe counts\n",
                     a.module.c_str(), e.what());
        continue;
      }
      const Vector z = Residual(concealed, keys, &base);
      double step = 0.0;
      const double explained = share_of(z, &step);
      std::fprintf(stderr, "explain: %s explains %s concealed, %s at the model's parameters\n",
                   a.module.c_str(), Percent(explained).c_str(), Percent(a.explained).c_str());
      if (explained <= a.explained) continue;
      a.explained_at_model = a.explained;
      a.explained = explained;
      a.step = step;
      a.chi2_probe = concealed.chi2;
      for (const auto& [key, value] : requests[q].change.settings) a.probe_with[key] = value;
      a.estimate = StepEstimate(FindModule(a.module)->parameters.front(), a.probe, a.step);
      probes[a.module] = {z, concealed};
      probe_applied[a.module] = applied_of[q];
      probe_runs[a.module] = requests[q];
    }
  }
  std::stable_sort(r.ranked.begin(), r.ranked.end(),
                   [](const Attribution& x, const Attribution& y) { return x.explained > y.explained; });
  if (r.ranked.empty()) {
    r.verdict = "not explained by the catalogue";
    r.reason = "no module was tried";
    return r;
  }
  // What the ordinary parameters leave, as a misfit (the weighted residual back to z).
  Misfit after_ordinary = r.before;
  {
    Vector left = base;
    for (std::size_t j = 0; j < ordinary.size(); ++j) {
      for (std::size_t k = 0; k < keys.size(); ++k) left[k] += ordinary_steps[j] * ordinary[j][k];
    }
    after_ordinary.chi2 = 0.0;
    for (std::size_t k = 0; k < keys.size(); ++k) {
      MisfitTerm& t = after_ordinary.terms[k];
      t.z = left[k] / std::sqrt(t.weight);
      after_ordinary.chi2 += t.weight * t.z * t.z;
    }
  }
  // The ordinary parameters alone may explain it (linear prediction): the model is run with them to
  // see. A friction signature from one step carries the run's chaos, so the prediction alone can be
  // optimistic; only the measured misfit decides.
  if (!options.ordinary.empty() && after_ordinary.chi2 < options.significant_chi2 &&
      SignificantName(after_ordinary, quantiles).empty()) {
    std::string values;
    for (const auto& [k, v] : r.ordinary_fit) values += (values.empty() ? "" : ", ") + k + " = " + Number(v);
    ModelChange c;
    c.settings = r.ordinary_fit;
    const std::string label = "ordinary " + values;
    bool confirmed = false;
    try {
      const Misfit m = CompareObservables(recording, measure(c, label));
      confirmed = m.chi2 < options.significant_chi2 && SignificantName(m, quantiles).empty();
      r.ordinary_measured = m.chi2;
      if (confirmed) {
        r.after = m;
        r.after_label = label;
        r.fitted_ordinary = r.ordinary_fit;
      } else {
        std::fprintf(stderr, "explain: with %s alone the misfit is %s (predicted %s): still significant\n",
                     values.c_str(), Number(m.chi2).c_str(), Number(after_ordinary.chi2).c_str());
      }
    } catch (const std::exception& e) {
      std::fprintf(stderr, "explain: the run with %s failed (%s)\n", values.c_str(), e.what());
    }
    ++r.measurements;
    if (confirmed) {
      r.verdict = "no significant mismatch";
      r.reason = "the ordinary parameters alone (" + values + ") bring the misfit from " +
                 Number(r.before.chi2) + " to " + Number(r.after.chi2) + " (run, " +
                 Number(after_ordinary.chi2) + " predicted); no physics is missing";
      return r;
    }
  }
  const Attribution& best = r.ranked.front();
  if (best.explained < options.min_attributed) {
    r.verdict = "not explained by the catalogue";
    r.reason = "the best module, " + best.module + ", explains " + Percent(best.explained) +
               " of the residual at its probe (" + Percent(options.min_attributed) + " needed to fit it)";
    return r;
  }

  // 6. Fit the best module's parameter: secant steps on the measured residuals, the ordinary
  //    parameters profiled out.
  const ModuleParameter& p = FindModule(best.module)->parameters.front();
  const auto to_u = [&p](double v) { return p.log_scale ? std::log(v) : v; };
  const auto from_u = [&p](double u) { return p.log_scale ? std::exp(u) : u; };
  const double u_lo = to_u(p.lo), u_hi = to_u(p.hi);
  std::vector<FitRun> points;
  const Vector no_steps(ordinary.size(), 0.0);
  // A point measured at u with the ordinary parameters moved by `applied`: what is left of the
  // residual is profiled out linearly about them.
  const auto profile = [&](double u, const Vector& z, const Vector& applied,
                           const std::vector<Vector>& columns) {
    FitRun q{u, z, 0.0, {}, applied, {}, {}, {}, columns};
    q.steps = LeastSquares(z, columns, false, &q.profiled);
    for (std::size_t j = 0; j < q.steps.size(); ++j) q.steps[j] += applied[j];
    return q;
  };
  {
    const auto applied = probe_applied.find(best.module);
    points.push_back(profile(to_u(best.probe), probes.at(best.module).first,
                             applied != probe_applied.end() ? applied->second : no_steps, ordinary));
  }
  points.back().misfit = probes.at(best.module).second;
  points.back().label = probe_runs.at(best.module).label;
  points.back().change = probe_runs.at(best.module).change;
  if (!p.log_scale && p.lo == 0.0) {  // off is the range's low end
    points.push_back(profile(0.0, base, no_steps, ordinary));
    points.back().misfit = r.before;
    points.back().label = "baseline";
  }
  // A point as the fit's path reports it.
  const auto path_point = [&](const FitRun& q, const std::string& role) {
    return FitPoint{from_u(q.u), q.misfit.chi2, q.profiled, q.change.settings, ordinary_values(q.steps),
                    role};
  };
  for (const FitRun& q : points)
    r.fit_path.push_back(path_point(q, q.label == "baseline" ? "baseline" : "probe"));
  // The ordinary parameters' steps kept in their ranges (as a run is made with them).
  const auto in_range = [&](Vector s) {
    for (std::size_t j = 0; j < s.size(); ++j) {
      const OrdinaryParameter& o = options.ordinary[j];
      s[j] = (std::clamp(o.value + s[j] * o.step, o.lo, o.hi) - o.value) / o.step;
    }
    return s;
  };
  // The ordinary parameters' steps a run at u is made with: the fitted steps of the points so far,
  // interpolated in u (or extrapolated from the nearest two, at most by their distance), kept in their
  // ranges. A module that trades off strongly against the friction (rolling resistance moves it by
  // tens of degrees) is then measured near its friction, and the linear profile only corrects what is
  // left; run at the model's friction, the profile would extrapolate one step's signature far.
  const auto predicted_steps = [&](double u) {
    std::vector<const FitRun*> q;
    for (const FitRun& x : points) q.push_back(&x);
    std::sort(q.begin(), q.end(),
              [u](const FitRun* a, const FitRun* b) { return std::abs(a->u - u) < std::abs(b->u - u); });
    Vector s = q.front()->steps;
    if (q.size() > 1 && q[1]->u != q[0]->u) {
      const double a = q[0]->u, b = q[1]->u;
      const double t = std::clamp((u - a) / (b - a), -1.0, 2.0);
      for (std::size_t j = 0; j < s.size(); ++j) {
        s[j] = q[0]->steps[j] + t * (q[1]->steps[j] - q[0]->steps[j]);
      }
    }
    s = in_range(s);
    // Steps this small are the chaos of the signature: the model's own value is kept.
    for (double& x : s) x = std::abs(x) < 0.1 ? 0.0 : x;
    return s;
  };
  // The model measured at u with the ordinary parameters moved by `steps`: the point (false when the
  // run failed, which is said). `role` names it in the fit's path.
  const auto measure_at = [&](double u, const Vector& steps, const std::vector<Vector>& columns,
                              const std::string& role, FitRun* out) {
    const double v = from_u(u);
    ModelChange c;
    c.modules[best.module][p.name] = v;
    std::string label = "fit " + best.module + " " + p.name + "=" + Number(v);
    const Vector applied = with_ordinary(steps, &c, &label);
    bool ran = false;
    FitPoint f;  // a failed run's: an infinite misfit
    f.value = v;
    f.chi2 = f.profiled = std::numeric_limits<double>::infinity();
    f.ordinary = c.settings;
    f.role = role;
    try {
      const Misfit m = CompareObservables(recording, measure(c, label));
      *out = profile(u, Residual(m, keys, &base), applied, columns);
      out->misfit = m;
      out->label = label;
      out->change = c;
      f = path_point(*out, role);
      ran = true;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "explain: the fit's run at %s = %s failed (%s)\n", p.name.c_str(), Number(v).c_str(), e.what());
    }
    ++r.measurements;
    r.fit_path.push_back(f);
    return ran;
  };
  // The signatures a new point at u is profiled on: those of the nearest point measured again (the
  // friction's gain with the module on changes slowly with it), else the baseline's.
  std::vector<double> recentred;  // the u of the points measured again
  const auto columns_near = [&](double u) {
    const FitRun* nearest = nullptr;
    for (const FitRun& x : points) {
      if (std::find(recentred.begin(), recentred.end(), x.u) == recentred.end()) continue;
      if (!nearest || std::abs(x.u - u) < std::abs(nearest->u - u)) nearest = &x;
    }
    return nearest ? nearest->columns : ordinary;
  };
  const auto evaluate = [&](double u) {
    FitRun q;
    if (measure_at(u, predicted_steps(u), columns_near(u), "fit", &q)) points.push_back(std::move(q));
  };
  // How far (in steps) a point's profile moves the ordinary parameters from where it was run.
  const auto off_centre = [&](const FitRun& q) {
    const Vector s = in_range(q.steps);
    double off = 0.0;
    for (std::size_t j = 0; j < s.size(); ++j) off = std::max(off, std::abs(s[j] - q.applied[j]));
    return off;
  };
  const double tolerance = 0.01 * (u_hi - u_lo);
  const auto by_profile = [](const FitRun& x, const FitRun& y) { return x.profiled < y.profiled; };
  const auto by_u = [](const FitRun& x, const FitRun& y) { return x.u < y.u; };
  // The points in order of u, and where the best (by the profiled misfit) is among them.
  const auto ordered = [&](std::size_t* best_index) {
    std::vector<FitRun> q = points;
    std::sort(q.begin(), q.end(), by_u);
    *best_index = static_cast<std::size_t>(std::min_element(q.begin(), q.end(), by_profile) - q.begin());
    return q;
  };
  // The vertex of the parabola through the best point and its neighbours, when they bracket it and it
  // opens upwards, kept between them (and the parabola's curvature).
  const auto bracketed_vertex = [&](const std::vector<FitRun>& q, std::size_t b, double* u,
                                    double* curvature = nullptr) {
    if (b == 0 || b + 1 >= q.size() || !Vertex(q[b - 1], q[b], q[b + 1], u, curvature)) return false;
    *u = std::clamp(*u, q[b - 1].u, q[b + 1].u);
    return true;
  };
  // The next value to measure. With two points, a secant step on the residual vectors (the ordinary
  // parameters refitted), at most twice their distance beyond the best. With three or more, the
  // profiled misfit's parabola through the best point and its neighbours in u: its vertex when the best
  // is bracketed; when the best is at an end, a step beyond it to the vertex if the parabola opens
  // upwards (half to twice the spacing to its neighbour), else of the spacing. A single run's misfit
  // carries the model's chaos, which differences between close runs magnify: the parabola through
  // measured misfits is steadier than the secant on residual vectors once there are three.
  const auto next_point = [&]() {
    std::size_t b = 0;
    const std::vector<FitRun> q = ordered(&b);
    if (q.size() == 2) {
      const FitRun& best_point = q[b];
      const FitRun& other = q[1 - b];
      Vector d(keys.size());
      for (std::size_t i = 0; i < keys.size(); ++i) d[i] = other.z[i] - best_point.z[i];
      std::vector<Vector> columns = {d};
      columns.insert(columns.end(), ordinary.begin(), ordinary.end());
      const Vector x = LeastSquares(best_point.z, columns, false, nullptr);
      return best_point.u + std::clamp(x[0], -2.0, 2.0) * (other.u - best_point.u);
    }
    double u = q[b].u;
    if (b > 0 && b + 1 < q.size()) {
      if (bracketed_vertex(q, b, &u)) return u;
      // Not convex: the middle of the wider side.
      return q[b].u - q[b - 1].u > q[b + 1].u - q[b].u ? 0.5 * (q[b - 1].u + q[b].u) : 0.5 * (q[b].u + q[b + 1].u);
    }
    const bool left = b == 0;
    const FitRun& n1 = left ? q[1] : q[q.size() - 2];
    const FitRun& n2 = left ? q[2] : q[q.size() - 3];
    const double spacing = std::abs(n1.u - q[b].u);
    const double outward = left ? -1.0 : 1.0;
    if (Vertex(left ? q[b] : n2, n1, left ? n2 : q[b], &u)) {
      // Beyond the best, by at least half the spacing (so that the next parabola brackets it) and at
      // most twice.
      const double beyond = (u - q[b].u) * outward;
      return q[b].u + outward * std::clamp(beyond, 0.5 * spacing, 2.0 * spacing);
    }
    return q[b].u + outward * spacing;
  };
  // The first step goes at least a twentieth of the range from the probe, towards the estimate (or the
  // module's strong end): a run next to the probe would tell the chaos, not the slope.
  double next = std::clamp(to_u(best.estimate), u_lo, u_hi);
  {
    const double u_probe = to_u(best.probe), least = 0.05 * (u_hi - u_lo);
    const double toward = next != u_probe ? (next > u_probe ? 1.0 : -1.0) : (p.grows > 0 ? 1.0 : -1.0);
    if (std::abs(next - u_probe) < least) next = std::clamp(u_probe + toward * least, u_lo, u_hi);
  }
  const auto near = [&](double u) {
    bool n = false;
    for (const FitRun& q : points) n = n || std::abs(q.u - u) < tolerance;
    return n;
  };
  // A step to the side of the best point that no run has seen yet, by half the distance to its
  // neighbour: the fit has converged only when the best point is bracketed.
  const auto bracketing_step = [&](double* u) {
    std::size_t b = 0;
    const std::vector<FitRun> q = ordered(&b);
    if (q.size() < 2 || (b > 0 && b + 1 < q.size())) return false;
    const double neighbour = b == 0 ? q[1].u : q[q.size() - 2].u;
    *u = std::clamp(q[b].u + 0.5 * (q[b].u - neighbour), u_lo, u_hi);
    return !near(*u);
  };
  // Recentring: the profile is linear about the model's parameters, where the friction's signature was
  // measured. With the module on, the friction may count for more or less (rolling resistance stiffens
  // the soil), so a point run far from where its profile puts the friction is misjudged by it: on the
  // full-size rolling case the concealed probe (mu_r = 0.1 at 19.2 degrees) profiled well above the
  // fit's run at 0.066 (26.3 degrees), and the parabola's minimum sat below the probe, at 0.066, for
  // 0.2. Of the best point and its neighbours (the parabola's), the one with the module on that is
  // farthest off, beyond `recentre` of a step, is measured again where its profile puts the ordinary
  // parameters; each point once. The baseline is not: its profile is about the point the friction's
  // signature was measured at. The two runs at one u show the friction's gain there: each signature is
  // scaled by the least-squares ratio of what the step did to what the signature predicted (kept
  // within 1/4-4; a single pair's difference carries two runs' chaos, so only the gain is taken from
  // it, not a new pattern). Both runs are profiled on the scaled signatures, and the one nearer where
  // its profile puts the friction stands for that u. (With the baseline's signatures, a friction that
  // counts for twice as much with the module on was overcorrected, and the points moved away from the
  // valley.) On the full-size rolling case the probe, measured again at 23.3 degrees, scored 0.886;
  // the friction counted 1.16 times as much there and 1.31 times at 0.15, and the fit gave 0.155.
  const auto recentre_one = [&]() {
    if (ordinary.empty()) return false;
    std::size_t b = 0;
    const std::vector<FitRun> q = ordered(&b);
    const FitRun* worst = nullptr;
    double worst_off = options.recentre;
    for (std::size_t i = b > 0 ? b - 1 : 0; i <= std::min(b + 1, q.size() - 1); ++i) {
      if (q[i].label == "baseline" ||
          std::find(recentred.begin(), recentred.end(), q[i].u) != recentred.end())
        continue;
      const double off = off_centre(q[i]);
      if (off > worst_off) {
        worst_off = off;
        worst = &q[i];
      }
    }
    if (!worst) return false;
    const FitRun first = *worst;
    recentred.push_back(first.u);
    std::fprintf(stderr,
                 "explain: the fit's point at %s = %s is %s steps from where its profile puts the "
                 "ordinary parameters: measured again there\n",
                 p.name.c_str(), Number(from_u(first.u)).c_str(), Number(worst_off).c_str());
    FitRun again;
    if (!measure_at(first.u, first.steps, first.columns, "again", &again)) return true;  // the first stands
    // The friction's gain at u, each ordinary parameter's.
    std::vector<Vector> scaled = first.columns;
    {
      std::vector<Vector> moved;
      std::vector<std::size_t> which;
      Vector dr(keys.size());
      for (std::size_t k = 0; k < keys.size(); ++k) dr[k] = again.z[k] - first.z[k];
      for (std::size_t j = 0; j < scaled.size(); ++j) {
        const double dx = again.applied[j] - first.applied[j];
        if (dx == 0.0) continue;
        Vector c = scaled[j];
        for (double& x : c) x *= dx;
        moved.push_back(c);
        which.push_back(j);
      }
      const Vector gain = LeastSquares(dr, moved, false, nullptr);
      for (std::size_t i = 0; i < which.size(); ++i) {
        const double g = std::clamp(-gain[i], 0.25, 4.0);
        for (double& x : scaled[which[i]]) x *= g;
        const double total = std::sqrt(Norm2(scaled[which[i]]) / Norm2(ordinary[which[i]]));
        std::fprintf(stderr, "explain: at %s = %s, %s counts %s times as much as at the model's parameters\n",
                     p.name.c_str(), Number(from_u(first.u)).c_str(), options.ordinary[which[i]].key.c_str(),
                     Number(total).c_str());
      }
    }
    FitRun a = profile(first.u, first.z, first.applied, scaled);
    FitRun c = profile(first.u, again.z, again.applied, scaled);
    a.misfit = first.misfit, a.label = first.label, a.change = first.change;
    c.misfit = again.misfit, c.label = again.label, c.change = again.change;
    FitRun& stands = off_centre(a) < off_centre(c) ? a : c;
    r.fit_path.back().profiled = c.profiled;
    r.fit_path.back().refitted = ordinary_values(c.steps);
    for (FitRun& x : points) {
      if (x.u == first.u) x = stands;
    }
    return true;
  };
  for (int k = 0; k < options.fit_evaluations; ++k) {
    if (recentre_one()) {
      if (points.size() >= 2) next = std::clamp(next_point(), u_lo, u_hi);
      continue;
    }
    if (near(next) && !bracketing_step(&next)) break;
    evaluate(next);
    if (points.size() < 2) break;
    next = std::clamp(next_point(), u_lo, u_hi);
  }
  std::sort(points.begin(), points.end(), by_profile);
  const FitRun& fitted = points.front();
  // The estimate: the vertex of the profiled misfit's parabola through the best point and its
  // neighbours when they bracket it (it averages the runs' chaos), else the best point. Its interval,
  // one standard deviation either side (VertexDeviation), takes J's direction from the module's
  // signature at its probe, against the baseline on the same packing: the difference of the fit's
  // neighbouring runs is mostly their chaos.
  double u_fit = fitted.u;
  // A single run's misfit is as uncertain as the baseline packings' misfits scatter (misfit_scatter,
  // from step 1). When the fit gains less than three times that, the parabola through single runs
  // cannot place its minimum (the runs' misfits are ragged about a shallow trend): the value is poorly
  // determined, and its interval is at least the band of values the runs cannot tell from the minimum.
  r.poorly_determined = r.before.chi2 - fitted.profiled < 3.0 * r.misfit_scatter;
  double interval_u = 0.0, interval_curvature = 0.0;  // the parabola the interval is from (when it is)
  Vector fitted_steps = fitted.steps;                 // the ordinary parameters' steps at u_fit
  Vector regression_slope, regression_noise;          // the regression's module column and its variance
  {
    std::size_t b = 0;
    const std::vector<FitRun> q = ordered(&b);
    double u = 0.0, curvature = 0.0;
    const bool bracketed = bracketed_vertex(q, b, &u, &curvature);
    if (bracketed) u_fit = u;
    interval_u = u;
    interval_curvature = curvature;
    // Each baseline packing's residual about their mean.
    std::vector<Vector> deviations = base_residuals;
    {
      Vector mean(keys.size(), 0.0);
      for (const Vector& d : deviations) {
        for (std::size_t k = 0; k < keys.size(); ++k) mean[k] += d[k] / static_cast<double>(base_runs.size());
      }
      for (Vector& d : deviations) {
        for (std::size_t k = 0; k < keys.size(); ++k) d[k] -= mean[k];
      }
    }
    if (bracketed) r.vertex_value = from_u(u);
    if (bracketed && base_runs.size() > 1) {
      Vector signature(keys.size());
      const Vector& probe = probes.at(best.module).first;
      for (std::size_t k = 0; k < keys.size(); ++k) signature[k] = probe[k] - base[k];
      const Vector j = WithoutOrdinary(signature, ordinary);
      // A shallow minimum (above): values whose misfit on the parabola lies within a single
      // run's scatter of the minimum cannot be told from it.
      const double band = r.poorly_determined ? std::sqrt(r.misfit_scatter / curvature) : 0.0;
      const double sd = VertexDeviation(q, b, curvature, j, deviations);
      if (std::isfinite(sd)) {
        r.fitted_lo = from_u(std::clamp(u - std::max(sd, band), u_lo, u_hi));
        r.fitted_hi = from_u(std::clamp(u + std::max(sd, band), u_lo, u_hi));
      }
    }
    // The estimate itself is the regression's (EstimateByRegression) when the runs allow one, kept within
    // half their span beyond the runs it is from: a line through chaotic runs extrapolates poorly.
    const RegressionEstimate g =
        options.regression_runs >= 3
            ? EstimateByRegression(q, b, q[b].columns, deviations, options.regression_runs)
            : RegressionEstimate{};
    if (g.ok) {
      regression_slope = g.slope;
      regression_noise = g.slope_noise;
      const double reach = 0.5 * (g.hi - g.lo);
      u_fit = std::clamp(g.u, std::max(u_lo, g.lo - reach), std::min(u_hi, g.hi + reach));
      fitted_steps = g.steps;
      r.estimate_runs = static_cast<int>(g.runs);
      interval_u = u_fit;
      if (std::isfinite(g.sd)) {
        const double band = r.poorly_determined && interval_curvature > 0.0
                                ? std::sqrt(r.misfit_scatter / interval_curvature)
                                : 0.0;
        r.fitted_lo = from_u(std::clamp(u_fit - std::max(g.sd, band), u_lo, u_hi));
        r.fitted_hi = from_u(std::clamp(u_fit + std::max(g.sd, band), u_lo, u_hi));
      }
    }
  }
  r.fitted_module = best.module;
  r.fitted_parameter = p.name;
  r.fitted_value = from_u(u_fit);
  r.fitted_ordinary = ordinary_values(fitted_steps);
  // The fitted model, run again: the module at its fitted value and the ordinary parameters moved.
  // Its misfit is "after"; when neither moves from the fit's best run, that run is it.
  r.after = fitted.misfit;
  r.after_label = fitted.label;
  bool moved = std::abs(u_fit - fitted.u) >= tolerance;
  const std::map<std::string, double> fitted_run_ordinary = ordinary_values(fitted.applied);
  for (const OrdinaryParameter& o : options.ordinary) {
    moved = moved ||
            std::abs(r.fitted_ordinary.at(o.key) - fitted_run_ordinary.at(o.key)) > 0.05 * std::abs(o.step);
  }
  ModelChange after_change = fitted.change;
  if (moved) {
    ModelChange c;
    c.modules[best.module][p.name] = r.fitted_value;
    for (const auto& [k, v] : r.fitted_ordinary) c.settings[k] = v;
    std::string label = "fitted " + best.module + " " + p.name + "=" + Number(r.fitted_value);
    for (const auto& [k, v] : r.fitted_ordinary) label += " " + k + "=" + Number(v);
    try {
      r.after = CompareObservables(recording, measure(c, label));
      r.after_label = label;
      after_change = c;
    } catch (const std::exception& e) {
      // The fit's best run stands for it.
      std::fprintf(stderr, "explain: the fitted model (%s) failed to run (%s); the fit's best run stands\n",
                   label.c_str(), e.what());
      r.fitted_value = from_u(fitted.u);
    }
    ++r.measurements;
  }
  if (r.after_label == fitted.label) r.fitted_ordinary = fitted_run_ordinary;
  // Every verdict after a fit says when its value is poorly determined.
  const auto qualified = [](ExplainResult& x) -> ExplainResult& {
    if (x.poorly_determined) {
      x.reason +=
          "; the value is poorly determined: the fit gains less than three times the scatter of a "
          "single run's misfit between the model's packings (" +
          Number(std::max(x.misfit_scatter, x.fitted_scatter)) + ")";
    }
    return x;
  };
  // Where a value lies in its range (0 at the bottom, 1 at the top), in the fit's space.
  const auto position = [&](double value) { return (to_u(value) - u_lo) / (u_hi - u_lo); };
  const auto at_edge = [&](double value) {
    return position(value) < options.edge || position(value) > 1.0 - options.edge;
  };
  const auto edge_verdict = [&](ExplainResult& x, const std::string& how) -> ExplainResult& {
    x.verdict = "not explained by the catalogue";
    x.reason = best.module + " explains " + Percent(best.explained) + " of the residual, but its " + how +
               " " + p.name + " = " + Number(x.fitted_value) + " sits at the edge of its plausible range (" +
               Number(p.lo) + "-" + Number(p.hi) + ")";
    return qualified(x);
  };
  // A module the refinement below applies to (a linear parameter, off at zero) is not judged at the top
  // of its range before it: single runs' chaos can put the fit there.
  const bool refinable = !p.log_scale && p.lo == 0.0;
  if (at_edge(r.fitted_value) && !(position(r.fitted_value) > 0.5 && refinable && base_packings.size() > 1)) {
    return edge_verdict(r, "fitted");
  }
  // The fitted model on the baseline's other packings too, so that before and after are both means over
  // the same packings. A single run's misfit near the recording is chaotic far beyond the baseline's
  // scatter (on the full-size wall case, fit runs at mu_w = 0.465 and 0.459 scored 1.88 and 3.06), and
  // the fit's best run is the least of several such draws.
  r.fitted_misfits = {r.after.chi2};
  std::vector<std::vector<Observable>> fitted_runs = {Simulated(r.after)};
  const std::vector<int> other_packings(base_packings.begin() + 1, base_packings.end());
  for (auto& run : on_packings(after_change, r.after_label, other_packings, "the fitted model", nullptr)) {
    r.fitted_misfits.push_back(CompareObservables(recording, run).chi2);
    fitted_runs.push_back(std::move(run));
  }
  r.misfit_before_mean = Mean(r.baseline_misfits);
  r.misfit_after_mean = Mean(r.fitted_misfits);
  // The mean runs, on one yardstick for both models (CompareMeanRuns).
  if (fitted_runs.size() > 1) {
    MeanRuns means = CompareMeanRuns(recording_in, recording, base_runs, fitted_runs);
    r.mean_run_before = means.before.chi2;
    r.mean_run_after = means.after.chi2;
    r.unrefined_mean_run = r.mean_run_after;
    r.ordinary_mean_run = OrdinaryOnMeanRun(means, keys, ordinary);
    // The baseline's alone: computed once, not again with each refinement step's mean runs.
    r.chaos_floor =
        detail::ChaosFloor(recording_in, recording, means.before, static_cast<int>(base_runs.size()));
    // 7. Refinement on the mean runs (for a module whose parameter spans decades, on the regression's
    // slopes, below). The fit's parabolas go through single runs' misfits, which the runs' chaos biases: a
    // stronger module that makes the packings differ more scores worse by that alone. The mean runs'
    // residuals are not biased so. A Gauss-Newton step (GaussNewtonStep, on FirstJacobian) gives the refined
    // value; the model is run there on every packing, and the refined value is kept if its mean run scores
    // lower on the same sigma. From a kept step another is taken, up to `refinement_steps`, with the Jacobian
    // updated to what the step did (BroydenUpdate): the first step's friction signature is the baseline's
    // (scaled, below, by the gain recentring found), and where the module and the friction trade off it is
    // wrong near the fitted model. On the full-size rolling-resistance case the first step went from 0.188
    // at 21.2 deg to 0.208 at 25.5 (mean run 5.96 to 4.05), the second to 0.259 at 21.0 (3.17; the truth, 0.2
    // at 21.9, scores 3.13), that second step with an update that was wrong (see detail::BroydenUpdate). The
    // step's standard deviation takes the first column's noise (the secant's or the regression's) in every
    // step. The refinement's parameters x = [u, the ordinary steps] of the model it steps from, its mean
    // residual, and the Jacobian.
    const auto parameters_of = [&](const ModelChange& change) {
      Vector v(1 + ordinary.size(), 0.0);
      v[0] = to_u(change.modules.at(best.module).at(p.name));
      for (std::size_t j = 0; j < ordinary.size(); ++j) {
        const OrdinaryParameter& o = options.ordinary[j];
        const auto it = change.settings.find(o.key);
        if (it != change.settings.end()) v[1 + j] = (it->second - o.value) / o.step;
      }
      return v;
    };
    Vector x = parameters_of(after_change);
    const double secant = x[0] - u_lo;
    Vector residual = Residual(means.after, keys, nullptr);
    std::vector<Vector> jacobian;
    std::map<std::string, double> module_noise;  // the module column's variance, per key
    const bool complete = fitted_runs.size() == base_runs.size();
    const bool by_secant = complete && refinable && secant > 0.0;
    if (by_secant) {
      // The module's column is its secant at the fitted model's friction (the friction's part of the
      // way there taken out at the model's, where its signature was measured).
      jacobian = FirstJacobian(means, keys, ordinary, Vector(x.begin() + 1, x.end()), secant);
      module_noise = SecantNoise(means, secant);
    } else if (complete && !refinable && !regression_slope.empty()) {
      // A module whose parameter spans decades (contact creep's tau, Hertz's overlap, the platen's
      // stiffness) is not off at a finite u, so there is no secant from the baseline: its column is the
      // regression's slopes, each observable's line in u through the fit's runs with the ordinary
      // parameters held. (On the full-size Hertz case, overlap_ref = 0.1 hidden, the fit's runs at
      // 0.044-0.067 put it at 0.065, where the mean runs fell 30 %; the truth's fell 68 %.)
      jacobian.assign(1 + ordinary.size(), Vector());
      jacobian[0] = regression_slope;
      for (std::size_t k = 0; k < keys.size(); ++k) module_noise[keys[k]] = regression_noise[k];
    }
    if (!jacobian.empty()) {
      // The step's friction columns are those at the fitted model: scaled by the gain the fit's points
      // measured again showed near it (recentring), else the baseline's.
      const std::vector<Vector> local = columns_near(x[0]);
      std::copy(local.begin(), local.end(), jacobian.begin() + 1);
    }
    // Runs the model at `x_new` (the module's u and the ordinary steps) on every packing as try `t`; it
    // becomes the fitted model if its mean run scores lower by more than `t.margin`, and the Jacobian is
    // updated to what the step did. Returns whether it was kept.
    const std::string failed_run = "a run on one of the packings failed";
    // Every mean run of the refinement (the fitted model's first), its parameters as run and its
    // residual: what the Jacobian through the mean runs is fitted on (step 7c, below).
    std::vector<std::pair<Vector, Vector>> around = {{x, residual}};
    const auto run_step = [&](RefinementTry& t, Vector x_new) {
      ModelChange c;
      c.modules[best.module][p.name] = std::stod(Number(t.value));
      std::string label = "refined " + best.module + " " + p.name + "=" + Number(t.value);
      for (const auto& [k, v] : ordinary_values(Vector(x_new.begin() + 1, x_new.end()))) {
        c.settings[k] = t.ordinary[k] = std::stod(Number(v));
        label += " " + k + "=" + Number(v);
      }
      const auto runs = on_packings(c, label, base_packings, "the refined model", nullptr);
      if (runs.size() != base_packings.size()) {
        t.not_run = failed_run;
        return false;
      }
      // Its mean runs on the same sigma (kept, they become `means`).
      MeanRuns at_step = CompareMeanRuns(recording_in, recording, base_runs, runs);
      const Vector residual_new = Residual(at_step.after, keys, nullptr);
      t.mean_run = at_step.after.chi2;
      around.emplace_back(parameters_of(c), residual_new);
      // Its profile: the ordinary parameters refitted about where it ran on the Jacobian's columns
      // (their linear prediction), for the report: what the step's mean run would score there.
      if (jacobian.size() > 1) {
        double left = 0.0;
        const Vector shift = LeastSquares(
            residual_new, std::vector<Vector>(jacobian.begin() + 1, jacobian.end()), false, &left);
        t.profiled = left;
        Vector steps(x_new.begin() + 1, x_new.end());
        for (std::size_t j = 0; j < steps.size(); ++j) steps[j] += shift[j];
        t.refitted = ordinary_values(steps);
      }
      t.kept = t.mean_run < r.mean_run_after - t.margin;
      if (!t.kept) return false;
      r.refined = true;
      r.mean_run_after = t.mean_run;
      r.fitted_value = t.value;
      r.fitted_ordinary = t.ordinary;
      if (t.how != "ordinary compass") {  // that one leaves the module, and its interval, where they were
        r.fitted_lo = from_u(std::clamp(x_new[0] - t.sd, u_lo, u_hi));
        r.fitted_hi = from_u(std::clamp(x_new[0] + t.sd, u_lo, u_hi));
      }
      r.after = CompareObservables(recording, runs.front());
      r.after_label = label;
      r.fitted_misfits.clear();
      for (const auto& run : runs) r.fitted_misfits.push_back(CompareObservables(recording, run).chi2);
      r.misfit_after_mean = Mean(r.fitted_misfits);
      fitted_runs = runs;
      // The step as run (the values rounded as the labels are), and what it did.
      x_new = parameters_of(c);
      means = std::move(at_step);
      Vector dx(x.size()), dr(residual.size());
      for (std::size_t j = 0; j < x.size(); ++j) dx[j] = x_new[j] - x[j];
      for (std::size_t k = 0; k < residual.size(); ++k) dr[k] = residual_new[k] - residual[k];
      detail::BroydenUpdate(&jacobian, dx, dr);
      x = x_new;
      residual = residual_new;
      return true;
    };
    // Whether the last Gauss-Newton step was not run because it would not move the module (within its
    // standard deviation, too near, or beyond the range's edge), and which way it pointed.
    bool stalled = false;
    double last_du = 0.0;
    // One Gauss-Newton step from the fitted model, as try `how`, run unless it would not move the model
    // (then `stalled`; `may_hold`: a module's step within its standard deviation is its column's noise).
    // Returns whether it was kept.
    const auto gauss_newton_try = [&](const RefinementStep& step, bool may_hold, const std::string& how) {
      // The regression's slopes are from single chaotic runs: a module's step within its own standard
      // deviation is their noise, and the module is held where it is; the ordinary parameters' steps,
      // on their measured signatures, are still run when they move by a tenth of a step. (On
      // manufactured observables, a platen tilt fitted at 0.41 for 0.48 stepped to 0.33, sd 0.29 in
      // log, was kept on a mean run 3.5 % lower and ended at -32 %. On the full-size Hertz case,
      // overlap_ref = 0.1 hidden, the step from 0.065 to 0.071, sd 0.115, moved the friction from 36.7
      // to 38.2 degrees, and its mean run scored 42 % lower.)
      const bool held = may_hold && std::abs(step.du) < step.sd;
      double ordinary_move = 0.0;
      for (double d : step.ordinary) ordinary_move = std::max(ordinary_move, std::abs(d));
      const double u_new = held ? x[0] : std::clamp(x[0] + step.du, u_lo, u_hi);
      RefinementTry t;
      t.how = how;
      t.from = from_u(x[0]);
      t.value = from_u(u_new);
      t.sd = step.sd;
      Vector x_new = x;
      x_new[0] = u_new;
      for (std::size_t j = 0; j < ordinary.size(); ++j) x_new[1 + j] += step.ordinary[j];
      // A step that ends at the range's edge is not run (three runs saved): the step went beyond the
      // range, and a value there is "not explained" whatever its mean run; the model stands.
      stalled = true;
      if (at_edge(t.value)) {
        t.not_run = "at the edge of the range";
      } else if (held && ordinary_move < 0.1) {
        t.not_run = "within its standard deviation of the fitted value, the ordinary parameters hardly moved";
      } else if (!held && std::abs(u_new - x[0]) < tolerance) {
        t.not_run = "too near the fitted value";
      } else {
        stalled = false;
        run_step(t, x_new);
      }
      last_du = step.du;
      r.refinement.push_back(t);
      return t.kept;
    };
    for (int s = 0; !jacobian.empty() && s < options.refinement_steps; ++s) {
      const RefinementStep step = GaussNewtonStep(means, keys, residual, jacobian, module_noise);
      if (!gauss_newton_try(step, !by_secant, "gauss-newton")) break;
    }
    // 7b. Where the Gauss-Newton step would not move the module, its column (the regression's slopes
    // through single chaotic runs, or a secant) cannot say where the mean runs are best: the module is
    // stepped by `compass_step` of its value (a factor 1 + compass_step for a parameter that spans
    // decades) on the mean runs themselves, first the way the step pointed, with the ordinary
    // parameters where the Jacobian puts them for that step. A kept step is followed by another the same
    // way; a first step not kept, by one the other way; `compass_steps` at most. A compass step follows
    // no gradient, and where the mean runs hardly tell its two ends apart their chaos alone would move
    // the module by 40 % a step: it is kept if its mean run scores lower by `compass_margin` (one)
    // standard deviations of two mean runs' difference there (MeanRunDifferenceDeviation), reported
    // with it. (On manufactured observables where each run is as chaotic as two packings differ, 36
    // recordings, no margin moved Hertz compliance from +6 % to +48 % on a mean run 0.003 lower. On the
    // full-size contact-creep case the step from 0.855 to 0.611 ms gained 0.024, 0.17 of the deviation;
    // kept, it would have put the value at +22 % for 0.5, but on a gain no larger than the chaos. On the
    // CI-sized platen-tilt case the step from 5.94 to 8.32 N m/rad, for 5, gained 0.88 of it.)
    if (stalled && options.compass_steps > 0) {
      const double h =
          p.log_scale ? std::log1p(options.compass_step) : options.compass_step * std::abs(from_u(x[0]));
      double direction = last_du < 0.0 ? -1.0 : 1.0;
      bool turned = false, went = false;
      for (int s = 0; s < options.compass_steps && h > 0.0;) {
        RefinementTry t;
        t.how = "compass";
        t.from = from_u(x[0]);
        // A step that would cross the range's edge (a value there is "not explained") is shortened to
        // twice the edge's width inside the range, where a kept value is not at the edge, if it still
        // moves the module by half a step; otherwise it is not taken, and the compass goes the other
        // way. (On the full-size asperity-wear case at softening 0.7 on seed 12, the Gauss-Newton step
        // from 0.619 reached the range's top, 0.8, and the compass's 40 % step up, to 0.867, was beyond
        // it: the compass went down to 0.372 only, 1.62 against the fitted model's 1.82. Shortened to
        // 0.752 at 40 degrees, the step up scored 1.23, a gain just within the margin of 0.63: not kept,
        // but the interval reaches it.)
        const double inside = direction > 0.0 ? u_hi - 2.0 * options.edge * (u_hi - u_lo)
                                              : u_lo + 2.0 * options.edge * (u_hi - u_lo);
        double length = h;
        if (direction * (x[0] + direction * h - inside) > 0.0) length = direction * (inside - x[0]);
        const double u_new = x[0] + direction * length;
        t.value = from_u(u_new);
        t.sd = length;
        t.difference_sd = MeanRunDifferenceDeviation(means, keys, residual);
        t.margin = options.compass_margin * t.difference_sd;
        const bool beyond = length < 0.5 * h || at_edge(t.value);
        if (!beyond) {
          // The ordinary steps that best meet the module's step, on the Jacobian's columns.
          Vector target = residual;
          for (std::size_t k = 0; k < target.size(); ++k) target[k] += direction * length * jacobian[0][k];
          const Vector steps =
              LeastSquares(target, std::vector<Vector>(jacobian.begin() + 1, jacobian.end()), false, nullptr);
          Vector x_new = x;
          x_new[0] = u_new;
          for (std::size_t j = 0; j < steps.size(); ++j) x_new[1 + j] += steps[j];
          run_step(t, x_new);
          r.refinement.push_back(t);
          ++s;
        }
        if (t.kept) {
          went = true;
          continue;
        }
        if (went || turned || t.not_run == failed_run) break;
        turned = true;
        direction = -direction;
      }
      // 7c. The compass's friction is where the Jacobian puts it, on the baseline's friction column;
      // where the module and the friction trade off along a valley that column does not see, a step
      // along the module alone scores no better at either end. (On the full-size contact-creep case,
      // tau = 0.5 ms hidden at the model's 35 degrees, the fitted 0.855 ms at 33.2 scored 0.605 as a
      // mean run, the compass's 0.611 at 33.5 0.581; at 35, 0.855 scored 0.859 and 0.611 0.502, and the
      // truth 0.302.) Each ordinary parameter is stepped on the mean runs too, `compass_ordinary` of its
      // step the way the fitted model's profile moves it (the other way beyond its range), kept on the
      // compass's margin; then one Gauss-Newton step on the Jacobian fitted through every mean run of
      // the refinement (FitMeanRunPlane about the fitted model), held where the module's step is within
      // its standard deviation (the plane's column from the mean runs' chaos).
      bool ordinary_ran = options.compass_ordinary > 0.0 && !ordinary.empty() && jacobian.size() > 1;
      if (ordinary_ran) {
        const Vector shift =
            LeastSquares(residual, std::vector<Vector>(jacobian.begin() + 1, jacobian.end()), false, nullptr);
        for (std::size_t j = 0; j < ordinary.size(); ++j) {
          const OrdinaryParameter& o = options.ordinary[j];
          const double size = options.compass_ordinary;
          const auto inside = [&](double steps) {
            const double v = o.value + steps * o.step;
            return v >= o.lo && v <= o.hi;
          };
          double d = shift[j] < 0.0 ? -1.0 : 1.0;
          if (!inside(x[1 + j] + d * size)) d = -d;
          if (!inside(x[1 + j] + d * size)) {
            ordinary_ran = false;
            break;
          }
          RefinementTry t;
          t.how = "ordinary compass";
          t.from = t.value = from_u(x[0]);
          t.sd = size;
          t.difference_sd = MeanRunDifferenceDeviation(means, keys, residual);
          t.margin = options.compass_margin * t.difference_sd;
          Vector x_new = x;
          x_new[1 + j] += d * size;
          run_step(t, x_new);
          ordinary_ran = std::isfinite(t.mean_run);
          r.refinement.push_back(t);
          if (!ordinary_ran) break;
        }
      }
      // A step through the mean runs that is kept is followed by another through them all, the new one
      // among them, up to `refinement_steps`. (On the full-size rolling-resistance case with the grains'
      // sizes against their materials' levels, mu_r = 0.2 hidden, one step took the fit from 0.074 to
      // 0.138 and its mean run from 1.087 to 0.692, where the truth's scored 0.462; the second took it
      // to 0.191 and 0.359.)
      MeanRunPlane plane;
      for (int s = 0; ordinary_ran && s < options.refinement_steps && FitMeanRunPlane(around, x, &plane);
           ++s) {
        std::map<std::string, double> noise;  // the plane's module column's variance, per key
        for (std::size_t k = 0; k < keys.size(); ++k) {
          const auto it = means.chaos.find(keys[k]);
          noise[keys[k]] = it != means.chaos.end() ? it->second * plane.variance[0] : 0.0;
        }
        const RefinementStep step = GaussNewtonStep(means, keys, plane.intercept, plane.columns, noise);
        jacobian = plane.columns;  // a step kept updates it (Broyden) from there
        if (!gauss_newton_try(step, true, "through the mean runs")) break;
      }
      // A compass step not kept whose mean run scores within its margin of the fitted model's is as
      // good as the fitted value, as far as the mean runs can tell: the interval reaches it. (On the
      // full-size contact-creep case, 0.611 ms scored 0.581 against the fitted 0.855's 0.605.)
      for (const RefinementTry& t : r.refinement) {
        if (t.how != "compass" || t.kept || !std::isfinite(t.mean_run)) continue;
        if (t.mean_run > r.mean_run_after + t.margin) continue;
        r.fitted_lo =
            std::isfinite(r.fitted_lo) ? std::min(r.fitted_lo, t.value) : std::min(t.value, r.fitted_value);
        r.fitted_hi =
            std::isfinite(r.fitted_hi) ? std::max(r.fitted_hi, t.value) : std::max(t.value, r.fitted_value);
      }
    }
  }
  // Near the recording a single run's misfit can scatter far more than the baseline's (the full-size
  // wall case's fitted model: 0.53 against 0.15), and the fit's runs were as chaotic: the value's
  // determination is judged again on the larger scatter, and a poorly determined value's interval is
  // widened to the values the parabola cannot tell from its minimum within it.
  r.fitted_scatter = StandardDeviation(r.fitted_misfits);
  if (r.fitted_scatter > r.misfit_scatter) {
    r.poorly_determined = r.before.chi2 - fitted.profiled < 3.0 * r.fitted_scatter;
    if (r.poorly_determined && std::isfinite(r.fitted_lo) && interval_curvature > 0.0) {
      const double band = std::sqrt(r.fitted_scatter / interval_curvature);
      const double centre = r.refined ? to_u(r.fitted_value) : interval_u;
      r.fitted_lo = std::min(r.fitted_lo, from_u(std::clamp(centre - band, u_lo, u_hi)));
      r.fitted_hi = std::max(r.fitted_hi, from_u(std::clamp(centre + band, u_lo, u_hi)));
    }
  }
  // The verdict compares the mean runs (above), on the baseline's sigma. A single run's misfit carries
  // that run's chaos, and the fit's best run is the least of several such draws; a mean run carries a
  // third of it (three packings). A module that only widens the scatter moves its mean run no nearer
  // the recording, and its mean run carries more chaos on the same sigma.
  const bool on_mean_runs = std::isfinite(r.mean_run_before) && r.mean_run_before > 0.0;
  const std::string over = on_mean_runs ? " (the mean runs over " + std::to_string(fitted_runs.size()) +
                                              " packings, on the baseline's scatter)"
                                        : "";
  const double before_v = on_mean_runs ? r.mean_run_before : r.misfit_before_mean;
  const double after_v = on_mean_runs ? r.mean_run_after : r.misfit_after_mean;
  r.explained_by_fit = 1.0 - after_v / before_v;
  // What the fit removed of what the friction alone would leave above the chaos floor (the rule below).
  const double floor = std::isfinite(r.chaos_floor) ? r.chaos_floor : 0.0;
  if (on_mean_runs && std::isfinite(r.ordinary_mean_run)) {
    const double above = r.ordinary_mean_run - floor;
    r.beyond_ordinary = above > 0.0 ? (r.ordinary_mean_run - after_v) / above : 0.0;
  }
  // A value still at the edge after the refinement (or put there by it) is the same as a fit there.
  if (at_edge(r.fitted_value)) return edge_verdict(r, r.refined ? "refined" : "fitted");
  if (r.explained_by_fit < options.min_explained) {
    r.verdict = "not explained by the catalogue";
    r.reason = "fitting " + best.module + " lowers the misfit only from " + Number(before_v) + " to " +
               Number(after_v) + over + " (" + Percent(options.min_explained) + " of it needed)";
    return qualified(r);
  }
  // The module must explain what the ordinary parameters alone would not: a module whose fit ends where
  // the friction alone would go (or short of it) is not needed for what it explains. It must halve
  // what the friction alone would leave, as the issue asks it to halve the misfit: the friction is not
  // missing physics. What it must halve is what the friction leaves above the chaos floor, the misfit
  // that even the recording's own physics would score (the measurement and the packings' chaos,
  // detail::ChaosFloor): no module removes that part. Counted from zero, on the full-size wall case
  // (mu_w = 0.4 hidden, fitted at 0.365) the fit removed 47 % of what the friction left (2.13 -> 1.13)
  // and the truth itself 48 %: the rule refused the module's own value. Above the floor (0.78) the fit
  // removes 74 %; on the stiffness control (the contacts half as stiff, 12 degrees more friction to
  // hide it) rolling resistance's fit removes 22 % (3.45 -> 2.85, the floor 0.77).
  if (std::isfinite(r.beyond_ordinary) && r.beyond_ordinary < options.min_beyond_ordinary) {
    r.verdict = "not explained by the catalogue";
    r.reason = "the grains' friction alone would lower the misfit from " + Number(before_v) + " to " +
               Number(r.ordinary_mean_run) +
               " (its linear prediction; the measurement and the packings' chaos alone would leave " +
               Number(floor) + "), and fitting " + best.module + " with it lowers it to " + Number(after_v) +
               over + ": it removes " + Percent(std::max(r.beyond_ordinary, 0.0)) +
               " of what the friction alone leaves above that floor, " +
               Percent(options.min_beyond_ordinary) + " needed";
    return qualified(r);
  }
  r.verdict = best.module;
  r.reason = best.module + " explains " + Percent(best.explained) + " of the residual at its probe; with " +
             p.name + " = " + Number(r.fitted_value) + " the misfit falls from " + Number(before_v) + " to " +
             Number(after_v) + over;
  return qualified(r);
}

}  // namespace

ExplainResult Explain(const std::vector<Observable>& recording_in, const MeasureModel& measure,
                      const ExplainOptions& options) {
  // Every run the loop makes, by its label (one run measured twice counts once), for the observables
  // that none of them reached.
  std::map<std::string, std::vector<Observable>> runs;
  std::mutex mutex;
  const MeasureModel kept = [&](const ModelChange& change, const std::string& label) {
    std::vector<Observable> o = measure(change, label);
    const std::lock_guard<std::mutex> lock(mutex);
    runs[label + "|" + std::to_string(change.realisation)] = o;
    return o;
  };
  ExplainResult r = ExplainOn(recording_in, kept, options);
  std::vector<std::vector<Observable>> made;
  for (auto& [label, o] : runs) made.push_back(std::move(o));
  r.runs_made = static_cast<int>(made.size());
  r.unreached = UnreachedObservables(recording_in, made, options.unreached_distance);
  if (!r.unreached.empty()) {
    r.reason += "; beyond every one of the " + std::to_string(r.runs_made) + " runs:";
    for (std::size_t k = 0; k < std::min<std::size_t>(r.unreached.size(), 3); ++k) {
      const Unreached& u = r.unreached[k];
      r.reason += std::string(k ? ";" : "") + " " + u.recording.name + " " + u.recording.region +
                  (u.recording.increment.empty() ? "" : " " + u.recording.increment) + " (" +
                  Number(u.distance) + " SD from their mean)";
    }
    if (r.unreached.size() > 3) r.reason += " and " + std::to_string(r.unreached.size() - 3) + " more";
  }
  return r;
}

}  // namespace dem
