// MetaImage, NRRD and NIfTI through ITK's ImageIO classes (no ITK type leaves this file).
#include <itkImageIOBase.h>
#include <itkMetaImageIO.h>
#include <itkNiftiImageIO.h>
#include <itkNrrdImageIO.h>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <iostream>
#include <mutex>
#include <sstream>

#include "detail/io_common.hpp"
#include "dic/volume_io.hpp"

namespace dic {
namespace {

using Component = itk::IOComponentEnum;

itk::ImageIOBase::Pointer CreateImageIo(const std::string& path) {
  const std::string ext = detail::LowerExtension(path);
  if (ext == ".mha" || ext == ".mhd") return itk::MetaImageIO::New().GetPointer();
  if (ext == ".nrrd" || ext == ".nhdr") return itk::NrrdImageIO::New().GetPointer();
  if (ext == ".nii" || ext == ".nii.gz") return itk::NiftiImageIO::New().GetPointer();
  throw VolumeIoError(path, "not a MetaImage, NRRD or NIfTI file name");
}

template <typename T>
void ConvertComponents(const void* src, int64_t count, float* dst) {
  const T* in = static_cast<const T*>(src);
  for (int64_t i = 0; i < count; ++i) dst[i] = static_cast<float>(in[i]);
}

// Converts `count` components of `type` to float; false for a type ct-dic does not convert
// (count 0 only asks).
bool ConvertToFloat(Component type, const void* src, int64_t count, float* dst) {
  switch (type) {
    case Component::UCHAR: ConvertComponents<uint8_t>(src, count, dst); return true;
    case Component::CHAR: ConvertComponents<int8_t>(src, count, dst); return true;
    case Component::USHORT: ConvertComponents<uint16_t>(src, count, dst); return true;
    case Component::SHORT: ConvertComponents<int16_t>(src, count, dst); return true;
    case Component::UINT: ConvertComponents<uint32_t>(src, count, dst); return true;
    case Component::INT: ConvertComponents<int32_t>(src, count, dst); return true;
    case Component::FLOAT:
      if (count > 0) std::memcpy(dst, src, static_cast<std::size_t>(count) * sizeof(float));
      return true;
    case Component::DOUBLE: ConvertComponents<double>(src, count, dst); return true;
    default: return false;
  }
}

// ITK's MetaImage reader reports short data files on std::cout and carries on, leaving the rest of
// the buffer unset. While ITK reads or writes, std::cout and std::cerr are captured (one ITK call at
// a time, under a lock) so that nothing is printed and any message is turned into an error.
class CapturedStreams {
 public:
  CapturedStreams() : lock_(Mutex()), out_(std::cout.rdbuf(captured_.rdbuf())), err_(std::cerr.rdbuf(captured_.rdbuf())) {}
  ~CapturedStreams() {
    std::cout.rdbuf(out_);
    std::cerr.rdbuf(err_);
  }
  CapturedStreams(const CapturedStreams&) = delete;
  CapturedStreams& operator=(const CapturedStreams&) = delete;

  // Throws VolumeIoError naming `path` if ITK printed anything.
  void ThrowIfAnyMessage(const std::string& path,
                         const char* failure = "cannot read image data (truncated or corrupt?)") const {
    std::string text = captured_.str();
    for (char& c : text) {
      if (c == '\n') c = ' ';
    }
    while (!text.empty() && text.back() == ' ') text.pop_back();
    if (!text.empty()) throw VolumeIoError(path, std::string(failure) + ": " + text);
  }

