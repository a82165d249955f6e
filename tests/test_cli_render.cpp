// ct-dic render and ct-dic validate on the bundled DEM series (data_synthetic/shear-series): the rendered
// recording is one that `series` reads, bad input fails cleanly, and the end-to-end validation meets
// its bounds.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>

#include "dem/state_io.hpp"
#include "dic/volume_io.hpp"
#include "test_support.hpp"

namespace {

namespace fs = std::filesystem;
using ctdic_test::RunCtDic;

const std::string kSeries = std::string(CTDIC_SOURCE_DIR) + "/data_synthetic/shear-series";
const std::string kConfig = std::string(CTDIC_SOURCE_DIR) + "/data_synthetic/configs/small-series.toml";

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

TEST(CtDicRender, WritesARecordingThatSeriesReads) {
  ctdic_test::TempDir tmp;
  const std::string rec = tmp.file("rec");
  const auto r = RunCtDic("render '" + kSeries + "/simulation' -o '" + rec + "' --imaging '" + kSeries + "/imaging.toml'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json imaging = ReadJson(rec + "/imaging.json");
  const auto voxel = imaging.at("voxel_mm").get<std::array<double, 3>>();
  EXPECT_DOUBLE_EQ(voxel[0], 0.1);
  EXPECT_DOUBLE_EQ(voxel[2], 0.09);
  const auto origin = imaging.at("origin_mm").get<std::array<double, 3>>();
  const auto dims = imaging.at("dims").get<std::array<int64_t, 3>>();
  for (const char* scan : {"A", "B", "C", "D", "E"}) {
    ASSERT_TRUE(fs::is_directory(rec + "/" + scan)) << scan;
    EXPECT_TRUE(fs::exists(rec + "/truth/" + std::string(scan) + ".particles.csv")) << scan;
  }
  const dic::Volume a = dic::LoadVolume(rec + "/A");
  EXPECT_EQ(a.nx(), dims[0]);
  EXPECT_EQ(a.nz(), dims[2]);
  EXPECT_EQ(a.source_type, dic::SampleType::kUInt8);
  // The field of view frames the apparatus: the box's floor (z = 0) and walls are inside it.
  EXPECT_LT(origin[2], -1.5);
  EXPECT_LT(origin[0], -2.0);
  // The lower box's displacement in the truth is the scan points' shear displacement.
  const nlohmann::json truth = ReadJson(rec + "/truth/truth.json");
  EXPECT_NEAR(truth.at("scans").at(4).at("lower_box_mm").at(0).get<double>(), 0.6, 1e-9);
  // experiment.toml as `series` reads it: a small region, so that the test stays short.
  const auto s = RunCtDic("series --experiment '" + rec + "/experiment.toml' -o '" + tmp.file("series") +
                          "' --roi 60:120,60:70,80:120 --step 8");
  ASSERT_EQ(s.exit_code, 0) << s.err;
  const nlohmann::json series = ReadJson(tmp.file("series") + "/series.json");
  ASSERT_EQ(series.at("scans").size(), 5u);
  EXPECT_NEAR(series.at("scans").at(2).at("shear_displacement_mm").get<double>(), 0.3, 1e-9);
  const nlohmann::json pair = ReadJson(tmp.file("series") + "/increments/A-B/summary.json");
  // The lower box moved 0.15 mm = 1.5 voxels, found from its walls.
  EXPECT_NEAR(pair.at("box_motion").at("lower").at("translation_voxels").at(0).get<double>(), 1.5, 0.05);
  EXPECT_NE(pair.at("box_motion").at("method").get<std::string>().find("walls"), std::string::npos);
}

TEST(CtDicRender, BadInputFailsNamingTheFileAndLeavesNothing) {
  ctdic_test::TempDir tmp;
  // A simulation folder with a scan's states missing.
  const std::string sim = tmp.file("sim");
  fs::copy(kSeries + "/simulation", sim, fs::copy_options::recursive);
  fs::remove(sim + "/states/C.bin");
  const auto r = RunCtDic("render '" + sim + "' -o '" + tmp.file("rec") + "'");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("C.bin"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.file("rec")));
  EXPECT_FALSE(fs::exists(tmp.file("rec.partial")));
  // A truncated states file.
  fs::copy_file(kSeries + "/simulation/states/C.bin", sim + "/states/C.bin");
  fs::resize_file(sim + "/states/C.bin", 1000);
  const auto t = RunCtDic("render '" + sim + "' -o '" + tmp.file("rec") + "'");
  EXPECT_EQ(t.exit_code, 2);
  EXPECT_NE(t.err.find("truncated"), std::string::npos) << t.err;
  // A simulation that did not complete.
  fs::copy_file(kSeries + "/simulation/states/C.bin", sim + "/states/C.bin", fs::copy_options::overwrite_existing);
  nlohmann::json summary = ReadJson(sim + "/summary.json");
  summary["complete"] = false;
  summary["failure"] = "unstable at step 7";
  std::ofstream(sim + "/summary.json") << summary.dump();
  const auto u = RunCtDic("render '" + sim + "' -o '" + tmp.file("rec") + "'");
  EXPECT_EQ(u.exit_code, 2);
  EXPECT_NE(u.err.find("did not complete (unstable at step 7)"), std::string::npos) << u.err;
  // A bad imaging file names the key.
  std::ofstream(tmp.file("imaging.toml")) << "[noise]\nkind = \"speckle\"\n";
  const auto i = RunCtDic("render '" + kSeries + "/simulation' -o '" + tmp.file("rec") + "' --imaging '" +
                          tmp.file("imaging.toml") + "'");
  EXPECT_EQ(i.exit_code, 2);
  EXPECT_NE(i.err.find("noise.kind"), std::string::npos) << i.err;
  EXPECT_FALSE(fs::exists(tmp.file("rec")));
  // An existing output is kept without --force.
  fs::create_directories(tmp.file("kept"));
  const auto k = RunCtDic("render '" + kSeries + "/simulation' -o '" + tmp.file("kept") + "'");
  EXPECT_EQ(k.exit_code, 2);
  EXPECT_NE(k.err.find("--force"), std::string::npos) << k.err;
}

TEST(CtDicValidate, BundledSeriesMeetsItsBounds) {
  // Render the bundled DEM series, correlate A-B ... D-E, compare with the clumps' exact motion.
  ctdic_test::TempDir tmp;
  const std::string out = tmp.file("val");
  const auto r = RunCtDic("validate '" + kConfig + "' --simulation '" + kSeries + "/simulation' --imaging '" + kSeries +
                          "/imaging.toml' -o '" + out + "' --strict");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json v = ReadJson(out + "/validation.json");
  EXPECT_TRUE(v.at("pass").get<bool>());
  ASSERT_EQ(v.at("increments").size(), 4u);
  for (const auto& inc : v.at("increments")) {
    SCOPED_TRACE(inc.at("increment").get<std::string>());
    const auto& outside = inc.at("errors").at("outside_band");
    EXPECT_GT(outside.at("points").get<int>(), 500);
    EXPECT_LT(outside.at("median_voxels").get<double>(), 0.05);
    for (int a = 0; a < 3; ++a) EXPECT_LT(std::abs(outside.at("bias_voxels").at(a).get<double>()), 0.01);
    // Inside the band the grains roll past each other: larger errors, but bounded.
    EXPECT_LT(inc.at("errors").at("inside_band").at("median_voxels").get<double>(), 0.15);
    // The band where the DEM has it (one grid step, 8 voxels), and not at the scan's ends.
    const auto& band = inc.at("band");
    EXPECT_LE(std::abs(band.at("centre_error_voxels").get<double>()), 8.0);
    const double z_mm = band.at("truth").at("centre_z_mm").get<double>();
    EXPECT_GT(z_mm, 5.0);
    EXPECT_LT(z_mm, 8.0);
    // Both boxes' motion from their walls; the floating upper box's height is the least certain part.
    EXPECT_LT(inc.at("box_motion").at("largest_error_voxels").get<double>(), 0.1);
    EXPECT_NE(inc.at("box_motion").at("method").get<std::string>().find("walls"), std::string::npos);
  }
  EXPECT_TRUE(fs::exists(out + "/report.md"));
  EXPECT_TRUE(fs::exists(out + "/figures/increment_C-D.png"));
  EXPECT_TRUE(fs::exists(out + "/increments/D-E/points.csv"));
  EXPECT_TRUE(fs::exists(out + "/truth/D-E/points.csv"));
  EXPECT_TRUE(fs::exists(out + "/truth/D-E/strain.csv"));
}

}  // namespace
