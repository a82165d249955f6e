// The explain loop: given the recording's observables and a way to measure the model with any physics
// modules switched on (or a nuisance parameter changed, or on another packing), it locates the
// mismatch, attributes it to the catalogue's modules, fits the best one and says what the fit gained.
// docs/explain.md gives the method stage by stage and why each stage is as it is; the stages
// are the functions of libdem/src/explain/, and Explain runs them in order.
#pragma once

#include <exception>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "dem/observables.hpp"

namespace dem {

// Physics modules as a simulate config holds them: module -> parameter -> value.
using ModuleSettings = std::map<std::string, std::map<std::string, double>>;

// One measurement's change to the model as configured.
struct ModelChange {
  ModuleSettings modules;                  // switched on, on top of those the model has
  std::map<std::string, double> settings;  // config keys ("sand.friction_deg") set to values
  int realisation = 0;                     // 0: the model's packing; k > 0: another seed (seed + k)
};

// Measures the model with `change`, as the recording was measured; `label` names the run for progress
// and files ("baseline", "probe rolling_resistance", ...). Throws if the run fails.
using MeasureModel = std::function<std::vector<Observable>(const ModelChange& change, const std::string& label)>;

// One run of the model: `change`, named `label`.
struct RunRequest {
  ModelChange change;
  std::string label;
};

// `change` on each of `packings`: labelled `label` on the model's own packing (0) and "label seed+k" on
// packing k (the labels name the runs' folders, so that a run asked for again is found).
std::vector<RunRequest> OnPackings(ModelChange change, const std::string& label,
                                   const std::vector<int>& packings);

// A run's observables, or its failure (`error` set, `failure` its message).
struct RunOutcome {
  std::vector<Observable> observables;
  std::exception_ptr error;
  std::string failure;
};

// Where runs execute: the one seam between the method and the machines it runs on. The method hands
// over runs that do not depend on each other together (the baseline's packings, the probes, an
// ensemble), and a run that depends on the last alone. An executor must return the outcomes in the
// order of `requests`, whatever order it ran them in, and a run's observables must not depend on
// where or beside what it ran.
class RunExecutor {
 public:
  virtual ~RunExecutor() = default;
  virtual std::vector<RunOutcome> Run(const MeasureModel& measure, const std::vector<RunRequest>& requests) = 0;
};

// How runs that do not depend on each other are measured in this process: up to `at_once` at a time,
// sharing `threads` OpenMP threads (0: as many as the caller has). When fewer runs remain than
// `at_once`, they share all the threads. A run that `kept` says is on disk already (quick to read) is
// measured first, alone.
struct RunSchedule {
  int at_once = 1;
  int threads = 0;
  std::function<bool(const RunRequest&)> kept;
};

// Measures every request, in the order of `requests` whatever the schedule: the calling thread and up
// to `at_once` - 1 others call `measure` at once, which must then be safe to call so.
std::vector<RunOutcome> MeasureRuns(const MeasureModel& measure, const std::vector<RunRequest>& requests,
                                    const RunSchedule& schedule);

// The executor of MeasureRuns: threads of this process.
class ThreadExecutor : public RunExecutor {
 public:
  explicit ThreadExecutor(RunSchedule schedule) : schedule_(std::move(schedule)) {}
  std::vector<RunOutcome> Run(const MeasureModel& measure, const std::vector<RunRequest>& requests) override {
    return MeasureRuns(measure, requests, schedule_);
  }

