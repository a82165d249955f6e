#include <algorithm>
#include <cmath>
#include <map>
#include <string>

#include "explain/fit.hpp"

namespace dem::explain {

double StepEstimate(const ModuleParameter& p, double probe, double step) {
  const auto to_u = [&p](double v) { return p.log_scale ? std::log(v) : v; };
  const auto from_u = [&p](double u) { return p.log_scale ? std::exp(u) : u; };
  const double third = (to_u(p.hi) - to_u(p.lo)) / 3.0;
  const double u = p.log_scale
                       ? to_u(probe) + p.grows * std::clamp(std::log(std::max(step, 1e-300)), -third, third)
                       : step * probe;
  return std::clamp(from_u(u), p.lo, p.hi);
}

bool Vertex(const FitRun& a, const FitRun& b, const FitRun& c, double* u, double* curvature) {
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

double VertexDeviation(const std::vector<FitRun>& q, std::size_t b, double curvature, const Vector& signature,
                       const std::vector<Vector>& deviations) {
  const double norm = std::sqrt(Norm2(signature));
  if (!(norm > 0.0)) return NAN;
  const double n1 = static_cast<double>(deviations.size() - 1);
  double along_j = 0.0, r_c_r = 0.0, tr_c2 = 0.0;
  for (const Vector& d : deviations) {
    const double dj = Dot(signature, d), dr = Dot(q[b].z, d);
    along_j += dj * dj / n1;
    r_c_r += dr * dr / n1;
    for (const Vector& other : deviations) {
      const double g = Dot(d, other);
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
// residual, less the nuisance parameters' steps it was run with (along their signatures), is fitted by
// a straight line in u over the `keep` runs nearest the best in u; the estimate is the u and the
// nuisance steps that bring those lines nearest zero (least squares). A run's misfit sums the chaos of
// every observable, and the parabola through three runs' misfits moves with all of it; here each
// observable counts as far as it moves with the module, and one that only carries chaos drops out.
// Its standard deviation, to first order: from each line's noise (its scatter about the line, in the
// intercept and the slope), and, as in VertexDeviation, from the recording's packing and the model's
// (`deviations`, the baseline packings' residuals about their mean) along the slopes' direction.
RegressionEstimate EstimateByRegression(const std::vector<FitRun>& q, std::size_t best,
                                        const std::vector<Vector>& nuisance, const std::vector<Vector>& deviations,
                                        std::size_t keep) {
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
      for (std::size_t j = 0; j < nuisance.size(); ++j) v -= nuisance[j][k] * near[i]->applied[j];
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
  columns.insert(columns.end(), nuisance.begin(), nuisance.end());
  // The slopes' noise adds sum s^2 / Sxx to |slope|^2 on average, which would pull the estimate towards
  // the runs' mean u: it is taken out.
  double slope_noise = 0.0;
  for (std::size_t k = 0; k < m; ++k) slope_noise += scatter[k] / sxx;
  Vector x = LeastSquares(a, columns, false, nullptr, slope_noise);
  // The nuisance parameters' steps are kept within the steps the runs were made with, and half their
  // span (at least one step) beyond: where the module trades off against the friction (rolling
  // resistance moves it by tens of degrees), the module's slope and the friction's signature are nearly
  // parallel, and the joint step can run far along them (on the full-size rolling-resistance case, to
  // the friction's lower bound). A step held at its bound is moved into the target, and the others
  // (the module's among them) are fitted again.
  {
    Vector held(nuisance.size(), NAN);
    bool any = false;
    for (std::size_t j = 0; j < nuisance.size(); ++j) {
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
      for (std::size_t j = 0; j < nuisance.size(); ++j) {
        if (std::isnan(held[j])) {
          free_columns.push_back(nuisance[j]);
          free.push_back(j);
        } else {
          for (std::size_t k = 0; k < m; ++k) target[k] += held[j] * nuisance[j][k];
        }
      }
      const Vector refit = LeastSquares(target, free_columns, false, nullptr, slope_noise);
      x[0] = refit[0];
      for (std::size_t j = 0; j < nuisance.size(); ++j) x[1 + j] = held[j];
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
  // The packings': the slopes with the nuisance parameters projected out are J.
  const Vector j = WithoutNuisance(slope, nuisance);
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

}  // namespace dem::explain
