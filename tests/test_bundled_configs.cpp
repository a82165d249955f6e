// Every configuration shipped under data_synthetic/ loads, and every simulation among them packs and
// consolidates: a later change of the engine must not leave a shipped config that no longer runs. The
// full runs of the study's cases belong to the slow validation, not here.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "dem/config.hpp"
#include "dem/render.hpp"
#include "dem/shear_test.hpp"
#include "test_support.hpp"

namespace {

namespace fs = std::filesystem;

std::vector<std::string> ShippedConfigs() {
  std::vector<std::string> files;
  for (const auto& entry : fs::recursive_directory_iterator(std::string(CTDIC_SOURCE_DIR) + "/data_synthetic")) {
    if (entry.is_regular_file() && entry.path().extension() == ".toml") {
      files.push_back(fs::relative(entry.path(), CTDIC_SOURCE_DIR).string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

// A simulation config (one with a [shear] or [packing] table), or else an imaging model.
bool IsSimulation(const std::string& path) {
  std::ifstream in(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return text.find("[shear]") != std::string::npos || text.find("[packing]") != std::string::npos;
}

class ShippedConfig : public ::testing::TestWithParam<std::string> {};

TEST_P(ShippedConfig, LoadsAndASimulationPacksAndConsolidates) {
  const std::string path = std::string(CTDIC_SOURCE_DIR) + "/" + GetParam();
  if (!IsSimulation(path)) {
    EXPECT_NO_THROW(dem::LoadImagingModel(path));
    return;
  }
  dem::SimulationConfig c = dem::LoadConfig(path);
  // The config as shipped, up to the first sliver of shear: packing and consolidation are what a later
  // change of the engine broke before.
  c.shear.distance_mm = 0.01;
  c.shear.scan_points_mm = {0.0};
  dem::ShearTest test(c);
  ASSERT_NO_THROW(test.Run());
  const dem::ShearSummary& s = test.summary();
  EXPECT_TRUE(s.complete);
  EXPECT_EQ(s.lost_clumps, 0);
  EXPECT_NEAR(s.void_ratio_packed, c.packing.void_ratio, 0.05);
  EXPECT_LE(s.void_ratio_consolidated, s.void_ratio_packed + 1e-6);
  // Consolidated: the platen carries the normal stress.
  const double area_m2 = c.box.kind == dem::BoxKind::kCylinder
                             ? 3.14159265358979 * 0.25 * c.box.width_mm * c.box.width_mm * 1e-6
                             : c.box.width_mm * c.box.depth_mm * 1e-6;
  EXPECT_NEAR(s.consolidated_platen_n / (c.shear.normal_stress_kpa * 1e3 * area_m2), 1.0, 0.02);
  EXPECT_LT(s.energy_balance_error, 0.01);
}

INSTANTIATE_TEST_SUITE_P(DataSynthetic, ShippedConfig, ::testing::ValuesIn(ShippedConfigs()),
                         [](const ::testing::TestParamInfo<std::string>& param) {
                           std::string name = param.param;
                           for (char& ch : name) {
                             if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
                           }
                           return name;
                         });

}  // namespace
