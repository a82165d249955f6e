// ct-dic validate CONFIG -o OUT: the whole measurement chain where the truth is known. Simulates the
// test (or reuses a simulation), renders its scan points, correlates every increment, computes strain,
// and holds displacements, strain profiles, the shear band and the box motions against the DEM's exact
// motion (dem::GroundTruth coarse-grained at the subset's scale).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <numeric>

#include "cli_common.hpp"
#include "ctdic/cluster.hpp"
#include "ctdic/correlate_pair.hpp"
#include "ctdic/plots.hpp"
#include "ctdic/render_series.hpp"
#include "ctdic/simulate_run.hpp"
#include "dem/config.hpp"
#include "dem/ground_truth.hpp"
#include "dem/render.hpp"
#include "dic/field_comparison.hpp"
#include "dic/field_io.hpp"
#include "dic/strain.hpp"

namespace fs = std::filesystem;

namespace ctdic {
namespace {

struct ValidateArgs {
  std::string config;
  std::vector<std::string> overrides;
  std::string output;
  std::string imaging;
  std::string simulation;  // reuse this simulate output
  bool strict = false;
  double band_level = dic::kShearBandLevel;  // the band: rows where |gamma_xz| reaches this share of its peak
  CorrelateSettings settings;
};

// The acceptance bounds, reported as pass or fail.
constexpr double kMedianBoundOutside = 0.05;  // voxels

nlohmann::json StatsJson(const dic::ErrorStats& s) {
  const auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  return {{"points", s.count},
          {"median_voxels", num(s.median)},
          {"p95_voxels", num(s.p95)},
          {"bias_voxels", {num(s.bias[0]), num(s.bias[1]), num(s.bias[2])}},
          {"rms_voxels", {num(s.rms[0]), num(s.rms[1]), num(s.rms[2])}}};
}

std::array<double, 3> JsonTriple(const nlohmann::json& j) { return j.get<std::array<double, 3>>(); }

struct IncrementResult {
  std::string name;
  nlohmann::json json;
  dic::ErrorStats outside, inside, all;
  dic::ShearBand measured, truth;
  fig::Canvas figure{0.0, 0.0};
  bool box_ok = true;
};

// The increment's figure: the error map on the middle x-z section beside the gamma_xz profiles.
fig::Canvas IncrementFigure(const std::string& name, const dic::DisplacementField& field,
                            const dem::FieldOfView& fov, const dic::FieldComparison& c) {
  const int64_t j = field.grid[1] / 2;
  std::vector<double> section(static_cast<std::size_t>(field.grid[0] * field.grid[2]), NAN);
  for (int64_t kz = 0; kz < field.grid[2]; ++kz) {
    for (int64_t i = 0; i < field.grid[0]; ++i) {
      section[static_cast<std::size_t>(i + field.grid[0] * kz)] =
          c.error_norm[static_cast<std::size_t>(i + field.grid[0] * (j + field.grid[1] * kz))];
    }
  }
  // The map's cells span the grid's points, each a step wide, in mm.
  const double half = 0.5 * field.step;
  const std::array<double, 3> lo_mm = fov.ToMm({field.origin[0] - half, 0.0, field.origin[2] - half});
  const std::array<double, 3> hi_mm = fov.ToMm({field.origin[0] + (field.grid[0] - 0.5) * field.step, 0.0,
                                                field.origin[2] + (field.grid[2] - 0.5) * field.step});
  char where[64];
  std::snprintf(where, sizeof where, "%.1f",
                fov.ToMm({0, static_cast<double>(field.origin[1] + j * field.step), 0})[1]);
  fig::MapSpec map;
  map.title = name + ": |DVC - truth| on the section y = " + where + " mm";
  map.cols = static_cast<int>(field.grid[0]);
  map.rows = static_cast<int>(field.grid[2]);
  map.values = section;
  map.scale = {0.0, 0.2, false, "voxels"};
  map.x_mm = {lo_mm[0], hi_mm[0]};
  map.y_mm = {lo_mm[2], hi_mm[2]};
  map.width_pt = 0.58 * fig::kPageWidthPt;
  if (c.truth_band.found) {
    map.y_marks = {{fov.ToMm({0, 0, c.band_lo})[2], "band + margin (errors split here)"},
                   {fov.ToMm({0, 0, c.band_hi})[2], ""}};
  }
  fig::AxesSpec plot;
  plot.title = name + ": gamma_xz profile over the shear area";
  plot.x_label = "gamma_xz";
  plot.y_label = "z (mm)";
  plot.width_pt = fig::kPageWidthPt - map.width_pt - 6.0;
  plot.note = "Shaded: the band, from the truth.";
  std::vector<fig::Series> lines(2);
  lines[0].label = "DVC";
  lines[0].colour = fig::SeriesColour(0);
  lines[0].markers = true;
  lines[1].label = "truth (DEM)";
  lines[1].colour = fig::SeriesColour(1);
  lines[1].dashed = true;
  for (std::size_t z = 0; z < c.profile.size(); ++z) {
    const double zmm =
        fov.ToMm({0, 0, static_cast<double>(field.origin[2] + static_cast<int64_t>(z) * field.step)})[2];
    lines[0].x.push_back(c.profile[z]);
    lines[0].y.push_back(zmm);
    lines[1].x.push_back(c.truth_profile[z]);
    lines[1].y.push_back(zmm);
  }
  if (c.truth_band.found)
    plot.y_shades = {{fov.ToMm({0, 0, c.truth_band.lo})[2], fov.ToMm({0, 0, c.truth_band.hi})[2]}};
  const fig::Canvas left = fig::ScalarMap(map);
  plot.height_pt = std::max(0.8 * plot.width_pt, left.height());
  return fig::Beside({left, fig::LinePlot(lines, plot)});
}

IncrementResult CompareIncrement(const std::string& name, const dem::ScanState& ref,
                                 const dem::ScanState& def, const dem::FieldOfView& fov,
                                 const std::string& folder, const CorrelateSettings& settings,
                                 const nlohmann::json& box_config, const nlohmann::json& truth_scans,
                                 std::size_t k, double band_level, const std::string& truth_folder) {
  IncrementResult r;
  r.name = name;
  const dic::DisplacementField field = dic::ReadPointsCsv((fs::path(folder) / "points.csv").string());
  const dem::GroundTruth truth(ref.particles, def.particles);
  // The truth at every grid point: the solid's motion fitted over the subset (voxels).
  const double half_voxels = 0.5 * settings.options.subset;
  const dic::DisplacementField truth_field = dem::TruthOnGrid(truth, field, fov, settings.options.subset);
  // Points inside the upper box's footprint (the shear area), where the band is.
  const double width = box_config.value("width_mm", 0.0);
  const double depth =
      box_config.value("kind", std::string("square")) == "square" ? box_config.value("depth_mm", 0.0) : width;
  std::vector<uint8_t> inside(field.points.size(), 0);
  for (std::size_t i = 0; i < field.points.size(); ++i) {
    const std::array<double, 3> mm = fov.ToMm(field.points[i].position);
    if (box_config.value("kind", std::string("square")) == "square") {
      inside[i] = mm[0] > 0.0 && mm[0] < width && mm[1] > 0.0 && mm[1] < depth;
    } else {
      inside[i] = std::hypot(mm[0], mm[1]) < 0.5 * width;
    }
  }
  const dic::FieldComparison c = dic::CompareFields(field, truth_field, fov.voxel_mm, settings.exports.strain,
                                                    inside, half_voxels, band_level);
  // The truth on the correlation's grid, in the correlation's own formats (compare in ParaView or a script).
  std::error_code ec;
  fs::create_directories(truth_folder, ec);
  if (ec) throw UsageError(truth_folder + ": cannot create the folder: " + ec.message());
  dic::WritePointsCsv(truth_field, fov.voxel_mm, (fs::path(truth_folder) / "points.csv").string());
  dic::WriteStrainCsv(c.truth_strain, (fs::path(truth_folder) / "strain.csv").string());
  const std::vector<double>& profile = c.profile;
  const std::vector<double>& truth_profile = c.truth_profile;
  r.measured = c.band;
  r.truth = c.truth_band;
  r.outside = c.outside;
  r.inside = c.inside_band;
  r.all = c.all;

  // Box motions: the correlation's (from the walls, or the soil) against the DEM's.
  nlohmann::json boxes = nullptr;
  {
    std::ifstream in(fs::path(folder) / "summary.json");
    const nlohmann::json summary = nlohmann::json::parse(in);
    const nlohmann::json& ref_truth = truth_scans.at(k - 1);
    const nlohmann::json& def_truth = truth_scans.at(k);
    std::array<double, 3> lower_true{}, upper_true{};
    for (int a = 0; a < 3; ++a) {
      lower_true[static_cast<std::size_t>(a)] = def_truth.at("lower_box_voxels")[a].get<double>() -
                                                ref_truth.at("lower_box_voxels")[a].get<double>();
      upper_true[static_cast<std::size_t>(a)] = def_truth.at("upper_box_voxels")[a].get<double>() -
                                                ref_truth.at("upper_box_voxels")[a].get<double>();
    }
    if (summary.contains("box_motion") && !summary["box_motion"].is_null()) {
      const auto lower = JsonTriple(summary["box_motion"]["lower"]["translation_voxels"]);
      const auto upper = JsonTriple(summary["box_motion"]["upper"]["translation_voxels"]);
      double worst = 0.0;
      for (int a = 0; a < 3; ++a) {
        worst = std::max(
            {worst, std::abs(lower[static_cast<std::size_t>(a)] - lower_true[static_cast<std::size_t>(a)]),
             std::abs(upper[static_cast<std::size_t>(a)] - upper_true[static_cast<std::size_t>(a)])});
      }
      boxes = {{"method", summary["box_motion"]["method"]},
               {"lower_voxels", lower},
               {"lower_true_voxels", lower_true},
               {"upper_voxels", upper},
               {"upper_true_voxels", upper_true},
               {"largest_error_voxels", worst},
               {"shear_plane_z_voxels", summary["box_motion"]["shear_plane_z_voxels"]}};
    }
  }
  const auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  const auto band_json = [&](const dic::ShearBand& b) {
    return nlohmann::json{{"found", b.found},
                          {"centre_z_voxels", num(b.centre)},
                          {"centre_z_mm", num(b.found ? fov.ToMm({0, 0, b.centre})[2] : NAN)},
                          {"from_z_voxels", num(b.lo)},
                          {"to_z_voxels", num(b.hi)},
                          {"peak_gamma_xz", num(b.found ? b.peak : NAN)}};
  };
  r.json = {{"increment", name},
            {"shear_displacement_mm", {ref.shear_disp_mm, def.shear_disp_mm}},
            {"correlation", folder},
            {"errors",
             {{"outside_band", StatsJson(r.outside)},
              {"inside_band", StatsJson(r.inside)},
              {"all", StatsJson(r.all)}}},
            {"band",
             {{"measured", band_json(r.measured)},
              {"truth", band_json(r.truth)},
              {"centre_error_voxels", num(r.measured.centre - r.truth.centre)}}},
            {"box_motion", boxes},
            {"profile",
             {{"z_voxels", nlohmann::json::array()},
              {"gamma_xz_measured", nlohmann::json::array()},
              {"gamma_xz_truth", nlohmann::json::array()}}}};
  for (std::size_t z = 0; z < profile.size(); ++z) {
    r.json["profile"]["z_voxels"].push_back(field.origin[2] + static_cast<int64_t>(z) * field.step);
    r.json["profile"]["gamma_xz_measured"].push_back(num(profile[z]));
    r.json["profile"]["gamma_xz_truth"].push_back(num(truth_profile[z]));
  }

  r.figure = IncrementFigure(name, field, fov, c);
  return r;
}

std::string Cell(double v, int digits = 3) {
  if (!std::isfinite(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

// What the comparison needs of steps 1 and 2.
struct Recorded {
  std::string sim_folder;
  std::string recording;
  SimulationOutput sim;
  RenderedSeries series;
  nlohmann::json truth_scans;
};

// 1. The simulation: given, or reused when OUT/simulation ran this very configuration. 2. The recording.
Recorded SimulateAndRender(const ValidateArgs& args, nlohmann::json* timing) {
  const fs::path out(args.output);
  const dem::SimulationConfig config = dem::LoadConfig(args.config, args.overrides);
  const dem::ImagingModel model =
      args.imaging.empty() ? dem::ImagingModel{} : dem::LoadImagingModel(args.imaging);
  std::error_code ec;
  if (fs::exists(out, ec) && !fs::is_directory(out, ec))
    throw UsageError(args.output + ": exists and is not a folder");
  fs::create_directories(out / "increments", ec);
  fs::create_directories(out / "figures", ec);
  if (ec) throw UsageError(args.output + ": cannot create the folder: " + ec.message());
  Recorded r;
  r.sim_folder = args.simulation;
  if (r.sim_folder.empty()) {
    r.sim_folder = (out / "simulation").string();
    if (HoldsSimulationOf(r.sim_folder, config)) {
      std::fprintf(stderr, "validate: reusing the simulation in %s (same configuration)\n",
                   r.sim_folder.c_str());
    } else {
      std::fprintf(stderr, "validate: simulating %s -> %s\n", args.config.c_str(), r.sim_folder.c_str());
      const auto ts = std::chrono::steady_clock::now();
      RunSimulation(config, args.config, r.sim_folder, true);
      (*timing)["simulate"] = SecondsSince(ts);
    }
  }
  r.sim = ReadSimulationOutput(r.sim_folder);
  if (r.sim.scans.size() < 2)
    throw UsageError(r.sim_folder + ": a validation needs at least two scan points");
  const auto tr = std::chrono::steady_clock::now();
  r.recording = (out / "recording").string();
  r.series = RenderSeries(r.sim, model, args.imaging, r.recording, true);
  (*timing)["render"] = SecondsSince(tr);
  std::ifstream truth_in(fs::path(r.recording) / "truth" / "truth.json");
  r.truth_scans = nlohmann::json::parse(truth_in).at("scans");
  return r;
}

// Under an MPI launcher, rank 0 simulates and renders, the increments are dealt over the ranks (which
// must share OUT), and rank 0 compares them and writes the outputs.
void RunValidate(ValidateArgs& args) {
  const Cluster& cluster = Cluster::Get();
  PrepareSettings(&args.settings);
  const fs::path out(args.output);
  const auto t0 = std::chrono::steady_clock::now();
  nlohmann::json timing;
  Recorded recorded;
  const nlohmann::json scan_list = SetUpOnRoot(cluster, [&] {
    recorded = SimulateAndRender(args, &timing);
    nlohmann::json list = nlohmann::json::array();
    for (std::size_t k = 0; k < recorded.sim.scans.size(); ++k) {
      list.push_back({recorded.sim.scans[k].name, recorded.series.scans[k].folder});
    }
    return list;
  });
  const SimulationOutput& sim = recorded.sim;
  const RenderedSeries& series = recorded.series;
  const nlohmann::json& truth_scans = recorded.truth_scans;
  std::vector<ScanRef> scans;
  for (const nlohmann::json& s : scan_list)
    scans.push_back({s[0].get<std::string>(), s[1].get<std::string>()});
  const auto tc = std::chrono::steady_clock::now();
  if (cluster.size() > 1) {
    CorrelateIncrementsOverRanks(scans, args.settings, (out / "increments").string());
    if (!cluster.root()) return;
  }

  // 3. Correlate each increment and compare.
  std::vector<IncrementResult> results;
  const nlohmann::json box_config = sim.summary.at("config").at("box");
  double compare_seconds = 0.0;
  CorrelateIncrements(
      scans, args.settings, (out / "increments").string(), cluster.size() > 1,
      [&](std::size_t k, const std::string& name, const std::string& folder) {
        const auto tm = std::chrono::steady_clock::now();
        IncrementResult r =
            CompareIncrement(name, sim.scans[k - 1], sim.scans[k], series.fov, folder, args.settings,
                             box_config, truth_scans, k, args.band_level, (out / "truth" / name).string());
        fig::WriteFigure(r.figure, (out / "figures" / ("increment_" + name + ".png")).string());
        compare_seconds += SecondsSince(tm);
        std::fprintf(stderr,
                     "validate: [%zu/%zu] %s: median error %.4f voxel outside the band (%lld points), "
                     "%.4f inside (%lld); band at z = %.1f voxels (truth %.1f)\n",
                     k, sim.scans.size() - 1, name.c_str(), r.outside.median,
                     static_cast<long long>(r.outside.count), r.inside.median,
                     static_cast<long long>(r.inside.count), r.measured.centre, r.truth.centre);
        results.push_back(std::move(r));
      });
  const double correlate_seconds = SecondsSince(tc) - compare_seconds;
  timing["correlate"] = correlate_seconds;
  timing["compare"] = compare_seconds;
  timing["total"] = SecondsSince(t0);

  // 4. Verdicts, validation.json and the report.
  bool pass = true;
  nlohmann::json increments = nlohmann::json::array();
  const double step = args.settings.options.step;
  for (const IncrementResult& r : results) {
    const bool median_ok = r.outside.count > 0 && r.outside.median < kMedianBoundOutside;
    // The band: found where the truth has it, within one grid step.
    const bool band_ok =
        !r.truth.found || (r.measured.found && std::abs(r.measured.centre - r.truth.centre) <= step);
    nlohmann::json j = r.json;
    j["checks"] = {{"median_outside_band_below_voxels", kMedianBoundOutside},
                   {"median_outside_band_ok", median_ok},
                   {"band_centre_within_voxels", step},
                   {"band_ok", band_ok}};
    pass = pass && median_ok && band_ok;
    increments.push_back(j);
  }
  const nlohmann::json validation = {
      {"config", args.config},
      {"simulation", recorded.sim_folder},
      {"recording", recorded.recording},
      {"imaging",
       {{"voxel_mm", series.fov.voxel_mm},
        {"dims", {series.fov.dims.nx, series.fov.dims.ny, series.fov.dims.nz}}}},
      {"subset", args.settings.options.subset},
      {"step", args.settings.options.step},
      {"increments", increments},
      {"pass", pass},
      {"seconds", timing}};
  WriteTextFile((out / "validation.json").string(), validation.dump(2) + "\n");
  std::string md = "# Synthetic validation: " + args.config + "\n\n";
  md += "The DEM test was rendered as CT scans (" + dic::ToString(series.fov.dims) + " voxels of " +
        FormatTriple(series.fov.voxel_mm, 4) + " mm) and every increment correlated with " +
        std::to_string(args.settings.options.subset) + "^3-voxel subsets every " +
        std::to_string(args.settings.options.step) +
        " voxels. The truth at a point is the DEM clumps' rigid motion fitted over the subset (first order, "
        "at its "
        "centre). Errors are |DVC - truth| in voxels over the converged points; the band is where the true "
        "mean shear "
        "strain gamma_xz of a height reaches " +
        Cell(args.band_level, 2) +
        " of its peak, widened by half a subset; its "
        "centre is the strain-weighted height of the rows above half the peak.\n\n";
  md +=
      "| increment | shear (mm) | outside band: median | p95 | bias x, y, z | points | inside band: median | "
      "p95 | "
      "points | band centre z, DVC / truth (voxels) | box motion, largest error (voxels) |\n";
  md += "|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (std::size_t k = 0; k < results.size(); ++k) {
    const IncrementResult& r = results[k];
    const auto& j = r.json;
    const std::string box =
        j["box_motion"].is_null() ? "-" : Cell(j["box_motion"]["largest_error_voxels"].get<double>());
    md += "| " + r.name + " | " + Cell(j["shear_displacement_mm"][0].get<double>(), 2) + "-" +
          Cell(j["shear_displacement_mm"][1].get<double>(), 2) + " | " + Cell(r.outside.median, 4) + " | " +
          Cell(r.outside.p95, 4) + " | " + Cell(r.outside.bias[0], 4) + ", " + Cell(r.outside.bias[1], 4) +
          ", " + Cell(r.outside.bias[2], 4) + " | " + std::to_string(r.outside.count) + " | " +
          Cell(r.inside.median, 4) + " | " + Cell(r.inside.p95, 4) + " | " + std::to_string(r.inside.count) +
          " | " + Cell(r.measured.centre, 1) + " / " + Cell(r.truth.centre, 1) + " | " + box + " |\n";
  }
  md += std::string("\nVerdict: ") + (pass ? "**pass**" : "**fail**") +
        " (median error outside the band below " + Cell(kMedianBoundOutside, 2) +
        " voxel, and the band centre within one grid step of the truth, in every "
        "increment).\n\n";
  for (const IncrementResult& r : results) {
    md += "![" + r.name + "](figures/increment_" + r.name + ".png)\n\n";
  }
  char line[256];
  std::snprintf(line, sizeof line, "Time: %.1f s in all (render %.1f s, correlate %.1f s, compare %.1f s).\n",
                timing["total"].get<double>(), timing["render"].get<double>(), correlate_seconds,
                compare_seconds);
  md += line;
  WriteTextFile((out / "report.md").string(), md);
  std::fprintf(stderr, "validate: %s -> %s (report.md, validation.json, figures/)\n", pass ? "pass" : "FAIL",
               args.output.c_str());
  if (args.strict && !pass)
    throw UsageError("validation failed its bounds (see " + (out / "report.md").string() + ")");
}

}  // namespace

Command AddValidate(CLI::App& app) {
  auto args = std::make_shared<ValidateArgs>();
  args->settings.options.step = 8;
  CLI::App* cmd = app.add_subcommand("validate",
                                     "Simulate, render, correlate and compare with the DEM's exact motion: "
                                     "error tables, band height, box motion");
  cmd->add_option("config", args->config, "simulate configuration (TOML)")->required();
  cmd->add_option("-o,--output", args->output,
                  "output folder: simulation/, recording/, increments/ (DVC), truth/ (the truth on the same "
                  "grid), figures/, "
                  "report.md, validation.json")
      ->required();
  cmd->add_option("--set", args->overrides, "override a config key (repeatable), as for simulate");
  cmd->add_option("--imaging", args->imaging, "imaging model (TOML), as for render");
  cmd->add_option("--simulation", args->simulation,
                  "reuse this `ct-dic simulate` output instead of simulating");
  cmd->add_flag("--strict", args->strict, "exit with an error when a bound is not met");
  cmd->add_option("--band-level", args->band_level,
                  "the shear band: heights where the true |gamma_xz| reaches this share of its peak")
      ->check(CLI::Range(0.05, 0.95))
      ->capture_default_str();
  AddCorrelateOptions(cmd, &args->settings);
  return {cmd, [args] { RunValidate(*args); }};
}

}  // namespace ctdic
