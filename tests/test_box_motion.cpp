// Box motion on a manufactured shear-box scene: the aluminium walls of two halves, the lower half
// (walls and soil) moved and slightly rotated, the upper half drifting sideways, a shear band between
// them that dilates and in which the grains turn with the shear, and a brightness drift.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include "dem/phantom.hpp"
#include "dic/box_motion.hpp"
#include "dic/correlation.hpp"
#include "dic/field_io.hpp"
#include "dic/strain.hpp"
#include "dic/volume_io.hpp"
#include "foreign_scenes.hpp"
#include "test_support.hpp"

namespace {

constexpr double kPlane = 63.5;     // voxels
constexpr double kBandHalf = 12.0;  // half thickness of the band (voxels)

dic::RigidMotion LowerTruth() {
  dic::RigidMotion m;
  m.translation = {6.3, 0.2, -0.4};
  m.rotation = {0.0, 0.0, 0.002};  // rad about z
  m.centre = {55.5, 47.5, 63.5};
  return m;
}
// The upper box drifts sideways, and vertically with the lower box: the halves of a shear box do not
// move apart.
dic::RigidMotion UpperTruth() {
  dic::RigidMotion m;
  m.translation = {-0.3, 0.15, -0.4};
  m.centre = {55.5, 47.5, 63.5};
  return m;
}

// The band dilates: the soil above it rises this far in its box (voxels).
constexpr double kDilation = 0.45;

// Lower box motion below the band, upper above, linear across it, and the band's dilation lifting the
// soil above it.
std::array<double, 3> Truth(const std::array<double, 3>& x) {
  const std::array<double, 3> lo = LowerTruth().At(x);
  const std::array<double, 3> up = UpperTruth().At(x);
  const double f = std::clamp((x[2] - (kPlane - kBandHalf)) / (2 * kBandHalf), 0.0, 1.0);
  return {lo[0] + f * (up[0] - lo[0]), lo[1] + f * (up[1] - lo[1]), lo[2] + f * (up[2] - lo[2] + kDilation)};
}

// The soil's motion relative to its box, far from the band.
std::array<double, 3> RelativeTruth(const std::array<double, 3>& x) {
  return {0.0, 0.0, x[2] > kPlane ? kDilation : 0.0};
}

// Grains turn with the material: the lower box's rotation below the band, the shear's spin
// (half the shear rate, about y) inside it.
std::array<double, 3> TruthRotation(const std::array<double, 3>& x) {
  const double f = std::clamp((x[2] - (kPlane - kBandHalf)) / (2 * kBandHalf), 0.0, 1.0);
  std::array<double, 3> w{};
  for (int a = 0; a < 3; ++a) w[a] = (1 - f) * LowerTruth().rotation[a] + f * UpperTruth().rotation[a];
  // In the band du/dz is the slip over its thickness and dw/dx is zero: spin (du/dz - dw/dx) / 2.
  if (f > 0.0 && f < 1.0) w[1] += 0.5 * (UpperTruth().translation[0] - LowerTruth().translation[0]) / (2 * kBandHalf);
  return w;
}

struct ShearBoxScene {
  dem::PhantomOptions options;
  std::vector<dem::PhantomGrain> grains;
  dic::Volume reference;
  dic::Volume deformed;
};

ShearBoxScene MakeScene(dic::Dims dims, uint64_t seed, bool walls) {
  ShearBoxScene s;
  s.options.dims = dims;
  s.options.noise_sigma = 2.5;
  s.options.seed = seed;
  if (walls) {
    s.options.box.enabled = true;
    s.options.box.shear_plane_z = kPlane;
    s.options.solid_fraction = 0.5;
  }
  s.grains = dem::PlaceGrains(s.options);
  dem::PhantomScene still;
  still.lower_box.centre = still.upper_box.centre = LowerTruth().centre;
  s.reference = dem::RenderPhantom(s.grains, s.options, still, 0);
  dem::PhantomScene moved;
  moved.displacement = Truth;
  moved.rotation = TruthRotation;
  moved.lower_box = {LowerTruth().translation, LowerTruth().rotation, LowerTruth().centre};
  moved.upper_box = {UpperTruth().translation, UpperTruth().rotation, UpperTruth().centre};
  s.deformed = dem::RenderPhantom(s.grains, s.options, moved, 1);
  for (int64_t i = 0; i < s.deformed.voxel_count(); ++i) {
    s.deformed.data()[i] = 0.9f * s.deformed.data()[i] + 6.0f;  // brightness drift
  }
  return s;
}

TEST(BoxMotion, RegistersTheWallsAndRecoversTheRelativeFieldAndTheBand) {
  const ShearBoxScene scene = MakeScene({112, 96, 128}, 17, true);
  const dic::Volume& ref = scene.reference;
  const dic::Volume& def = scene.deformed;
  const dem::PhantomOptions& o = scene.options;

  dic::BoxMotionOptions box_options;
  dic::CoarseBoxMotion coarse = dic::EstimateCoarseBoxMotion(ref, def, box_options);
  EXPECT_EQ(coarse.plane_source, "detected");
  EXPECT_NEAR(coarse.shear_plane_z, kPlane, 8.0);
  std::string why;
  const std::optional<dic::WallMotion> walls = dic::RegisterBoxWalls(ref, def, coarse, &why);
  ASSERT_TRUE(walls) << why;
  ASSERT_TRUE(walls->gap_z);
  EXPECT_NEAR(*walls->gap_z, kPlane, 0.25);
  EXPECT_NEAR(walls->gap_width, o.box.gap, 0.5);
  EXPECT_EQ(walls->note, "");
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(walls->lower.At(walls->lower.centre)[a], LowerTruth().At(walls->lower.centre)[a], 0.05) << a;
    EXPECT_NEAR(walls->upper.At(walls->upper.centre)[a], UpperTruth().At(walls->upper.centre)[a], 0.05) << a;
  }
  EXPECT_NEAR(walls->lower.rotation[2], 0.002, 3e-4);
  EXPECT_GT(walls->lower_correlation, 0.95);
  coarse.shear_plane_z = *walls->gap_z;

