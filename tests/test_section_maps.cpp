// Section maps: files, sizes, and colours that say what the field is (dilation red, compaction blue).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <opencv2/core.hpp>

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
  ASSERT_TRUE(dic::ParseMapRange("volumetric=-2:2", &options.ranges));
  const auto files = dic::WriteSectionMaps(field, strain, {1, 1, 1}, options, tmp.path(), "t_");
  ASSERT_EQ(files.size(), 4u);
  for (const std::string& f : files) EXPECT_TRUE(std::filesystem::exists(dic::fig::SvgPathOf(f))) << f;
  // The PNG is the page-wide figure at 300 dpi.
  dic::PngImage png = dic::ReadPng(tmp.file("t_volumetric.png"));
  EXPECT_EQ(png.width, static_cast<int>(std::ceil(dic::fig::kPageWidthPt * 300.0 / 72.0)));
  const cv::Mat img(png.height, png.width, CV_8UC3, png.pixels.data());
  // Where the cells are, from the layout the figure reports: x 5-125 mm, z 5-105 mm (z up).
  std::map<std::string, dic::fig::MapLayout> layouts;
  dic::SectionMapFigures(field, strain, {1, 1, 1}, options, &layouts);
  const auto pixel = [&](const cv::Mat& m, const dic::fig::MapLayout& l, double x_mm, double z_mm) {
    const dic::fig::Pt p = dic::fig::MapPoint(l, x_mm, z_mm);
    return m.at<cv::Vec3b>(static_cast<int>(p.y * 300.0 / 72.0), static_cast<int>(p.x * 300.0 / 72.0));
  };
  const dic::fig::MapLayout& vol = layouts.at("volumetric");
  EXPECT_NEAR(vol.x.lo, 5.0, 1e-9);
  EXPECT_NEAR(vol.y.hi, 105.0, 1e-9);
  const cv::Vec3b upper = pixel(img, vol, 60.0, 100.0);            // top row: z = 100, dilation
  const cv::Vec3b lower = pixel(img, vol, 60.0, 10.0);             // z = 10, compaction
  EXPECT_GT(upper[2], upper[0] + 40) << "dilation should be red";  // BGR
  EXPECT_GT(lower[0], lower[2] + 40) << "compaction should be blue";
  dic::PngImage disp_png = dic::ReadPng(tmp.file("t_displacement.png"));
  const cv::Mat disp(disp_png.height, disp_png.width, CV_8UC3, disp_png.pixels.data());
  // The failed point's cell, away from its arrow (which starts at the cell's centre).
  EXPECT_EQ(pixel(disp, layouts.at("displacement"), 7.0, 7.0), cv::Vec3b(170, 170, 170));
}

TEST(SectionMaps, KeepTextAtPrintSizeAndEveryCellInsideTheFrame) {
  const dic::DisplacementField field = LayeredField();
  const dic::StrainField strain = dic::ComputeStrain(field, {1, 1, 1});
  for (const bool tile : {false, true}) {
    dic::SectionMapOptions options;
    options.tile = tile;
    options.width_pt = tile ? 140.0 : dic::fig::kPageWidthPt;
    std::map<std::string, dic::fig::MapLayout> layouts;
    const auto figures = dic::SectionMapFigures(field, strain, {1, 1, 1}, options, &layouts);
    for (const auto& [name, canvas] : figures) {
      for (const dic::fig::Shape& s : canvas.shapes()) {
        if (s.kind == dic::fig::Shape::Kind::kText) {
          EXPECT_GE(s.size_pt, 6.5) << name << ": " << s.text;
          // Text lies inside the figure.
          const dic::fig::Box b = dic::fig::TextBox(s.text, s.points[0], s.size_pt, s.align);
          if (!s.vertical) {
            EXPECT_TRUE(b.x0 >= -0.01 && b.x1 <= canvas.width() + 0.01) << name << ": " << s.text;
          }
        }
        if (s.kind == dic::fig::Shape::Kind::kCells && s.cols == 12) {
          EXPECT_NEAR(s.box.x0, layouts.at(name).frame.x0, 1e-9);
          EXPECT_NEAR(s.box.y1, layouts.at(name).frame.y1, 1e-9);
        }
      }
      // Cells keep their aspect: 12 x 10 cells of 10 mm.
      const dic::fig::Box& f = layouts.at(name).frame;
      EXPECT_NEAR(f.height() / f.width(), 10.0 / 12.0, 1e-6) << name;
      EXPECT_LE(f.x1, canvas.width());
    }
  }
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
