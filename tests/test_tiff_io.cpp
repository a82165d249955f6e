#include <gtest/gtest.h>
#include <tiffio.h>

#include <cmath>
#include <filesystem>
#include <tuple>

#include "dic/volume_io.hpp"
#include "test_support.hpp"

namespace {

using ctdic_test::PatternValue;
using ctdic_test::TempDir;
using ctdic_test::TiffSpec;
using ctdic_test::WriteFileBytes;
using ctdic_test::WriteTiff;

void ExpectPattern(const dic::Volume& v, const TiffSpec& spec, double (*transform)(double) = nullptr) {
  ASSERT_EQ(v.dims(), (dic::Dims{spec.width, spec.height, spec.pages}));
  for (uint32_t z = 0; z < spec.pages; ++z) {
    for (uint32_t y = 0; y < spec.height; ++y) {
      for (uint32_t x = 0; x < spec.width; ++x) {
        const double expected = transform ? transform(PatternValue(spec, x, y, z)) : PatternValue(spec, x, y, z);
        ASSERT_EQ(v(x, y, z), static_cast<float>(expected)) << "at " << x << "," << y << "," << z;
      }
    }
  }
}

using TypeAndCompression = std::tuple<dic::SampleType, dic::TiffCompression>;

class TiffStackRoundTrip : public ::testing::TestWithParam<TypeAndCompression> {};

TEST_P(TiffStackRoundTrip, KeepsEveryVoxelTheSampleTypeAndTheSpacing) {
  const auto [type, compression] = GetParam();
  TempDir tmp;
  const double max_value = type == dic::SampleType::kUInt8 ? 255 : type == dic::SampleType::kUInt16 ? 65535 : 1000;
  dic::Volume v = ctdic_test::PatternVolume({37, 29, 11}, max_value);
  if (type == dic::SampleType::kFloat32) v(3, 4, 5) = -12.625f;
  v.spacing_mm = {0.1, 0.12, 0.25};
  dic::SaveOptions save;
  save.sample_type = type;
  save.compression = compression;
  const std::string path = tmp.file("stack.tif");
  dic::SaveTiffStack(v, path, save);

  const dic::Volume back = dic::LoadVolume(path);
  ASSERT_EQ(back.dims(), v.dims());
  EXPECT_EQ(back.source_type, type);
  EXPECT_EQ(back.spacing_source, dic::SpacingSource::kImageJ);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(back.spacing_mm[a], v.spacing_mm[a], 1e-6 * v.spacing_mm[a]);
  for (int64_t i = 0; i < v.voxel_count(); ++i) ASSERT_EQ(back.data()[i], v.data()[i]) << "voxel " << i;
  // Nothing but the stack is left in the folder (no temporary files).
  EXPECT_EQ(ctdic_test::ListDir(tmp.path()), std::vector<std::string>{"stack.tif"});
}

INSTANTIATE_TEST_SUITE_P(AllTypes, TiffStackRoundTrip,
                         ::testing::Combine(::testing::Values(dic::SampleType::kUInt8, dic::SampleType::kUInt16,
                                                              dic::SampleType::kFloat32),
                                            ::testing::Values(dic::TiffCompression::kNone,
                                                              dic::TiffCompression::kDeflate,
                                                              dic::TiffCompression::kLzw)),
                         [](const ::testing::TestParamInfo<TypeAndCompression>& p) {
                           return std::string(dic::ToString(std::get<0>(p.param))) + "_" +
                                  dic::ToString(std::get<1>(p.param));
                         });

TEST(TiffStack, ReadsPagesWrittenByLibtiffInEveryLayout) {
  TempDir tmp;
  struct Case {
    const char* name;
    TiffSpec spec;
  };
  std::vector<Case> cases;
  TiffSpec base;
  base.width = 40;
  base.height = 35;
  base.pages = 4;
  cases.push_back({"uint8", base});
  TiffSpec s16 = base;
  s16.bits = 16;
  cases.push_back({"uint16", s16});
  TiffSpec s16be = s16;
  s16be.big_endian = true;
  cases.push_back({"uint16 big-endian", s16be});
  TiffSpec f32 = base;
  f32.bits = 32;
  f32.sample_format = SAMPLEFORMAT_IEEEFP;
  cases.push_back({"float32", f32});
  TiffSpec f32be = f32;
  f32be.big_endian = true;
  cases.push_back({"float32 big-endian", f32be});
  TiffSpec tiled = s16;
  tiled.tile = 16;
  cases.push_back({"tiled uint16", tiled});
  TiffSpec strips = base;
  strips.rows_per_strip = 3;
  strips.compression = COMPRESSION_LZW;
  cases.push_back({"lzw strips of 3 rows", strips});
  TiffSpec packbits = base;
  packbits.compression = COMPRESSION_PACKBITS;
  cases.push_back({"packbits", packbits});

  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string path = tmp.file(std::string(c.name) + ".tif");
    WriteTiff(path, c.spec);
    const dic::Volume v = dic::LoadTiffStack(path);
    ExpectPattern(v, c.spec);
    EXPECT_EQ(v.spacing_source, dic::SpacingSource::kDefault);
  }
}

