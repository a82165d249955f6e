// ct-dic explain refuses a bad recording before it writes anything: a missing scan, a spacing that
// disagrees with the experiment file, curves whose displacement goes back, an unknown frame.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "test_support.hpp"

namespace {

namespace fs = std::filesystem;
using ctdic_test::RunCtDic;

const std::string kSeries = std::string(CTDIC_SOURCE_DIR) + "/data_synthetic/shear-series";
const std::string kConfig = std::string(CTDIC_SOURCE_DIR) + "/data_synthetic/configs/small-series.toml";

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

TEST(CtDicExplain, RefusesABadRecordingNamingWhatIsWrongAndWritesNothing) {
  ctdic_test::TempDir tmp;
  const std::string rec = tmp.file("rec");
  ASSERT_EQ(RunCtDic("render '" + kSeries + "/simulation' -o '" + rec + "' --imaging '" + kSeries + "/imaging.toml'")
                .exit_code,
            0);
  const std::string experiment = Slurp(rec + "/experiment.toml");
  const auto explain = [&](const std::string& recording) {
    return RunCtDic("explain --recording '" + recording + "' --model '" + kConfig + "' -o '" + tmp.file("out") + "'");
  };
  // A scan that is not there.
  fs::rename(rec + "/D", rec + "/D.moved");
  auto r = explain(rec);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("scan D"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.file("out")));
  fs::rename(rec + "/D.moved", rec + "/D");
  // A spacing the scans do not have.
  std::string wrong = experiment;
  wrong.replace(wrong.find("spacing_mm = [0.1, 0.1, 0.09]"), 29, "spacing_mm = [0.1, 0.1, 0.12]");
  std::ofstream(rec + "/wrong.toml") << wrong;
  r = explain(rec + "/wrong.toml");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("voxel spacing"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("scan A"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.file("out")));
  // Curves whose shear displacement goes back.
  std::ofstream(rec + "/back.csv") << "shear_disp_mm,shear_stress_kpa,vertical_disp_mm\n0,0,0\n0.2,40,0.01\n0.1,45,0.02\n";
  std::string back = experiment;
  back.replace(back.find("curves = \"curves.csv\""), 21, "curves = \"back.csv\"");
  std::ofstream(rec + "/back.toml") << back;
  r = explain(rec + "/back.toml");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("back.csv: line 4"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.file("out")));
  // Scans whose place in the model's frame is unknown (no imaging.json, no origin_mm).
  fs::remove(rec + "/imaging.json");
  r = explain(rec);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("origin_mm"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.file("out")));
  // A module that is not in the catalogue.
  r = RunCtDic("explain --recording '" + rec + "' --model '" + kConfig + "' -o '" + tmp.file("out") +
               "' --modules rolling_resistance,grain_crushing");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("grain_crushing"), std::string::npos) << r.err;
}

}  // namespace
