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

  // Interpolated value at (x, y, z); requires Inside(x, y, z). Weights and sums in float: their
  // rounding (about 1e-7 of the grey level) is far below any scan's noise.
  float Value(double x, double y, double z) const {
    // Inside() guarantees positive coordinates, so truncation is floor.
    const auto ix = static_cast<int64_t>(x);
    const auto iy = static_cast<int64_t>(y);
    const auto iz = static_cast<int64_t>(z);
    float wx[4];
    float wy[4];
    float wz[4];
    Weights(static_cast<float>(x - static_cast<double>(ix)), wx);
    Weights(static_cast<float>(y - static_cast<double>(iy)), wy);
    Weights(static_cast<float>(z - static_cast<double>(iz)), wz);
    const int64_t nx = dims().nx;
    const int64_t plane = nx * dims().ny;
    const float* base = coefficients_.data() + (ix - 1) + nx * (iy - 1) + plane * (iz - 1);
    float sum = 0.0f;
    for (int k = 0; k < 4; ++k) {
      const float* slab = base + k * plane;
      float sy = 0.0f;
      for (int j = 0; j < 4; ++j) {
        const float* row = slab + j * nx;
        sy += wy[j] * (wx[0] * row[0] + wx[1] * row[1] + wx[2] * row[2] + wx[3] * row[3]);
      }
      sum += wz[k] * sy;
    }
    return sum;
  }

  // Cubic B-spline weights for the samples at floor - 1 .. floor + 2, t = x - floor(x).
  static void Weights(float t, float w[4]) {
    const float t2 = t * t;
    const float t3 = t2 * t;
    const float s = 1.0f - t;
    constexpr float kSixth = 1.0f / 6.0f;
    w[0] = s * s * s * kSixth;
    w[1] = (3.0f * t3 - 6.0f * t2 + 4.0f) * kSixth;
    w[2] = (-3.0f * t3 + 3.0f * t2 + 3.0f * t + 1.0f) * kSixth;
    w[3] = t3 * kSixth;
  }

 private:
  Volume coefficients_;
};

}  // namespace dic::detail
