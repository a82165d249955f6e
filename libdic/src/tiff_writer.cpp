// TIFF writing through libtiff: multi-page stacks and folders of slices, with ImageJ metadata.
#include <tiffio.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <cstdarg>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <system_error>

#include "detail/io_common.hpp"
#include "dic/volume_io.hpp"

namespace dic {
namespace {

namespace fs = std::filesystem;

// Classic TIFF addresses 4 GiB; switch to BigTIFF with a margin for tags and compression overhead.
constexpr double kBigTiffThresholdBytes = 3.5 * (1ull << 30);

int CaptureWriteError(TIFF*, void* user_data, const char*, const char* fmt, va_list ap) {
  auto* message = static_cast<std::string*>(user_data);
  if (message->empty()) {
    char buffer[512];
    std::vsnprintf(buffer, sizeof buffer, fmt, ap);
    *message = buffer;
  }
  return 1;
}
int IgnoreWriteWarning(TIFF*, void*, const char*, const char*, va_list) { return 1; }

// An output TIFF; closes on destruction (the AtomicOutput that owns the path removes it on failure).
class TiffWriter {
 public:
  TiffWriter(const std::string& temp_path, std::string target, bool big) : target_(std::move(target)) {
    TIFFOpenOptions* opts = TIFFOpenOptionsAlloc();
    TIFFOpenOptionsSetErrorHandlerExtR(opts, CaptureWriteError, &error_);
    TIFFOpenOptionsSetWarningHandlerExtR(opts, IgnoreWriteWarning, nullptr);
    tif_ = TIFFOpenExt(temp_path.c_str(), big ? "w8" : "w", opts);
    TIFFOpenOptionsFree(opts);
    if (tif_ == nullptr) Fail("cannot create the file: " + Error());
  }
  ~TiffWriter() {
    if (tif_ != nullptr) TIFFClose(tif_);
  }
  TiffWriter(const TiffWriter&) = delete;
  TiffWriter& operator=(const TiffWriter&) = delete;

  TIFF* get() const { return tif_; }
  [[noreturn]] void Fail(const std::string& reason) const { throw VolumeIoError(target_, reason); }
  std::string Error() const { return error_.empty() ? "libtiff error (disk full?)" : error_; }

  // Flushes and closes; a failure here (disk full) is reported.
  void Close() {
    TIFF* tif = tif_;
    tif_ = nullptr;
    const int flushed = TIFFFlush(tif);
    TIFFClose(tif);
    if (flushed != 1 || !error_.empty()) Fail("writing failed: " + Error());
  }

 private:
  std::string target_;
  std::string error_;
  TIFF* tif_ = nullptr;
};

uint16_t CompressionTag(TiffCompression c) {
  switch (c) {
    case TiffCompression::kNone: return COMPRESSION_NONE;
    case TiffCompression::kDeflate: return COMPRESSION_ADOBE_DEFLATE;
    case TiffCompression::kLzw: return COMPRESSION_LZW;
  }
  return COMPRESSION_NONE;
}

std::string ImageJDescription(const Volume& volume, int64_t images, SampleType type) {
  std::ostringstream os;
  os.precision(9);
  os << "ImageJ=1.11a\n";
  if (images > 1) os << "images=" << images << "\nslices=" << images << "\n";
  os << "unit=mm\nspacing=" << volume.spacing_mm[2] << "\nloop=false\n";
  if (type == SampleType::kFloat32) {
    // Display range for Fiji; it reads min= and max= for float stacks.
    const VolumeStats stats = ComputeStats(volume, 0);
    os << "min=" << stats.min << "\nmax=" << stats.max << "\n";
  }
  return os.str();
}

// Writes slice z of `volume` as the current page of `out`.
void WritePage(TiffWriter& out, const Volume& volume, int64_t z, SampleType type, const SaveOptions& options,
               const std::string& description, int64_t page, int64_t pages, std::vector<uint8_t>* scratch) {
  TIFF* tif = out.get();
  const int64_t nx = volume.nx();
  const int64_t ny = volume.ny();
  const int bps = BytesPerSample(type);
  const uint16_t compression = CompressionTag(options.compression);
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, static_cast<uint32_t>(nx));
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, static_cast<uint32_t>(ny));
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, static_cast<uint16_t>(bps * 8));
  TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, static_cast<uint16_t>(1));
  TIFFSetField(tif, TIFFTAG_SAMPLEFORMAT,
               static_cast<uint16_t>(type == SampleType::kFloat32 ? SAMPLEFORMAT_IEEEFP : SAMPLEFORMAT_UINT));
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, static_cast<uint16_t>(PHOTOMETRIC_MINISBLACK));
  TIFFSetField(tif, TIFFTAG_PLANARCONFIG, static_cast<uint16_t>(PLANARCONFIG_CONTIG));
  TIFFSetField(tif, TIFFTAG_COMPRESSION, compression);
  if (compression != COMPRESSION_NONE) {
    TIFFSetField(tif, TIFFTAG_PREDICTOR,
                 static_cast<uint16_t>(type == SampleType::kFloat32 ? PREDICTOR_FLOATINGPOINT : PREDICTOR_HORIZONTAL));
  }
  // ImageJ's calibration convention: pixels per unit with no TIFF unit, the unit in the description.
  TIFFSetField(tif, TIFFTAG_XRESOLUTION, static_cast<float>(1.0 / volume.spacing_mm[0]));
  TIFFSetField(tif, TIFFTAG_YRESOLUTION, static_cast<float>(1.0 / volume.spacing_mm[1]));
  TIFFSetField(tif, TIFFTAG_RESOLUTIONUNIT, static_cast<uint16_t>(RESUNIT_NONE));
  if (pages > 1) {
    TIFFSetField(tif, TIFFTAG_SUBFILETYPE, static_cast<uint32_t>(FILETYPE_PAGE));
    TIFFSetField(tif, TIFFTAG_PAGENUMBER, static_cast<uint16_t>(page), static_cast<uint16_t>(pages));
  }
  if (!description.empty()) TIFFSetField(tif, TIFFTAG_IMAGEDESCRIPTION, description.c_str());
  TIFFSetField(tif, TIFFTAG_SOFTWARE, "ct-dic");
  // Strips of about 256 KiB.
  const int64_t row_bytes = nx * bps;
  const int64_t rows_per_strip = std::max<int64_t>(1, std::min<int64_t>(ny, (256 << 10) / row_bytes));
  TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, static_cast<uint32_t>(rows_per_strip));

  scratch->resize(static_cast<std::size_t>(rows_per_strip * row_bytes));
  const float* slice = volume.slice(z);
  for (int64_t row = 0, strip = 0; row < ny; row += rows_per_strip, ++strip) {
    const int64_t rows = std::min(rows_per_strip, ny - row);
    const int64_t count = rows * nx;
    const float* src = slice + row * nx;
    if (type == SampleType::kUInt8) {
      detail::ConvertToUnsigned(src, count, 255.0, "", scratch->data(), nullptr);
    } else if (type == SampleType::kUInt16) {
      detail::ConvertToUnsigned(src, count, 65535.0, "", nullptr, reinterpret_cast<uint16_t*>(scratch->data()));
    } else {
      std::memcpy(scratch->data(), src, static_cast<std::size_t>(count) * 4);
    }
    if (TIFFWriteEncodedStrip(tif, static_cast<uint32_t>(strip), scratch->data(), count * bps) < 0) {
      out.Fail("writing slice " + std::to_string(z) + " failed: " + out.Error());
    }
  }
  if (TIFFWriteDirectory(tif) != 1) out.Fail("writing slice " + std::to_string(z) + " failed: " + out.Error());
}

