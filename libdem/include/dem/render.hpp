// Synthetic CT scans of DEM states: what the scanner would record of the clumps and the box at a scan
// point, in libdic's Volume, so a simulation is measured exactly as a recording is.
//
// Image formation, evaluated at every voxel centre p (mm, in the simulation's frame):
// - Every solid is convolved with the point spread function: a Gaussian of variance
//   blur_mm^2 + voxel_a^2 / 12 along each axis a (the optics and reconstruction, and the voxel's own
//   integration over its extent; the slice pitch may differ from the pixel size).
// - A sphere of radius r at distance d: the exact Gaussian-blurred ball (see phantom.hpp), with the
//   variance taken along the direction from the centre (sigma_n^2 = sum n_a^2 sigma_a^2; exact for
//   isotropic voxels). A clump of two spheres: f = f1 + f2 - f1 f2, exact wherever one sphere's share
//   is 0 or 1 (everywhere but a ring of about sigma^2 around the neck).
// - Texture fixed to the clump, so it moves and rotates with it as mineral texture does: a sum of plane
//   waves in the clump's body frame, g(q) = a sum_k cos(k_k . q + phi_k), each passed with its exact
//   gain exp(-sum_a k_a^2 sigma_a^2 / 2). Seeded by the clump's index: the same grain looks the same
//   in every scan.
// - The aluminium walls of both boxes, their floor and the platen (inside the upper box with 0.5 mm of
//   clearance to its walls, tilted if physics.platen_tilt turned it), each a cuboid (exact: a product of erf differences per axis) or a
//   tube about a vertical axis (round boxes: erf of the radial distance), of `wall_thickness_mm`, on the
//   outer side of the DEM's wall surfaces, where they stand at the scan. The DEM's lids (its device for
//   holding the soil beside the upper box) are not drawn: the apparatus has none.
// - Grey level: each material's level, a share-weighted mean where solids touch (contact overlaps),
//   air in the rest; then beam-hardening cupping (solids darker towards the rotation axis), ring
//   artefacts (concentric about the rotation axis, the same in every slice), noise (Gaussian or
//   Poisson counts), rounding to 8 or 16 bits.
// All random numbers are counter-based (splitmix64) from the seed: same scan on any machine, for any
// thread count.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "dem/shear_test.hpp"
#include "dic/volume.hpp"

namespace dem {

enum class NoiseKind { kNone, kGaussian, kPoisson };
const char* ToString(NoiseKind kind);

// Grey levels, texture and noise are fractions of the output's full scale (255 or 65535).
struct ImagingModel {
  // The reference study's scanner (Table 3): a 1024^2 matrix at 106 um, 90 um slices.
  std::array<double, 3> voxel_mm{0.106, 0.106, 0.090};
  double blur_mm = 0.075;       // Gaussian point spread (sigma), besides each voxel's own integration
  double grey_air = 0.12;
  double grey_tire = 0.40;      // rubber (1.15 g/cm^3): darker than sand
  double grey_aluminium = 0.55; // the box walls: between the tire chips and the sand
  double grey_sand = 0.78;      // quartz (2.65 g/cm^3): the brightest
  double texture_rms = 0.09;    // RMS of the texture inside a grain
  double texture_wavelength_min_voxels = 4.0;
  double texture_wavelength_max_voxels = 10.0;
  NoiseKind noise = NoiseKind::kGaussian;
  double noise_sigma = 0.012;   // Gaussian noise
  double photons = 2000.0;      // Poisson: counts of a voxel at full scale
  double ring_amplitude = 0.0;  // ring artefacts: RMS of the rings' levels (0: none)
  int rings = 12;
  double cupping = 0.0;         // beam hardening: a solid on the rotation axis is this share darker
  int bits = 8;                 // 8 or 16
  double wall_thickness_mm = 1.5;
  // Field of view (mm, in the simulation's frame): x0, x1, y0, y1, z0, z1, the voxel centres' span.
  // Unset: everything the scans hold (grains, walls) with `fov_margin_mm` of air around it.
  std::optional<std::array<double, 6>> fov_mm;
  double fov_margin_mm = 0.5;
  uint64_t seed = 1;

  bool IsValid(std::string* why) const;
};

// Reads an imaging TOML: keys voxel_mm = [x, y, z], blur_mm, wall_thickness_mm, bits, seed; [grey]
// air, tire, aluminium, sand; [texture] rms, wavelength_min_voxels, wavelength_max_voxels; [noise] kind
// ("none", "gaussian", "poisson"), sigma, photons; [artefacts] ring_amplitude, rings, cupping;
// [fov] x_mm = [lo, hi], y_mm, z_mm, margin_mm. Unknown keys and invalid values throw ConfigError
// naming the file and the key.
ImagingModel LoadImagingModel(const std::string& path);
ImagingModel ParseImagingModel(const std::string& text, const std::string& origin);

// Where the scan's voxels are: voxel (i, j, k)'s centre is origin_mm + (i, j, k) * voxel_mm.
struct FieldOfView {
  dic::Dims dims;
  std::array<double, 3> origin_mm{};
  std::array<double, 3> voxel_mm{};
  std::array<double, 3> ToVoxel(const std::array<double, 3>& p_mm) const;
  std::array<double, 3> ToMm(const std::array<double, 3>& voxel) const;
};

// The same field of view for every scan of a series: the model's fov_mm, or the span of every grain and
// wall of every scan, with the margin. Throws ConfigError when it would exceed 2048 voxels on an axis.
FieldOfView FieldOfViewFor(const std::vector<ScanState>& scans, const ImagingModel& model);

struct RenderStats {
  int64_t clumps_drawn = 0;
  int64_t parts_drawn = 0;
  double seconds = 0.0;
};

// Renders one scan point. `noise_stream` selects an independent noise realisation (one per scan).
dic::Volume RenderScan(const ScanState& scan, const ImagingModel& model, const FieldOfView& fov,
                       uint64_t noise_stream, RenderStats* stats = nullptr);

}  // namespace dem
