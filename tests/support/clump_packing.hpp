// A loose packing of textured two-sphere clumps filling a field of view of voxels of 0.1 mm (grains 7-10
// voxels in radius, the size the DVC wants, at a solid fraction of 0.5): the scan the render tests
// correlate and the render benchmark times.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

#include "dem/phantom.hpp"
#include "dem/render.hpp"

namespace ctdic_test {

inline dem::ScanState ClumpPacking(const std::array<int64_t, 3>& dims, uint64_t seed) {
  dem::PhantomOptions o;
  o.dims = {dims[0], dims[1], dims[2]};
  o.radius_min = 7.0;
  o.radius_max = 10.0;
  o.solid_fraction = 0.5;
  o.seed = seed;
  dem::ScanState scan;
  int id = 0;
  for (const auto& g : dem::PlaceGrains(o)) {
    dem::ParticleState p;
    p.clump = id;
    p.material = g.phase == dem::PhantomPhase::kSand ? 0 : 1;
    // Two spheres inside the phantom grain's ball, turned about an axis that changes from grain to grain.
    p.radius_mm = 0.1 * 0.72 * g.radius;
    p.half_length_mm = 0.1 * 0.28 * g.radius;
    p.position_mm = {0.1 * g.centre[0], 0.1 * g.centre[1], 0.1 * g.centre[2]};
    const double axis[3] = {std::sin(id * 1.3), std::cos(id * 0.7), 0.5};
    const double angle = 0.37 * id;
    const double s = std::sin(0.5 * angle) / std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    p.orientation = {std::cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s};
    scan.particles.push_back(p);
    ++id;
  }
  return scan;
}

}  // namespace ctdic_test