SampleType OutputType(const Volume& volume, const SaveOptions& options) {
  return options.sample_type.value_or(volume.source_type);
}

void RequireWritable(const Volume& volume, const std::string& path) {
  if (volume.empty()) throw VolumeIoError(path, "refusing to write an empty volume");
  if (volume.nx() > UINT32_MAX || volume.ny() > UINT32_MAX || volume.nz() > 65535) {
    throw VolumeIoError(path, "volume " + ToString(volume.dims()) + " is too large for TIFF pages");
  }
}

// Re-throws a conversion error with the output path in it.
template <typename F>
void WithPath(const std::string& path, F&& write) {
  try {
    write();
  } catch (const VolumeIoError& e) {
    if (!e.path().empty()) throw;
    throw VolumeIoError(path, e.reason());
  }
}

}  // namespace

void SaveTiffStack(const Volume& volume, const std::string& path, const SaveOptions& options) {
  RequireWritable(volume, path);
  const SampleType type = OutputType(volume, options);
  detail::AtomicOutput output(path);
  const double bytes = static_cast<double>(volume.voxel_count()) * BytesPerSample(type);
  WithPath(path, [&] {
    TiffWriter out(output.temp_path(), path, bytes > kBigTiffThresholdBytes);
    const std::string description = ImageJDescription(volume, volume.nz(), type);
    std::vector<uint8_t> scratch;
    for (int64_t z = 0; z < volume.nz(); ++z) {
      WritePage(out, volume, z, type, options, z == 0 ? description : "", z, volume.nz(), &scratch);
      if (options.progress) options.progress(static_cast<double>(z + 1) / static_cast<double>(volume.nz()));
    }
    out.Close();
  });
  output.Commit();
}

void SaveTiffSliceFolder(const Volume& volume, const std::string& directory, const std::string& prefix,
                         const SaveOptions& options) {
  RequireWritable(volume, directory);
  std::error_code ec;
  if (fs::exists(directory, ec)) throw VolumeIoError(directory, "already exists; refusing to overwrite it");
  const SampleType type = OutputType(volume, options);
  detail::AtomicOutput output(directory);
  if (!fs::create_directory(output.temp_path(), ec)) {
    throw VolumeIoError(directory, "cannot create the folder: " + ec.message());
  }
  const int digits = std::max(4, static_cast<int>(std::to_string(volume.nz() - 1).size()));
  const std::string description = ImageJDescription(volume, 1, type);
  std::vector<uint8_t> scratch;
  for (int64_t z = 0; z < volume.nz(); ++z) {
    std::string number = std::to_string(z);
    number.insert(0, static_cast<std::size_t>(digits) - number.size(), '0');
    const std::string file = (fs::path(output.temp_path()) / (prefix + number + ".tif")).string();
    const std::string shown = (fs::path(directory) / (prefix + number + ".tif")).string();
    WithPath(shown, [&] {
      TiffWriter out(file, shown, false);
      WritePage(out, volume, z, type, options, description, 0, 1, &scratch);
      out.Close();
    });
    if (options.progress) options.progress(static_cast<double>(z + 1) / static_cast<double>(volume.nz()));
  }
  output.Commit();
}

}  // namespace dic
