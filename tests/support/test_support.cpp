#include "test_support.hpp"

#include <sys/wait.h>
#include <tiffio.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>

namespace ctdic_test {

namespace fs = std::filesystem;

TempDir::TempDir() {
  const char* base = std::getenv("TMPDIR");
  std::string pattern = std::string(base && *base ? base : "/tmp") + "/ctdic-test-XXXXXX";
  std::vector<char> buffer(pattern.begin(), pattern.end());
  buffer.push_back('\0');
  if (mkdtemp(buffer.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
  path_ = buffer.data();
}

TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

double PatternValue(const TiffSpec& spec, uint32_t x, uint32_t y, uint32_t page) {
  const double v = (x * 7 + y * 13 + page * 29) % 251;
  if (spec.sample_format == SAMPLEFORMAT_IEEEFP) return v * 0.5 - 20.25;
  if (spec.bits == 16) return v * 257.0 + (x % 3);
  if (spec.bits == 1) return (x + y) % 2;
  return v;
}

void WriteTiff(const std::string& path, const TiffSpec& spec) {
  TIFF* tif = TIFFOpen(path.c_str(), spec.big_endian ? "wb" : "wl");
  if (tif == nullptr) throw std::runtime_error("cannot create " + path);
  const uint32_t bytes_per_sample = spec.bits >= 8 ? spec.bits / 8u : 1u;
  for (uint32_t p = 0; p < spec.pages; ++p) {
    TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, spec.width);
    TIFFSetField(tif, TIFFTAG_IMAGELENGTH, spec.height);
    TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, spec.bits);
    TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, spec.samples);
    TIFFSetField(tif, TIFFTAG_SAMPLEFORMAT, spec.sample_format);
    TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, spec.photometric);
    TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
    TIFFSetField(tif, TIFFTAG_COMPRESSION, spec.compression);
    if (spec.photometric == PHOTOMETRIC_PALETTE) {
      std::vector<uint16_t> map(size_t{1} << spec.bits);
      for (size_t i = 0; i < map.size(); ++i) map[i] = static_cast<uint16_t>(i * 257);
      TIFFSetField(tif, TIFFTAG_COLORMAP, map.data(), map.data(), map.data());
    }
    if (spec.x_resolution > 0) {
      TIFFSetField(tif, TIFFTAG_XRESOLUTION, spec.x_resolution);
      TIFFSetField(tif, TIFFTAG_YRESOLUTION, spec.y_resolution);
    }
    if (spec.resolution_unit != 0) TIFFSetField(tif, TIFFTAG_RESOLUTIONUNIT, spec.resolution_unit);
    if (!spec.description.empty() && p == 0) TIFFSetField(tif, TIFFTAG_IMAGEDESCRIPTION, spec.description.c_str());
    if (spec.pages > 1) TIFFSetField(tif, TIFFTAG_SUBFILETYPE, FILETYPE_PAGE);

