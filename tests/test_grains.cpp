// The grains of a scan as a packing the DEM starts from: a simulated packing's scan A, rendered as the
// reference study's CT (0.106 x 0.106 x 0.09 mm voxels, blur, texture, noise), gives back its clumps; the
// model started from them consolidates to the packing's own density; bad packings are refused.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <fstream>
#include <map>
#include <random>
#include <stdexcept>

#include "dem/config.hpp"
#include "dem/grains.hpp"
#include "dem/render.hpp"
#include "dem/shear_test.hpp"
#include "dem/state_io.hpp"
#include "test_support.hpp"

namespace {

// A 10 mm box of the study's sand (R about 0.98 mm, 9 voxels), consolidated, and scanned at A only.
dem::SimulationConfig Box() {
  return dem::ParseConfig(R"(
seed = 5
[box]
width_mm = 10.0
depth_mm = 10.0
lower_height_mm = 5.0
upper_height_mm = 5.0
[shear]
distance_mm = 0.05
scan_points_mm = [0.0]
pause_s = 0.0
[packing]
void_ratio = 0.8
friction_deg = 0.0
)",
                          "box.toml");
}

struct Scanned {
  dem::ScanState a;
  dem::ShearSummary summary;
};

// How closely the clumps' indices follow their heights: the correlation of index and z (1 for clumps
// numbered through the box in slabs of z, about 0 for a random order).
double IndexHeightCorrelation(const std::vector<dem::ParticleState>& clumps) {
  const double n = static_cast<double>(clumps.size());
  double mi = 0.0, mz = 0.0;
  for (std::size_t k = 0; k < clumps.size(); ++k) {
    mi += static_cast<double>(k) / n;
    mz += clumps[k].position_mm[2] / n;
  }
  double sii = 0.0, szz = 0.0, siz = 0.0;
  for (std::size_t k = 0; k < clumps.size(); ++k) {
    const double di = static_cast<double>(k) - mi, dz = clumps[k].position_mm[2] - mz;
    sii += di * di;
    szz += dz * dz;
    siz += di * dz;
  }
  return siz / std::sqrt(sii * szz);
}

// The grains that touch the side walls along y (at 0 and the box's depth) or the floor (z = 0): the
// mean of their found centres' errors along the way into the box, and of their radii's errors.
struct AtTheWalls {
  int count = 0;
  double inward_mm = 0.0;
  double radius_mm = 0.0;
};
AtTheWalls ErrorsAtTheWalls(const std::vector<dem::ParticleState>& found,
                            const std::vector<dem::ParticleState>& truth, double depth_mm) {
  AtTheWalls a;
  const std::vector<int> match = dem::MatchGrains(found, truth);
  for (std::size_t k = 0; k < truth.size(); ++k) {
    if (match[k] < 0) continue;
    const dem::ParticleState& t = truth[k];
    const dem::ParticleState* best = &found[static_cast<std::size_t>(match[k])];
    // How near the wall its farthest sphere comes: the reach of its axis along y or z, plus R.
    const dem::Vec3 axis = dem::Rotate(t.orientation, dem::Vec3{1.0, 0.0, 0.0});
    const double reach_y = std::abs(axis[1]) * t.half_length_mm + t.radius_mm;
    const double reach_z = std::abs(axis[2]) * t.half_length_mm + t.radius_mm;
    const double touch = 0.05;  // mm
    double inward = 0.0;
    if (t.position_mm[1] - reach_y < touch) {
      inward = best->position_mm[1] - t.position_mm[1];
    } else if (depth_mm - t.position_mm[1] - reach_y < touch) {
      inward = t.position_mm[1] - best->position_mm[1];
    } else if (t.position_mm[2] - reach_z < touch) {
      inward = best->position_mm[2] - t.position_mm[2];
    } else {
      continue;
    }
    ++a.count;
    a.inward_mm += inward;
    a.radius_mm += best->radius_mm - t.radius_mm;
  }
  if (a.count > 0) {
    a.inward_mm /= a.count;
    a.radius_mm /= a.count;
  }
  return a;
}

