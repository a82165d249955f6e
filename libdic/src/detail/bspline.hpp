// Cubic B-spline interpolation of a volume (Unser 1999): coefficients from a recursive prefilter
// with mirror boundaries, then value = sum of 4x4x4 coefficients times cubic B-spline weights.
// The interpolant passes exactly through the voxel values.
#pragma once

#include <cmath>
#include <cstdint>
#if defined(__SSE2__)
#include <xmmintrin.h>
#endif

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
  // rounding (about 1e-7 of the grey level) is far below any scan's noise. The sum runs rows along x
  // (w0 c0 + w1 c1 + w2 c2 + w3 c3, left to right), then rows along y and slabs along z, each from 0;
  // with SSE the four rows of a slab, and then the four slabs, are summed side by side in lanes, each
  // lane in that order, so the value is the same to the bit.
  float Value(double x, double y, double z) const {
    // Inside() guarantees positive coordinates, so truncation is floor.
    const auto ix = static_cast<int64_t>(x);
    const auto iy = static_cast<int64_t>(y);
    const auto iz = static_cast<int64_t>(z);
    const int64_t nx = dims().nx;
    const int64_t plane = nx * dims().ny;
    const float* base = coefficients_.data() + (ix - 1) + nx * (iy - 1) + plane * (iz - 1);
#if defined(__SSE2__)
    // Lanes (x, y, z, -) of the weights.
    const __m128 t = _mm_set_ps(0.0f, static_cast<float>(z - static_cast<double>(iz)),
                                static_cast<float>(y - static_cast<double>(iy)),
                                static_cast<float>(x - static_cast<double>(ix)));
    __m128 w[4];
    Weights(t, w);
    const __m128 wx[4] = {Broadcast<0>(w[0]), Broadcast<0>(w[1]), Broadcast<0>(w[2]), Broadcast<0>(w[3])};
    __m128 rows[4];  // per slab k, lane j: row j's sum along x
    for (int k = 0; k < 4; ++k) {
      const float* slab = base + k * plane;
      __m128 c0 = _mm_loadu_ps(slab);
      __m128 c1 = _mm_loadu_ps(slab + nx);
      __m128 c2 = _mm_loadu_ps(slab + 2 * nx);
      __m128 c3 = _mm_loadu_ps(slab + 3 * nx);
      _MM_TRANSPOSE4_PS(c0, c1, c2, c3);  // c_i: lane j holds row j's coefficient i
      __m128 r = _mm_mul_ps(wx[0], c0);
      r = _mm_add_ps(r, _mm_mul_ps(wx[1], c1));
      r = _mm_add_ps(r, _mm_mul_ps(wx[2], c2));
      rows[k] = _mm_add_ps(r, _mm_mul_ps(wx[3], c3));
    }
    _MM_TRANSPOSE4_PS(rows[0], rows[1], rows[2], rows[3]);  // rows[j]: lane k holds slab k's row j
    __m128 sy = _mm_setzero_ps();
    for (int j = 0; j < 4; ++j) sy = _mm_add_ps(sy, _mm_mul_ps(Broadcast<1>(w[j]), rows[j]));
    // Lane k: wz[k] sy[k], added in order.
    const __m128 wz =
        _mm_shuffle_ps(_mm_unpackhi_ps(w[0], w[1]), _mm_unpackhi_ps(w[2], w[3]), _MM_SHUFFLE(1, 0, 1, 0));
    alignas(16) float terms[4];
    _mm_store_ps(terms, _mm_mul_ps(wz, sy));
    float sum = 0.0f;
    for (int k = 0; k < 4; ++k) sum += terms[k];
    return sum;
#else
    float wx[4];
    float wy[4];
    float wz[4];
    Weights(static_cast<float>(x - static_cast<double>(ix)), wx);
    Weights(static_cast<float>(y - static_cast<double>(iy)), wy);
    Weights(static_cast<float>(z - static_cast<double>(iz)), wz);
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
#endif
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

#if defined(__SSE2__)
  // The same weights lane by lane, in the same operations.
  static void Weights(__m128 t, __m128 w[4]) {
    const __m128 t2 = _mm_mul_ps(t, t);
    const __m128 t3 = _mm_mul_ps(t2, t);
    const __m128 s = _mm_sub_ps(_mm_set1_ps(1.0f), t);
    const __m128 sixth = _mm_set1_ps(1.0f / 6.0f);
    w[0] = _mm_mul_ps(_mm_mul_ps(_mm_mul_ps(s, s), s), sixth);
    w[1] = _mm_mul_ps(
        _mm_add_ps(_mm_sub_ps(_mm_mul_ps(_mm_set1_ps(3.0f), t3), _mm_mul_ps(_mm_set1_ps(6.0f), t2)),
                   _mm_set1_ps(4.0f)),
        sixth);
    w[2] = _mm_mul_ps(_mm_add_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(_mm_set1_ps(-3.0f), t3),
                                                       _mm_mul_ps(_mm_set1_ps(3.0f), t2)),
                                            _mm_mul_ps(_mm_set1_ps(3.0f), t)),
                                 _mm_set1_ps(1.0f)),
                      sixth);
    w[3] = _mm_mul_ps(t3, sixth);
  }
  template <int kLane>
  static __m128 Broadcast(__m128 v) {
    return _mm_shuffle_ps(v, v, _MM_SHUFFLE(kLane, kLane, kLane, kLane));
  }
#endif

  // The coefficients (for tests that check Value against the plain sum).
  const Volume& coefficients() const { return coefficients_; }

 private:
  Volume coefficients_;
};

}  // namespace dic::detail
