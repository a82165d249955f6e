// TIFF loading through libtiff: multi-page files and folders of slices, streamed slice by slice.
#include <tiffio.h>

#include <algorithm>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <system_error>

#include "detail/io_common.hpp"
#include "detail/tiff_internal.hpp"
#include "dic/volume_io.hpp"

namespace dic {
namespace {

namespace fs = std::filesystem;

// More pages than this is a corrupt directory chain, not a scan.
constexpr int64_t kMaxPages = 1 << 20;

// libtiff's messages for one open file, collected through the per-handle handlers of libtiff 4.5
// (so nothing is printed and other libtiff users in the process are not affected).
struct TiffMessages {
  std::string first_error;
};

int CaptureError(TIFF*, void* user_data, const char* module, const char* fmt, va_list ap) {
  auto* messages = static_cast<TiffMessages*>(user_data);
  if (messages->first_error.empty()) {
    char buffer[512];
    std::vsnprintf(buffer, sizeof buffer, fmt, ap);
    messages->first_error = buffer;
    if (module != nullptr && *module != '\0' && std::strstr(buffer, module) == nullptr) {
      messages->first_error = std::string(module) + ": " + buffer;
    }
  }
  return 1;
}

int IgnoreWarning(TIFF*, void*, const char*, const char*, va_list) { return 1; }

// A TIFF held in memory, read through TIFFClientOpen.
struct MemoryFile {
  const uint8_t* data = nullptr;
  uint64_t size = 0;
  uint64_t pos = 0;
};

tmsize_t MemRead(thandle_t h, void* buf, tmsize_t n) {
  auto* m = static_cast<MemoryFile*>(h);
  if (n <= 0 || m->pos >= m->size) return 0;
  const uint64_t count = std::min<uint64_t>(static_cast<uint64_t>(n), m->size - m->pos);
  std::memcpy(buf, m->data + m->pos, count);
  m->pos += count;
  return static_cast<tmsize_t>(count);
}
tmsize_t MemWrite(thandle_t, void*, tmsize_t) { return -1; }
toff_t MemSeek(thandle_t h, toff_t off, int whence) {
  auto* m = static_cast<MemoryFile*>(h);
  uint64_t base = 0;
  if (whence == SEEK_CUR) base = m->pos;
  if (whence == SEEK_END) base = m->size;
  m->pos = base + off;
  return m->pos;
}
int MemClose(thandle_t) { return 0; }
toff_t MemSize(thandle_t h) { return static_cast<MemoryFile*>(h)->size; }
int MemMap(thandle_t, void**, toff_t*) { return 0; }
void MemUnmap(thandle_t, void*, toff_t) {}

// An open TIFF with its messages; closes on destruction.
class TiffHandle {
 public:
  // Opens a file; throws VolumeIoError naming it if it is not a TIFF libtiff can open.
  explicit TiffHandle(const std::string& path) : name_(path) {
    detail::RequireReadableFile(path);
    unsigned char magic[4] = {0, 0, 0, 0};
    std::ifstream in(path, std::ios::binary);
    in.read(reinterpret_cast<char*>(magic), 4);
    CheckMagic(magic, static_cast<std::size_t>(in.gcount()));
    std::error_code ec;
    file_size_ = fs::file_size(path, ec);
    Options options(&messages_);
    // "m": read with read(2) instead of mapping the file, so the file is not counted twice in memory.
    tif_ = TIFFOpenExt(path.c_str(), "rm", options.get());
    if (tif_ == nullptr) Fail("not a readable TIFF: " + LastError("libtiff could not open it"));
  }

  TiffHandle(const uint8_t* data, std::size_t size, const std::string& name) : name_(name) {
    memory_.data = data;
    memory_.size = size;
    file_size_ = size;
    CheckMagic(data, size);
    Options options(&messages_);
    tif_ = TIFFClientOpenExt(name.c_str(), "rm", &memory_, MemRead, MemWrite, MemSeek, MemClose, MemSize,
                             MemMap, MemUnmap, options.get());
    if (tif_ == nullptr) Fail("not a readable TIFF: " + LastError("libtiff could not open it"));
  }

  ~TiffHandle() {
    if (tif_ != nullptr) TIFFClose(tif_);
  }
  TiffHandle(const TiffHandle&) = delete;
  TiffHandle& operator=(const TiffHandle&) = delete;

  TIFF* get() const { return tif_; }
  const std::string& name() const { return name_; }
  uint64_t file_size() const { return file_size_; }

