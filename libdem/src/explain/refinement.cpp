// The refinement on the ensemble means. The fit's parabolas go through single runs' misfits, which chaos
// biases (a stronger module whose packings differ more scores worse by that alone); the ensemble means'
// residuals are not biased so. docs/explain.md gives the steps and why each is taken.
#include "explain/refinement.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "detail/refinement.hpp"
#include "explain/format.hpp"
#include "explain/interval.hpp"
#include "explain/misfit.hpp"
#include "explain/uncertainty.hpp"
#include "explain/verdict.hpp"

namespace dem {
namespace detail {

using explain::Norm2;
using explain::Vector;

// Broyden's update of the Jacobian `columns` with a step `dx` that changed the mean residual by `dr`
// (see refinement.hpp). Where the module and the friction trade off, the first step's friction
// signature (taken at the baseline) is what is wrong, and the step along it shows by how much. In the
// scaled parameters y_j = s_j dx_j (s_j the column's norm) the columns are c_j / s_j, and the least
// change that predicts `dr` adds miss y_j / |y|^2 to each, with miss = dr - J dx: back in x, c_j gains
// miss s_j y_j / |y|^2.
void BroydenUpdate(std::vector<Vector>* columns, const Vector& dx, const Vector& dr) {
  std::vector<Vector>& c = *columns;
  const std::size_t n = c.size(), keys = dr.size();
  Vector scale(n, 1.0), y(n, 0.0);  // the columns' norms; the step in the scaled parameters
  double yy = 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    const double norm = std::sqrt(Norm2(c[j]));
    if (norm > 0.0) scale[j] = norm;
    y[j] = dx[j] * scale[j];
    yy += y[j] * y[j];
  }
  if (!(yy > 0.0)) return;
  for (std::size_t k = 0; k < keys; ++k) {
    double miss = dr[k];  // what the step did, less what the Jacobian predicted
    for (std::size_t j = 0; j < n; ++j) miss -= c[j][k] * dx[j];
    for (std::size_t j = 0; j < n; ++j) c[j][k] += miss * y[j] * scale[j] / yy;
  }
}

}  // namespace detail