  dic::CorrelationOptions options;
  options.step = 8;
  options.two_box_guess =
      dic::CorrelationOptions::TwoBoxGuess{coarse.shear_plane_z, walls->lower.translation, walls->upper.translation};
  options.excluded_columns = &walls->wall_columns;
  const dic::DisplacementField field = dic::Correlate(ref, def, options);
  const dic::BoxMotion boxes = dic::FitBoxMotion(field, coarse, 2.0 * 15, walls);
  EXPECT_EQ(boxes.method, "box walls (masked rigid registration)");
  // The soil's own fit agrees with the walls' (the soil moves with its box away from the band), but for
  // the dilation that lifts the soil above the band.
  for (int a = 0; a < 3; ++a) {
    const std::array<double, 3>& c = boxes.soil_upper.centre;
    EXPECT_NEAR(boxes.soil_lower.At(boxes.soil_lower.centre)[a], LowerTruth().At(boxes.soil_lower.centre)[a], 0.05) << a;
    EXPECT_NEAR(boxes.soil_upper.At(c)[a], UpperTruth().At(c)[a] + RelativeTruth(c)[a], 0.05) << a;
  }
  // The relative field away from the band: the dilation above it, nothing below.
  double sum2 = 0;
  int64_t n = 0;
  int64_t converged = 0;
  int64_t candidates = 0;
  for (const auto& p : field.points) {
    if (p.status == dic::PointStatus::kOutOfBounds || p.status == dic::PointStatus::kOutsideSpecimen) continue;
    ++candidates;
    if (p.status != dic::PointStatus::kConverged) continue;
    ++converged;
    // Away from the band: no subset (half 7) holds a grain (radius up to 12.5) whose centre is in it.
    if (std::abs(p.position[2] - kPlane) < kBandHalf + 7 + o.radius_max) continue;
    EXPECT_NE(dic::BoxOf(p, boxes.shear_plane_z), dic::Box::kNone);
    const std::array<double, 3> rel = dic::RelativeDisplacement(p, boxes);
    const std::array<double, 3> truth = RelativeTruth(p.position);
    for (int a = 0; a < 3; ++a) sum2 += (rel[a] - truth[a]) * (rel[a] - truth[a]);
    ++n;

  }
  const double rms = std::sqrt(sum2 / static_cast<double>(n));
  EXPECT_LT(rms, 0.1);
  EXPECT_GT(static_cast<double>(converged) / static_cast<double>(candidates), 0.9);
  // Across the band: the shear strain integrated over z is the slip, the volumetric strain the dilation
  // (means over each horizontal layer of points, trapezoidal integration in voxels).
  const dic::StrainField strain = dic::ComputeStrain(field, {1, 1, 1});
  std::vector<double> gamma_profile;
  std::vector<double> vol_profile;
  const auto cavity_x = o.box.CavityX(o.dims);
  const auto cavity_y = o.box.CavityY(o.dims);
  for (int64_t k = 0; k < field.grid[2]; ++k) {
    std::vector<double> g;
    std::vector<double> v;
    for (int64_t j = 0; j < field.grid[1]; ++j) {
      for (int64_t i = 0; i < field.grid[0]; ++i) {
        const dic::StrainPoint& sp = strain.at(i, j, k);
        if (!sp.valid) continue;
        // The lower walls sweep 6.3 voxels into the soil of the band's lower half, where the scene's
        // soil moves less than its box: subsets within reach of that keep out of the profile.
        if (sp.position[0] < cavity_x[0] + 16 || sp.position[0] > cavity_x[1] - 16 ||
            sp.position[1] < cavity_y[0] + 16 || sp.position[1] > cavity_y[1] - 16) {
          continue;
        }
        g.push_back(sp.gamma_xz);
        v.push_back(sp.volumetric);
      }
    }
    ASSERT_GT(g.size(), 10u) << k;
    double gs = 0;
    double vs = 0;
    for (std::size_t q = 0; q < g.size(); ++q) {
      gs += g[q];
      vs += v[q];
    }
    gamma_profile.push_back(gs / static_cast<double>(g.size()));
    vol_profile.push_back(vs / static_cast<double>(v.size()));
  }
  double slip = 0;
  double dilation = 0;
  for (std::size_t k = 0; k + 1 < gamma_profile.size(); ++k) {
    slip += 0.5 * (gamma_profile[k] + gamma_profile[k + 1]) * field.step;
    dilation += 0.5 * (vol_profile[k] + vol_profile[k + 1]) * field.step;
  }
  const double true_slip = UpperTruth().translation[0] - LowerTruth().translation[0];      // -6.6 voxels
  const double true_dilation = kDilation;
  EXPECT_NEAR(slip / true_slip, 1.0, 0.05);
  EXPECT_NEAR(dilation / true_dilation, 1.0, 0.15);
  // The band centre: where the integrated shear strain reaches half the slip (the median of the
  // shear across the layers), interpolated linearly between layers.
  double centre = std::nan("");
  double running = 0;
  for (std::size_t k = 0; k + 1 < gamma_profile.size(); ++k) {
    const double piece = 0.5 * (gamma_profile[k] + gamma_profile[k + 1]) * field.step;
    if (std::abs(running + piece) >= 0.5 * std::abs(slip) && std::isnan(centre)) {
      const double f = (0.5 * std::abs(slip) - std::abs(running)) / std::abs(piece);
      centre = static_cast<double>(field.origin[2]) + (static_cast<double>(k) + f) * field.step;
    }
    running += piece;
  }
  EXPECT_NEAR(centre, kPlane, 1.0);
}

