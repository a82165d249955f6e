// A CT volume in memory: voxels, dimensions, voxel spacing and origin.
//
// Storage: every volume holds its voxels as 32-bit float, x fastest, then y, then z
// (index = x + nx * (y + ny * z)). Memory cost: 4 bytes per voxel whatever the scanner wrote
// (a 1024^3 scan takes 4 GiB); the scanner's sample type is kept in `source_type` so that
// tools can report it and write the data back in the same type. Float was chosen because every
// stage after loading (gradients, B-spline coefficients, IC-GN) works in floating point; the
// loaders convert slice by slice so no second full copy of the scan is ever held.
//
// Axes (see DESIGN.md): x = column, y = row, z = slice; z is vertical, up is +z.
// Spacing and origin are in millimetres; spacing may differ per axis (slice pitch != pixel size).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <new>
#include <string>
#include <utility>
#include <vector>

namespace dic {

// Sample types a scanner writes and ct-dic reads and writes.
enum class SampleType { kUInt8, kUInt16, kFloat32 };

// "uint8", "uint16", "float32".
const char* ToString(SampleType type);
// Accepts the names above (and "8", "16", "float"); false for anything else.
bool SampleTypeFromString(const std::string& name, SampleType* type);
// Bytes per sample of `type` in a file (1, 2 or 4).
int BytesPerSample(SampleType type);

// Where a volume's voxel spacing came from, so a tool can say how far to trust it.
enum class SpacingSource {
  kDefault,        // no metadata: 1 mm per voxel assumed
  kTiffResolution, // TIFF XResolution/YResolution with an inch or centimetre unit
  kImageJ,         // ImageJ ImageDescription (unit=, spacing=) with its resolution tags
  kImageHeader,    // MetaImage, NRRD or NIfTI header read by ITK
  kUser,           // given on the command line or in options
};
const char* ToString(SpacingSource source);

struct Dims {
  int64_t nx = 0;
  int64_t ny = 0;
  int64_t nz = 0;

  int64_t voxel_count() const { return nx * ny * nz; }
  bool operator==(const Dims& o) const { return nx == o.nx && ny == o.ny && nz == o.nz; }
  bool operator!=(const Dims& o) const { return !(*this == o); }
};

// "288 x 288 x 256".
std::string ToString(const Dims& dims);

// Voxel storage: large blocks in huge pages where the system offers them (Linux's transparent huge
// pages on request), since touching a scan's memory the first time, 4 KiB page by page, costs as
// much as reading it from a fast disk.
// AllocateVoxels throws std::bad_alloc like operator new; FreeVoxels takes the size given to it.
void* AllocateVoxels(std::size_t bytes);
void FreeVoxels(void* p, std::size_t bytes);

template <class T>
struct VoxelAllocator {
  using value_type = T;
  VoxelAllocator() = default;
  template <class U>
  VoxelAllocator(const VoxelAllocator<U>&) {}  // NOLINT(google-explicit-constructor): allocator rebind
  T* allocate(std::size_t n) { return static_cast<T*>(AllocateVoxels(n * sizeof(T))); }
  // Elements made without a value are left as they are (Volume decides what to fill them with).
  template <class U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
  void deallocate(T* p, std::size_t n) { FreeVoxels(p, n * sizeof(T)); }
  template <class U>
  bool operator==(const VoxelAllocator<U>&) const { return true; }
  template <class U>
  bool operator!=(const VoxelAllocator<U>&) const { return false; }
};

class Volume {
 public:
  Volume() = default;
  // Allocates nx*ny*nz voxels set to zero. Throws std::invalid_argument for a non-positive size
  // and std::length_error if the voxel count does not fit in memory addressing.
  explicit Volume(Dims dims, std::array<double, 3> spacing_mm = {1.0, 1.0, 1.0},
                  std::array<double, 3> origin_mm = {0.0, 0.0, 0.0});
  // The same without setting the voxels, for a caller that writes every one of them next.
  static Volume Unset(Dims dims, std::array<double, 3> spacing_mm = {1.0, 1.0, 1.0},
                      std::array<double, 3> origin_mm = {0.0, 0.0, 0.0});

  const Dims& dims() const { return dims_; }
  int64_t nx() const { return dims_.nx; }
  int64_t ny() const { return dims_.ny; }
  int64_t nz() const { return dims_.nz; }
  int64_t voxel_count() const { return dims_.voxel_count(); }
  bool empty() const { return data_.empty(); }
  // Bytes held by the voxels (4 per voxel).
  std::size_t memory_bytes() const { return data_.size() * sizeof(float); }

  int64_t index(int64_t x, int64_t y, int64_t z) const { return x + dims_.nx * (y + dims_.ny * z); }
  float& operator()(int64_t x, int64_t y, int64_t z) { return data_[static_cast<std::size_t>(index(x, y, z))]; }
  float operator()(int64_t x, int64_t y, int64_t z) const {
    return data_[static_cast<std::size_t>(index(x, y, z))];
  }

  float* data() { return data_.data(); }
  const float* data() const { return data_.data(); }
  // First voxel of slice z (nx*ny contiguous voxels).
  float* slice(int64_t z) { return data_.data() + z * dims_.nx * dims_.ny; }
  const float* slice(int64_t z) const { return data_.data() + z * dims_.nx * dims_.ny; }

  // Voxel size in mm along x, y, z.
  std::array<double, 3> spacing_mm = {1.0, 1.0, 1.0};
  // Physical position (mm) of the centre of voxel (0, 0, 0).
  std::array<double, 3> origin_mm = {0.0, 0.0, 0.0};
  // The sample type the file held (the voxels are float whatever it was).
  SampleType source_type = SampleType::kFloat32;
  SpacingSource spacing_source = SpacingSource::kDefault;
  // Things the loader did that a user should hear about (e.g. "inverted MinIsWhite grey levels").
  std::vector<std::string> load_notes;

 private:
  struct UnsetTag {};
  Volume(Dims dims, std::array<double, 3> spacing_mm, std::array<double, 3> origin_mm, UnsetTag);

  Dims dims_;
  std::vector<float, VoxelAllocator<float>> data_;
};

// Grey-level statistics over the finite voxels; non-finite (NaN, inf) voxels are counted apart.
struct VolumeStats {
  double min = 0.0;
  double max = 0.0;
  double mean = 0.0;
  double stddev = 0.0;
  int64_t finite_count = 0;
  int64_t nonfinite_count = 0;
  // Histogram of finite voxels over [min, max] in equal bins.
  std::vector<int64_t> histogram;
};

// Deterministic whatever the thread count: partial sums per slice, combined in slice order. Without
// `spread`, the pass for the standard deviation is skipped (stddev is NaN; the mean is the same).
VolumeStats ComputeStats(const Volume& volume, int histogram_bins = 16, bool spread = true);

}  // namespace dic
