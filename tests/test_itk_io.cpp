#include <gtest/gtest.h>

#include <fstream>
#include <tuple>

#include "dic/volume_io.hpp"
#include "test_support.hpp"

namespace {

using ctdic_test::TempDir;

using ExtensionAndType = std::tuple<std::string, dic::SampleType>;

class ItkRoundTrip : public ::testing::TestWithParam<ExtensionAndType> {};

TEST_P(ItkRoundTrip, KeepsVoxelsSpacingOriginAndSampleType) {
  const auto [ext, type] = GetParam();
  TempDir tmp;
  const double max_value = type == dic::SampleType::kUInt8 ? 255 : type == dic::SampleType::kUInt16 ? 65535 : 1;
  dic::Volume v = ctdic_test::PatternVolume({23, 17, 9}, max_value);
  v.spacing_mm = {0.1, 0.15, 0.3};
  v.origin_mm = {1.5, -2.0, 10.0};
  dic::SaveOptions save;
  save.sample_type = type;
  const std::string path = tmp.file("vol" + ext);
  dic::SaveVolume(v, path, save);
  EXPECT_EQ(ctdic_test::ListDir(tmp.path()).size(), 1u);

  const dic::Volume back = dic::LoadVolume(path);
  ASSERT_EQ(back.dims(), v.dims());
  EXPECT_EQ(back.source_type, type);
  EXPECT_EQ(back.spacing_source, dic::SpacingSource::kImageHeader);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(back.spacing_mm[a], v.spacing_mm[a], 1e-6) << "axis " << a;
    EXPECT_NEAR(back.origin_mm[a], v.origin_mm[a], 1e-5) << "axis " << a;
  }
  for (int64_t i = 0; i < v.voxel_count(); ++i) ASSERT_EQ(back.data()[i], v.data()[i]) << "voxel " << i;
}

INSTANTIATE_TEST_SUITE_P(AllFormats, ItkRoundTrip,
                         ::testing::Combine(::testing::Values(".mha", ".nrrd", ".nii", ".nii.gz"),
                                            ::testing::Values(dic::SampleType::kUInt8, dic::SampleType::kUInt16,
                                                              dic::SampleType::kFloat32)),
                         [](const ::testing::TestParamInfo<ExtensionAndType>& p) {
                           std::string ext = std::get<0>(p.param).substr(1);
                           for (char& c : ext) c = c == '.' ? '_' : c;
                           return ext + "_" + dic::ToString(std::get<1>(p.param));
                         });

// A MetaImage header with its raw data in a separate file, as many reconstruction programs write.
void WriteMhd(const std::string& dir, const std::string& element_type, int bytes, int channels = 1,
              int64_t raw_bytes = -1) {
  std::ofstream header(dir + "/scan.mhd");
  header << "ObjectType = Image\nNDims = 3\nDimSize = 6 5 4\nElementSpacing = 0.05 0.05 0.12\n"
         << "Offset = 0 0 0\nBinaryData = True\nBinaryDataByteOrderMSB = False\n";
  if (channels > 1) header << "ElementNumberOfChannels = " << channels << "\n";
  header << "ElementType = " << element_type << "\nElementDataFile = scan.raw\n";
  const int64_t full = 6 * 5 * 4 * int64_t{bytes} * channels;
  std::vector<uint8_t> raw(static_cast<size_t>(raw_bytes < 0 ? full : raw_bytes));
  for (size_t i = 0; i + 1 < raw.size(); i += static_cast<size_t>(bytes)) raw[i] = static_cast<uint8_t>(i / bytes);
  ctdic_test::WriteFileBytes(dir + "/scan.raw", raw);
}

