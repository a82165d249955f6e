#include "dic/volume_io.hpp"

#include <cctype>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <system_error>

#include "detail/io_util.hpp"

namespace dic {

namespace fs = std::filesystem;

VolumeIoError::VolumeIoError(const std::string& path, const std::string& reason)
    : std::runtime_error(path + ": " + reason), path_(path), reason_(reason) {}

const char* ToString(TiffCompression compression) {
  switch (compression) {
    case TiffCompression::kNone: return "none";
    case TiffCompression::kDeflate: return "deflate";
    case TiffCompression::kLzw: return "lzw";
  }
  return "unknown";
}

bool TiffCompressionFromString(const std::string& name, TiffCompression* compression) {
  if (name == "none") {
    *compression = TiffCompression::kNone;
  } else if (name == "deflate" || name == "zip") {
    *compression = TiffCompression::kDeflate;
  } else if (name == "lzw") {
    *compression = TiffCompression::kLzw;
  } else {
    return false;
  }
  return true;
}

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

bool NaturalLess(const std::string& a, const std::string& b) {
  std::size_t i = 0;
  std::size_t j = 0;
  while (i < a.size() && j < b.size()) {
    const auto ca = static_cast<unsigned char>(a[i]);
    const auto cb = static_cast<unsigned char>(b[j]);
    if (std::isdigit(ca) && std::isdigit(cb)) {
      // Compare digit runs by value: skip leading zeros, then longer is larger, then lexically.
      std::size_t ia = i;
      std::size_t jb = j;
      while (ia < a.size() && a[ia] == '0') ++ia;
      while (jb < b.size() && b[jb] == '0') ++jb;
      std::size_t ea = ia;
      std::size_t eb = jb;
      while (ea < a.size() && std::isdigit(static_cast<unsigned char>(a[ea]))) ++ea;
      while (eb < b.size() && std::isdigit(static_cast<unsigned char>(b[eb]))) ++eb;
      if (ea - ia != eb - jb) return ea - ia < eb - jb;
      const int c = a.compare(ia, ea - ia, b, jb, eb - jb);
      if (c != 0) return c < 0;
      i = ea;
      j = eb;
      continue;
    }
    const int la = std::tolower(ca);
    const int lb = std::tolower(cb);
    if (la != lb) return la < lb;
    ++i;
    ++j;
  }
  if ((a.size() - i) != (b.size() - j)) return (a.size() - i) < (b.size() - j);
  return a < b;
}

bool ParseSpacing(const std::string& text, std::array<double, 3>* spacing_mm) {
  std::string s = text;
  for (char& c : s) {
    if (c == ',' || c == 'x' || c == 'X') c = ' ';
  }
  std::istringstream is(s);
  std::vector<double> values;
  double v = 0.0;
  while (is >> v) values.push_back(v);
  if (!is.eof()) return false;
  if (values.size() == 1) values.assign(3, values[0]);
  if (values.size() != 3) return false;
  for (double x : values) {
    if (!std::isfinite(x) || x <= 0.0) return false;
  }
  *spacing_mm = {values[0], values[1], values[2]};
  return true;
}

}  // namespace dic