TEST(BoxMotion, OneSlabThatPhaseCorrelationGetsWrongMovesNeitherThePlaneNorTheBox) {
  // The deformed scan's bottom slab (of eight) replaced by the reference's shifted 30 and 20 voxels
  // along x and y: its phase correlation finds that, the other slabs the boxes' motion. (On a 20 x 15 mm
  // simulated box the floor's slab did this, and the plane was found there, at z = 32 of 204.)
  ShearBoxScene scene = MakeScene({112, 96, 128}, 17, true);
  dic::Volume& def = scene.deformed;
  const dic::Volume& ref = scene.reference;
  for (int64_t z = 0; z < 16; ++z) {
    for (int64_t y = 0; y < def.ny(); ++y) {
      for (int64_t x = 0; x < def.nx(); ++x) def(x, y, z) = ref((x + 30) % def.nx(), (y + 20) % def.ny(), z);
    }
  }
  const dic::CoarseBoxMotion coarse = dic::EstimateCoarseBoxMotion(ref, def, {});
  EXPECT_EQ(coarse.plane_source, "detected");
  EXPECT_NEAR(coarse.shear_plane_z, kPlane, 8.0);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(coarse.lower[a], LowerTruth().translation[a], 1.0) << a;
    EXPECT_NEAR(coarse.upper[a], UpperTruth().translation[a], 1.0) << a;
  }
  // (The walls' registration starts from these; from the wrong slab's, it did not hold.)
}

