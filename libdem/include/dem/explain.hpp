// The explain loop's reasoning, apart from how observables are measured: given the recording's
// observables and a way to measure the model with any physics modules switched on (or an ordinary
// parameter changed, or on another packing), it locates the mismatch, attributes it to the catalogue's
// modules, fits the best one and says what the fit gained.
//
// 1. Baseline and spread: the model as configured, on `realisations` packings (seeds). A DEM test of a
//    few hundred grains is chaotic: two packings, or one packing with a time step 0.05 % apart, differ
//    in their stress curves by tens of per cent. So the uncertainty of every observable is
//    sigma^2 = sigma_recording^2 + 2 s^2, with s the model's scatter between packings (per observable,
//    pooled with the others of its name), twice because the recording's specimen is one packing and the
//    model's another. z = (model - recording) / sigma.
// 2. Misfit: sum of w z^2, each observable's name (shear_stress, gamma_xz, ...) weighing the same in all
//    (w = 1 / (names x observables of that name)). Below `significant_chi2`, and no name's sum of z^2
//    beyond its quantile at 1 % over the number of names: "no significant mismatch". That quantile is
//    drawn, not chi^2's: the scatter in sigma comes from a few packings, so z's tails are far heavier
//    than a normal's where that scatter dominates.
// 3. Locate: the misfit's shares by observable x region x increment (RankMisfit). At the end, the
//    recording's observables beyond every run the loop made (UnreachedObservables): no module tried,
//    no ordinary parameter and no packing reached them.
// 4. Ordinary parameters (friction, ...), that the model may simply have wrong: each is probed by one
//    step on every baseline packing, its signature the mean of the pairs' differences (one pair carries
//    two runs' chaos, and every fit profiles the friction out along it); their signatures are fitted
//    to the residual by least squares before any physics is named.
//    When their linear prediction leaves no significant mismatch, the model is run with them: if that
//    run's misfit is not significant either, the verdict is "no significant mismatch".
// 5. Attribute: each module is switched on at its default, or the value `probes` gives ("probe"); its
//    signature is s = z_probe - z_base, on the baseline's packing. The share it explains is that of the
//    residual the ordinary parameters leave that the best non-negative step along s (with the ordinary
//    parameters refitted) removes. Modules are ranked by it; the best is fitted if its share is at least
//    `min_attributed` (a probe far from the truth has a weak signature in the chaos of the others, so
//    the linear share is a ranking, and the fit is the test).
//    A module whose probe pulls an ordinary parameter by more than `conceal_pull` of its step (fitted
//    to the probe's residual, beyond what the baseline's asks) trades off against it, and the trade is
//    not linear: rolling resistance stiffens the soil and makes the friction count for more, so the
//    friction's signature at the model's value, extrapolated by tens of degrees, says little of what
//    it does with the module on. (On the full-size rolling case, mu_r = 0.2 was hidden by the friction
//    17 degrees lower; at the probe, 0.1 at the model's friction, the module explained 8 % and three
//    others more.) Such a module is probed again, at the same value with the ordinary parameters where
//    the first probe's residual puts them, as a recording that hid it would be made ("concealed"). The
//    share it explains there counts when it is the larger, and the fit starts from that run. Each is a
//    run more, so at most `conceal_probes` modules are, those that pull farthest. (On the full-size
//    rolling case three pulled beyond a step: rolling resistance by 2.6 steps, asperity wear by 1.2
//    and wall friction by 1.1; asperity wear's concealed probe explained 9 %, its first 10 %.) The
//    pull is itself a linear prediction, made far from where such a recording sits, and it falls short:
//    on the full-size asperity-wear case at softening 0.7 on seed 12, hidden by the friction 7.05
//    degrees (1.4 steps) higher, asperity wear's probe pulled 0.67 steps. So half a step is enough,
//    and every module that pulls so far is probed again. (There, concealed at 37.0 degrees, asperity
//    wear explained 54 %, at the model's friction 10 %, and was named first instead of contact creep.)
// 6. Model: the best module's first parameter is fitted on the measured misfit (in log space where
//    the range spans decades), the ordinary parameters profiled out linearly at each point. Each
//    fit run is made with the ordinary parameters where the points so far put them, so the profile
//    corrects only what is left. Where the points so far put the friction wrongly (the module
//    trades off against it along a curved valley), a point with the module on whose profile moves
//    an ordinary parameter by more than `recentre` of a step is measured again there, and the two
//    runs at its u give the friction's gain there: its signature is scaled by it for that point and
//    for the new points nearest it (recentring, in the fit's code). Such a run counts among the
//    fit's `fit_evaluations`. The steps: a secant step on the residual vectors from the probe's
//    estimate, then parabolas through the best point and its neighbours (steadier than secants on
//    single chaotic runs). The fitted value is then estimated from the `regression_runs` runs
//    nearest the best (the probe, and the baseline for a module off at zero, among them): each
//    observable's residual, less the ordinary parameters' steps it was run with (on the best
//    point's signatures), is fitted by a
//    line in u, and the value (with the ordinary parameters' steps) is the one that brings those
//    lines nearest zero, kept within half the runs' span beyond them. A run's misfit sums the chaos
//    of every observable, and the parabola through three runs' misfits moves with all of it; in the
//    regression an observable counts as far as it moves with the module. Its interval is one
//    standard deviation either side, from the lines' scatter and from the scatter between packings
//    along the module's direction. With fewer than three runs the value is the last parabola's
//    vertex when the best point is bracketed (its interval from the packings' scatter and the chaos
//    of each run's misfit), else the best point. When the fit gains less than three times the
//    scatter of the baseline packings' misfits (a single run's misfit is that uncertain), the value
//    is "poorly determined", and the interval is at least the values whose misfit on the parabola
//    lies within that scatter of the minimum. The model is run again with the fitted module and the
//    ordinary parameters at their fitted values; that run's misfit is "after". Unless the value is
//    at the range's edge (its top is let through for a module that step 7 refines), the fitted
//    model is also run on the baseline's other packings. When its misfits there scatter more than
//    the baseline's (near the recording they can), the value's determination and its interval are
//    judged again on their scatter. A run that fails is reported.
// 7. Refinement: the fit's parabolas go through single runs' misfits, which chaos biases (a
//    stronger module whose packings differ more scores worse by that alone); the mean runs' residuals
//    are not biased so. For a module off at zero of a linear parameter (wall friction, rolling
//    resistance, asperity wear) the secant from the baseline's mean run to the fitted model's is the
//    module's signature; for one whose parameter spans decades (contact creep, Hertz compliance,
//    platen tilt), which is not off at a finite u, it is the regression's slopes through the fit's
//    runs (step 6), and a module's step within its own standard deviation is not taken (the module
//    is held; the ordinary parameters' steps are run when one moves by a tenth of a step). One
//    Gauss-Newton step on the fitted model's mean residual (the ordinary parameters refitted) is the
//    refined value. The model is run there on every packing; it becomes the fitted model if its mean
//    run scores lower, with the step's standard deviation (from the mean residual's noise and the
//    module column's) as its interval. From a kept step another is taken, up to
//    `refinement_steps`, with the Jacobian updated by Broyden's rule to what the step did: the first
//    step's friction signature is the baseline's (scaled by the gain that recentring, step 6, found
//    nearest the fitted model, where it ran), and where the module and the friction trade off it
//    is wrong near the fitted model. A step that ends at the range's edge is not run
//    (the model it stepped from stands); a fitted value at the top edge, let through to this step,
//    and still there after it is "not explained".
//    Where the last Gauss-Newton step was not run because it would not move the module (within its
//    standard deviation, too near, or at the edge), its column cannot say where the mean runs are
//    best: compass steps search the mean runs themselves. The module moves by `compass_step` of its
//    value (a factor 1 + `compass_step` in log), first the way the Gauss-Newton step pointed (a
//    step that would cross the range's edge is shortened to twice the edge's width inside it, if it
//    still moves the module by half a step; else it goes the other way), the ordinary parameters
//    where the Jacobian puts them for it; the model is run on every packing, and the step is kept if
//    its mean run scores lower by more than `compass_margin` standard deviations of two mean runs'
//    difference. A kept step is followed by another the same way, a first one not kept by one the
//    other way, `compass_steps` at most. One not kept whose mean run scores within its margin of the
//    fitted model's is as good as far as the mean runs can tell: the interval reaches it.
//    The compass's friction is where the Jacobian puts it, and its friction column is the baseline's
//    (scaled by recentring's gain): where the module and the friction trade off along a valley that
//    column does not see, a step along the module alone scores no better at either end. So after the
//    compass each ordinary parameter is stepped too, by `compass_ordinary` of its step on the mean
//    runs (kept on the compass's margin), the way the fitted model's profile moves it; and one
//    Gauss-Newton step is taken on the Jacobian fitted through the refinement's mean runs (each
//    observable's residual a plane in the parameters, by least squares about the fitted model), which
//    carries the friction's response with the module on. It is held as the regression's is, where the
//    module's step is within its standard deviation (from the mean runs' chaos), and kept if its mean
//    run scores lower; a kept one is followed by another through every mean run, `refinement_steps`
//    at most.
// 8. Verdict: the module, if the fitted model's mean run (each observable's mean over the baseline's
//    packings) has a misfit at most 1 - `min_explained` of the baseline's mean run, and its fitted
//    value is not at the edge of the range; otherwise "not explained by the catalogue". Both mean
//    runs are measured on the baseline's sigma, sigma^2 = sigma_recording^2 + 2 s_baseline^2 (the
//    per-run comparisons'): a single run's misfit near the recording is too chaotic to judge by; the
//    yardstick does not move with the fit (the fitted model's scatter from three packings is known
//    only to a factor of several); and a module that only widens the scatter moves its mean run no
//    nearer the recording, and gives it more chaos on the same sigma.
//    The module must also remove at least `min_beyond_ordinary` of what the ordinary parameters alone
//    would leave of the baseline's mean run (their signatures' linear prediction on the same sigma)
//    above the chaos floor: otherwise the friction explains what the module's fit gained, and the
//    verdict is "not explained". The default is half, as the module's fit must halve the misfit: the
//    friction is not missing physics, so the misfit a module must halve is the one the friction alone
//    would leave too. The floor is what a model with the recording's own physics would be expected to
//    score as a mean run on that sigma, from the recording's measurement and the packings' chaos
//    (detail::ChaosFloor); no module removes it.
//    A poorly determined value is said in the reason, whatever the verdict.
// Runs that do not depend on each other are measured together, as `schedule` says (MeasureRuns): the
// baseline's packings; the friction's probes with the modules'; the concealed probes; the fitted
// model's other packings; each refined step's packings. The fit's runs each depend on the last, and
// are measured one by one.
#pragma once