  [[noreturn]] void Fail(const std::string& reason) const { throw VolumeIoError(name_, reason); }

  std::string LastError(const std::string& fallback) const {
    return messages_.first_error.empty() ? fallback : messages_.first_error;
  }
  void ClearErrors() { messages_.first_error.clear(); }
  bool HasError() const { return !messages_.first_error.empty(); }

  // Moves to the next page; false at the end of the page chain, throws if the chain is broken.
  bool NextPage(int64_t pages_so_far) {
    ClearErrors();
    if (TIFFReadDirectory(tif_) != 0) return true;
    if (HasError()) {
      Fail("page " + std::to_string(pages_so_far + 1) + " cannot be read (truncated or corrupt file?): " +
           LastError(""));
    }
    return false;
  }

 private:
  class Options {
   public:
    explicit Options(TiffMessages* messages) : options_(TIFFOpenOptionsAlloc()) {
      TIFFOpenOptionsSetErrorHandlerExtR(options_, CaptureError, messages);
      TIFFOpenOptionsSetWarningHandlerExtR(options_, IgnoreWarning, nullptr);
    }
    ~Options() { TIFFOpenOptionsFree(options_); }
    Options(const Options&) = delete;
    Options& operator=(const Options&) = delete;
    TIFFOpenOptions* get() const { return options_; }

   private:
    TIFFOpenOptions* options_;
  };

  void CheckMagic(const unsigned char* m, std::size_t n) const {
    const bool ok = n >= 4 && ((m[0] == 'I' && m[1] == 'I' && (m[2] == 42 || m[2] == 43) && m[3] == 0) ||
                               (m[0] == 'M' && m[1] == 'M' && m[2] == 0 && (m[3] == 42 || m[3] == 43)));
    if (ok) return;
    std::string shown;
    for (std::size_t i = 0; i < std::min<std::size_t>(n, 4); ++i) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "%s%02x", i ? " " : "", m[i]);
      shown += hex;
    }
    Fail("not a TIFF file (it starts with bytes " + (shown.empty() ? std::string("(none)") : shown) +
         "; a TIFF starts with 49 49 2a 00 or 4d 4d 00 2a)");
  }

  std::string name_;
  TiffMessages messages_;
  MemoryFile memory_;
  uint64_t file_size_ = 0;
  TIFF* tif_ = nullptr;
};

// The layout of one page's pixels, checked to be a greyscale scan ct-dic can read.
struct PageFormat {
  int64_t width = 0;
  int64_t height = 0;
  SampleType type = SampleType::kUInt8;
  bool invert = false;  // MinIsWhite: 0 is white

  bool SameLayout(const PageFormat& o) const {
    return width == o.width && height == o.height && type == o.type && invert == o.invert;
  }
  std::string Describe() const {
    return std::to_string(width) + " x " + std::to_string(height) + " " + ToString(type) +
           (invert ? " (MinIsWhite)" : "");
  }
};

std::string SampleDescription(uint16_t bits, uint16_t format) {
  std::string kind = "unsigned integer";
  if (format == SAMPLEFORMAT_INT) kind = "signed integer";
  if (format == SAMPLEFORMAT_IEEEFP) kind = "floating point";
  if (format == SAMPLEFORMAT_COMPLEXINT || format == SAMPLEFORMAT_COMPLEXIEEEFP) kind = "complex";
  return std::to_string(bits) + "-bit " + kind;
}

