// Helpers shared by the volume readers and writers (internal); io_common.cpp also holds the small
// public pieces every reader needs (VolumeIoError, NaturalLess, ParseSpacing) so that the TIFF reader
// builds without ITK (the fuzz target is built with clang, which Debian's ITK headers refuse).
#pragma once

#include <cstdint>
#include <string>

#include "dic/volume.hpp"
#include "dic/volume_io.hpp"

namespace dic::detail {

// Lower-case file extension including the dot (".tif"); ".nii.gz" counts as one extension.
std::string LowerExtension(const std::string& path);

// Throws VolumeIoError unless `path` names an existing regular file that is not empty.
void RequireReadableFile(const std::string& path);

// Throws VolumeIoError (naming `path`) if a volume of `dims` float voxels cannot fit in this
// machine's physical memory, or if the dimensions are not positive.
void RequireAllocatable(const std::string& path, const Dims& dims);

// Rounds finite floats into [0, max_value]; throws VolumeIoError naming `path` at the first voxel
// that is not finite or lies outside the range after rounding.
void ConvertToUnsigned(const float* in, int64_t count, double max_value, const std::string& path,
                       uint8_t* out8, uint16_t* out16);

// Writes to a temporary name beside the target and renames it on Commit(); if Commit() is never
// reached the temporary is removed (file or directory).
// Appends `v` as printf's "%.{precision}f" (fixed) or "%.{precision}g" (general) would write it, or
// "nan": std::to_chars promises the same digits, many times faster than the C library's printf.
void AppendFixed(std::string* out, double v, int precision);
void AppendGeneral(std::string* out, double v, int precision);

class AtomicOutput {
 public:
  explicit AtomicOutput(std::string target_path);
  ~AtomicOutput();
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  // The temporary path to write to; it keeps the target's extension so format detection by
  // name still works (".name.tmp-1234-0.nii.gz").
  const std::string& temp_path() const { return temp_path_; }
  const std::string& target_path() const { return target_path_; }
  // Renames the temporary onto the target (replacing a file, refusing to replace a directory).
  void Commit();

 private:
  std::string target_path_;
  std::string temp_path_;
  bool committed_ = false;
};

// Applies a user spacing override, recording its source.
void ApplySpacingOverride(const LoadOptions& options, Volume* volume);

}  // namespace dic::detail