Scanned Shear(const dem::SimulationConfig& c) {
  Scanned s;
  dem::ShearTest test(c);
  test.on_scan = [&s](const dem::ScanState& scan) { s.a = scan; };
  test.Run();
  s.summary = test.summary();
  return s;
}

// The grains' sizes at full size (the concealed cases' model, data_synthetic/concealed/full.toml: 1,535
// clumps): within a few thousandths of a millimetre, the contacts' overlap being about 0.001 mm. With
// each grain's grey taken against its own core's level, three such scans gave 0.0037-0.0039 mm RMS, and
// the model on them dilated 5.5-10 % less than the recording with its own physics; against the
// material's level, 0.0023-0.0027 mm (this box: 0.0036 and 0.0023).
TEST(Grains, SizesTheGrainsOfAFullSizeBoxAgainstTheirMaterialsLevel) {
  // The concealed cases' own model, consolidated and scanned at A only.
  const dem::SimulationConfig config =
      dem::LoadConfig(std::string(CTDIC_SOURCE_DIR) + "/data_synthetic/concealed/full.toml",
                      {"shear.distance_mm=0.02", "shear.scan_points_mm=[0.0]", "shear.pause_s=0"});
  const Scanned truth = Shear(config);
  ASSERT_TRUE(truth.summary.complete);
  const dem::ImagingModel imaging;
  const dem::FieldOfView fov = dem::FieldOfViewFor({truth.a}, imaging);
  const dic::Volume scan = dem::RenderScan(truth.a, imaging, fov, 0);
  const dem::GrainsResult found = dem::FindGrains(scan, fov.origin_mm, fov.voxel_mm, config);
  const dem::GrainsComparison g = dem::CompareGrains(found.clumps, truth.a.particles);
  EXPECT_GT(g.truth, 1400);
  EXPECT_EQ(g.matched, g.truth);
  EXPECT_LT(g.position_rms_mm, 0.012);
  EXPECT_LT(g.radius_rms_mm, 0.003);
  EXPECT_LT(std::abs(g.radius_mean_error_mm), 0.002);
}

TEST(Grains, FindsTheClumpsOfAPackingInItsScanAndTheModelStartsFromThem) {
  const dem::SimulationConfig config = Box();
  const Scanned truth = Shear(config);
  ASSERT_TRUE(truth.summary.complete);
  const dem::ImagingModel imaging;  // the study's CT: 106 um pixels, 90 um slices, blur, texture, noise
  const dem::FieldOfView fov = dem::FieldOfViewFor({truth.a}, imaging);
  const dic::Volume scan = dem::RenderScan(truth.a, imaging, fov, 0);
  const dem::GrainsResult found = dem::FindGrains(scan, fov.origin_mm, fov.voxel_mm, config);
  const dem::GrainsComparison g = dem::CompareGrains(found.clumps, truth.a.particles);
  // Every clump, once, within a fifth of a voxel.
  EXPECT_EQ(g.matched, g.truth);
  EXPECT_EQ(g.found, g.truth);
  EXPECT_EQ(found.unpaired, 0);
  EXPECT_LT(g.position_rms_mm, 0.02);
  EXPECT_LT(g.position_max_mm, 0.08);
  EXPECT_LT(g.axis_rms_deg, 3.0);
  EXPECT_LT(std::abs(g.radius_mean_error_mm), 0.01);
  // At the walls and the floor, where a grain lies partly outside the soil's space, as well placed as
  // in the middle: counted alone, the voxels left would pull its centre off the wall and make it look
  // small.
  const AtTheWalls walls = ErrorsAtTheWalls(found.clumps, truth.a.particles, config.box.depth_mm);
  EXPECT_GE(walls.count, 20);
  EXPECT_LT(std::abs(walls.inward_mm), 0.0025);
  // The same clumps, to the bit, on one thread.
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const dem::GrainsResult one = dem::FindGrains(scan, fov.origin_mm, fov.voxel_mm, config);
  omp_set_num_threads(threads);
  ASSERT_EQ(one.clumps.size(), found.clumps.size());
  for (std::size_t k = 0; k < one.clumps.size(); ++k) {
    EXPECT_EQ(one.clumps[k].position_mm, found.clumps[k].position_mm) << k;
    EXPECT_EQ(one.clumps[k].orientation, found.clumps[k].orientation) << k;
    EXPECT_EQ(one.clumps[k].radius_mm, found.clumps[k].radius_mm) << k;
  }

  // The model on those grains: it consolidates to the packing's density (the void ratio within 0.01).
  ctdic_test::TempDir dir;
  dem::WriteStatesCsv(found.clumps, dir.file("grains.csv"));
  dem::SimulationConfig from = config;
  from.packing.from = dir.file("grains.csv");
  const Scanned again = Shear(from);
  ASSERT_TRUE(again.summary.complete);
  EXPECT_EQ(again.summary.clumps, truth.summary.clumps);
  // The clumps are numbered through the box in slabs of z, both the packing's own and the file's (whose
  // grains come in the order they were found), so that each thread moves a layer of the box.
  const double packed_order = IndexHeightCorrelation(truth.a.particles);
  const double started_order = IndexHeightCorrelation(again.a.particles);
  EXPECT_GT(packed_order, 0.95);
  EXPECT_GT(started_order, 0.95);
  EXPECT_NEAR(again.summary.void_ratio_consolidated, truth.summary.void_ratio_consolidated, 0.01);
  // Where they end up after the model's own consolidation: close to where the scan had them.
  const dem::GrainsComparison moved = dem::CompareGrains(again.a.particles, truth.a.particles);
  EXPECT_EQ(moved.matched, moved.truth);
  EXPECT_LT(moved.position_rms_mm, 0.1);
}

