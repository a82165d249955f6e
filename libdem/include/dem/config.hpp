// Configuration of a DEM direct shear test: materials, mixture, apparatus, stress, shear protocol,
// numerics and physics modules, read from TOML with `key=value` overrides.
//
// Units in the file: mm, mm/s, s, kPa, g/cm^3, degrees. Stiffness moduli (Table 4 of the reference
// study prints "N/mm^3", which cannot be a contact stiffness): read here as a modulus E in Pa, the
// contact stiffness being k_n = E_ij * R_ij with E_ij = (R_i E_i + R_j E_j) / (R_i + R_j) (eq. 4) and
// R_ij = 2 R_i R_j / (R_i + R_j), as YADE's linear law does. For sand (E = 2.24e9 Pa, R = 0.975 mm)
// this gives k_n = 2.2e6 N/m and an overlap near 2e-4 R under 100 kPa; for tire chips (1.12e7 Pa)
// 1.1e4 N/m and about 3 % of R.
#pragma once

#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace dem {

struct MaterialConfig {
  std::string name;
  double density_g_cm3 = 2.65;
  double diameter_mm = 1.95;   // sphere diameter of the clump
  double grading = 0.05;       // diameters uniform in d (1 -+ grading)
  double angularity = 0.7;     // L / 2R (eq. 1)
  double friction_deg = 35.0;  // interparticle friction angle
  double stiffness_modulus_pa = 2.24e9;
};

enum class BoxKind { kSquare, kCylinder };
const char* ToString(BoxKind kind);

struct BoxConfig {
  BoxKind kind = BoxKind::kSquare;
  double width_mm = 20.0;         // x (square) or diameter (cylinder)
  double depth_mm = 20.0;         // y (square only)
  double lower_height_mm = 20.0;  // soil height in the lower box
  double upper_height_mm = 20.0;  // initial soil height in the upper box
  double gap_mm = 0.5;            // between the lower box's rim and the upper box's walls
  std::string upper_box = "floating";  // or "fixed" (see shear_test.hpp)
  // The walls are lubricated (frictionless); physics.wall_friction adds friction.
};

struct ShearConfig {
  double normal_stress_kpa = 100.0;
  double distance_mm = 8.0;
  double velocity_mm_s = 50.0;                       // lower box drive (quasi-static: see inertial number)
  std::vector<double> scan_points_mm = {0, 1, 2.5, 5, 8};
  double pause_s = 0.002;                            // drive stopped at each scan point
  double sample_every_mm = 0.05;                     // curves.csv resolution
};

struct PackingConfig {
  double void_ratio = 0.5;
  double friction_deg = 5.0;  // friction during radius expansion (lower: denser)
  // A packing to start from instead of a random one: a states CSV (dem/state_io.hpp's columns), such as
  // the grains `ct-dic grains` finds in a recording's first scan, in the model's frame. A relative path
  // in a config file is taken from the file's folder. void_ratio is then what the clumps fill.
  std::string from;
  // With `from`: each clump moved by a seeded Gaussian of this SD (mm) on every axis and turned by
  // jitter_mm / R (radians) about a random axis; the model's packings are then the one packing within
  // what the grains' positions are known to.
  double jitter_mm = 0.0;
};

struct NumericsConfig {
  double time_step_safety = 0.2;  // dt = safety * min sqrt(m_eff / k_n)
  double damping = 0.2;           // local (Cundall) damping coefficient
  double gravity = 9.81;          // m/s^2, along -z
  double verlet_skin = 0.2;       // Verlet skin as a share of the mean sphere radius
  double max_overlap = 0.5;       // stop when an overlap exceeds this share of R (sand ~2e-4, tire chips ~3 % at 100 kPa)
  double parallel_threshold = 2048;  // loops over fewer items run on one thread (0: always parallel)
};

struct PhysicsConfig {
  // Module name -> parameter -> value; "enabled" switches a module on.
  std::map<std::string, std::map<std::string, double>> modules;
};

struct SimulationConfig {
  std::vector<MaterialConfig> materials;  // [0] sand, [1] tire chips
  double tire_fraction = 0.0;             // tire-chip share of the solid volume, 0..1
  BoxConfig box;
  ShearConfig shear;
  PackingConfig packing;
  NumericsConfig numerics;
  PhysicsConfig physics;
  int threads = 0;  // 0: all cores
  uint64_t seed = 1;

  bool IsValid(std::string* why) const;
  // Whether material m (0 sand, 1 tire chips) is in the mixture.
  bool HasMaterial(std::size_t m) const { return m == 0 ? tire_fraction < 1.0 : m == 1 && tire_fraction > 0.0; }
};

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The study's defaults (Table 4): sand and tire chips, the 20 mm box, 100 kPa, scan points A-E.
SimulationConfig DefaultConfig();

// Reads `path` (TOML) over the defaults, then applies `overrides` ("section.key=value"). Unknown keys
// are refused with the allowed ones listed; throws ConfigError naming the file and key.
SimulationConfig LoadConfig(const std::string& path, const std::vector<std::string>& overrides = {});
// The same from TOML text (for tests); `origin` names it in messages.
SimulationConfig ParseConfig(const std::string& text, const std::string& origin,
                             const std::vector<std::string>& overrides = {});

}  // namespace dem
