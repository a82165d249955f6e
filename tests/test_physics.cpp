// The physics catalogue: every module is switched on from a config table, refuses bad parameters, and
// leaves the signature it is documented to leave in a small shear test (against the same test without it).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "dem/config.hpp"
#include "dem/physics.hpp"
#include "dem/shear_test.hpp"
#include "dem/world.hpp"

namespace {

// The small box of test_dem_shear.cpp, sheared 0.6 mm with three scan pauses of 2 ms.
std::string SmallBox(const std::string& extra, const std::string& material = "") {
  return R"(
seed = 3
)" + material + R"(
[box]
width_mm = 10.0
depth_mm = 10.0
lower_height_mm = 6.0
upper_height_mm = 6.0
[shear]
distance_mm = 0.6
scan_points_mm = [0.0, 0.3, 0.6]
pause_s = 0.002
sample_every_mm = 0.02
[packing]
void_ratio = 0.9
friction_deg = 0.0
)" + extra;
}

struct Outcome {
  std::vector<dem::CurvePoint> curve;
  dem::ShearSummary summary;
  std::vector<dem::ScanState> scans;
};

Outcome Simulate(const std::string& text) {
  dem::ShearTest test(dem::ParseConfig(text, "physics-test.toml"));
  Outcome r;
  test.on_sample = [&r](const dem::CurvePoint& p) { r.curve.push_back(p); };
  test.on_scan = [&r](const dem::ScanState& s) { r.scans.push_back(s); };
  test.Run();
  r.summary = test.summary();
  return r;
}

// The small box without any module, simulated once for all the comparisons.
const Outcome& Base() {
  static const Outcome base = Simulate(SmallBox(""));
  return base;
}

// Mean shear stress of the samples with shear displacement in [from, to] (mm), not paused.
double MeanStress(const Outcome& r, double from, double to) {
  double sum = 0.0;
  int n = 0;
  for (const auto& p : r.curve) {
    if (p.paused || p.shear_disp_mm < from || p.shear_disp_mm > to) continue;
    sum += p.shear_stress_kpa;
    ++n;
  }
  return n ? sum / n : NAN;
}

// Mean drop of the shear stress over the pauses after shearing began (first paused sample - last).
double PauseDrop(const Outcome& r) {
  double total = 0.0;
  int pauses = 0;
  for (std::size_t k = 0; k < r.curve.size(); ++k) {
    if (!r.curve[k].paused || r.curve[k].shear_disp_mm < 0.1) continue;
    std::size_t end = k;
    while (end + 1 < r.curve.size() && r.curve[end + 1].paused) ++end;
    total += r.curve[k].shear_stress_kpa - r.curve[end].shear_stress_kpa;
    ++pauses;
    k = end;
  }
  return pauses ? total / pauses : NAN;
}

TEST(Physics, CatalogueNamesEveryModuleWithUnitsRangesAndSignature) {
  const std::vector<std::string> expected = {"rolling_resistance", "wall_friction",    "pause_relaxation",
                                             "asperity_wear",      "hertz_compliance", "platen_tilt"};
  ASSERT_EQ(dem::PhysicsCatalogue().size(), expected.size());
  for (std::size_t k = 0; k < expected.size(); ++k) {
    const dem::ModuleInfo& m = dem::PhysicsCatalogue()[k];
    EXPECT_EQ(m.name, expected[k]);
    EXPECT_FALSE(m.physics.empty());
    EXPECT_FALSE(m.signature.empty());
    ASSERT_FALSE(m.parameters.empty());
    for (const dem::ModuleParameter& p : m.parameters) {
      EXPECT_LT(p.lo, p.hi) << m.name << "." << p.name;
      EXPECT_GE(p.value, p.lo) << m.name << "." << p.name;
      EXPECT_LE(p.value, p.hi) << m.name << "." << p.name;
      if (p.log_scale) {
        EXPECT_GT(p.lo, 0.0) << m.name << "." << p.name;
      }
    }
  }
  EXPECT_EQ(dem::PhysicsCatalogue()[0].parameters[0].name, "mu_r");
  EXPECT_EQ(dem::PhysicsCatalogue()[1].parameters[0].name, "mu_w");
}

