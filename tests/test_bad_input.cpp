// Every kind of bad scan gets a VolumeIoError naming the file and the reason.
#include <gtest/gtest.h>
#include <tiffio.h>

#include <filesystem>

#include "dic/volume_io.hpp"
#include "test_support.hpp"

namespace {

using ctdic_test::TempDir;
using ctdic_test::TiffSpec;
using ctdic_test::WriteTiff;

// Loads `path` and checks that the error names `blamed` (default: path) and contains `reason`.
void ExpectLoadError(const std::string& path, const std::string& reason, const std::string& blamed = "") {
  try {
    dic::LoadVolume(path);
    ADD_FAILURE() << path << " loaded, expected an error containing '" << reason << "'";
  } catch (const dic::VolumeIoError& e) {
    EXPECT_EQ(e.path(), blamed.empty() ? path : blamed);
    EXPECT_NE(e.reason().find(reason), std::string::npos) << "message: " << e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "wrong exception type for " << path << ": " << e.what();
  }
}

std::string ValidStack(const TempDir& tmp, const std::string& name, uint32_t pages = 6,
                       uint16_t compression = COMPRESSION_NONE) {
  TiffSpec spec;
  spec.width = 64;
  spec.height = 48;
  spec.pages = pages;
  spec.compression = compression;
  WriteTiff(tmp.file(name), spec);
  return tmp.file(name);
}

TEST(BadInput, MissingPath) {
  TempDir tmp;
  ExpectLoadError(tmp.file("nope.tif"), "no such file");
  ExpectLoadError(tmp.file("nope"), "no such file");
}

TEST(BadInput, EmptyFolder) {
  TempDir tmp;
  ExpectLoadError(tmp.path(), "empty");
}

TEST(BadInput, FolderWithoutTiffSlices) {
  TempDir tmp;
  ctdic_test::WriteFileBytes(tmp.file("readme.txt"), {'x'});
  ExpectLoadError(tmp.path(), "no TIFF slices");
}

TEST(BadInput, SlicesOfDifferentSizes) {
  TempDir tmp;
  TiffSpec a;
  WriteTiff(tmp.file("s_1.tif"), a);
  WriteTiff(tmp.file("s_2.tif"), a);
  TiffSpec b = a;
  b.width = 17;
  WriteTiff(tmp.file("s_10.tif"), b);
  ExpectLoadError(tmp.path(), "17 x 12", tmp.file("s_10.tif"));
}

TEST(BadInput, SlicesOfDifferentBitDepths) {
  TempDir tmp;
  TiffSpec a;
  WriteTiff(tmp.file("s_1.tif"), a);
  TiffSpec b = a;
  b.bits = 16;
  WriteTiff(tmp.file("s_2.tif"), b);
  ExpectLoadError(tmp.path(), "uint16", tmp.file("s_2.tif"));
}

TEST(BadInput, PagesOfDifferentSizesInOneStack) {
  TempDir tmp;
  // Two stacks glued page-wise: write with libtiff directly.
  TIFF* tif = TIFFOpen(tmp.file("mixed.tif").c_str(), "w");
  for (uint32_t p = 0; p < 2; ++p) {
    const uint32_t w = p == 0 ? 8 : 9;
    TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, w);
    TIFFSetField(tif, TIFFTAG_IMAGELENGTH, 4u);
    TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, 8);
    TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, 1);
    TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
    std::vector<uint8_t> row(w, 1);
    for (uint32_t y = 0; y < 4; ++y) TIFFWriteScanline(tif, row.data(), y, 0);
    TIFFWriteDirectory(tif);
  }
  TIFFClose(tif);
  ExpectLoadError(tmp.file("mixed.tif"), "page 2 is 9 x 4");
}

TEST(BadInput, TruncatedStack) {
  TempDir tmp;
  for (uint16_t compression : {COMPRESSION_NONE, COMPRESSION_ADOBE_DEFLATE}) {
    const std::string path = ValidStack(tmp, "t" + std::to_string(compression) + ".tif", 6, compression);
    std::vector<uint8_t> bytes = ctdic_test::ReadFileBytes(path);
    // libtiff writes each page's pixels before its directory: cutting at 60 % loses pixels and pages.
    for (double keep : {0.6, 0.3, 0.05}) {
      SCOPED_TRACE(keep);
      std::vector<uint8_t> cut(bytes.begin(), bytes.begin() + static_cast<long>(bytes.size() * keep));
      ctdic_test::WriteFileBytes(path, cut);
      try {
        const dic::Volume v = dic::LoadVolume(path);
        ADD_FAILURE() << "truncated file loaded as " << dic::ToString(v.dims());
      } catch (const dic::VolumeIoError& e) {
        EXPECT_EQ(e.path(), path);
      }
    }
  }
}

// An 8-bit single-page TIFF laid out as ImageJ writes them: directory first, pixels after it.
std::vector<uint8_t> DirectoryFirstTiff(uint16_t width, uint16_t height) {
  std::vector<uint8_t> b = {'I', 'I', 42, 0, 8, 0, 0, 0};
  const auto put16 = [&b](uint32_t v) {
    b.push_back(static_cast<uint8_t>(v));
    b.push_back(static_cast<uint8_t>(v >> 8));
  };
  const auto put32 = [&](uint32_t v) {
    put16(v & 0xffff);
    put16(v >> 16);
  };
  const uint32_t entries = 8;
  const uint32_t data_offset = 8 + 2 + entries * 12 + 4;
  const auto entry = [&](uint16_t tag, uint16_t type, uint32_t value) {
    put16(tag);
    put16(type);
    put32(1);
    if (type == 3) {
      put16(value);
      put16(0);
    } else {
      put32(value);
    }
  };
  put16(entries);
  entry(256, 3, width);
  entry(257, 3, height);
  entry(258, 3, 8);
  entry(259, 3, 1);
  entry(262, 3, 1);
  entry(273, 4, data_offset);
  entry(278, 3, height);
  entry(279, 4, uint32_t{width} * height);
  put32(0);
  for (uint32_t i = 0; i < uint32_t{width} * height; ++i) b.push_back(static_cast<uint8_t>(i));
  return b;
}

