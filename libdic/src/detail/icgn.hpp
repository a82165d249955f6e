// IC-GN sub-voxel refinement of one subset (first-order shape function, ZNSSD), after Pan et al. 2013.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

#include "detail/bspline.hpp"
#include "detail/fft_search.hpp"
#include "detail/icgn_kernels.hpp"
#include "dic/correlation.hpp"

namespace dic::detail {

// Shape-function parameters p = (u, ux, uy, uz, v, vx, vy, vz, w, wx, wy, wz): the displacement of
// the subset centre and its gradient (ux = du/dx, ...), in voxels.
using ShapeParameters = std::array<double, 12>;

ShapeParameters MakeShape(const std::array<double, 3>& displacement, const std::array<double, 9>& gradient);

// The reference subset with everything IC-GN precomputes once: normalised grey levels, gradients
// (4th-order central differences) and the Gauss-Newton Hessian of the ZNSSD criterion.
struct ReferenceSubset {
  int size = 0;
  std::array<int64_t, 3> centre{};
  double stddev = 0.0;  // of the raw grey levels
  // Predicted standard deviation (voxels) of the displacement from image noise, largest component.
  double predicted_error = 0.0;
  std::vector<float> f;  // (f - mean) / norm
  std::vector<float> gx, gy, gz;  // gradients of the normalised values
  std::vector<float> block;  // scratch: the subset with a two-voxel margin
  Eigen::Matrix<double, 12, 12> hessian;
  Eigen::LLT<Eigen::Matrix<double, 12, 12>> cholesky;
};

// Fills `out` for the subset centred at `centre`; returns kConverged when usable, kOutOfBounds if the
// subset and its gradient stencil do not fit in the scan, kLowTexture if its grey levels vary less
// than `min_stddev` or the Hessian is ill-conditioned. `noise_sigma` (grey levels) sets the
// predicted error.
PointStatus PrepareReference(const VoxelReader& reference, const std::array<int64_t, 3>& centre, int size,
                             double min_stddev, double noise_sigma, ReferenceSubset* out);

struct Refinement {
  ShapeParameters p{};
  double zncc = -1.0;
  int iterations = 0;
  PointStatus status = PointStatus::kMaxIterations;
};

// Runs IC-GN from `initial`; status is kConverged, kMaxIterations, kOutOfBounds or kLowTexture.
Refinement RefineIcgn(const ReferenceSubset& subset, const BSplineVolume& deformed, const ShapeParameters& initial,
                      int max_iterations, double convergence, IcgnScratch* scratch);

}  // namespace dic::detail
