// The DEM core's inside: World::Impl and the helpers its two source files share (world.cpp: stepping and
// the public API; world_contacts.cpp: neighbour lists and contact forces).
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "dem/world.hpp"

namespace dem::detail {

inline constexpr int64_t kBlock = 512;  // fixed blocks of every global sum: thread-count independent

inline double Dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline Vec3 Cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

// Sum of f(k) over k in [0, n), block by block in order.
template <typename F>
inline double OrderedSum(int64_t n, F f, int64_t serial_below) {
  const int64_t blocks = (n + kBlock - 1) / kBlock;
  std::vector<double> partial(static_cast<std::size_t>(blocks), 0.0);
#pragma omp parallel for schedule(static) if (blocks > 1 && n > serial_below)
  for (int64_t b = 0; b < blocks; ++b) {
    double s = 0.0;
    for (int64_t k = b * kBlock; k < std::min(n, (b + 1) * kBlock); ++k) s += f(k);
    partial[static_cast<std::size_t>(b)] = s;
  }
  double total = 0.0;
  for (double p : partial) total += p;
  return total;
}

struct Pair {
  int32_t i;  // sphere indices, i < j
  int32_t j;
  int32_t share_i;  // where this contact's PairShare on i (on j) is: in i's (j's) run of the incidence order
  int32_t share_j;
  Vec3 ft;    // tangential force on i (N)
  Vec3 n;     // the contact normal of the last step
  Vec3 extra; // a module's per-contact state
  bool touching;
  double dissipated;  // J, this step (sliding, modules)
};

// What a contact did to one of its spheres this step. The shares lie sphere by sphere, each sphere's in
// the order of its pairs (CSR, `incidence_start`), so a clump gathers its forces from one run of memory;
// the contact writes its two shares where they belong.
struct alignas(64) PairShare {  // all zeros while the pair is out of touch
  Vec3 force{};                 // on this sphere (N)
  Vec3 torque{};                // about its clump's centre
  double overlap_ratio = 0.0;   // overlap / smaller radius
};

// A wall's plane for the first test of a sphere's reach: a sphere whose centre is r or more from it
// (along `axis`) cannot touch the wall. position is NaN where that test does not apply (a tilted plate, a
// curved wall): such a wall is never ruled out by it.
struct WallPlane {
  int axis = 0;
  double position = 0.0;
};

struct WallContact {  // continuing where the sphere's bit in wall_touch was set the step before
  Vec3 ft{};  // tangential force on the sphere
  Vec3 n{};   // normal of the last step
};

}  // namespace dem::detail

namespace dem {

using detail::Cross;
using detail::Dot;
using detail::kBlock;
using detail::OrderedSum;
using detail::Pair;
using detail::PairShare;
using detail::WallContact;
using detail::WallPlane;

struct World::Impl {

  std::vector<Material> materials;
  ContactLaw law;
  bool paused = false;
  std::vector<double> wear;  // sliding work per clump since ResetWear (J), with asperity_wear
  bool wear_counting = false;  // from the first ResetWear (the start of shearing) on
  std::vector<std::unique_ptr<PhysicsModule>> modules;
  std::vector<const PhysicsModule*> hooks;
  // Clumps.
  std::vector<Vec3> x, v, L, w;  // position, velocity, angular momentum and velocity (world)
  std::vector<Quat> q;
  std::vector<int> mat;
  std::vector<double> rad, half;
  std::vector<ClumpMass> mass;
  // Spheres: 2 per clump, sphere 2c at +half, 2c + 1 at -half along the body x axis.
  std::vector<Vec3> sx;
  std::vector<Vec3> sx_at_build;
  double growth_since_build = 0.0;
  std::vector<Pair> pairs;
  std::vector<int32_t> incidence_start;  // CSR: sphere s's pairs' shares are [start[s], start[s + 1])
  std::vector<PairShare> shares;         // in pair order within each sphere's run
  // Walls.
  std::vector<Wall> walls;
  std::vector<WallLoad> loads;
  std::vector<WallContact> wall_contacts;  // sphere * walls + wall (with wall friction)
  std::vector<Vec3> wall_force;            // sphere * walls + wall: force on the sphere this step
  std::vector<double> wall_kn;             // (both valid only where the sphere's bit in wall_touch is set)
  std::vector<uint64_t> wall_touch;        // per sphere: bit k set when wall k pushed it this step
  std::vector<WallPlane> wall_planes;      // per wall, where it stands this step
  // Bookkeeping.
  Energy energy;
  double max_overlap = 0.0;
  int64_t contacts = 0;
  int64_t rebuilds = 0;
  double time = 0.0;

  std::size_t spheres() const { return sx.size(); }
  int64_t serial_below = 2048;

  double pair_elastic = 0.0;
  std::vector<double> block_sums;
  // Per block of kBlock pairs: sliding and module work, elastic energy, contacts.
  std::vector<double> pair_sums;
  std::vector<double> clump_elastic, clump_dissipated, clump_damping, clump_work, clump_overlap, clump_moved;
  bool spheres_current = false;  // sx matches the clumps' poses
  double max_moved2 = 0.0;       // largest squared sphere displacement since the last build

  void UpdateSpheres();
  double MaxRadius() const;
  void BuildVerlet(double skin);
  // Stiffness of a contact between materials a, b and radii ri, rj (eq. 4 times R_ij).
  double Stiffness(int a, int b, double ri, double rj) const;
  // Every pair's forces and shares, and pair_sums.
  void PairForces(double dt);
  // The closest point of wall `wl` to p; false where the wall has no point near p (over a hole's
  // centre, on a cylinder's axis).
  static bool Closest(const Wall& wl, const Vec3& p, Vec3* point);
  void Step(double dt, double skin, double alpha, double g);
  // Wall contacts of sphere s: force and torque on its clump, per-wall forces stored.
  void WallContacts(int64_t s, double dt, Vec3* force, Vec3* torque, double* elastic, double* dissipated,
                    double* work, double* worst_overlap);
};

}  // namespace dem
