// Separable Gaussian smoothing of a volume (replicated borders).
#pragma once

#include "dic/volume.hpp"

namespace dic::detail {

// Returns `volume` convolved with a Gaussian of standard deviation `sigma` voxels per axis (kernel
// radius ceil(3 sigma)); non-finite voxels are taken as `fill`. Deterministic for any thread count.
Volume GaussianSmooth(const Volume& volume, double sigma, float fill);

}  // namespace dic::detail
