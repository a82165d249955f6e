// Writing and reading correlation results: points.csv, and float TIFF stacks of the scalar fields.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "dic/box_motion.hpp"
#include "dic/correlation.hpp"
#include "dic/strain.hpp"
#include "dic/volume.hpp"

namespace dic {

// One row per grid point (x fastest), with a header row:
//   x,y,z            reference voxel coordinates of the point (x column, y row, z slice)
//   ux,uy,uz         displacement (voxels); "nan" unless status is converged
//   zncc,iterations,status,ok   ZNCC, IC-GN iterations, status name, 1 if converged else 0
//   sigma_u          predicted random error from noise and texture (voxels)
//   dudx..dwdz       displacement gradient of the shape function
//   ux_mm,uy_mm,uz_mm  displacement in mm (voxel spacing applied per axis)
// and, with `boxes`: rel_ux,rel_uy,rel_uz (voxels, the motion of the point's box removed),
// rel_ux_mm,rel_uy_mm,rel_uz_mm, box (lower, upper or none).
// Written to a temporary name and renamed; throws VolumeIoError on failure.
void WritePointsCsv(const DisplacementField& field, const std::array<double, 3>& spacing_mm, const std::string& path,
                    const BoxMotion* boxes = nullptr);

// Reads a points.csv written by WritePointsCsv back into a field (grid, origin and step from the
// coordinates). Throws VolumeIoError naming the file and line for anything malformed.
DisplacementField ReadPointsCsv(const std::string& path);

// Writes one float32 TIFF stack per scalar field into `directory`: ux_mm, uy_mm, uz_mm, magnitude_mm,
// zncc, volumetric, max_shear, gamma_xz. On the DVC grid (spacing = step x voxel spacing) by default;
// with `scan_dims`, trilinearly resampled to the scan's voxel grid (NaN outside the grid's hull and
// next to invalid points), one field at a time. Returns the paths written.
std::vector<std::string> WriteScalarStacks(const DisplacementField& field, const StrainField& strain,
                                           const std::array<double, 3>& spacing_mm, const std::string& directory,
                                           const std::optional<Dims>& scan_dims = std::nullopt);

}  // namespace dic
