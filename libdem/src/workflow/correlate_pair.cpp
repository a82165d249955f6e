#include "ctdic/correlate_pair.hpp"

#include <sys/resource.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <unistd.h>

#include "ctdic/cluster.hpp"
#include "ctdic/files.hpp"
#include "dic/correlation.hpp"
#include "dic/field_io.hpp"
#include "dic/simd.hpp"

namespace ctdic {

namespace fs = std::filesystem;

namespace {

double PeakMemoryBytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) * 1024.0;
}

// Checks that the two scans can be compared point by point.
void RequireComparable(const CorrelateSettings& args, const PairNames& names, const dic::Volume& ref,
                       const dic::Volume& def) {
  for (int a = 0; a < 3; ++a) {
    if (std::abs(ref.spacing_mm[a] - def.spacing_mm[a]) > 1e-6 * ref.spacing_mm[a]) {
      throw UsageError("scans have different voxel spacing: " + names.reference + " is " +
                       FormatTriple(ref.spacing_mm) + " mm, " + names.deformed + " is " + FormatTriple(def.spacing_mm) +
                       " mm (pass --spacing if one of them is wrong)");
    }
  }
  if (ref.dims() == def.dims()) return;
  const int reach = args.options.subset / 2 + 2;
  const int64_t n[3] = {def.nx(), def.ny(), def.nz()};
  bool inside = args.options.roi.has_value();
  for (int a = 0; a < 3 && inside; ++a) {
    inside = args.options.roi->lo[a] - reach >= 0 && args.options.roi->hi[a] + reach <= n[a] - 1;
  }
  if (!inside) {
    throw UsageError("scans have different dimensions: " + names.reference + " is " + dic::ToString(ref.dims()) +
                     ", " + names.deformed + " is " + dic::ToString(def.dims()) +
                     "; give a --roi whose subsets lie inside both");
  }
}

nlohmann::json RigidJson(const dic::RigidMotion& m, const std::array<double, 3>& spacing) {
  return {{"translation_voxels", m.translation},
          {"translation_mm", {m.translation[0] * spacing[0], m.translation[1] * spacing[1], m.translation[2] * spacing[2]}},
          {"rotation_rad", m.rotation},
          {"centre_voxels", m.centre},
          {"points", m.points},
          {"rms_residual_voxels", m.rms_residual}};
}

// What each component of a box's motion was fitted to, or assumed to be.
nlohmann::json SourcesJson(const std::array<dic::MotionSource, dic::kMotionComponents>& sources) {
  nlohmann::json j;
  for (int k = 0; k < dic::kMotionComponents; ++k) {
    j[dic::MotionComponentName(k)] = dic::ToString(sources[static_cast<std::size_t>(k)]);
  }
  return j;
}

