#include "detail/icgn_kernels.hpp"

#include <algorithm>
#include <cmath>

#include "detail/bspline.hpp"
#include "detail/icgn.hpp"

#if defined(__x86_64__) || defined(__i386__)
#define CTDIC_X86 1
#include <immintrin.h>
#else
#define CTDIC_X86 0
#endif

namespace dic::detail {
namespace {

// The portable build's arithmetic, operation for operation: samples through BSplineVolume::Value,
// sums in order.
bool EvaluateBaseline(const WarpedSubset& in, IcgnScratch* scratch, double b_out[12], double* criterion_out) {
  const ReferenceSubset& subset = *in.subset;
  const BSplineVolume& deformed = *in.deformed;
  const int size = subset.size;
  const int h = size / 2;
  const std::size_t count = static_cast<std::size_t>(size) * size * size;
  std::vector<double>& g = scratch->values;
  g.resize(count);
  const double (&w)[3][4] = in.warp;
  double sum = 0.0;
  std::size_t i = 0;
  for (int z = -h; z <= h; ++z) {
    for (int y = -h; y <= h; ++y) {
      // Position of the row's first point and the step along x.
      const double px = in.centre[0] + w[0][0] * -h + w[0][1] * y + w[0][2] * z + w[0][3];
      const double py = in.centre[1] + w[1][0] * -h + w[1][1] * y + w[1][2] * z + w[1][3];
      const double pz = in.centre[2] + w[2][0] * -h + w[2][1] * y + w[2][2] * z + w[2][3];
      for (int x = 0; x < size; ++x, ++i) {
        const double v = deformed.Value(px + w[0][0] * x, py + w[1][0] * x, pz + w[2][0] * x);
        g[i] = v;
        sum += v;
      }
    }
  }
  const double mean = sum / static_cast<double>(count);
  double ss = 0.0;
  for (std::size_t k = 0; k < count; ++k) {
    g[k] -= mean;
    ss += g[k] * g[k];
  }
  if (ss <= 0.0) return false;
  const double inv_norm = 1.0 / std::sqrt(ss);
  double b[12] = {};
  double criterion = 0.0;
  i = 0;
  for (int z = -h; z <= h; ++z) {
    for (int y = -h; y <= h; ++y) {
      double bx0 = 0, bx1 = 0, by0 = 0, by1 = 0, bz0 = 0, bz1 = 0;  // sums of g*e and g*e*x per axis
      for (int x = -h; x <= h; ++x, ++i) {
        const double e = subset.f[i] - g[i] * inv_norm;
        criterion += e * e;
        const double ex = subset.gx[i] * e;
        const double ey = subset.gy[i] * e;
        const double ez = subset.gz[i] * e;
        bx0 += ex;
        bx1 += ex * x;
        by0 += ey;
        by1 += ey * x;
        bz0 += ez;
        bz1 += ez * x;
      }
      b[0] += bx0;
      b[1] += bx1;
      b[2] += bx0 * y;
      b[3] += bx0 * z;
      b[4] += by0;
      b[5] += by1;
      b[6] += by0 * y;
      b[7] += by0 * z;
      b[8] += bz0;
      b[9] += bz1;
      b[10] += bz0 * y;
      b[11] += bz0 * z;
    }
  }
  std::copy(b, b + 12, b_out);
  *criterion_out = criterion;
  return true;
}


// The portable build's arithmetic: the sums gathered row by row (moments 1, x, x^2 along x, then
// times y and z), in order.
void NormaliseBaseline(ReferenceSubset* out, double mean, double inv_norm, double moments[6][10]) {
  const int h = out->size / 2;
  std::size_t i = 0;
  for (int z = -h; z <= h; ++z) {
    for (int y = -h; y <= h; ++y) {
      double s0[6] = {};
      double s1[6] = {};
      double s2[6] = {};
      for (int x = -h; x <= h; ++x, ++i) {
        out->f[i] = static_cast<float>((out->f[i] - mean) * inv_norm);
        const double gx = out->gx[i] * inv_norm;
        const double gy = out->gy[i] * inv_norm;
        const double gz = out->gz[i] * inv_norm;
        out->gx[i] = static_cast<float>(gx);
        out->gy[i] = static_cast<float>(gy);
        out->gz[i] = static_cast<float>(gz);
        const double products[6] = {gx * gx, gx * gy, gx * gz, gy * gy, gy * gz, gz * gz};
        for (int p = 0; p < 6; ++p) {
          s0[p] += products[p];
          s1[p] += products[p] * x;
          s2[p] += products[p] * x * x;
        }
      }
      for (int p = 0; p < 6; ++p) {
        double* m = moments[p];
        m[0] += s0[p];
        m[1] += s1[p];
        m[2] += s0[p] * y;
        m[3] += s0[p] * z;
        m[4] += s2[p];
        m[5] += s1[p] * y;
        m[6] += s1[p] * z;
        m[7] += s0[p] * y * y;
        m[8] += s0[p] * y * z;
        m[9] += s0[p] * z * z;
      }
    }
  }
}

#if CTDIC_X86
#define CTDIC_AVX2 __attribute__((target("avx2,fma")))
#define CTDIC_AVX512 __attribute__((target("avx512f,avx512dq,avx512vl,avx2,fma")))

// One row of the subset at a time: where each point's 4^3 coefficients start, and its cubic B-spline
// weights, laid out for the sums that follow: x and z taps point by point (four floats each), y taps
// tap by tap (so a point's tap broadcasts from memory).
struct RowLayout {
  int padded = 0;  // points in a row, rounded up to 8
  float* wx = nullptr;  // [padded][4]
  float* wz = nullptr;  // [padded][4]
  float* wy = nullptr;  // [4][padded]
  float* t = nullptr;   // [3][padded] fractions along x, y, z
  double* offsets = nullptr;  // [padded] index of each point's first coefficient (exact in double)
};

RowLayout MakeRowLayout(int size, IcgnScratch* scratch) {
  RowLayout r;
  r.padded = (size + 7) / 8 * 8;
  const auto n = static_cast<std::size_t>(r.padded);
  // 4 + 4 + 4 + 3 floats and a double per point, each block 32-byte aligned in a 64-byte aligned start.
  scratch->weights.resize(17 * n + 16);
  auto* base = reinterpret_cast<float*>((reinterpret_cast<uintptr_t>(scratch->weights.data()) + 63) & ~uintptr_t{63});
  r.wx = base;
  r.wz = base + 4 * n;
  r.wy = base + 8 * n;
  r.t = base + 12 * n;
  r.offsets = reinterpret_cast<double*>(base + 15 * n);
  return r;
}

// (first, first + 1, first + 2, first + 3).
CTDIC_AVX2 inline __m256d FourFrom(int first) {
  return _mm256_add_pd(_mm256_set1_pd(static_cast<double>(first)), _mm256_setr_pd(0.0, 1.0, 2.0, 3.0));
}

// The lanes of a row's last group of four that lie inside a row of `size` points (all, where size is
// a multiple of four).
CTDIC_AVX2 inline __m128i RowEndMask(int size) {
  return _mm_cmpgt_epi32(_mm_set1_epi32(size % 4 == 0 ? 4 : size % 4), _mm_setr_epi32(0, 1, 2, 3));
}

// Cubic B-spline weights of eight fractions, the same polynomials as BSplineVolume::Weights.
CTDIC_AVX2 inline void Weights8(__m256 t, __m256 w[4]) {
  const __m256 sixth = _mm256_set1_ps(1.0f / 6.0f);
  const __m256 t2 = _mm256_mul_ps(t, t);
  const __m256 t3 = _mm256_mul_ps(t2, t);
  const __m256 s = _mm256_sub_ps(_mm256_set1_ps(1.0f), t);
  w[0] = _mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(s, s), s), sixth);
  w[1] = _mm256_mul_ps(
      _mm256_fmadd_ps(_mm256_set1_ps(3.0f), t3, _mm256_fmadd_ps(_mm256_set1_ps(-6.0f), t2, _mm256_set1_ps(4.0f))),
      sixth);
  w[2] = _mm256_mul_ps(
      _mm256_fmadd_ps(_mm256_set1_ps(-3.0f), t3,
                      _mm256_fmadd_ps(_mm256_set1_ps(3.0f), t2,
                                      _mm256_fmadd_ps(_mm256_set1_ps(3.0f), t, _mm256_set1_ps(1.0f)))),
      sixth);
  w[3] = _mm256_mul_ps(t3, sixth);
}