TEST(TiffStack, InvertsMinIsWhiteAndSaysSo) {
  TempDir tmp;
  TiffSpec spec;
  spec.photometric = PHOTOMETRIC_MINISWHITE;
  WriteTiff(tmp.file("w.tif"), spec);
  const dic::Volume v = dic::LoadVolume(tmp.file("w.tif"));
  ExpectPattern(v, spec, [](double x) { return 255.0 - x; });
  ASSERT_FALSE(v.load_notes.empty());
  EXPECT_NE(v.load_notes[0].find("MinIsWhite"), std::string::npos);
}

TEST(TiffSpacing, ComesFromResolutionTagsInCentimetresOrInches) {
  TempDir tmp;
  TiffSpec cm;
  cm.x_resolution = 100.0f;  // pixels per cm: 0.1 mm
  cm.y_resolution = 50.0f;   // 0.2 mm
  cm.resolution_unit = RESUNIT_CENTIMETER;
  WriteTiff(tmp.file("cm.tif"), cm);
  dic::Volume v = dic::LoadVolume(tmp.file("cm.tif"));
  EXPECT_EQ(v.spacing_source, dic::SpacingSource::kTiffResolution);
  EXPECT_NEAR(v.spacing_mm[0], 0.1, 1e-9);
  EXPECT_NEAR(v.spacing_mm[1], 0.2, 1e-9);
  EXPECT_NEAR(v.spacing_mm[2], 0.1, 1e-9);  // no slice pitch in TIFF tags: taken equal to x

  TiffSpec inch = cm;
  inch.x_resolution = inch.y_resolution = 254.0f;  // 0.1 mm
  inch.resolution_unit = RESUNIT_INCH;
  WriteTiff(tmp.file("inch.tif"), inch);
  v = dic::LoadVolume(tmp.file("inch.tif"));
  EXPECT_NEAR(v.spacing_mm[0], 0.1, 1e-9);
  EXPECT_NEAR(v.spacing_mm[1], 0.1, 1e-9);
}

TEST(TiffSpacing, ComesFromImageJDescriptionWithSliceSpacing) {
  TempDir tmp;
  TiffSpec spec;
  spec.pages = 3;
  spec.x_resolution = spec.y_resolution = 1.0f / 40.0f;  // 40 microns per pixel
  spec.resolution_unit = RESUNIT_NONE;
  spec.description = "ImageJ=1.53t\nimages=3\nslices=3\nunit=micron\nspacing=55\nloop=false\n";
  WriteTiff(tmp.file("ij.tif"), spec);
  const dic::Volume v = dic::LoadVolume(tmp.file("ij.tif"));
  EXPECT_EQ(v.spacing_source, dic::SpacingSource::kImageJ);
  EXPECT_NEAR(v.spacing_mm[0], 0.040, 1e-7);
  EXPECT_NEAR(v.spacing_mm[1], 0.040, 1e-7);
  EXPECT_NEAR(v.spacing_mm[2], 0.055, 1e-9);
}

TEST(TiffSpacing, OverrideWinsOverMetadata) {
  TempDir tmp;
  TiffSpec spec;
  spec.x_resolution = spec.y_resolution = 100.0f;
  spec.resolution_unit = RESUNIT_CENTIMETER;
  WriteTiff(tmp.file("a.tif"), spec);
  dic::LoadOptions options;
  options.spacing_mm = std::array<double, 3>{0.05, 0.05, 0.2};
  const dic::Volume v = dic::LoadVolume(tmp.file("a.tif"), options);
  EXPECT_EQ(v.spacing_source, dic::SpacingSource::kUser);
  EXPECT_EQ(v.spacing_mm, (std::array<double, 3>{0.05, 0.05, 0.2}));
  EXPECT_TRUE(v.load_notes.empty());
}