TEST(BadInput, TruncatedDirectoryFirstTiffSaysWhereTheDataEnds) {
  TempDir tmp;
  std::vector<uint8_t> bytes = DirectoryFirstTiff(100, 80);
  ctdic_test::WriteFileBytes(tmp.file("whole.tif"), bytes);
  const dic::Volume v = dic::LoadVolume(tmp.file("whole.tif"));
  EXPECT_EQ(v(99, 79, 0), static_cast<float>((99 + 100 * 79) % 256));
  bytes.resize(bytes.size() - 3000);
  ctdic_test::WriteFileBytes(tmp.file("cut.tif"), bytes);
  ExpectLoadError(tmp.file("cut.tif"), "runs to byte 8110 but the file has 5110 bytes");
}

TEST(BadInput, TruncatedAtTheLastPagesPixels) {
  TempDir tmp;
  TiffSpec spec;
  spec.width = 64;
  spec.height = 48;
  spec.pages = 1;
  WriteTiff(tmp.file("one.tif"), spec);
  std::vector<uint8_t> bytes = ctdic_test::ReadFileBytes(tmp.file("one.tif"));
  // Move the directory's claims past the end: drop 100 bytes of pixels from the middle.
  bytes.erase(bytes.begin() + 1000, bytes.begin() + 1100);
  ctdic_test::WriteFileBytes(tmp.file("one.tif"), bytes);
  EXPECT_THROW(dic::LoadVolume(tmp.file("one.tif")), dic::VolumeIoError);
}

TEST(BadInput, CorruptDirectory) {
  TempDir tmp;
  const std::string path = ValidStack(tmp, "c.tif", 3);
  std::vector<uint8_t> bytes = ctdic_test::ReadFileBytes(path);
  // Point the first directory offset (bytes 4..7) past the end of the file.
  bytes[4] = bytes[5] = bytes[6] = 0xff;
  bytes[7] = 0x7f;
  ctdic_test::WriteFileBytes(path, bytes);
  ExpectLoadError(path, "not a readable TIFF");
}

TEST(BadInput, TextFileNamedTif) {
  TempDir tmp;
  const std::string text = "this is not an image\n";
  ctdic_test::WriteFileBytes(tmp.file("notes.tif"), std::vector<uint8_t>(text.begin(), text.end()));
  ExpectLoadError(tmp.file("notes.tif"), "not a TIFF file");
}

TEST(BadInput, EmptyFile) {
  TempDir tmp;
  ctdic_test::WriteFileBytes(tmp.file("zero.tif"), {});
  ExpectLoadError(tmp.file("zero.tif"), "empty");
}

TEST(BadInput, RgbImage) {
  TempDir tmp;
  TiffSpec spec;
  spec.samples = 3;
  spec.photometric = PHOTOMETRIC_RGB;
  WriteTiff(tmp.file("rgb.tif"), spec);
  ExpectLoadError(tmp.file("rgb.tif"), "3 samples per pixel");
}

TEST(BadInput, PaletteImage) {
  TempDir tmp;
  TiffSpec spec;
  spec.photometric = PHOTOMETRIC_PALETTE;
  WriteTiff(tmp.file("palette.tif"), spec);
  ExpectLoadError(tmp.file("palette.tif"), "palette");
}

TEST(BadInput, UnsupportedSampleTypes) {
  TempDir tmp;
  struct Case {
    const char* name;
    uint16_t bits;
    uint16_t format;
    const char* reason;
  };
  const Case cases[] = {{"bilevel", 1, SAMPLEFORMAT_UINT, "1-bit"},
                        {"int16", 16, SAMPLEFORMAT_INT, "16-bit signed integer"},
                        {"uint32", 32, SAMPLEFORMAT_UINT, "32-bit unsigned integer"},
                        {"double", 64, SAMPLEFORMAT_IEEEFP, "64-bit floating point"}};
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    TiffSpec spec;
    spec.bits = c.bits;
    spec.sample_format = c.format;
    WriteTiff(tmp.file(std::string(c.name) + ".tif"), spec);
    ExpectLoadError(tmp.file(std::string(c.name) + ".tif"), c.reason);
  }
}

TEST(BadInput, MultiPageFileInsideASliceFolder) {
  TempDir tmp;
  ValidStack(tmp, "s_1.tif", 1);
  ValidStack(tmp, "s_2.tif", 3);
  ExpectLoadError(tmp.path(), "more than one page", tmp.file("s_2.tif"));
}

TEST(BadInput, CorruptSliceInAFolderIsNamed) {
  TempDir tmp;
  ValidStack(tmp, "s_1.tif", 1);
  ValidStack(tmp, "s_2.tif", 1);
  ctdic_test::WriteFileBytes(tmp.file("s_3.tif"), {'I', 'I', 42, 0, 0xff, 0xff, 0, 0});
  ExpectLoadError(tmp.path(), "not a readable TIFF", tmp.file("s_3.tif"));
}

TEST(BadInput, UnknownExtension) {
  TempDir tmp;
  ctdic_test::WriteFileBytes(tmp.file("scan.png"), {1, 2, 3});
  ExpectLoadError(tmp.file("scan.png"), "unrecognised file type");
}

}  // namespace
