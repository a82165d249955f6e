// ct-dic info SCAN: what a scan holds (size, sample type, spacing, grey levels, memory).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "cli_common.hpp"

namespace ctdic {
namespace {

struct InfoArgs {
  std::string scan;
  std::string spacing;
  int bins = 16;
  bool json = false;
};

void PrintText(const InfoArgs& args, const dic::Volume& v, const dic::VolumeStats& s) {
  std::ostringstream os;
  os << std::setprecision(6);
  const auto row = [&os](const char* label) -> std::ostream& {
    return os << std::left << std::setw(13) << label << std::right;
  };
  const std::array<double, 3> extent = {v.nx() * v.spacing_mm[0], v.ny() * v.spacing_mm[1], v.nz() * v.spacing_mm[2]};
  row("file") << args.scan << " (" << DescribeFormat(args.scan) << ")\n";
  row("dimensions") << dic::ToString(v.dims()) << " voxels (X x Y x Z)\n";
  row("sample type") << dic::ToString(v.source_type) << " (held as float32)\n";
  row("spacing") << FormatTriple(v.spacing_mm) << " mm (" << dic::ToString(v.spacing_source) << ")\n";
  row("extent") << FormatTriple(extent, 4) << " mm\n";
  row("origin") << FormatTriple(v.origin_mm) << " mm\n";
  if (s.finite_count > 0) {
    row("grey levels") << "min " << s.min << "  max " << s.max << "  mean " << std::setprecision(5) << s.mean
                       << "  std " << s.stddev << std::setprecision(6) << "\n";
  }
  if (s.nonfinite_count > 0) row("non-finite") << s.nonfinite_count << " voxels (NaN or inf)\n";
  row("memory") << FormatBytes(static_cast<double>(v.memory_bytes())) << " in memory (4 bytes/voxel), "
                << FormatBytes(DiskBytes(args.scan)) << " on disk\n";
  for (const std::string& note : v.load_notes) row("note") << note << "\n";
  if (!s.histogram.empty() && s.finite_count > 0) {
    os << "histogram (" << s.histogram.size() << " bins over min..max, % of voxels)\n";
    const int64_t peak = *std::max_element(s.histogram.begin(), s.histogram.end());
    const double width = (s.max - s.min) / static_cast<double>(s.histogram.size());
    for (std::size_t b = 0; b < s.histogram.size(); ++b) {
      const double lo = s.min + width * static_cast<double>(b);
      const double pct = 100.0 * static_cast<double>(s.histogram[b]) / static_cast<double>(s.finite_count);
      const int bar = peak > 0 ? static_cast<int>(40.0 * static_cast<double>(s.histogram[b]) / peak + 0.5) : 0;
      char line[160];
      std::snprintf(line, sizeof line, "  %10.4g .. %-10.4g %5.1f%% %s\n", lo, lo + width, pct,
                    std::string(static_cast<std::size_t>(bar), '#').c_str());
      os << line;
    }
  }
  std::cout << os.str();
}

void PrintJson(const InfoArgs& args, const dic::Volume& v, const dic::VolumeStats& s) {
  nlohmann::json j;
  j["file"] = args.scan;
  j["format"] = DescribeFormat(args.scan);
  j["dims"] = {v.nx(), v.ny(), v.nz()};
  j["sample_type"] = dic::ToString(v.source_type);
  j["spacing_mm"] = v.spacing_mm;
  j["spacing_source"] = dic::ToString(v.spacing_source);
  j["origin_mm"] = v.origin_mm;
  j["min"] = s.min;
  j["max"] = s.max;
  j["mean"] = s.mean;
  j["std"] = s.stddev;
  j["nonfinite_voxels"] = s.nonfinite_count;
  j["histogram"] = s.histogram;
  j["memory_bytes"] = v.memory_bytes();
  j["disk_bytes"] = DiskBytes(args.scan);
  j["notes"] = v.load_notes;
  std::cout << j.dump(2) << "\n";
}

}  // namespace

Command AddInfo(CLI::App& app) {
  auto args = std::make_shared<InfoArgs>();
  CLI::App* cmd = app.add_subcommand("info", "Describe a CT scan: size, sample type, spacing, grey levels, memory");
  cmd->add_option("scan", args->scan, "scan: a TIFF slice folder, a multi-page TIFF, .mha/.mhd, .nrrd, .nii(.gz)")
      ->required();
  AddSpacingOption(cmd, &args->spacing);
  cmd->add_option("--bins", args->bins, "histogram bins")->check(CLI::Range(1, 256));
  cmd->add_flag("--json", args->json, "print JSON instead of text");
  return {cmd, [args] {
            ProgressBar bar("loading");
            const dic::Volume volume = dic::LoadVolume(args->scan, MakeLoadOptions(args->spacing, &bar));
            bar.Finish();
            const dic::VolumeStats stats = dic::ComputeStats(volume, args->bins);
            if (args->json) {
              PrintJson(*args, volume, stats);
            } else {
              PrintText(*args, volume, stats);
            }
          }};
}

}  // namespace ctdic
