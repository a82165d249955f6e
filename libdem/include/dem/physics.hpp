// Physics modules: mechanisms the base model (linear springs, Coulomb friction, lubricated walls)
// leaves out, each switched on by name with named parameters.
//
// A module acts through hooks that the core loop calls; a module that does not use a hook costs
// nothing there:
//  - Configure: once before the run, to change the contact law or the apparatus (wall friction);
//  - ContactHook: at every particle contact, with the contact's kinematics and a per-contact state of
//    three numbers, adding force or torque (rolling resistance);
// Catalogue (more are added by later work):
//  - rolling_resistance: a rolling moment opposes the relative rotation at each contact, elastic up
//    to mu_r R F_n (Ai et al. 2011, "type C" without viscous part, doi:10.1016/j.powtec.2010.09.030):
//    M += -k_r dtheta_r, |M| <= mu_r R_ij F_n, k_r = stiffness_ratio * k_t R_ij^2.
//  - wall_friction: Coulomb friction between spheres and the box walls (the base walls are lubricated).
#pragma once

#include <array>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace dem {

struct ModuleInfo {
  std::string name;
  std::string physics;  // one line
  std::vector<std::pair<std::string, double>> parameters;  // name, default ("enabled" is implied)
};

// Every module ctdic knows, with its parameters and defaults.
const std::vector<ModuleInfo>& PhysicsCatalogue();

// What the contact law is made of; modules may change it in Configure.
struct ContactLaw {
  double tangential_ratio = 0.75;  // k_t / k_n
  double wall_friction = 0.0;      // tan of the sphere-wall friction angle
};

// One particle contact as a hook sees it (SI units, world frame).
struct ContactKinematics {
  std::array<double, 3> normal;  // unit, from sphere i to sphere j
  std::array<double, 3> omega_i;
  std::array<double, 3> omega_j;
  double normal_force;   // N, >= 0
  double kt;             // N/m
  double radius_ij;      // harmonic mean radius, m
  double dt;
};

// What a hook adds: torques on i and j (N m).
struct ContactExtra {
  std::array<double, 3> torque_i{};
  std::array<double, 3> torque_j{};
  double dissipated = 0.0;  // J, by plastic rolling, this step
};

class PhysicsModule {
 public:
  virtual ~PhysicsModule() = default;
  virtual const std::string& name() const = 0;
  virtual void Configure(ContactLaw* /*law*/) const {}
  virtual bool HasContactHook() const { return false; }
  // `state` is this contact's own memory (zero when the contact forms).
  virtual void ContactHook(const ContactKinematics& /*k*/, std::array<double, 3>* /*state*/,
                           ContactExtra* /*extra*/) const {}
};

// The modules `config` switches on (module name -> parameter -> value, "enabled" = 1). Throws
// std::invalid_argument for an unknown module or parameter, listing the allowed ones.
std::vector<std::unique_ptr<PhysicsModule>> MakeModules(
    const std::map<std::string, std::map<std::string, double>>& config);

}  // namespace dem