TEST(Grains, AMeasuredPackingSettlesNoLongerThanItGrewAndConsolidatesBackToItself) {
  // The packing's own clumps, consolidated, as the file a model starts from (no jitter): shrunk by 3 %,
  // grown back and settled with no gravity, then consolidated under the same stress. Hardly touching,
  // its grains drift on the speed the growth gave them while they settle, so the settling is as long as
  // the growth (2,000 steps here). Settled for 20,000 steps, as a random packing is, they stood 0.0104 mm
  // RMS (0.056 at most) from the file when consolidation began, and 0.0077 mm (0.042) after it.
  const dem::SimulationConfig config = Box();
  const Scanned truth = Shear(config);
  ASSERT_TRUE(truth.summary.complete);
  ctdic_test::TempDir dir;
  dem::WriteStatesCsv(truth.a.particles, dir.file("packing.csv"));
  dem::SimulationConfig from = config;
  from.packing.from = dir.file("packing.csv");
  dem::ShearTest test(from);
  std::vector<dem::ParticleState> settled;  // where they stand when consolidation begins
  double platen_mm = 0.0;
  test.on_progress = [&](const std::string& phase, double) {
    if (phase == "consolidation" && settled.empty()) settled = test.States();
  };
  dem::ScanState again;
  test.on_scan = [&again, &platen_mm](const dem::ScanState& scan) {
    again = scan;
    platen_mm = scan.platen_z_mm;
  };
  test.Run();
  ASSERT_TRUE(test.summary().complete);
  ASSERT_FALSE(settled.empty());
  const dem::GrainsComparison g = dem::CompareGrains(settled, truth.a.particles);
  const dem::GrainsComparison c = dem::CompareGrains(again.particles, truth.a.particles);
  // When consolidation begins and after it: the same packing, to a small share of a voxel.
  EXPECT_EQ(g.matched, g.truth);
  EXPECT_LT(g.position_rms_mm, 0.009);
  EXPECT_EQ(c.matched, c.truth);
  EXPECT_LT(c.position_rms_mm, 0.0065);
  EXPECT_LT(c.position_max_mm, 0.035);
  EXPECT_NEAR(test.summary().void_ratio_consolidated, truth.summary.void_ratio_consolidated, 0.002);
  EXPECT_NEAR(platen_mm, truth.a.platen_z_mm, 0.005);
}

