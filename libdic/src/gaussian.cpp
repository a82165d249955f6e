#include "detail/gaussian.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace dic::detail {
namespace {

void SmoothAxis(Volume* v, int axis, const std::vector<double>& kernel) {
  const int radius = static_cast<int>(kernel.size() / 2);
  const int64_t n[3] = {v->nx(), v->ny(), v->nz()};
  const int64_t stride[3] = {1, n[0], n[0] * n[1]};
  const int a1 = axis == 0 ? 1 : 0;
  const int a2 = axis == 2 ? 1 : 2;
  const int64_t len = n[axis];
  float* data = v->data();
#pragma omp parallel
  {
    std::vector<double> line(static_cast<std::size_t>(len));
#pragma omp for schedule(static)
    for (int64_t j2 = 0; j2 < n[a2]; ++j2) {
      for (int64_t j1 = 0; j1 < n[a1]; ++j1) {
        float* start = data + j1 * stride[a1] + j2 * stride[a2];
        for (int64_t i = 0; i < len; ++i) line[static_cast<std::size_t>(i)] = start[i * stride[axis]];
        for (int64_t i = 0; i < len; ++i) {
          double acc = 0.0;
          for (int t = -radius; t <= radius; ++t) {
            const int64_t s = std::clamp<int64_t>(i + t, 0, len - 1);
            acc += kernel[static_cast<std::size_t>(t + radius)] * line[static_cast<std::size_t>(s)];
          }
          start[i * stride[axis]] = static_cast<float>(acc);
        }
      }
    }
  }
}

}  // namespace

Volume GaussianSmooth(const Volume& volume, double sigma, float fill) {
  Volume out(volume.dims(), volume.spacing_mm, volume.origin_mm);
  out.source_type = volume.source_type;
  std::transform(volume.data(), volume.data() + volume.voxel_count(), out.data(),
                 [fill](float x) { return std::isfinite(x) ? x : fill; });
  if (!(sigma > 0.0)) return out;
  const int radius = std::max(1, static_cast<int>(std::ceil(3.0 * sigma)));
  std::vector<double> kernel(static_cast<std::size_t>(2 * radius + 1));
  double sum = 0.0;
  for (int i = -radius; i <= radius; ++i) {
    kernel[static_cast<std::size_t>(i + radius)] = std::exp(-0.5 * i * i / (sigma * sigma));
    sum += kernel[static_cast<std::size_t>(i + radius)];
  }
  for (double& k : kernel) k /= sum;
  for (int axis = 0; axis < 3; ++axis) {
    if ((axis == 0 ? volume.nx() : axis == 1 ? volume.ny() : volume.nz()) > 1) SmoothAxis(&out, axis, kernel);
  }
  return out;
}

}  // namespace dic::detail
