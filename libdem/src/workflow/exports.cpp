#include "ctdic/exports.hpp"

#include <exception>
#include <filesystem>
#include <thread>

#include "ctdic/files.hpp"
#include "dic/field_io.hpp"
#include "dic/vtk_io.hpp"

namespace ctdic {

namespace fs = std::filesystem;

void RunSideBySide(const std::vector<std::function<void()>>& jobs) {
  std::vector<std::exception_ptr> failures(jobs.size());
  std::vector<std::thread> threads;
  threads.reserve(jobs.size());
  for (std::size_t k = 0; k < jobs.size(); ++k) {
    threads.emplace_back([&, k] {
      try {
        jobs[k]();
      } catch (...) {
        failures[k] = std::current_exception();
      }
    });
  }
  for (std::thread& t : threads) t.join();
  for (const std::exception_ptr& failure : failures) {
    if (failure) std::rethrow_exception(failure);
  }
}

void WriteExports(const dic::DisplacementField& field, const std::array<double, 3>& spacing_mm,
                  const dic::Dims& scan_dims, const ExportOptions& options, const std::string& directory) {
  const dic::StrainField strain = dic::ComputeStrain(field, spacing_mm, options.strain);
  std::error_code ec;
  fs::create_directories(fs::path(directory) / "maps", ec);
  if (options.tiff) fs::create_directories(fs::path(directory) / "tiff", ec);
  std::vector<std::function<void()>> jobs = {
      [&] { dic::WriteStrainCsv(strain, (fs::path(directory) / "strain.csv").string()); },
      [&] { dic::WriteFieldVti(field, &strain, spacing_mm, (fs::path(directory) / "field.vti").string()); },
      [&] { dic::WriteSectionMaps(field, strain, spacing_mm, options.maps, (fs::path(directory) / "maps").string()); },
  };
  if (options.tiff) {
    jobs.emplace_back([&] {
      dic::WriteScalarStacks(field, strain, spacing_mm, (fs::path(directory) / "tiff").string(),
                             options.resample ? std::optional<dic::Dims>(scan_dims) : std::nullopt);
    });
  }
  RunSideBySide(jobs);
}

void ParseExportArgs(const ExportArgs& args, ExportOptions* options) {
  std::string why;
  if (!options->strain.IsValid(&why)) throw UsageError(why);
  if (!args.section.empty() && !dic::ParseSectionSpec(args.section, &options->maps.section)) {
    throw UsageError("--section: expected xz, yz or xy, optionally @POSITION in voxels (e.g. xz@48), got '" +
                     args.section + "'");
  }
  for (const std::string& r : args.ranges) {
    if (!dic::ParseMapRange(r, &options->maps.ranges)) {
      throw UsageError("--range: expected NAME=LO:HI with NAME one of displacement, shear, volumetric, gamma_xz and "
                       "LO < HI, got '" + r + "'");
    }
  }
}

}  // namespace ctdic