namespace explain {
namespace {

// A nuisance parameter counts as moved from the fit's best run when it differs by more than this
// share of its step.
constexpr double kNuisanceMoved = 0.05;
// A compass step that would cross the range's edge is shortened to this many edge widths inside it,
// where a kept value is not at the edge; shortened below kLeastCompass of its size, it is not taken.
constexpr double kCompassInside = 2.0, kLeastCompass = 0.5;

// A Gauss-Newton step of the refinement, in the parameters x = [u, the nuisance parameters' steps], on
// the ensembles' residuals (on the baseline's sigma).
struct RefinementStep {
  double du = 0.0;  // the module's step in u
  Vector nuisance;  // the nuisance parameters' steps
  double sd = 0.0;  // the step's standard deviation (StepDeviation)
};

// The first step's Jacobian: the secant from the baseline's ensemble mean (the module off, at a distance
// `du` in u) to the fitted model's, with the nuisance parameters' signatures `nuisance` (per step, on
// the baseline's sigma) as their columns; `applied` are the nuisance steps the fitted model was run
// with, taken out of the secant.
std::vector<Vector> FirstJacobian(const EnsembleComparison& m, const std::vector<std::string>& keys,
                                  const std::vector<Vector>& nuisance, const Vector& applied, double du) {
  const Vector rb = Residual(m.before, keys, nullptr);
  const Vector rf = Residual(m.after, keys, nullptr);
  std::vector<Vector> columns = nuisance;
  columns.insert(columns.begin(), Vector(keys.size(), 0.0));
  for (std::size_t k = 0; k < keys.size(); ++k) {
    double d = rf[k] - rb[k];
    for (std::size_t j = 0; j < nuisance.size(); ++j) d -= columns[1 + j][k] * applied[j];
    columns[0][k] = d / du;
  }
  return columns;
}

// The variance of the secant's column per unit of u, per key: the secant over a distance `du` in u.
std::map<std::string, double> SecantNoise(const EnsembleComparison& m, double du) {
  std::map<std::string, double> column_noise;
  for (const auto& [key, v] : m.secant) column_noise[key] = v / (du * du);
  return column_noise;
}

// One Gauss-Newton step min |r + J x|^2 from the model whose mean residual is `r`, J's columns
// `columns` (the module's per unit of u first). The standard deviation is from the mean residual's
// noise (`m`) and the module column's, `column_noise` per key (SecantNoise, or the regression's).
RefinementStep GaussNewtonStep(const EnsembleComparison& m, const std::vector<std::string>& keys, const Vector& r,
                               const std::vector<Vector>& columns,
                               const std::map<std::string, double>& column_noise) {
  const Vector x = LeastSquares(r, columns, false, nullptr);
  Vector left = r;
  for (std::size_t j = 0; j < columns.size(); ++j) {
    for (std::size_t k = 0; k < keys.size(); ++k) left[k] += x[j] * columns[j][k];
  }
  RefinementStep step;
  step.du = x[0];
  step.nuisance.assign(x.begin() + 1, x.end());
  step.sd = StepDeviation(columns, m.noise, column_noise, keys, left, x[0]);
  return step;
}

// The Jacobian fitted through the refinement's ensembles: each key's residual a plane in the
// parameters, r_k(x) = a_k + sum_j J_jk (x_j - x0_j), by least squares over `points` (the parameters
// each ensemble was run with, and its residual) about `x0`. Every key's fit has the same design D (a
// row [1, x_i - x0] per point), so (D'D)^-1 is taken once; `variance` gets its diagonal's parameter
// part, what a point's residual variance becomes in each column's. False when the points do not
// determine the plane (fewer than the parameters and one, or not spanning them).
struct EnsemblePlane {
  Vector intercept;
  std::vector<Vector> columns;
  Vector variance;
};

bool FitEnsemblePlane(const std::vector<std::pair<Vector, Vector>>& points, const Vector& x0,
                     EnsemblePlane* out) {
  const std::size_t n = x0.size() + 1, keys = points.empty() ? 0 : points.front().second.size();
  if (points.size() < n || keys == 0) return false;
  std::vector<Vector> rows;
  for (const auto& [x, residual] : points) {
    Vector d(n, 1.0);
    for (std::size_t j = 0; j + 1 < n; ++j) d[j + 1] = x[j] - x0[j];
    rows.push_back(d);
  }
  // (D'D)^-1; a pivot below 1e-9 of its diagonal's is a direction the points do not span.
  std::vector<Vector> dd(n, Vector(n, 0.0)), g;
  for (std::size_t i = 0; i < n; ++i) {
    for (const Vector& d : rows) {
      for (std::size_t j = 0; j < n; ++j) dd[i][j] += d[i] * d[j];
    }
  }
  if (!InvertSmall(dd, &g, 1e-9)) return false;
  out->intercept.assign(keys, 0.0);
  out->columns.assign(n - 1, Vector(keys, 0.0));
  out->variance.assign(n - 1, 0.0);
  for (std::size_t j = 0; j + 1 < n; ++j) out->variance[j] = g[j + 1][j + 1];
  for (std::size_t i = 0; i < points.size(); ++i) {
    // Point i's weight in each coefficient: (D'D)^-1 d_i.
    Vector w(n, 0.0);
    for (std::size_t b = 0; b < n; ++b) {
      for (std::size_t c = 0; c < n; ++c) w[b] += g[b][c] * rows[i][c];
    }
    const Vector& residual = points[i].second;
    for (std::size_t k = 0; k < keys; ++k) {
      out->intercept[k] += w[0] * residual[k];
      for (std::size_t j = 0; j + 1 < n; ++j) out->columns[j][k] += w[j + 1] * residual[k];
    }
  }
  return true;
}

// What the nuisance parameters alone would leave of the baseline's ensemble mean (their signatures,
// per step on the baseline's sigma, fitted to its mean residual by least squares): their linear
// prediction.
double NuisanceOnEnsemble(const EnsembleComparison& m, const std::vector<std::string>& keys,
                          const std::vector<Vector>& nuisance) {
  const Vector rb = Residual(m.before, keys, nullptr);
  double left = Norm2(rb);
  if (!nuisance.empty()) LeastSquares(rb, nuisance, false, &left);
  return left;
}

// The refinement from the fitted model: its parameters x, its ensemble's residual and the Jacobian,
// each step's try, and the ensembles it has run (what the Jacobian through them is fitted on).
class Refiner {
 public:
  Refiner(ExplainState& s, const ModuleSpace& space, const FitOutcome& fit,
          std::vector<std::vector<Observable>> fitted_runs)
      : s_(s), r_(s.result), space_(space), fit_(fit), module_(s.result.ranked.front().module),
        fitted_runs_(std::move(fitted_runs)) {}

