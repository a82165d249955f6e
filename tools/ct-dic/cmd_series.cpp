// ct-dic series SCAN_A SCAN_B ... -o OUT: incremental (A-B, B-C, ...) and cumulative (A-B, A-C, ...)
// correlations of a scan series, an overview figure, and series.json; resumable.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli_common.hpp"
#include "ctdic/cluster.hpp"
#include "ctdic/correlate_pair.hpp"
#include "ctdic/experiment.hpp"
#include "dic/field_io.hpp"
#include "dic/section_maps.hpp"
#include "dic/strain.hpp"

namespace ctdic {
namespace {

namespace fs = std::filesystem;

struct SeriesArgs {
  std::vector<std::string> scans;
  std::string experiment;
  std::string output;
  CorrelateSettings settings;
};

// The experiment file's scans, with its spacing and shear direction put into the settings.
std::vector<Scan> ReadExperiment(const std::string& path, CorrelateSettings* settings, nlohmann::json* info) {
  const Experiment e = ReadExperimentFile(path);
  if (!e.name.empty()) (*info)["name"] = e.name;
  if (!e.shear_direction.empty()) {
    (*info)["shear_direction"] = e.shear_direction;
    settings->box_options.shear_axis = e.shear_direction == "x" ? 0 : 1;
  }
  if (e.spacing_mm && settings->spacing.empty()) {
    std::string text;
    for (std::size_t k = 0; k < 3; ++k) text += (k ? "," : "") + std::to_string((*e.spacing_mm)[k]);
    settings->spacing = text;
  }
  return e.scans;
}

// One row of the overview: the pair's label and its maps drawn as tiles on the shared colour scales.
struct OverviewRow {
  std::string label;
  std::map<std::string, dic::fig::Canvas> tiles;
  std::map<std::string, dic::fig::MapLayout> layouts;
};

constexpr const char* kOverviewColumns[] = {"displacement", "shear", "volumetric"};
constexpr double kOverviewLabelPt = 52.0;  // the column of row labels

// Redraws each increment's maps into OUT/overview/<pair>/ with one colour range per map across all
// increments (the union of their own ranges; ranges the user gave stay), so that the rows of the
// overview compare at a glance; returns the overview's rows, their maps drawn as tiles on those ranges.
std::vector<OverviewRow> DrawSharedMaps(const std::vector<std::pair<std::string, std::string>>& rows,
                                        const ExportOptions& exports, const fs::path& out) {
  struct Loaded {
    dic::DisplacementField field;
    dic::StrainField strain;
    std::array<double, 3> spacing;
  };
  std::vector<Loaded> loaded;
  std::map<std::string, dic::MapRange> shared;
  for (const auto& row : rows) {
    Loaded l;
    std::ifstream in(fs::path(row.second) / "summary.json");
    const nlohmann::json summary = nlohmann::json::parse(in);
    l.spacing = summary.at("inputs").at("spacing_mm").get<std::array<double, 3>>();
    l.field = dic::ReadPointsCsv((fs::path(row.second) / "points.csv").string());
    l.strain = dic::ComputeStrain(l.field, l.spacing, exports.strain);
    for (const auto& [name, r] : dic::SectionMapRanges(l.field, l.strain, l.spacing, exports.maps)) {
      dic::MapRange& s = shared[name];
      s.lo = s.lo ? std::min(*s.lo, *r.lo) : *r.lo;
      s.hi = s.hi ? std::max(*s.hi, *r.hi) : *r.hi;
    }
    loaded.push_back(std::move(l));
  }
  dic::SectionMapOptions maps = exports.maps;
  maps.ranges = shared;
  dic::SectionMapOptions tiles = maps;
  tiles.tile = true;
  tiles.width_pt = (dic::fig::kPageWidthPt - kOverviewLabelPt) / 3.0;
  std::vector<OverviewRow> drawn;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const std::string name = fs::path(rows[k].second).filename().string();
    const fs::path folder = out / "overview" / name;
    std::error_code ec;
    fs::create_directories(folder / "maps", ec);
    if (ec) throw UsageError(folder.string() + ": cannot create the folder: " + ec.message());
    maps.title_prefix = name + ": ";
    dic::WriteSectionMaps(loaded[k].field, loaded[k].strain, loaded[k].spacing, maps,
                          (folder / "maps").string());
    OverviewRow row;
    row.label = rows[k].first;
    row.tiles =
        dic::SectionMapFigures(loaded[k].field, loaded[k].strain, loaded[k].spacing, tiles, &row.layouts);
    drawn.push_back(std::move(row));
  }
  return drawn;
}

// The overview figure at page width: one row per increment, columns displacement, shear and
// volumetric strain, each column's colour scale once under it. Each row's label is the pair's name
// and, below it, its shear displacements.
void WriteOverview(const std::vector<OverviewRow>& rows, const std::string& path) {
  namespace fig = dic::fig;
  if (rows.empty()) return;
  const char* headings[] = {"Displacement magnitude", "Maximum shear strain",
                            "Volumetric strain (+ dilation)"};
  const double tile_w = (fig::kPageWidthPt - kOverviewLabelPt) / 3.0;
  fig::Canvas figure(fig::kPageWidthPt, 0.0);
  double y = 6.0 + fig::CapHeight(fig::kLabelPt);
  for (int k = 0; k < 3; ++k) {
    const fig::Box& f = rows.front().layouts.at(kOverviewColumns[k]).frame;
    figure.Text(headings[k], {kOverviewLabelPt + k * tile_w + 0.5 * (f.x0 + f.x1), y}, fig::kLabelPt,
                fig::Align::kCentre);
  }
  y += 3.0;
  for (const OverviewRow& row : rows) {
    double height = 0.0;
    for (int k = 0; k < 3; ++k) {
      const fig::Canvas& tile = row.tiles.at(kOverviewColumns[k]);
      figure.Place(tile, {kOverviewLabelPt + k * tile_w, y});
      height = std::max(height, tile.height());
    }
    const fig::Box& f = row.layouts.at(kOverviewColumns[0]).frame;
    const double middle = y + 0.5 * (f.y0 + f.y1);
    const auto newline = row.label.find('\n');
    figure.Text(row.label.substr(0, newline), {4.0, middle}, fig::kLabelPt);
    if (newline != std::string::npos) {
      figure.Text(row.label.substr(newline + 1), {4.0, middle + fig::kLabelPt + 2.0}, fig::kTickPt);
    }
    y += height;
  }
  // Each column's colour scale, shared by its rows.
  for (int k = 0; k < 3; ++k) {
    const fig::MapLayout& l = rows.back().layouts.at(kOverviewColumns[k]);
    const double x0 = kOverviewLabelPt + k * tile_w + l.frame.x0;
    const fig::Box bar{x0, y + 4.0, x0 + 0.8 * l.frame.width(), y + 10.0};
    fig::ColourBarAcross(figure, bar, l.scale);
  }
  figure.Extend(fig::kPageWidthPt, y + 10.0 + 6.0 + fig::CapHeight(fig::kTickPt) + 6.0);
  fig::WriteFigure(figure, path);
}

// The scans, checked, with the settings the experiment file gives.
std::vector<Scan> SeriesScans(SeriesArgs& args, nlohmann::json* info) {
  std::vector<Scan> scans;
  if (!args.experiment.empty() && !args.scans.empty()) {
    throw UsageError("give the scans either on the command line or in --experiment, not both");
  }
  if (!args.experiment.empty()) {
    scans = ReadExperiment(args.experiment, &args.settings, info);
  } else {
    for (std::size_t k = 0; k < args.scans.size(); ++k) {
      scans.push_back({std::string(1, static_cast<char>('A' + k)), args.scans[k], std::nullopt});
    }
  }
  if (scans.size() < 2) throw UsageError("a series needs at least two scans");
  if (scans.size() > 26 && args.experiment.empty())
    throw UsageError("at most 26 scans on the command line (A-Z)");
  return scans;
}

struct Pair {
  std::string kind;
  std::size_t ref;
  std::size_t def;
  std::string folder;
};

// The pairs: increments S(k-1)-S(k), and cumulative S(0)-S(k) for k >= 2 (cumulative A-B is a copy of
// the first increment).
std::vector<Pair> SeriesPairs(const std::vector<Scan>& scans, const std::string& output) {
  std::vector<Pair> pairs;
  for (std::size_t k = 1; k < scans.size(); ++k) {
    pairs.push_back({"increment", k - 1, k,
                     (fs::path(output) / "increments" / (scans[k - 1].name + "-" + scans[k].name)).string()});
    if (k >= 2) {
      pairs.push_back({"cumulative", 0, k,
                       (fs::path(output) / "cumulative" / (scans[0].name + "-" + scans[k].name)).string()});
    }
  }
  return pairs;
}

// The pairs are independent: under an MPI launcher they are dealt over the ranks, which must share OUT,
// and rank 0 writes what comes of them all (the first cumulative pair, the overview, series.json).
void RunSeries(SeriesArgs& args) {
  const Cluster& cluster = Cluster::Get();
  PrepareSettings(&args.settings);
  nlohmann::json info;
  std::vector<Scan> scans;
  std::vector<Pair> pairs;
  // Rank 0 checks the scans, makes OUT and says which pairs are to be made (before any rank writes).
  const nlohmann::json setup = SetUpOnRoot(cluster, [&] {
    scans = SeriesScans(args, &info);
    std::error_code ec;
    if (fs::exists(args.output, ec) && !fs::is_directory(args.output, ec)) {
      throw UsageError(args.output + ": exists and is not a folder");
    }
    fs::create_directories(fs::path(args.output) / "increments", ec);
    fs::create_directories(fs::path(args.output) / "cumulative", ec);
    if (ec) throw UsageError(args.output + ": cannot create the folder: " + ec.message());
    pairs = SeriesPairs(scans, args.output);
    nlohmann::json to_make = nlohmann::json::array();
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      if (HoldsResults(pairs[k].folder) && !args.settings.force) {
        std::fprintf(stderr, "series: [%zu/%zu] %s %s-%s: already done, kept\n", k + 1, pairs.size(),
                     pairs[k].kind.c_str(), scans[pairs[k].ref].name.c_str(),
                     scans[pairs[k].def].name.c_str());
      } else {
        to_make.push_back(k);
      }
    }
    return to_make;
  });
  if (!cluster.root()) {
    scans = SeriesScans(args, &info);
    pairs = SeriesPairs(scans, args.output);
  }
  const auto to_make = setup.get<std::vector<std::size_t>>();

