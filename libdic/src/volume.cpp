#include "dic/volume.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <new>
#include <stdexcept>
#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace dic {

const char* ToString(SampleType type) {
  switch (type) {
    case SampleType::kUInt8: return "uint8";
    case SampleType::kUInt16: return "uint16";
    case SampleType::kFloat32: return "float32";
  }
  return "unknown";
}

bool SampleTypeFromString(const std::string& name, SampleType* type) {
  if (name == "uint8" || name == "8") {
    *type = SampleType::kUInt8;
  } else if (name == "uint16" || name == "16") {
    *type = SampleType::kUInt16;
  } else if (name == "float32" || name == "float") {
    *type = SampleType::kFloat32;
  } else {
    return false;
  }
  return true;
}

int BytesPerSample(SampleType type) {
  switch (type) {
    case SampleType::kUInt8: return 1;
    case SampleType::kUInt16: return 2;
    case SampleType::kFloat32: return 4;
  }
  return 0;
}

const char* ToString(SpacingSource source) {
  switch (source) {
    case SpacingSource::kDefault: return "not in the file: assumed; pass --spacing";
    case SpacingSource::kTiffResolution: return "TIFF resolution tags";
    case SpacingSource::kImageJ: return "ImageJ metadata";
    case SpacingSource::kImageHeader: return "image header";
    case SpacingSource::kUser: return "user";
  }
  return "unknown";
}

std::string ToString(const Dims& dims) {
  return std::to_string(dims.nx) + " x " + std::to_string(dims.ny) + " x " + std::to_string(dims.nz);
}

namespace {
constexpr std::size_t kHugePage = std::size_t{2} << 20;
// Below this a block stays with operator new (huge pages would waste most of their 2 MiB).
constexpr std::size_t kHugeFrom = std::size_t{4} << 20;
}  // namespace

void* AllocateVoxels(std::size_t bytes) {
#if defined(__linux__)
  if (bytes >= kHugeFrom) {
    const std::size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
    void* p = std::aligned_alloc(kHugePage, rounded);
    if (p == nullptr) throw std::bad_alloc();
    madvise(p, rounded, MADV_HUGEPAGE);  // advice only: without it the block is still good
    return p;
  }
#endif
  return ::operator new(bytes);
}

void FreeVoxels(void* p, std::size_t bytes) {
#if defined(__linux__)
  if (bytes >= kHugeFrom) {
    std::free(p);
    return;
  }
#endif
  ::operator delete(p);
}

Volume::Volume(Dims dims, std::array<double, 3> spacing, std::array<double, 3> origin, UnsetTag)
    : spacing_mm(spacing), origin_mm(origin), dims_(dims) {
  if (dims.nx <= 0 || dims.ny <= 0 || dims.nz <= 0) {
    throw std::invalid_argument("Volume: dimensions must be positive, got " + ToString(dims));
  }
  const int64_t max_voxels = std::numeric_limits<int64_t>::max() / dims.nx / dims.ny;
  if (dims.nz > max_voxels ||
      static_cast<uint64_t>(dims.voxel_count()) > data_.max_size()) {
    throw std::length_error("Volume: " + ToString(dims) + " voxels cannot be addressed");
  }
  data_.resize(static_cast<std::size_t>(dims.voxel_count()));
}

Volume::Volume(Dims dims, std::array<double, 3> spacing, std::array<double, 3> origin)
    : Volume(dims, spacing, origin, UnsetTag{}) {
  // In parallel, so that the first touch of the pages is spread over the cores as well.
  const int64_t n = voxel_count();
  float* data = data_.data();
#pragma omp parallel for schedule(static) if (n > (int64_t{1} << 22))
  for (int64_t z = 0; z < dims.nz; ++z) std::fill(data + z * dims.nx * dims.ny, data + (z + 1) * dims.nx * dims.ny, 0.0f);
}

Volume Volume::Unset(Dims dims, std::array<double, 3> spacing, std::array<double, 3> origin) {
  return Volume(dims, spacing, origin, UnsetTag{});
}

namespace {

// Running moments of one slice, merged with Chan et al.'s pairwise formula.
struct Moments {
  int64_t n = 0;
  int64_t nonfinite = 0;
  double mean = 0.0;
  double m2 = 0.0;
  double min = std::numeric_limits<double>::infinity();
  double max = -std::numeric_limits<double>::infinity();