nlohmann::json Summary(const CorrelateSettings& args, const PairNames& names, const dic::Volume& ref,
                       const dic::DisplacementField& field, const dic::CorrelationSummary& s,
                       const std::optional<dic::BoxMotion>& boxes, double write_seconds) {
  const dic::CorrelationOptions& o = args.options;
  nlohmann::json j;
  j["inputs"] = {{"reference", names.reference},
                 {"deformed", names.deformed},
                 {"mask", args.mask.empty() ? nlohmann::json(nullptr) : nlohmann::json(args.mask)},
                 {"dims", {ref.nx(), ref.ny(), ref.nz()}},
                 {"spacing_mm", ref.spacing_mm}};
  nlohmann::json settings = {{"subset", o.subset},
                             {"step", o.step},
                             {"search", o.search_radius},
                             {"smooth_sigma_voxels", o.smoothing},
                             {"box_motion", args.box_motion},
                             {"max_iterations", o.max_iterations},
                             {"convergence_voxels", o.convergence},
                             {"min_zncc", o.min_zncc},
                             {"propagation_zncc", o.propagation_zncc},
                             {"min_specimen_fraction", o.min_specimen_fraction},
                             {"max_predicted_error_voxels", o.max_predicted_error},
                             {"strain_window", args.exports.strain.window},
                             {"threads", s.threads},
                             {"simd", std::string(dic::SimdPathName(dic::ActiveSimdPath()))}};
  if (o.roi) settings["roi"] = {{o.roi->lo[0], o.roi->hi[0]}, {o.roi->lo[1], o.roi->hi[1]}, {o.roi->lo[2], o.roi->hi[2]}};
  j["settings"] = settings;
  j["grid"] = {{"origin", field.origin}, {"step", field.step}, {"points", field.grid}};
  nlohmann::json counts;
  for (int k = 0; k < dic::kPointStatusCount; ++k) {
    counts[dic::ToString(static_cast<dic::PointStatus>(k))] = s.status_counts[static_cast<std::size_t>(k)];
  }
  j["status_counts"] = counts;
  j["rigid_offset"] = {{"source", s.rigid_offset_source},
                       {"voxels", s.rigid_offset},
                       {"mm",
                        {s.rigid_offset[0] * ref.spacing_mm[0], s.rigid_offset[1] * ref.spacing_mm[1],
                         s.rigid_offset[2] * ref.spacing_mm[2]}}};
  if (boxes) {
    j["box_motion"] = {{"method", boxes->method},
                       {"shear_plane_z_voxels", boxes->shear_plane_z},
                       {"shear_plane_z_mm", boxes->shear_plane_z * ref.spacing_mm[2]},
                       {"shear_plane_source", boxes->plane_source},
                       {"lower", RigidJson(boxes->lower, ref.spacing_mm)},
                       {"upper", RigidJson(boxes->upper, ref.spacing_mm)},
                       {"from", {{"lower", SourcesJson(boxes->lower_sources)}, {"upper", SourcesJson(boxes->upper_sources)}}},
                       {"soil_fit",
                        {{"lower", RigidJson(boxes->soil_lower, ref.spacing_mm)},
                         {"upper", RigidJson(boxes->soil_upper, ref.spacing_mm)}}}};
    if (boxes->walls) {
      // For the walls, `points` counts wall voxels and the residual is in grey levels.
      j["box_motion"]["walls"] = {{"lower_zncc", boxes->walls->lower_correlation},
                                  {"upper_zncc", boxes->walls->upper_correlation},
                                  {"lower_voxels", boxes->walls->lower.points},
                                  {"upper_voxels", boxes->walls->upper.points},
                                  {"lower_rms_grey", boxes->walls->lower.rms_residual},
                                  {"upper_rms_grey", boxes->walls->upper.rms_residual},
                                  {"note", boxes->walls->note}};
    } else {
      j["box_motion"]["walls"] = nullptr;
    }
  } else {
    j["box_motion"] = nullptr;
  }
  j["grey_levels"] = {{"specimen_threshold", s.specimen_threshold},
                      {"noise_sigma", s.noise_sigma},
                      {"min_subset_stddev", s.min_subset_stddev}};
  j["search"] = {{"seeds", s.seeds},
                 {"fft_searches", s.fft_searches},
                 {"multiresolution_searches", s.multiresolution_searches},
                 {"mean_iterations", s.mean_iterations},
                 {"median_iterations", s.median_iterations},
                 {"slow_converged", s.slow_converged}};
  nlohmann::json timing = {{"load", names.load_seconds}};
  for (const auto& [stage, seconds] : s.stage_seconds) timing[stage] = seconds;
  timing["write"] = write_seconds;
  timing["correlation_total"] = s.total_seconds;
  j["timing_seconds"] = timing;
  j["points_per_second"] = s.total_seconds > 0 ? static_cast<double>(field.points.size()) / s.total_seconds : 0.0;
  j["peak_memory_bytes"] = PeakMemoryBytes();
  return j;
}

}  // namespace

bool HoldsResults(const std::string& dir) {
  std::error_code ec;
  return fs::exists(fs::path(dir) / "points.csv", ec) || fs::exists(fs::path(dir) / "summary.json", ec);
}

