// ct-dic explain --recording R --model M -o OUT: where and why a DEM model and a recording of the same
// shear test differ (ctdic::RunExplainJob; the method is dem::Explain, docs/explain.md). This
// file is its command line.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>

#include "cli_common.hpp"
#include "ctdic/cluster.hpp"
#include "ctdic/explain_job.hpp"
#include "dem/physics.hpp"

namespace ctdic {
namespace {

struct ExplainArgs {
  std::string recording;
  std::string model;
  std::vector<std::string> overrides;
  std::string output;
  std::string work;
  std::string answer;
  std::string modules;
  std::vector<std::string> probes;  // MODULE=VALUE: a module's first parameter at its probe
  int fit_evaluations = 5;
  int compass_steps = 3;
  double compass_ordinary = 0.5;  // the nuisance parameters' compass step, in their steps (0: none)
  int realisations = 3;
  int runs_at_once = 2;  // runs measured at once where they do not depend on each other
  bool ordinary = true;
  bool rotations = true;            // the grains' rotations among the observables
  bool packing_from_scan = false;   // the model starts from the grains of the recording's first scan
  double packing_jitter_mm = -1.0;  // their jitter between the model's packings (< 0: 0.06 voxel)
  CorrelateSettings settings;
};

// The job the command line asks for, its names and values checked (UsageError naming the option).
ExplainJob JobOf(ExplainArgs& args) {
  PrepareSettings(&args.settings);
  ExplainJob job;
  for (std::size_t a = 0, b; a < args.modules.size(); a = b + 1) {
    b = args.modules.find(',', a);
    if (b == std::string::npos) b = args.modules.size();
    const std::string name = args.modules.substr(a, b - a);
    if (!dem::FindModule(name)) throw UsageError("--modules: '" + name + "' is not in the physics catalogue");
    job.modules.push_back(name);
  }
  for (const std::string& given : args.probes) {
    const auto eq = given.find('=');
    const std::string name = given.substr(0, eq);
    const dem::ModuleInfo* info = dem::FindModule(name);
    if (!info) throw UsageError("--probe " + given + ": '" + name + "' is not in the physics catalogue");
    const dem::ModuleParameter& p = info->parameters.front();
    char* end = nullptr;
    const std::string text = eq == std::string::npos ? "" : given.substr(eq + 1);
    const double value = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0' || !std::isfinite(value)) {
      throw UsageError("--probe " + given + ": expected " + name + "=VALUE (its " + p.name + ")");
    }
    if (value < p.lo || value > p.hi) {
      char range[96];
      std::snprintf(range, sizeof range, " outside its plausible range (%g-%g)", p.lo, p.hi);
      throw UsageError("--probe " + given + ": " + p.name + range);
    }
    job.probes[name] = value;
  }
  job.recording = args.recording;
  job.model = args.model;
  job.overrides = args.overrides;
  job.output = args.output;
  job.work = args.work;
  job.answer = args.answer;
  job.fit_evaluations = args.fit_evaluations;
  job.compass_steps = args.compass_steps;
  job.compass_nuisance = args.compass_ordinary;
  job.realisations = args.realisations;
  job.runs_at_once = args.runs_at_once;
  job.nuisance = args.ordinary;
  job.rotations = args.rotations;
  job.packing_from_scan = args.packing_from_scan;
  job.packing_jitter_mm = args.packing_jitter_mm;
  job.settings = args.settings;
  return job;
}

}  // namespace

Command AddExplain(CLI::App& app) {
  auto args = std::make_shared<ExplainArgs>();
  args->settings.options.step = 10;
  CLI::App* cmd = app.add_subcommand(
      "explain", "Locate where a DEM model and a recording differ, name the missing physics, fit it, report");
  cmd->add_option("--recording", args->recording,
                  "experiment file (TOML) or its folder: scans A-E, spacing, curves, origin (or imaging.json)")
      ->required();
  cmd->add_option("--model", args->model, "simulate configuration (TOML)")->required();
  cmd->add_option("-o,--output", args->output, "output folder: explain.json, report.md, figures/, work/")->required();
  cmd->add_option("--set", args->overrides, "override a model config key (repeatable)");
  cmd->add_option("--work", args->work,
                  "folder for the model's runs (default OUT/work), reused by later explains of the same model");
  cmd->add_option("--answer", args->answer,
                  "concealed.json of a recording made by `ct-dic conceal`: score the explanation against it "
                  "(read only after the explanation)");
  cmd->add_option("--modules", args->modules, "catalogue modules to try, comma-separated (default: all)");
  std::string probes =
      "MODULE=VALUE: probe a module's first parameter at VALUE (repeatable; default: the "
      "module's default, contact creep at half the model's pause";
  for (const auto& [name, value] : StrongProbes()) {
    char v[32];
    std::snprintf(v, sizeof v, "%g", value);
    probes += ", " + name + " " + v;
  }
  cmd->add_option("--probe", args->probes, probes + ")");
  cmd->add_option("--realisations", args->realisations,
                  "packings (seeds) the baseline runs on, for the model's own scatter (1: none)")
      ->check(CLI::Range(1, 20))
      ->capture_default_str();
  cmd->add_flag("!--no-ordinary", args->ordinary, "do not refit the grains' friction alongside the physics");
  cmd->add_flag(
      "!--no-grain-rotations", args->rotations,
      "leave the grains' rotations (clumps found in every scan and tracked) out of the observables");
  cmd->add_flag("--packing-from-scan", args->packing_from_scan,
                "start the model from the grains found in the recording's first scan (see `ct-dic grains`), "
                "not from a packing of its own: the model then shears the recording's packing");
  cmd->add_option("--packing-jitter", args->packing_jitter_mm,
                  "with --packing-from-scan: SD (mm, per axis) the grains are moved by between the model's "
                  "packings (default: 0.06 of the voxel, about the error of the centres)")
      ->check(CLI::Range(0.0, 0.5));
  cmd->add_option("--fit-evaluations", args->fit_evaluations, "runs of the fit")
      ->check(CLI::Range(3, 40))
      ->capture_default_str();
  cmd->add_option("--compass-steps", args->compass_steps,
                  "where the refinement's Gauss-Newton step would not move the module: compass steps on the "
                  "mean runs at most (each runs every packing; 0: none)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option(
         "--compass-ordinary", args->compass_ordinary,
         "after the compass: the ordinary parameters' compass step on the mean runs, in their steps, "
         "then a Gauss-Newton step on the Jacobian fitted through the mean runs (0: neither)")
      ->check(CLI::Range(0.0, 2.0))
      ->capture_default_str();
  cmd->add_option("--runs-at-once", args->runs_at_once,
                  "model runs measured at once where they do not depend on each other, sharing the threads "
                  "(at most one a thread); results do not depend on it")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  AddCorrelateOptions(cmd, &args->settings);
  return {cmd, [args] {
            if (Cluster::Get().root()) {
              RunExplainJob(JobOf(*args));
            } else {
              ServeExplainJob(JobOf(*args));
            }
          }};
}

}  // namespace ctdic
