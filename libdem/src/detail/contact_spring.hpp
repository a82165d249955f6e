// The tangential spring of a contact follows the contact frame (objectivity under rigid rotation).
#pragma once

#include <cmath>

#include "dem/world.hpp"

namespace dem::detail {

// Turns the stored tangential force `ft` with the contact frame: by the smallest rotation that takes
// the previous unit normal `n_old` to the new one `n` (the tilt of the contact), then about n by the
// pair's mean spin along n over dt (the twist). Both rotations are exact (Rodrigues), so a rigidly
// rotating contact keeps its spring's length and turns it by the rotation (objectivity).
inline Vec3 TurnSpring(Vec3 ft, const Vec3& n_old, const Vec3& n, const Vec3& mean_spin, double dt) {
  const Vec3 k = {n_old[1] * n[2] - n_old[2] * n[1], n_old[2] * n[0] - n_old[0] * n[2], n_old[0] * n[1] - n_old[1] * n[0]};
  const double s2 = k[0] * k[0] + k[1] * k[1] + k[2] * k[2];
  const double c = n_old[0] * n[0] + n_old[1] * n[1] + n_old[2] * n[2];
  if (s2 > 0.0) {
    // v' = c v + k x v + k (k . v) (1 - c) / |k|^2
    const Vec3 kv = {k[1] * ft[2] - k[2] * ft[1], k[2] * ft[0] - k[0] * ft[2], k[0] * ft[1] - k[1] * ft[0]};
    const double kd = (k[0] * ft[0] + k[1] * ft[1] + k[2] * ft[2]) * (1.0 - c) / s2;
    for (int a = 0; a < 3; ++a) ft[a] = c * ft[a] + kv[a] + k[a] * kd;
  }
  const double twist = (mean_spin[0] * n[0] + mean_spin[1] * n[1] + mean_spin[2] * n[2]) * dt;
  if (twist != 0.0) {
    const Vec3 t = {n[1] * ft[2] - n[2] * ft[1], n[2] * ft[0] - n[0] * ft[2], n[0] * ft[1] - n[1] * ft[0]};
    const double along = ft[0] * n[0] + ft[1] * n[1] + ft[2] * n[2];
    // Series below 1e-3 rad (error under 1e-16): twists per step are tiny.
    const double t2 = twist * twist;
    const double co = t2 < 1e-6 ? 1.0 - 0.5 * t2 + t2 * t2 / 24.0 : std::cos(twist);
    const double si = t2 < 1e-6 ? twist * (1.0 - t2 / 6.0 + t2 * t2 / 120.0) : std::sin(twist);
    for (int a = 0; a < 3; ++a) ft[a] = co * (ft[a] - along * n[a]) + si * t[a] + along * n[a];
  }
  // Rounding aside, ft is now in the tangent plane; remove what is left along n.
  const double along = ft[0] * n[0] + ft[1] * n[1] + ft[2] * n[2];
  for (int a = 0; a < 3; ++a) ft[a] -= along * n[a];
  return ft;
}

// One step of the incremental tangential spring of a contact (particle-particle or particle-wall):
// `rel` (the relative velocity at the contact point) is projected into the tangent plane of n, the
// stored force `stored` of a continuing contact is turned with the frame (TurnSpring; a new contact
// starts from zero), k_t rel dt is added, and the result is capped by Coulomb at `limit`; the energy the
// slip dissipates, (|F| - limit) limit / k_t, is added to *dissipated.
inline Vec3 StepTangentialSpring(const Vec3& stored, bool continuing, const Vec3& n_old, const Vec3& n,
                                 const Vec3& mean_spin, Vec3 rel, double kt, double limit, double dt,
                                 double* dissipated) {
  const double rn = rel[0] * n[0] + rel[1] * n[1] + rel[2] * n[2];
  for (int a = 0; a < 3; ++a) rel[a] -= rn * n[a];
  Vec3 ft = continuing ? TurnSpring(stored, n_old, n, mean_spin, dt) : Vec3{0, 0, 0};
  for (int a = 0; a < 3; ++a) ft[a] += kt * rel[a] * dt;
  const double len = std::sqrt(ft[0] * ft[0] + ft[1] * ft[1] + ft[2] * ft[2]);
  if (len > limit) {
    *dissipated += (len - limit) * limit / kt;
    const double scale = len > 0 ? limit / len : 0.0;
    for (double& f : ft) f *= scale;
  }
  return ft;
}

// The normal force of an overlap: linear (F = k_n delta) or, with overlap_ref > 0, Hertzian
// (F = k_n delta sqrt(delta / (overlap_ref R)), equal to the linear one at that overlap). `kn` comes in
// as the linear stiffness and leaves as the tangent one (1.5 F / delta for Hertz, for servo control);
// `energy` gets what the spring stores (0.5 F delta, or 0.4 F delta).
inline double NormalForce(double overlap, double radius, double overlap_ref, double* kn, double* energy) {
  double fn = *kn * overlap;
  *energy = 0.5 * fn * overlap;
  if (overlap_ref > 0.0) {
    const double ratio = std::sqrt(overlap / (overlap_ref * radius));
    fn *= ratio;
    *kn *= 1.5 * ratio;
    *energy = 0.4 * fn * overlap;
  }
  return fn;
}

// physics.pause_relaxation: one step of the tangential spring's creep while the drive is paused,
// F_t <- F_t exp(-rate dt); the energy it releases is added to *dissipated.
inline void RelaxSpring(double rate, double dt, double kt, Vec3* ft, double* dissipated) {
  const double keep = std::exp(-rate * dt);
  *dissipated += 0.5 * (1.0 - keep * keep) * ((*ft)[0] * (*ft)[0] + (*ft)[1] * (*ft)[1] + (*ft)[2] * (*ft)[2]) / kt;
  for (double& component : *ft) component *= keep;
}

}  // namespace dem::detail
