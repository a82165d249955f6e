// libFuzzer target for the TIFF loader: any input either loads or throws dic::VolumeIoError.
// Built with -DCTDIC_FUZZ=ON (clang); run by tools/fuzz-tiff.sh for a bounded time.
#include <cstddef>
#include <cstdint>

#include "detail/tiff_internal.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  try {
    // 4 Mi voxels (16 MiB as float) keeps each input cheap.
    dic::detail::ReadTiffFromMemory(data, size, "fuzz-input", int64_t{1} << 22);
  } catch (const dic::VolumeIoError&) {
    // Refusing bad input is the expected outcome; any other exception or a crash is a finding.
  }
  return 0;
}
