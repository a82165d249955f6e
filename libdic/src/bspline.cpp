#include "detail/bspline.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace dic::detail {
namespace {

// The cubic B-spline's pole and the horizon after which z^k is below float precision.
const double kPole = std::sqrt(3.0) - 2.0;
constexpr double kTolerance = 1e-9;

// In-place prefilter of one line of n samples with mirror-symmetric boundaries (Unser 1999, and
// Thevenaz, Blu, Unser, IEEE TMI 19 (2000) 739-758 for the initial values).
void PrefilterLine(double* c, int64_t n) {
  if (n < 2) return;
  const double z = kPole;
  const double gain = (1.0 - z) * (1.0 - 1.0 / z);
  for (int64_t i = 0; i < n; ++i) c[i] *= gain;
  // Causal initial value for mirror boundaries: a truncated sum past the horizon, else exact.
  const auto horizon =
      static_cast<int64_t>(std::ceil(std::log(kTolerance) / std::log(std::abs(z))));
  if (horizon < n) {
    double zk = z;
    double sum = c[0];
    for (int64_t k = 1; k < horizon; ++k) {
      sum += zk * c[k];
      zk *= z;
    }
    c[0] = sum;
  } else {
    const double iz = 1.0 / z;
    double z1 = z;
    double zn = std::pow(z, static_cast<double>(n - 1));
    double sum = c[0] + zn * c[n - 1];
    zn *= zn * iz;
    for (int64_t k = 1; k < n - 1; ++k) {
      sum += (z1 + zn) * c[k];
      z1 *= z;
      zn *= iz;
    }
    c[0] = sum / (1.0 - z1 * z1);
  }
  for (int64_t i = 1; i < n; ++i) c[i] += z * c[i - 1];
  c[n - 1] = (z / (z * z - 1.0)) * (c[n - 1] + z * c[n - 2]);
  for (int64_t i = n - 2; i >= 0; --i) c[i] = z * (c[i + 1] - c[i]);
}

// The same recursion on `lanes` lines at once, held as a dense block [n][lanes] (lane fastest), so
// that the y and z passes stream through memory instead of striding across it.
void PrefilterLanes(double* block, int64_t n, int64_t lanes) {
  if (n < 2) return;
  const double z = kPole;
  const double gain = (1.0 - z) * (1.0 - 1.0 / z);
  const auto horizon = static_cast<int64_t>(std::ceil(std::log(kTolerance) / std::log(std::abs(z))));
  if (horizon >= n) {  // short lines: the exact initial value, lane by lane
    std::vector<double> line(static_cast<std::size_t>(n));
    for (int64_t i = 0; i < lanes; ++i) {
      for (int64_t k = 0; k < n; ++k) line[static_cast<std::size_t>(k)] = block[k * lanes + i];
      PrefilterLine(line.data(), n);
      for (int64_t k = 0; k < n; ++k) block[k * lanes + i] = line[static_cast<std::size_t>(k)];
    }
    return;
  }
  for (int64_t k = 0; k < n * lanes; ++k) block[k] *= gain;
  double* row0 = block;
  double zk = z;
  for (int64_t k = 1; k < horizon; ++k) {
    const double* row = block + k * lanes;
    for (int64_t i = 0; i < lanes; ++i) row0[i] += zk * row[i];
    zk *= z;
  }
  for (int64_t k = 1; k < n; ++k) {
    double* row = block + k * lanes;
    const double* prev = row - lanes;
    for (int64_t i = 0; i < lanes; ++i) row[i] += z * prev[i];
  }
  double* last = block + (n - 1) * lanes;
  const double* before = last - lanes;
  const double end_scale = z / (z * z - 1.0);
  for (int64_t i = 0; i < lanes; ++i) last[i] = end_scale * (last[i] + z * before[i]);
  for (int64_t k = n - 2; k >= 0; --k) {
    double* row = block + k * lanes;
    const double* next = row + lanes;
    for (int64_t i = 0; i < lanes; ++i) row[i] = z * (next[i] - row[i]);
  }
}

void PrefilterX(Volume* v) {
  const int64_t nx = v->nx();
  const int64_t rows = v->ny() * v->nz();
  float* data = v->data();
#pragma omp parallel
  {
    std::vector<double> line(static_cast<std::size_t>(nx));
#pragma omp for schedule(static)
    for (int64_t r = 0; r < rows; ++r) {
      float* start = data + r * nx;
      std::copy(start, start + nx, line.begin());
      PrefilterLine(line.data(), nx);
      for (int64_t i = 0; i < nx; ++i) start[i] = static_cast<float>(line[static_cast<std::size_t>(i)]);
    }
  }
}

// Lines along y (or z) are the rows of each slice (or the slices of the volume): `n` rows of `stride`
// contiguous values, `outer` times. Lanes are processed in chunks of at most kLanes.
void PrefilterStrided(float* data, int64_t outer, int64_t n, int64_t stride, int64_t outer_step) {
  constexpr int64_t kLanes = 2048;
  const int64_t chunks = (stride + kLanes - 1) / kLanes;
#pragma omp parallel
  {
    std::vector<double> block(static_cast<std::size_t>(n * std::min(kLanes, stride)));
#pragma omp for schedule(static)
    for (int64_t job = 0; job < outer * chunks; ++job) {
      float* base = data + (job / chunks) * outer_step + (job % chunks) * kLanes;
      const int64_t lanes = std::min(kLanes, stride - (job % chunks) * kLanes);
      for (int64_t k = 0; k < n; ++k) {
        std::copy(base + k * stride, base + k * stride + lanes, block.begin() + k * lanes);
      }
      PrefilterLanes(block.data(), n, lanes);
      for (int64_t k = 0; k < n; ++k) {
        for (int64_t i = 0; i < lanes; ++i) base[k * stride + i] = static_cast<float>(block[static_cast<std::size_t>(k * lanes + i)]);
      }
    }
  }
}

}  // namespace

BSplineVolume::BSplineVolume(const Volume& volume, float fill)
    : coefficients_(Volume::Unset(volume.dims(), volume.spacing_mm, volume.origin_mm)) {
  const float* from = volume.data();
  float* to = coefficients_.data();
  const int64_t n = volume.voxel_count();
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < n; ++i) to[i] = std::isfinite(from[i]) ? from[i] : fill;
  Volume& c = coefficients_;
  PrefilterX(&c);
  PrefilterStrided(c.data(), c.nz(), c.ny(), c.nx(), c.nx() * c.ny());  // y: rows of each slice
  PrefilterStrided(c.data(), 1, c.nz(), c.nx() * c.ny(), 0);            // z: slices of the volume
}

}  // namespace dic::detail
