// The ct-dic command: output on good input, one error line and exit code 2 on bad input.
#include <gtest/gtest.h>

#include <algorithm>

#include "dic/volume_io.hpp"
#include "test_support.hpp"

namespace {

using ctdic_test::RunCtDic;
using ctdic_test::TempDir;

std::string Quote(const std::string& s) { return "'" + s + "'"; }

int CountLines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

void ExpectCleanFailure(const ctdic_test::CommandResult& r, const std::string& must_mention) {
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(CountLines(r.err), 1) << r.err;
  EXPECT_EQ(r.err.rfind("ct-dic: error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find(must_mention), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
}

TEST(CtDicInfo, PrintsDimensionsTypeSpacingAndStatistics) {
  TempDir tmp;
  dic::Volume v = ctdic_test::PatternVolume({21, 13, 5}, 200);
  v.spacing_mm = {0.1, 0.1, 0.2};
  dic::SaveOptions save;
  save.sample_type = dic::SampleType::kUInt16;
  dic::SaveVolume(v, tmp.file("v.tif"), save);
  const auto r = RunCtDic("info " + Quote(tmp.file("v.tif")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("21 x 13 x 5"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("uint16"), std::string::npos);
  EXPECT_NE(r.out.find("0.1 x 0.1 x 0.2 mm"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("histogram"), std::string::npos);
  const dic::VolumeStats s = dic::ComputeStats(v);
  EXPECT_NE(r.out.find("max " + std::to_string(static_cast<int>(s.max))), std::string::npos) << r.out;
}

TEST(CtDicInfo, JsonOutputCarriesTheSameFacts) {
  TempDir tmp;
  dic::Volume v = ctdic_test::PatternVolume({9, 8, 7}, 255);
  dic::SaveOptions save;
  save.sample_type = dic::SampleType::kUInt8;
  dic::SaveVolume(v, tmp.file("v.nrrd"), save);
  const auto r = RunCtDic("info --json " + Quote(tmp.file("v.nrrd")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("\"dims\": [\n    9,\n    8,\n    7\n  ]"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"sample_type\": \"uint8\""), std::string::npos);
}

TEST(CtDicInfo, SpacingOptionOverridesAndIsValidated) {
  TempDir tmp;
  dic::SaveVolume(dic::Volume({4, 4, 4}), tmp.file("v.tif"));
  auto r = RunCtDic("info --spacing 0.05,0.05,0.1 " + Quote(tmp.file("v.tif")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("0.05 x 0.05 x 0.1 mm (user)"), std::string::npos) << r.out;
  r = RunCtDic("info --spacing 0,1 " + Quote(tmp.file("v.tif")));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--spacing"), std::string::npos) << r.err;
}

TEST(CtDicInfo, BadInputsFailWithOneLineNamingTheFile) {
  TempDir tmp;
  ctdic_test::WriteFileBytes(tmp.file("text.tif"), {'h', 'e', 'l', 'l', 'o'});
  ExpectCleanFailure(RunCtDic("info " + Quote(tmp.file("text.tif"))), tmp.file("text.tif"));
  ExpectCleanFailure(RunCtDic("info " + Quote(tmp.file("missing.tif"))), "no such file");
  TempDir empty;
  ExpectCleanFailure(RunCtDic("info " + Quote(empty.path())), "empty");
  ctdic_test::TiffSpec rgb;
  rgb.samples = 3;
  rgb.photometric = 2;
  ctdic_test::WriteTiff(tmp.file("rgb.tif"), rgb);
  ExpectCleanFailure(RunCtDic("info " + Quote(tmp.file("rgb.tif"))), "colour");
}

TEST(CtDic, UsageErrorsExitWithTwoAndHelpWithZero) {
  EXPECT_EQ(RunCtDic("").exit_code, 2);
  EXPECT_EQ(RunCtDic("frobnicate").exit_code, 2);
  EXPECT_EQ(RunCtDic("info").exit_code, 2);
  EXPECT_EQ(RunCtDic("info --bins 0 x.tif").exit_code, 2);
  const auto help = RunCtDic("--help");
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("info"), std::string::npos);
  EXPECT_EQ(RunCtDic("--version").exit_code, 0);
}

TEST(CtDicConvert, WritesEachFormatThatLoadsBackIdentically) {
  TempDir tmp;
  dic::Volume v = ctdic_test::PatternVolume({12, 10, 6}, 255);
  dic::SaveOptions save;
  save.sample_type = dic::SampleType::kUInt8;
  dic::SaveVolume(v, tmp.file("in.tif"), save);
  for (const char* out : {"out.mha", "out.nii.gz", "out.tif"}) {
    const auto r = RunCtDic("convert " + Quote(tmp.file("in.tif")) + " " + Quote(tmp.file(out)));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const dic::Volume back = dic::LoadVolume(tmp.file(out));
    for (int64_t i = 0; i < v.voxel_count(); ++i) ASSERT_EQ(back.data()[i], v.data()[i]) << out;
  }
  const auto r = RunCtDic("convert --slices " + Quote(tmp.file("in.tif")) + " " + Quote(tmp.file("slices")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(dic::LoadVolume(tmp.file("slices")).dims(), v.dims());
}

TEST(CtDicConvert, RefusesToOverwriteWithoutForce) {
  TempDir tmp;
  dic::SaveVolume(dic::Volume({4, 4, 4}), tmp.file("a.tif"));
  dic::SaveVolume(dic::Volume({4, 4, 4}), tmp.file("b.tif"));
  const auto r = RunCtDic("convert " + Quote(tmp.file("a.tif")) + " " + Quote(tmp.file("b.tif")));
  ExpectCleanFailure(r, "--force");
  EXPECT_EQ(RunCtDic("convert --force " + Quote(tmp.file("a.tif")) + " " + Quote(tmp.file("b.tif"))).exit_code, 0);
}

TEST(CtDicConvert, AFailedWriteLeavesNoOutputBehind) {
  TempDir tmp;
  dic::Volume v({16, 16, 8});
  v(15, 15, 7) = 70000.0f;  // too large for uint16, found only at the last slice
  dic::SaveOptions save;
  save.sample_type = dic::SampleType::kFloat32;
  dic::SaveVolume(v, tmp.file("in.tif"), save);
  for (const char* out : {"out.tif", "out.mha"}) {
    const auto r =
        RunCtDic("convert --type uint16 " + Quote(tmp.file("in.tif")) + " " + Quote(tmp.file(out)));
    ExpectCleanFailure(r, "cannot be stored as uint16");
    EXPECT_EQ(ctdic_test::ListDir(tmp.path()), std::vector<std::string>{"in.tif"}) << out;
  }
  const auto r = RunCtDic("convert --slices --type uint16 " + Quote(tmp.file("in.tif")) + " " +
                          Quote(tmp.file("slices")));
  ExpectCleanFailure(r, "cannot be stored as uint16");
  EXPECT_EQ(ctdic_test::ListDir(tmp.path()), std::vector<std::string>{"in.tif"});
}

TEST(CtDicPhantom, WritesAScanThatInfoReads) {
  TempDir tmp;
  auto r = RunCtDic("phantom --size 40 36 32 --seed 3 " + Quote(tmp.file("p.tif")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = RunCtDic("info " + Quote(tmp.file("p.tif")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("40 x 36 x 32"), std::string::npos);
  EXPECT_NE(r.out.find("0.1 x 0.1 x 0.1 mm"), std::string::npos);
}

}  // namespace
