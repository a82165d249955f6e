// TIFF reading from memory, for the fuzz target and tests (internal).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "dic/volume.hpp"
#include "dic/volume_io.hpp"

namespace dic::detail {

// Reads a (multi-page) TIFF held in memory, as LoadTiffStack reads a file. `name` is used in error
// messages. Volumes of more than `max_voxels` voxels are refused (the fuzzer keeps memory small).
Volume ReadTiffFromMemory(const uint8_t* data, std::size_t size, const std::string& name,
                          int64_t max_voxels, const LoadOptions& options = {});

}  // namespace dic::detail
