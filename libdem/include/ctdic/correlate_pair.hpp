// One correlation of two loaded scans and its result folder, shared by `correlate` and `series`.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "dic/box_motion.hpp"
#include "dic/correlation.hpp"
#include "dic/volume.hpp"
#include "ctdic/exports.hpp"

namespace ctdic {

// The correlation settings (everything but the scans and the output), as the command line gives them.
struct CorrelateSettings {
  std::string roi;
  std::string mask;
  std::string spacing;
  std::string box_motion = "auto";
  std::optional<double> shear_plane_z;
  std::string shear_direction = "x";
  dic::BoxMotionOptions box_options;
  dic::CorrelationOptions options;
  ExportOptions exports;
  ExportArgs export_args;
  bool force = false;
  dic::Volume mask_volume;  // loaded by LoadMask
};

// Parses and checks the settings (UsageError naming the option).
void PrepareSettings(CorrelateSettings* settings);
// Loads --mask (if any) and checks it against the reference's size.
void LoadMask(const dic::Volume& reference, CorrelateSettings* settings);

// Throws UsageError if `output` is a file, or holds results and --force was not given.
void RequireOutputFolder(const std::string& output, bool force);
bool HoldsResults(const std::string& dir);

// Loads a scan with the settings' spacing, with a progress bar.
dic::Volume LoadScan(const std::string& path, const std::string& label, const CorrelateSettings& settings);

// Loads the reference and the deformed scan side by side (one thread each, one progress bar); a
// failure names its file, the reference's first where both fail.
std::pair<dic::Volume, dic::Volume> LoadScanPair(const std::string& reference, const std::string& deformed,
                                                 const CorrelateSettings& settings);

struct PairNames {
  std::string reference;  // paths, for messages and summary.json
  std::string deformed;
  double load_seconds = 0.0;
};

// Correlates the pair and writes `output` (points.csv, strain.csv, field.vti, maps/, summary.json)
// through a temporary folder renamed at the end; prints the final line. Returns the summary.
dic::CorrelationSummary CorrelatePair(const dic::Volume& reference, const dic::Volume& deformed, const PairNames& names,
                                      const CorrelateSettings& settings, const std::string& output);

struct ScanRef {
  std::string name;  // "A", ...
  std::string path;  // the file or folder
};

// Correlates each increment of `scans` (the one before against the next) into `folder`/<A>-<B>, each
// scan loaded once; an increment whose folder already holds results is kept when `keep`. `done(k, name,
// pair_folder)` is called after increment k (1-based: scans k-1 and k), kept or made.
void CorrelateIncrements(
    const std::vector<ScanRef>& scans, CorrelateSettings settings, const std::string& folder, bool keep,
    const std::function<void(std::size_t, const std::string&, const std::string&)>& done);

// Under an MPI launcher (ctdic/cluster.hpp), every rank calls it: the increments of `scans` correlated
// into `folder`/<A>-<B>, dealt over the ranks, each loading its own pairs' scans (`folder` must be on a
// file system they share). Throws on rank 0, naming the increment and the rank, if one failed.
void CorrelateIncrementsOverRanks(const std::vector<ScanRef>& scans, CorrelateSettings settings,
                                  const std::string& folder);

}  // namespace ctdic
