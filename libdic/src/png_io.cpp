#include "dic/png_io.hpp"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>

#include "dic/volume_io.hpp"

namespace dic {
namespace {

constexpr std::array<uint8_t, 8> kSignature = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};

void PutBig32(std::vector<uint8_t>* out, uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8) out->push_back(static_cast<uint8_t>(v >> shift));
}

uint32_t GetBig32(const uint8_t* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | uint32_t{p[3]};
}

void PutChunk(std::vector<uint8_t>* out, const char type[4], const uint8_t* data, std::size_t size) {
  PutBig32(out, static_cast<uint32_t>(size));
  const std::size_t start = out->size();
  out->insert(out->end(), type, type + 4);
  out->insert(out->end(), data, data + size);
  const uLong crc = crc32(0L, out->data() + start, static_cast<uInt>(size + 4));
  PutBig32(out, static_cast<uint32_t>(crc));
}

int Paeth(int a, int b, int c) {
  const int p = a + b - c;
  const int pa = std::abs(p - a);
  const int pb = std::abs(p - b);
  const int pc = std::abs(p - c);
  if (pa <= pb && pa <= pc) return a;
  return pb <= pc ? b : c;
}

// Undoes a row's filter in place; `previous` is the row above (zeros for the first).
bool Unfilter(int type, uint8_t* row, const uint8_t* previous, std::size_t bytes, int pixel) {
  for (std::size_t i = 0; i < bytes; ++i) {
    const int a = i >= static_cast<std::size_t>(pixel) ? row[i - pixel] : 0;
    const int b = previous[i];
    const int c = i >= static_cast<std::size_t>(pixel) ? previous[i - pixel] : 0;
    int predicted = 0;
    switch (type) {
      case 0:
        break;
      case 1:
        predicted = a;
        break;
      case 2:
        predicted = b;
        break;
      case 3:
        predicted = (a + b) / 2;
        break;
      case 4:
        predicted = Paeth(a, b, c);
        break;
      default:
        return false;
    }
    row[i] = static_cast<uint8_t>(row[i] + predicted);
  }
  return true;
}

}  // namespace

void WritePng(const std::string& path, const PngView& image) {
  const int n = image.channels;
  if (image.width <= 0 || image.height <= 0 || (n != 1 && n != 3 && n != 4) || image.pixels == nullptr) {
    throw VolumeIoError(path, "cannot write a PNG of this image (empty, or not 1, 3 or 4 channels of 8 bits)");
  }
  const std::size_t row_bytes = static_cast<std::size_t>(image.width) * n;
  // Rows filtered by "Sub" (each byte less the one a pixel to its left), deflated row by row at the
  // fastest level: the maps are mostly flat colour, which the filter turns into runs of zeros.
  z_stream z{};
  if (deflateInit2(&z, Z_BEST_SPEED, Z_DEFLATED, 15, 8, Z_DEFAULT_STRATEGY) != Z_OK) {
    throw VolumeIoError(path, "cannot start zlib");
  }
  std::vector<uint8_t> packed;
  std::vector<uint8_t> row(row_bytes + 1);
  std::vector<uint8_t> buffer(std::size_t{1} << 16);
  const auto pump = [&](int flush) {
    int status = Z_OK;
    do {
      z.next_out = buffer.data();
      z.avail_out = static_cast<uInt>(buffer.size());
      status = deflate(&z, flush);
      packed.insert(packed.end(), buffer.data(), buffer.data() + (buffer.size() - z.avail_out));
    } while (z.avail_out == 0);
    return status;
  };
  for (int y = 0; y < image.height; ++y) {
    const uint8_t* from = image.pixels + static_cast<std::size_t>(y) * image.stride;
    row[0] = 1;  // Sub
    uint8_t* to = row.data() + 1;
    for (std::size_t i = 0; i < row_bytes; i += static_cast<std::size_t>(n)) {
      for (int c = 0; c < n; ++c) {
        // PNG's order is RGB(A); the image's is BGR(A).
        const int from_channel = (n >= 3 && c < 3) ? 2 - c : c;
        const uint8_t v = from[i + static_cast<std::size_t>(from_channel)];
        const uint8_t left = i >= static_cast<std::size_t>(n) ? from[i - n + static_cast<std::size_t>(from_channel)] : 0;
        to[i + static_cast<std::size_t>(c)] = static_cast<uint8_t>(v - left);
      }
    }
    z.next_in = row.data();
    z.avail_in = static_cast<uInt>(row.size());
    pump(Z_NO_FLUSH);
  }
  const int finished = pump(Z_FINISH);
  deflateEnd(&z);
  if (finished != Z_STREAM_END) throw VolumeIoError(path, "cannot compress the PNG's pixels");
  std::vector<uint8_t> file(kSignature.begin(), kSignature.end());
  std::vector<uint8_t> header;
  PutBig32(&header, static_cast<uint32_t>(image.width));
  PutBig32(&header, static_cast<uint32_t>(image.height));
  const uint8_t colour_type = n == 1 ? 0 : (n == 3 ? 2 : 6);
  for (uint8_t b : {uint8_t{8}, colour_type, uint8_t{0}, uint8_t{0}, uint8_t{0}}) header.push_back(b);
  PutChunk(&file, "IHDR", header.data(), header.size());
  PutChunk(&file, "IDAT", packed.data(), packed.size());
  PutChunk(&file, "IEND", nullptr, 0);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(file.data()), static_cast<std::streamsize>(file.size()));
  out.close();
  if (!out) throw VolumeIoError(path, "cannot write the PNG");
}

