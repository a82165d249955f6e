// ct-dic conceal MODEL.toml --hide physics.NAME.PARAM=VALUE -o REC: a recording with physics the model
// lacks, hidden in the shear-stress curve. The model is simulated as configured (the target), then with
// the hidden module switched on while the grains' friction is moved (dem::NextFrictionMove) until the
// mean shear stress matches the target's; that run is rendered as a CT recording. When no try matches
// within the iterations, it is an error and nothing is written. What was hidden and how well it is
// hidden goes into REC/concealed.json (the answer, which `explain` does not read).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>

#include "cli_common.hpp"
#include "ctdic/cluster.hpp"
#include "ctdic/plots.hpp"
#include "ctdic/render_series.hpp"
#include "ctdic/simulate_run.hpp"
#include "dem/conceal.hpp"
#include "dem/config.hpp"
#include "dem/observables.hpp"
#include "dem/render.hpp"

namespace fs = std::filesystem;

namespace ctdic {
namespace {

struct ConcealArgs {
  std::string model;
  std::vector<std::string> hide;
  std::vector<std::string> overrides;
  std::string output;
  std::string imaging;
  double tolerance = 0.03;
  int iterations = 6;
  bool force = false;
};

// The mean shear stress while the drive moves, past the first tenth of the travel (kPa).
double MeanStress(const dem::LoadCurve& c) {
  const double from = 0.1 * c.shear_mm.back();
  double sum = 0.0;
  int n = 0;
  for (std::size_t k = 0; k < c.shear_mm.size(); ++k) {
    if (c.paused[k] || c.shear_mm[k] < from) continue;
    sum += c.stress_kpa[k];
    ++n;
  }
  if (n == 0) throw UsageError("conceal: the shear-stress curve has no samples while shearing");
  return sum / n;
}

std::vector<std::string> FrictionSets(const dem::SimulationConfig& base, double delta) {
  std::vector<std::string> sets;
  for (std::size_t m = 0; m < base.materials.size(); ++m) {
    if (!base.HasMaterial(m)) continue;
    char v[96];
    std::snprintf(v, sizeof v, "%s.friction_deg=%.17g", base.materials[m].name.c_str(),
                  std::clamp(base.materials[m].friction_deg + delta, 0.0, 89.0));
    sets.push_back(v);
  }
  return sets;
}

// The model's sets with the hidden physics switched on.
std::vector<std::string> HiddenSets(const ConcealArgs& args) {
  std::vector<std::string> sets = args.overrides;
  sets.insert(sets.end(), args.hide.begin(), args.hide.end());
  return sets;
}

// The arguments checked, before anything runs: the model with and without the hidden physics, the
// imaging, the output; the work folder made.
void CheckArguments(const ConcealArgs& args) {
  if (args.hide.empty())
    throw UsageError("conceal: --hide names the physics to hide, e.g. physics.pause_relaxation.tau_ms=2");
  for (const std::string& h : args.hide) {
    if (h.find('=') == std::string::npos)
      throw UsageError("--hide " + h + ": give physics.MODULE.PARAMETER=VALUE or KEY=VALUE");
  }
  dem::LoadConfig(args.model, args.overrides);
  dem::LoadConfig(args.model, HiddenSets(args));  // refuses an unknown module or key before anything runs
  const dem::ImagingModel imaging =
      args.imaging.empty() ? dem::ImagingModel{} : dem::LoadImagingModel(args.imaging);
  std::string why;
  if (!imaging.IsValid(&why)) throw UsageError("imaging: " + why);
  if (fs::exists(args.output) && !args.force)
    throw UsageError(args.output + ": already exists; pass --force to replace it");
  std::error_code ec;
  const fs::path work = fs::path(args.output + ".conceal-work");
  fs::create_directories(work, ec);
  if (ec) throw UsageError(work.string() + ": cannot create the folder: " + ec.message());
}

// A try: the hidden physics with the friction moved by `delta` degrees, and its simulation folder.
struct Try {
  dem::SimulationConfig config;
  std::string folder;
};
Try TryOf(const ConcealArgs& args, const dem::SimulationConfig& base, const fs::path& work, double delta) {
  std::vector<std::string> sets = HiddenSets(args);
  const auto f = FrictionSets(base, delta);
  sets.insert(sets.end(), f.begin(), f.end());
  char name[64];
  std::snprintf(name, sizeof name, "hidden_%+.3f", delta);
  return {dem::LoadConfig(args.model, sets), (work / name).string()};
}

// Under an MPI launcher: the two runs that do not depend on anything, the target and the first try (the
// friction as configured), made at once on ranks 0 and 1; every later try depends on the last, and is
// made on rank 0 alone.
void FirstRunsOverRanks(const Cluster& cluster, const ConcealArgs& args, const dem::SimulationConfig& base,
                        const fs::path& work) {
  const Try first = TryOf(args, base, work, 0.0);
  const std::vector<TaskOutcome> made = RunOverRanks(
      cluster, 2,
      [&](std::size_t k) {
        const dem::SimulationConfig& c = k == 0 ? base : first.config;
        const std::string sim = k == 0 ? (work / "target").string() : first.folder;
        std::fprintf(stderr, "conceal: %s on %s\n", k == 0 ? "the target" : "the first try",
                     cluster.Name().c_str());
        if (!HoldsSimulationOf(sim, c)) RunSimulation(c, args.model, sim, true);
        return nlohmann::json::object();
      },
      "conceal: the target and the first try");
  for (const TaskOutcome& t : made) {
    if (!t.ok && cluster.root()) throw UsageError(t.failure + " (on " + cluster.NameOf(t.rank) + ")");
  }
}

void RunConceal(const ConcealArgs& args) {
  const Cluster& cluster = Cluster::Get();
  SetUpOnRoot(cluster, [&] {
    CheckArguments(args);
    return nlohmann::json::object();
  });
  const dem::SimulationConfig base = dem::LoadConfig(args.model, args.overrides);
  const dem::ImagingModel imaging =
      args.imaging.empty() ? dem::ImagingModel{} : dem::LoadImagingModel(args.imaging);
  const fs::path out(args.output);
  const fs::path work = fs::path(args.output + ".conceal-work");
  std::error_code ec;
  if (cluster.size() > 1) {
    FirstRunsOverRanks(cluster, args, base, work);
    if (!cluster.root()) return;
  }

  // The target: the model as configured.
  std::fprintf(stderr, "conceal: the model as configured (the target)\n");
  const std::string target_sim = (work / "target").string();
  if (!HoldsSimulationOf(target_sim, base)) RunSimulation(base, args.model, target_sim, true);
  const dem::LoadCurve target = dem::ReadLoadCurve((fs::path(target_sim) / "curves.csv").string());
  const double goal = MeanStress(target);

  // The hidden module, with the friction moved until the mean stress matches.
  std::vector<dem::FrictionTry> tries;
  std::vector<std::string> folders;  // each try's simulation
  const double friction = base.materials[base.HasMaterial(0) ? 0 : 1].friction_deg;
  double prior_slope = 0.0;  // tan scaling at the first try
  std::optional<double> next = 0.0;
  for (int k = 0; k < args.iterations && next; ++k) {
    const double delta = *next;
    const Try t = TryOf(args, base, work, delta);
    const std::string& sim = t.folder;
    std::fprintf(stderr, "conceal: the hidden physics with the friction moved by %+.2f degrees\n", delta);
    if (!HoldsSimulationOf(sim, t.config)) RunSimulation(t.config, args.model, sim, true);
    const double mean = MeanStress(dem::ReadLoadCurve((fs::path(sim) / "curves.csv").string()));
    tries.push_back({delta, mean});
    folders.push_back(sim);
    std::fprintf(stderr, "conceal: mean shear stress %.2f kPa, the target's %.2f\n", mean, goal);
    if (std::abs(mean - goal) <= args.tolerance * std::abs(goal)) break;
    if (k == 0) prior_slope = dem::TanScalingSlope(mean, friction + delta);
    next = dem::NextFrictionMove(tries, goal, prior_slope);
  }
  const auto nearest = std::min_element(tries.begin(), tries.end(),
                                        [goal](const dem::FrictionTry& a, const dem::FrictionTry& b) {
                                          return std::abs(a.mean_kpa - goal) < std::abs(b.mean_kpa - goal);
                                        });
  const dem::FrictionTry& best = *nearest;
  const std::string& best_folder = folders[static_cast<std::size_t>(nearest - tries.begin())];
  // A recording whose mean stress misses the target does not hide the physics: nothing is written, and
  // the simulations stay in the work folder for a run with more iterations.
  if (std::abs(best.mean_kpa - goal) > args.tolerance * std::abs(goal)) {
    std::string list;
    for (const dem::FrictionTry& t : tries) {
      char item[80];
      std::snprintf(item, sizeof item, "%s%+.2f deg: %.2f kPa", list.empty() ? "" : "; ", t.move_deg,
                    t.mean_kpa);
      list += item;
    }
    char what[256];
    std::snprintf(
        what, sizeof what,
        "conceal: the hidden physics is not concealed: after %zu simulations the nearest mean shear stress "
        "is %.2f kPa, %.1f %% from the model's %.2f (tolerance %.1f %%). ",
        tries.size(), best.mean_kpa, 100.0 * std::abs(best.mean_kpa - goal) / std::abs(goal), goal,
        100.0 * args.tolerance);
    throw std::runtime_error(
        std::string(what) + "Tries: " + list +
        (next ? ". Pass --iterations to try more" : ". The next move was one tried already") +
        " (the simulations are kept in " + work.string() + "); nothing was written");
  }

  // How well the stress curve is hidden: at 10 points, in units of the target curve's own scatter.
  const dem::LoadCurve concealed = dem::ReadLoadCurve((fs::path(best_folder) / "curves.csv").string());
  std::vector<double> at;
  for (int k = 1; k <= 10; ++k) at.push_back(target.shear_mm.back() * k / 10.0);
  const auto t_obs = dem::CurveObservables(target, at);
  const auto c_obs = dem::CurveObservables(concealed, at);
  const dem::Misfit m = dem::CompareObservables(t_obs, c_obs);
  double worst_stress = 0.0, worst_vertical = 0.0, rms_stress = 0.0;
  int n_stress = 0;
  for (const dem::MisfitTerm& t : m.terms) {
    if (t.recording.name == "shear_stress") {
      worst_stress = std::max(worst_stress, std::abs(t.z));
      rms_stress += t.z * t.z;
      ++n_stress;
    }
    if (t.recording.name == "vertical_displacement") worst_vertical = std::max(worst_vertical, std::abs(t.z));
  }
  rms_stress = n_stress ? std::sqrt(rms_stress / n_stress) : 0.0;

  // The recording.
  const SimulationOutput sim = ReadSimulationOutput(best_folder);
  RenderSeries(sim, imaging, args.imaging, args.output, true);
  nlohmann::json j;
  j["hidden"] = args.hide;
  j["model"] = args.model;
  j["overrides"] = args.overrides;
  j["friction_moved_deg"] = best.move_deg;
  j["friction_sets"] = FrictionSets(base, best.move_deg);
  j["mean_shear_stress_kpa"] = {{"target", goal}, {"concealed", best.mean_kpa}};
  j["stress_curve_z"] = {{"rms", rms_stress}, {"worst", worst_stress}};
  j["vertical_curve_worst_z"] = worst_vertical;
  j["tries"] = nlohmann::json::array();
  for (const dem::FrictionTry& t : tries) {
    j["tries"].push_back({{"friction_moved_deg", t.move_deg}, {"mean_shear_stress_kpa", t.mean_kpa}});
  }
  WriteTextFile((out / "concealed.json").string(), j.dump(2) + "\n");
  CurveLine model_line, concealed_line;
  model_line.label = "model (target)";
  model_line.curve = &target;
  model_line.colour = 1;
  model_line.dashed = true;
  concealed_line.label = "concealed recording";
  concealed_line.curve = &concealed;
  concealed_line.colour = 7;
  fig::WriteFigure(DrawLoadCurves({model_line, concealed_line}, "Shear stress: the hidden physics concealed"),
                   (out / "concealed_curves.png").string());
  fs::remove_all(work, ec);
  std::fprintf(
      stderr,
      "conceal: friction moved by %+.2f degrees; mean shear stress %.2f kPa (target %.2f); stress curve "
      "within %.1f sigma (RMS %.1f), vertical displacement up to %.1f sigma -> %s (concealed.json)\n",
      best.move_deg, best.mean_kpa, goal, worst_stress, rms_stress, worst_vertical, args.output.c_str());
}

}  // namespace

Command AddConceal(CLI::App& app) {
  auto args = std::make_shared<ConcealArgs>();
  CLI::App* cmd = app.add_subcommand("conceal",
                                     "Make a recording with physics the model lacks, its shear-stress curve "
                                     "matched to the model's by the friction");
  cmd->add_option("model", args->model, "simulate configuration (TOML) of the model")->required();
  cmd->add_option("--hide", args->hide,
                  "the hidden physics: physics.MODULE.PARAMETER=VALUE (repeatable); any other config key "
                  "(e.g. sand.grading=0.3) hides an effect outside the catalogue, a negative control")
      ->required();
  cmd->add_option("--set", args->overrides,
                  "override a config key of both the model and the recording (repeatable)");
  cmd->add_option(
         "-o,--output", args->output,
         "recording folder (as `ct-dic render` writes it) with concealed.json and concealed_curves.png")
      ->required();
  cmd->add_option("--imaging", args->imaging, "imaging model (TOML) of the recording");
  cmd->add_option("--tolerance", args->tolerance, "mean shear stress to match, share of the target's")
      ->check(CLI::Range(0.001, 0.5))
      ->capture_default_str();
  cmd->add_option("--iterations", args->iterations, "simulations of the hidden physics at most")
      ->check(CLI::Range(1, 20))
      ->capture_default_str();
  cmd->add_flag("--force", args->force, "replace the output folder if it exists");
  cmd->footer(
      "The recording's packing is the model's unless --set seed=N gives another (a real specimen is never "
      "the "
      "model's packing). The simulations are kept in OUT.conceal-work until the recording is written.");
  return {cmd, [args] { RunConceal(*args); }};
}

}  // namespace ctdic
