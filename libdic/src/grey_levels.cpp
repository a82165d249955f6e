#include "detail/grey_levels.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

namespace dic {

double OtsuThreshold(const std::vector<int64_t>& histogram, double lo, double hi) {
  const auto bins = static_cast<int>(histogram.size());
  double total = 0.0;
  double weighted = 0.0;
  for (int b = 0; b < bins; ++b) {
    total += static_cast<double>(histogram[static_cast<std::size_t>(b)]);
    weighted += b * static_cast<double>(histogram[static_cast<std::size_t>(b)]);
  }
  double w0 = 0.0;
  double sum0 = 0.0;
  double best = -1.0;
  int best_bin = bins / 2;
  for (int b = 0; b < bins - 1; ++b) {
    w0 += static_cast<double>(histogram[static_cast<std::size_t>(b)]);
    sum0 += b * static_cast<double>(histogram[static_cast<std::size_t>(b)]);
    const double w1 = total - w0;
    if (w0 <= 0.0 || w1 <= 0.0) continue;
    const double m0 = sum0 / w0;
    const double m1 = (weighted - sum0) / w1;
    const double between = w0 * w1 * (m0 - m1) * (m0 - m1);
    if (between > best) {
      best = between;
      best_bin = b;
    }
  }
  return lo + (hi - lo) * (best_bin + 1) / bins;
}

double Percentile(const std::vector<int64_t>& histogram, double lo, double hi, double fraction) {
  int64_t total = 0;
  for (int64_t c : histogram) total += c;
  const auto target = static_cast<int64_t>(fraction * static_cast<double>(total));
  int64_t running = 0;
  for (std::size_t b = 0; b < histogram.size(); ++b) {
    running += histogram[b];
    if (running > target) return lo + (hi - lo) * (static_cast<double>(b) + 0.5) / static_cast<double>(histogram.size());
  }
  return hi;
}

namespace detail {


namespace {

// The k-th smallest (from 0) of the non-negative finite values in `parts`, as nth_element would find
// it: the values' bit patterns order as the values do, so a histogram of their top 16 bits finds the
// one bucket that holds it, and only that bucket is sorted.
float KthSmallest(const std::vector<std::vector<float>>& parts, std::size_t k) {
  const auto bits = [](float v) {
    uint32_t b;
    std::memcpy(&b, &v, sizeof b);
    return b;
  };
  std::vector<std::size_t> buckets(std::size_t{1} << 16, 0);
  for (const auto& part : parts) {
    for (float v : part) ++buckets[bits(v) >> 16];
  }
  std::size_t below = 0;
  std::size_t bucket = 0;
  while (below + buckets[bucket] <= k) below += buckets[bucket++];
  std::vector<float> inside;
  inside.reserve(buckets[bucket]);
  for (const auto& part : parts) {
    for (float v : part) {
      if ((bits(v) >> 16) == bucket) inside.push_back(v);
    }
  }
  const auto at = inside.begin() + static_cast<std::ptrdiff_t>(k - below);
  std::nth_element(inside.begin(), at, inside.end());
  return *at;
}

}  // namespace

double EstimateNoise(const VoxelReader& reader, double air_below) {
  const Volume& v = *reader.volume;
  // A lattice of about 2^21 samples (every `stride`-th voxel per axis), gathered per sampled slice in
  // parallel and merged in slice order (the same for any thread count).
  const auto stride = std::max<int64_t>(
      2, static_cast<int64_t>(std::ceil(std::cbrt(static_cast<double>(v.voxel_count()) / (1 << 21)))));
  constexpr int64_t kReach = 2;
  const int64_t slices = v.nz() > 2 * kReach ? (v.nz() - 2 * kReach - 1) / stride + 1 : 0;
  std::vector<std::vector<float>> air(static_cast<std::size_t>(slices));
  std::vector<std::vector<float>> all(static_cast<std::size_t>(slices));
  const int64_t steps[3] = {1, v.nx(), v.nx() * v.ny()};
#pragma omp parallel for schedule(dynamic, 4)
  for (int64_t s = 0; s < slices; ++s) {
    const int64_t z = kReach + stride * s;
    all[static_cast<std::size_t>(s)].reserve(static_cast<std::size_t>(3 * (v.ny() / stride + 1) * (v.nx() / stride + 1)));
    for (int64_t y = kReach; y + kReach < v.ny(); y += stride) {
      for (int64_t x = kReach + (y + z) % stride; x + kReach < v.nx(); x += stride) {
        const float* c = v.data() + x + v.nx() * (y + v.ny() * z);
        bool is_air = true;
        float r[3];
        for (int a = 0; a < 3; ++a) {
          const int64_t d = steps[a];
          const float line[5] = {c[-2 * d], c[-d], c[0], c[d], c[2 * d]};
          for (float f : line) is_air = is_air && f < air_below;
          r[a] = std::abs(line[0] - 4.0f * line[1] + 6.0f * line[2] - 4.0f * line[3] + line[4]);
        }
        if (!std::isfinite(r[0] + r[1] + r[2])) continue;
        for (float e : r) {
          all[static_cast<std::size_t>(s)].push_back(e);
          if (is_air) air[static_cast<std::size_t>(s)].push_back(e);
        }
      }
    }
  }
  std::size_t air_count = 0;
  for (const auto& a : air) air_count += a.size();
  const std::vector<std::vector<float>>& parts = air_count >= 3000 ? air : all;
  std::size_t count = 0;
  for (const auto& part : parts) count += part.size();
  if (count == 0) return 0.0;
  return 1.4826 * static_cast<double>(KthSmallest(parts, count / 2)) / std::sqrt(70.0);
}

double SpecimenThreshold(const VolumeStats& stats) {
  if (stats.histogram.empty() || !(stats.max > stats.min)) return stats.max;
  const double otsu = OtsuThreshold(stats.histogram, stats.min, stats.max);
  const double width = (stats.max - stats.min) / static_cast<double>(stats.histogram.size());
  std::size_t mode = 0;
  for (std::size_t b = 0; b < stats.histogram.size(); ++b) {
    if (stats.min + width * static_cast<double>(b + 1) > otsu) break;
    if (stats.histogram[b] > stats.histogram[mode]) mode = b;
  }
  const double air = stats.min + width * (static_cast<double>(mode) + 0.5);
  return 0.5 * (air + otsu);
}


}  // namespace detail
}  // namespace dic
