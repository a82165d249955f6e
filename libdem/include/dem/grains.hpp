// The grains a CT scan shows, as a packing the DEM can start from (packing.from): the model then shears
// the recording's own packing, not another one, and what differs is the physics, not the grains.
//
// The model's grains are clumps of two equal spheres (clump.hpp) of its materials' angularity, so a
// clump is found as two spheres and a neck:
//   1. The soil's space is the model's box (ShearTest::InSoilSpace) where the scan shows it (origin and
//      spacing place voxel (i, j, k) at origin + (i, j, k) * spacing in the model's frame), less a
//      voxel's margin at the walls and floor, and less the platen: the lowest slice above the shear
//      plane that is solid across the upper box (at least 80 % of it: a loading cap clear of the walls
//      by 0.5 mm leaves 9 % of a 20 x 15 mm box's slice air, and the soil's slices are never so solid).
//   2. Solid is grey above Otsu's threshold of the soil's histogram (with tire chips, halfway between the
//      air's peak and Otsu's, which then splits the two solids).
//   3. The Euclidean distance from each solid voxel to the nearest one that is not (exact, separable, mm)
//      peaks near R at each sphere's centre. Its local maxima above 0.75 of the smallest radius, thinned
//      so that none lies within min(1, 1.4 a) of a larger one's distance (a the angularity; this drops
//      the neck between a clump's spheres), are the sphere centres.
//   4. Two spheres are one clump when they are within (1 + a) 1.15 r of each other (r their distance
//      value), equal within 20 %, and solid all along the segment between them (the distance at its
//      narrowest at least 0.55 r for a = 0.7, scaled with the neck sqrt(1 - a^2)); pairs are taken
//      strongest neck first.
//   5. Each clump is refined on the grey levels, all at once, three times: its centre is the centroid
//      and its axis the principal axis of the voxels nearest its surface (within two voxels outside
//      it), each weighted by its share of solid grey (partial volume). At a wall, the floor or the
//      platen a grain lies partly outside the soil's space: its centroid is taken over the voxels
//      whose mirror through the centre is inside it too, and its grey volume scaled by the share of
//      it inside.
//   6. Radii: the model's grading, in the order of the clumps' grey volumes (partial volume measures
//      volumes some percent low), each voxel's grey taken against its material's mean level deep in
//      the solid, not the grain's own core; grains whose radii scatter far more widely than the
//      grading allows are refused.
// A sphere left without a partner is reported (unpaired) and left out. The result is in the model's
// frame, with the lower box where the scan has it (the scan taken before shearing, scan A; for a later
// scan, SoilSpaceAt says where its lower box and its top are).
#pragma once

#include <array>
#include <string>
#include <vector>

#include "dem/config.hpp"
#include "dem/observables.hpp"
#include "dem/shear_test.hpp"
#include "dic/volume.hpp"

namespace dem {

struct GrainsResult {
  std::vector<ParticleState> clumps;  // mm, the model's frame
  double threshold = 0.0;             // grey level of solid
  double platen_z_mm = 0.0;           // the platen's lower face where found (has_platen)
  bool has_platen = false;
  int64_t spheres = 0;       // sphere centres found
  int64_t unpaired = 0;      // of them, left without a partner
  double soil_voxels = 0.0;  // voxels in the soil's space
  double solid_mm3 = 0.0;    // of them, the solid volume (partial volume counted)
  double clumps_mm3 = 0.0;   // the found clumps' volume
  double seconds = 0.0;
};

// Where the soil's space is in a scan taken during shearing: the lower box moved along x by the scan's
// shear displacement, and the soil risen above the closed box's top as it dilates (the platen, where in
// view, still bounds it).
struct SoilSpaceAt {
  double lower_box_mm = 0.0;
  double rise_mm = 0.0;
};
// A scan's at its shear displacement: the lower box moved by it, and, once sheared, the soil let rise by
// the largest grain's diameter.
SoilSpaceAt SoilSpaceOfScan(double shear_mm, const SimulationConfig& model);

// Throws std::invalid_argument when the scan shows no soil (not in the model's frame, or the wrong box)
// or no grains.
GrainsResult FindGrains(const dic::Volume& scan, const std::array<double, 3>& origin_mm,
                        const std::array<double, 3>& spacing_mm, const SimulationConfig& model,
                        const SoilSpaceAt& at = {});

// Each true clump's match among the found ones (a simulation's states): the index of the nearest
// found centre within half the true clump's radius, or -1 where none is that near. One entry per true
// clump, in its order.
std::vector<int> MatchGrains(const std::vector<ParticleState>& found,
                             const std::vector<ParticleState>& truth);

// How the found clumps compare with the true ones, on MatchGrains's pairs.
struct GrainsComparison {
  int64_t truth = 0, found = 0, matched = 0;
  double position_rms_mm = 0.0, position_max_mm = 0.0;
  double axis_rms_deg = 0.0;  // angle between the axes (undirected)
  double radius_rms_mm = 0.0, radius_mean_error_mm = 0.0;
};
GrainsComparison CompareGrains(const std::vector<ParticleState>& found,
                               const std::vector<ParticleState>& truth);

// How the grains turn in one increment, from the clumps found in its two scans: the grains' rotation
// profile, which rolling resistance damps while softer or stiffer contacts barely change it.
//   1. Tracking: each clump of the first scan is predicted where the second has it, moved by the lower
//      box's step below the shear plane (lower_height + gap / 2) and not above it, and paired with the
//      nearest clump of the second scan when each is the other's nearest and they are within 0.35 d
//      (d = grain_mm, the largest grain's diameter). Then every clump is predicted again by the median
//      displacement of the pairs in its height bin, and paired again within 0.25 d.
//   2. A pair's rotation is the angle between its two axes (undirected, degrees): its size only, not
//      its sense; the turn about the clump's own axis does not show on a clump of two spheres.
//   3. Profile: the mean rotation over height bins of one diameter from the frame's lowest edge, of
//      the pairs whose first centre lies in the shear area; a bin with fewer than 8 pairs
//      gives none. Its uncertainty is the standard error of that mean (the pairs' scatter over the root
//      of their number; the finder's own error, about 1 degree in an axis, is within that scatter).
// The observables are "grain_rotation", region "z a-b mm", unit "deg".
struct GrainTracking {
  int64_t first = 0, second = 0;  // clumps in the two scans
  int64_t paired = 0;
  std::vector<Observable> observables;
};
GrainTracking GrainRotations(const std::vector<ParticleState>& first,
                             const std::vector<ParticleState>& second, double lower_box_step_mm,
                             double shear_plane_mm, double grain_mm, const FieldFrame& frame,
                             const std::string& increment);
// The largest diameter of the grains the model has (its materials' diameters and gradings).
double LargestGrain(const SimulationConfig& model);

}  // namespace dem