    // One row of samples (packed for 1-bit).
    const auto fill_row = [&](uint32_t y, uint32_t x0, uint32_t count, uint8_t* out) {
      for (uint32_t i = 0; i < count; ++i) {
        const uint32_t x = x0 + i;
        const double v = x < spec.width ? PatternValue(spec, x, y, p + spec.page_offset) : 0.0;
        for (uint16_t s = 0; s < spec.samples; ++s) {
          uint8_t* dst = out + (static_cast<size_t>(i) * spec.samples + s) * bytes_per_sample;
          if (spec.bits == 1) {
            if (v > 0) out[i / 8] |= static_cast<uint8_t>(0x80 >> (i % 8));
          } else if (spec.bits == 8) {
            *dst = static_cast<uint8_t>(v);
          } else if (spec.bits == 16) {
            const auto w = spec.sample_format == SAMPLEFORMAT_INT ? static_cast<uint16_t>(static_cast<int16_t>(v - 30000))
                                                                  : static_cast<uint16_t>(v);
            std::memcpy(dst, &w, 2);
          } else if (spec.bits == 32 && spec.sample_format == SAMPLEFORMAT_IEEEFP) {
            const auto f = static_cast<float>(v);
            std::memcpy(dst, &f, 4);
          } else if (spec.bits == 32) {
            const auto w = static_cast<uint32_t>(v);
            std::memcpy(dst, &w, 4);
          } else if (spec.bits == 64) {
            std::memcpy(dst, &v, 8);
          }
        }
      }
    };
    if (spec.tile > 0) {
      TIFFSetField(tif, TIFFTAG_TILEWIDTH, spec.tile);
      TIFFSetField(tif, TIFFTAG_TILELENGTH, spec.tile);
      const size_t row_bytes = static_cast<size_t>(spec.tile) * spec.samples * bytes_per_sample;
      std::vector<uint8_t> tile(row_bytes * spec.tile);
      for (uint32_t ty = 0; ty < spec.height; ty += spec.tile) {
        for (uint32_t tx = 0; tx < spec.width; tx += spec.tile) {
          std::fill(tile.begin(), tile.end(), 0);
          for (uint32_t r = 0; r < spec.tile && ty + r < spec.height; ++r) fill_row(ty + r, tx, spec.tile, &tile[r * row_bytes]);
          TIFFWriteTile(tif, tile.data(), tx, ty, 0, 0);
        }
      }
    } else {
      if (spec.rows_per_strip > 0) TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, spec.rows_per_strip);
      const size_t row_bytes = spec.bits == 1 ? (spec.width + 7) / 8
                                              : static_cast<size_t>(spec.width) * spec.samples * bytes_per_sample;
      std::vector<uint8_t> row(row_bytes);
      for (uint32_t y = 0; y < spec.height; ++y) {
        std::fill(row.begin(), row.end(), 0);
        fill_row(y, 0, spec.width, row.data());
        TIFFWriteScanline(tif, row.data(), y, 0);
      }
    }
    TIFFWriteDirectory(tif);
  }
  TIFFClose(tif);
}

dic::Volume PatternVolume(dic::Dims dims, double max_value) {
  dic::Volume v(dims);
  for (int64_t z = 0; z < dims.nz; ++z) {
    for (int64_t y = 0; y < dims.ny; ++y) {
      for (int64_t x = 0; x < dims.nx; ++x) {
        const double s = 0.5 + 0.25 * std::sin(0.7 * x + 0.3 * y) + 0.25 * std::cos(0.45 * z - 0.2 * x);
        v(x, y, z) = static_cast<float>(std::round(s * max_value));
      }
    }
  }
  return v;
}

std::vector<uint8_t> ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void WriteFileBytes(const std::string& path, const std::vector<uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

CommandResult RunCommand(const std::string& command_line) {
  TempDir tmp;
  const std::string out_file = tmp.file("out.txt");
  const std::string err_file = tmp.file("err.txt");
  const std::string command = command_line + " </dev/null >'" + out_file + "' 2>'" + err_file + "'";
  const int status = std::system(command.c_str());
  CommandResult result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  const auto read = [](const std::string& p) {
    const std::vector<uint8_t> b = ReadFileBytes(p);
    return std::string(b.begin(), b.end());
  };
  result.out = read(out_file);
  result.err = read(err_file);
  return result;
}

CommandResult RunCtDic(const std::string& args) {
  return RunCommand(std::string("'") + CTDIC_BINARY + "' " + args);
}

std::vector<std::string> ListDir(const std::string& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    names.push_back(it->path().filename().string());
  }
  return names;
}

dic::DisplacementField GridField(std::array<int64_t, 3> grid, std::array<int64_t, 3> origin, int step,
                                 const std::function<std::array<double, 3>(const std::array<double, 3>&)>& u) {
  dic::DisplacementField f;
  f.grid = grid;
  f.origin = origin;
  f.step = step;
  for (int64_t k = 0; k < grid[2]; ++k) {
    for (int64_t j = 0; j < grid[1]; ++j) {
      for (int64_t i = 0; i < grid[0]; ++i) {
        dic::PointResult p;
        p.position = {static_cast<double>(origin[0] + step * i), static_cast<double>(origin[1] + step * j),
                      static_cast<double>(origin[2] + step * k)};
        p.displacement = u(p.position);
        p.status = dic::PointStatus::kConverged;
        p.zncc = 1.0;
        p.predicted_error = 0.01;
        f.points.push_back(p);
      }
    }
  }
  return f;
}

std::string RealDataDir() {
  const char* env = std::getenv("CTDIC_REAL_DATA");
  if (env != nullptr && *env != '\0') return env;
  return CTDIC_REAL_DATA_DIR;
}

}  // namespace ctdic_test
