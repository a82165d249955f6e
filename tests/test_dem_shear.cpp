// The DEM direct shear test: configuration checks, and a small box run to its end with the invariants
// a quasi-static test must keep (force balance, energy balance, stress control, small overlaps).
// Thread-count independence is tested on the core (test_dem_core.cpp), every loop forced parallel.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "dem/config.hpp"
#include "dem/physics.hpp"
#include "dem/shear_test.hpp"
#include "dem/state_io.hpp"
#include "test_support.hpp"

namespace {

// A 10 mm box (five grains: the walls keep it loose), a loose packing, 0.5 mm of shear with scans at 0 and 0.5 mm.
dem::SimulationConfig SmallBox() {
  return dem::ParseConfig(R"(
seed = 3
[box]
width_mm = 10.0
depth_mm = 10.0
lower_height_mm = 6.0
upper_height_mm = 6.0
[shear]
distance_mm = 0.5
scan_points_mm = [0.0, 0.5]
pause_s = 0.0005
[packing]
void_ratio = 0.9
friction_deg = 0.0
)",
                          "small.toml");
}

TEST(DemConfig, RefusesUnknownKeysListingTheAllowedOnes) {
  try {
    dem::ParseConfig("[shear]\nspeed = 3\n", "a.toml");
    FAIL() << "accepted an unknown key";
  } catch (const dem::ConfigError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("a.toml: unknown key 'shear.speed'"), std::string::npos) << m;
    EXPECT_NE(m.find("velocity_mm_s"), std::string::npos) << m;
  }
  try {
    dem::ParseConfig("", "a.toml", {"shear.distanse_mm=2"});
    FAIL() << "accepted an unknown --set key";
  } catch (const dem::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("shear.distance_mm"), std::string::npos) << e.what();
  }
  EXPECT_THROW(dem::ParseConfig("[colour]\nx = 1\n", "a.toml"), dem::ConfigError);
  EXPECT_THROW(dem::ParseConfig("[physics.levitation]\nenabled = true\n", "a.toml"), dem::ConfigError);
  EXPECT_THROW(dem::ParseConfig("[physics.rolling_resistance]\nenabled = true\nwhatever = 1\n", "a.toml"),
               dem::ConfigError);
}

TEST(DemConfig, RefusesNonPhysicalValuesBeforeRunning) {
  EXPECT_THROW(dem::ParseConfig("[sand]\nstiffness_modulus_pa = -1.0\n", "a.toml"), dem::ConfigError);
  EXPECT_THROW(dem::ParseConfig("[sand]\nfriction_deg = 90.0\n", "a.toml"), dem::ConfigError);
  EXPECT_THROW(dem::ParseConfig("[packing]\nvoid_ratio = 0.1\n", "a.toml"), dem::ConfigError);
  EXPECT_THROW(dem::ParseConfig("[box]\nwidth_mm = 5.0\n", "a.toml"), dem::ConfigError);
  EXPECT_THROW(dem::ParseConfig("[shear]\nscan_points_mm = [0.0, 9.0]\n", "a.toml"), dem::ConfigError);
  // Overrides are typed: a number where a number belongs.
  const dem::SimulationConfig c = dem::ParseConfig("", "a.toml", {"shear.distance_mm=9", "physics.wall_friction.enabled=true"});
  EXPECT_EQ(c.shear.distance_mm, 9.0);
  EXPECT_EQ(c.physics.modules.at("wall_friction").at("enabled"), 1.0);
  EXPECT_THROW(dem::ParseConfig("", "a.toml", {"shear.distance_mm=far"}), dem::ConfigError);
}

TEST(DemShear, RefusesAVoidRatioThePackingCannotReach) {
  dem::SimulationConfig c = SmallBox();
  c.packing.void_ratio = 0.5;
  dem::ShearTest test(c);
  try {
    test.Run();
    FAIL() << "packed an impossible void ratio";
  } catch (const dem::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("void ratio 0.5 cannot be reached"), std::string::npos) << e.what();
  }
}

TEST(DemShear, StopsAnUnstableRunNamingTheStepAndTheTimeStep) {
  dem::SimulationConfig c = SmallBox();
  c.numerics.time_step_safety = 1.5;  // far past what leapfrog on these contacts takes
  dem::ShearTest test(c);
  try {
    test.Run();
    FAIL() << "an unstable run went on";
  } catch (const dem::SimulationUnstable& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("step "), std::string::npos) << m;
    EXPECT_NE(m.find("time step"), std::string::npos) << m;
    EXPECT_NE(m.find("time_step_safety"), std::string::npos) << m;
  }
}

struct RunResult {
  dem::ShearSummary summary;
  std::vector<dem::CurvePoint> curve;
  std::vector<dem::ScanState> scans;
};

RunResult Simulate(const dem::SimulationConfig& c) {
  RunResult r;
  dem::ShearTest test(c);
  test.on_sample = [&r](const dem::CurvePoint& p) { r.curve.push_back(p); };
  test.on_scan = [&r](const dem::ScanState& s) { r.scans.push_back(s); };
  test.Run();
  r.summary = test.summary();
  return r;
}

