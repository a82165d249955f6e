// points.csv round trip, and the scalar TIFF stacks on the grid and resampled to the scan.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "detail/io_common.hpp"
#include "dic/field_io.hpp"
#include "dic/volume_io.hpp"
#include "test_support.hpp"

namespace {

dic::DisplacementField LinearField() {
  dic::DisplacementField f = ctdic_test::GridField({4, 3, 2}, {8, 9, 10}, 6, [](const std::array<double, 3>& x) {
    return std::array<double, 3>{0.01 * x[0], -0.5, 0.25};
  });
  for (auto& p : f.points) {
    p.gradient = {0.01, 0, 0, 0, 0, 0, 0, 0, 0};
    p.zncc = 0.99;
    p.iterations = 3;
  }
  f.points[5].status = dic::PointStatus::kLowCorrelation;
  f.points[5].displacement = {NAN, NAN, NAN};
  return f;
}

TEST(PointsCsv, RoundTripsGridStatusesAndValues) {
  ctdic_test::TempDir tmp;
  const dic::DisplacementField f = LinearField();
  dic::WritePointsCsv(f, {0.1, 0.1, 0.2}, tmp.file("points.csv"));
  const dic::DisplacementField g = dic::ReadPointsCsv(tmp.file("points.csv"));
  EXPECT_EQ(g.grid, f.grid);
  EXPECT_EQ(g.origin, f.origin);
  EXPECT_EQ(g.step, f.step);
  ASSERT_EQ(g.points.size(), f.points.size());
  for (size_t i = 0; i < f.points.size(); ++i) {
    EXPECT_EQ(g.points[i].status, f.points[i].status);
    for (int a = 0; a < 3; ++a) {
      if (std::isnan(f.points[i].displacement[a])) {
        EXPECT_TRUE(std::isnan(g.points[i].displacement[a]));
      } else {
        EXPECT_NEAR(g.points[i].displacement[a], f.points[i].displacement[a], 1e-6);
      }
    }
    EXPECT_NEAR(g.points[i].gradient[0], f.points[i].gradient[0], 1e-7);
  }
}

TEST(PointsCsv, RefusesMalformedFilesNamingTheLine) {
  ctdic_test::TempDir tmp;
  dic::WritePointsCsv(LinearField(), {1, 1, 1}, tmp.file("points.csv"));
  std::vector<uint8_t> bytes = ctdic_test::ReadFileBytes(tmp.file("points.csv"));
  std::string text(bytes.begin(), bytes.end());
  const auto second_line = text.find('\n') + 1;
  text.replace(text.find(',', second_line) + 1, 1, "q");  // y of the first point
  ctdic_test::WriteFileBytes(tmp.file("bad.csv"), std::vector<uint8_t>(text.begin(), text.end()));
  try {
    dic::ReadPointsCsv(tmp.file("bad.csv"));
    FAIL() << "malformed CSV accepted";
  } catch (const dic::VolumeIoError& e) {
    EXPECT_NE(e.reason().find("line 2"), std::string::npos) << e.what();
  }
  ctdic_test::WriteFileBytes(tmp.file("empty.csv"), {'x', '\n'});
  EXPECT_THROW(dic::ReadPointsCsv(tmp.file("empty.csv")), dic::VolumeIoError);
}

TEST(ScalarStacks, HoldTheGridValuesAndResampleLinearlyToTheScan) {
  ctdic_test::TempDir tmp;
  const dic::DisplacementField f = LinearField();
  const dic::StrainField s = dic::ComputeStrain(f, {0.1, 0.1, 0.1});
  dic::WriteScalarStacks(f, s, {0.1, 0.1, 0.1}, tmp.path());
  const dic::Volume grid = dic::LoadVolume(tmp.file("ux_mm.tif"));
  EXPECT_EQ(grid.dims(), (dic::Dims{4, 3, 2}));
  EXPECT_NEAR(grid.spacing_mm[0], 0.6, 1e-6);
  EXPECT_NEAR(grid(3, 0, 0), 0.01 * 26 * 0.1, 1e-7);

  ctdic_test::TempDir tmp2;
  dic::WriteScalarStacks(f, s, {0.1, 0.1, 0.1}, tmp2.path(), dic::Dims{40, 30, 24});
  const dic::Volume scan = dic::LoadVolume(tmp2.file("ux_mm.tif"));
  EXPECT_EQ(scan.dims(), (dic::Dims{40, 30, 24}));
  EXPECT_NEAR(scan(20, 12, 13), 0.01 * 20 * 0.1, 1e-6);  // inside the hull, between grid points
  EXPECT_TRUE(std::isnan(scan(2, 12, 13)));               // left of the first grid point
  EXPECT_TRUE(std::isnan(scan(14, 15, 13)));              // next to the invalid point (i 1, j 1, k 0)
}

// The CSV writers' number formatting: what printf writes, digit for digit.
TEST(NumberFormat, FixedAndGeneralAreWhatPrintfWrites) {
  std::vector<double> values = {0.0, -0.0, 0.5, 1.5, 2.5, -2.5, 1e-7, 1.25e-5, 0.0000005, 123456.789, -987.654321,
                                1e300, -1e-300, 3.0000005, 0.1 + 0.2, 1.0 / 3.0, 2.0 / 3.0, 1e22, 4.35, 0.125};
  uint64_t state = 12345;
  for (int k = 0; k < 2000; ++k) {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    const double unit = static_cast<double>(state >> 11) / 9007199254740992.0;
    values.push_back((unit - 0.5) * std::pow(10.0, (k % 17) - 8));
  }
  for (const double v : values) {
    for (const int precision : {0, 5, 6, 7}) {
      char expected[512];
      std::snprintf(expected, sizeof expected, "%.*f", precision, v);
      std::string fixed;
      dic::detail::AppendFixed(&fixed, v, precision);
      ASSERT_EQ(fixed, expected) << "%.*f of " << v;
      std::snprintf(expected, sizeof expected, "%.*g", precision, v);
      std::string general;
      dic::detail::AppendGeneral(&general, v, precision);
      ASSERT_EQ(general, expected) << "%.*g of " << v;
    }
  }
  std::string nan;
  dic::detail::AppendFixed(&nan, std::nan(""), 6);
  EXPECT_EQ(nan, "nan");
}

}  // namespace
