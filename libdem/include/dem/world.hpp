// The DEM core: rigid two-sphere clumps and walls, linear contacts, time stepping.
//
// Method (the reference study's section 3, eqs. 2-4; Cundall & Strack 1979, doi:10.1680/geot.1979.29.1.47):
//  - normal force F_n = k_n delta on the overlap delta, k_n = E_ij R_ij (config.hpp for the reading of
//    the moduli); no tension;
//  - tangential force: an incremental spring, F_t += -k_t v_t dt with k_t = 0.75 k_n, rotated with the
//    contact frame every step (the part along the new normal removed with the length kept, and the
//    twist about the normal), capped by Coulomb |F_t| <= mu F_n with mu = tan(min(phi_i, phi_j));
//  - local (Cundall) damping: each component of force and torque reduced by alpha |F| sign(v);
//  - leapfrog integration; rotation from the angular momentum in the world frame, omega = R I^-1 R^T L
//    with the clump's principal inertia, the orientation advanced by the exact quaternion of omega dt.
// Neighbours come from Verlet lists (cell grid, cut-off r_i + r_j + skin, rebuilt when any sphere has
// moved or grown by half the skin). Forces are computed per contact and summed per particle in a fixed
// order, and every global sum goes through fixed blocks: the same run gives the same numbers for any
// thread count.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "dem/clump.hpp"
#include "dem/physics.hpp"

namespace dem {

using Vec3 = std::array<double, 3>;
using Quat = std::array<double, 4>;  // w, x, y, z; body -> world

struct Material {
  double density = 2650.0;  // kg/m^3
  double friction = 0.7;    // tan(phi)
  double modulus = 2.24e9;  // Pa
};

// A wall, moved by `velocity` every step. A plate is the rectangle bound_a x bound_b (z is the second
// bound of a side plate); cylinders and stadiums exist over z in [z0, z1].
struct Wall {
  enum class Kind {
    kPlate,     // axis-aligned rectangle: normal along `axis` at `position`, bounds on the other axes
    kCylinder,  // inside of a vertical cylinder: centre (cx, cy), radius
    kStadium,   // inside of a vertical stadium: a disc of `radius` swept from (cx - length, cy) to (cx, cy)
  };
  Kind kind = Kind::kPlate;
  int axis = 2;
  double position = 0.0;
  std::array<double, 2> bound_a{-1e9, 1e9};  // the first other axis (x for axis y or z; y for axis x)
  std::array<double, 2> bound_b{-1e9, 1e9};  // the second (z for axis x or y; y for axis z)
  double cx = 0.0;
  double cy = 0.0;
  double radius = 0.0;
  double length = 0.0;
  // A plate along z may have a hole: the disc (hole_cx, hole_cy, hole_radius) is not part of it.
  double hole_radius = 0.0;
  double hole_cx = 0.0;
  double hole_cy = 0.0;
  double z0 = -1e9;
  double z1 = 1e9;
  // A plate along z may be tilted about the y axis through (tilt_cx, position): its surface is then
  // z = position + tan(tilt) (x - tilt_cx), its x bounds measured along it (physics.platen_tilt).
  double tilt = 0.0;
  double tilt_cx = 0.0;
  Vec3 velocity{};
};

// Totals of one step on a wall, from the particles.
struct WallLoad {
  Vec3 force{};               // N, on the wall
  double stiffness = 0.0;     // sum of k_n of its contacts (for servo control)
  int contacts = 0;
  double moment_y = 0.0;      // N m, about the y axis through (tilt_cx, position) (plates along z)
  double tilt_stiffness = 0.0;  // N m/rad: how fast moment_y grows as the plate tilts (sum of k_n x^2)
};

// A particle-particle contact of the last step.
struct ContactReport {
  int clump_i = 0;
  int clump_j = 0;
  Vec3 force_on_i{};  // N
  Vec3 tangential_on_i{};
  double overlap = 0.0;  // m
};

struct Energy {
  double kinetic = 0.0;
  double elastic = 0.0;
  double gravitational = 0.0;   // m g z, relative to z = 0
  double friction = 0.0;        // dissipated by sliding and by physics modules, cumulative
  double damping = 0.0;         // dissipated, cumulative
  double boundary_work = 0.0;   // done on the particles by moving walls, cumulative
  double gravity_work = 0.0;    // done by gravity, cumulative (= - change of potential)
};

class World {
 public:
  World(std::vector<Material> materials, ContactLaw law, std::vector<std::unique_ptr<PhysicsModule>> modules);
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;
  World(World&&) noexcept;
  World& operator=(World&&) noexcept;