TEST(BoxMotion, WithoutWallsFallsBackToTheSoilAndSaysSo) {
  const ShearBoxScene scene = MakeScene({96, 80, 128}, 29, false);
  const dic::CoarseBoxMotion coarse = dic::EstimateCoarseBoxMotion(scene.reference, scene.deformed, {});
  std::string why;
  EXPECT_FALSE(dic::RegisterBoxWalls(scene.reference, scene.deformed, coarse, &why));
  EXPECT_NE(why.find("no walls found"), std::string::npos) << why;
  dic::CorrelationOptions options;
  options.step = 8;
  options.two_box_guess = dic::CorrelationOptions::TwoBoxGuess{coarse.shear_plane_z, coarse.lower, coarse.upper};
  const dic::DisplacementField field = dic::Correlate(scene.reference, scene.deformed, options);
  const dic::BoxMotion boxes = dic::FitBoxMotion(field, coarse, 2.0 * 15, std::nullopt, why);
  EXPECT_EQ(boxes.method, "soil far from the shear plane (" + why + ")");
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(boxes.lower.At(boxes.lower.centre)[a], LowerTruth().At(boxes.lower.centre)[a], 0.05) << a;
    EXPECT_NEAR(boxes.upper.At(boxes.upper.centre)[a], UpperTruth().At(boxes.upper.centre)[a], 0.05) << a;
  }
  EXPECT_NEAR(boxes.lower.rotation[2], 0.002, 5e-4);
}

TEST(BoxMotion, CorrelateReportsBothBoxesAndRelativeDisplacements) {
  ctdic_test::TempDir tmp;
  const ShearBoxScene scene = MakeScene({96, 80, 128}, 23, true);
  dic::SaveOptions save;
  save.sample_type = dic::SampleType::kUInt8;
  dic::SaveVolume(scene.reference, tmp.file("a.tif"), save);
  dic::SaveVolume(scene.deformed, tmp.file("b.tif"), save);
  const auto r = ctdic_test::RunCtDic("correlate '" + tmp.file("a.tif") + "' '" + tmp.file("b.tif") + "' -o '" +
                                      tmp.file("out") + "' --step 8");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("shear plane z = "), std::string::npos) << r.err;
  std::ifstream in(tmp.file("out/summary.json"));
  const nlohmann::json j = nlohmann::json::parse(in);
  const auto& box = j.at("box_motion");
  EXPECT_EQ(box.at("shear_plane_source"), "gap between the box walls");
  EXPECT_EQ(box.at("method"), "box walls (masked rigid registration)");
  EXPECT_GT(box.at("walls").at("lower_zncc").get<double>(), 0.95);
  EXPECT_NEAR(box.at("shear_plane_z_voxels").get<double>(), kPlane, 0.25);
  const auto lower = box.at("lower").at("translation_voxels").get<std::array<double, 3>>();
  const auto lower_centre = box.at("lower").at("centre_voxels").get<std::array<double, 3>>();
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(lower[a], LowerTruth().At(lower_centre)[a], 0.05) << a;
  const dic::DisplacementField field = dic::ReadPointsCsv(tmp.file("out/points.csv"));
  EXPECT_GT(field.points.size(), 100u);
  std::ifstream csv(tmp.file("out/points.csv"));
  std::string header;
  std::getline(csv, header);
  EXPECT_NE(header.find(",rel_ux,rel_uy,rel_uz,rel_ux_mm,rel_uy_mm,rel_uz_mm,box"), std::string::npos);
}

TEST(BoxMotion, SaysSoWhenThereIsNoShear) {
  dem::PhantomOptions o;
  o.dims = {64, 64, 64};
  const auto grains = dem::PlaceGrains(o);
  const dic::Volume ref = dem::RenderPhantom(grains, o, nullptr, 0);
  const dic::CoarseBoxMotion coarse = dic::EstimateCoarseBoxMotion(ref, ref, {});
  EXPECT_NE(coarse.plane_source.find("no shear"), std::string::npos);
  dic::BoxMotionOptions given;
  given.shear_plane_z = 500.0;
  EXPECT_THROW(dic::EstimateCoarseBoxMotion(ref, ref, given), std::invalid_argument);
}

// Box motion on shear boxes made another way than the phantoms (tests/support/foreign_scenes.hpp):
// plates with machining marks and bolts, soil packed against them, the lower box sliding 14.2 voxels,
// a band that dilates by 1.2 voxels, a brightness drift.

// The correlation of a scene with the box motion found as `ct-dic correlate` finds it.
struct BoxCorrelation {
  dic::CoarseBoxMotion coarse;
  std::optional<dic::WallMotion> walls;
  std::string walls_missing;
  dic::DisplacementField field;
  dic::BoxMotion boxes;
};

