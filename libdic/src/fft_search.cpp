#include "detail/fft_search.hpp"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <stdexcept>

namespace dic::detail {
namespace {

bool IsSmooth(int n) {
  for (int p : {2, 3, 5, 7}) {
    while (n % p == 0) n /= p;
  }
  return n == 1;
}

// Sums of `in` (n0 x n1 x len rows, last index fastest) over `length` consecutive samples of the last
// axis, for the `count` starting offsets 0..count-1: out is n0 x n1 x count.
void BoxSumLastAxis(const double* in, int64_t rows, int len, int length, int count, double* out) {
  for (int64_t r = 0; r < rows; ++r) {
    const double* src = in + r * len;
    double* dst = out + r * count;
    double sum = 0.0;
    for (int i = 0; i < length; ++i) sum += src[i];
    dst[0] = sum;
    for (int d = 1; d < count; ++d) {
      sum += src[d + length - 1] - src[d - 1];
      dst[d] = sum;
    }
  }
}

}  // namespace

std::mutex& FftwPlannerMutex() {
  static std::mutex mutex;
  return mutex;
}

int SmoothFftSize(int n) {
  while (!IsSmooth(n)) ++n;
  return n;
}

FftSearch::FftSearch(int subset, int radius)
    : subset_(subset), radius_(radius), window_(SmoothFftSize(subset + 2 * radius)) {
  const int w = window_;
  const std::size_t real_count = static_cast<std::size_t>(w) * w * w;
  const std::size_t complex_count = static_cast<std::size_t>(w) * w * (w / 2 + 1);
  std::lock_guard<std::mutex> lock(FftwPlannerMutex());
  real_ = fftwf_alloc_real(real_count);
  reference_hat_ = fftwf_alloc_complex(complex_count);
  window_hat_ = fftwf_alloc_complex(complex_count);
  if (real_ == nullptr || reference_hat_ == nullptr || window_hat_ == nullptr) throw std::bad_alloc();
  forward_ = fftwf_plan_dft_r2c_3d(w, w, w, real_, static_cast<fftwf_complex*>(reference_hat_), FFTW_ESTIMATE);
  inverse_ = fftwf_plan_dft_c2r_3d(w, w, w, static_cast<fftwf_complex*>(window_hat_), real_, FFTW_ESTIMATE);
  if (forward_ == nullptr || inverse_ == nullptr) throw std::runtime_error("FFTW could not make a plan");
}

FftSearch::~FftSearch() {
  std::lock_guard<std::mutex> lock(FftwPlannerMutex());
  if (forward_) fftwf_destroy_plan(static_cast<fftwf_plan>(forward_));
  if (inverse_) fftwf_destroy_plan(static_cast<fftwf_plan>(inverse_));
  fftwf_free(real_);
  fftwf_free(reference_hat_);
  fftwf_free(window_hat_);
}

SearchPeak FftSearch::Search(const VoxelReader& reference, const VoxelReader& deformed,
                             const std::array<int64_t, 3>& centre, const std::array<double, 3>& guess) {
  SearchPeak peak;
  const int s = subset_;
  const int h = s / 2;
  const int w = window_;
  const int count = 2 * radius_ + 1;  // shifts per axis
  const Dims& dd = deformed.volume->dims();
  const int64_t n_def[3] = {dd.nx, dd.ny, dd.nz};
  const int64_t n = int64_t{s} * s * s;

  // Reference subset, zero mean and unit norm, in the corner of a zero window.
  std::fill(real_, real_ + static_cast<std::size_t>(w) * w * w, 0.0f);
  double mean = 0.0;
  for (int z = 0; z < s; ++z) {
    for (int y = 0; y < s; ++y) {
      for (int x = 0; x < s; ++x) {
        const float v = reference(centre[0] - h + x, centre[1] - h + y, centre[2] - h + z);
        real_[(z * w + y) * w + x] = v;
        mean += v;
      }
    }
  }
  mean /= static_cast<double>(n);
  double norm2 = 0.0;
  for (int z = 0; z < s; ++z) {
    for (int y = 0; y < s; ++y) {
      for (int x = 0; x < s; ++x) {
        float& v = real_[(z * w + y) * w + x];
        v = static_cast<float>(v - mean);
        norm2 += static_cast<double>(v) * v;
      }
    }
  }
  if (norm2 <= 0.0) return peak;
  const auto inv_norm = static_cast<float>(1.0 / std::sqrt(norm2));
  for (int z = 0; z < s; ++z) {
    for (int y = 0; y < s; ++y) {
      for (int x = 0; x < s; ++x) real_[(z * w + y) * w + x] *= inv_norm;
    }
  }
  fftwf_execute_dft_r2c(static_cast<fftwf_plan>(forward_), real_, static_cast<fftwf_complex*>(reference_hat_));

  // Deformed window: shift 0 puts the subset at guess - radius.
  std::array<int64_t, 3> start{};
  int lo[3];
  int hi[3];  // valid shift range [lo, hi] per axis: the shifted subset stays inside the scan
  for (int a = 0; a < 3; ++a) {
    start[a] = centre[a] - h + static_cast<int64_t>(std::lround(guess[a])) - radius_;
    lo[a] = static_cast<int>(std::max<int64_t>(0, -start[a]));
    hi[a] = static_cast<int>(std::min<int64_t>(count - 1, n_def[a] - s - start[a]));
    if (lo[a] > hi[a]) return peak;
  }
  scratch_.assign(static_cast<std::size_t>(w) * w * w, 0.0);
  for (int z = 0; z < w; ++z) {
    const int64_t gz = start[2] + z;
    for (int y = 0; y < w; ++y) {
      const int64_t gy = start[1] + y;
      for (int x = 0; x < w; ++x) {
        const int64_t gx = start[0] + x;
        float v = 0.0f;
        if (gx >= 0 && gy >= 0 && gz >= 0 && gx < n_def[0] && gy < n_def[1] && gz < n_def[2]) v = deformed(gx, gy, gz);
        real_[(z * w + y) * w + x] = v;
        scratch_[(static_cast<std::size_t>(z) * w + y) * w + x] = v;
      }
    }
  }
  fftwf_execute_dft_r2c(static_cast<fftwf_plan>(forward_), real_, static_cast<fftwf_complex*>(window_hat_));
  auto* f_hat = static_cast<fftwf_complex*>(reference_hat_);
  auto* g_hat = static_cast<fftwf_complex*>(window_hat_);
  const std::size_t complex_count = static_cast<std::size_t>(w) * w * (w / 2 + 1);
  for (std::size_t i = 0; i < complex_count; ++i) {
    // conj(F) * G
    const float re = f_hat[i][0] * g_hat[i][0] + f_hat[i][1] * g_hat[i][1];
    const float im = f_hat[i][0] * g_hat[i][1] - f_hat[i][1] * g_hat[i][0];
    g_hat[i][0] = re;
    g_hat[i][1] = im;
  }
  fftwf_execute_dft_c2r(static_cast<fftwf_plan>(inverse_), g_hat, real_);

  // Sums of g and g^2 over the subset at every shift (separable running sums).
  const std::size_t w3 = static_cast<std::size_t>(w) * w * w;
  std::vector<double>& sum = box_sum_;
  std::vector<double>& sum2 = box_sum2_;
  std::vector<double> tmp_a(static_cast<std::size_t>(w) * w * count);
  std::vector<double> tmp_b(static_cast<std::size_t>(w) * count * count);
  sum.assign(static_cast<std::size_t>(count) * count * count, 0.0);
  sum2.assign(sum.size(), 0.0);
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<double> values(scratch_);
    if (pass == 1) {
      for (std::size_t i = 0; i < w3; ++i) values[i] *= values[i];
    }
    // x: rows of length w -> count
    BoxSumLastAxis(values.data(), int64_t{w} * w, w, s, count, tmp_a.data());
    // y: for each z and dx, sum over y; transpose to (z, dx, y) then box along y.
    std::vector<double> t1(static_cast<std::size_t>(w) * count * w);
    for (int z = 0; z < w; ++z) {
      for (int y = 0; y < w; ++y) {
        for (int d = 0; d < count; ++d) {
          t1[(static_cast<std::size_t>(z) * count + d) * w + y] = tmp_a[(static_cast<std::size_t>(z) * w + y) * count + d];
        }
      }
    }
    BoxSumLastAxis(t1.data(), int64_t{w} * count, w, s, count, tmp_b.data());  // (z, dx, dy)
    std::vector<double> t2(static_cast<std::size_t>(count) * count * w);
    for (int z = 0; z < w; ++z) {
      for (int dx = 0; dx < count; ++dx) {
        for (int dy = 0; dy < count; ++dy) {
          t2[(static_cast<std::size_t>(dy) * count + dx) * w + z] = tmp_b[(static_cast<std::size_t>(z) * count + dx) * count + dy];
        }
      }
    }
    std::vector<double>& out = pass == 0 ? sum : sum2;
    std::vector<double> t3(static_cast<std::size_t>(count) * count * count);
    BoxSumLastAxis(t2.data(), int64_t{count} * count, w, s, count, t3.data());  // (dy, dx, dz)
    for (int dy = 0; dy < count; ++dy) {
      for (int dx = 0; dx < count; ++dx) {
        for (int dz = 0; dz < count; ++dz) {
          out[(static_cast<std::size_t>(dz) * count + dy) * count + dx] = t3[(static_cast<std::size_t>(dy) * count + dx) * count + dz];
        }
      }
    }
  }