  // Scans are loaded when a pair needs them, and at most three are held (the first, and the pair).
  std::map<std::size_t, dic::Volume> loaded;
  const auto scan = [&](std::size_t k, const Pair& pair) -> const dic::Volume& {
    for (auto it = loaded.begin(); it != loaded.end();) {
      const bool keep = it->first == 0 || it->first == pair.ref || it->first == pair.def;
      it = keep ? std::next(it) : loaded.erase(it);
    }
    auto it = loaded.find(k);
    if (it == loaded.end())
      it = loaded.emplace(k, LoadScan(scans[k].path, scans[k].name, args.settings)).first;
    return it->second;
  };
  const auto make = [&](std::size_t j) {
    const std::size_t index = to_make[j];
    const Pair& pair = pairs[index];
    const std::string name = scans[pair.ref].name + "-" + scans[pair.def].name;
    const std::string where = cluster.size() > 1 ? " on " + cluster.Name() : "";
    std::fprintf(stderr, "series: [%zu/%zu] %s %s%s\n", index + 1, pairs.size(), pair.kind.c_str(),
                 name.c_str(), where.c_str());
    try {
      const auto t0 = std::chrono::steady_clock::now();
      const dic::Volume& ref = scan(pair.ref, pair);
      const dic::Volume& def = scan(pair.def, pair);
      if (args.settings.options.mask == nullptr)
        LoadMask(ref, &args.settings);  // once, at the first pair run
      const PairNames names{scans[pair.ref].path, scans[pair.def].path, SecondsSince(t0)};
      args.settings.exports.maps.title_prefix = name + ": ";
      CorrelatePair(ref, def, names, args.settings, pair.folder);
    } catch (const std::exception& e) {
      if (cluster.size() == 1) throw;
      throw UsageError(pair.kind + " " + name + where + ": " + e.what());
    }
    return nlohmann::json::object();
  };
  const std::vector<TaskOutcome> made = RunOverRanks(cluster, to_make.size(), make, "series: pairs");
  if (!cluster.root()) return;
  for (const TaskOutcome& t : made) {
    if (!t.ok) throw UsageError(t.failure);
  }