// Stores eight points' four taps point by point: 8 x 4 floats from 4 x 8.
CTDIC_AVX2 inline void StoreTapsByPoint(const __m256 w[4], float* out) {
  const __m256 t0 = _mm256_unpacklo_ps(w[0], w[1]);
  const __m256 t1 = _mm256_unpackhi_ps(w[0], w[1]);
  const __m256 t2 = _mm256_unpacklo_ps(w[2], w[3]);
  const __m256 t3 = _mm256_unpackhi_ps(w[2], w[3]);
  const __m256 p04 = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(1, 0, 1, 0));
  const __m256 p15 = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(3, 2, 3, 2));
  const __m256 p26 = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(1, 0, 1, 0));
  const __m256 p37 = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(3, 2, 3, 2));
  _mm256_store_ps(out, _mm256_permute2f128_ps(p04, p15, 0x20));       // points 0, 1
  _mm256_store_ps(out + 8, _mm256_permute2f128_ps(p26, p37, 0x20));   // points 2, 3
  _mm256_store_ps(out + 16, _mm256_permute2f128_ps(p04, p15, 0x31));  // points 4, 5
  _mm256_store_ps(out + 24, _mm256_permute2f128_ps(p26, p37, 0x31));  // points 6, 7
}

// Positions, coefficient offsets and weights of the `size` points of one row, which starts at
// `start` and steps by `step` along x (positions in double, as the baseline's).
CTDIC_AVX2 void LayOutRow(const double start[3], const double step[3], int64_t nx, int64_t plane,
                          const RowLayout& r) {
  const __m256d one = _mm256_set1_pd(1.0);
  const __m256d row = _mm256_set1_pd(static_cast<double>(nx));
  const __m256d slab = _mm256_set1_pd(static_cast<double>(plane));
  for (int x = 0; x < r.padded; x += 4) {
    const __m256d xs = FourFrom(x);
    __m256d whole[3];
    for (int a = 0; a < 3; ++a) {
      const __m256d p = _mm256_add_pd(_mm256_set1_pd(start[a]), _mm256_mul_pd(_mm256_set1_pd(step[a]), xs));
      whole[a] = _mm256_floor_pd(p);
      _mm_store_ps(r.t + a * r.padded + x, _mm256_cvtpd_ps(_mm256_sub_pd(p, whole[a])));
    }
    // (x0 - 1) + nx (y0 - 1) + plane (z0 - 1): whole numbers far below 2^53, so exact.
    const __m256d offset = _mm256_add_pd(_mm256_sub_pd(whole[0], one),
                                         _mm256_add_pd(_mm256_mul_pd(row, _mm256_sub_pd(whole[1], one)),
                                                       _mm256_mul_pd(slab, _mm256_sub_pd(whole[2], one))));
    _mm256_store_pd(r.offsets + x, offset);
  }
  for (int x = 0; x < r.padded; x += 8) {
    __m256 w[4];
    Weights8(_mm256_load_ps(r.t + x), w);
    StoreTapsByPoint(w, r.wx + 4 * x);
    Weights8(_mm256_load_ps(r.t + r.padded + x), w);
    for (int j = 0; j < 4; ++j) _mm256_store_ps(r.wy + j * r.padded + x, w[j]);
    Weights8(_mm256_load_ps(r.t + 2 * r.padded + x), w);
    StoreTapsByPoint(w, r.wz + 4 * x);
  }
}

