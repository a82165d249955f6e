// ct-dic series: increments and cumulative pairs of a scan series, resumable, with an overview.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "dem/phantom.hpp"
#include "dic/field_io.hpp"
#include "dic/volume_io.hpp"
#include "test_support.hpp"

namespace {

using ctdic_test::RunCtDic;

double MeanUx(const std::string& points_csv) {
  const dic::DisplacementField f = dic::ReadPointsCsv(points_csv);
  double sum = 0;
  int n = 0;
  for (const auto& p : f.points) {
    if (p.status != dic::PointStatus::kConverged) continue;
    sum += p.displacement[0];
    ++n;
  }
  return n > 0 ? sum / n : NAN;
}

TEST(CtDicSeries, GivesIncrementsAndCumulativePairsAndResumes) {
  ctdic_test::TempDir tmp;
  dem::PhantomOptions o;
  o.dims = {64, 64, 64};
  o.noise_sigma = 2.0;
  const auto grains = dem::PlaceGrains(o);
  const double shift[4] = {0.0, 0.5, 1.2, 2.0};  // voxels along x at scans A..D
  dic::SaveOptions save;
  save.sample_type = dic::SampleType::kUInt8;
  std::ofstream exp(tmp.file("experiment.toml"));
  exp << "[experiment]\nname = \"test\"\nspacing_mm = [0.1, 0.1, 0.1]\n";
  for (int k = 0; k < 4; ++k) {
    const double s = shift[k];
    dic::Volume v = dem::RenderPhantom(
        grains, o, [s](const std::array<double, 3>&) { return std::array<double, 3>{s, 0, 0}; }, k);
    const std::string name(1, static_cast<char>('A' + k));
    dic::SaveVolume(v, tmp.file(name + ".tif"), save);
    exp << "\n[[scan]]\nname = \"" << name << "\"\npath = \"" << name << ".tif\"\nshear_displacement_mm = "
        << 0.1 * s << "\n";
  }
  exp.close();
  const std::string out = tmp.file("out");
  const auto r = RunCtDic("series --experiment '" + tmp.file("experiment.toml") + "' -o '" + out + "' --step 8");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NEAR(MeanUx(out + "/increments/A-B/points.csv"), 0.5, 0.01);
  EXPECT_NEAR(MeanUx(out + "/increments/B-C/points.csv"), 0.7, 0.01);
  EXPECT_NEAR(MeanUx(out + "/increments/C-D/points.csv"), 0.8, 0.01);
  EXPECT_NEAR(MeanUx(out + "/cumulative/A-B/points.csv"), 0.5, 0.01);
  EXPECT_NEAR(MeanUx(out + "/cumulative/A-D/points.csv"), 2.0, 0.01);
  EXPECT_TRUE(std::filesystem::exists(out + "/overview.png"));
  EXPECT_TRUE(std::filesystem::exists(out + "/overview.svg"));
  // The overview's rows are drawn again with shared colour ranges.
  EXPECT_TRUE(std::filesystem::exists(out + "/overview/A-B/maps/shear.png"));
  EXPECT_TRUE(std::filesystem::exists(out + "/overview/C-D/maps/volumetric.png"));
  EXPECT_TRUE(std::filesystem::exists(out + "/series.json"));
  // A second run keeps what is done.
  const auto again = RunCtDic("series --experiment '" + tmp.file("experiment.toml") + "' -o '" + out + "' --step 8");
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.err.find("already done, kept"), std::string::npos) << again.err;
  EXPECT_EQ(again.err.find("correlated "), std::string::npos) << again.err;
}

TEST(CtDicSeries, RefusesABadExperimentFile) {
  ctdic_test::TempDir tmp;
  std::ofstream(tmp.file("bad.toml")) << "[[scan]]\npath = \"A.tif\"\ncolour = 3\n";
  const auto r = RunCtDic("series --experiment '" + tmp.file("bad.toml") + "' -o '" + tmp.file("o") + "'");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unknown key 'colour'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("allowed: name, path, shear_displacement_mm"), std::string::npos) << r.err;
  const auto one = RunCtDic("series '" + tmp.file("bad.toml") + "' -o '" + tmp.file("o") + "'");
  EXPECT_EQ(one.exit_code, 2);
  EXPECT_NE(one.err.find("at least two scans"), std::string::npos) << one.err;
}

}  // namespace
