// Observables of the explain loop: load curves (reading, interpolation, peak, pause drops), field
// observables of a manufactured shear band, and the misfit's ranking.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "dem/observables.hpp"
#include "dic/strain.hpp"
#include "test_support.hpp"

namespace {

const dem::Observable* Find(const std::vector<dem::Observable>& obs, const std::string& name, const std::string& region = "") {
  for (const auto& o : obs) {
    if (o.name == name && (region.empty() || o.region == region)) return &o;
  }
  return nullptr;
}

TEST(Observables, ReadsALoadCurveAndRefusesBadOnesNamingTheLine) {
  ctdic_test::TempDir tmp;
  // As ct-dic simulate writes it (more columns than needed).
  std::ofstream(tmp.file("c.csv")) << "time_s,shear_disp_mm,shear_stress_kpa,normal_stress_kpa,vertical_disp_mm,paused\n"
                                      "0,0,0,100,0,0\n0.1,0.1,20,100,0.01,0\n0.2,0.2,35,100,0.02,1\n0.3,0.2,30,100,0.02,1\n"
                                      "0.4,0.3,40,100,0.03,0\n";
  const dem::LoadCurve c = dem::ReadLoadCurve(tmp.file("c.csv"));
  ASSERT_EQ(c.shear_mm.size(), 5u);
  EXPECT_EQ(c.paused[2], 1);
  EXPECT_DOUBLE_EQ(c.stress_kpa[4], 40.0);
  // A load frame's own names.
  std::ofstream(tmp.file("d.csv")) << "shear_displacement_mm,shear_stress_kpa,vertical_displacement_mm\n0,0,0\n1,50,0.1\n2,60,0.2\n";
  EXPECT_EQ(dem::ReadLoadCurve(tmp.file("d.csv")).shear_mm.size(), 3u);
  std::ofstream(tmp.file("back.csv")) << "shear_disp_mm,shear_stress_kpa,vertical_disp_mm\n0,0,0\n1,50,0.1\n0.5,60,0.2\n";
  try {
    dem::ReadLoadCurve(tmp.file("back.csv"));
    FAIL() << "accepted a displacement that goes back";
  } catch (const dem::ObservableError& e) {
    EXPECT_NE(std::string(e.what()).find("back.csv: line 4"), std::string::npos) << e.what();
  }
  std::ofstream(tmp.file("nan.csv")) << "shear_disp_mm,shear_stress_kpa,vertical_disp_mm\n0,0,0\n1,nan,0.1\n2,60,0.2\n";
  EXPECT_THROW(dem::ReadLoadCurve(tmp.file("nan.csv")), dem::ObservableError);
  std::ofstream(tmp.file("cols.csv")) << "shear_disp_mm,stress\n0,0\n1,2\n2,3\n";
  EXPECT_THROW(dem::ReadLoadCurve(tmp.file("cols.csv")), dem::ObservableError);
  EXPECT_THROW(dem::ReadLoadCurve(tmp.file("none.csv")), dem::ObservableError);
}

TEST(Observables, CurveGivesValuesPeakAndPauseDrops) {
  // tau = 100 s / (0.5 + s) ... rising to a peak of 80 kPa at 2 mm, then softening; a pause at 1 mm drops 6 kPa.
  dem::LoadCurve c;
  for (int k = 0; k <= 100; ++k) {
    const double s = 0.04 * k;
    const double tau = 80.0 * std::exp(-std::pow((s - 2.0) / 1.5, 2));
    c.shear_mm.push_back(s);
    c.stress_kpa.push_back(tau);
    c.vertical_mm.push_back(0.1 * s);
    c.paused.push_back(0);
    if (k == 25) {
      for (double drop : {2.0, 4.0, 6.0}) {
        c.shear_mm.push_back(s);
        c.stress_kpa.push_back(tau - drop);
        c.vertical_mm.push_back(0.1 * s);
        c.paused.push_back(1);
      }
    }
  }
  const auto obs = dem::CurveObservables(c, {0.5, 1.5, 3.0});
  const auto* t = Find(obs, "shear_stress", "at 1.50 mm");
  ASSERT_NE(t, nullptr);
  EXPECT_NEAR(t->value, 80.0 * std::exp(-std::pow(0.5 / 1.5, 2)), 0.3);
  EXPECT_NEAR(Find(obs, "vertical_displacement", "at 3.00 mm")->value, 0.3, 1e-9);
  EXPECT_NEAR(Find(obs, "peak_stress")->value, 80.0, 0.5);
  EXPECT_NEAR(Find(obs, "peak_at")->value, 2.0, 0.05);
  const auto* drop = Find(obs, "pause_drop");
  ASSERT_NE(drop, nullptr);
  // The first paused sample (-2) to the last (-6), as a share of the first.
  const double start = 80.0 * std::exp(-std::pow((1.0 - 2.0) / 1.5, 2)) - 2.0;
  EXPECT_NEAR(drop->value, 100.0 * 4.0 / start, 1e-9);
  EXPECT_EQ(drop->unit, "%");
  // The secant stiffness over the first 2.5, 5 and 10 % of the last point (3 mm): 0.075, 0.15, 0.3 mm.
  const auto curve = [](double s) { return 80.0 * std::exp(-std::pow((s - 2.0) / 1.5, 2)); };
  int stiffness = 0;
  for (const auto& o : obs) {
    if (o.name != "pre_peak_stiffness") continue;
    ++stiffness;
    const double exact = (curve(o.at) - curve(0.0)) / o.at;
    EXPECT_NEAR(o.value, exact, 0.01 * exact) << o.region;
    EXPECT_EQ(o.unit, "kPa/mm");
    // Two samples' noise over the displacement: the curve's noise is at least 0.5 % of its peak.
    EXPECT_GE(o.sigma, std::sqrt(2.0) * 0.005 * 80.0 / o.at * 0.99) << o.region;
  }
  EXPECT_EQ(stiffness, 3);
  EXPECT_NE(Find(obs, "pre_peak_stiffness", "to 0.30 mm"), nullptr);
  for (const auto& o : obs) EXPECT_GT(o.sigma, 0.0) << o.name;
}

TEST(Observables, FieldOfAManufacturedBandGivesItsCentreContrastAndAsymmetry) {
  // Grid of 21 x 11 x 31 points every 5 voxels of 0.1 mm; the lower half moves +x, a band 1.5 mm thick
  // (tanh profile) at z = 7.5 mm; near the y walls the soil lags by 0.2 voxel; the volumetric strain
  // grows along x (du_z/dz = a (x - 5 mm)).
  const double band = 7.5, a = 0.004;
  const auto u = [&](const std::array<double, 3>& p) {
    const double x = 0.1 * p[0], y = 0.1 * p[1], z = 0.1 * p[2];
    double ux = 5.0 * 0.5 * (1.0 - std::tanh((z - band) / 0.75));
    if (y < 1.0 || y > 4.0) ux -= 0.2;
    const double uz = a * (x - 5.0) * (z - band) / 0.1;
    return std::array<double, 3>{ux, 0.0, uz};
  };
  const dic::DisplacementField field = ctdic_test::GridField({21, 11, 31}, {0, 0, 0}, 5, u);
  const dic::StrainField strain = dic::ComputeStrain(field, {0.1, 0.1, 0.1});
  dem::FieldFrame frame;
  frame.voxel_mm = {0.1, 0.1, 0.1};
  frame.x_mm = {0.0, 10.0};
  frame.y_mm = {0.0, 5.0};
  for (double z = 0.0; z <= 15.01; z += 0.5) frame.z_edges_mm.push_back(z);
  frame.wall_strip_mm = 0.8;
  const auto obs = dem::FieldObservables(field, strain, frame, "B-C");
  const auto* centre = Find(obs, "band_centre");
  ASSERT_NE(centre, nullptr);
  EXPECT_NEAR(centre->value, band, 0.3);
  EXPECT_EQ(centre->increment, "B-C");
  const auto* thickness = Find(obs, "band_thickness");
  ASSERT_NE(thickness, nullptr);
  // |gamma| >= half its peak where tanh' >= 1/2: |z - band| <= 0.75 atanh(sqrt(1/2)) = 0.66 mm.
  EXPECT_NEAR(thickness->value, 1.32, 0.6);
  const auto* wall = Find(obs, "wall_contrast");
  ASSERT_NE(wall, nullptr);
  EXPECT_NEAR(wall->value, -0.2, 0.02);
  const auto* asym = Find(obs, "asymmetry");
  ASSERT_NE(asym, nullptr);
  // Right third (x = 7.0 ... 10.0 mm) minus left third (0 ... 3.0 mm): a times the difference of their mean x.
  EXPECT_NEAR(asym->value, a * (8.5 - 1.5), 0.03 * a * 7.0);
  for (const auto& o : obs) EXPECT_GT(o.sigma, 0.0) << o.name << " " << o.region;
}

TEST(Observables, MisfitIsZeroForTheSameAndRanksWhatDiffers) {
  std::vector<dem::Observable> rec = {
      {"shear_stress", "at 1.00 mm", "", "kPa", 1.0, 50.0, 1.0},
      {"vertical_displacement", "at 1.00 mm", "", "mm", 1.0, 0.1, 0.01},
      {"band_centre", "global", "A-B", "mm", 7.0, 7.0, 0.25},
      {"band_thickness", "global", "A-B", "mm", 7.0, 2.0, 0.5},
      {"gamma_xz", "z 6.75-7.25 mm", "A-B", "", 7.0, 0.05, 0.001},
      {"gamma_xz", "z 9.75-10.25 mm", "A-B", "", 10.0, 0.0, 0.001},
  };
  const dem::Misfit same = dem::CompareObservables(rec, rec);
  EXPECT_EQ(same.chi2, 0.0);
  EXPECT_EQ(same.unmatched, 0);
  std::vector<dem::Observable> sim = rec;
  sim[1].value = 0.13;     // 3 sigma in the vertical displacement
  sim[5].value = 0.004;    // 4 sigma above the band
  sim.push_back({"asymmetry", "right - left", "A-B", "", 0.0, 0.0, 1.0});  // only the simulation has it
  const dem::Misfit m = dem::CompareObservables(rec, sim);
  // Five names weigh the same: a name's single observable 1/5, each of the two gamma_xz bins 1/10.
  EXPECT_NEAR(m.chi2, 9.0 / 5.0 + 16.0 / 10.0, 1e-9);
  EXPECT_EQ(m.unmatched, 1);
  const auto ranked = dem::RankMisfit(m);
  ASSERT_GE(ranked.size(), 2u);
  EXPECT_EQ(ranked[0].name, "vertical_displacement");
  EXPECT_NEAR(ranked[0].share, 1.8 / 3.4, 1e-9);
  EXPECT_NEAR(ranked[0].worst_z, 3.0, 1e-9);
  EXPECT_EQ(ranked[1].name, "gamma_xz");
  EXPECT_EQ(ranked[1].region, "above the band");
  EXPECT_NEAR(ranked[1].share, 1.6 / 3.4, 1e-9);
}

}  // namespace
