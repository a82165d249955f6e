// Rigid motion of the two halves of a direct shear box between two scans.
//
// The lower box moves along the shear direction, the upper box is fixed, and the whole apparatus may
// drift on the scanner table. Each half's rigid motion is found in three steps:
//  1. coarse: the scans are cut into horizontal slabs and each slab's translation is found by phase
//     correlation; the shear plane is where the translation along the shear direction crosses halfway
//     between the bottom and top plateaus (the median of each half's slabs), or is given; each half's
//     coarse motion is the median of its slabs (one slab phase correlation got wrong does not count);
//  2. the box walls: in the reference scan, each half's walls are the columns (x, y) whose grey level
//     hardly changes along z over the half (vertical plates) while standing clearly above air; the
//     walls' voxels and a rim around them (their edges, including the ends at the gap between the
//     halves) are registered onto the deformed scan by a masked rigid registration (Gauss-Newton on
//     u(x) = t + w x (x - c) with a gain and offset for brightness drift, coarse to fine over Gaussian-
//     smoothed crops, cubic B-spline interpolation). Directions the walls do not fix (the z rotation of
//     a round box, say) keep the coarse estimate and are named;
//  3. the DVC starts each point from its half's motion; the soil far from the shear plane then gives a
//     second estimate, the least-squares fit u(x) = t + w x (x - c) to the converged points farther than
//     `exclusion` from the plane: a cross-check when the walls are in the scan. Without walls it gives
//     the boxes' motion, but only what the apparatus lets each box do: the lower box's whole motion
//     from the soil below the plane, the upper box's lateral motion (x and y translation, rotation about
//     z) from the soil above it. The halves of a shear box do not move apart vertically or tilt apart,
//     while the soil above the plane rises as the band dilates (the platen rises with it), so the upper
//     box's z translation and its rotations about x and y are assumed to be the lower box's.
// Relative displacement, as in the reference study: u_rel(x) = u(x) - (t + w x (x - c)) of the box the
// point lies in. The total field stays what strain is computed from.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "dic/correlation.hpp"
#include "dic/volume.hpp"

namespace dic {

struct RigidMotion {
  std::array<double, 3> translation{};  // voxels, at `centre`
  std::array<double, 3> rotation{};     // small rotation angles (rad) about x, y, z
  std::array<double, 3> centre{};       // voxels
  int64_t points = 0;                   // points the fit used
  double rms_residual = 0.0;            // voxels

  // The displacement this motion gives the point x (voxels).
  std::array<double, 3> At(const std::array<double, 3>& x) const;
};

enum class Box { kNone, kLower, kUpper };
const char* ToString(Box box);  // "none", "lower", "upper"

struct BoxMotionOptions {
  std::optional<double> shear_plane_z;  // voxels; unset: detected from the slabs' motion
  int shear_axis = 0;                    // 0: x, 1: y
  // Points within this distance of the plane (voxels) are left out of the rigid fits; unset: 2 subsets.
  std::optional<double> exclusion;
  int slabs = 8;  // horizontal slabs of the coarse estimate
};

struct CoarseBoxMotion {
  double shear_plane_z = 0.0;
  std::string plane_source;  // "given", "detected", or "none (no shear detected: middle of the scan)"
  std::array<double, 3> lower{};  // coarse translations (voxels)
  std::array<double, 3> upper{};
  std::vector<std::pair<double, std::array<double, 3>>> slabs;  // slab centre z, translation
};

// Step 1. Throws std::invalid_argument for a plane outside the scan.
CoarseBoxMotion EstimateCoarseBoxMotion(const Volume& reference, const Volume& deformed,
                                        const BoxMotionOptions& options);

struct WallMotion {
  // points = wall voxels registered (all of them on the last, unsmoothed level, which gives the motion;
  // the smoothed levels before it sample a quarter), rms_residual = grey-level RMS after the fit
  RigidMotion lower;
  RigidMotion upper;
  double lower_correlation = 0.0;  // ZNCC of the walls after registration
  double upper_correlation = 0.0;
  std::string note;  // directions the walls left to the coarse estimate, if any
  std::vector<uint8_t> wall_columns;  // (x, y) columns of either half's walls and rim in the reference
  std::optional<double> gap_z;  // centre of the gap between the halves' walls (voxels), when seen
  double gap_width = 0.0;
};

// Step 2. Returns nothing, with the reason in `why`, when a half shows no walls (out of the field of
// view, say) or their registration does not hold (ZNCC below 0.9).
std::optional<WallMotion> RegisterBoxWalls(const Volume& reference, const Volume& deformed,
                                           const CoarseBoxMotion& coarse, std::string* why);

// Where one component of a box's motion came from.
enum class MotionSource {
  kWalls,     // fitted to the box's walls
  kSoil,      // fitted to the soil of the box's half, far from the shear plane
  kLowerBox,  // assumed: the lower box's (the upper box neither rises off nor tilts away from it)
  kCoarse,    // the coarse estimate of step 1 (too few converged points for a fit)
};
constexpr int kMotionComponents = 6;  // translation x, y, z; rotation about x, y, z
// "walls", "soil", "lower_box", "coarse".
const char* ToString(MotionSource source);
// "translation_x" ... "rotation_z".
const char* MotionComponentName(int component);

struct BoxMotion {
  double shear_plane_z = 0.0;
  std::string plane_source;
  std::string method;  // "box walls (masked rigid registration)" or "soil far from the shear plane (...)"
  RigidMotion lower;   // the box motions used for the relative displacements
  RigidMotion upper;
  // The source of each component of `lower` and `upper` (translation x, y, z, rotation about x, y, z).
  std::array<MotionSource, kMotionComponents> lower_sources{};
  std::array<MotionSource, kMotionComponents> upper_sources{};
  RigidMotion soil_lower;  // the soil's free rigid fits (step 3): a cross-check, and what the soil did
  RigidMotion soil_upper;
  std::optional<WallMotion> walls;
};

// Step 3, from a correlated field. Where too few points lie beyond `exclusion` the exclusion is halved
// until 4 do; a half with fewer than 4 converged points keeps its coarse translation. Without a
// detected shear both boxes get one fit over all converged points. With `walls`, the walls' motions
// are the box motions; otherwise the soil's, as the apparatus allows (see the top of this file), and
// `walls_missing` says why in `method`.
BoxMotion FitBoxMotion(const DisplacementField& field, const CoarseBoxMotion& coarse, double exclusion,
                       const std::optional<WallMotion>& walls = std::nullopt,
                       const std::string& walls_missing = "box walls not used");

// The box of a point (by its z against the plane); kNone unless the point converged.
Box BoxOf(const PointResult& point, double shear_plane_z);

// u - the motion of the point's box (NaN for kNone).
std::array<double, 3> RelativeDisplacement(const PointResult& point, const BoxMotion& boxes);

}  // namespace dic
