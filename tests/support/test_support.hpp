// Helpers for the tests: temporary folders, hand-made TIFF files, running the ct-dic binary.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "dic/correlation.hpp"
#include "dic/volume.hpp"

namespace ctdic_test {

// A fresh folder under $TMPDIR, removed with everything in it on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

// The layout of a TIFF written by WriteTiff; the defaults give an 8-bit greyscale page.
struct TiffSpec {
  uint32_t width = 16;
  uint32_t height = 12;
  uint32_t pages = 1;
  uint16_t bits = 8;
  uint16_t sample_format = 1;   // SAMPLEFORMAT_UINT
  uint16_t samples = 1;
  uint16_t photometric = 1;     // PHOTOMETRIC_MINISBLACK
  uint16_t compression = 1;     // COMPRESSION_NONE
  uint32_t tile = 0;            // 0: strips; else square tiles of this size (multiple of 16)
  uint32_t rows_per_strip = 0;  // 0: libtiff's default
  bool big_endian = false;
  float x_resolution = 0.0f;    // 0: no resolution tags
  float y_resolution = 0.0f;
  uint16_t resolution_unit = 0; // 0: tag not written
  std::string description;      // ImageDescription, empty: none
  uint32_t page_offset = 0;     // page number used by PatternValue for the first page
};

// Value written at (x, y, page) by WriteTiff, as a double in the sample's range.
double PatternValue(const TiffSpec& spec, uint32_t x, uint32_t y, uint32_t page);

// Writes a TIFF with libtiff directly (not through ct-dic), filled with PatternValue.
void WriteTiff(const std::string& path, const TiffSpec& spec);

// A volume filled with a smooth pattern plus a ramp, in 0..max_value.
dic::Volume PatternVolume(dic::Dims dims, double max_value);

std::vector<uint8_t> ReadFileBytes(const std::string& path);
void WriteFileBytes(const std::string& path, const std::vector<uint8_t>& bytes);

struct CommandResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};
// Runs `command_line` (a shell command) with no input and captures both streams.
CommandResult RunCommand(const std::string& command_line);
// Runs the ct-dic binary with `args` (a shell-quoted string) and captures both streams.
CommandResult RunCtDic(const std::string& args);

// Files and folders directly inside `dir`.
std::vector<std::string> ListDir(const std::string& dir);

// A grid of converged points (x fastest) at origin + step * (i, j, k), each displaced by u(position)
// (voxels), with ZNCC 1, predicted error 0.01 and zero shape-function gradient.
dic::DisplacementField GridField(std::array<int64_t, 3> grid, std::array<int64_t, 3> origin, int step,
                                 const std::function<std::array<double, 3>(const std::array<double, 3>&)>& u);

// Folder of the real CT data (../shared/data/real beside the checkout, or $CTDIC_REAL_DATA).
std::string RealDataDir();

}  // namespace ctdic_test