TEST(Physics, ATableSwitchesAModuleOnAndEnabledFalseOff) {
  const dem::SimulationConfig on = dem::ParseConfig("[physics.rolling_resistance]\nmu_r = 0.2\n", "a.toml");
  const auto modules = dem::MakeModules(on.physics.modules);
  ASSERT_EQ(modules.size(), 1u);
  EXPECT_EQ(modules[0]->name(), "rolling_resistance");
  const dem::SimulationConfig off =
      dem::ParseConfig("[physics.rolling_resistance]\nmu_r = 0.2\nenabled = false\n", "a.toml");
  EXPECT_TRUE(dem::MakeModules(off.physics.modules).empty());
  const dem::SimulationConfig set = dem::ParseConfig("", "a.toml", {"physics.pause_relaxation.tau_ms=2"});
  ASSERT_EQ(dem::MakeModules(set.physics.modules).size(), 1u);
  try {
    dem::ParseConfig("[physics.asperity_wear]\nsoftness = 0.2\n", "b.toml");
    FAIL() << "accepted an unknown parameter";
  } catch (const dem::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("softening"), std::string::npos) << e.what();
  }
  EXPECT_THROW(dem::ParseConfig("[physics.hertz_compliance]\noverlap_ref = -1\n", "c.toml"), dem::ConfigError);
  EXPECT_THROW(dem::ParseConfig("[physics.platen_tilt]\nstiffness_nm_per_rad = 0\n", "c.toml"), dem::ConfigError);
  // The contact law each module sets.
  dem::ContactLaw law;
  for (const auto& m : dem::MakeModules({{"pause_relaxation", {{"tau_ms", 4.0}}},
                                          {"asperity_wear", {{"softening", 0.4}, {"work_mj", 0.2}}},
                                          {"hertz_compliance", {{"overlap_ref", 0.02}}},
                                          {"wall_friction", {{"mu_w", 0.3}}},
                                          {"platen_tilt", {{"stiffness_nm_per_rad", 7.0}}}})) {
    m->Configure(&law);
  }
  EXPECT_DOUBLE_EQ(law.pause_relaxation_rate, 250.0);
  EXPECT_DOUBLE_EQ(law.wear_softening, 0.4);
  EXPECT_DOUBLE_EQ(law.wear_work_j, 2e-4);
  EXPECT_DOUBLE_EQ(law.hertz_overlap_ref, 0.02);
  EXPECT_DOUBLE_EQ(law.wall_friction, 0.3);
  EXPECT_DOUBLE_EQ(law.platen_tilt_stiffness, 7.0);
}

TEST(Physics, TiltedPlateCarriesASphereAlongItsNormal) {
  // A sphere resting on a plate tilted by 0.2 rad: the contact force is along the plate's normal.
  dem::Material m;
  dem::World world({m}, dem::ContactLaw{}, {});
  world.gravity = 0.0;
  dem::Wall plate;
  plate.axis = 2;
  plate.position = 0.0;
  plate.tilt = 0.2;
  plate.tilt_cx = 0.0;
  plate.bound_a = {-0.01, 0.01};
  plate.bound_b = {-0.01, 0.01};
  world.AddWall(plate);
  // Centre 0.9 R from the plane, at x = 2 mm along it.
  const double r = 1e-3, s = std::sin(0.2), c = std::cos(0.2);
  const dem::Vec3 foot = {2e-3 * c, 0.0, 2e-3 * s};
  world.AddClump(0, r, 0.0, {foot[0] - s * 0.9 * r, 0.0, foot[2] + c * 0.9 * r}, {1, 0, 0, 0});
  world.Step(1e-9);
  const dem::Vec3 f = world.wall_load(0).force;  // on the plate
  const double norm = std::sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
  ASSERT_GT(norm, 0.0);
  EXPECT_NEAR(f[0] / norm, s, 1e-9);
  EXPECT_NEAR(f[2] / norm, -c, 1e-9);
  EXPECT_NEAR(norm, 2 * m.modulus * r * 0.1 * r, 1e-6 * norm);  // a clump of two coincident spheres
  // Its moment about y through the plate's axis: the force on the plate at the sphere.
  const dem::Vec3 x = world.position(0);
  EXPECT_NEAR(world.wall_load(0).moment_y, x[2] * f[0] - x[0] * f[2], 1e-6 * norm * 2e-3);
}

TEST(Physics, HertzContactStoresTheEnergyOfItsForce) {
  // Head-on impact of two spheres with the Hertz law: elastic, energy conserved.
  dem::Material m;
  m.modulus = 1e7;
  dem::ContactLaw law;
  law.hertz_overlap_ref = 0.01;
  dem::World world({m}, law, {});
  world.gravity = 0.0;
  world.damping = 0.0;
  const double r = 1e-3;
  world.AddClump(0, r, 0.0, {-1.05e-3, 0, 0}, {1, 0, 0, 0}, {0.05, 0, 0});
  world.AddClump(0, r, 0.0, {1.05e-3, 0, 0}, {1, 0, 0, 0}, {-0.05, 0, 0});
  const double dt = world.CriticalTimeStep(0.01);
  const double e0 = world.energy().kinetic;
  // At the deepest overlap the kinetic energy is (nearly) all stored: 0.4 F delta per contact.
  double least_kinetic = e0, stored_then = 0.0;
  for (int k = 0; k < 400000 && world.position(1)[0] - world.position(0)[0] < 2.2e-3; ++k) {
    world.Step(dt);
    const dem::Energy e = world.energy();
    if (e.kinetic < least_kinetic) {
      least_kinetic = e.kinetic;
      stored_then = e.elastic;
    }
  }
  EXPECT_LT(least_kinetic, 0.01 * e0);
  EXPECT_NEAR((least_kinetic + stored_then) / e0, 1.0, 0.01);
  EXPECT_NEAR(world.energy().kinetic / e0, 1.0, 1e-3);  // elastic: all of it comes back
  EXPECT_NEAR(world.velocity(0)[0], -0.05, 1e-4);
  EXPECT_NEAR(world.velocity(1)[0], 0.05, 1e-4);
}