CTDIC_AVX2 inline __m256 LoadPair(const float* low, const float* high) {
  return _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(low)), _mm_loadu_ps(high), 1);
}

CTDIC_AVX2 inline float SumOfLanes(__m128 v) {
  v = _mm_add_ps(v, _mm_movehl_ps(v, v));
  v = _mm_add_ss(v, _mm_movehdup_ps(v));
  return _mm_cvtss_f32(v);
}

// The sample of point x of a laid-out row: the 4 x 4 rows of 4 coefficients, slabs 0 and 1 side by
// side in one register and 2 and 3 in another, weighted along y, then z, then x.
CTDIC_AVX2 inline float SampleAvx2(const float* c, int64_t nx, int64_t plane, const RowLayout& r, int x) {
  const float* base = c + static_cast<int64_t>(r.offsets[x]);
  __m256 near = _mm256_setzero_ps();  // slabs 0 | 1
  __m256 far = _mm256_setzero_ps();   // slabs 2 | 3
  for (int j = 0; j < 4; ++j) {
    const __m256 wy = _mm256_broadcast_ss(r.wy + j * r.padded + x);
    const float* row = base + j * nx;
    near = _mm256_fmadd_ps(wy, LoadPair(row, row + plane), near);
    far = _mm256_fmadd_ps(wy, LoadPair(row + 2 * plane, row + 3 * plane), far);
  }
  const __m256 wz = _mm256_castps128_ps256(_mm_load_ps(r.wz + 4 * x));
  const __m256 wz01 = _mm256_permutevar8x32_ps(wz, _mm256_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1));
  const __m256 wz23 = _mm256_permutevar8x32_ps(wz, _mm256_setr_epi32(2, 2, 2, 2, 3, 3, 3, 3));
  const __m256 s = _mm256_fmadd_ps(far, wz23, _mm256_mul_ps(near, wz01));
  const __m128 columns = _mm_add_ps(_mm256_castps256_ps128(s), _mm256_extractf128_ps(s, 1));
  return SumOfLanes(_mm_mul_ps(columns, _mm_load_ps(r.wx + 4 * x)));
}