 private:
  RunSchedule schedule_;
};

// A parameter of the model that is not physics it lacks but may be set wrong, fitted alongside every
// module (a nuisance parameter: the grains' friction).
struct NuisanceParameter {
  std::string key;     // config key, e.g. "sand.friction_deg"
  double value = 0.0;  // the model's
  double step = 0.0;   // the probe's change
  double lo = 0.0;     // plausible range of the fitted value
  double hi = 0.0;
};

struct ExplainOptions {
  std::vector<std::string> modules;         // the catalogue's names to try; empty: all
  std::vector<NuisanceParameter> nuisance;  // fitted alongside every module
  std::map<std::string, double> probes;     // module -> its first parameter's probe (else the default)
  int realisations = 3;                     // packings of the baseline (1: no model spread)
  double significant_chi2 = 2.0;            // below: no significant mismatch
  double min_attributed = 0.1;  // the least share at the probe for the best module to be fitted
  double conceal_pull = 0.5;    // a probe pulling a nuisance parameter by more steps is run concealed
  // at most this many concealed probes (the farthest pulls); by default every module that pulls so far
  int conceal_probes = std::numeric_limits<int>::max();
  double min_explained = 0.5;        // the least share of the ensemble's misfit the fit must remove
  double min_beyond_nuisance = 0.5;  // and of what the nuisance parameters alone would leave
  int fit_evaluations = 5;           // measurements of the fit (the probe counts as a start)
  double recentre = 0.5;  // a fit point with the module on whose profile moves a nuisance parameter by
                          // more steps than this from where it ran is measured again there, once
  int regression_runs = 5;   // the fit's runs nearest its best its estimate is from (< 3: the vertex)
  int refinement_steps = 2;  // Gauss-Newton steps on the ensembles at most, and as many through them
  int compass_steps = 3;     // compass steps on the ensembles at most, where Gauss-Newton would not move
  double compass_step = 0.4;    // their size: this share of the value (a factor 1 + it, in log)
  double compass_margin = 1.0;  // a compass step is kept if it gains this many standard deviations of
                                // two ensemble means' difference
  // After the compass: each nuisance parameter stepped by this many of its steps on the ensembles, then
  // a Gauss-Newton step on the Jacobian fitted through the refinement's ensembles (0: neither).
  double compass_nuisance = 0.5;
  double edge = 0.03;                // a fit this close to a range's end (share of the range) is at its edge
  double unreached_distance = 4.0;   // UnreachedObservables's min_distance
  RunSchedule schedule;              // how Explain's default executor measures runs