#include <exception>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "dem/observables.hpp"

namespace dem {

// Physics modules as a simulate config holds them: module -> parameter -> value.
using ModuleSettings = std::map<std::string, std::map<std::string, double>>;

// One measurement's change to the model as configured.
struct ModelChange {
  ModuleSettings modules;                  // switched on, on top of those the model has
  std::map<std::string, double> settings;  // ordinary config keys ("sand.friction_deg") set to values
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

// How runs that do not depend on each other are measured: up to `at_once` at a time, sharing
// `threads` OpenMP threads (0: as many as the caller has). When fewer runs remain than `at_once`, they
// share all the threads. A run that `kept` says is on disk already (quick to read) is measured first,
// alone. A run's results do not depend on its threads, so neither do the schedule's. Whether it saves
// time depends on how well one run uses the threads: on two cores the full-size model's simulation
// took 47 s on two threads and 73 s on one (two at once: 77 s for both), but its correlation and
// rendering nearly halve on two, and whole runs two at once took as long as one after the other.
struct RunSchedule {
  int at_once = 1;
  int threads = 0;
  std::function<bool(const RunRequest&)> kept;
};

// A run's observables, or its failure (`error` set, `failure` its message).
struct RunOutcome {
  std::vector<Observable> observables;
  std::exception_ptr error;
  std::string failure;
};

// Measures every request, in the order of `requests` whatever the schedule: the calling thread and up
// to `at_once` - 1 others call `measure` at once, which must then be safe to call so.
std::vector<RunOutcome> MeasureRuns(const MeasureModel& measure, const std::vector<RunRequest>& requests,
                                    const RunSchedule& schedule);

// A parameter of the model that is not physics it lacks but may be set wrong (fitted alongside).
struct OrdinaryParameter {
  std::string key;     // config key, e.g. "sand.friction_deg"
  double value = 0.0;  // the model's
  double step = 0.0;   // the probe's change
  double lo = 0.0;     // plausible range of the fitted value
  double hi = 0.0;
};

struct ExplainOptions {
  std::vector<std::string> modules;           // the catalogue's names to try; empty: all
  std::vector<OrdinaryParameter> ordinary;    // fitted alongside every module
  std::map<std::string, double> probes;       // module -> its first parameter's probe (else the default)
  int realisations = 3;                       // packings of the baseline (1: no model spread)
  double significant_chi2 = 2.0;              // below: no significant mismatch
  double min_attributed = 0.1;                // the least share at the probe for the best module to be fitted
  double conceal_pull = 0.5;  // a probe pulling an ordinary parameter by more steps is run concealed
  // at most this many concealed probes (the farthest pulls); by default every module that pulls so far
  int conceal_probes = std::numeric_limits<int>::max();
  double min_explained = 0.5;                 // the least share of the mean misfit the fit must remove
  double min_beyond_ordinary = 0.5;           // and of what the ordinary parameters alone would leave
  int fit_evaluations = 5;                    // measurements of the fit (the probe counts as a start)
  double recentre = 0.5;    // a fit point with the module on whose profile moves an ordinary parameter by
                            // more steps than this from where it ran is measured again there, once
  int regression_runs = 5;  // the fit's runs nearest its best its estimate is from (< 3: the vertex)
  int refinement_steps = 2;  // Gauss-Newton steps on the mean runs at most, and as many through them (each
                             // runs every packing)
  int compass_steps = 3;     // compass steps on the mean runs at most, where Gauss-Newton would not move
  double compass_step = 0.4;    // their size: this share of the value (a factor 1 + it, in log)
  double compass_margin = 1.0;  // a compass step is kept if it gains this many standard deviations of
                                // two mean runs' difference (MeanRunDifferenceDeviation)
  // After the compass: each ordinary parameter stepped by this many of its steps on the mean runs, then
  // a Gauss-Newton step on the Jacobian fitted through the refinement's mean runs (0: neither).
  double compass_ordinary = 0.5;
  double edge = 0.03;                         // a fit this close to a range's end (share of the range) is at its edge
  double unreached_distance = 4.0;            // UnreachedObservables's min_distance
  RunSchedule schedule;                       // how runs that do not depend on each other are measured
};

// An observable of the recording beyond every run of the model the loop made (the baseline's packings,
// the probes, the fit's and the refinement's runs): no module of the catalogue tried, no ordinary
// parameter's value and no packing brought the model there. It is either physics beyond what was tried,
// or the recording's own chaos beyond the scatter of the model's packings. (On the full-size cases: the
// stiffness control, the contacts half as stiff, had three volumetric-strain bins beyond its 20 runs,
// at +4.4 to +5.9 SD; asperity wear at softening 0.7 its wall contrast in C-D, -0.55 where the 25 runs
// lay between -0.16 and 0.15, SD 0.091; wall friction, contact creep and platen tilt none.)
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

struct Attribution {
  std::string module;
  std::string parameter;
  double probe = 0.0;      // the value the signature was taken at
  double explained = 0.0;  // share of the residual the ordinary parameters leave, 0..1
  double step = 0.0;       // alpha: the best multiple of the signature
  double estimate = 0.0;   // the parameter the linear step suggests (in the range)
  double chi2_probe = 0.0;
  std::string failure;     // the probe's run failed (an unstable simulation): why; the module explains nothing
  // A concealed probe (step 5 in the header): the ordinary parameters the counted probe was run with
  // (empty: the model's), and the share the probe at the model's own values explained.
  std::map<std::string, double> probe_with;
  double explained_at_model = 0.0;
};

struct RefinementTry {
  double from = 0.0;  // the value of the model it stepped from
  double value = 0.0;
  double sd = 0.0;  // the step's standard deviation in the fit's space (a compass step's: its size)
  std::map<std::string, double> ordinary;  // the ordinary parameters it was run with
  double mean_run = std::numeric_limits<double>::quiet_NaN();
  // Its mean run with the ordinary parameters refitted about where it ran (the Jacobian's linear
  // prediction), and where that puts them: what the step might score with them there.
  double profiled = std::numeric_limits<double>::quiet_NaN();
  std::map<std::string, double> refitted;
  std::string not_run;  // "too near the fitted value", "at the edge of the range", a failed run, or empty
  // "gauss-newton", "compass" (the module's), "ordinary compass" (an ordinary parameter's) or "through
  // the mean runs" (a Gauss-Newton step on the Jacobian fitted through them; step 7 in the header)
  std::string how = "gauss-newton";
  double margin = 0.0;  // how much lower than the model it stepped from its mean run must score to be kept
  // A compass step's: the standard deviation of the difference between two mean runs' misfits there
  // (MeanRunDifferenceDeviation), what a gain is to be read against; NaN for a Gauss-Newton step.
  double difference_sd = std::numeric_limits<double>::quiet_NaN();
  bool kept = false;
};

struct FitPoint {
  double value = 0.0;
  double chi2 = 0.0;      // measured, with the ordinary parameters it was run with
  double profiled = 0.0;  // with the ordinary parameters refitted about those (linear prediction)
  std::map<std::string, double> ordinary;  // those it was run with, where they differ from the model's
  std::map<std::string, double> refitted;  // where its profile puts them (every ordinary parameter)
  std::string role;  // "probe", "baseline" (the fit's start), "fit", or "again" (measured again, recentred)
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

struct ExplainResult {
  std::string verdict;   // a module's name, "not explained by the catalogue" or "no significant mismatch"
  std::string reason;    // one sentence
  Misfit before;
  Misfit after;          // the fitted model's (equal to before when nothing was fitted)
  std::string after_label;  // the run `after` is from ("baseline" when nothing was fitted)
  std::vector<MisfitShare> located;
  std::vector<Unreached> unreached;  // the recording's observables beyond every run the loop made
  int runs_made = 0;                 // the distinct runs those were compared with
  std::vector<Attribution> ranked;
  double ordinary_explained = 0.0;              // share of the residual the ordinary parameters alone explain
  std::map<std::string, double> ordinary_fit;   // their values alone (linear), key -> value
  double ordinary_measured =
      std::numeric_limits<double>::quiet_NaN();  // the misfit run with them (when it was)
  std::string fitted_module;
  std::string fitted_parameter;
  double fitted_value = 0.0;
  // The fitted value's interval, one standard deviation of the minimum either side, from the model's
  // scatter between packings and its runs' chaos (NaN when the runs do not bracket the minimum or
  // there is one packing).
  double fitted_lo = std::numeric_limits<double>::quiet_NaN();
  double fitted_hi = std::numeric_limits<double>::quiet_NaN();
  std::map<std::string, double> fitted_ordinary;  // the ordinary parameters with the fitted module
  // The fit's estimate: from the regression on that many of its runs (0: the parabola's vertex or the
  // best run), and the vertex of the parabola through the best run and its neighbours (NaN when they
  // do not bracket a minimum), for comparison.
  int estimate_runs = 0;
  double vertex_value = std::numeric_limits<double>::quiet_NaN();
  std::vector<FitPoint> fit_path;  // the fit's start points, then every measurement, in order
  std::vector<Spread> spread;
  std::vector<Observable> recording;              // the recording's observables with the model spread in sigma
  double explained_by_fit = 0.0;  // 1 - mean_run_after / mean_run_before (single runs' means without them)
  std::vector<double> baseline_misfits;           // the misfit of each baseline packing that ran
  std::vector<double> fitted_misfits;             // the fitted model's on those packings (the first: after's)
  double misfit_before_mean = 0.0;                // the means of those two (when a fit ran to the end)
  double misfit_after_mean = 0.0;
  double misfit_scatter = 0.0;                    // the baseline's standard deviation (one run's misfit's)
  double fitted_scatter = 0.0;                    // the fitted model's on the same packings
  bool poorly_determined = false;                 // the fit gains less than 3 times the larger of the two
  // The baseline's mean run's misfit (each observable's mean over its packings), on its sigma; NaN
  // with one packing. It is mean_run_before when a fit ran.
  double baseline_mean_run = std::numeric_limits<double>::quiet_NaN();
  // The misfits of the baseline's mean run and the fitted model's (each observable's mean over the
  // packings), on the baseline's sigma: what the verdict compares.
  double mean_run_before = std::numeric_limits<double>::quiet_NaN();
  double mean_run_after = std::numeric_limits<double>::quiet_NaN();
  // What the ordinary parameters alone would leave of the baseline's mean run (linear, on that sigma).
  double ordinary_mean_run = std::numeric_limits<double>::quiet_NaN();
  // What a model with the recording's own physics would be expected to score as a mean run on that
  // sigma (the measurement and the packings' chaos alone), and the share of what the ordinary
  // parameters alone leave above it that the fit removed: (ordinary - after) / (ordinary - floor).
  double chaos_floor = std::numeric_limits<double>::quiet_NaN();
  double beyond_ordinary = std::numeric_limits<double>::quiet_NaN();
  // The refinement on the mean runs (a linear parameter off at zero), step by step: each step's
  // value, standard deviation and ordinary parameters, its mean run's misfit (NaN when it was not
  // run, and why not), and whether it was kept (it scored lower than the model it stepped from). The
  // Gauss-Newton steps stop at the first that is not kept; compass steps follow one not run (step 7).
  std::vector<RefinementTry> refinement;
  // The fitted model's mean run's misfit, before any refinement.
  double unrefined_mean_run = std::numeric_limits<double>::quiet_NaN();
  bool refined = false;                           // a step was kept
  int realisations = 0;                           // baseline packings that ran
  int measurements = 0;
};

// The mean of each observable over the runs that have it (a mean run), in the first run's order.
std::vector<Observable> MeanRun(const std::vector<std::vector<Observable>>& runs);

ExplainResult Explain(const std::vector<Observable>& recording, const MeasureModel& measure,
                      const ExplainOptions& options = {});

}  // namespace dem