// GCC 12's AVX-512 intrinsics pass undefined registers to their builtins, which its own
// maybe-uninitialized analysis then reports.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
// The same sum with the four slabs side by side in one 512-bit register.
CTDIC_AVX512 inline float SampleAvx512(const float* c, int64_t nx, int64_t plane, const RowLayout& r, int x) {
  const float* base = c + static_cast<int64_t>(r.offsets[x]);
  __m512 slabs = _mm512_setzero_ps();
  for (int j = 0; j < 4; ++j) {
    const float* row = base + j * nx;
    __m512 v = _mm512_zextps128_ps512(_mm_loadu_ps(row));
    v = _mm512_insertf32x4(v, _mm_loadu_ps(row + plane), 1);
    v = _mm512_insertf32x4(v, _mm_loadu_ps(row + 2 * plane), 2);
    v = _mm512_insertf32x4(v, _mm_loadu_ps(row + 3 * plane), 3);
    slabs = _mm512_fmadd_ps(_mm512_set1_ps(r.wy[j * r.padded + x]), v, slabs);
  }
  const __m512 wz = _mm512_permutexvar_ps(_mm512_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3),
                                          _mm512_zextps128_ps512(_mm_load_ps(r.wz + 4 * x)));
  const __m512 s = _mm512_mul_ps(slabs, wz);
  const __m256 halves = _mm256_add_ps(_mm512_castps512_ps256(s), _mm512_extractf32x8_ps(s, 1));
  const __m128 columns = _mm_add_ps(_mm256_castps256_ps128(halves), _mm256_extractf128_ps(halves, 1));
  return SumOfLanes(_mm_mul_ps(columns, _mm_load_ps(r.wx + 4 * x)));
}
#pragma GCC diagnostic pop

CTDIC_AVX2 inline double SumOfLanes(__m256d v) {
  const __m128d pair = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd(v, 1));
  return _mm_cvtsd_f64(_mm_add_sd(pair, _mm_unpackhi_pd(pair, pair)));
}

// Sum of `n` floats, in double.
CTDIC_AVX2 double Sum(const float* v, std::size_t n) {
  __m256d a = _mm256_setzero_pd();
  __m256d b = _mm256_setzero_pd();
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256 x = _mm256_loadu_ps(v + i);
    a = _mm256_add_pd(a, _mm256_cvtps_pd(_mm256_castps256_ps128(x)));
    b = _mm256_add_pd(b, _mm256_cvtps_pd(_mm256_extractf128_ps(x, 1)));
  }
  double sum = SumOfLanes(_mm256_add_pd(a, b));
  for (; i < n; ++i) sum += v[i];
  return sum;
}