 private:
  static std::mutex& Mutex() {
    static std::mutex mutex;
    return mutex;
  }
  std::lock_guard<std::mutex> lock_;
  std::ostringstream captured_;
  std::streambuf* out_;
  std::streambuf* err_;
};

// NIfTI's reader fills a short file's missing voxels silently: check the data is all there.
// Uncompressed: the file must reach vox_offset + data bytes. Gzipped: the stream is inflated once
// to count its bytes (a second pass over the file, paid only for .nii.gz).
void RequireCompleteNifti(const std::string& path, uint64_t data_bytes) {
  gzFile file = gzopen(path.c_str(), "rb");  // reads plain files too
  if (file == nullptr) throw VolumeIoError(path, "cannot open for reading");
  unsigned char header[176] = {};
  const int header_read = gzread(file, header, sizeof header);
  int32_t header_size = 0;
  std::memcpy(&header_size, header, 4);
  uint64_t offset = 352;
  if (header_read >= 112 && header_size == 348) {
    float vox_offset = 0.0f;
    std::memcpy(&vox_offset, header + 108, 4);
    offset = static_cast<uint64_t>(vox_offset);
  } else if (header_read >= 176 && header_size == 540) {
    int64_t vox_offset = 0;
    std::memcpy(&vox_offset, header + 168, 8);
    offset = static_cast<uint64_t>(vox_offset);
  }
  uint64_t total = header_read > 0 ? static_cast<uint64_t>(header_read) : 0;
  std::vector<unsigned char> chunk(1 << 20);
  int n = 0;
  while (total < offset + data_bytes && (n = gzread(file, chunk.data(), static_cast<unsigned>(chunk.size()))) > 0) {
    total += static_cast<uint64_t>(n);
  }
  gzclose(file);
  if (total < offset + data_bytes) {
    throw VolumeIoError(path, "file is truncated: " + std::to_string(total > offset ? total - offset : 0) + " of " +
                                  std::to_string(data_bytes) + " bytes of voxel data present");
  }
}

bool HasIdentityDirection(const itk::ImageIOBase& io) {
  const unsigned ndim = std::min(io.GetNumberOfDimensions(), 3u);
  for (unsigned r = 0; r < ndim; ++r) {
    const std::vector<double> axis = io.GetDirection(r);
    for (unsigned c = 0; c < std::min<std::size_t>(axis.size(), ndim); ++c) {
      if (std::abs(axis[c] - (r == c ? 1.0 : 0.0)) > 1e-6) return false;
    }
  }
  return true;
}

}  // namespace

Volume LoadItkImage(const std::string& path, const LoadOptions& options) {
  detail::RequireReadableFile(path);
  itk::ImageIOBase::Pointer io = CreateImageIo(path);
  if (!io->CanReadFile(path.c_str())) {
    throw VolumeIoError(path, std::string("not a readable ") + io->GetNameOfClass() + " file (bad or missing header)");
  }
  CapturedStreams streams;
  try {
    io->SetFileName(path);
    io->ReadImageInformation();
    streams.ThrowIfAnyMessage(path);
    const unsigned ndim = io->GetNumberOfDimensions();
    if (ndim < 2 || ndim > 4) {
      throw VolumeIoError(path, std::to_string(ndim) + "-D image; ct-dic reads 2-D or 3-D scalar images");
    }
    if (ndim == 4 && io->GetDimensions(3) != 1) {
      throw VolumeIoError(path, "4-D image with " + std::to_string(io->GetDimensions(3)) +
                                    " time points; ct-dic reads one 3-D volume");
    }
    if (io->GetNumberOfComponents() != 1) {
      throw VolumeIoError(path, "image has " + std::to_string(io->GetNumberOfComponents()) +
                                    " components per voxel (colour or vector); ct-dic reads scalar greyscale images");
    }
    const Component type = io->GetComponentType();
    const Dims dims{static_cast<int64_t>(io->GetDimensions(0)), static_cast<int64_t>(io->GetDimensions(1)),
                    ndim >= 3 ? static_cast<int64_t>(io->GetDimensions(2)) : 1};
    detail::RequireAllocatable(path, dims);

    Volume volume(dims);
    for (unsigned d = 0; d < 3; ++d) {
      volume.spacing_mm[d] = d < ndim ? io->GetSpacing(d) : 1.0;
      volume.origin_mm[d] = d < ndim ? io->GetOrigin(d) : 0.0;
      if (!(volume.spacing_mm[d] > 0.0) || !std::isfinite(volume.spacing_mm[d])) {
        throw VolumeIoError(path, "header gives a non-positive voxel spacing");
      }
    }
    volume.spacing_source = SpacingSource::kImageHeader;
    switch (type) {
      case Component::UCHAR: volume.source_type = SampleType::kUInt8; break;
      case Component::USHORT: volume.source_type = SampleType::kUInt16; break;
      case Component::FLOAT: volume.source_type = SampleType::kFloat32; break;
      default:
        volume.source_type = SampleType::kFloat32;
        volume.load_notes.push_back(std::string("sample type ") + itk::ImageIOBase::GetComponentTypeAsString(type) +
                                    " converted to float32");
    }
    if (!HasIdentityDirection(*io)) {
      volume.load_notes.push_back("direction cosines are not the identity; the voxel grid is used as stored");
    }

    const int64_t slice_size = dims.nx * dims.ny;
    const std::size_t component_size = io->GetComponentSize();
    const std::string ext = detail::LowerExtension(path);
    if (ext == ".nii" || ext == ".nii.gz") {
      RequireCompleteNifti(path, static_cast<uint64_t>(dims.voxel_count()) * component_size);
    }
    if (!ConvertToFloat(type, nullptr, 0, nullptr)) {
      throw VolumeIoError(path, std::string("unsupported sample type ") +
                                    itk::ImageIOBase::GetComponentTypeAsString(type));
    }
    io->SetUseStreamedReading(true);
    if (io->CanStreamRead() && type != Component::FLOAT) {
      // One slice at a time through the reader's own buffer type.
      std::vector<uint8_t> scratch(static_cast<std::size_t>(slice_size) * component_size);
      for (int64_t z = 0; z < dims.nz; ++z) {
        itk::ImageIORegion region(ndim);
        region.SetIndex(0, 0);
        region.SetIndex(1, 0);
        region.SetSize(0, static_cast<itk::SizeValueType>(dims.nx));
        region.SetSize(1, static_cast<itk::SizeValueType>(dims.ny));
        for (unsigned d = 2; d < ndim; ++d) {
          region.SetIndex(d, d == 2 ? z : 0);
          region.SetSize(d, 1);
        }
        io->SetIORegion(region);
        io->Read(scratch.data());
        streams.ThrowIfAnyMessage(path);
        ConvertToFloat(type, scratch.data(), slice_size, volume.slice(z));
        if (options.progress) options.progress(static_cast<double>(z + 1) / static_cast<double>(dims.nz));
      }
    } else {
      itk::ImageIORegion region(ndim);
      for (unsigned d = 0; d < ndim; ++d) {
        region.SetIndex(d, 0);
        region.SetSize(d, io->GetDimensions(d));
      }
      io->SetIORegion(region);
      if (type == Component::FLOAT) {
        io->Read(volume.data());
      } else {
        std::vector<uint8_t> buffer(static_cast<std::size_t>(dims.voxel_count()) * component_size);
        io->Read(buffer.data());
        ConvertToFloat(type, buffer.data(), dims.voxel_count(), volume.data());
      }
      if (options.progress) options.progress(1.0);
    }
    streams.ThrowIfAnyMessage(path);
    detail::ApplySpacingOverride(options, &volume);
    return volume;
  } catch (const itk::ExceptionObject& e) {
    std::string what = e.GetDescription();
    while (!what.empty() && (what.back() == '\n' || what.back() == ' ')) what.pop_back();
    throw VolumeIoError(path, "cannot read image data: " + what);
  } catch (const std::bad_alloc&) {
    throw VolumeIoError(path, "out of memory while reading");
  }
}

void SaveItkImage(const Volume& volume, const std::string& path, const SaveOptions& options) {
  if (volume.empty()) throw VolumeIoError(path, "refusing to write an empty volume");
  itk::ImageIOBase::Pointer io = CreateImageIo(path);
  const SampleType type = options.sample_type.value_or(volume.source_type);
  detail::AtomicOutput output(path);
  CapturedStreams streams;
  try {
    io->SetNumberOfDimensions(3);
    io->SetDimensions(0, static_cast<itk::SizeValueType>(volume.nx()));
    io->SetDimensions(1, static_cast<itk::SizeValueType>(volume.ny()));
    io->SetDimensions(2, static_cast<itk::SizeValueType>(volume.nz()));
    for (unsigned d = 0; d < 3; ++d) {
      io->SetSpacing(d, volume.spacing_mm[d]);
      io->SetOrigin(d, volume.origin_mm[d]);
      std::vector<double> axis(3, 0.0);
      axis[d] = 1.0;
      io->SetDirection(d, axis);
    }
    io->SetPixelType(itk::IOPixelEnum::SCALAR);
    io->SetNumberOfComponents(1);
    io->SetFileName(output.temp_path());
    itk::ImageIORegion region(3);
    for (unsigned d = 0; d < 3; ++d) {
      region.SetIndex(d, 0);
      region.SetSize(d, io->GetDimensions(d));
    }
    io->SetIORegion(region);

    const int64_t n = volume.voxel_count();
    if (type == SampleType::kFloat32) {
      io->SetComponentType(Component::FLOAT);
      io->Write(volume.data());
    } else {
      std::vector<uint8_t> buffer(static_cast<std::size_t>(n) * BytesPerSample(type));
      if (type == SampleType::kUInt8) {
        io->SetComponentType(Component::UCHAR);
        detail::ConvertToUnsigned(volume.data(), n, 255.0, path, buffer.data(), nullptr);
      } else {
        io->SetComponentType(Component::USHORT);
        detail::ConvertToUnsigned(volume.data(), n, 65535.0, path, nullptr,
                                  reinterpret_cast<uint16_t*>(buffer.data()));
      }
      io->Write(buffer.data());
    }
    streams.ThrowIfAnyMessage(path, "writing failed");
  } catch (const itk::ExceptionObject& e) {
    throw VolumeIoError(path, std::string("writing failed: ") + e.GetDescription());
  }
  if (options.progress) options.progress(1.0);
  output.Commit();
}

}  // namespace dic
