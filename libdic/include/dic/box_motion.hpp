// Rigid motion of the two halves of a direct shear box between two scans.
//
// The lower box moves along the shear direction, the upper box is fixed, and the whole apparatus may
// drift on the scanner table. This module estimates each half's rigid motion from the soil far from
// the shear plane (the fallback of the box-motion design when the aluminium walls are not used):
//  1. coarse: the scans are cut into horizontal slabs and each slab's translation is found by phase
//     correlation; the shear plane is where the translation along the shear direction crosses halfway
//     between the bottom and top plateaus (or is given);
//  2. the DVC then starts each point from the coarse motion of its half;
//  3. fine: each half's translation t and small rotation w (radians about x, y, z) are the least-squares
//     fit u(x) = t + w x (x - c) to the converged points farther than `exclusion` from the plane.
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

struct BoxMotion {
  double shear_plane_z = 0.0;
  std::string plane_source;
  std::string method = "soil far from the shear plane (box walls not used)";
  RigidMotion lower;
  RigidMotion upper;
};

// Step 3, from a correlated field. Where too few points lie beyond `exclusion` the exclusion is halved
// until 4 do; a half with fewer than 4 converged points keeps its coarse translation. Without a
// detected shear both boxes get one fit over all converged points.
BoxMotion FitBoxMotion(const DisplacementField& field, const CoarseBoxMotion& coarse, double exclusion);

// The box of a point (by its z against the plane); kNone unless the point converged.
Box BoxOf(const PointResult& point, double shear_plane_z);

// u - the motion of the point's box (NaN for kNone).
std::array<double, 3> RelativeDisplacement(const PointResult& point, const BoxMotion& boxes);

}  // namespace dic