// Sum of (v - mean)^2 over `n` floats, in double.
CTDIC_AVX2 double SumOfSquares(const float* v, std::size_t n, double mean) {
  const __m256d m = _mm256_set1_pd(mean);
  __m256d a = _mm256_setzero_pd();
  __m256d b = _mm256_setzero_pd();
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256 x = _mm256_loadu_ps(v + i);
    const __m256d lo = _mm256_sub_pd(_mm256_cvtps_pd(_mm256_castps256_ps128(x)), m);
    const __m256d hi = _mm256_sub_pd(_mm256_cvtps_pd(_mm256_extractf128_ps(x, 1)), m);
    a = _mm256_fmadd_pd(lo, lo, a);
    b = _mm256_fmadd_pd(hi, hi, b);
  }
  double sum = SumOfLanes(_mm256_add_pd(a, b));
  for (; i < n; ++i) sum += (v[i] - mean) * (v[i] - mean);
  return sum;
}

// Four floats as doubles; the last group of a row reads only up to the row's end.
CTDIC_AVX2 inline __m256d Load4(const float* p, bool masked, __m128i mask) {
  return _mm256_cvtps_pd(masked ? _mm_maskload_ps(p, mask) : _mm_loadu_ps(p));
}

// Four doubles stored as floats; the last group of a row writes only up to the row's end.
CTDIC_AVX2 inline void StoreFloats(float* p, __m256d v, bool masked, __m128i mask) {
  const __m128 packed = _mm256_cvtpd_ps(v);
  if (masked) {
    _mm_maskstore_ps(p, mask, packed);
  } else {
    _mm_storeu_ps(p, packed);
  }
}

// b = sum J^T e and sum e^2, four points of a row at a time in double; the last group of a row is
// masked to the row's end.
CTDIC_AVX2 void ResidualSums(const ReferenceSubset& subset, const float* g, double mean, double inv_norm,
                             double b_out[12], double* criterion_out) {
  const int size = subset.size;
  const int h = size / 2;
  const __m256d m = _mm256_set1_pd(mean);
  const __m256d scale = _mm256_set1_pd(inv_norm);
  const __m128i tail_mask = RowEndMask(size);
  const __m256d tail_keep = _mm256_castsi256_pd(_mm256_cvtepi32_epi64(tail_mask));
  __m256d b[12];
  for (__m256d& v : b) v = _mm256_setzero_pd();
  __m256d criterion = _mm256_setzero_pd();
  const float* f = subset.f.data();
  const float* gx = subset.gx.data();
  const float* gy = subset.gy.data();
  const float* gz = subset.gz.data();
  std::size_t i = 0;
  for (int z = -h; z <= h; ++z) {
    for (int y = -h; y <= h; ++y) {
      __m256d sx = _mm256_setzero_pd(), sxx = _mm256_setzero_pd();  // sums of gx e and gx e x
      __m256d sy = _mm256_setzero_pd(), syx = _mm256_setzero_pd();
      __m256d sz = _mm256_setzero_pd(), szx = _mm256_setzero_pd();
      for (int k = 0; k < size; k += 4) {
        const bool last = k + 4 > size;
        const std::size_t at = i + static_cast<std::size_t>(k);
        __m256d e = _mm256_fnmadd_pd(_mm256_sub_pd(Load4(g + at, last, tail_mask), m), scale, Load4(f + at, last, tail_mask));
        if (last) e = _mm256_and_pd(e, tail_keep);
        criterion = _mm256_fmadd_pd(e, e, criterion);
        const __m256d xs = FourFrom(k - h);
        const __m256d ex = _mm256_mul_pd(Load4(gx + at, last, tail_mask), e);
        const __m256d ey = _mm256_mul_pd(Load4(gy + at, last, tail_mask), e);
        const __m256d ez = _mm256_mul_pd(Load4(gz + at, last, tail_mask), e);
        sx = _mm256_add_pd(sx, ex);
        sxx = _mm256_fmadd_pd(ex, xs, sxx);
        sy = _mm256_add_pd(sy, ey);
        syx = _mm256_fmadd_pd(ey, xs, syx);
        sz = _mm256_add_pd(sz, ez);
        szx = _mm256_fmadd_pd(ez, xs, szx);
      }
      i += static_cast<std::size_t>(size);
      const __m256d ys = _mm256_set1_pd(static_cast<double>(y));
      const __m256d zs = _mm256_set1_pd(static_cast<double>(z));
      const __m256d axis[3][2] = {{sx, sxx}, {sy, syx}, {sz, szx}};
      for (int a = 0; a < 3; ++a) {
        b[4 * a] = _mm256_add_pd(b[4 * a], axis[a][0]);
        b[4 * a + 1] = _mm256_add_pd(b[4 * a + 1], axis[a][1]);
        b[4 * a + 2] = _mm256_fmadd_pd(axis[a][0], ys, b[4 * a + 2]);
        b[4 * a + 3] = _mm256_fmadd_pd(axis[a][0], zs, b[4 * a + 3]);
      }
    }
  }
  for (int k = 0; k < 12; ++k) b_out[k] = SumOfLanes(b[k]);
  *criterion_out = SumOfLanes(criterion);
}

