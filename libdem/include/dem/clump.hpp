// Rigid clumps of two identical spheres: the particle shape of the reference study (section 3, Fig. 9).
//
// Two spheres of radius R with centres at +-h on the body x axis, h = L / 2 and L = angularity * 2R
// (eq. 1): angularity 0 is a sphere, 1 two tangent spheres. The clump is a solid of revolution about
// body x; its cross-section radius at x >= 0 is rho(x)^2 = R^2 - (x - h)^2 on [max(0, h - R), h + R]
// (the nearer sphere's, so the overlap lens is counted once). Mass and inertia are the exact integrals
//   m = 2 rho_m pi Int rho^2 dx,   I_axial = 2 rho_m (pi/2) Int rho^4 dx,
//   I_transverse = 2 rho_m pi Int (rho^4 / 4 + x^2 rho^2) dx,
// evaluated by Gauss-Legendre quadrature, exact for these polynomials (degree <= 4).
#pragma once

#include <array>

namespace dem {

struct ClumpMass {
  double volume = 0.0;          // m^3
  double mass = 0.0;            // kg
  double inertia_axial = 0.0;   // kg m^2, about the body x axis
  double inertia_transverse = 0.0;  // about any axis through the centre perpendicular to body x
};

// radius and half_length in m, density in kg/m^3.
ClumpMass ClumpMassProperties(double radius, double half_length, double density);

// Half the centre distance for an angularity: h = angularity * R.
inline double HalfLengthFor(double radius, double angularity) { return angularity * radius; }

}  // namespace dem
