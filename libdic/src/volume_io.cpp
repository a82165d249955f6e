#include "dic/volume_io.hpp"

#include <filesystem>
#include <system_error>

#include "detail/io_common.hpp"

namespace dic {

namespace fs = std::filesystem;



namespace {

bool IsTiffExtension(const std::string& ext) { return ext == ".tif" || ext == ".tiff"; }

bool IsItkExtension(const std::string& ext) {
  return ext == ".mha" || ext == ".mhd" || ext == ".nrrd" || ext == ".nhdr" || ext == ".nii" || ext == ".nii.gz";
}

const char* kFormats = "a folder of TIFF slices, .tif/.tiff, .mha/.mhd, .nrrd/.nhdr, .nii/.nii.gz";

}  // namespace

Volume LoadVolume(const std::string& path, const LoadOptions& options) {
  std::error_code ec;
  if (path.empty()) throw VolumeIoError("(empty path)", "no scan given");
  if (!fs::exists(path, ec)) throw VolumeIoError(path, "no such file or folder");
  if (fs::is_directory(path, ec)) return LoadTiffSliceFolder(path, options);
  const std::string ext = detail::LowerExtension(path);
  if (IsTiffExtension(ext)) return LoadTiffStack(path, options);
  if (IsItkExtension(ext)) return LoadItkImage(path, options);
  throw VolumeIoError(path, "unrecognised file type '" + ext + "'; ct-dic reads " + kFormats);
}

void SaveVolume(const Volume& volume, const std::string& path, const SaveOptions& options) {
  const std::string ext = detail::LowerExtension(path);
  if (IsTiffExtension(ext)) return SaveTiffStack(volume, path, options);
  if (ext == ".mhd" || ext == ".nhdr") {
    throw VolumeIoError(path, "cannot write a header with a separate data file atomically; use .mha or .nrrd");
  }
  if (IsItkExtension(ext)) return SaveItkImage(volume, path, options);
  throw VolumeIoError(path, "unrecognised output type '" + ext + "'; ct-dic writes .tif, .mha, .nrrd, .nii, .nii.gz");
}



}  // namespace dic