void RequireOutputFolder(const std::string& output, bool force) {
  std::error_code ec;
  if (fs::exists(output, ec) && !fs::is_directory(output, ec)) throw UsageError(output + ": exists and is not a folder");
  if (HoldsResults(output) && !force) throw UsageError(output + ": already holds results; pass --force to replace them");
}

void PrepareSettings(CorrelateSettings* args) {
  if (!args->roi.empty()) {
    dic::GridRegion region;
    if (!dic::ParseGridRegion(args->roi, &region)) {
      throw UsageError("--roi: expected X0:X1,Y0:Y1,Z0:Z1 with X0 <= X1 (voxels), got '" + args->roi + "'");
    }
    args->options.roi = region;
  }
  if (args->box_motion != "auto" && args->box_motion != "off") {
    throw UsageError("--box-motion: '" + args->box_motion + "' is not one of auto, off");
  }
  args->options.estimate_rigid_offset = args->box_motion == "auto";
  args->box_options.shear_plane_z = args->shear_plane_z;
  if (args->shear_direction != "x" && args->shear_direction != "y") {
    throw UsageError("--shear-direction: '" + args->shear_direction + "' is not one of x, y");
  }
  args->box_options.shear_axis = args->shear_direction == "x" ? 0 : 1;
  std::string why;
  if (!args->options.IsValid(&why)) throw UsageError(why);
  ParseExportArgs(args->export_args, &args->exports);
}

dic::Volume LoadScan(const std::string& path, const std::string& label, const CorrelateSettings& settings) {
  ProgressBar bar("loading " + label);
  return dic::LoadVolume(path, MakeLoadOptions(settings.spacing, &bar));
}

std::pair<dic::Volume, dic::Volume> LoadScanPair(const std::string& reference, const std::string& deformed,
                                                 const CorrelateSettings& settings) {
  ProgressBar bar("loading the scans");
  std::mutex lock;
  double done[2] = {0.0, 0.0};
  const auto part = [&](int k) {
    dic::LoadOptions options = MakeLoadOptions(settings.spacing, nullptr);
    options.progress = [&, k](double fraction) {
      const std::lock_guard<std::mutex> hold(lock);
      done[k] = fraction;
      bar.Update(0.5 * (done[0] + done[1]));
    };
    return options;
  };
  std::pair<dic::Volume, dic::Volume> scans;
  RunSideBySide({[&] { scans.first = dic::LoadVolume(reference, part(0)); },
                 [&] { scans.second = dic::LoadVolume(deformed, part(1)); }});
  return scans;
}

void LoadMask(const dic::Volume& reference, CorrelateSettings* args) {
  if (args->mask.empty()) return;
  args->mask_volume = dic::LoadVolume(args->mask);
  if (args->mask_volume.dims() != reference.dims()) {
    throw UsageError("--mask: " + args->mask + " is " + dic::ToString(args->mask_volume.dims()) +
                     ", the reference is " + dic::ToString(reference.dims()));
  }
  args->options.mask = &args->mask_volume;
}

