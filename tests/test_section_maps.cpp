// Section maps: files, sizes, and colours that say what the field is (dilation red, compaction blue).
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include <cmath>

#include "dic/png_io.hpp"
#include "dic/section_maps.hpp"
#include "test_support.hpp"

namespace {

// A grid whose volumetric strain is +1 % above z = 60 and -1 % below (u_z = 0.01 |z - 60|).
dic::DisplacementField LayeredField() {
  return ctdic_test::GridField({12, 3, 10}, {10, 10, 10}, 10, [](const std::array<double, 3>& x) {
    return std::array<double, 3>{0.0, 0.0, 0.01 * std::abs(x[2] - 60.0)};
  });
}

TEST(SectionMaps, DrawDilationRedCompactionBlueAndMissingDataGrey) {
  ctdic_test::TempDir tmp;
  dic::DisplacementField field = LayeredField();
  const dic::StrainField strain = dic::ComputeStrain(field, {1, 1, 1});
  // One point of the section (i 0, j 1, k 0) failed after the strain was computed: grey on the map.
  field.points[0 + 12 * (1 + 3 * 0)].status = dic::PointStatus::kLowTexture;
  dic::SectionMapOptions options;
  options.width_px = 600;
  ASSERT_TRUE(dic::ParseMapRange("volumetric=-2:2", &options.ranges));
  const auto files = dic::WriteSectionMaps(field, strain, {1, 1, 1}, options, tmp.path(), "t_");
  ASSERT_EQ(files.size(), 4u);
  dic::PngImage png = dic::ReadPng(tmp.file("t_volumetric.png"));
  const cv::Mat img(png.height, png.width, CV_8UC3, png.pixels.data());
  ASSERT_FALSE(img.empty());
  // Plot area: 12 cells of 50 px from x = 80, 10 cells of 50 px from y = 56 (z up).
  EXPECT_EQ(img.cols, 80 + 600 + 150);
  const cv::Vec3b upper = img.at<cv::Vec3b>(56 + 25, 80 + 300);        // top row: z = 100, dilation
  const cv::Vec3b lower = img.at<cv::Vec3b>(56 + 9 * 50 + 25, 80 + 300);  // bottom row: z = 10, compaction
  EXPECT_GT(upper[2], upper[0] + 40) << "dilation should be red";  // BGR
  EXPECT_GT(lower[0], lower[2] + 40) << "compaction should be blue";
  dic::PngImage disp_png = dic::ReadPng(tmp.file("t_displacement.png"));
  const cv::Mat disp(disp_png.height, disp_png.width, CV_8UC3, disp_png.pixels.data());
  EXPECT_EQ(disp.at<cv::Vec3b>(56 + 9 * 50 + 25, 80 + 25), cv::Vec3b(170, 170, 170));
}

TEST(SectionMaps, ReportTheColourRangesTheyUse) {
  const dic::DisplacementField field = LayeredField();
  const dic::StrainField strain = dic::ComputeStrain(field, {1, 1, 1});
  dic::SectionMapOptions options;
  auto ranges = dic::SectionMapRanges(field, strain, {1, 1, 1}, options);
  // Volumetric strain is +-1 % (diverging: symmetric about zero); the displacement 0..0.5 voxel (mm at 1 mm),
  // the bottom row (a tenth of the section) at 0.5.
  EXPECT_NEAR(*ranges.at("volumetric").hi, 1.0, 1e-9);
  EXPECT_NEAR(*ranges.at("volumetric").lo, -1.0, 1e-9);
  EXPECT_EQ(*ranges.at("displacement").lo, 0.0);
  EXPECT_NEAR(*ranges.at("displacement").hi, 0.5, 1e-9);
  ASSERT_TRUE(dic::ParseMapRange("shear=:3", &options.ranges));
  ranges = dic::SectionMapRanges(field, strain, {1, 1, 1}, options);
  EXPECT_EQ(*ranges.at("shear").hi, 3.0);
}

TEST(SectionMaps, ParseSectionsAndRangesOrRejectThem) {
  dic::SectionSpec s;
  ASSERT_TRUE(dic::ParseSectionSpec("xz@48", &s));
  EXPECT_EQ(s.plane, dic::SectionPlane::kXZ);
  EXPECT_EQ(*s.at_voxel, 48.0);
  ASSERT_TRUE(dic::ParseSectionSpec("xy", &s));
  EXPECT_FALSE(s.at_voxel.has_value());
  EXPECT_FALSE(dic::ParseSectionSpec("xw@3", &s));
  EXPECT_FALSE(dic::ParseSectionSpec("xz@abc", &s));
  std::map<std::string, dic::MapRange> ranges;
  EXPECT_TRUE(dic::ParseMapRange("shear=0:5", &ranges));
  EXPECT_TRUE(dic::ParseMapRange("displacement=:0.5", &ranges));
  EXPECT_FALSE(dic::ParseMapRange("shear=5:1", &ranges));
  EXPECT_FALSE(dic::ParseMapRange("colour=0:1", &ranges));
}

TEST(SectionMaps, RefuseASectionOutsideTheGrid) {
  ctdic_test::TempDir tmp;
  const dic::DisplacementField field = LayeredField();
  const dic::StrainField strain = dic::ComputeStrain(field, {1, 1, 1});
  dic::SectionMapOptions options;
  options.section.at_voxel = 500.0;
  EXPECT_THROW(dic::WriteSectionMaps(field, strain, {1, 1, 1}, options, tmp.path()), std::invalid_argument);
  EXPECT_TRUE(ctdic_test::ListDir(tmp.path()).empty());
}

}  // namespace
