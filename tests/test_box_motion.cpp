// Box motion on a manufactured shear-box scene: the aluminium walls of two halves, the lower half
// (walls and soil) moved and slightly rotated, the upper half drifting, a shear band between them in
// which the grains turn with the shear, and a brightness drift.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <vector>

#include "dem/phantom.hpp"
#include "dic/box_motion.hpp"
#include "dic/correlation.hpp"
#include "dic/field_io.hpp"
#include "dic/strain.hpp"
#include "dic/volume_io.hpp"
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
dic::RigidMotion UpperTruth() {
  dic::RigidMotion m;
  m.translation = {-0.3, 0.15, 0.05};
  m.centre = {55.5, 47.5, 63.5};
  return m;
}

// Lower box motion below the band, upper above, linear across it.
std::array<double, 3> Truth(const std::array<double, 3>& x) {
  const std::array<double, 3> lo = LowerTruth().At(x);
  const std::array<double, 3> up = UpperTruth().At(x);
  const double f = std::clamp((x[2] - (kPlane - kBandHalf)) / (2 * kBandHalf), 0.0, 1.0);
  return {lo[0] + f * (up[0] - lo[0]), lo[1] + f * (up[1] - lo[1]), lo[2] + f * (up[2] - lo[2])};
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
  // The soil's own fit agrees with the walls' (the soil moves with its box away from the band).
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(boxes.soil_lower.At(boxes.soil_lower.centre)[a], LowerTruth().At(boxes.soil_lower.centre)[a], 0.05) << a;
    EXPECT_NEAR(boxes.soil_upper.At(boxes.soil_upper.centre)[a], UpperTruth().At(boxes.soil_upper.centre)[a], 0.05) << a;
  }
  // The relative field away from the band: near zero.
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
    for (double r : rel) sum2 += r * r;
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
  const double true_dilation = UpperTruth().translation[2] - LowerTruth().translation[2];  // +0.45 voxel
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
  std::printf("band: slip %.3f (true %.3f) voxels, dilation %.3f (true %.3f), centre z %.2f (true %.1f)\n", slip,
              true_slip, dilation, true_dilation, centre, kPlane);
  std::printf("box walls: gap %.3f (true %.1f); lower t %.4f %.4f %.4f rot_z %.5f (ZNCC %.4f); upper t %.4f %.4f %.4f; "
              "relative RMS away from the band %.4f voxel over %ld points; %.1f%% of candidates converged\n",
              *walls->gap_z, kPlane, boxes.lower.translation[0], boxes.lower.translation[1],
              boxes.lower.translation[2], boxes.lower.rotation[2], walls->lower_correlation, boxes.upper.translation[0],
              boxes.upper.translation[1], boxes.upper.translation[2], rms, static_cast<long>(n),
              100.0 * static_cast<double>(converged) / static_cast<double>(candidates));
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

}  // namespace