TEST(Physics, PauseRelaxationDropsTheStressAtEveryPause) {
  const Outcome& base = Base();
  const Outcome relaxed = Simulate(SmallBox("[physics.pause_relaxation]\ntau_ms = 0.5\n"));
  const double base_drop = PauseDrop(base);
  const double drop = PauseDrop(relaxed);
  const double level = MeanStress(base, 0.2, 0.3);
  EXPECT_GT(drop, 0.05 * level);
  // Without it the stress drops too when the drive stops (the grains' dynamic share); relaxation adds to it.
  EXPECT_GT(drop - base_drop, 0.1 * level);
  // The energy released is accounted for.
  EXPECT_LT(relaxed.summary.energy_balance_error, 0.01);
}

TEST(Physics, AsperityWearSoftensTheResidualStress) {
  const Outcome& base = Base();
  const Outcome worn = Simulate(SmallBox("[physics.asperity_wear]\nsoftening = 0.6\nwork_mj = 0.005\n"));
  const double late_base = MeanStress(base, 0.4, 0.6);
  const double late_worn = MeanStress(worn, 0.4, 0.6);
  EXPECT_LT(late_worn, 0.9 * late_base);
  // The friction is intact until the shear starts: the wear counts from then, so packing and consolidation
  // are the same run to the last bit. (The stress over the first 0.1 mm is no test of it: in this 10 mm box
  // it is chaotic and near zero.)
  EXPECT_EQ(worn.summary.void_ratio_consolidated, base.summary.void_ratio_consolidated);
  ASSERT_FALSE(worn.curve.empty());
  EXPECT_EQ(worn.curve.front().shear_stress_kpa, base.curve.front().shear_stress_kpa);
  EXPECT_LT(worn.summary.energy_balance_error, 0.01);
}

TEST(Physics, HertzComplianceSetsTheOverlapOfSoftGrains) {
  // Tire chips under 100 kPa. Linear: delta_lin; Hertz, equal to the linear spring at delta_ref:
  // F = k delta^1.5 / sqrt(delta_ref) = k delta_lin  ->  delta = delta_lin^(2/3) delta_ref^(1/3).
  const std::string tire = "[mixture]\ntire_fraction = 1.0\n";
  const Outcome linear = Simulate(SmallBox("", tire));
  const Outcome hertz = Simulate(SmallBox("[physics.hertz_compliance]\noverlap_ref = 0.2\n", tire));
  const double lin = linear.summary.mean_overlap_ratio;
  const double predicted = std::pow(lin, 2.0 / 3.0) * std::pow(0.2, 1.0 / 3.0);
  EXPECT_GT(hertz.summary.mean_overlap_ratio, 1.3 * lin);
  EXPECT_NEAR(hertz.summary.mean_overlap_ratio / predicted, 1.0, 0.35);
  EXPECT_LT(hertz.summary.energy_balance_error, 0.01);
}

TEST(Physics, PlatenTiltLetsThePlatenTurn) {
  const Outcome& level = Base();
  const Outcome free = Simulate(SmallBox("[physics.platen_tilt]\nstiffness_nm_per_rad = 0.5\n"));
  double most = 0.0;
  for (const auto& p : level.curve) EXPECT_EQ(p.platen_tilt_rad, 0.0);
  for (const auto& p : free.curve) most = std::max(most, std::abs(p.platen_tilt_rad));
  EXPECT_GT(most, 1e-4);
  EXPECT_LT(most, 0.1);
  // The scan's apparatus carries the tilt (for rendering).
  bool carried = false;
  for (const auto& part : free.scans.back().apparatus) {
    if (part.part == "platen") carried = part.tilt_rad != 0.0;
  }
  EXPECT_TRUE(carried);
  EXPECT_EQ(free.summary.lost_clumps, 0);
}

TEST(Physics, PlatenTiltSettlesOnASoilFarStifferThanItsSpring) {
  // A spring of 1e-4 N m/rad on the small box's soil, whose own tilt stiffness is far more. Aimed at
  // the spring's balance alone (-M / k), the platen went unstable and consolidation ran to its cap of
  // 200,000 steps (277,794 steps in all, against 111,195 level); the platen's turning was not in the
  // energy balance (error 0.36).
  const Outcome& level = Base();
  const Outcome free = Simulate(SmallBox("[physics.platen_tilt]\nstiffness_nm_per_rad = 1e-4\n"));
  EXPECT_LT(free.summary.steps, level.summary.steps + 100000);
  EXPECT_LT(free.summary.energy_balance_error, 0.005);
  double most = 0.0;
  for (const auto& p : free.curve) most = std::max(most, std::abs(p.platen_tilt_rad));
  EXPECT_LT(most, 0.1);  // inside the limit, not pinned at it
  EXPECT_EQ(free.summary.lost_clumps, 0);
}

}  // namespace
