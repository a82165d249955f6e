// Solids convolved with a Gaussian point spread function, in closed form (shared by the phantom and the
// DEM renderer).
#pragma once

#include <cmath>

namespace dem::detail {

constexpr double kPi = 3.14159265358979323846;

// A ball of radius r convolved with an isotropic Gaussian of standard deviation sigma, at distance d
// from its centre (exact).
inline double BlurredBall(double r, double sigma, double d) {
  const double s2 = std::sqrt(2.0) * sigma;
  const double inside = 0.5 * (std::erf((r - d) / s2) + std::erf((r + d) / s2));
  if (d < 1e-9) return inside - 2.0 * r / (std::sqrt(2.0 * kPi) * sigma) * std::exp(-r * r / (2.0 * sigma * sigma));
  const double a = (r - d) / sigma;
  const double b = (r + d) / sigma;
  return inside - sigma / (d * std::sqrt(2.0 * kPi)) * (std::exp(-0.5 * a * a) - std::exp(-0.5 * b * b));
}

// A unit slab [lo, hi] convolved with a Gaussian of standard deviation sigma, at x (exact).
inline double BlurredSlab(double lo, double hi, double sigma, double x) {
  const double s2 = std::sqrt(2.0) * sigma;
  return 0.5 * (std::erf((hi - x) / s2) - std::erf((lo - x) / s2));
}

}  // namespace dem::detail