  // Adds a clump of two spheres of `radius` at +-half_length on its body x axis; returns its index.
  int AddClump(int material, double radius, double half_length, const Vec3& position, const Quat& orientation,
               const Vec3& velocity = {}, const Vec3& omega = {});
  // Adds a wall; returns its index. At most 64 (std::invalid_argument beyond).
  int AddWall(const Wall& wall);

  // One step of dt seconds: contacts, forces, integration, walls moved by their velocities.
  void Step(double dt);

  double damping = 0.2;
  double gravity = 9.81;
  double verlet_skin = 1e-4;  // m
  // Loops over fewer items than this run on one thread (a parallel region costs more than a short
  // loop); 0: always parallel. Results do not depend on it.
  int64_t parallel_threshold = 2048;

  // State.
  std::size_t clump_count() const;
  Vec3 position(int clump) const;
  Vec3 velocity(int clump) const;
  Quat orientation(int clump) const;
  Vec3 omega(int clump) const;
  int material(int clump) const;
  double radius(int clump) const;
  double half_length(int clump) const;
  const ClumpMass& mass(int clump) const;
  // Scales every clump's radius and half-length by `factor` (mass and inertia follow): radius expansion.
  void ScaleSizes(double factor);
  void SetFriction(int material, double friction);
  void SetModulus(int material, double modulus);
  // While paused (the drive stopped for a scan), physics.pause_relaxation relaxes tangential forces.
  void SetPaused(bool paused);
  // Starts counting the sliding work that physics.asperity_wear softens friction with, from zero (at the
  // start of shearing; before the first call nothing wears).
  void ResetWear();
  // The sliding work clump `c` has done since the last ResetWear (J; counted when asperity_wear is on).
  double wear_work(int clump) const;
  const ContactLaw& law() const;
  void SetVelocity(int clump, const Vec3& v);
  void SetOmega(int clump, const Vec3& w);
  void SetPosition(int clump, const Vec3& x);
  Wall& wall(int index);
  const Wall& wall(int index) const;
  std::size_t wall_count() const;
  const WallLoad& wall_load(int index) const;  // of the last step

  Energy energy() const;                 // kinetic and elastic now, dissipation cumulative
  std::vector<ContactReport> Contacts() const;
  double max_overlap_ratio() const;      // largest overlap / smaller radius in the last step
  int64_t contact_count() const;         // particle-particle contacts in the last step
  int64_t verlet_rebuilds() const;
  int64_t verlet_pairs() const;  // candidate pairs in the neighbour lists
  double time() const;
  // The time step this world needs: safety * min over clumps of sqrt(m_eff / k_max), m_eff the
  // smaller of the mass and I_transverse / (h + R)^2, k_max its stiffest possible contact.
  double CriticalTimeStep(double safety) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

Quat Normalised(const Quat& q);

// Rotates v by the unit quaternion q (body -> world): v + 2w (u x v) + 2 u x (u x v), u = (x, y, z).
inline Vec3 Rotate(const Quat& q, const Vec3& v) {
  const Vec3 t = {q[2] * v[2] - q[3] * v[1], q[3] * v[0] - q[1] * v[2], q[1] * v[1] - q[2] * v[0]};
  const Vec3 t2 = {q[2] * t[2] - q[3] * t[1], q[3] * t[0] - q[1] * t[2], q[1] * t[1] - q[2] * t[0]};
  return {v[0] + 2 * (q[0] * t[0] + t2[0]), v[1] + 2 * (q[0] * t[1] + t2[1]), v[2] + 2 * (q[0] * t[2] + t2[2])};
}

}  // namespace dem
