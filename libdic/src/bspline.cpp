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

void PrefilterAxis(Volume* v, int axis) {
  const int64_t n[3] = {v->nx(), v->ny(), v->nz()};
  const int64_t stride[3] = {1, n[0], n[0] * n[1]};
  const int a1 = axis == 0 ? 1 : 0;
  const int a2 = axis == 2 ? 1 : 2;
  float* data = v->data();
  const int64_t len = n[axis];
#pragma omp parallel
  {
    std::vector<double> line(static_cast<std::size_t>(len));
#pragma omp for schedule(static)
    for (int64_t j2 = 0; j2 < n[a2]; ++j2) {
      for (int64_t j1 = 0; j1 < n[a1]; ++j1) {
        float* start = data + j1 * stride[a1] + j2 * stride[a2];
        for (int64_t i = 0; i < len; ++i) line[static_cast<std::size_t>(i)] = start[i * stride[axis]];
        PrefilterLine(line.data(), len);
        for (int64_t i = 0; i < len; ++i) start[i * stride[axis]] = static_cast<float>(line[static_cast<std::size_t>(i)]);
      }
    }
  }
}

}  // namespace

BSplineVolume::BSplineVolume(const Volume& volume, float fill)
    : coefficients_(volume.dims(), volume.spacing_mm, volume.origin_mm) {
  std::transform(volume.data(), volume.data() + volume.voxel_count(), coefficients_.data(),
                 [fill](float v) { return std::isfinite(v) ? v : fill; });
  for (int axis = 0; axis < 3; ++axis) PrefilterAxis(&coefficients_, axis);
}

}  // namespace dic::detail