TEST(MetaImageHeader, ReadsAnisotropicSpacingAndSignedShortsAsFloat) {
  TempDir tmp;
  WriteMhd(tmp.path(), "MET_SHORT", 2);
  const dic::Volume v = dic::LoadVolume(tmp.file("scan.mhd"));
  EXPECT_EQ(v.dims(), (dic::Dims{6, 5, 4}));
  EXPECT_NEAR(v.spacing_mm[2], 0.12, 1e-12);
  EXPECT_EQ(v(5, 0, 0), 5.0f);
  EXPECT_EQ(v(0, 1, 0), 6.0f);
  EXPECT_EQ(v.source_type, dic::SampleType::kFloat32);
  ASSERT_FALSE(v.load_notes.empty());
  EXPECT_NE(v.load_notes[0].find("converted"), std::string::npos);
}

TEST(MetaImageHeader, ReadsUnsignedCharAsUInt8) {
  TempDir tmp;
  WriteMhd(tmp.path(), "MET_UCHAR", 1);
  const dic::Volume v = dic::LoadVolume(tmp.file("scan.mhd"));
  EXPECT_EQ(v.source_type, dic::SampleType::kUInt8);
  EXPECT_EQ(v(3, 2, 1), static_cast<float>((3 + 6 * (2 + 5 * 1)) % 256));
}

TEST(MetaImageHeader, RefusesMultiChannelImages) {
  TempDir tmp;
  WriteMhd(tmp.path(), "MET_UCHAR", 1, 3);
  try {
    dic::LoadVolume(tmp.file("scan.mhd"));
    FAIL() << "a 3-channel image was accepted";
  } catch (const dic::VolumeIoError& e) {
    EXPECT_NE(e.reason().find("3 components"), std::string::npos) << e.what();
  }
}

TEST(MetaImageHeader, ReportsMissingVoxelDataAsAnError) {
  TempDir tmp;
  WriteMhd(tmp.path(), "MET_USHORT", 2, 1, 100);  // 240 bytes needed
  EXPECT_THROW(dic::LoadVolume(tmp.file("scan.mhd")), dic::VolumeIoError);
}

TEST(ItkReader, RefusesTruncatedFilesInEveryFormat) {
  TempDir tmp;
  const dic::Volume v = ctdic_test::PatternVolume({30, 20, 10}, 1000);
  for (const char* name : {"v.mha", "v.nrrd", "v.nii", "v.nii.gz"}) {
    SCOPED_TRACE(name);
    const std::string path = tmp.file(name);
    dic::SaveVolume(v, path);
    std::vector<uint8_t> bytes = ctdic_test::ReadFileBytes(path);
    bytes.resize(bytes.size() - 400);
    ctdic_test::WriteFileBytes(path, bytes);
    try {
      dic::LoadVolume(path);
      ADD_FAILURE() << "truncated " << name << " was accepted";
    } catch (const dic::VolumeIoError& e) {
      EXPECT_EQ(e.path(), path);
    }
  }
}

TEST(ItkWriter, RefusesMhdBecauseItsDataFileCannotBeWrittenAtomically) {
  TempDir tmp;
  dic::Volume v({4, 4, 4});
  EXPECT_THROW(dic::SaveVolume(v, tmp.file("x.mhd")), dic::VolumeIoError);
  EXPECT_TRUE(ctdic_test::ListDir(tmp.path()).empty());
}

TEST(ItkReader, RefusesAHeaderThatIsNotOne) {
  TempDir tmp;
  ctdic_test::WriteFileBytes(tmp.file("bad.nrrd"), {'h', 'e', 'l', 'l', 'o', '\n'});
  ctdic_test::WriteFileBytes(tmp.file("bad.nii"), std::vector<uint8_t>(400, 7));
  ctdic_test::WriteFileBytes(tmp.file("bad.mha"), {'x', '=', '1', '\n'});
  for (const char* name : {"bad.nrrd", "bad.nii", "bad.mha"}) {
    try {
      dic::LoadVolume(tmp.file(name));
      ADD_FAILURE() << name << " was accepted";
    } catch (const dic::VolumeIoError& e) {
      EXPECT_EQ(e.path(), tmp.file(name));
    }
  }
}

}  // namespace
