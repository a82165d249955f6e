// Scenes made another way than the project's phantoms (dem::RenderPhantom), so that the correlator and
// the box-motion code are tried on images they were not tuned to: ellipsoidal grains with a smooth
// value-noise texture instead of spheres with plane waves, soft erf edges instead of an exact blurred
// ball, and shear-box walls with machining marks, bolts and soil packed against them. Every scene is a
// function of position sampled at voxel centres, so a moved state is exact, not resampled.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "dic/volume.hpp"

namespace ctdic_test {

struct EllipsoidSoilOptions {
  std::array<double, 3> lo{0, 0, 0};     // grain centres are drawn in [lo, hi] (voxels)
  std::array<double, 3> hi{96, 96, 96};
  double radius_min = 4.5;  // longest semi-axis (voxels); the others are 55-100 % of it
  double radius_max = 8.5;
  double texture_scale = 2.5;  // voxels, of the grains' value-noise texture
  double edge_sigma = 0.8;     // voxels, the soft edge of a grain
  double grey_air = 28.0;
  double air_texture = 4.0;  // grey levels of faint texture in the pores
  double grey_sand = 180.0;
  double grey_tire = 105.0;
  double tire_share = 0.3;
  uint64_t seed = 1;
  int max_grains = 8000;
};

// Grains placed by random sequential addition (no two closer than 0.8 of their summed radii).
class EllipsoidSoil {
 public:
  explicit EllipsoidSoil(const EllipsoidSoilOptions& options);
  // The grey level at a point of the reference state (voxels).
  double operator()(double x, double y, double z) const;
  std::size_t grains() const { return grains_.size(); }

 private:
  struct Grain {
    std::array<double, 3> centre;
    std::array<double, 3> axes;
    std::array<double, 9> rotation;  // rows: the grain's axes in the scan's frame
    double grey;
    uint64_t texture_seed;
  };
  EllipsoidSoilOptions options_;
  std::vector<Grain> grains_;
  // Grains by cell of a coarse grid over [lo - reach, hi + reach], for the lookup.
  std::array<double, 3> cell_origin_{};
  std::array<int64_t, 3> cells_{};
  double cell_size_ = 1.0;
  std::vector<std::vector<int>> cell_grains_;
};

// `grey` at every voxel centre, plus Gaussian noise of `noise_sigma` from a counter-based hash of
// `noise_seed` and the voxel (the same for any thread count).
dic::Volume SampleScene(dic::Dims dims, const std::function<double(double, double, double)>& grey,
                        double noise_sigma, uint64_t noise_seed);

// A direct shear box as a real one is scanned: four aluminium plates per half (two side plates normal
// to x, a front and back pair normal to y), each with machining marks along z and x and steel bolts
// through the side plates; soil packed against their inner faces; air outside. Between the scans the
// lower box (plates and soil) slides `shear` along x and the upper box stays put; the soil shears in a
// band `band` thick about the plane, which dilates by `dilation`: the soil above it rises that far in
// its box. The deformed scan drifts in brightness.
struct ShearBoxWallsOptions {
  dic::Dims dims{144, 100, 112};
  std::array<double, 2> cavity_x{22, 114};  // the soil's extent inside the plates (voxels)
  std::array<double, 2> cavity_y{14, 86};
  double thickness = 6.0;
  double gap = 2.0;  // between the halves' plates, about the plane
  double plane_z = 56.0;
  double plate_grey = 150.0;
  double machining = 5.0;  // grey levels, amplitude of the marks along z, and of those along x
  bool walls = true;
  bool bolts = true;
  double shear = 14.2;
  double band = 20.0;
  double dilation = 1.2;
  double noise_sigma = 2.0;
  double gain = 1.04;  // the deformed scan's brightness: gain * grey + offset
  double offset = 3.0;
  uint64_t seed = 5;
  // A window of the field of view [lo, hi) in x and y: the scans as seen from inside the box.
  std::optional<std::array<int64_t, 4>> window;  // x0, x1, y0, y1
};

struct ShearBoxWallsScene {
  dic::Volume reference;
  dic::Volume deformed;
  // The soil's motion relative to its box, far from the band (voxels): nothing below, the dilation above.
  std::array<double, 3> RelativeTruth(double z) const;
  ShearBoxWallsOptions options;
};

ShearBoxWallsScene MakeShearBoxWalls(const ShearBoxWallsOptions& options);

}  // namespace ctdic_test
