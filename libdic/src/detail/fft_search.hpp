// Integer displacement search by FFT cross-correlation of one subset over a search window.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <mutex>
#include <vector>

#include "dic/volume.hpp"

namespace dic::detail {

// Reads voxels with non-finite values replaced by `fill`, so NaNs never enter a correlation.
struct VoxelReader {
  const Volume* volume = nullptr;
  float fill = 0.0f;
  float operator()(int64_t x, int64_t y, int64_t z) const {
    const float v = (*volume)(x, y, z);
    return std::isfinite(v) ? v : fill;
  }
};

// FFTW's planner is not thread-safe: every plan is made and destroyed under this lock.
std::mutex& FftwPlannerMutex();

// The smallest n' >= n whose only prime factors are 2, 3, 5 and 7 (fast FFT sizes).
int SmoothFftSize(int n);

struct SearchPeak {
  bool found = false;
  std::array<double, 3> displacement{};  // voxels: integer peak plus a parabolic sub-voxel estimate
  double zncc = -1.0;
};

// One search window size with its FFTW plans and buffers; not shared between threads. Plans are made
// with FFTW_ESTIMATE (the same plan every run, so results do not depend on timing) under a lock.
class FftSearch {
 public:
  FftSearch(int subset, int radius);
  ~FftSearch();
  FftSearch(const FftSearch&) = delete;
  FftSearch& operator=(const FftSearch&) = delete;

  int radius() const { return radius_; }

  // The displacement (within +-radius of `guess`, rounded) that maximises the ZNCC of the reference
  // subset centred at `centre` against the deformed scan. Shifts whose subset would leave the deformed
  // scan are not considered.
  SearchPeak Search(const VoxelReader& reference, const VoxelReader& deformed, const std::array<int64_t, 3>& centre,
                    const std::array<double, 3>& guess);

 private:
  int subset_;
  int radius_;
  int window_;  // FFT size per axis: the smallest 2,3,5,7-smooth size >= subset + 2 * radius
  float* real_ = nullptr;
  void* reference_hat_ = nullptr;  // fftwf_complex*
  void* window_hat_ = nullptr;
  void* forward_ = nullptr;  // fftwf_plan
  void* inverse_ = nullptr;
  std::vector<double> box_sum_;
  std::vector<double> box_sum2_;
  std::vector<double> scratch_;
};

}  // namespace dic::detail
