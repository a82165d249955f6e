// Loading and saving CT volumes.
//
// Read:  a folder of 2-D TIFF slices (natural sort of the names: s_2.tif before s_10.tif),
//        a multi-page TIFF (classic or BigTIFF; 8/16-bit unsigned or 32-bit float, any libtiff
//        compression, strips or tiles), MetaImage (.mha/.mhd), NRRD (.nrrd/.nhdr) and NIfTI
//        (.nii/.nii.gz) through ITK.
// Write: multi-page TIFF (8/16-bit or float, with ImageJ metadata so Fiji shows the spacing),
//        a folder of TIFF slices, and MetaImage .mha / NRRD / NIfTI through ITK.
//
// TIFF is streamed one slice at a time into the float volume: peak memory is the volume plus one
// slice. ITK formats are streamed slice by slice where the reader can (MetaImage, NRRD raw);
// otherwise (gzip-compressed data) the file's own sample buffer is read once and converted,
// peaking at volume + file data (1.25x the volume for 8-bit data).
//
// Every failure throws VolumeIoError naming the file and the reason. Writers write to a
// temporary name beside the target and rename it at the end, so a failed write leaves nothing.
#pragma once

#include <array>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "dic/volume.hpp"

namespace dic {

// Bad input or failed I/O at the library boundary: what() is "<path>: <reason>".
class VolumeIoError : public std::runtime_error {
 public:
  VolumeIoError(const std::string& path, const std::string& reason);
  const std::string& path() const { return path_; }
  const std::string& reason() const { return reason_; }

 private:
  std::string path_;
  std::string reason_;
};

// Called with the fraction done (0..1) while loading or saving; must be cheap.
using ProgressCallback = std::function<void(double fraction)>;

struct LoadOptions {
  // Voxel spacing in mm (x, y, z) overriding whatever the file says.
  std::optional<std::array<double, 3>> spacing_mm;
  ProgressCallback progress;
};

enum class TiffCompression { kNone, kDeflate, kLzw };
const char* ToString(TiffCompression compression);
bool TiffCompressionFromString(const std::string& name, TiffCompression* compression);

struct SaveOptions {
  // Sample type written to the file; float voxels are rounded and must lie in the type's range
  // (0..255, 0..65535) and be finite, or the save throws. Unset: the volume's source_type.
  std::optional<SampleType> sample_type;
  // TIFF only.
  TiffCompression compression = TiffCompression::kDeflate;
  ProgressCallback progress;
};

// Dispatches on what `path` is: a directory of TIFF slices, a .tif/.tiff file, or an ITK format
// by extension.
Volume LoadVolume(const std::string& path, const LoadOptions& options = {});

// The same readers, named.
Volume LoadTiffStack(const std::string& path, const LoadOptions& options = {});
Volume LoadTiffSliceFolder(const std::string& directory, const LoadOptions& options = {});
Volume LoadItkImage(const std::string& path, const LoadOptions& options = {});

// Writes by extension: .tif/.tiff (multi-page TIFF), .mha, .nrrd, .nii, .nii.gz.
// (.mhd is refused: its separate data file cannot be written atomically; use .mha.)
void SaveVolume(const Volume& volume, const std::string& path, const SaveOptions& options = {});

void SaveTiffStack(const Volume& volume, const std::string& path, const SaveOptions& options = {});
// Writes DIR/<prefix>0000.tif ... one 2-D TIFF per slice; DIR is created and must not exist.
void SaveTiffSliceFolder(const Volume& volume, const std::string& directory, const std::string& prefix,
                         const SaveOptions& options = {});
void SaveItkImage(const Volume& volume, const std::string& path, const SaveOptions& options = {});

// File-name order used for slice folders: digit runs compare as numbers ("s_2" < "s_10"),
// the rest character by character, case-insensitively; ties broken by the plain string.
bool NaturalLess(const std::string& a, const std::string& b);

// Parses "0.1", "0.1,0.1,0.2" or "0.1x0.1x0.2" (mm) into x, y, z spacing; false if malformed or
// not all positive and finite.
bool ParseSpacing(const std::string& text, std::array<double, 3>* spacing_mm);

}  // namespace dic