CTDIC_AVX2 void SampleRowAvx2(const float* c, int64_t nx, int64_t plane, const RowLayout& r, int size, float* g) {
  for (int x = 0; x < size; ++x) g[x] = SampleAvx2(c, nx, plane, r, x);
}

CTDIC_AVX512 void SampleRowAvx512(const float* c, int64_t nx, int64_t plane, const RowLayout& r, int size, float* g) {
  for (int x = 0; x < size; ++x) g[x] = SampleAvx512(c, nx, plane, r, x);
}

using SampleRowFunction = void (*)(const float*, int64_t, int64_t, const RowLayout&, int, float*);


// Four points of a row at a time in double, the row's sums then folded into the moments lane by lane;
// the last group of a row is masked to the row's end.
CTDIC_AVX2 void NormaliseAvx2(ReferenceSubset* out, double mean, double inv_norm, double moments[6][10]) {
  const int size = out->size;
  const int h = size / 2;
  const __m128i tail_mask = RowEndMask(size);
  const __m256d m = _mm256_set1_pd(mean);
  const __m256d scale = _mm256_set1_pd(inv_norm);
  __m256d sums[6][10];
  for (auto& p : sums) {
    for (__m256d& v : p) v = _mm256_setzero_pd();
  }
  float* f = out->f.data();
  float* gxs = out->gx.data();
  float* gys = out->gy.data();
  float* gzs = out->gz.data();
  std::size_t i = 0;
  for (int z = -h; z <= h; ++z) {
    for (int y = -h; y <= h; ++y, i += static_cast<std::size_t>(size)) {
      __m256d s0[6], s1[6], s2[6];
      for (int p = 0; p < 6; ++p) s0[p] = s1[p] = s2[p] = _mm256_setzero_pd();
      for (int k = 0; k < size; k += 4) {
        const bool last = k + 4 > size;
        const std::size_t at = i + static_cast<std::size_t>(k);
        const __m256d gx = _mm256_mul_pd(Load4(gxs + at, last, tail_mask), scale);
        const __m256d gy = _mm256_mul_pd(Load4(gys + at, last, tail_mask), scale);
        const __m256d gz = _mm256_mul_pd(Load4(gzs + at, last, tail_mask), scale);
        StoreFloats(f + at, _mm256_mul_pd(_mm256_sub_pd(Load4(f + at, last, tail_mask), m), scale), last, tail_mask);
        StoreFloats(gxs + at, gx, last, tail_mask);
        StoreFloats(gys + at, gy, last, tail_mask);
        StoreFloats(gzs + at, gz, last, tail_mask);
        const __m256d xs = FourFrom(k - h);
        const __m256d products[6] = {_mm256_mul_pd(gx, gx), _mm256_mul_pd(gx, gy), _mm256_mul_pd(gx, gz),
                                     _mm256_mul_pd(gy, gy), _mm256_mul_pd(gy, gz), _mm256_mul_pd(gz, gz)};
        for (int p = 0; p < 6; ++p) {
          const __m256d px = _mm256_mul_pd(products[p], xs);
          s0[p] = _mm256_add_pd(s0[p], products[p]);
          s1[p] = _mm256_add_pd(s1[p], px);
          s2[p] = _mm256_fmadd_pd(px, xs, s2[p]);
        }
      }
      const __m256d ys = _mm256_set1_pd(static_cast<double>(y));
      const __m256d zs = _mm256_set1_pd(static_cast<double>(z));
      for (int p = 0; p < 6; ++p) {
        __m256d* q = sums[p];
        const __m256d s0y = _mm256_mul_pd(s0[p], ys);
        q[0] = _mm256_add_pd(q[0], s0[p]);
        q[1] = _mm256_add_pd(q[1], s1[p]);
        q[2] = _mm256_add_pd(q[2], s0y);
        q[3] = _mm256_fmadd_pd(s0[p], zs, q[3]);
        q[4] = _mm256_add_pd(q[4], s2[p]);
        q[5] = _mm256_fmadd_pd(s1[p], ys, q[5]);
        q[6] = _mm256_fmadd_pd(s1[p], zs, q[6]);
        q[7] = _mm256_fmadd_pd(s0y, ys, q[7]);
        q[8] = _mm256_fmadd_pd(s0y, zs, q[8]);
        q[9] = _mm256_fmadd_pd(_mm256_mul_pd(s0[p], zs), zs, q[9]);
      }
    }
  }
  for (int p = 0; p < 6; ++p) {
    for (int k = 0; k < 10; ++k) moments[p][k] = SumOfLanes(sums[p][k]);
  }
}

