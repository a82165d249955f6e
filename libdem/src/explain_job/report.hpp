// What explain's job writes besides explain.json's account of the method: the answer's score, the
// figures and report.md.
#pragma once

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "ctdic/explain_job.hpp"
#include "dic/plot.hpp"

namespace ctdic::explain_job {

namespace fs = std::filesystem;

// Scores `r` against the answer in `path` (concealed.json): the module named first, its parameter within
// 25 %, the misfit at least halved, or "not explained" for an effect outside the catalogue. The answer
// itself is run on the baseline's packings (when they all ran) and measured as the model was: what the
// truth scores.
nlohmann::json AnswerJson(const std::string& path, const dem::ExplainResult& r,
                          const dem::ExplainOptions& options, const dem::MeasureModel& measure,
                          dem::RunExecutor& executor);

// The residuals before and after the fit, by observable name and increment: RMS z and count, the
// largest before first.
struct ResidualGroup {
  std::string label;  // "gamma_xz, B-C"
  double before = 0.0, after = 0.0;
  int n_before = 0, n_after = 0;
};
std::vector<ResidualGroup> ResidualGroups(const dem::Misfit& before, const dem::Misfit& after);

// One of explain's figures: its file name, its drawing, and the layouts of its plots (for tests).
struct Figure {
  std::string name;
  dic::fig::Canvas canvas;
  std::vector<dic::fig::PlotLayout> plots;
};
// explain's figures, in the order the report shows them. The models are drawn as the mean over their
// packings (the baseline's label and its "seed+K" runs, likewise the fitted run's) with a band of one
// standard deviation where there are two packings or more; the recording with its sigma as bars.
std::vector<Figure> Figures(const dem::ExplainResult& r, const Measured& recording,
                            const std::map<std::string, Measured>& runs, const Experiment& e,
                            bool platen_tilts);

// Writes the figures into `figures_dir`, each as PNG and SVG, and returns the PNGs' names.
std::vector<std::string> WriteFigures(const dem::ExplainResult& r, const Measured& recording,
                                      const std::map<std::string, Measured>& runs, const Experiment& e,
                                      bool platen_tilts, const fs::path& figures_dir);

// Everything report.md says.
struct ReportContext {
  const ExplainJob& job;
  const Recording& recording;
  const dem::ExplainResult& r;
  const dem::ExplainOptions& options;
  const ScanObservables& scans;
  const ExplainTiming& time;
  double seconds = 0.0;          // the whole explain's
  double jitter_mm = 0.0;        // the packings' jitter, when the model starts from the recording's grains
  const nlohmann::json& answer;  // its score (AnswerJson), or null
  std::vector<std::string> figures;
};
std::string ReportMarkdown(const ReportContext& c);

}  // namespace ctdic::explain_job
