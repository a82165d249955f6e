// Cubic B-spline interpolation of a volume (Unser 1999): coefficients from a recursive prefilter
// with mirror boundaries, then value = sum of 4x4x4 coefficients times cubic B-spline weights.
// The interpolant passes exactly through the voxel values.
#pragma once

#include <cmath>
#include <cstdint>

#include "dic/volume.hpp"

namespace dic::detail {

class BSplineVolume {
 public:
  // Computes the coefficients of `volume` (into a copy), with non-finite voxels taken as `fill`.
  BSplineVolume(const Volume& volume, float fill);

  const Dims& dims() const { return coefficients_.dims(); }

  // True where Value() may be called: 1 <= x < n - 2 on every axis (the 4^3 support is inside).
  bool Inside(double x, double y, double z) const {
    return x >= 1.0 && y >= 1.0 && z >= 1.0 && x < static_cast<double>(dims().nx - 2) &&
           y < static_cast<double>(dims().ny - 2) && z < static_cast<double>(dims().nz - 2);
  }

  // Interpolated value at (x, y, z); requires Inside(x, y, z).
  double Value(double x, double y, double z) const {
    // Inside() guarantees positive coordinates, so truncation is floor.
    const auto ix = static_cast<int64_t>(x);
    const auto iy = static_cast<int64_t>(y);
    const auto iz = static_cast<int64_t>(z);
    double wx[4];
    double wy[4];
    double wz[4];
    Weights(x - static_cast<double>(ix), wx);
    Weights(y - static_cast<double>(iy), wy);
    Weights(z - static_cast<double>(iz), wz);
    const int64_t nx = dims().nx;
    const int64_t plane = nx * dims().ny;
    const float* base = coefficients_.data() + (ix - 1) + nx * (iy - 1) + plane * (iz - 1);
    double sum = 0.0;
    for (int k = 0; k < 4; ++k) {
      const float* slab = base + k * plane;
      double sy = 0.0;
      for (int j = 0; j < 4; ++j) {
        const float* row = slab + j * nx;
        sy += wy[j] * (wx[0] * row[0] + wx[1] * row[1] + wx[2] * row[2] + wx[3] * row[3]);
      }
      sum += wz[k] * sy;
    }
    return sum;
  }

  // Cubic B-spline weights for the samples at floor - 1 .. floor + 2, t = x - floor(x).
  static void Weights(double t, double w[4]) {
    const double t2 = t * t;
    const double t3 = t2 * t;
    const double s = 1.0 - t;
    w[0] = s * s * s / 6.0;
    w[1] = (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0;
    w[2] = (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0;
    w[3] = t3 / 6.0;
  }

 private:
  Volume coefficients_;
};

}  // namespace dic::detail