void WritePng(const std::string& path, const PngImage& image) {
  if (image.pixels.size() != static_cast<std::size_t>(std::max(image.width, 0)) * std::max(image.height, 0) *
                                 std::max(image.channels, 0)) {
    throw VolumeIoError(path, "cannot write a PNG of this image (its pixels do not fill its size)");
  }
  WritePng(path, PngView{image.width, image.height, image.channels, image.pixels.data(),
                         static_cast<std::size_t>(image.width) * std::max(image.channels, 0)});
}

PngImage ReadPng(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw VolumeIoError(path, "cannot open the PNG");
  const std::vector<uint8_t> file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (file.size() < kSignature.size() || !std::equal(kSignature.begin(), kSignature.end(), file.begin())) {
    throw VolumeIoError(path, "not a PNG file");
  }
  int width = 0;
  int height = 0;
  int source_channels = 0;
  bool ended = false;
  std::vector<uint8_t> packed;
  std::size_t at = kSignature.size();
  while (at + 12 <= file.size() && !ended) {
    const uint32_t size = GetBig32(file.data() + at);
    if (size > file.size() - at - 12) break;
    const uint8_t* type = file.data() + at + 4;
    const uint8_t* data = type + 4;
    if (GetBig32(data + size) != static_cast<uint32_t>(crc32(0L, type, size + 4))) {
      throw VolumeIoError(path, "corrupt PNG (a chunk's checksum does not match)");
    }
    if (std::memcmp(type, "IHDR", 4) == 0 && size == 13) {
      width = static_cast<int>(GetBig32(data));
      height = static_cast<int>(GetBig32(data + 4));
      const int depth = data[8];
      const int colour = data[9];
      const int interlace = data[12];
      source_channels = colour == 0 ? 1 : colour == 4 ? 2 : colour == 2 ? 3 : colour == 6 ? 4 : 0;
      if (depth != 8 || source_channels == 0 || interlace != 0 || width <= 0 || height <= 0) {
        throw VolumeIoError(path, "unsupported PNG: only 8-bit grey, grey and alpha, RGB or RGBA, not interlaced");
      }
    } else if (std::memcmp(type, "IDAT", 4) == 0) {
      packed.insert(packed.end(), data, data + size);
    } else if (std::memcmp(type, "IEND", 4) == 0) {
      ended = true;
    }
    at += 12 + size;
  }
  if (!ended || source_channels == 0) throw VolumeIoError(path, "truncated PNG (no image header or no end)");
  const std::size_t row_bytes = static_cast<std::size_t>(width) * source_channels;
  std::vector<uint8_t> raw((row_bytes + 1) * height);
  uLongf raw_size = static_cast<uLongf>(raw.size());
  if (uncompress(raw.data(), &raw_size, packed.data(), static_cast<uLong>(packed.size())) != Z_OK ||
      raw_size != raw.size()) {
    throw VolumeIoError(path, "corrupt PNG (its pixels do not decompress to the image's size)");
  }
  PngImage image;
  image.width = width;
  image.height = height;
  image.channels = 3;
  image.pixels.resize(static_cast<std::size_t>(width) * height * 3);
  std::vector<uint8_t> zeros(row_bytes, 0);
  for (int y = 0; y < height; ++y) {
    uint8_t* row = raw.data() + y * (row_bytes + 1) + 1;
    const uint8_t* previous = y == 0 ? zeros.data() : row - (row_bytes + 1);
    if (!Unfilter(row[-1], row, previous, row_bytes, source_channels)) {
      throw VolumeIoError(path, "corrupt PNG (unknown row filter)");
    }
    uint8_t* to = image.pixels.data() + static_cast<std::size_t>(y) * width * 3;
    for (int x = 0; x < width; ++x) {
      const uint8_t* p = row + x * source_channels;
      if (source_channels <= 2) {
        to[3 * x] = to[3 * x + 1] = to[3 * x + 2] = p[0];
      } else {
        to[3 * x] = p[2];
        to[3 * x + 1] = p[1];
        to[3 * x + 2] = p[0];
      }
    }
  }
  return image;
}

}  // namespace dic