BoxCorrelation CorrelateBoxes(const ctdic_test::ShearBoxWallsScene& scene) {
  BoxCorrelation c;
  c.coarse = dic::EstimateCoarseBoxMotion(scene.reference, scene.deformed, {});
  c.walls = dic::RegisterBoxWalls(scene.reference, scene.deformed, c.coarse, &c.walls_missing);
  if (c.walls && c.walls->gap_z) c.coarse.shear_plane_z = *c.walls->gap_z;
  dic::CorrelationOptions options;
  options.step = 8;
  options.two_box_guess = dic::CorrelationOptions::TwoBoxGuess{
      c.coarse.shear_plane_z, c.walls ? c.walls->lower.translation : c.coarse.lower,
      c.walls ? c.walls->upper.translation : c.coarse.upper};
  if (c.walls) options.excluded_columns = &c.walls->wall_columns;
  c.field = dic::Correlate(scene.reference, scene.deformed, options);
  c.boxes = dic::FitBoxMotion(c.field, c.coarse, 2.0 * options.subset, c.walls, c.walls_missing);
  return c;
}

// RMS error of the relative displacement over the converged points whose subset (half 7) keeps clear of
// the band and of the grains it turns (8 voxels), and how many there were.
double RelativeRmsFarFromTheBand(const BoxCorrelation& c, const ctdic_test::ShearBoxWallsScene& scene, int64_t* points) {
  double sum2 = 0.0;
  *points = 0;
  for (const dic::PointResult& p : c.field.points) {
    if (p.status != dic::PointStatus::kConverged) continue;
    if (std::abs(p.position[2] - scene.options.plane_z) < 0.5 * scene.options.band + 7 + 8) continue;
    const std::array<double, 3> rel = dic::RelativeDisplacement(p, c.boxes);
    const std::array<double, 3> truth = scene.RelativeTruth(p.position[2]);
    for (int a = 0; a < 3; ++a) sum2 += (rel[a] - truth[a]) * (rel[a] - truth[a]);
    ++*points;
  }
  return std::sqrt(sum2 / static_cast<double>(std::max<int64_t>(1, *points)));
}

TEST(BoxWalls, FindsPlatesWithMachiningMarksBoltsAndSoilAgainstThem) {
  // The marks (5 grey levels) stand well above the sensor's noise in the quieter scan: a plate must be
  // told from the soil by the soil's spread, not by the air's.
  for (const double noise : {2.0, 0.6}) {
    SCOPED_TRACE(noise);
    ctdic_test::ShearBoxWallsOptions o;
    o.noise_sigma = noise;
    const ctdic_test::ShearBoxWallsScene scene = ctdic_test::MakeShearBoxWalls(o);
    const BoxCorrelation c = CorrelateBoxes(scene);
    ASSERT_TRUE(c.walls) << c.walls_missing;
    EXPECT_EQ(c.boxes.method, "box walls (masked rigid registration)");
    ASSERT_TRUE(c.walls->gap_z);
    EXPECT_NEAR(*c.walls->gap_z, o.plane_z, 0.5);
    for (int a = 0; a < 3; ++a) {
      EXPECT_NEAR(c.walls->lower.At(c.walls->lower.centre)[a], a == 0 ? o.shear : 0.0, 0.05) << a;
      EXPECT_NEAR(c.walls->upper.At(c.walls->upper.centre)[a], 0.0, 0.05) << a;
      EXPECT_NEAR(c.walls->lower.rotation[a], 0.0, 5e-4) << a;
    }
    EXPECT_EQ(c.boxes.upper_sources[2], dic::MotionSource::kWalls);
    int64_t points = 0;
    const double rms = RelativeRmsFarFromTheBand(c, scene, &points);
    EXPECT_GT(points, 300);
    EXPECT_LT(rms, 0.05);
  }
}

TEST(BoxWalls, SaysWhichTestRuledAHalfOut) {
  ctdic_test::ShearBoxWallsOptions o;
  o.walls = false;  // the soil in its cavity, air around it, no plates
  const ctdic_test::ShearBoxWallsScene scene = ctdic_test::MakeShearBoxWalls(o);
  const dic::CoarseBoxMotion coarse = dic::EstimateCoarseBoxMotion(scene.reference, scene.deformed, {});
  std::string why;
  EXPECT_FALSE(dic::RegisterBoxWalls(scene.reference, scene.deformed, coarse, &why));
  EXPECT_EQ(why.rfind("lower box: no walls found: ", 0), 0u) << why;
  // The counts behind each test: columns above air, the steady ones, those in plate-like bands.
  for (const char* part : {"columns above air", "steady along z", "in bands that run across", "need at least"}) {
    EXPECT_NE(why.find(part), std::string::npos) << part << ": " << why;
  }
}