PageFormat ReadPageFormat(const TiffHandle& tiff, int64_t page) {
  TIFF* tif = tiff.get();
  const std::string where = "page " + std::to_string(page + 1) + ": ";
  uint32_t width = 0;
  uint32_t height = 0;
  if (TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &width) != 1 || TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &height) != 1 ||
      width == 0 || height == 0) {
    tiff.Fail(where + "image width or height missing or zero");
  }
  uint16_t photometric = PHOTOMETRIC_MINISBLACK;
  TIFFGetField(tif, TIFFTAG_PHOTOMETRIC, &photometric);
  uint16_t samples = 1;
  uint16_t bits = 1;
  uint16_t format = SAMPLEFORMAT_UINT;
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLESPERPIXEL, &samples);
  TIFFGetFieldDefaulted(tif, TIFFTAG_BITSPERSAMPLE, &bits);
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLEFORMAT, &format);

  if (photometric == PHOTOMETRIC_PALETTE) {
    tiff.Fail(where + "palette (indexed colour) image; ct-dic reads greyscale scans: convert it to greyscale "
                      "first (Fiji: Image > Type > 8-bit)");
  }
  if (photometric == PHOTOMETRIC_RGB || photometric == PHOTOMETRIC_YCBCR || photometric == PHOTOMETRIC_SEPARATED ||
      samples > 1) {
    tiff.Fail(where + "colour or multi-channel image (" + std::to_string(samples) +
              " samples per pixel); ct-dic reads greyscale scans: convert it to greyscale first "
              "(Fiji: Image > Type > 8-bit or 16-bit)");
  }
  if (photometric != PHOTOMETRIC_MINISBLACK && photometric != PHOTOMETRIC_MINISWHITE) {
    tiff.Fail(where + "photometric interpretation " + std::to_string(photometric) +
              " is not greyscale (MinIsBlack or MinIsWhite)");
  }
  if (format == SAMPLEFORMAT_VOID) format = SAMPLEFORMAT_UINT;

  PageFormat f;
  f.width = width;
  f.height = height;
  if (bits == 8 && format == SAMPLEFORMAT_UINT) {
    f.type = SampleType::kUInt8;
  } else if (bits == 16 && format == SAMPLEFORMAT_UINT) {
    f.type = SampleType::kUInt16;
  } else if (bits == 32 && format == SAMPLEFORMAT_IEEEFP) {
    f.type = SampleType::kFloat32;
  } else {
    tiff.Fail(where + "unsupported sample type " + SampleDescription(bits, format) +
              "; ct-dic reads 8-bit or 16-bit unsigned integer and 32-bit float TIFF");
  }
  f.invert = photometric == PHOTOMETRIC_MINISWHITE;
  if (f.invert && f.type == SampleType::kFloat32) {
    tiff.Fail(where + "MinIsWhite floating-point data has no defined white level");
  }
  return f;
}

// Converts `count` samples of the file's type to float, inverting MinIsWhite data.
void ConvertSamples(const uint8_t* src, const PageFormat& f, int64_t count, float* dst) {
  switch (f.type) {
    case SampleType::kUInt8:
      for (int64_t i = 0; i < count; ++i) dst[i] = f.invert ? 255.0f - src[i] : src[i];
      break;
    case SampleType::kUInt16:
      for (int64_t i = 0; i < count; ++i) {
        uint16_t v;
        std::memcpy(&v, src + 2 * i, 2);
        dst[i] = f.invert ? 65535.0f - v : v;
      }
      break;
    case SampleType::kFloat32:
      std::memcpy(dst, src, static_cast<std::size_t>(count) * 4);
      break;
  }
}

// Decodes the current page into `slice` (width*height floats). `scratch` holds one strip or tile.
void ReadPagePixels(TiffHandle& tiff, const PageFormat& f, int64_t page, float* slice,
                    std::vector<uint8_t>* scratch) {
  TIFF* tif = tiff.get();
  const int64_t bps = BytesPerSample(f.type);
  const std::string where = "page " + std::to_string(page + 1) + ": ";
  tiff.ClearErrors();
  if (TIFFIsTiled(tif)) {
    uint32_t tw = 0;
    uint32_t th = 0;
    if (TIFFGetField(tif, TIFFTAG_TILEWIDTH, &tw) != 1 || TIFFGetField(tif, TIFFTAG_TILELENGTH, &th) != 1 || tw == 0 ||
        th == 0) {
      tiff.Fail(where + "tiled image without a tile size");
    }
    const int64_t tile_bytes = int64_t{tw} * th * bps;
    scratch->resize(static_cast<std::size_t>(tile_bytes));
    for (int64_t ty = 0; ty < f.height; ty += th) {
      for (int64_t tx = 0; tx < f.width; tx += tw) {
        const ttile_t tile = TIFFComputeTile(tif, static_cast<uint32_t>(tx), static_cast<uint32_t>(ty), 0, 0);
        const tmsize_t n = TIFFReadEncodedTile(tif, tile, scratch->data(), tile_bytes);
        if (n != tile_bytes) {
          tiff.Fail(where + "tile " + std::to_string(tile) + " cannot be decoded (truncated or corrupt file?): " +
                    tiff.LastError("data ends early"));
        }
        const int64_t rows = std::min<int64_t>(th, f.height - ty);
        const int64_t cols = std::min<int64_t>(tw, f.width - tx);
        for (int64_t r = 0; r < rows; ++r) {
          ConvertSamples(scratch->data() + r * tw * bps, f, cols, slice + (ty + r) * f.width + tx);
        }
      }
    }
    return;
  }
  uint32_t rows_per_strip = 0;
  TIFFGetFieldDefaulted(tif, TIFFTAG_ROWSPERSTRIP, &rows_per_strip);
  const int64_t rps = std::clamp<int64_t>(rows_per_strip, 1, f.height);
  const int64_t strips = (f.height + rps - 1) / rps;
  if (static_cast<int64_t>(TIFFNumberOfStrips(tif)) < strips) {
    tiff.Fail(where + "has " + std::to_string(TIFFNumberOfStrips(tif)) + " strips, " + std::to_string(strips) +
              " needed for its height");
  }
  scratch->resize(static_cast<std::size_t>(rps * f.width * bps));
  for (int64_t s = 0; s < strips; ++s) {
    const int64_t rows = std::min<int64_t>(rps, f.height - s * rps);
    const int64_t expected = rows * f.width * bps;
    const tmsize_t n = TIFFReadEncodedStrip(tif, static_cast<uint32_t>(s), scratch->data(), expected);
    if (n != expected || tiff.HasError()) {
      tiff.Fail(where + "strip " + std::to_string(s) + " cannot be decoded (truncated or corrupt file?): " +
                tiff.LastError("data ends early (" + std::to_string(n < 0 ? 0 : n) + " of " +
                               std::to_string(expected) + " bytes)"));
    }
    ConvertSamples(scratch->data(), f, rows * f.width, slice + s * rps * f.width);
  }
}

