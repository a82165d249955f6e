// IC-GN's inner loop, once per iteration: the deformed scan sampled at the warped subset (cubic
// B-splines), then the ZNSSD criterion and its gradient sum J^T e. One implementation per SIMD path
// (dic/simd.hpp); RefineIcgn takes the active one.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "dic/simd.hpp"

namespace dic::detail {

class BSplineVolume;
struct ReferenceSubset;

// What one evaluation reads: the reference subset, the deformed scan's coefficients, and the warp
// x -> centre + W (x, 1) of the subset's relative coordinates, W the top three rows of the 4x4 warp.
struct WarpedSubset {
  const ReferenceSubset* subset = nullptr;
  const BSplineVolume* deformed = nullptr;
  double centre[3] = {};
  double warp[3][4] = {};
};

// Buffers an evaluation reuses between iterations and points (one per thread).
struct IcgnScratch {
  std::vector<double> values;  // baseline: sampled grey levels
  std::vector<float> samples;  // vector paths: sampled grey levels
  std::vector<float> weights;  // vector paths: one row's B-spline weights and coefficient offsets
};

// Fills b = sum J^T e and the criterion sum e^2 (e = f~ - g~, both zero-mean and unit-norm). Returns
// false where the sampled grey levels do not vary (the criterion is undefined). The warped subset must
// lie where BSplineVolume::Inside holds.
using EvaluateFunction = bool (*)(const WarpedSubset& in, IcgnScratch* scratch, double b[12], double* criterion);

// The implementation for `path`; the path must run on this processor.
EvaluateFunction EvaluateFor(SimdPath path);

// Makes the reference subset's grey levels zero-mean and unit-norm (f~ = (f - mean) inv_norm, the
// gradients times inv_norm) in place, and fills moments[p][m]: the sums over the subset of gradient
// product p of (xx, xy, xz, yy, yz, zz) times monomial m of (1, x, y, z, xx, xy, xz, yy, yz, zz).
using NormaliseFunction = void (*)(ReferenceSubset* subset, double mean, double inv_norm, double moments[6][10]);

// The implementation for `path`; the path must run on this processor.
NormaliseFunction NormaliseFor(SimdPath path);

}  // namespace dic::detail
