#include "detail/rigid_offset.hpp"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <vector>

#include "detail/fft_search.hpp"

namespace dic::detail {
namespace {

// Box average over factor^3 blocks.
Volume Downsample(const Volume& v, int factor, float fill) {
  const Dims d{std::max<int64_t>(1, v.nx() / factor), std::max<int64_t>(1, v.ny() / factor),
               std::max<int64_t>(1, v.nz() / factor)};
  Volume out(d);
  const double norm = 1.0 / (static_cast<double>(factor) * factor * factor);
#pragma omp parallel for schedule(static)
  for (int64_t z = 0; z < d.nz; ++z) {
    for (int64_t y = 0; y < d.ny; ++y) {
      for (int64_t x = 0; x < d.nx; ++x) {
        double sum = 0.0;
        for (int k = 0; k < factor; ++k) {
          for (int j = 0; j < factor; ++j) {
            const float* row = v.data() + v.index(x * factor, y * factor + j, z * factor + k);
            for (int i = 0; i < factor; ++i) sum += std::isfinite(row[i]) ? row[i] : fill;
          }
        }
        out(x, y, z) = static_cast<float>(sum * norm);
      }
    }
  }
  out.spacing_mm = {v.spacing_mm[0] * factor, v.spacing_mm[1] * factor, v.spacing_mm[2] * factor};
  return out;
}

}  // namespace

std::array<double, 3> EstimateRigidOffset(const Volume& reference, const Volume& deformed, float reference_fill,
                                          float deformed_fill) {
  const double voxels = static_cast<double>(std::max(reference.voxel_count(), deformed.voxel_count()));
  const int factor = std::max(2, static_cast<int>(std::ceil(std::cbrt(voxels / (1 << 21)))));
  const Volume a = Downsample(reference, factor, reference_fill);
  const Volume b = Downsample(deformed, factor, deformed_fill);
  int size[3];
  const int64_t na[3] = {a.nx(), a.ny(), a.nz()};
  const int64_t nb[3] = {b.nx(), b.ny(), b.nz()};
  for (int k = 0; k < 3; ++k) {
    const auto n = static_cast<int>(std::max(na[k], nb[k]));
    size[k] = SmoothFftSize(n + n / 2);
  }
  const std::size_t real_count = static_cast<std::size_t>(size[0]) * size[1] * size[2];
  const std::size_t complex_count = static_cast<std::size_t>(size[2]) * size[1] * (size[0] / 2 + 1);
  std::vector<float> ra(real_count, 0.0f);
  std::vector<float> rb(real_count, 0.0f);
  // Zero-mean, Hann-windowed copies in the corner of the padded arrays (FFTW order: z, y, x).
  const auto fill_padded = [&size](const Volume& v, std::vector<float>* out) {
    double mean = 0.0;
    for (int64_t i = 0; i < v.voxel_count(); ++i) mean += v.data()[i];
    mean /= static_cast<double>(v.voxel_count());
    const auto hann = [](int64_t i, int64_t n) {
      return n > 1 ? 0.5 - 0.5 * std::cos(2.0 * 3.14159265358979323846 * static_cast<double>(i) / static_cast<double>(n - 1))
                   : 1.0;
    };
    for (int64_t z = 0; z < v.nz(); ++z) {
      for (int64_t y = 0; y < v.ny(); ++y) {
        const double wzy = hann(z, v.nz()) * hann(y, v.ny());
        for (int64_t x = 0; x < v.nx(); ++x) {
          (*out)[(static_cast<std::size_t>(z) * size[1] + y) * size[0] + x] =
              static_cast<float>((v(x, y, z) - mean) * wzy * hann(x, v.nx()));
        }
      }
    }
  };
  fill_padded(a, &ra);
  fill_padded(b, &rb);

  fftwf_complex* fa = fftwf_alloc_complex(complex_count);
  fftwf_complex* fb = fftwf_alloc_complex(complex_count);
  fftwf_plan pa;
  fftwf_plan pb;
  fftwf_plan inverse;
  {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    pa = fftwf_plan_dft_r2c_3d(size[2], size[1], size[0], ra.data(), fa, FFTW_ESTIMATE);
    pb = fftwf_plan_dft_r2c_3d(size[2], size[1], size[0], rb.data(), fb, FFTW_ESTIMATE);
    inverse = fftwf_plan_dft_c2r_3d(size[2], size[1], size[0], fb, ra.data(), FFTW_ESTIMATE);
  }
  fftwf_execute(pa);
  fftwf_execute(pb);
  // Normalised cross-power spectrum conj(A) B / |A B| (phase correlation).
  for (std::size_t i = 0; i < complex_count; ++i) {
    const float re = fa[i][0] * fb[i][0] + fa[i][1] * fb[i][1];
    const float im = fa[i][0] * fb[i][1] - fa[i][1] * fb[i][0];
    const float mag = std::sqrt(re * re + im * im);
    fb[i][0] = mag > 0.0f ? re / mag : 0.0f;
    fb[i][1] = mag > 0.0f ? im / mag : 0.0f;
  }
  fftwf_execute(inverse);
  {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    fftwf_destroy_plan(pa);
    fftwf_destroy_plan(pb);
    fftwf_destroy_plan(inverse);
  }
  fftwf_free(fa);
  fftwf_free(fb);

  std::size_t best = 0;
  for (std::size_t i = 1; i < real_count; ++i) {
    if (ra[i] > ra[best]) best = i;
  }
  const int64_t peak[3] = {static_cast<int64_t>(best % static_cast<std::size_t>(size[0])),
                           static_cast<int64_t>((best / static_cast<std::size_t>(size[0])) % static_cast<std::size_t>(size[1])),
                           static_cast<int64_t>(best / (static_cast<std::size_t>(size[0]) * size[1]))};
  std::array<double, 3> offset{};
  for (int k = 0; k < 3; ++k) {
    int64_t s = peak[k];
    if (s > size[k] / 2) s -= size[k];  // circular shift to a signed one
    offset[static_cast<std::size_t>(k)] = static_cast<double>(s * factor);
  }
  return offset;
}

}  // namespace dic::detail