  void Merge(const Moments& o) {
    nonfinite += o.nonfinite;
    if (o.n == 0) return;
    if (n == 0) {
      const int64_t keep = nonfinite;
      *this = o;
      nonfinite = keep;
      return;
    }
    const double total = static_cast<double>(n + o.n);
    const double delta = o.mean - mean;
    mean += delta * static_cast<double>(o.n) / total;
    m2 += o.m2 + delta * delta * static_cast<double>(n) * static_cast<double>(o.n) / total;
    n += o.n;
    min = std::min(min, o.min);
    max = std::max(max, o.max);
  }
};

}  // namespace

VolumeStats ComputeStats(const Volume& volume, int histogram_bins, bool spread) {
  VolumeStats stats;
  if (volume.empty()) return stats;
  const int64_t nz = volume.nz();
  const int64_t slice_size = volume.nx() * volume.ny();

  std::vector<Moments> per_slice(static_cast<std::size_t>(nz));
#pragma omp parallel for schedule(static)
  for (int64_t z = 0; z < nz; ++z) {
    const float* s = volume.slice(z);
    Moments m;
    // Vector lanes of a fixed count (the build's), so the sums' order depends on neither the thread
    // count nor the processor.
    double sum = 0.0;
    int64_t finite = 0;
    float lo = std::numeric_limits<float>::infinity();
    float hi = -std::numeric_limits<float>::infinity();
#pragma omp simd reduction(+ : sum, finite) reduction(min : lo) reduction(max : hi)
    for (int64_t i = 0; i < slice_size; ++i) {
      const float v = s[i];
      const bool ok = std::isfinite(v);
      finite += ok ? 1 : 0;
      sum += ok ? static_cast<double>(v) : 0.0;
      lo = std::min(lo, ok ? v : std::numeric_limits<float>::infinity());
      hi = std::max(hi, ok ? v : -std::numeric_limits<float>::infinity());
    }
    m.n = finite;
    m.nonfinite = slice_size - finite;
    if (m.n > 0) {
      m.min = lo;
      m.max = hi;
      m.mean = sum / static_cast<double>(m.n);
    }
    if (m.n > 0 && spread) {
      double m2 = 0.0;
      const double mean = m.mean;
#pragma omp simd reduction(+ : m2)
      for (int64_t i = 0; i < slice_size; ++i) {
        const double d = std::isfinite(s[i]) ? s[i] - mean : 0.0;
        m2 += d * d;
      }
      m.m2 = m2;
    }
    per_slice[static_cast<std::size_t>(z)] = m;
  }
  Moments all;
  for (const Moments& m : per_slice) all.Merge(m);

  stats.finite_count = all.n;
  stats.nonfinite_count = all.nonfinite;
  if (all.n == 0) return stats;
  stats.min = all.min;
  stats.max = all.max;
  stats.mean = all.mean;
  stats.stddev = spread ? std::sqrt(all.m2 / static_cast<double>(all.n)) : std::numeric_limits<double>::quiet_NaN();

  if (histogram_bins <= 0) return stats;
  const auto bins = static_cast<std::size_t>(histogram_bins);
  const double range = stats.max - stats.min;
  const double scale = range > 0.0 ? static_cast<double>(histogram_bins) / range : 0.0;
  std::vector<int64_t> counts(static_cast<std::size_t>(nz) * bins, 0);
#pragma omp parallel for schedule(static)
  for (int64_t z = 0; z < nz; ++z) {
    const float* s = volume.slice(z);
    int64_t* h = counts.data() + static_cast<std::size_t>(z) * bins;
    for (int64_t i = 0; i < slice_size; ++i) {
      if (!std::isfinite(s[i])) continue;
      auto b = static_cast<int64_t>((s[i] - stats.min) * scale);
      b = std::clamp<int64_t>(b, 0, histogram_bins - 1);
      ++h[b];
    }
  }
  stats.histogram.assign(bins, 0);
  for (int64_t z = 0; z < nz; ++z) {
    for (std::size_t b = 0; b < bins; ++b) stats.histogram[b] += counts[static_cast<std::size_t>(z) * bins + b];
  }
  return stats;
}

}  // namespace dic
