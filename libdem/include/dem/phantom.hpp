// Granular phantoms: synthetic CT scans of spherical grains with exactly known motion.
//
// A manufactured solution for validating the measurement chain (DVC, strain): grains of two
// phases (sand bright, tire chips darker) in air, each with a grey-level texture fixed to the
// grain, rendered with partial volume at every surface, a Gaussian point spread function and
// Gaussian noise. The deformed state is rendered anew from the moved grains (never by resampling
// the reference scan), so a correlation test measures the correlator, not a resampler.
//
// Texture: a sum of plane waves in the grain's own frame, g(p) = m + a * sum_k cos(k_k . q + phi_k)
// with q = p - c the position relative to the grain centre. Interior voxels take the exact
// average of g over the voxel's cube (each wave's average is its centre value times
// prod_i sinc(k_i / 2)); voxels cut by a grain surface are supersampled (4^3 points).
// All random numbers come from a counter-based hash (splitmix64) of the seed, so a phantom is the
// same on every machine and for every thread count.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include "dic/volume.hpp"

namespace dem {

enum class PhantomPhase { kSand, kTireChip };

struct PhantomGrain {
  std::array<double, 3> centre;  // voxels, in the reference state
  double radius = 0.0;           // voxels
  PhantomPhase phase = PhantomPhase::kSand;
  uint64_t texture_seed = 0;
};

struct PhantomOptions {
  dic::Dims dims{96, 96, 96};
  double radius_min = 7.5;        // voxels (grain diameters 15-25 voxels)
  double radius_max = 12.5;       // voxels
  double tire_chip_fraction = 0.2;  // share of grains that are tire chips, 0..1
  int max_grains = 100000;
  double grey_air = 30.0;
  double grey_sand = 190.0;
  double grey_tire_chip = 110.0;
  double texture_amplitude = 18.0;  // grey levels per wave
  double blur_sigma = 0.7;          // voxels, Gaussian point spread function
  double noise_sigma = 3.0;         // grey levels (1.5% of a 0-200 range)
  uint64_t seed = 1;

  bool IsValid(std::string* why) const;
};

// Places non-overlapping grains by random sequential addition until no more fit
// (about 35-40 % solid) or max_grains is reached. Centres may lie near the faces: grains are cut
// by the field of view as in a real scan.
std::vector<PhantomGrain> PlaceGrains(const PhantomOptions& options);

// Displacement (voxels) of the grain whose reference centre is `centre`.
using GrainMotion = std::function<std::array<double, 3>(const std::array<double, 3>& centre)>;

// Renders the grains, each moved rigidly by `motion` (no motion: the reference state).
// `noise_stream` selects an independent noise realisation (use a different one per scan).
dic::Volume RenderPhantom(const std::vector<PhantomGrain>& grains, const PhantomOptions& options,
                          const GrainMotion& motion = nullptr, uint64_t noise_stream = 0);

}  // namespace dem