TEST(Grains, RefusesAScanThatDoesNotShowTheModelsBox) {
  const dem::SimulationConfig config = Box();
  dic::Volume air({40, 40, 40}, {0.1, 0.1, 0.1});
  // Far from the box: no soil.
  EXPECT_THROW(dem::FindGrains(air, {200.0, 200.0, 200.0}, {0.1, 0.1, 0.1}, config), std::invalid_argument);
  // In the box but blank: no grains.
  EXPECT_THROW(dem::FindGrains(air, {3.0, 3.0, 1.0}, {0.1, 0.1, 0.1}, config), std::invalid_argument);
}

TEST(Grains, RefusesGrainsGradedMoreWidelyThanTheModelsSayingSo) {
  // The scan's sand graded 0.25, the model's 0.05 (the concealed cases' negative control grades 0.3).
  dem::SimulationConfig wide = Box();
  wide.materials[0].grading = 0.25;
  const Scanned truth = Shear(wide);
  ASSERT_TRUE(truth.summary.complete);
  const dem::ImagingModel imaging;
  const dem::FieldOfView fov = dem::FieldOfViewFor({truth.a}, imaging);
  const dic::Volume scan = dem::RenderScan(truth.a, imaging, fov, 0);
  try {
    dem::FindGrains(scan, fov.origin_mm, fov.voxel_mm, Box());
    FAIL() << "gave the model's radii to grains graded otherwise";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("graded more widely than the model's"), std::string::npos) << e.what();
  }
  // With the model's grading raised to the scan's, they are found.
  const dem::GrainsResult found = dem::FindGrains(scan, fov.origin_mm, fov.voxel_mm, wide);
  const dem::GrainsComparison g = dem::CompareGrains(found.clumps, truth.a.particles);
  EXPECT_EQ(g.matched, g.truth);
  EXPECT_LT(g.position_rms_mm, 0.03);
}

TEST(Grains, APackingFileIsTakenFromTheConfigsFolderAndABadOneIsRefusedNamingIt) {
  ctdic_test::TempDir dir;
  {
    std::ofstream f(dir.file("model.toml"));
    f << "[packing]\nfrom = \"grains.csv\"\njitter_mm = 0.01\n";
  }
  const dem::SimulationConfig c = dem::LoadConfig(dir.file("model.toml"));
  EXPECT_EQ(c.packing.from, dir.file("grains.csv"));
  EXPECT_DOUBLE_EQ(c.packing.jitter_mm, 0.01);
  EXPECT_THROW(dem::LoadConfig(dir.file("model.toml"), {"packing.jitter_mm=2"}), dem::ConfigError);

  // A clump outside the box.
  dem::ParticleState p;
  p.radius_mm = 0.9;
  p.half_length_mm = 0.63;
  p.position_mm = {50.0, 5.0, 5.0};
  p.orientation = {1.0, 0.0, 0.0, 0.0};
  dem::WriteStatesCsv({p}, dir.file("outside.csv"));
  dem::SimulationConfig bad = Box();
  bad.packing.from = dir.file("outside.csv");
  try {
    dem::ShearTest(bad).Run();
    FAIL() << "ran a packing outside the box";
  } catch (const dem::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("outside.csv"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("outside the box"), std::string::npos) << e.what();
  }
  // A file that is not a packing.
  {
    std::ofstream f(dir.file("junk.csv"));
    f << "x,y\n1,2\n";
  }
  bad.packing.from = dir.file("junk.csv");
  try {
    dem::ShearTest(bad).Run();
    FAIL() << "ran a file that is not a packing";
  } catch (const dem::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("junk.csv"), std::string::npos) << e.what();
  }
}

// A quaternion turning by `deg` about the unit axis `n`.
dem::Quat Turn(const dem::Vec3& n, double deg) {
  const double h = 0.5 * deg * 3.14159265358979323846 / 180.0;
  return {std::cos(h), n[0] * std::sin(h), n[1] * std::sin(h), n[2] * std::sin(h)};
}

dem::Quat Compose(const dem::Quat& a, const dem::Quat& b) {  // a after b
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
          a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
          a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}