  // Compares the ensembles and refines from `after_change`, the fitted model's.
  void Run(const ModelChange& after_change);
  int packings() const { return static_cast<int>(fitted_runs_.size()); }

 private:
  void Steps(const ModelChange& after_change);
  Vector ParametersOf(const ModelChange& change) const;
  void FirstJacobianAt();
  bool RunStep(RefinementTry& t, Vector x_new);
  bool GaussNewtonTry(const RefinementStep& step, bool may_hold, StepKind kind);
  void Compass();
  bool NuisanceCompass();
  void ThroughEnsembles();
  void IntervalToCompass();
  void IntervalFromEnsembles();
  RefinementTry CompassTry(StepKind kind) const;

  ExplainState& s_;
  ExplainResult& r_;
  const ModuleSpace& space_;
  const FitOutcome& fit_;
  const std::string module_;
  std::vector<std::vector<Observable>> fitted_runs_;
  EnsembleComparison means_;
  Vector x_, residual_;
  std::vector<Vector> jacobian_;
  std::map<std::string, double> module_noise_;  // the module column's variance, per key
  bool by_secant_ = false;
  std::vector<std::pair<Vector, Vector>> around_;  // every ensemble's parameters and residual
  // Whether the last Gauss-Newton step was not run because it would not move the module (within its
  // standard deviation, too near, or beyond the range's edge), and which way it pointed.
  bool stalled_ = false;
  double last_du_ = 0.0;
};

// The refinement's parameters of a run: the module's u and the nuisance parameters' steps.
Vector Refiner::ParametersOf(const ModelChange& change) const {
  Vector v(1 + s_.nuisance.size(), 0.0);
  v[0] = space_.ToU(change.modules.at(module_).at(space_.parameter->name));
  for (std::size_t j = 0; j < s_.nuisance.size(); ++j) {
    const NuisanceParameter& o = s_.options.nuisance[j];
    const auto it = change.settings.find(o.key);
    if (it != change.settings.end()) v[1 + j] = (it->second - o.value) / o.step;
  }
  return v;
}

// The first Jacobian. A module off at zero of a linear parameter: its column is its secant from the
// baseline's ensemble at the fitted model's friction. One whose parameter spans decades is not off at
// a finite u: its column is the regression's slopes through the fit's runs, the nuisance held. The
// nuisance columns are those at the fitted model: scaled by the gain recentring found near it, else
// the baseline's.
void Refiner::FirstJacobianAt() {
  const double secant = x_[0] - space_.u_lo;
  const bool complete = fitted_runs_.size() == s_.base_runs.size();
  by_secant_ = complete && space_.OffAtZero() && secant > 0.0;
  if (by_secant_) {
    jacobian_ = FirstJacobian(means_, s_.keys, s_.nuisance, Vector(x_.begin() + 1, x_.end()), secant);
    module_noise_ = SecantNoise(means_, secant);
  } else if (complete && !space_.OffAtZero() && !fit_.regression_slope.empty()) {
    jacobian_.assign(1 + s_.nuisance.size(), Vector());
    jacobian_[0] = fit_.regression_slope;
    for (std::size_t k = 0; k < s_.keys.size(); ++k) module_noise_[s_.keys[k]] = fit_.regression_noise[k];
  }
  if (!jacobian_.empty()) {
    const std::vector<Vector> local = fit_.ColumnsNear(x_[0], s_.nuisance);
    std::copy(local.begin(), local.end(), jacobian_.begin() + 1);
  }
}

// Runs the model at `x_new` on every packing as try `t`; it becomes the fitted model if its ensemble
// scores lower by more than `t.margin`, and the Jacobian is updated to what the step did (Broyden).
// Returns whether it was kept.
bool Refiner::RunStep(RefinementTry& t, Vector x_new) {
  const std::string& name = space_.parameter->name;
  ModelChange c;
  c.modules[module_][name] = std::stod(Number(t.value));
  std::string label = "refined " + module_ + " " + name + "=" + Number(t.value);
  for (const auto& [k, v] : s_.NuisanceValues(Vector(x_new.begin() + 1, x_new.end()))) {
    c.settings[k] = t.nuisance[k] = std::stod(Number(v));
    label += " " + k + "=" + Number(v);
  }
  const auto runs = s_.MeasureOnPackings(c, label, s_.base_packings, "the refined model", nullptr);
  if (runs.size() != s_.base_packings.size()) {
    t.not_run = NotRun::kRunFailed;
    return false;
  }
  EnsembleComparison at_step = CompareEnsembles(s_.recording_in, s_.recording(), s_.base_runs, runs);
  const Vector residual_new = Residual(at_step.after, s_.keys, nullptr);
  t.ensemble = at_step.after.chi2;
  around_.emplace_back(ParametersOf(c), residual_new);
  // Its profile: the nuisance parameters refitted about where it ran on the Jacobian's columns (their
  // linear prediction), what the step's ensemble would score there.
  if (jacobian_.size() > 1) {
    double left = 0.0;
    const Vector shift =
        LeastSquares(residual_new, std::vector<Vector>(jacobian_.begin() + 1, jacobian_.end()), false, &left);
    t.profiled = left;
    Vector steps(x_new.begin() + 1, x_new.end());
    for (std::size_t j = 0; j < steps.size(); ++j) steps[j] += shift[j];
    t.refitted = s_.NuisanceValues(steps);
  }
  t.kept = *t.ensemble < *r_.ensemble_after - t.margin;
  if (!t.kept) return false;
  r_.refined = true;
  r_.ensemble_after = t.ensemble;
  r_.fitted_value = t.value;
  r_.fitted_nuisance = t.nuisance;
  if (t.kind != StepKind::kNuisanceCompass) {  // that one leaves the module, and its interval, where they were
    r_.fitted_interval = Interval{space_.FromU(std::clamp(x_new[0] - t.sd, space_.u_lo, space_.u_hi)),
                                  space_.FromU(std::clamp(x_new[0] + t.sd, space_.u_lo, space_.u_hi))};
  }
  r_.after = CompareObservables(s_.recording(), runs.front());
  r_.after_label = label;
  r_.fitted_misfits.clear();
  for (const auto& run : runs) r_.fitted_misfits.push_back(CompareObservables(s_.recording(), run).chi2);
  r_.misfit_after_mean = Mean(r_.fitted_misfits);
  fitted_runs_ = runs;
  // The step as run (the values rounded as the labels are), and what it did.
  x_new = ParametersOf(c);
  means_ = std::move(at_step);
  Vector dx(x_.size()), dr(residual_.size());
  for (std::size_t j = 0; j < x_.size(); ++j) dx[j] = x_new[j] - x_[j];
  for (std::size_t k = 0; k < residual_.size(); ++k) dr[k] = residual_new[k] - residual_[k];
  detail::BroydenUpdate(&jacobian_, dx, dr);
  x_ = x_new;
  residual_ = residual_new;
  return true;
}

// One Gauss-Newton step from the fitted model, run unless it would not move the model (then
// `stalled_`). With `may_hold`, a module's step within its own standard deviation is its column's noise
// (the regression's slopes are from single chaotic runs): the module is held, and the nuisance
// parameters' steps, on their measured signatures, are still run when they move by kNuisanceChaos of a
// step. Returns whether it was kept.
bool Refiner::GaussNewtonTry(const RefinementStep& step, bool may_hold, StepKind kind) {
  const bool held = may_hold && std::abs(step.du) < step.sd;
  double nuisance_move = 0.0;
  for (double d : step.nuisance) nuisance_move = std::max(nuisance_move, std::abs(d));
  const double u_new = held ? x_[0] : std::clamp(x_[0] + step.du, space_.u_lo, space_.u_hi);
  RefinementTry t;
  t.kind = kind;
  t.from = space_.FromU(x_[0]);
  t.value = space_.FromU(u_new);
  t.sd = step.sd;
  Vector x_new = x_;
  x_new[0] = u_new;
  for (std::size_t j = 0; j < s_.nuisance.size(); ++j) x_new[1 + j] += step.nuisance[j];
  // A step that ends at the range's edge is not run: a value there is "not explained" whatever its
  // ensemble, and the model stands.
  stalled_ = true;
  if (space_.AtEdge(t.value, s_.options.edge)) {
    t.not_run = NotRun::kAtEdge;
  } else if (held && nuisance_move < kNuisanceChaos) {
    t.not_run = NotRun::kWithinDeviation;
  } else if (!held && std::abs(u_new - x_[0]) < space_.Tolerance()) {
    t.not_run = NotRun::kTooNear;
  } else {
    stalled_ = false;
    RunStep(t, x_new);
  }
  last_du_ = step.du;
  r_.refinement.push_back(t);
  return t.kept;
}

// A compass try from the fitted model, its margin the compass's: `compass_margin` standard deviations
// of two ensemble means' difference there.
RefinementTry Refiner::CompassTry(StepKind kind) const {
  RefinementTry t;
  t.kind = kind;
  t.from = space_.FromU(x_[0]);
  t.difference_sd = EnsembleDifferenceDeviation(means_, s_.keys, residual_);
  t.margin = s_.options.compass_margin * *t.difference_sd;
  return t;
}

// Where the Gauss-Newton step would not move the module, its column cannot say where the ensembles are
// best: the module is stepped by `compass_step` of its value (a factor 1 + compass_step in log) on the
// ensembles themselves, first the way the step pointed, the nuisance parameters where the Jacobian puts
// them for that step. A compass step follows no gradient, and where the ensembles hardly tell its two
// ends apart their chaos alone would move the module: it is kept if its ensemble scores lower by its
// margin. A kept step is followed by another the same way; a first step not kept, by one the other way.
void Refiner::Compass() {
  const ExplainOptions& o = s_.options;
  const double h = space_.parameter->log_scale ? std::log1p(o.compass_step)
                                               : o.compass_step * std::abs(space_.FromU(x_[0]));
  double direction = last_du_ < 0.0 ? -1.0 : 1.0;
  bool turned = false, went = false;
  for (int n = 0; n < o.compass_steps && h > 0.0;) {
    RefinementTry t = CompassTry(StepKind::kCompass);
    // A step that would cross the range's edge is shortened inside it, if it still moves the module by
    // kLeastCompass of a step; otherwise it is not taken, and the compass goes the other way.
    const double width = kCompassInside * o.edge * (space_.u_hi - space_.u_lo);
    const double inside = direction > 0.0 ? space_.u_hi - width : space_.u_lo + width;
    double length = h;
    if (direction * (x_[0] + direction * h - inside) > 0.0) length = direction * (inside - x_[0]);
    const double u_new = x_[0] + direction * length;
    t.value = space_.FromU(u_new);
    t.sd = length;
    const bool beyond = length < kLeastCompass * h || space_.AtEdge(t.value, o.edge);
    if (!beyond) {
      // The nuisance steps that best meet the module's step, on the Jacobian's columns.
      Vector target = residual_;
      for (std::size_t k = 0; k < target.size(); ++k) target[k] += direction * length * jacobian_[0][k];
      const Vector steps =
          LeastSquares(target, std::vector<Vector>(jacobian_.begin() + 1, jacobian_.end()), false, nullptr);
      Vector x_new = x_;
      x_new[0] = u_new;
      for (std::size_t j = 0; j < steps.size(); ++j) x_new[1 + j] += steps[j];
      RunStep(t, x_new);
      r_.refinement.push_back(t);
      ++n;
    }
    if (t.kept) {
      went = true;
      continue;
    }
    if (went || turned || t.not_run == NotRun::kRunFailed) break;
    turned = true;
    direction = -direction;
  }
}

// The compass's friction is where the Jacobian puts it, on the baseline's friction column: where the
// module and the friction trade off along a valley that column does not see, a step along the module
// alone scores no better at either end. So each nuisance parameter is stepped on the ensembles too,
// `compass_nuisance` of its step the way the fitted model's profile moves it (the other way beyond its
// range), kept on the compass's margin. Returns whether every one ran.
bool Refiner::NuisanceCompass() {
  const ExplainOptions& o = s_.options;
  if (!(o.compass_nuisance > 0.0) || s_.nuisance.empty() || jacobian_.size() <= 1) return false;
  const Vector shift =
      LeastSquares(residual_, std::vector<Vector>(jacobian_.begin() + 1, jacobian_.end()), false, nullptr);
  for (std::size_t j = 0; j < s_.nuisance.size(); ++j) {
    const NuisanceParameter& p = o.nuisance[j];
    const double size = o.compass_nuisance;
    const auto inside = [&](double steps) {
      const double v = p.value + steps * p.step;
      return v >= p.lo && v <= p.hi;
    };
    double d = shift[j] < 0.0 ? -1.0 : 1.0;
    if (!inside(x_[1 + j] + d * size)) d = -d;
    if (!inside(x_[1 + j] + d * size)) return false;
    RefinementTry t = CompassTry(StepKind::kNuisanceCompass);
    t.value = t.from;
    t.sd = size;
    Vector x_new = x_;
    x_new[1 + j] += d * size;
    RunStep(t, x_new);
    const bool ran = t.ensemble.has_value();
    r_.refinement.push_back(t);
    if (!ran) return false;
  }
  return true;
}

// Gauss-Newton on the Jacobian fitted through every ensemble of the refinement (about the fitted
// model), which carries the friction's response with the module on; held where the module's step is
// within its standard deviation (the plane's column from the ensembles' chaos). A kept step is followed
// by another through them all, the new one among them, up to `refinement_steps`.
void Refiner::ThroughEnsembles() {
  EnsemblePlane plane;
  for (int n = 0; n < s_.options.refinement_steps && FitEnsemblePlane(around_, x_, &plane); ++n) {
    std::map<std::string, double> noise;  // the plane's module column's variance, per key
    for (std::size_t k = 0; k < s_.keys.size(); ++k) {
      const auto it = means_.chaos.find(s_.keys[k]);
      noise[s_.keys[k]] = it != means_.chaos.end() ? it->second * plane.variance[0] : 0.0;
    }
    const RefinementStep step = GaussNewtonStep(means_, s_.keys, plane.intercept, plane.columns, noise);
    jacobian_ = plane.columns;  // a step kept updates it (Broyden) from there
    if (!GaussNewtonTry(step, true, StepKind::kThroughEnsembles)) break;
  }
}

// A compass step not kept whose ensemble scores within its margin of the fitted model's is as good as
// the fitted value, as far as the ensembles can tell: the interval reaches it. This and the kept
// steps' own intervals stand only where IntervalFromEnsembles cannot make one.
void Refiner::IntervalToCompass() {
  for (const RefinementTry& t : r_.refinement) {
    if (t.kind != StepKind::kCompass || t.kept || !t.ensemble) continue;
    if (*t.ensemble > *r_.ensemble_after + t.margin) continue;
    const std::optional<Interval> was = r_.fitted_interval;
    r_.fitted_interval = Interval{was ? std::min(was->lo, t.value) : std::min(t.value, r_.fitted_value),
                                  was ? std::max(was->hi, t.value) : std::max(t.value, r_.fitted_value)};
  }
}

// Each key's packing deviations rescaled to its name's mean variance, the correlations between keys
// kept: the sigma the residuals are weighted by is from the same few packings, so a key whose packings
// happened to agree weighs more and its own sample variance would understate it.
void PoolByName(std::vector<std::vector<Vector>>* ensembles, const std::vector<std::string>& names,
                const Vector& to_raw) {
  const std::size_t n = names.size();
  Vector raw(n, 0.0);
  double count = 0.0;
  for (const auto& e : *ensembles) {
    if (e.size() < 2) continue;
    count += 1.0;
    for (const Vector& d : e) {
      const double dof = static_cast<double>(e.size() - 1);
      for (std::size_t k = 0; k < n; ++k) raw[k] += d[k] * d[k] * to_raw[k] / dof;
    }
  }
  if (!(count > 0.0)) return;
  std::map<std::string, std::pair<double, int>> by_name;
  for (std::size_t k = 0; k < n; ++k) {
    raw[k] /= count;
    by_name[names[k]].first += raw[k];
    by_name[names[k]].second += 1;
  }
  for (auto& e : *ensembles) {
    for (Vector& d : e) {
      for (std::size_t k = 0; k < n; ++k) {
        const auto& [sum, keys] = by_name.at(names[k]);
        if (raw[k] > 0.0) d[k] *= std::sqrt(sum / keys / raw[k]);
      }
    }
  }
}

// The interval from the ensembles the refinement ended with (interval.hpp): the recording's packing
// and the ensemble mean's from the pooled scatter of both ensembles' packings, the measurement's own,
// the nuisance parameters fitted alongside, and the linear step still left. It replaces the steps'
// own, which knew only the last step's noise.
void Refiner::IntervalFromEnsembles() {
  if (jacobian_.empty() || fitted_runs_.size() < 2) return;
  for (const Vector& c : jacobian_) {
    if (c.size() != s_.keys.size()) return;
  }
  std::map<std::string, std::pair<double, std::string>> of_key;  // the measurement's sigma, the name
  for (std::size_t i = 0; i < s_.recording_in.size(); ++i) {
    of_key[Key(s_.recording_in[i])] = {s_.recording_in[i].sigma, s_.recording_in[i].name};
  }
  CovarianceInputs in;
  in.columns = jacobian_;
  in.residual = residual_;
  in.measurement.assign(s_.keys.size(), 0.0);
  std::vector<std::string> names(s_.keys.size());
  Vector to_raw(s_.keys.size(), 0.0);  // from sqrt(w) z's variance to the observable's own
  std::map<std::string, std::size_t> index;
  for (std::size_t k = 0; k < s_.keys.size(); ++k) index[s_.keys[k]] = k;
  for (const MisfitTerm& t : means_.after.terms) {
    const auto at = index.find(Key(t.recording));
    const auto of = of_key.find(Key(t.recording));
    if (at == index.end() || of == of_key.end() || !(t.recording.sigma > 0.0)) continue;
    const double ratio = of->second.first / t.recording.sigma;
    in.measurement[at->second] = t.weight * ratio * ratio;
    names[at->second] = of->second.second;
    to_raw[at->second] = t.recording.sigma * t.recording.sigma / t.weight;
  }
  std::vector<Vector> fitted;
  for (const auto& run : fitted_runs_) {
    fitted.push_back(Residual(CompareObservables(s_.recording(), run), s_.keys, &residual_));
  }
  in.deviations = {AboutTheirMean(fitted), AboutTheirMean(s_.base_residuals)};
  PoolByName(&in.deviations, names, to_raw);
  in.packings = static_cast<int>(fitted_runs_.size());
  const Covariance c = EstimateCovariance(in);
  if (!c.ok) return;
  const double excess = r_.ensemble_after && r_.chaos_floor && *r_.chaos_floor > 0.0
                            ? std::max(*r_.ensemble_after / *r_.chaos_floor, 1.0)
                            : 1.0;
  const IntervalWidth w = WidthAt(c, kIntervalLevel, excess);
  const double u = x_[0];
  r_.fitted_interval = Interval{space_.FromU(std::clamp(u - w.half_width, space_.u_lo, space_.u_hi)),
                                space_.FromU(std::clamp(u + w.half_width, space_.u_lo, space_.u_hi))};
  IntervalBasis b;
  b.sd = w.sd;
  const double variance = w.sd * w.sd / excess;  // before the excess
  b.packing_share = variance > 0.0 ? c.estimated[0][0] / variance : 0.0;
  b.remaining = c.remaining[0];
  b.dof = w.dof;
  b.widening = w.widening;
  b.excess = excess;
  r_.interval_basis = b;
  r_.trade_offs.clear();
  const double du_dvalue = space_.parameter->log_scale ? 1.0 / r_.fitted_value : 1.0;
  for (std::size_t j = 0; j < s_.nuisance.size(); ++j) {
    const NuisanceParameter& o = s_.options.nuisance[j];
    r_.trade_offs.push_back(TradeOffWith(c, 1 + j, o.key, du_dvalue, o.step, jacobian_, names));
  }
}

void Refiner::Run(const ModelChange& after_change) {
  Steps(after_change);
  IntervalFromEnsembles();
}

void Refiner::Steps(const ModelChange& after_change) {
  means_ = CompareEnsembles(s_.recording_in, s_.recording(), s_.base_runs, fitted_runs_);
  r_.ensemble_before = means_.before.chi2;
  r_.ensemble_after = means_.after.chi2;
  r_.unrefined_ensemble = r_.ensemble_after;
  r_.nuisance_ensemble = NuisanceOnEnsemble(means_, s_.keys, s_.nuisance);
  // The baseline's alone: computed once, not again with each refinement step's ensembles.
  r_.chaos_floor =
      detail::ChaosFloor(s_.recording_in, s_.recording(), means_.before, static_cast<int>(s_.base_runs.size()));
  x_ = ParametersOf(after_change);
  residual_ = Residual(means_.after, s_.keys, nullptr);
  FirstJacobianAt();
  around_ = {{x_, residual_}};
  for (int n = 0; !jacobian_.empty() && n < s_.options.refinement_steps; ++n) {
    const RefinementStep step = GaussNewtonStep(means_, s_.keys, residual_, jacobian_, module_noise_);
    if (!GaussNewtonTry(step, !by_secant_, StepKind::kGaussNewton)) break;
  }
  if (!stalled_ || s_.options.compass_steps <= 0) return;
  Compass();
  if (NuisanceCompass()) ThroughEnsembles();
  IntervalToCompass();
}

}  // namespace

ModelChange RunFittedModel(ExplainState& s, const ModuleSpace& space, const FitOutcome& fit) {
  ExplainResult& r = s.result;
  const FitRun& fitted = fit.best();
  const std::string& module = r.ranked.front().module;
  const ModuleParameter& p = *space.parameter;
  r.fitted_module = module;
  r.fitted_parameter = p.name;
  r.fitted_value = space.FromU(fit.u_fit);
  r.fitted_nuisance = s.NuisanceValues(fit.fitted_steps);
  // The fitted model's misfit is "after"; when neither the module nor the nuisance parameters move from
  // the fit's best run, that run is it.
  r.after = fitted.misfit;
  r.after_label = fitted.label;
  bool moved = std::abs(fit.u_fit - fitted.u) >= space.Tolerance();
  const std::map<std::string, double> fitted_run_nuisance = s.NuisanceValues(fitted.applied);
  for (const NuisanceParameter& o : s.options.nuisance) {
    moved = moved || std::abs(r.fitted_nuisance.at(o.key) - fitted_run_nuisance.at(o.key)) > kNuisanceMoved * std::abs(o.step);
  }
  ModelChange after_change = fitted.change;
  if (moved) {
    ModelChange c;
    c.modules[module][p.name] = r.fitted_value;
    for (const auto& [k, v] : r.fitted_nuisance) c.settings[k] = v;
    std::string label = "fitted " + module + " " + p.name + "=" + Number(r.fitted_value);
    for (const auto& [k, v] : r.fitted_nuisance) label += " " + k + "=" + Number(v);
    try {
      r.after = CompareObservables(s.recording(), s.MeasureOne(c, label));
      r.after_label = label;
      after_change = c;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "explain: the fitted model (%s) failed to run (%s); the fit's best run stands\n",
                   label.c_str(), e.what());
      r.fitted_value = space.FromU(fitted.u);
    }
    ++r.measurements;
  }
  if (r.after_label == fitted.label) r.fitted_nuisance = fitted_run_nuisance;
  return after_change;
}

