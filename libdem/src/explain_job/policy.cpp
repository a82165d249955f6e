// The probe policy: how hard each module is probed, and which parameters are nuisance parameters,
// derived from the model's config. The reasons are in docs/explain.md.
#include <omp.h>

#include <algorithm>

#include "ctdic/explain_job.hpp"

namespace ctdic {
namespace {

// Contact creep is probed at this share of the model's pause: there a pause shows it clearly, where at
// the catalogue's default it hides inside the scatter between packings.
constexpr double kCreepProbeShareOfPause = 0.5;
// The grains' friction is probed this many degrees up: a smaller step's signature is mostly the runs'
// chaos. Its plausible range reaches this far below and above the model's value, within 0-60 degrees.
constexpr double kFrictionStepDeg = 5.0, kFrictionBelowDeg = 25.0, kFrictionAboveDeg = 15.0,
                 kFrictionMostDeg = 60.0;

}  // namespace

const std::map<std::string, double>& StrongProbes() {
  // At their defaults these move the observables less than two packings differ: wall friction and
  // asperity wear raise the final dilation by about the packings' scatter, Hertz compliance by a
  // twentieth of it. Rolling resistance and platen tilt show at their defaults.
  static const std::map<std::string, double> probes = {
      {"wall_friction", 0.5}, {"asperity_wear", 0.6}, {"hertz_compliance", 0.05}};
  return probes;
}

dem::ExplainOptions ExplainOptionsFor(const dem::SimulationConfig& config, const ExplainJob& job) {
  dem::ExplainOptions options;
  options.modules = job.modules;
  if (config.shear.pause_s > 0.0) {
    options.probes["pause_relaxation"] = kCreepProbeShareOfPause * config.shear.pause_s * 1e3;
  }
  for (const auto& [name, value] : StrongProbes()) options.probes[name] = value;
  for (const auto& [name, value] : job.probes) options.probes[name] = value;
  options.fit_evaluations = job.fit_evaluations;
  options.compass_steps = job.compass_steps;
  options.compass_nuisance = job.compass_nuisance;
  options.realisations = job.realisations;
  // Runs that do not depend on each other, `runs_at_once` at a time, the threads shared between them
  // (at most one run a thread): the simulation uses two cores least well.
  const int threads = omp_get_max_threads();
  options.schedule.threads = threads;
  options.schedule.at_once = std::min(job.runs_at_once, threads);
  if (job.nuisance) {
    for (std::size_t m = 0; m < config.materials.size(); ++m) {
      if (!config.HasMaterial(m)) continue;
      const double f = config.materials[m].friction_deg;
      options.nuisance.push_back({config.materials[m].name + ".friction_deg", f, kFrictionStepDeg,
                                  std::max(0.0, f - kFrictionBelowDeg), std::min(kFrictionMostDeg, f + kFrictionAboveDeg)});
    }
  }
  return options;
}

}  // namespace ctdic
