#include "detail/io_common.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <system_error>

namespace dic {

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

namespace detail {

namespace fs = std::filesystem;

std::string LowerExtension(const std::string& path) {
  std::string name = fs::path(path).filename().string();
  std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return std::tolower(c); });
  const auto ends_with = [&name](const std::string& suffix) {
    return name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  if (ends_with(".nii.gz")) return ".nii.gz";
  const auto dot = name.rfind('.');
  if (dot == std::string::npos || dot == 0) return "";
  return name.substr(dot);
}

void RequireReadableFile(const std::string& path) {
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  if (ec || !fs::exists(status)) throw VolumeIoError(path, "no such file or folder");
  if (fs::is_directory(status)) throw VolumeIoError(path, "is a folder, expected a file");
  if (!fs::is_regular_file(status)) throw VolumeIoError(path, "not a regular file");
  const auto size = fs::file_size(path, ec);
  if (ec) throw VolumeIoError(path, "cannot read its size: " + ec.message());
  if (size == 0) throw VolumeIoError(path, "file is empty (0 bytes)");
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) throw VolumeIoError(path, "cannot open for reading (permission denied?)");
  std::fclose(f);
}

void RequireAllocatable(const std::string& path, const Dims& dims) {
  if (dims.nx <= 0 || dims.ny <= 0 || dims.nz <= 0) {
    throw VolumeIoError(path, "image has no voxels (" + ToString(dims) + ")");
  }
  const double bytes = static_cast<double>(dims.nx) * static_cast<double>(dims.ny) *
                       static_cast<double>(dims.nz) * sizeof(float);
  const long pages = sysconf(_SC_PHYS_PAGES);
  const long page_size = sysconf(_SC_PAGE_SIZE);
  if (pages <= 0 || page_size <= 0) return;
  const double physical = static_cast<double>(pages) * static_cast<double>(page_size);
  if (bytes > physical) {
    std::ostringstream os;
    os.precision(3);
    os << ToString(dims) << " voxels need " << bytes / (1 << 30) << " GiB as float, more than this machine's "
       << physical / (1 << 30) << " GiB of memory; crop the scan or load a region";
    throw VolumeIoError(path, os.str());
  }
}

void ConvertToUnsigned(const float* in, int64_t count, double max_value, const std::string& path,
                       uint8_t* out8, uint16_t* out16) {
  for (int64_t i = 0; i < count; ++i) {
    const float v = in[i];
    const double r = std::nearbyint(static_cast<double>(v));
    if (!std::isfinite(v) || r < 0.0 || r > max_value) {
      std::ostringstream os;
      os << "voxel value " << v << " cannot be stored as " << (out8 ? "uint8" : "uint16") << " (range 0.."
         << max_value << "); save as float32 or rescale first";
      throw VolumeIoError(path, os.str());
    }
    if (out8) {
      out8[i] = static_cast<uint8_t>(r);
    } else {
      out16[i] = static_cast<uint16_t>(r);
    }
  }
}

namespace {

std::string MakeTempPath(const std::string& target) {
  static std::atomic<unsigned> counter{0};
  const fs::path p(target);
  std::string ext = LowerExtension(target);
  // Keep the original spelling of the extension.
  const std::string name = p.filename().string();
  ext = name.substr(name.size() - ext.size());
  const std::string stem = name.substr(0, name.size() - ext.size());
  const fs::path parent = p.has_parent_path() ? p.parent_path() : fs::path(".");
  const std::string temp = "." + stem + ".tmp-" + std::to_string(getpid()) + "-" +
                           std::to_string(counter.fetch_add(1)) + ext;
  return (parent / temp).string();
}

}  // namespace

AtomicOutput::AtomicOutput(std::string target_path)
    : target_path_(std::move(target_path)), temp_path_(MakeTempPath(target_path_)) {
  std::error_code ec;
  const fs::path parent = fs::path(target_path_).parent_path();
  if (!parent.empty() && !fs::is_directory(parent, ec)) {
    throw VolumeIoError(target_path_, "output folder " + parent.string() + " does not exist");
  }
  if (fs::is_directory(target_path_, ec)) {
    throw VolumeIoError(target_path_, "is an existing folder; refusing to replace it");
  }
}

AtomicOutput::~AtomicOutput() {
  if (committed_) return;
  std::error_code ec;
  fs::remove_all(temp_path_, ec);
}

void AtomicOutput::Commit() {
  std::error_code ec;
  fs::rename(temp_path_, target_path_, ec);
  if (ec) throw VolumeIoError(target_path_, "cannot move the finished file into place: " + ec.message());
  committed_ = true;
}

void ApplySpacingOverride(const LoadOptions& options, Volume* volume) {
  if (!options.spacing_mm) return;
  volume->spacing_mm = *options.spacing_mm;
  volume->spacing_source = SpacingSource::kUser;
}

namespace {

void Append(std::string* out, double v, std::chars_format format, int precision) {
  if (std::isnan(v)) {
    out->append("nan");
    return;
  }
  char text[512];  // a double's fixed digits: at most 309 before the point
  const std::to_chars_result r = std::to_chars(text, text + sizeof text, v, format, precision);
  if (r.ec == std::errc()) {
    out->append(text, r.ptr);
  } else {
    const char* spec = format == std::chars_format::fixed ? "%.*f" : "%.*g";
    out->append(text, static_cast<std::size_t>(std::snprintf(text, sizeof text, spec, precision, v)));
  }
}

}  // namespace

void AppendFixed(std::string* out, double v, int precision) { Append(out, v, std::chars_format::fixed, precision); }

void AppendGeneral(std::string* out, double v, int precision) {
  Append(out, v, std::chars_format::general, precision);
}

}  // namespace detail

}  // namespace dic