  nlohmann::json done = nlohmann::json::array();
  for (const Pair& pair : pairs) {
    const std::string name = scans[pair.ref].name + "-" + scans[pair.def].name;
    nlohmann::json entry = {{"kind", pair.kind}, {"name", name}, {"folder", pair.folder}};
    std::ifstream summary(fs::path(pair.folder) / "summary.json");
    if (summary) {
      nlohmann::json s;
      summary >> s;
      entry["status_counts"] = s["status_counts"];
    }
    if (scans[pair.ref].shear_mm && scans[pair.def].shear_mm) {
      entry["shear_displacement_mm"] = {*scans[pair.ref].shear_mm, *scans[pair.def].shear_mm};
    }
    done.push_back(entry);
  }

  // Cumulative A-B is the first increment.
  std::error_code ec;
  const fs::path first_cumulative =
      fs::path(args.output) / "cumulative" / (scans[0].name + "-" + scans[1].name);
  if (!HoldsResults(first_cumulative.string()) || args.settings.force) {
    fs::remove_all(first_cumulative, ec);
    fs::copy(pairs[0].folder, first_cumulative, fs::copy_options::recursive, ec);
    if (ec)
      throw UsageError(first_cumulative.string() + ": cannot copy the first increment: " + ec.message());
  }

  std::vector<std::pair<std::string, std::string>> rows;
  for (const Pair& pair : pairs) {
    if (pair.kind != "increment") continue;
    std::string label = scans[pair.ref].name + "-" + scans[pair.def].name;
    if (scans[pair.ref].shear_mm && scans[pair.def].shear_mm) {
      char buffer[64];
      std::snprintf(buffer, sizeof buffer, "\n%.3g-%.3g mm", *scans[pair.ref].shear_mm,
                    *scans[pair.def].shear_mm);
      label += buffer;
    }
    rows.emplace_back(label, pair.folder);
  }
  WriteOverview(DrawSharedMaps(rows, args.settings.exports, args.output),
                (fs::path(args.output) / "overview.png").string());
  nlohmann::json series = info;
  series["scans"] = nlohmann::json::array();
  for (const Scan& s : scans) {
    series["scans"].push_back(
        {{"name", s.name},
         {"path", s.path},
         {"shear_displacement_mm", s.shear_mm ? nlohmann::json(*s.shear_mm) : nullptr}});
  }
  series["pairs"] = done;
  std::ofstream out(fs::path(args.output) / "series.json");
  out << series.dump(2) << "\n";
  if (!out) throw UsageError(args.output + "/series.json: writing failed");
  std::fprintf(stderr, "series: %zu pairs -> %s (overview.png, series.json)\n", pairs.size(),
               args.output.c_str());
}

}  // namespace

Command AddSeries(CLI::App& app) {
  auto args = std::make_shared<SeriesArgs>();
  CLI::App* cmd = app.add_subcommand(
      "series",
      "Correlate a scan series: increments A-B, B-C, ... and cumulative A-C, A-D, ..., with an overview");
  cmd->add_option("scans", args->scans, "scans in order (A, B, C, ...), or use --experiment");
  cmd->add_option(
      "--experiment", args->experiment,
      "experiment file (TOML): [[scan]] name, path, shear_displacement_mm; [experiment] spacing_mm");
  cmd->add_option(
         "-o,--output", args->output,
         "output folder (increments/, cumulative/, overview.png with its maps in overview/, series.json)")
      ->required();
  AddCorrelateOptions(cmd, &args->settings);
  return {cmd, [args] { RunSeries(*args); }};
}

}  // namespace ctdic
