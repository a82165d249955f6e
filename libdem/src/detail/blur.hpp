// Solids convolved with a Gaussian point spread function, in closed form (shared by the phantom and the
// DEM renderer).
#pragma once

#include <cmath>

namespace dem::detail {

constexpr double kPi = 3.14159265358979323846;

// erf(x), taken as +-1 where it is that in double precision (|x| >= 6.5: erfc(6.5) = 4e-20), where
// most of a wall's or a grain's voxels lie.
inline double SaturatedErf(double x) { return x >= 6.5 ? 1.0 : (x <= -6.5 ? -1.0 : std::erf(x)); }

// A ball of radius r convolved with an isotropic Gaussian of standard deviation sigma, at distance d
// from its centre (exact).
inline double BlurredBall(double r, double sigma, double d) {
  const double s2 = std::sqrt(2.0) * sigma;
  const double inside = 0.5 * (SaturatedErf((r - d) / s2) + SaturatedErf((r + d) / s2));
  if (d < 1e-9) return inside - 2.0 * r / (std::sqrt(2.0 * kPi) * sigma) * std::exp(-r * r / (2.0 * sigma * sigma));
  const double a = (r - d) / sigma;
  const double b = (r + d) / sigma;
  // The far side's term is under 1e-16 of the near side's wherever |a| <= 4.5 (the renderer's reach)
  // and b > 10: left out, the sum is the same to the bit there.
  const double far = std::abs(a) <= 4.5 && b > 10.0 ? 0.0 : std::exp(-0.5 * b * b);
  return inside - sigma / (d * std::sqrt(2.0 * kPi)) * (std::exp(-0.5 * a * a) - far);
}

// A unit slab [lo, hi] convolved with a Gaussian of standard deviation sigma, at x (exact).
inline double BlurredSlab(double lo, double hi, double sigma, double x) {
  const double s2 = std::sqrt(2.0) * sigma;
  return 0.5 * (SaturatedErf((hi - x) / s2) - SaturatedErf((lo - x) / s2));
}

}  // namespace dem::detail
