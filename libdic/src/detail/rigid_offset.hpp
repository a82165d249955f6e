// Coarse registration of two whole scans: the rigid translation that best aligns them.
#pragma once

#include <array>

#include "dic/volume.hpp"

namespace dic::detail {

// The translation (voxels) of `deformed` relative to `reference`, by phase correlation of both scans
// downsampled to about 128^3 voxels (Hann-windowed, zero-padded by half). Accurate to about half the
// downsampling factor; the FFT search around it does the rest.
std::array<double, 3> EstimateRigidOffset(const Volume& reference, const Volume& deformed, float reference_fill,
                                          float deformed_fill);

}  // namespace dic::detail
