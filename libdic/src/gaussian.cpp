#include "detail/gaussian.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace dic::detail {
namespace {

// Each output voxel is the kernel's sum over its line, taken in the kernel's order in double, the line
// clamped at its ends. Along x a line is contiguous; along y or z, runs of x are done together (a
// plane of them copied out first), so that memory is read in order and the sums vectorise, each
// voxel's sum still in the same order.
void SmoothAxis(Volume* v, int axis, const std::vector<double>& kernel) {
  const int radius = static_cast<int>(kernel.size() / 2);
  const int64_t n[3] = {v->nx(), v->ny(), v->nz()};
  const int64_t stride[3] = {1, n[0], n[0] * n[1]};
  const int64_t len = n[axis];
  float* data = v->data();
  const auto at = [len](int64_t i) { return std::clamp<int64_t>(i, 0, len - 1); };
  if (axis == 0) {
#pragma omp parallel
    {
      std::vector<double> line(static_cast<std::size_t>(len));
#pragma omp for schedule(static)
      for (int64_t row = 0; row < n[1] * n[2]; ++row) {
        float* start = data + row * n[0];
        for (int64_t i = 0; i < len; ++i) line[static_cast<std::size_t>(i)] = start[i];
        for (int64_t i = 0; i < len; ++i) {
          double acc = 0.0;
          if (i >= radius && i + radius < len) {
            const double* l = &line[static_cast<std::size_t>(i - radius)];
            for (int t = 0; t <= 2 * radius; ++t) acc += kernel[static_cast<std::size_t>(t)] * l[t];
          } else {
            for (int t = -radius; t <= radius; ++t)
              acc += kernel[static_cast<std::size_t>(t + radius)] * line[static_cast<std::size_t>(at(i + t))];
          }
          start[i] = static_cast<float>(acc);
        }
      }
    }
    return;
  }
  constexpr int64_t kRun = 64;  // x voxels summed together
  const int64_t outer = axis == 1 ? n[2] : n[1];
  const int64_t outer_stride = axis == 1 ? stride[2] : stride[1];
#pragma omp parallel
  {
    std::vector<float> plane(static_cast<std::size_t>(len * kRun));
    double acc[kRun];
#pragma omp for schedule(static)
    for (int64_t o = 0; o < outer; ++o) {
      for (int64_t x0 = 0; x0 < n[0]; x0 += kRun) {
        const int64_t run = std::min(kRun, n[0] - x0);
        float* start = data + o * outer_stride + x0;
        for (int64_t i = 0; i < len; ++i) {
          std::copy(start + i * stride[axis], start + i * stride[axis] + run,
                    &plane[static_cast<std::size_t>(i * kRun)]);
        }
        for (int64_t i = 0; i < len; ++i) {
          std::fill(acc, acc + run, 0.0);
          for (int t = -radius; t <= radius; ++t) {
            const double k = kernel[static_cast<std::size_t>(t + radius)];
            const float* in = &plane[static_cast<std::size_t>(at(i + t) * kRun)];
            for (int64_t x = 0; x < run; ++x) acc[x] += k * static_cast<double>(in[x]);
          }
          float* out = start + i * stride[axis];
          for (int64_t x = 0; x < run; ++x) out[x] = static_cast<float>(acc[x]);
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
