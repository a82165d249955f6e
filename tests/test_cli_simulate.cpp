// ct-dic simulate: the files a run writes, and the refusals of bad configurations.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>

#include "dem/state_io.hpp"
#include "test_support.hpp"

namespace {

using ctdic_test::RunCtDic;

const char* kSmall = R"(seed = 5
[box]
width_mm = 10.0
depth_mm = 10.0
lower_height_mm = 6.0
upper_height_mm = 6.0
[shear]
distance_mm = 0.2
scan_points_mm = [0.0, 0.2]
pause_s = 0.0002
[packing]
void_ratio = 0.9
friction_deg = 0.0
)";

std::string FirstLine(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  return line;
}

TEST(CtDicSimulate, WritesCurvesStatesAndASummary) {
  ctdic_test::TempDir tmp;
  std::ofstream(tmp.file("small.toml")) << kSmall;
  const std::string out = tmp.file("out");
  const auto r = RunCtDic("simulate '" + tmp.file("small.toml") + "' -o '" + out + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(FirstLine(out + "/curves.csv").rfind("time_s,shear_disp_mm,shear_stress_kpa,normal_stress_kpa,vertical_disp_mm", 0),
            0u);
  EXPECT_EQ(FirstLine(out + "/states/B.csv"), "clump,material,x_mm,y_mm,z_mm,qw,qx,qy,qz,radius_mm,half_length_mm");
  const auto csv = dem::ReadStatesCsv(out + "/states/B.csv");
  const auto bin = dem::ReadStatesBinary(out + "/states/B.bin");
  ASSERT_EQ(csv.size(), bin.size());
  EXPECT_TRUE(std::filesystem::exists(out + "/states/A.vtp"));
  std::ifstream in(out + "/summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_TRUE(s.at("complete").get<bool>());
  EXPECT_EQ(s.at("spheres").get<int64_t>(), 2 * s.at("clumps").get<int64_t>());
  EXPECT_EQ(s.at("clumps").get<std::size_t>(), bin.size());
  for (const char* key : {"steps", "time_step_s", "wall_seconds", "largest_inertial_number"}) {
    EXPECT_GT(s.at(key).get<double>(), 0.0) << key;
  }
  EXPECT_LT(s.at("energy_j").at("balance_relative_error").get<double>(), 0.01);
  EXPECT_EQ(s.at("scan_points").size(), 2u);
  // The output exists now: a second run refuses it without --force.
  const auto again = RunCtDic("simulate '" + tmp.file("small.toml") + "' -o '" + out + "'");
  EXPECT_EQ(again.exit_code, 2);
}

TEST(CtDicSimulate, RefusesUnknownKeysAndKeepsAFailedRunMarkedIncomplete) {
  ctdic_test::TempDir tmp;
  std::ofstream(tmp.file("bad.toml")) << "[shear]\nrate = 2\n";
  const auto bad = RunCtDic("simulate '" + tmp.file("bad.toml") + "' -o '" + tmp.file("o1") + "'");
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("unknown key 'shear.rate'"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("velocity_mm_s"), std::string::npos) << bad.err;
  EXPECT_FALSE(std::filesystem::exists(tmp.file("o1")));
  std::ofstream(tmp.file("small.toml")) << kSmall;
  const auto set = RunCtDic("simulate '" + tmp.file("small.toml") + "' -o '" + tmp.file("o2") + "' --set shear.sped=1");
  EXPECT_EQ(set.exit_code, 2);
  EXPECT_NE(set.err.find("shear.velocity_mm_s"), std::string::npos) << set.err;
  // Too dense for this box: the packing says so, and what was written is marked incomplete.
  const auto dense = RunCtDic("simulate '" + tmp.file("small.toml") + "' -o '" + tmp.file("o3") +
                              "' --set packing.void_ratio=0.5");
  EXPECT_EQ(dense.exit_code, 2);
  EXPECT_NE(dense.err.find("cannot be reached"), std::string::npos) << dense.err;
  std::ifstream in(tmp.file("o3/summary.json"));
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_FALSE(s.at("complete").get<bool>());
  EXPECT_NE(s.at("failure").get<std::string>().find("cannot be reached"), std::string::npos);
}

}  // namespace