  // Whether the options can run; if not, `error` (if given) says which option and why.
  bool IsValid(std::string* error) const;
};

// An observable of the recording beyond every run of the model the loop made (the baseline's packings,
// the probes, the fit's and the refinement's runs): no module of the catalogue tried, no nuisance
// parameter's value and no packing brought the model there. It is either physics beyond what was
// tried, or the recording's own chaos beyond the scatter of the model's packings.
struct Unreached {
  Observable recording;  // its value and measurement uncertainty (sigma, without the model's spread)
  int runs = 0;          // the runs compared
  double runs_lo = 0.0, runs_hi = 0.0;  // the least and greatest of their values
  double runs_mean = 0.0, runs_sd = 0.0;
  double distance = 0.0;  // (value - runs_mean) / sqrt(runs_sd^2 + sigma^2)
};

// The observables of `recording` beyond every one of `runs` (at least 5 that have it) by more than
// their measurement's sigma, and at least `min_distance` from the runs' mean (Unreached::distance),
// farthest first.
std::vector<Unreached> UnreachedObservables(const std::vector<Observable>& recording,
                                            const std::vector<std::vector<Observable>>& runs,
                                            double min_distance);

// The ensemble mean of runs: each observable's mean over the runs that have it, in the first run's order.
std::vector<Observable> EnsembleMean(const std::vector<std::vector<Observable>>& runs);

struct Attribution {
  std::string module;
  std::string parameter;
  double probe = 0.0;      // the value the signature was taken at
  double explained = 0.0;  // share of the residual the nuisance parameters leave, 0..1
  double step = 0.0;       // alpha: the best multiple of the signature
  double estimate = 0.0;   // the parameter the linear step suggests (in the range)
  std::optional<double> misfit_at_probe;  // absent when the probe's run failed
  std::string failure;  // the probe's run failed (an unstable simulation): why; the module explains nothing
  // A concealed probe: the nuisance parameters the counted probe was run with (empty: the model's), and
  // the share the probe at the model's own values explained.
  std::map<std::string, double> probe_nuisance;
  double explained_at_model = 0.0;
  // The probability-like weight the misfit differences between the ranked modules support: each
  // module's profile likelihood at its best multiple of its signature, the observables taken as
  // independent on their sigma (which holds the packings' scatter), normalised over the ranking.
  double weight = 0.0;
};
// A runner-up holding at least this weight cannot be told apart from the best module.
constexpr double kToldApart = 0.05;

// How a refinement step was chosen.
enum class StepKind {
  kGaussNewton,           // on the ensembles' residuals, the Jacobian from the fit
  kCompass,               // the module moved by a fixed share, where Gauss-Newton would not move it
  kNuisanceCompass,       // a nuisance parameter moved by a fixed share of its step
  kThroughEnsembles,      // Gauss-Newton on the Jacobian fitted through the refinement's ensembles
};
// "gauss-newton", "compass", "ordinary compass", "through the mean runs" (explain.json's words).
const char* ToString(StepKind kind);
std::optional<StepKind> StepKindFromString(const std::string& text);

// Why a refinement step was not run (or, having run, not counted).
enum class NotRun {
  kTooNear,          // it would hardly move the module
  kAtEdge,           // it ends at the range's edge, where a value is "not explained" anyway
  kWithinDeviation,  // the module's step is within its standard deviation, the nuisance hardly moved
  kRunFailed,        // a run on one of the packings failed
};
const char* ToString(NotRun why);
std::optional<NotRun> NotRunFromString(const std::string& text);

struct RefinementTry {
  StepKind kind = StepKind::kGaussNewton;
  double from = 0.0;  // the value of the model it stepped from
  double value = 0.0;
  double sd = 0.0;  // the step's standard deviation in the fit's space (a compass step's: its size)
  std::map<std::string, double> nuisance;  // the nuisance parameters it was run with
  std::optional<double> ensemble;          // its ensemble mean's misfit (absent: not run)
  // Its ensemble mean's misfit with the nuisance parameters refitted about where it ran (the Jacobian's
  // linear prediction), and where that puts them: what the step might score with them there.
  std::optional<double> profiled;
  std::map<std::string, double> refitted;
  std::optional<NotRun> not_run;
  double margin = 0.0;  // how much lower than the model it stepped from its ensemble must score to be kept
  // A compass step's: the standard deviation of the difference between two ensemble means' misfits there,
  // what a gain is to be read against.
  std::optional<double> difference_sd;
  bool kept = false;
};

// A fit point's part in the fit.
enum class FitRole {
  kProbe,     // the module's probe, where the fit starts
  kBaseline,  // the model without the module, for a module off at the bottom of its range
  kFit,       // a run the fit chose
  kAgain,     // a fit point measured again where its profile put the nuisance parameters
};
const char* ToString(FitRole role);  // "probe", "baseline", "fit", "again"
std::optional<FitRole> FitRoleFromString(const std::string& text);

struct FitPoint {
  double value = 0.0;
  double chi2 = 0.0;      // measured, with the nuisance parameters it was run with (infinite: it failed)
  double profiled = 0.0;  // with the nuisance parameters refitted about those (linear prediction)
  std::map<std::string, double> run_with;  // the nuisance parameters it was run with, where not the model's
  std::map<std::string, double> refitted;  // where its profile puts them (every nuisance parameter)
  FitRole role = FitRole::kFit;
};

// How uncertain the observables of one name are: the recording's own (DVC noise, curve scatter) and
// the model's scatter between packings, RMS over the observables of that name.
struct Spread {
  std::string name;
  double measurement = 0.0;
  double realisation = 0.0;
  int observables = 0;
  double quantile = 0.0;  // the sum of z^2 over these beyond which their mismatch is significant alone
};

enum class Verdict {
  kNoSignificantMismatch,  // the model (or its nuisance parameters refitted) matches within the uncertainty
  kExplained,              // a module of the catalogue: ExplainResult::fitted_module
  kNotExplained,           // not by the catalogue
};
// "no significant mismatch", "explained", "not explained by the catalogue".
const char* ToString(Verdict verdict);
std::optional<Verdict> VerdictFromString(const std::string& text);

// A fitted value's interval. Made from the refinement's ensembles (ExplainResult::interval_basis), it
// holds the value the recording's physics has with probability kIntervalLevel (one standard deviation
// either side of a normal estimate); otherwise it is the fit's own, one standard deviation, uncalibrated.
struct Interval {
  double lo = 0.0;
  double hi = 0.0;
};
constexpr double kIntervalLevel = 0.6827;

// What the fitted value's interval is made of, where it is from the refinement's ensembles: the
// estimate's standard deviation in the fit's space (log where the range spans decades), with the
// nuisance parameters fitted alongside, the part of its variance from the packings' scatter (estimated
// from a few packings), the linear step left from the fitted value to the ensembles' best, the effective
// degrees of freedom and the Student-t widening that follows, and the misfit's excess over the chaos
// floor.
struct IntervalBasis {
  double sd = 0.0;
  double packing_share = 0.0;  // of the variance
  double remaining = 0.0;
  double dof = 0.0;
  double widening = 1.0;  // the t quantile over the normal's at the interval's level
  // The fitted model's mean-run misfit over the chaos floor, at least 1: the variance is scaled by it,
  // since a mismatch beyond the noise is left that the packings' scatter does not account for.
  double excess = 1.0;
};

// Where the fitted module trades off against a nuisance parameter (the grains' friction) along the
// misfit's valley: their correlation, and the combination value + coefficient x nuisance (each in its
// own units) the data fix best, with its standard deviation beside the module's alone. `separating`
// names the observables whose response tells the two apart (best first).
struct FitTradeOff {
  std::string nuisance;
  double correlation = 0.0;
  double coefficient = 0.0;
  double combination_sd = 0.0;
  double value_sd = 0.0;
  double nuisance_sd = 0.0;
  std::vector<std::string> separating;
};
// A trade-off this strong (|correlation|) is reported in words.
constexpr double kStrongTradeOff = 0.7;
// "mu_w + 0.0123 sand.friction_deg": the combination `t` says the data fix, for the module's `parameter`.
std::string TradeOffText(const std::string& parameter, const FitTradeOff& t);

struct ExplainResult {
  Verdict verdict = Verdict::kNotExplained;
  std::string reason;  // one sentence
  Misfit before;
  Misfit after;             // the fitted model's (equal to before when nothing was fitted)
  std::string after_label;  // the run `after` is from ("baseline" when nothing was fitted)
  std::vector<MisfitShare> located;
  std::vector<Unreached> unreached;  // the recording's observables beyond every run the loop made
  int runs_made = 0;                 // the distinct runs those were compared with
  std::vector<Attribution> ranked;
  double nuisance_explained = 0.0;               // share of the residual the nuisance parameters alone explain
  std::map<std::string, double> nuisance_alone;  // their values alone (linear), key -> value
  std::optional<double> nuisance_alone_misfit;   // the misfit run with them (when it was)
  std::string fitted_module;
  std::string fitted_parameter;
  double fitted_value = 0.0;
  // From the model's scatter between packings and its runs' chaos; absent when the runs do not bracket
  // the minimum or there is one packing.
  std::optional<Interval> fitted_interval;
  std::optional<IntervalBasis> interval_basis;    // absent: the interval is the fit's, not the ensembles'
  std::vector<FitTradeOff> trade_offs;            // one per nuisance parameter, from the ensembles
  std::map<std::string, double> fitted_nuisance;  // the nuisance parameters with the fitted module
  // The fit's estimate: from the regression on that many of its runs (0: the parabola's vertex or the
  // best run), and the vertex of the parabola through the best run and its neighbours (absent when they
  // do not bracket a minimum), for comparison.
  int estimate_runs = 0;
  std::optional<double> vertex_value;
  std::vector<FitPoint> fit_path;  // the fit's start points, then every measurement, in order
  std::vector<Spread> spread;
  std::vector<Observable> recording;  // the recording's observables with the model spread in sigma
  double explained_by_fit = 0.0;  // 1 - ensemble_after / ensemble_before (single runs' means without them)
  std::vector<double> baseline_misfits;  // the misfit of each baseline packing that ran
  std::vector<double> fitted_misfits;    // the fitted model's on those packings (the first: after's)
  double misfit_before_mean = 0.0;       // the means of those two (when a fit ran to the end)
  double misfit_after_mean = 0.0;
  double misfit_scatter = 0.0;  // the baseline's standard deviation (one run's misfit's)
  double fitted_scatter = 0.0;  // the fitted model's on the same packings
  bool poorly_determined = false;  // the fit gains less than three times the larger of the two
  // The baseline's ensemble mean's misfit, on its sigma; absent with one packing. It is ensemble_before
  // when a fit ran.
  std::optional<double> baseline_ensemble;
  // The misfits of the baseline's ensemble mean and the fitted model's, on the baseline's sigma: what
  // the verdict compares.
  std::optional<double> ensemble_before;
  std::optional<double> ensemble_after;
  // What the nuisance parameters alone would leave of the baseline's ensemble mean (linear, on that sigma).
  std::optional<double> nuisance_ensemble;
  // What a model with the recording's own physics would be expected to score as an ensemble mean on
  // that sigma (the measurement and the packings' chaos alone), and the share of what the nuisance
  // parameters alone leave above it that the fit removed: (nuisance - after) / (nuisance - floor).
  std::optional<double> chaos_floor;
  std::optional<double> beyond_nuisance;
  // The refinement on the ensembles, step by step; the Gauss-Newton steps stop at the first that is
  // not kept, compass steps follow one not run.
  std::vector<RefinementTry> refinement;
  std::optional<double> unrefined_ensemble;  // the fitted model's ensemble mean's misfit, before any refinement
  bool refined = false;                      // a step was kept
  int realisations = 0;                      // baseline packings that ran
  int measurements = 0;

  // The verdict as explain.json says it: the module's name when one explains the mismatch.
  std::string VerdictText() const;
};

// Explains `recording` by measuring the model through `executor`; Explain(recording, measure, options)
// runs them in this process as `options.schedule` says. Throws std::invalid_argument for options that
// cannot run (ExplainOptions::IsValid), and what the baseline's first run throws.
ExplainResult Explain(const std::vector<Observable>& recording, const MeasureModel& measure,
                      const ExplainOptions& options, RunExecutor& executor);
ExplainResult Explain(const std::vector<Observable>& recording, const MeasureModel& measure,
                      const ExplainOptions& options = {});

}  // namespace dem
