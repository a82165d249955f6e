// Writing correlation results: points.csv.
#pragma once

#include <array>
#include <string>

#include "dic/correlation.hpp"

namespace dic {

// One row per grid point (x fastest), with a header row:
//   x,y,z            reference voxel coordinates of the point (x column, y row, z slice)
//   ux,uy,uz         displacement (voxels); "nan" unless status is converged
//   zncc,iterations,status,ok   ZNCC, IC-GN iterations, status name, 1 if converged else 0
//   sigma_u          predicted random error from noise and texture (voxels)
//   dudx..dwdz       displacement gradient of the shape function
//   ux_mm,uy_mm,uz_mm  displacement in mm (voxel spacing applied per axis)
// Written to a temporary name and renamed; throws VolumeIoError on failure.
void WritePointsCsv(const DisplacementField& field, const std::array<double, 3>& spacing_mm, const std::string& path);

}  // namespace dic