template <SampleRowFunction SampleRow>
void SampleSubset(const WarpedSubset& in, const RowLayout& r, float* g) {
  const int size = in.subset->size;
  const int h = size / 2;
  const float* c = in.deformed->coefficients().data();
  const int64_t nx = in.deformed->dims().nx;
  const int64_t plane = nx * in.deformed->dims().ny;
  const double (&w)[3][4] = in.warp;
  const double step[3] = {w[0][0], w[1][0], w[2][0]};
  for (int z = -h; z <= h; ++z) {
    for (int y = -h; y <= h; ++y) {
      double start[3];
      for (int a = 0; a < 3; ++a) start[a] = in.centre[a] + w[a][0] * -h + w[a][1] * y + w[a][2] * z + w[a][3];
      LayOutRow(start, step, nx, plane, r);
      SampleRow(c, nx, plane, r, size, g);
      g += size;
    }
  }
}

template <SampleRowFunction SampleRow>
bool EvaluateVector(const WarpedSubset& in, IcgnScratch* scratch, double b[12], double* criterion) {
  const int size = in.subset->size;
  const std::size_t count = static_cast<std::size_t>(size) * size * size;
  scratch->samples.resize(count);
  float* g = scratch->samples.data();
  SampleSubset<SampleRow>(in, MakeRowLayout(size, scratch), g);
  const double mean = Sum(g, count) / static_cast<double>(count);
  const double ss = SumOfSquares(g, count, mean);
  if (ss <= 0.0) return false;
  ResidualSums(*in.subset, g, mean, 1.0 / std::sqrt(ss), b, criterion);
  return true;
}

bool EvaluateAvx2(const WarpedSubset& in, IcgnScratch* scratch, double b[12], double* criterion) {
  return EvaluateVector<SampleRowAvx2>(in, scratch, b, criterion);
}

bool EvaluateAvx512(const WarpedSubset& in, IcgnScratch* scratch, double b[12], double* criterion) {
  return EvaluateVector<SampleRowAvx512>(in, scratch, b, criterion);
}
#endif

}  // namespace

NormaliseFunction NormaliseFor(SimdPath path) {
#if CTDIC_X86
  if (path != SimdPath::kBaseline) return NormaliseAvx2;
#else
  (void)path;
#endif
  return NormaliseBaseline;
}

EvaluateFunction EvaluateFor(SimdPath path) {
#if CTDIC_X86
  switch (path) {
    case SimdPath::kAvx2:
      return EvaluateAvx2;
    case SimdPath::kAvx512:
      return EvaluateAvx512;
    case SimdPath::kBaseline:
      break;
  }
#else
  (void)path;
#endif
  return EvaluateBaseline;
}

}  // namespace dic::detail
