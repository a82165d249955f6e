// PNG files of 8-bit pictures (maps, figures), written and read with zlib alone: the image codecs of
// a general library would load about a hundred shared libraries into every ct-dic process.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace dic {

// Pixels row by row, `channels` bytes each in OpenCV's order: grey (1), BGR (3) or BGRA (4).
struct PngImage {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<uint8_t> pixels;
};

// The pixels of an 8-bit picture with OpenCV's interface (rows, cols, channels(), ptr<uint8_t>(row)),
// without this header depending on OpenCV.
template <class Mat>
PngImage PngImageOf(const Mat& m) {
  PngImage image;
  image.width = m.cols;
  image.height = m.rows;
  image.channels = m.channels();
  const std::size_t row_bytes = static_cast<std::size_t>(m.cols) * image.channels;
  image.pixels.resize(row_bytes * static_cast<std::size_t>(m.rows));
  for (int y = 0; y < m.rows; ++y) {
    const uint8_t* row = m.template ptr<uint8_t>(y);
    std::copy(row, row + row_bytes, image.pixels.begin() + static_cast<std::ptrdiff_t>(row_bytes * y));
  }
  return image;
}

// Writes `image` to `path`. Throws VolumeIoError naming the file where it cannot be written, or where
// the image is empty or has another channel count.
void WritePng(const std::string& path, const PngImage& image);

// Reads an 8-bit, non-interlaced PNG of grey, grey and alpha, RGB or RGBA pixels (what WritePng and
// most programs write) as BGR (3 channels). Throws VolumeIoError naming the file and the reason for
// anything else, a truncated file or a corrupt one.
PngImage ReadPng(const std::string& path);

}  // namespace dic
