// PNG files written and read with zlib alone: round trips, a file made another way (every row
// filter, RGBA, chunks split), and broken files refused with the file and the reason.
#include <gtest/gtest.h>
#include <zlib.h>

#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "dic/png_io.hpp"
#include "dic/volume_io.hpp"
#include "test_support.hpp"

namespace {

dic::PngImage Gradient(int width, int height, int channels) {
  dic::PngImage image;
  image.width = width;
  image.height = height;
  image.channels = channels;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      for (int c = 0; c < channels; ++c) image.pixels.push_back(static_cast<uint8_t>((x * 7 + y * 13 + c * 50) % 256));
    }
  }
  return image;
}

std::vector<uint8_t> ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void WriteBytes(const std::string& path, const std::vector<uint8_t>& bytes) {
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()),
                                              static_cast<std::streamsize>(bytes.size()));
}

void Big32(std::vector<uint8_t>* out, uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) out->push_back(static_cast<uint8_t>(v >> s));
}

void Chunk(std::vector<uint8_t>* out, const std::string& type, const std::vector<uint8_t>& data) {
  Big32(out, static_cast<uint32_t>(data.size()));
  std::vector<uint8_t> body(type.begin(), type.end());
  body.insert(body.end(), data.begin(), data.end());
  out->insert(out->end(), body.begin(), body.end());
  Big32(out, static_cast<uint32_t>(crc32(0L, body.data(), static_cast<uInt>(body.size()))));
}

std::string ReasonOf(const std::string& path) {
  try {
    dic::ReadPng(path);
  } catch (const dic::VolumeIoError& e) {
    EXPECT_EQ(e.path(), path);
    return e.reason();
  }
  return "read without an error";
}

TEST(Png, GreyBgrAndBgraRoundTripAsBgr) {
  ctdic_test::TempDir tmp;
  for (const int channels : {1, 3, 4}) {
    SCOPED_TRACE(channels);
    const dic::PngImage image = Gradient(37, 11, channels);
    const std::string path = tmp.file("g" + std::to_string(channels) + ".png");
    dic::WritePng(path, image);
    const dic::PngImage back = dic::ReadPng(path);
    ASSERT_EQ(back.width, 37);
    ASSERT_EQ(back.height, 11);
    ASSERT_EQ(back.channels, 3);
    for (int i = 0; i < 37 * 11; ++i) {
      for (int c = 0; c < 3; ++c) {
        const uint8_t expected = image.pixels[static_cast<std::size_t>(i * channels + (channels == 1 ? 0 : c))];
        ASSERT_EQ(back.pixels[static_cast<std::size_t>(i * 3 + c)], expected) << "pixel " << i << " channel " << c;
      }
    }
  }
}

// RGBA rows, each under another of PNG's five filters, the pixels split over two IDAT chunks and a
// text chunk between: what an image program may write.
TEST(Png, ReadsEveryRowFilterAndSplitData) {
  ctdic_test::TempDir tmp;
  const int width = 9;
  const int height = 10;
  const dic::PngImage rgba = Gradient(width, height, 4);  // taken as R, G, B, A
  const int bpp = 4;
  const std::size_t row = static_cast<std::size_t>(width) * bpp;
  std::vector<uint8_t> raw;
  const auto px = [&](int y, std::size_t i) -> int { return y < 0 ? 0 : rgba.pixels[y * row + i]; };
  for (int y = 0; y < height; ++y) {
    const int filter = y % 5;
    raw.push_back(static_cast<uint8_t>(filter));
    for (std::size_t i = 0; i < row; ++i) {
      const int a = i >= bpp ? px(y, i - bpp) : 0;
      const int b = px(y - 1, i);
      const int c = i >= bpp ? px(y - 1, i - bpp) : 0;
      int predicted = 0;
      if (filter == 1) predicted = a;
      if (filter == 2) predicted = b;
      if (filter == 3) predicted = (a + b) / 2;
      if (filter == 4) {
        const int p = a + b - c;
        const int pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
        predicted = (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
      }
      raw.push_back(static_cast<uint8_t>(px(y, i) - predicted));
    }
  }
  uLongf size = compressBound(static_cast<uLong>(raw.size()));
  std::vector<uint8_t> packed(size);
  ASSERT_EQ(compress2(packed.data(), &size, raw.data(), static_cast<uLong>(raw.size()), 9), Z_OK);
  packed.resize(size);
  std::vector<uint8_t> file = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  std::vector<uint8_t> header;
  Big32(&header, width);
  Big32(&header, height);
  header.insert(header.end(), {8, 6, 0, 0, 0});
  Chunk(&file, "IHDR", header);
  const std::size_t half = packed.size() / 2;
  Chunk(&file, "IDAT", std::vector<uint8_t>(packed.begin(), packed.begin() + static_cast<std::ptrdiff_t>(half)));
  Chunk(&file, "tEXt", std::vector<uint8_t>{'a', 0, 'b'});
  Chunk(&file, "IDAT", std::vector<uint8_t>(packed.begin() + static_cast<std::ptrdiff_t>(half), packed.end()));
  Chunk(&file, "IEND", {});
  const std::string path = tmp.file("filters.png");
  WriteBytes(path, file);
  const dic::PngImage back = dic::ReadPng(path);
  ASSERT_EQ(back.width, width);
  ASSERT_EQ(back.height, height);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      for (int c = 0; c < 3; ++c) {
        // BGR out of RGB(A) in.
        ASSERT_EQ(back.pixels[(static_cast<std::size_t>(y) * width + x) * 3 + c], px(y, x * 4 + (2 - c)))
            << "row " << y << " (filter " << y % 5 << "), column " << x;
      }
    }
  }
}

TEST(Png, BrokenFilesAreRefusedWithTheFileAndTheReason) {
  ctdic_test::TempDir tmp;
  const std::string good = tmp.file("good.png");
  dic::WritePng(good, Gradient(20, 20, 3));
  const std::vector<uint8_t> bytes = ReadBytes(good);

  const std::string truncated = tmp.file("truncated.png");
  WriteBytes(truncated, std::vector<uint8_t>(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(bytes.size() / 2)));
  EXPECT_NE(ReasonOf(truncated).find("truncated"), std::string::npos) << ReasonOf(truncated);

  std::vector<uint8_t> flipped = bytes;
  flipped[flipped.size() / 2] ^= 0x55;
  const std::string corrupt = tmp.file("corrupt.png");
  WriteBytes(corrupt, flipped);
  EXPECT_NE(ReasonOf(corrupt).find("corrupt"), std::string::npos) << ReasonOf(corrupt);

  const std::string text = tmp.file("text.png");
  WriteBytes(text, {'h', 'e', 'l', 'l', 'o', ' ', 'p', 'n', 'g', '\n'});
  EXPECT_NE(ReasonOf(text).find("not a PNG"), std::string::npos) << ReasonOf(text);

  EXPECT_NE(ReasonOf(tmp.file("missing.png")).find("cannot open"), std::string::npos);

  const std::string nowhere = tmp.file("no/such/folder/map.png");
  try {
    dic::WritePng(nowhere, Gradient(4, 4, 3));
    FAIL() << "a PNG was written into a folder that does not exist";
  } catch (const dic::VolumeIoError& e) {
    EXPECT_EQ(e.path(), nowhere);
  }
  dic::PngImage two_channels = Gradient(4, 4, 2);
  EXPECT_THROW(dic::WritePng(tmp.file("two.png"), two_channels), dic::VolumeIoError);
}

}  // namespace
