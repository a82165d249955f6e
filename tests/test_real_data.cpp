// The real notched-cylinder CT pair (../shared/data/real), skipped when absent.
#include <gtest/gtest.h>

#include <filesystem>

#include "dic/volume_io.hpp"
#include "test_support.hpp"

namespace {

std::string RealScan(const std::string& name) {
  return ctdic_test::RealDataDir() + "/notched-cylinder/" + name;
}

#define SKIP_IF_ABSENT(path)                                                                   \
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "real CT data not found at " << (path) \
                                                   << " (set CTDIC_REAL_DATA to its folder)"

TEST(RealData, IntactScanLoadsAs288By288By256UInt8) {
  const std::string path = RealScan("intact.tif");
  SKIP_IF_ABSENT(path);
  const dic::Volume v = dic::LoadVolume(path);
  EXPECT_EQ(v.dims(), (dic::Dims{288, 288, 256}));
  EXPECT_EQ(v.source_type, dic::SampleType::kUInt8);
  const dic::VolumeStats s = dic::ComputeStats(v);
  EXPECT_EQ(s.nonfinite_count, 0);
  // Its README gives a mean grey level of about 98 for the intact state and 55 after loading.
  EXPECT_NEAR(s.mean, 98.0, 3.0);
}

TEST(RealData, DeformedScanMatchesTheIntactOneInSizeAndIsDarker) {
  const std::string path = RealScan("deformed.tif");
  SKIP_IF_ABSENT(path);
  const dic::Volume v = dic::LoadVolume(path);
  EXPECT_EQ(v.dims(), (dic::Dims{288, 288, 256}));
  EXPECT_NEAR(dic::ComputeStats(v).mean, 55.0, 3.0);
}

TEST(RealData, InfoPrintsTheSize) {
  const std::string path = RealScan("intact.tif");
  SKIP_IF_ABSENT(path);
  const auto r = ctdic_test::RunCtDic("info '" + path + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("288 x 288 x 256"), std::string::npos) << r.out;
}

}  // namespace
