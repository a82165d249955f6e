// Physics modules: mechanisms the base model (linear springs, Coulomb friction, lubricated walls,
// contacts that do not age, a level platen) leaves out, each switched on by name with named parameters.
// In a simulate config a module is a table: `[physics.rolling_resistance]` with `mu_r = 0.1` switches
// it on (`enabled = false` keeps the table but switches it off).
//
// A module acts through the contact law (Configure) and hooks that the core loop calls; a module that
// does not use a hook costs nothing there:
//  - Configure: once before the run, to change the contact law;
//  - ContactHook: at every particle contact, with the contact's kinematics and a per-contact state of
//    three numbers, adding force or torque (rolling resistance).
// The catalogue (PhysicsCatalogue) gives each module's physics in a sentence, its parameters with units
// and plausible ranges, and the signature it is expected to leave in a test:
//  - rolling_resistance: a rolling moment opposes the relative rotation at each contact, elastic up
//    to mu_r R F_n (Ai et al. 2011, "type C" without viscous part, doi:10.1016/j.powtec.2010.09.030):
//    M += -k_r dtheta_r, |M| <= mu_r R_ij F_n, k_r = stiffness_ratio * k_t R_ij^2.
//  - wall_friction: Coulomb friction mu_w between spheres and every wall of the box, the upper box's
//    included (the base walls are lubricated).
//  - pause_relaxation: while the drive is paused for a scan, every tangential contact force relaxes as
//    F_t <- F_t exp(-dt / tau) (contact creep: Maxwell relaxation of the friction springs); the energy
//    released is dissipated.
//  - asperity_wear: the friction of a contact is mu (1 - s (1 - exp(-W / W0))), W the mean sliding work
//    its two clumps have done since shearing began (asperities wear off, surfaces polish).
//  - hertz_compliance: F_n = k_n delta sqrt(delta / delta_ref) with delta_ref = overlap_ref R_ij (the
//    Hertz law's 3/2 power, equal to the linear spring at delta_ref), tangential stiffness
//    k_t = ratio dF_n/d delta (Mindlin's sqrt(delta) scaling).
//  - platen_tilt: the top platen turns about y under the moment of the contact forces, against a
//    rotational stiffness k_theta, instead of being held level.
#pragma once

#include <array>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace dem {

struct ModuleParameter {
  std::string name;
  double value = 0.0;   // default
  std::string unit;     // "" for a pure number
  double lo = 0.0;      // plausible range (what a fit searches)
  double hi = 0.0;
  bool log_scale = false;  // searched in log space (ranges of decades)
  int grows = +1;          // +1: the module's effect grows with the value; -1: it shrinks (a time, a stiffness)
};

struct ModuleInfo {
  std::string name;
  std::string physics;  // one sentence
  std::vector<ModuleParameter> parameters;  // the first is the one a fit adjusts ("enabled" is implied)
  std::string signature;  // what it changes in a test, as a recording would show it
};

// Every module ctdic knows, with its parameters and defaults.
const std::vector<ModuleInfo>& PhysicsCatalogue();

// The catalogue's entry of that name, or nullptr.
const ModuleInfo* FindModule(const std::string& name);

// What the contact law is made of; modules may change it in Configure.
struct ContactLaw {
  double tangential_ratio = 0.75;  // k_t / k_n
  double wall_friction = 0.0;      // sphere-wall friction coefficient
  double pause_relaxation_rate = 0.0;  // 1/s: tangential forces relax at this rate while paused
  double wear_softening = 0.0;     // asperity wear: the largest share of friction lost
  double wear_work_j = 1e-4;       // the sliding work per clump (J) over which it is lost
  double hertz_overlap_ref = 0.0;  // > 0: Hertzian normal law, equal to the linear one at this overlap / R
  double platen_tilt_stiffness = 0.0;  // > 0: the platen tilts about y against this stiffness (N m/rad)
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
