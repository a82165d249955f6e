// Explain as a job over folders: the recording checked and measured, the model measured as the
// recording was (simulated, rendered at its voxel size and field of view, correlated with the same
// settings, its grains found and the platen's tilt measured) with a cache in the work folder, the probe
// policy, and the report (explain.json, report.md, figures/). `ct-dic explain` is its command line.
#pragma once

#include <array>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "ctdic/correlate_pair.hpp"
#include "ctdic/experiment.hpp"
#include "dem/config.hpp"
#include "dem/explain.hpp"
#include "dem/grains.hpp"
#include "dem/observables.hpp"
#include "dem/render.hpp"

namespace ctdic {

// What an explain is asked to do.
struct ExplainJob {
  std::string recording;               // experiment file (TOML) or its folder
  std::string model;                   // simulate configuration (TOML)
  std::vector<std::string> overrides;  // KEY=VALUE on the model's config
  std::string output;                  // explain.json, report.md, figures/, work/
  std::string work;                    // the model's runs (default OUTPUT/work)
  std::string answer;                  // concealed.json to score against (read after the explanation)
  std::vector<std::string> modules;    // the catalogue's names to try; empty: all
  std::map<std::string, double> probes;  // module -> its first parameter's probe, beyond the policy's
  int fit_evaluations = 5;
  int compass_steps = 3;
  double compass_nuisance = 0.5;  // the nuisance parameters' compass step, in their steps (0: none)
  int realisations = 3;
  int runs_at_once = 2;             // runs measured at once where they do not depend on each other
  bool nuisance = true;             // the grains' friction fitted alongside every module
  bool rotations = true;            // the grains' rotations among the observables
  bool packing_from_scan = false;   // the model starts from the grains of the recording's first scan
  double packing_jitter_mm = -1.0;  // their jitter between the model's packings (< 0: 0.06 voxel)
  CorrelateSettings settings;       // prepared (PrepareSettings)
};

// The probe policy: the explain options for `job` on a model configured as `config`. The weaker
// modules are probed well above their defaults, so that a signature stands above the runs' chaos;
// contact creep at half the model's pause, where a pause shows it clearly; the grains' friction of each
// material is the nuisance parameter, probed 5 degrees up. `job.probes` come last and win.
dem::ExplainOptions ExplainOptionsFor(const dem::SimulationConfig& config, const ExplainJob& job);

// The probes the policy raises above the modules' defaults (for --probe's help).
const std::map<std::string, double>& StrongProbes();

// The recording, checked before anything is written: its scans readable, of one size and of the
// spacing the experiment file says, with shear displacements; its curves; where it lies in the model's
// frame (imaging.json beside it, or [experiment] origin_mm). UsageError naming the file and the reason.
struct Recording {
  std::string experiment_path;
  Experiment experiment;
  dem::FieldOfView fov;
  dem::ImagingModel imaging;  // the recording's own (rendered), at its voxel size and field of view
  std::optional<dem::LoadCurve> curve;
  std::optional<dem::GrainsResult> grains;  // found in its first scan, when the model starts from them
};
Recording ReadRecording(const std::string& recording, const dem::SimulationConfig& config, bool packing_from_scan);

// The model's frame for the field observables: the shear area (the upper box's inside) and height bins
// of half a grain.
dem::FieldFrame FrameOf(const dem::SimulationConfig& config, const dem::FieldOfView& fov);

// A measurement's observables, and the curve for the figures.
struct Measured {
  std::vector<dem::Observable> observables;
  std::optional<dem::LoadCurve> curve;
};

// Where the time of an explain went, each stage summed over the runs.
struct ExplainTiming {
  double recording = 0.0, simulate = 0.0, render = 0.0, correlate = 0.0;
  double grains = 0.0;  // finding the grains and the platen's tilt in every scan
  int simulated = 0, reused = 0;
  int ranks = 1;  // the MPI ranks the runs were dealt over
};

// What the scans show besides the fields: the grains' rotations and the platen's tilt, and why either
// is left out.
struct ScanObservables {
  std::string rotations_left_out;  // empty: measured (or not asked for: `rotations` false)
  bool rotations = true;
  std::string platen_left_out;     // empty: measured
  bool platen_tilts = true;
};

// The model measured as the recording was, each run kept in `runs_folder`/<label> and reused when it
// was made of the same config and measured the same way (the measurement key). Safe to call from
// several threads at once (RunSchedule).
class ModelMeasurement {
 public:
  ModelMeasurement(const ExplainJob& job, const dem::SimulationConfig& config, const Recording& recording,
                   std::string runs_folder, const std::string& measurement_key, const ScanObservables& scans);

  std::vector<dem::Observable> Measure(const dem::ModelChange& change, const std::string& label);
  dem::MeasureModel AsMeasureModel();
  // Whether the run is on disk already (quick to read and measure again).
  bool Kept(const dem::RunRequest& request) const;

  // Every run measured, by label (for the figures), and where the time went.
  const std::map<std::string, Measured>& runs() const { return runs_; }
  ExplainTiming& timing() { return timing_; }

 private:
  dem::SimulationConfig ConfigOf(const dem::ModelChange& change) const;
  std::string SimulationOf(const std::string& label) const;

  const ExplainJob& job_;
  const dem::SimulationConfig& config_;
  const Recording& recording_;
  const std::string runs_folder_;
  const std::string measurement_key_;
  const ScanObservables scans_;
  const dem::FieldFrame frame_;
  const std::vector<double> curve_points_;
  std::map<std::string, Measured> runs_;
  ExplainTiming timing_;
  std::mutex shared_;
};

// Runs the whole job: checks the recording, measures it and the model, explains, scores an answer if
// given, and writes OUTPUT/explain.json, report.md and figures/. Returns the explanation. Under an MPI
// launcher it runs on rank 0 and deals the model's runs over the ranks (ctdic/cluster.hpp), which must
// then share the work folder; the others call ServeExplainJob with the same job.
dem::ExplainResult RunExplainJob(ExplainJob job);

// On a rank other than 0: measures the model's runs rank 0 deals to it, until the explanation is over.
// Throws RootFailed if rank 0 could not set up.
void ServeExplainJob(ExplainJob job);

}  // namespace ctdic