dic::CorrelationSummary CorrelatePair(const dic::Volume& ref, const dic::Volume& def, const PairNames& names,
                                      const CorrelateSettings& args, const std::string& output) {
  RequireComparable(args, names, ref, def);
  if (args.options.roi) {
    const int64_t n[3] = {ref.nx(), ref.ny(), ref.nz()};
    for (int a = 0; a < 3; ++a) {
      if (args.options.roi->lo[a] < 0 || args.options.roi->hi[a] > n[a] - 1) {
        throw UsageError("--roi: " + args.roi + " lies outside the scan (x 0:" + std::to_string(n[0] - 1) + ", y 0:" +
                         std::to_string(n[1] - 1) + ", z 0:" + std::to_string(n[2] - 1) + ")");
      }
    }
  }
  // Box motion: each half's coarse motion seeds the correlation; the fitted rigid motions follow.
  // This pair's options: the box guess must not carry over to the next pair of a series.
  dic::CorrelationOptions options = args.options;
  std::optional<dic::CoarseBoxMotion> coarse;
  std::optional<dic::WallMotion> walls;
  std::string walls_missing;
  if (args.box_motion == "auto" && ref.dims() == def.dims()) {
    coarse = dic::EstimateCoarseBoxMotion(ref, def, args.box_options);
    walls = dic::RegisterBoxWalls(ref, def, *coarse, &walls_missing);
    // The gap between the walls is the apparatus's shear plane, unless one was given.
    if (walls && walls->gap_z && !args.box_options.shear_plane_z) {
      coarse->shear_plane_z = *walls->gap_z;
      coarse->plane_source = "gap between the box walls";
    }
    const std::array<double, 3> lower = walls ? walls->lower.translation : coarse->lower;
    const std::array<double, 3> upper = walls ? walls->upper.translation : coarse->upper;
    options.two_box_guess = dic::CorrelationOptions::TwoBoxGuess{coarse->shear_plane_z, lower, upper};
    if (walls) options.excluded_columns = &walls->wall_columns;  // wall voxels move with the box, not the soil
  }
  dic::CorrelationSummary summary;
  dic::DisplacementField field;
  {
    ProgressBar bar("correlating");
    field = dic::Correlate(ref, def, options, &summary, [&bar](int64_t done, int64_t total) {
      bar.Update(total > 0 ? static_cast<double>(done) / static_cast<double>(total) : 1.0);
    });
  }

  std::optional<dic::BoxMotion> boxes;
  if (coarse) {
    boxes = dic::FitBoxMotion(field, *coarse, args.box_options.exclusion.value_or(2.0 * args.options.subset), walls,
                              walls_missing);
  }

  // Results go to a temporary folder beside OUT, renamed into place when complete.
  const auto t1 = std::chrono::steady_clock::now();
  std::error_code ec;
  const fs::path out(output);
  const fs::path parent = out.has_parent_path() ? out.parent_path() : fs::path(".");
  const fs::path temp = parent / ("." + out.filename().string() + ".tmp-" + std::to_string(getpid()));
  fs::remove_all(temp, ec);
  fs::create_directories(temp, ec);
  if (ec) throw UsageError(output + ": cannot create the output folder: " + ec.message());
  try {
    RunSideBySide({
        [&] { dic::WritePointsCsv(field, ref.spacing_mm, (temp / "points.csv").string(), boxes ? &*boxes : nullptr); },
        [&] { WriteExports(field, ref.spacing_mm, ref.dims(), args.exports, temp.string()); },
    });
    const double write_seconds = SecondsSince(t1);
    std::ofstream json(temp / "summary.json");
    json << Summary(args, names, ref, field, summary, boxes, write_seconds).dump(2) << "\n";
    if (!json) throw UsageError(output + ": writing summary.json failed");
    json.close();
    fs::remove_all(out, ec);
    fs::rename(temp, out, ec);
    if (ec) throw UsageError(output + ": cannot move the results into place: " + ec.message());
  } catch (...) {
    fs::remove_all(temp, ec);
    throw;
  }

  const auto& c = summary.status_counts;
  const int64_t computed = static_cast<int64_t>(field.points.size()) -
                           c[static_cast<int>(dic::PointStatus::kOutOfBounds)] -
                           c[static_cast<int>(dic::PointStatus::kOutsideSpecimen)];
  if (computed > 0 && c[static_cast<int>(dic::PointStatus::kLowTexture)] == computed) {
    std::fprintf(stderr, "ct-dic: warning: every point inside the specimen is low texture: the scan has no usable "
                         "grey-level texture\n");
  }
  std::fprintf(stderr, "correlated %zu points in %.2f s (%.0f points/s, %d threads): %ld converged",
               field.points.size(), summary.total_seconds,
               summary.total_seconds > 0 ? static_cast<double>(field.points.size()) / summary.total_seconds : 0.0,
               summary.threads, static_cast<long>(c[0]));
  for (int k = 1; k < dic::kPointStatusCount; ++k) {
    if (c[static_cast<std::size_t>(k)] > 0) {
      std::fprintf(stderr, ", %ld %s", static_cast<long>(c[static_cast<std::size_t>(k)]),
                   dic::ToString(static_cast<dic::PointStatus>(k)));
    }
  }
  if (boxes) {
    std::fprintf(stderr,
                 "; shear plane z = %.1f (%s); lower box %.2f, %.2f, %.2f, upper box %.2f, %.2f, %.2f voxels, from the %s",
                 boxes->shear_plane_z, boxes->plane_source.c_str(), boxes->lower.translation[0],
                 boxes->lower.translation[1], boxes->lower.translation[2], boxes->upper.translation[0],
                 boxes->upper.translation[1], boxes->upper.translation[2], boxes->method.c_str());
    if (boxes->upper_sources[2] == dic::MotionSource::kLowerBox) {
      std::fprintf(stderr, "; the upper box's z and tilt are taken as the lower box's (the halves do not move apart: "
                           "the soil's rise above the plane is dilation)");
    }
  } else {
    std::fprintf(stderr, "; rigid offset %.1f, %.1f, %.1f voxels (%s)", summary.rigid_offset[0],
                 summary.rigid_offset[1], summary.rigid_offset[2], summary.rigid_offset_source.c_str());
  }
  std::fprintf(stderr, " -> %s\n", output.c_str());
  return summary;
}


