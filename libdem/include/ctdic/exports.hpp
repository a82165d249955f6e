// The files a correlation result is exported to, shared by `correlate` and `export`.
#pragma once

#include <array>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "dic/correlation.hpp"
#include "dic/section_maps.hpp"
#include "dic/strain.hpp"

namespace ctdic {

struct ExportOptions {
  dic::StrainOptions strain;
  dic::SectionMapOptions maps;
  bool tiff = false;      // float TIFF stacks of the scalar fields in tiff/
  bool resample = false;  // ... resampled to the scan's voxel grid
};

// Writes strain.csv, field.vti, maps/*.png (and tiff/*.tif) for `field` into `directory`; `scan_dims`
// is the scan's size, for resampled stacks.
void WriteExports(const dic::DisplacementField& field, const std::array<double, 3>& spacing_mm,
                  const dic::Dims& scan_dims, const ExportOptions& options, const std::string& directory);

// Runs `jobs` side by side, a thread each (writing files is mostly formatting and compressing, one
// core's work per file), and once all have ended rethrows the first failure in the jobs' order.
void RunSideBySide(const std::vector<std::function<void()>>& jobs);

// The export options as text (--section, --range), parsed into ExportOptions by ParseExportArgs.
struct ExportArgs {
  std::string section;
  std::vector<std::string> ranges;
};
void ParseExportArgs(const ExportArgs& args, ExportOptions* options);

}  // namespace ctdic