// ImageJ writes "ImageJ=1.x\nimages=N\nslices=N\nunit=mm\nspacing=0.1\n..." as the description.
struct ImageJInfo {
  bool present = false;
  int64_t images = 0;
  std::string unit;
  double spacing = 0.0;
};

ImageJInfo ParseImageJ(TIFF* tif) {
  ImageJInfo info;
  const char* description = nullptr;
  if (TIFFGetField(tif, TIFFTAG_IMAGEDESCRIPTION, &description) != 1 || description == nullptr) return info;
  if (std::strncmp(description, "ImageJ=", 7) != 0) return info;
  info.present = true;
  std::istringstream lines(description);
  std::string line;
  while (std::getline(lines, line)) {
    const auto eq = line.find('=');
    if (eq == std::string::npos) continue;
    const std::string key = line.substr(0, eq);
    const std::string value = line.substr(eq + 1);
    if (key == "unit") info.unit = value;
    if (key == "spacing") info.spacing = std::strtod(value.c_str(), nullptr);
    if (key == "images") info.images = std::strtoll(value.c_str(), nullptr, 10);
  }
  return info;
}

// Millimetres per unit for the length units ImageJ writes; 0 for unknown or "pixel".
double UnitToMm(std::string unit) {
  std::transform(unit.begin(), unit.end(), unit.begin(), [](unsigned char c) { return std::tolower(c); });
  if (unit == "mm" || unit == "millimeter" || unit == "millimetre") return 1.0;
  if (unit == "micron" || unit == "microns" || unit == "um" || unit == "\xc2\xb5m" || unit == "\xb5m" ||
      unit == "\\u00b5m" || unit == "micrometer" || unit == "micrometre") {
    return 1e-3;
  }
  if (unit == "nm" || unit == "nanometer") return 1e-6;
  if (unit == "cm" || unit == "centimeter") return 10.0;
  if (unit == "m" || unit == "meter" || unit == "metre") return 1000.0;
  if (unit == "inch" || unit == "in") return 25.4;
  return 0.0;
}

