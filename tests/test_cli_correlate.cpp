// ct-dic correlate: outputs, refusals and warnings on the command line.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "dic/volume_io.hpp"
#include "test_support.hpp"

namespace {

using ctdic_test::RunCtDic;
using ctdic_test::TempDir;

std::string Q(const std::string& s) { return "'" + s + "'"; }
std::string Pair() { return Q(std::string(CTDIC_SOURCE_DIR) + "/data_synthetic/granular-pair/reference.tif") + " " +
                            Q(std::string(CTDIC_SOURCE_DIR) + "/data_synthetic/granular-pair/deformed.tif"); }

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void ExpectRefusal(const ctdic_test::CommandResult& r, const std::string& mention) {
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find(mention), std::string::npos) << r.err;
}

TEST(CtDicCorrelate, WritesPointsAndSummaryForTheBundledPair) {
  TempDir tmp;
  const std::string out = tmp.file("run");
  const auto r = RunCtDic("correlate " + Pair() + " -o " + Q(out) + " --step 12");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("correlated "), std::string::npos) << r.err;
  const std::string csv = ReadText(out + "/points.csv");
  EXPECT_EQ(csv.rfind("x,y,z,ux,uy,uz,zncc,iterations,status,ok,", 0), 0u);
  EXPECT_NE(csv.find(",converged,1,"), std::string::npos);
  const std::string strain = ReadText(out + "/strain.csv");
  EXPECT_EQ(strain.rfind("x,y,z,x_mm,y_mm,z_mm,valid,exx,", 0), 0u);
  EXPECT_EQ(std::count(strain.begin(), strain.end(), '\n'), std::count(csv.begin(), csv.end(), '\n'));
  EXPECT_NE(ReadText(out + "/field.vti").find("<VTKFile type=\"ImageData\""), std::string::npos);
  const std::string json = ReadText(out + "/summary.json");
  for (const char* key : {"\"status_counts\"", "\"converged\"", "\"timing_seconds\"", "\"peak_memory_bytes\"",
                          "\"subset\": 15", "\"step\": 12"}) {
    EXPECT_NE(json.find(key), std::string::npos) << key;
  }
  // The bundled deformed scan is the reference moved by (1.3, -0.4, 0.25) voxels.
  std::istringstream lines(csv);
  std::string line;
  std::getline(lines, line);
  std::vector<double> errors;
  double bias[3] = {0, 0, 0};
  const double truth[3] = {1.3, -0.4, 0.25};
  while (std::getline(lines, line)) {
    std::vector<std::string> f;
    std::stringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) f.push_back(c);
    if (f[9] != "1") continue;
    double e2 = 0;
    for (int a = 0; a < 3; ++a) {
      const double e = std::stod(f[3 + a]) - truth[a];
      bias[a] += e;
      e2 += e * e;
    }
    errors.push_back(std::sqrt(e2));
  }
  ASSERT_GT(errors.size(), 100u);
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() * 95 / 100], 0.05);
  for (double b : bias) EXPECT_LT(std::abs(b / static_cast<double>(errors.size())), 0.005);
  for (const char* map : {"displacement", "shear", "volumetric", "gamma_xz"}) {
    EXPECT_TRUE(std::filesystem::exists(out + "/maps/" + map + ".png")) << map;
    EXPECT_TRUE(std::filesystem::exists(out + "/maps/" + map + ".svg")) << map;
  }
  // Maps are redrawn from the saved results, with another section and range, plus TIFF stacks.
  const auto e = RunCtDic("export " + Q(out) + " --section yz@40 --range volumetric=-0.5:0.5 --tiff");
  ASSERT_EQ(e.exit_code, 0) << e.err;
  EXPECT_TRUE(std::filesystem::exists(out + "/tiff/max_shear.tif"));
  ExpectRefusal(RunCtDic("export " + Q(out) + " --section ab"), "--section");
  // Results are not overwritten without --force.
  ExpectRefusal(RunCtDic("correlate " + Pair() + " -o " + Q(out)), "--force");
  EXPECT_EQ(RunCtDic("correlate " + Pair() + " -o " + Q(out) + " --step 20 --force").exit_code, 0);
}

TEST(CtDicCorrelate, RefusesOutOfRangeOptionsAndWritesNothing) {
  TempDir tmp;
  const std::string out = tmp.file("run");
  ExpectRefusal(RunCtDic("correlate " + Pair() + " -o " + Q(out) + " --subset 14"), "--subset");
  ExpectRefusal(RunCtDic("correlate " + Pair() + " -o " + Q(out) + " --step 0"), "--step");
  ExpectRefusal(RunCtDic("correlate " + Pair() + " -o " + Q(out) + " --roi 0:200,0:50,0:50"), "--roi");
  ExpectRefusal(RunCtDic("correlate " + Pair() + " -o " + Q(out) + " --roi 10:5,0:50,0:50"), "--roi");
  ExpectRefusal(RunCtDic("correlate " + Pair() + " -o " + Q(out) + " --box-motion maybe"), "--box-motion");
  EXPECT_TRUE(ctdic_test::ListDir(tmp.path()).empty());
}

TEST(CtDicCorrelate, RefusesScansOfDifferentSizeNamingBoth) {
  TempDir tmp;
  dic::SaveVolume(ctdic_test::PatternVolume({40, 40, 40}, 200), tmp.file("a.tif"));
  dic::SaveVolume(ctdic_test::PatternVolume({40, 40, 36}, 200), tmp.file("b.tif"));
  const auto r = RunCtDic("correlate " + Q(tmp.file("a.tif")) + " " + Q(tmp.file("b.tif")) + " -o " + Q(tmp.file("o")));
  ExpectRefusal(r, "40 x 40 x 36");
  EXPECT_NE(r.err.find(tmp.file("a.tif")), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(tmp.file("o")));
  // A ROI whose subsets fit in both makes them comparable.
  EXPECT_EQ(RunCtDic("correlate " + Q(tmp.file("a.tif")) + " " + Q(tmp.file("b.tif")) + " -o " + Q(tmp.file("o")) +
                     " --roi 10:30,10:30,10:25 --step 10").exit_code, 0);
}

TEST(CtDicCorrelate, AScanWithoutTextureWarnsAndSucceeds) {
  TempDir tmp;
  dic::Volume flat({40, 40, 40});
  for (int64_t i = 0; i < flat.voxel_count(); ++i) flat.data()[i] = 120.0f;
  dic::SaveOptions save;
  save.sample_type = dic::SampleType::kUInt8;
  dic::SaveVolume(flat, tmp.file("flat.tif"), save);
  const auto r = RunCtDic("correlate " + Q(tmp.file("flat.tif")) + " " + Q(tmp.file("flat.tif")) + " -o " +
                          Q(tmp.file("o")) + " --step 10");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("warning"), std::string::npos) << r.err;
  EXPECT_NE(ReadText(tmp.file("o/points.csv")).find("low_texture"), std::string::npos);
}

}  // namespace