TEST(TiffSliceFolder, LoadsLibtiffSlicesInNaturalOrder) {
  TempDir tmp;
  TiffSpec spec;
  spec.bits = 16;
  // Slice i carries the pattern of page i, under names whose plain text sort would scramble them.
  for (uint32_t i = 0; i < 12; ++i) {
    TiffSpec slice = spec;
    slice.page_offset = i;
    WriteTiff(tmp.file("s_" + std::to_string(i) + ".tif"), slice);
  }
  WriteFileBytes(tmp.file("notes.txt"), {'h', 'i'});  // other files are ignored
  const dic::Volume v = dic::LoadVolume(tmp.path());
  EXPECT_EQ(v.source_type, dic::SampleType::kUInt16);
  spec.pages = 12;
  ExpectPattern(v, spec);
}

TEST(TiffSliceFolder, RoundTripsThroughTheSliceWriterInOrder) {
  TempDir tmp;
  dic::Volume v = ctdic_test::PatternVolume({20, 10, 13}, 255);
  for (int64_t z = 0; z < v.nz(); ++z) v(0, 0, z) = static_cast<float>(z);  // a slice index stamp
  v.spacing_mm = {0.2, 0.2, 0.2};
  const std::string dir = tmp.file("slices");
  dic::SaveOptions save;
  save.sample_type = dic::SampleType::kUInt8;
  dic::SaveTiffSliceFolder(v, dir, "s_", save);
  EXPECT_EQ(ctdic_test::ListDir(dir).size(), 13u);
  const dic::Volume back = dic::LoadVolume(dir);
  ASSERT_EQ(back.dims(), v.dims());
  for (int64_t z = 0; z < v.nz(); ++z) EXPECT_EQ(back(0, 0, z), static_cast<float>(z));
  for (int64_t i = 0; i < v.voxel_count(); ++i) ASSERT_EQ(back.data()[i], v.data()[i]);
  EXPECT_NEAR(back.spacing_mm[0], 0.2, 1e-6);
}

TEST(TiffSliceFolder, OrdersTenAndMoreSlicesByNumberNotByText) {
  TempDir tmp;
  dic::Volume v({8, 8, 1});
  for (int i = 0; i < 12; ++i) {
    v(0, 0, 0) = static_cast<float>(i);
    dic::SaveOptions save;
    save.sample_type = dic::SampleType::kUInt8;
    dic::SaveTiffStack(v, tmp.file("s_" + std::to_string(i) + ".tif"), save);
  }
  const dic::Volume back = dic::LoadVolume(tmp.path());
  ASSERT_EQ(back.nz(), 12);
  for (int z = 0; z < 12; ++z) EXPECT_EQ(back(0, 0, z), static_cast<float>(z)) << "slice " << z;
}

TEST(TiffProgress, ReportsEveryPageUpToOne) {
  TempDir tmp;
  TiffSpec spec;
  spec.pages = 7;
  WriteTiff(tmp.file("p.tif"), spec);
  std::vector<double> seen;
  dic::LoadOptions options;
  options.progress = [&seen](double f) { seen.push_back(f); };
  dic::LoadVolume(tmp.file("p.tif"), options);
  ASSERT_EQ(seen.size(), 7u);
  EXPECT_DOUBLE_EQ(seen.back(), 1.0);
  EXPECT_TRUE(std::is_sorted(seen.begin(), seen.end()));
}

TEST(TiffWriter, RefusesValuesOutsideTheIntegerRangeAndLeavesNoFile) {
  TempDir tmp;
  dic::Volume v({8, 8, 4});
  v(7, 7, 3) = 300.0f;
  dic::SaveOptions save;
  save.sample_type = dic::SampleType::kUInt8;
  EXPECT_THROW(dic::SaveTiffStack(v, tmp.file("x.tif"), save), dic::VolumeIoError);
  v(7, 7, 3) = std::nanf("");
  EXPECT_THROW(dic::SaveVolume(v, tmp.file("x.tif"), save), dic::VolumeIoError);
  EXPECT_TRUE(ctdic_test::ListDir(tmp.path()).empty());
  // As float32 the NaN is kept.
  save.sample_type = dic::SampleType::kFloat32;
  dic::SaveVolume(v, tmp.file("x.tif"), save);
  EXPECT_TRUE(std::isnan(dic::LoadVolume(tmp.file("x.tif"))(7, 7, 3)));
}

}  // namespace