// Voxel spacing from the first page's metadata.
void ReadSpacing(TIFF* tif, const ImageJInfo& imagej, Volume* volume) {
  float xres = 0.0f;
  float yres = 0.0f;
  const bool has_res = TIFFGetField(tif, TIFFTAG_XRESOLUTION, &xres) == 1 &&
                       TIFFGetField(tif, TIFFTAG_YRESOLUTION, &yres) == 1 && xres > 0.0f && yres > 0.0f;
  uint16_t res_unit = RESUNIT_INCH;  // the TIFF default when the tag is absent
  TIFFGetField(tif, TIFFTAG_RESOLUTIONUNIT, &res_unit);

  const double ij_mm = imagej.present ? UnitToMm(imagej.unit) : 0.0;
  if (ij_mm > 0.0) {
    const double sx = has_res ? ij_mm / xres : 0.0;
    const double sy = has_res ? ij_mm / yres : 0.0;
    if (sx > 0.0) {
      const double sz = imagej.spacing > 0.0 ? imagej.spacing * ij_mm : sx;
      volume->spacing_mm = {sx, sy, sz};
      volume->spacing_source = SpacingSource::kImageJ;
      if (imagej.spacing <= 0.0) volume->load_notes.push_back("no slice spacing in the metadata: taken equal to x");
      return;
    }
  }
  if (has_res && (res_unit == RESUNIT_INCH || res_unit == RESUNIT_CENTIMETER)) {
    const double per = res_unit == RESUNIT_INCH ? 25.4 : 10.0;
    const double sx = per / xres;
    volume->spacing_mm = {sx, per / yres, sx};
    volume->spacing_source = SpacingSource::kTiffResolution;
    volume->load_notes.push_back("slice spacing not stored in TIFF resolution tags: taken equal to x");
    if (res_unit == RESUNIT_INCH && (xres == 72.0f || xres == 96.0f || xres == 300.0f)) {
      volume->load_notes.push_back("resolution " + std::to_string(static_cast<int>(xres)) +
                                   " dpi is a common image-editor default, not a scanner's voxel size; "
                                   "check it or pass --spacing");
    }
  }
}

struct StackLayout {
  PageFormat format;
  int64_t pages = 0;
  std::vector<bool> skip;  // per directory: reduced-resolution (thumbnail) pages are skipped
};

// Every strip or tile of the current page must lie inside the file: a truncated file is refused
// before the volume is allocated.
void CheckPageInsideFile(const TiffHandle& tiff, int64_t page) {
  TIFF* tif = tiff.get();
  const uint32_t count = TIFFIsTiled(tif) ? TIFFNumberOfTiles(tif) : TIFFNumberOfStrips(tif);
  for (uint32_t i = 0; i < count; ++i) {
    const uint64_t end = TIFFGetStrileOffset(tif, i) + TIFFGetStrileByteCount(tif, i);
    if (end > tiff.file_size()) {
      tiff.Fail("page " + std::to_string(page + 1) + ": its pixel data runs to byte " + std::to_string(end) +
                " but the file has " + std::to_string(tiff.file_size()) + " bytes (truncated file?)");
    }
  }
}

bool IsReducedImage(TIFF* tif) {
  uint32_t subfile = 0;
  return TIFFGetField(tif, TIFFTAG_SUBFILETYPE, &subfile) == 1 && (subfile & FILETYPE_REDUCEDIMAGE) != 0;
}

// Walks the page chain once, checking every page against the first.
StackLayout ScanPages(TiffHandle& tiff) {
  StackLayout layout;
  int64_t directory = 0;
  do {
    if (directory >= kMaxPages) tiff.Fail("more than " + std::to_string(kMaxPages) + " pages: corrupt page chain?");
    const bool skip = IsReducedImage(tiff.get());
    layout.skip.push_back(skip);
    ++directory;
    if (skip) continue;
    const PageFormat f = ReadPageFormat(tiff, layout.pages);
    CheckPageInsideFile(tiff, layout.pages);
    if (layout.pages == 0) {
      layout.format = f;
    } else if (!f.SameLayout(layout.format)) {
      tiff.Fail("page " + std::to_string(layout.pages + 1) + " is " + f.Describe() + " but page 1 is " +
                layout.format.Describe() + "; all pages of a stack must match");
    }
    ++layout.pages;
  } while (tiff.NextPage(layout.pages));
  if (layout.pages == 0) tiff.Fail("holds no full-resolution image");
  return layout;
}

