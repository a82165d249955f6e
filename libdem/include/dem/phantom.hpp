// Granular phantoms: synthetic CT scans of spherical grains with exactly known motion.
//
// A manufactured solution for validating the measurement chain (DVC, strain): grains of two
// phases (sand bright, tire chips darker) in air, each with a grey-level texture fixed to the
// grain, rendered with partial volume at every surface, a Gaussian point spread function and
// Gaussian noise. The deformed state is rendered anew from the moved grains (never by resampling
// the reference scan), so a correlation test measures the correlator, not a resampler.
//
// Image formation, evaluated in closed form at every voxel centre: the scene convolved with the point
// spread function, a Gaussian of variance blur_sigma^2 + 1/12 per axis (the optics and the voxel's own
// integration). A grain's outline becomes the exact Gaussian-blurred ball,
//   I(d) = (erf((r-d)/(s sqrt2)) + erf((r+d)/(s sqrt2)))/2 - s/(d sqrt(2 pi)) (e^{-(r-d)^2/2s^2} - e^{-(r+d)^2/2s^2}),
// and its texture, a sum of plane waves fixed to the grain, g(q) = m + sum_k a_k cos(k_k . q + phi_k)
// with q = p - c, passes each wave with gain exp(-|k|^2 s^2 / 2). The value of a voxel is therefore a
// smooth function of its position relative to the grains: a grain moved by a sub-voxel amount gives
// exactly the moved, sampled image (no resampling, no supersampling staircase). Gaussian noise follows.
// All random numbers come from a counter-based hash (splitmix64) of the seed, so a phantom is the
// same on every machine and for every thread count.
//
// Optionally the grains sit in a direct shear box: the aluminium walls of a lower and an upper half,
// a rectangular frame in x and y with a gap at the shear plane, each half moved rigidly on its own.
// A wall is an axis-aligned slab in its box's frame, and the blurred slab is exact in closed form
// (a product of erf differences, the Gaussian being isotropic), so moved walls are exact too. Grains
// may also rotate: the texture is fixed to the grain, so it turns with it.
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

// The aluminium walls of a two-half shear box (all lengths in voxels).
struct PhantomBox {
  bool enabled = false;
  double margin = 8.0;     // air between each x and y face of the field of view and the wall's outer face
  double thickness = 6.0;  // wall thickness
  double gap = 2.0;        // air between the halves, centred on the shear plane
  double shear_plane_z = -1.0;  // negative: the middle of the field of view
  double grey = 125.0;     // aluminium: between air and sand

  // The cavity the soil fills: [lo, hi] on x and y (voxel coordinates of the faces).
  std::array<double, 2> CavityX(const dic::Dims& dims) const;
  std::array<double, 2> CavityY(const dic::Dims& dims) const;
  double PlaneZ(const dic::Dims& dims) const;
};

struct PhantomOptions {
  dic::Dims dims{96, 96, 96};
  double radius_min = 7.5;        // voxels (grain diameters 15-25 voxels)
  double radius_max = 12.5;       // voxels
  double tire_chip_fraction = 0.2;  // share of grains that are tire chips, 0..1
  double solid_fraction = 0.55;     // target share of the field of view inside grains (sand: 0.55-0.65)
  int max_grains = 100000;
  double grey_air = 30.0;
  double grey_sand = 190.0;
  double grey_tire_chip = 110.0;
  double texture_amplitude = 25.0;  // grey levels, RMS of the texture inside a grain
  double blur_sigma = 0.7;          // voxels, Gaussian point spread function (besides the voxel's 1/12)
  double noise_sigma = 3.0;         // grey levels (1.5% of a 0-200 range)
  uint64_t seed = 1;
  PhantomBox box;  // walls: off by default (grains fill the whole field of view)

  bool IsValid(std::string* why) const;
};

// Packs non-overlapping grains to about `solid_fraction` of the field of view by collective
// rearrangement: random centres with shrunken radii, then sweeps that push overlapping pairs apart
// while the radii grow back to full size (the idea of radius expansion in DEM packing). Grains that
// still overlap at the end are dropped. Centres fill the field of view and a margin of one radius_max
// around it, so grains are cut by its faces as in a real scan and the packing is as dense there.
// With box walls the centres stay inside the cavity in x and y (grains touch no wall); flat walls
// lower the density the rearrangement reaches: 0.5 packs, 0.55 leaves many overlaps that are dropped.
std::vector<PhantomGrain> PlaceGrains(const PhantomOptions& options);

// Displacement (voxels) of the grain whose reference centre is `centre`.
using GrainMotion = std::function<std::array<double, 3>(const std::array<double, 3>& centre)>;

// Renders the grains, each moved by `motion` (no motion: the reference state) and deformed about its
// centre by the displacement gradient `grain_gradient` (du/dx, du/dy, du/dz, dv/dx, ..., dw/dz; zero:
// rigid grains), so that a homogeneous affine field deforms grains and pores alike. `noise_stream`
// selects an independent noise realisation (use a different one per scan).
dic::Volume RenderPhantom(const std::vector<PhantomGrain>& grains, const PhantomOptions& options,
                          const GrainMotion& motion = nullptr, uint64_t noise_stream = 0,
                          const std::array<double, 9>& grain_gradient = {});

// A small rigid motion: x -> x + t + R(w)(x - c) - (x - c), R(w) the rotation by the vector w (rad).
struct PhantomRigid {
  std::array<double, 3> translation{};
  std::array<double, 3> rotation{};  // rotation vector (rad)
  std::array<double, 3> centre{};
};

// Rotation vector (rad) of the grain whose reference centre is `centre`.
using GrainRotation = std::function<std::array<double, 3>(const std::array<double, 3>& centre)>;

struct PhantomScene {
  GrainMotion displacement;            // null: grains stay
  GrainRotation rotation;              // null: grains do not turn
  std::array<double, 9> grain_gradient{};
  PhantomRigid lower_box;              // motion of the lower half's walls (used when options.box.enabled)
  PhantomRigid upper_box;
};

// The general form: grains moved, turned and deformed, box walls moved with their halves.
dic::Volume RenderPhantom(const std::vector<PhantomGrain>& grains, const PhantomOptions& options,
                          const PhantomScene& scene, uint64_t noise_stream);

// Row-major rotation matrix of the rotation vector w (Rodrigues).
std::array<double, 9> RotationMatrix(const std::array<double, 3>& w);

}  // namespace dem
