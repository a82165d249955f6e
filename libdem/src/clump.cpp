#include "dem/clump.hpp"

#include <algorithm>
#include <cmath>

namespace dem {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Int_a^b f(x) dx by 3-point Gauss-Legendre: exact for polynomials of degree <= 5.
template <typename F>
double Gauss3(F f, double a, double b) {
  const double m = 0.5 * (a + b);
  const double r = 0.5 * (b - a);
  const double t = std::sqrt(3.0 / 5.0);
  return r * (5.0 / 9.0 * f(m - r * t) + 8.0 / 9.0 * f(m) + 5.0 / 9.0 * f(m + r * t));
}

}  // namespace

ClumpMass ClumpMassProperties(double radius, double half_length, double density) {
  const double r = radius;
  const double h = std::max(0.0, half_length);
  const auto rho2 = [r, h](double x) { return std::max(0.0, r * r - (x - h) * (x - h)); };
  // The half x >= 0, where the sphere at +h is the outer surface.
  const double a = std::max(0.0, h - r);
  const double b = h + r;
  // Split at x = h so each piece is one polynomial (rho^2 is, everywhere on [a, b]; the split only
  // keeps the quadrature nodes symmetric about the sphere's centre).
  const auto integrate = [&](auto f) { return Gauss3(f, a, std::max(a, std::min(h, b))) + Gauss3(f, std::max(a, h), b); };
  const double v = 2.0 * kPi * integrate([&](double x) { return rho2(x); });
  const double i_axial = 2.0 * 0.5 * kPi * integrate([&](double x) { return rho2(x) * rho2(x); });
  const double i_transverse =
      2.0 * kPi * integrate([&](double x) { return 0.25 * rho2(x) * rho2(x) + x * x * rho2(x); });
  ClumpMass m;
  m.volume = v;
  m.mass = density * v;
  m.inertia_axial = density * i_axial;
  m.inertia_transverse = density * i_transverse;
  return m;
}

}  // namespace dem