int RefineOnEnsembles(ExplainState& s, const ModuleSpace& space, const FitOutcome& fit,
                      const ModelChange& after_change) {
  ExplainResult& r = s.result;
  // The fitted model on the baseline's other packings too, so that before and after are both means over
  // the same packings: a single run's misfit near the recording is chaotic far beyond the baseline's
  // scatter, and the fit's best run is the least of several such draws.
  r.fitted_misfits = {r.after.chi2};
  std::vector<std::vector<Observable>> fitted_runs = {Simulated(r.after)};
  const std::vector<int> others(s.base_packings.begin() + 1, s.base_packings.end());
  for (auto& run : s.MeasureOnPackings(after_change, r.after_label, others, "the fitted model", nullptr)) {
    r.fitted_misfits.push_back(CompareObservables(s.recording(), run).chi2);
    fitted_runs.push_back(std::move(run));
  }
  r.misfit_before_mean = Mean(r.baseline_misfits);
  r.misfit_after_mean = Mean(r.fitted_misfits);
  if (fitted_runs.size() <= 1) return static_cast<int>(fitted_runs.size());
  Refiner refiner(s, space, fit, std::move(fitted_runs));
  refiner.Run(after_change);
  return refiner.packings();
}

void RejudgeOnFittedScatter(ExplainState& s, const ModuleSpace& space, const FitOutcome& fit) {
  ExplainResult& r = s.result;
  r.fitted_scatter = StandardDeviation(r.fitted_misfits);
  if (!(r.fitted_scatter > r.misfit_scatter)) return;
  r.poorly_determined = r.before.chi2 - fit.best().profiled < kPoorlyDetermined * r.fitted_scatter;
  if (r.poorly_determined && r.fitted_interval && fit.interval_curvature > 0.0) {
    const double band = std::sqrt(r.fitted_scatter / fit.interval_curvature);
    const double centre = r.refined ? space.ToU(r.fitted_value) : fit.interval_u;
    r.fitted_interval->lo = std::min(r.fitted_interval->lo, space.FromU(std::clamp(centre - band, space.u_lo, space.u_hi)));
    r.fitted_interval->hi = std::max(r.fitted_interval->hi, space.FromU(std::clamp(centre + band, space.u_lo, space.u_hi)));
  }
}

}  // namespace explain
}  // namespace dem