TEST(Grains, TracksTheClumpsOfAnIncrementAndMeasuresHowFarTheirAxesTurn) {
  // Clumps 1.2 mm wide on a jittered lattice in a 20 x 15 x 14 mm box; between the scans the lower half
  // moves 0.3 mm along x, the band between 6 and 8 mm a share of it, and every clump's axis turns by
  // an angle that grows towards the shear plane (7.1 mm), about an axis at right angles to it.
  std::mt19937_64 rng(17);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  dem::FieldFrame frame;
  frame.x_mm = {1.0, 19.0};
  frame.y_mm = {1.0, 14.0};
  for (double z = 0.0; z <= 14.4 + 1e-9; z += 0.6) frame.z_edges_mm.push_back(z);
  frame.wall_strip_mm = 1.2;
  const double plane = 7.1, step = 0.3;
  std::vector<dem::ParticleState> first, second;
  std::map<int, std::pair<double, int>> truth;  // bin -> sum of angles, count (in the shear area)
  for (double x = 0.7; x < 20.0; x += 1.25) {
    for (double y = 0.7; y < 15.0; y += 1.25) {
      for (double z = 0.7; z < 14.0; z += 1.25) {
        dem::ParticleState a;
        a.clump = static_cast<int>(first.size());
        a.position_mm = {x + 0.05 * normal(rng), y + 0.05 * normal(rng), z + 0.05 * normal(rng)};
        a.orientation = dem::Normalised({normal(rng), normal(rng), normal(rng), normal(rng)});
        a.radius_mm = 0.6;
        a.half_length_mm = 0.4;
        dem::ParticleState b = a;
        const double zz = a.position_mm[2];
        const double share = zz < 6.0 ? 1.0 : zz > 8.0 ? 0.0 : (8.0 - zz) / 2.0;
        b.position_mm[0] += step * share + 0.02 * normal(rng);
        b.position_mm[2] += 0.02 * (1.0 - share);
        const double deg = 1.0 + 6.0 * std::exp(-std::abs(zz - plane)) + uniform(rng);
        const dem::Vec3 u = dem::Rotate(a.orientation, {1.0, 0.0, 0.0});
        dem::Vec3 n = {u[1], -u[0], 0.0};  // at right angles to the axis
        const double len = std::sqrt(n[0] * n[0] + n[1] * n[1]);
        if (len < 1e-3) continue;
        n = {n[0] / len, n[1] / len, 0.0};
        b.orientation = Compose(Turn(n, deg), a.orientation);
        first.push_back(a);
        second.push_back(b);
        const dem::Vec3& p = a.position_mm;
        if (p[0] >= 1.0 && p[0] <= 19.0 && p[1] >= 1.0 && p[1] <= 14.0) {
          const int bin = static_cast<int>(std::floor(p[2] / 1.2));
          truth[bin].first += deg;
          truth[bin].second += 1;
        }
      }
    }
  }
  // The second scan lists its clumps in another order, and a tenth of them are not found in it.
  std::vector<dem::ParticleState> shown;
  for (std::size_t k = 0; k < second.size(); ++k) {
    if (k % 10 != 3) shown.push_back(second[(k * 7919) % second.size()]);
  }
  const dem::GrainTracking t = dem::GrainRotations(first, shown, step, plane, 1.2, frame, "A-B");
  // Every clump that is shown is paired, and only with itself: the bins' means are the true ones over
  // the clumps paired.
  EXPECT_EQ(t.paired, static_cast<int64_t>(shown.size()));
  ASSERT_GE(t.observables.size(), 10u);
  for (const dem::Observable& o : t.observables) {
    const int bin = static_cast<int>(std::floor(o.at / 1.2));
    ASSERT_TRUE(truth.count(bin)) << o.region;
    const double mean = truth[bin].first / truth[bin].second;
    EXPECT_EQ(o.name, "grain_rotation");
    EXPECT_EQ(o.increment, "A-B");
    EXPECT_EQ(o.unit, "deg");
    // A tenth left out moves a bin's mean by the spread of the angles (at most 1 degree) over ten.
    EXPECT_NEAR(o.value, mean, 0.15) << o.region;
    // The standard error of about a hundred clumps' angles spread over a degree: a few hundredths.
    EXPECT_GT(o.sigma, 0.01) << o.region;
    EXPECT_LT(o.sigma, 0.1) << o.region;
  }
}

}  // namespace
