#include "explain/linear.hpp"

#include <algorithm>
#include <cmath>

namespace dem::explain {

double Norm2(const Vector& v) {
  double s = 0.0;
  for (double x : v) s += x * x;
  return s;
}

double Dot(const Vector& x, const Vector& y) {
  double s = 0.0;
  for (std::size_t k = 0; k < x.size(); ++k) s += x[k] * y[k];
  return s;
}

bool InvertSmall(std::vector<Vector> a, std::vector<Vector>* inverse, double tolerance) {
  const std::size_t n = a.size();
  std::vector<Vector>& g = *inverse;
  g.assign(n, Vector(n, 0.0));
  for (std::size_t i = 0; i < n; ++i) g[i][i] = 1.0;
  for (std::size_t i = 0; i < n; ++i) {
    std::size_t pivot = i;
    for (std::size_t q = i + 1; q < n; ++q) {
      if (std::abs(a[q][i]) > std::abs(a[pivot][i])) pivot = q;
    }
    const double diagonal = a[i][i];
    std::swap(a[i], a[pivot]);
    std::swap(g[i], g[pivot]);
    if (!(std::abs(a[i][i]) > tolerance * std::max(diagonal, 1e-300))) return false;
    const double inv = 1.0 / a[i][i];
    for (std::size_t c = 0; c < n; ++c) a[i][c] *= inv, g[i][c] *= inv;
    for (std::size_t q = 0; q < n; ++q) {
      if (q == i) continue;
      const double f = a[q][i];
      for (std::size_t c = 0; c < n; ++c) a[q][c] -= f * a[i][c], g[q][c] -= f * g[i][c];
    }
  }
  return true;
}

double Mean(const std::vector<double>& values) {
  double sum = 0.0;
  for (double x : values) sum += x / static_cast<double>(values.size());
  return sum;
}

double StandardDeviation(const std::vector<double>& values) {
  if (values.size() < 2) return 0.0;
  const double n = static_cast<double>(values.size()), mean = Mean(values);
  double var = 0.0;
  for (double x : values) var += (x - mean) * (x - mean) / (n - 1.0);
  return std::sqrt(var);
}

Vector LeastSquares(const Vector& r, const std::vector<Vector>& columns, bool first_nonnegative, double* left,
                    double first_noise) {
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

Vector WithoutNuisance(Vector v, const std::vector<Vector>& nuisance) {
  if (nuisance.empty()) return v;
  const Vector x = LeastSquares(v, nuisance, false, nullptr);
  for (std::size_t c = 0; c < nuisance.size(); ++c) {
    for (std::size_t k = 0; k < v.size(); ++k) v[k] += x[c] * nuisance[c][k];
  }
  return v;
}

std::vector<Vector> AboutTheirMean(std::vector<Vector> v) {
  if (v.empty()) return v;
  Vector mean(v.front().size(), 0.0);
  for (const Vector& d : v) {
    for (std::size_t k = 0; k < mean.size(); ++k) mean[k] += d[k] / static_cast<double>(v.size());
  }
  for (Vector& d : v) {
    for (std::size_t k = 0; k < mean.size(); ++k) d[k] -= mean[k];
  }
  return v;
}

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

}  // namespace dem::explain
