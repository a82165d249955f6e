// VTK XML ImageData (.vti) of a correlation grid, for ParaView.
#pragma once

#include <array>
#include <string>

#include "dic/correlation.hpp"
#include "dic/strain.hpp"

namespace dic {

// Writes the grid as ImageData in millimetres (origin and spacing = grid origin and step times the
// voxel spacing) with point arrays: displacement_mm (vectors), displacement_voxels, zncc, sigma_u,
// status (Int32, the PointStatus value; see its names in the file's FieldData), and, when `strain` is
// given, strain (small-strain tensor, 9 components), green_lagrange (9), volumetric, max_shear,
// gamma_xz, principal (3) and strain_valid (UInt8). Binary, appended raw, little-endian; NaN where a
// value is undefined. Written to a temporary name and renamed; throws VolumeIoError on failure.
void WriteFieldVti(const DisplacementField& field, const StrainField* strain, const std::array<double, 3>& spacing_mm,
                   const std::string& path);

}  // namespace dic