namespace {

// Increment k of `scans` (scans k-1 and k, loaded as `ref` and `def`) into `folder`/<A>-<B>.
void CorrelateIncrement(const dic::Volume& ref, const dic::Volume& def, const std::vector<ScanRef>& scans,
                        std::size_t k, CorrelateSettings& settings, const std::string& folder) {
  const std::string name = scans[k - 1].name + "-" + scans[k].name;
  settings.exports.maps.title_prefix = name + ": ";
  CorrelatePair(ref, def, {scans[k - 1].path, scans[k].path, 0.0}, settings, (fs::path(folder) / name).string());
}

}  // namespace

void CorrelateIncrements(
    const std::vector<ScanRef>& scans, CorrelateSettings settings, const std::string& folder, bool keep,
    const std::function<void(std::size_t, const std::string&, const std::string&)>& done) {
  settings.force = true;
  dic::Volume previous;  // the last deformed scan, the next increment's reference
  for (std::size_t k = 1; k < scans.size(); ++k) {
    const std::string name = scans[k - 1].name + "-" + scans[k].name;
    const std::string pair = (fs::path(folder) / name).string();
    if (keep && HoldsResults(pair)) {
      previous = dic::Volume();
    } else {
      dic::Volume ref =
          previous.empty() ? LoadScan(scans[k - 1].path, scans[k - 1].name, settings) : std::move(previous);
      dic::Volume def = LoadScan(scans[k].path, scans[k].name, settings);
      CorrelateIncrement(ref, def, scans, k, settings, folder);
      previous = std::move(def);
    }
    if (done) done(k, name, pair);
  }
}

void CorrelateIncrementsOverRanks(const std::vector<ScanRef>& scans, CorrelateSettings settings,
                                  const std::string& folder) {
  const Cluster& cluster = Cluster::Get();
  settings.force = true;
  const std::size_t increments = scans.empty() ? 0 : scans.size() - 1;
  const std::vector<TaskOutcome> made = RunOverRanks(
      cluster, increments,
      [&](std::size_t j) {
        const std::size_t k = j + 1;
        std::fprintf(stderr, "increment %s-%s on %s\n", scans[k - 1].name.c_str(), scans[k].name.c_str(),
                     cluster.Name().c_str());
        const dic::Volume ref = LoadScan(scans[k - 1].path, scans[k - 1].name, settings);
        const dic::Volume def = LoadScan(scans[k].path, scans[k].name, settings);
        CorrelateIncrement(ref, def, scans, k, settings, folder);
        return nlohmann::json::object();
      },
      "increments");
  if (!cluster.root()) return;
  for (std::size_t j = 0; j < made.size(); ++j) {
    if (!made[j].ok) {
      throw UsageError("increment " + scans[j].name + "-" + scans[j + 1].name + " on " +
                       cluster.NameOf(made[j].rank) + ": " + made[j].failure);
    }
  }
}

}  // namespace ctdic
