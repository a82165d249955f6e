// Strain from a measured displacement field.
//
// At every grid point the displacement gradient H = grad u (in physical units, so anisotropic voxel
// spacing is taken into account) is the least-squares fit of u(x) = u0 + H (x - x_p) over the
// converged points of a window x window x window neighbourhood. From F = I + H:
//   small strain        eps = (H + H^T) / 2
//   Green-Lagrange      E   = (F^T F - I) / 2
//   volumetric strain   tr(eps), and det(F) - 1 (finite)
//   maximum shear       (eps1 - eps3) / 2 from the principal strains eps1 >= eps2 >= eps3
//   shear in the plane  gamma_xz = H_xz + H_zx (engineering shear of the x-z plane, the shear plane of a
//                       direct shear test with shear along x and z vertical)
// Tension and dilation are positive. The field differentiated must be the total, continuous one (not
// one from which each box's rigid motion was removed), or box edges would appear as strain.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "dic/correlation.hpp"

namespace dic {

struct StrainOptions {
  int window = 3;      // grid points per side of the fitting neighbourhood (odd, 3..11)
  // Fewest converged points a fit may use; 0: 60 % of the neighbourhood's positions inside the grid
  // (17 of 27 inside, 5 of 8 at a corner), and never fewer than 4.
  int min_points = 0;

  bool IsValid(std::string* why) const;
};

struct StrainPoint {
  std::array<double, 3> position{};   // reference voxel coordinates
  bool valid = false;                 // false: too few converged neighbours (all values NaN)
  int points_used = 0;
  std::array<double, 9> gradient{};   // H = du_i/dx_j (row-major), dimensionless
  std::array<double, 6> small{};      // eps: xx, yy, zz, xy, xz, yz (tensor components)
  std::array<double, 6> green{};      // E: xx, yy, zz, xy, xz, yz
  double volumetric = 0.0;            // tr(eps)
  double volumetric_finite = 0.0;     // det(F) - 1
  double max_shear = 0.0;             // (eps1 - eps3) / 2
  double gamma_xz = 0.0;              // H_xz + H_zx
  std::array<double, 3> principal{};  // eps1 >= eps2 >= eps3
};

struct StrainField {
  std::array<int64_t, 3> grid{0, 0, 0};
  std::array<int64_t, 3> origin{0, 0, 0};
  int step = 0;
  std::array<double, 3> spacing_mm{1.0, 1.0, 1.0};
  std::vector<StrainPoint> points;  // same order as the displacement field's points

  const StrainPoint& at(int64_t i, int64_t j, int64_t k) const {
    return points[static_cast<std::size_t>(i + grid[0] * (j + grid[1] * k))];
  }
};

// Strain at every point of `field` (voxel displacements, voxel spacing in mm). Throws
// std::invalid_argument for invalid options or spacing.
StrainField ComputeStrain(const DisplacementField& field, const std::array<double, 3>& spacing_mm,
                          const StrainOptions& options = {});

// Strain measures of one displacement gradient H (row-major du_i/dx_j); sets every field but position,
// valid and points_used.
void StrainFromGradient(const std::array<double, 9>& gradient, StrainPoint* out);

// One row per point: x,y,z (voxels), x_mm,y_mm,z_mm, valid, exx,eyy,ezz,exy,exz,eyz (small strain),
// vol (tr eps), vol_finite (det F - 1), shear (max shear), gamma_xz, e1,e2,e3 (principal),
// Exx..Eyz (Green-Lagrange); "nan" where invalid. Written to a temporary name and renamed.
void WriteStrainCsv(const StrainField& strain, const std::string& path);

}  // namespace dic