  const double scale = 1.0 / static_cast<double>(w3);
  const auto zncc_at = [&](int dx, int dy, int dz) {
    const std::size_t i = (static_cast<std::size_t>(dz) * count + dy) * count + dx;
    const double var = sum2[i] - sum[i] * sum[i] / static_cast<double>(n);
    if (var <= 1e-12 * std::max(1.0, sum2[i])) return -2.0;
    return real_[(static_cast<std::size_t>(dz) * w + dy) * w + dx] * scale / std::sqrt(var);
  };
  int best[3] = {0, 0, 0};
  for (int dz = lo[2]; dz <= hi[2]; ++dz) {
    for (int dy = lo[1]; dy <= hi[1]; ++dy) {
      for (int dx = lo[0]; dx <= hi[0]; ++dx) {
        const double c = zncc_at(dx, dy, dz);
        if (c > peak.zncc) {
          peak.zncc = c;
          best[0] = dx;
          best[1] = dy;
          best[2] = dz;
        }
      }
    }
  }
  if (peak.zncc <= -1.0) return peak;
  peak.found = true;
  for (int a = 0; a < 3; ++a) {
    double offset = 0.0;
    if (best[a] > lo[a] && best[a] < hi[a]) {
      int m[3] = {best[0], best[1], best[2]};
      int p[3] = {best[0], best[1], best[2]};
      --m[a];
      ++p[a];
      const double cm = zncc_at(m[0], m[1], m[2]);
      const double cp = zncc_at(p[0], p[1], p[2]);
      const double denom = cm - 2.0 * peak.zncc + cp;
      if (denom < 0.0) offset = std::clamp(0.5 * (cm - cp) / denom, -0.5, 0.5);
    }
    peak.displacement[a] = static_cast<double>(start[a] + best[a] - (centre[a] - h)) + offset;
  }
  return peak;
}

}  // namespace dic::detail