TEST(DemShear, SmallBoxKeepsTheInvariantsOfAQuasiStaticTest) {
  const RunResult r = Simulate(SmallBox());
  const dem::ShearSummary& s = r.summary;
  ASSERT_TRUE(s.complete);
  EXPECT_EQ(s.spheres, 2 * s.clumps);
  EXPECT_NEAR(s.void_ratio_packed, 0.9, 0.03);
  // Static equilibrium after consolidation: the bottom carries the platen, the lid and the weight
  // (frictionless walls carry nothing vertical).
  const double balance = s.consolidated_platen_n + s.consolidated_lid_n + s.weight_n + s.consolidated_upper_walls_n;
  EXPECT_NEAR(s.consolidated_bottom_n / balance, 1.0, 0.01);
  EXPECT_NEAR(s.consolidated_platen_n / (100e3 * 1e-4), 1.0, 0.02);  // 100 kPa on 10 x 10 mm
  // Sand under 100 kPa: overlaps far below 1 % of the radius.
  EXPECT_LT(s.mean_overlap_ratio, 1e-3);
  EXPECT_LT(s.max_overlap_ratio, 1e-2);
  EXPECT_LT(s.inertial_number, 1e-3);
  EXPECT_LT(s.energy_balance_error, 0.01);
  EXPECT_GT(s.energy.damping + s.energy.friction, 0.0);
  // The curve: every 0.05 mm at least, the normal stress held, scans where asked.
  double last = -1.0;
  for (const dem::CurvePoint& p : r.curve) {
    if (p.paused) continue;
    if (last >= 0.0) {
      EXPECT_LE(p.shear_disp_mm - last, 0.05 + 1e-9);
    }
    last = p.shear_disp_mm;
    if (p.shear_disp_mm > 0.1) {
      EXPECT_NEAR(p.normal_stress_kpa, 100.0, 15.0) << p.shear_disp_mm;
    }
  }
  EXPECT_NEAR(last, 0.5, 1e-9);
  ASSERT_EQ(r.scans.size(), 2u);
  EXPECT_EQ(r.scans[1].name, "B");
  EXPECT_NEAR(r.scans[1].shear_disp_mm, 0.5, 1e-9);
  EXPECT_EQ(r.scans[1].particles.size(), static_cast<std::size_t>(s.clumps));
  EXPECT_EQ(s.lost_clumps, 0);
  // Shearing loads the upper box: positive shear stress once sheared.
  EXPECT_GT(r.curve.back().shear_stress_kpa, 10.0);
}

TEST(DemShear, TheRealApparatusShapeACylinderWorksToo) {
  dem::SimulationConfig c = SmallBox();
  c.box.kind = dem::BoxKind::kCylinder;
  c.box.width_mm = 12.0;  // diameter
  c.shear.distance_mm = 0.3;
  c.shear.scan_points_mm = {0.0, 0.3};
  const RunResult r = Simulate(c);
  const dem::ShearSummary& s = r.summary;
  ASSERT_TRUE(s.complete);
  EXPECT_EQ(s.lost_clumps, 0);
  const double balance = s.consolidated_platen_n + s.consolidated_lid_n + s.weight_n + s.consolidated_upper_walls_n;
  EXPECT_NEAR(s.consolidated_bottom_n / balance, 1.0, 0.01);
  const double area = 3.14159265358979 * 6e-3 * 6e-3;
  EXPECT_NEAR(s.consolidated_platen_n / (100e3 * area), 1.0, 0.02);
  EXPECT_LT(s.energy_balance_error, 0.01);
  EXPECT_GT(r.curve.back().shear_stress_kpa, 10.0);
}

TEST(DemStates, RoundTripThroughCsvAndBinaryAndRefuseATruncatedFile) {
  ctdic_test::TempDir tmp;
  std::vector<dem::ParticleState> states(3);
  for (int k = 0; k < 3; ++k) {
    states[static_cast<std::size_t>(k)].clump = k;
    states[static_cast<std::size_t>(k)].material = k % 2;
    states[static_cast<std::size_t>(k)].position_mm = {1.0 / 3.0 + k, 2.5, -0.1 * k};
    states[static_cast<std::size_t>(k)].orientation = dem::Normalised({1, 0.1 * k, 0.2, 0.3});
    states[static_cast<std::size_t>(k)].radius_mm = 0.975;
    states[static_cast<std::size_t>(k)].half_length_mm = 0.6825;
  }
  dem::WriteStatesCsv(states, tmp.file("a.csv"));
  dem::WriteStatesBinary(states, tmp.file("a.bin"));
  for (const auto& back : {dem::ReadStatesCsv(tmp.file("a.csv")), dem::ReadStatesBinary(tmp.file("a.bin"))}) {
    ASSERT_EQ(back.size(), 3u);
    for (std::size_t k = 0; k < 3; ++k) {
      EXPECT_EQ(back[k].material, states[k].material);
      EXPECT_EQ(back[k].position_mm, states[k].position_mm);
      EXPECT_EQ(back[k].orientation, states[k].orientation);
    }
  }
  std::ifstream in(tmp.file("a.bin"), std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  std::ofstream(tmp.file("cut.bin"), std::ios::binary) << bytes.substr(0, bytes.size() - 5);
  EXPECT_THROW(dem::ReadStatesBinary(tmp.file("cut.bin")), dem::StateIoError);
}

}  // namespace
