// PNG files of 8-bit pictures (maps, figures), written and read with zlib alone: the image codecs of
// a general library would load about a hundred shared libraries into every ct-dic process.
#pragma once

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

// Rows of pixels held elsewhere, `stride` bytes apart, in the channel order of PngImage.
struct PngView {
  int width = 0;
  int height = 0;
  int channels = 0;
  const uint8_t* pixels = nullptr;
  std::size_t stride = 0;
};

// The rows of an 8-bit picture with OpenCV's interface (rows, cols, channels(), ptr<uint8_t>(row)),
// without this header depending on OpenCV; `m` must outlive the view.
template <class Mat>
PngView PngViewOf(const Mat& m) {
  PngView view;
  view.width = m.cols;
  view.height = m.rows;
  view.channels = m.channels();
  view.pixels = m.template ptr<uint8_t>(0);
  view.stride = m.rows > 1 ? static_cast<std::size_t>(m.template ptr<uint8_t>(1) - view.pixels)
                           : static_cast<std::size_t>(m.cols) * static_cast<std::size_t>(view.channels);
  return view;
}

// Writes `image` to `path`. Throws VolumeIoError naming the file where it cannot be written, or where
// the image is empty or has another channel count.
void WritePng(const std::string& path, const PngView& image);
// The same for pixels held in a PngImage.
void WritePng(const std::string& path, const PngImage& image);

// Reads an 8-bit, non-interlaced PNG of grey, grey and alpha, RGB or RGBA pixels (what WritePng and
// most programs write) as BGR (3 channels). Throws VolumeIoError naming the file and the reason for
// anything else, a truncated file or a corrupt one.
PngImage ReadPng(const std::string& path);

}  // namespace dic