TEST(BoxMotion, WithoutWallsInViewTheDilationStaysInTheSoil) {
  // Seen from inside the box: no walls, and the soil above the band rises as it dilates. The upper box
  // neither rises nor tilts off the lower one; only its sideways motion comes from its soil.
  ctdic_test::ShearBoxWallsOptions o;
  o.window = std::array<int64_t, 4>{40, 108, 22, 78};
  const ctdic_test::ShearBoxWallsScene scene = ctdic_test::MakeShearBoxWalls(o);
  const BoxCorrelation c = CorrelateBoxes(scene);
  EXPECT_FALSE(c.walls);
  EXPECT_EQ(c.boxes.method, "soil far from the shear plane (" + c.walls_missing + ")");
  for (int k = 0; k < dic::kMotionComponents; ++k) {
    EXPECT_EQ(c.boxes.lower_sources[static_cast<std::size_t>(k)], dic::MotionSource::kSoil) << k;
    const bool lateral = k == 0 || k == 1 || k == 5;
    EXPECT_EQ(c.boxes.upper_sources[static_cast<std::size_t>(k)],
              lateral ? dic::MotionSource::kSoil : dic::MotionSource::kLowerBox)
        << k;
  }
  // The soil's own fit above the plane shows the rise; the box does not take it.
  EXPECT_NEAR(c.boxes.soil_upper.translation[2], o.dilation, 0.1);
  EXPECT_NEAR(c.boxes.upper.At(c.boxes.upper.centre)[2], 0.0, 0.05);
  int64_t points = 0;
  const double rms = RelativeRmsFarFromTheBand(c, scene, &points);
  EXPECT_GT(points, 100);
  EXPECT_LT(rms, 0.15);
  // The dilation integral across the band: the volumetric strain of each layer of points (its mean),
  // integrated over z.
  const dic::StrainField strain = dic::ComputeStrain(c.field, {1, 1, 1});
  double dilation = 0.0;
  double previous = std::nan("");
  for (int64_t k = 0; k < c.field.grid[2]; ++k) {
    double sum = 0.0;
    int64_t n = 0;
    for (int64_t j = 0; j < c.field.grid[1]; ++j) {
      for (int64_t i = 0; i < c.field.grid[0]; ++i) {
        const dic::StrainPoint& sp = strain.at(i, j, k);
        if (!sp.valid) continue;
        sum += sp.volumetric;
        ++n;
      }
    }
    ASSERT_GT(n, 5) << k;
    const double layer = sum / static_cast<double>(n);
    if (!std::isnan(previous)) dilation += 0.5 * (previous + layer) * c.field.step;
    previous = layer;
  }
  EXPECT_NEAR(dilation / o.dilation, 1.0, 0.3);
}

TEST(BoxMotion, CorrelateSaysWhatEachBoxComponentCameFrom) {
  ctdic_test::TempDir tmp;
  ctdic_test::ShearBoxWallsOptions o;
  o.window = std::array<int64_t, 4>{40, 108, 22, 78};
  const ctdic_test::ShearBoxWallsScene scene = ctdic_test::MakeShearBoxWalls(o);
  dic::SaveOptions save;
  save.sample_type = dic::SampleType::kFloat32;
  dic::SaveVolume(scene.reference, tmp.file("a.mha"), save);
  dic::SaveVolume(scene.deformed, tmp.file("b.mha"), save);
  const auto r = ctdic_test::RunCtDic("correlate '" + tmp.file("a.mha") + "' '" + tmp.file("b.mha") + "' -o '" +
                                      tmp.file("out") + "' --step 8");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("the upper box's z and tilt are taken as the lower box's"), std::string::npos) << r.err;
  std::ifstream in(tmp.file("out/summary.json"));
  const nlohmann::json j = nlohmann::json::parse(in);
  const auto& from = j.at("box_motion").at("from");
  EXPECT_EQ(from.at("lower").at("translation_z"), "soil");
  EXPECT_EQ(from.at("upper").at("translation_x"), "soil");
  EXPECT_EQ(from.at("upper").at("translation_z"), "lower_box");
  EXPECT_EQ(from.at("upper").at("rotation_y"), "lower_box");
  EXPECT_EQ(from.at("upper").at("rotation_z"), "soil");
}

}  // namespace