Volume ReadStack(TiffHandle& tiff, int64_t max_voxels, const LoadOptions& options) {
  TIFF* tif = tiff.get();
  const ImageJInfo imagej = ParseImageJ(tif);
  StackLayout layout = ScanPages(tiff);
  if (imagej.present && imagej.images > 1 && layout.pages == 1) {
    tiff.Fail("ImageJ metadata says " + std::to_string(imagej.images) +
              " images but the file has one page (ImageJ's raw layout for stacks over 4 GB); "
              "save it as a folder of slices or BigTIFF");
  }
  const Dims dims{layout.format.width, layout.format.height, layout.pages};
  if (max_voxels > 0 && dims.voxel_count() > max_voxels) {
    tiff.Fail(ToString(dims) + " voxels exceeds the limit of " + std::to_string(max_voxels));
  }
  detail::RequireAllocatable(tiff.name(), dims);

  // Rewind to the first page to read the metadata and the pixels.
  tiff.ClearErrors();
  if (TIFFSetDirectory(tif, 0) != 1) tiff.Fail("cannot return to page 1: " + tiff.LastError("libtiff error"));
  Volume volume = Volume::Unset(dims);  // every page's pixels are read below, or loading fails
  volume.source_type = layout.format.type;
  if (!options.spacing_mm) ReadSpacing(tif, imagej, &volume);
  if (layout.format.invert) volume.load_notes.push_back("MinIsWhite grey levels inverted so that dense is bright");

  std::vector<uint8_t> scratch;
  int64_t z = 0;
  for (std::size_t d = 0; d < layout.skip.size(); ++d) {
    if (d > 0 && !tiff.NextPage(z)) tiff.Fail("page chain changed while reading");
    if (layout.skip[d]) continue;
    ReadPagePixels(tiff, layout.format, z, volume.slice(z), &scratch);
    ++z;
    if (options.progress) options.progress(static_cast<double>(z) / static_cast<double>(dims.nz));
  }
  detail::ApplySpacingOverride(options, &volume);
  return volume;
}

}  // namespace

Volume LoadTiffStack(const std::string& path, const LoadOptions& options) {
  TiffHandle tiff(path);
  return ReadStack(tiff, 0, options);
}

Volume LoadTiffSliceFolder(const std::string& directory, const LoadOptions& options) {
  std::error_code ec;
  if (!fs::exists(directory, ec)) throw VolumeIoError(directory, "no such file or folder");
  if (!fs::is_directory(directory, ec)) throw VolumeIoError(directory, "not a folder");

  std::vector<std::string> names;
  int64_t others = 0;
  for (fs::directory_iterator it(directory, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    const std::string ext = detail::LowerExtension(name);
    if (name[0] != '.' && (ext == ".tif" || ext == ".tiff") && it->is_regular_file(ec)) {
      names.push_back(name);
    } else {
      ++others;
    }
  }
  if (ec) throw VolumeIoError(directory, "cannot list the folder: " + ec.message());
  if (names.empty()) {
    throw VolumeIoError(directory, others == 0 ? "folder is empty; expected TIFF slices (*.tif, *.tiff)"
                                               : "folder holds no TIFF slices (*.tif, *.tiff), only " +
                                                     std::to_string(others) + " other entries");
  }
  std::sort(names.begin(), names.end(), NaturalLess);

  const auto slice_path = [&directory](const std::string& name) { return (fs::path(directory) / name).string(); };
  Volume volume;
  PageFormat first;
  std::vector<uint8_t> scratch;
  const auto nz = static_cast<int64_t>(names.size());
  for (int64_t z = 0; z < nz; ++z) {
    TiffHandle tiff(slice_path(names[static_cast<std::size_t>(z)]));
    while (IsReducedImage(tiff.get())) {
      if (!tiff.NextPage(0)) tiff.Fail("holds no full-resolution image");
    }
    const PageFormat f = ReadPageFormat(tiff, 0);
    CheckPageInsideFile(tiff, 0);
    if (z == 0) {
      first = f;
      const Dims dims{f.width, f.height, nz};
      detail::RequireAllocatable(directory, dims);
      volume = Volume(dims);
      volume.source_type = f.type;
      if (!options.spacing_mm) ReadSpacing(tiff.get(), ParseImageJ(tiff.get()), &volume);
      if (f.invert) volume.load_notes.push_back("MinIsWhite grey levels inverted so that dense is bright");
    } else if (!f.SameLayout(first)) {
      tiff.Fail("slice " + std::to_string(z + 1) + " of " + std::to_string(nz) + " is " + f.Describe() +
                " but the first slice (" + names[0] + ") is " + first.Describe() + "; all slices must match");
    }
    ReadPagePixels(tiff, f, 0, volume.slice(z), &scratch);
    if (tiff.NextPage(1)) {
      tiff.Fail("holds more than one page; a slice folder needs one 2-D image per file (load a multi-page TIFF "
                "by its file name)");
    }
    if (options.progress) options.progress(static_cast<double>(z + 1) / static_cast<double>(nz));
  }
  detail::ApplySpacingOverride(options, &volume);
  return volume;
}

namespace detail {

Volume ReadTiffFromMemory(const uint8_t* data, std::size_t size, const std::string& name, int64_t max_voxels,
                          const LoadOptions& options) {
  TiffHandle tiff(data, size, name);
  return ReadStack(tiff, max_voxels, options);
}

}  // namespace detail
}  // namespace dic
