#include "explain/fit.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "explain/format.hpp"
#include "explain/misfit.hpp"

namespace dem::explain {
namespace {

// The first step goes at least this share of the range from the probe: a run next to the probe would
// tell the chaos, not the slope.
constexpr double kFirstStep = 0.05;
// A secant step goes at most this many times the two points' distance beyond the best.
constexpr double kSecantReach = 2.0;
// A parabola step beyond the best point at an end: at least half the spacing to its neighbour (so that
// the next parabola brackets it), at most twice.
constexpr double kLeastBeyond = 0.5, kMostBeyond = 2.0;
// A bracketing step goes this share of the distance to the best point's neighbour, to its other side.
constexpr double kBracketingStep = 0.5;
// The friction's gain a point measured again shows is kept within these (a single pair's difference
// carries two runs' chaos, so only the gain is taken from it, not a new pattern).
constexpr double kLeastGain = 0.25, kMostGain = 4.0;
// The regression's estimate is kept within this share of its runs' span beyond them: a line through
// chaotic runs extrapolates poorly.
constexpr double kRegressionReach = 0.5;

bool ByProfile(const FitRun& x, const FitRun& y) { return x.profiled < y.profiled; }
bool ByU(const FitRun& x, const FitRun& y) { return x.u < y.u; }

// The fit of one module: its points, and the steps that choose the next.
class ModuleFitter {
 public:
  ModuleFitter(ExplainState& s, const ModuleSpace& space)
      : s_(s), best_(s.result.ranked.front()), space_(space), tolerance_(space.Tolerance()) {}

  FitOutcome Run();

 private:
  FitRun Profile(double u, const Vector& z, const Vector& applied, const std::vector<Vector>& columns) const;
  FitPoint PathPoint(const FitRun& q, FitRole role) const;
  void Start();
  Vector PredictedSteps(double u) const;
  bool MeasureAt(double u, const Vector& steps, const std::vector<Vector>& columns, FitRole role, FitRun* out);
  std::vector<Vector> ColumnsNear(double u) const { return outcome_.ColumnsNear(u, s_.nuisance); }
  void Evaluate(double u);
  double OffCentre(const FitRun& q) const;
  std::vector<FitRun> Ordered(std::size_t* best_index) const;
  bool BracketedVertex(const std::vector<FitRun>& q, std::size_t b, double* u, double* curvature = nullptr) const;
  double NextPoint() const;
  double FirstStep() const;
  bool Near(double u) const;
  bool BracketingStep(double* u) const;
  bool RecentreOne();
  std::vector<Vector> GainScaled(const FitRun& first, const FitRun& again) const;
  void Estimate();
  std::vector<Vector> BaselineDeviations() const;

  ExplainState& s_;
  const Attribution& best_;
  const ModuleSpace& space_;
  const double tolerance_;
  FitOutcome outcome_;
  std::vector<FitRun>& points_ = outcome_.points;
};

// A point measured at u with the nuisance parameters moved by `applied`: what is left of the residual
// is profiled out linearly about them.
FitRun ModuleFitter::Profile(double u, const Vector& z, const Vector& applied,
                             const std::vector<Vector>& columns) const {
  FitRun q{u, z, 0.0, {}, applied, {}, {}, {}, columns};
  q.steps = LeastSquares(z, columns, false, &q.profiled);
  for (std::size_t j = 0; j < q.steps.size(); ++j) q.steps[j] += applied[j];
  return q;
}

FitPoint ModuleFitter::PathPoint(const FitRun& q, FitRole role) const {
  return FitPoint{space_.FromU(q.u), q.misfit.chi2, q.profiled, q.change.settings, s_.NuisanceValues(q.steps), role};
}

// The fit starts from the probe, and from the baseline for a module off at the bottom of its range.
void ModuleFitter::Start() {
  const Probe& probe = s_.probes.at(best_.module);
  points_.push_back(Profile(space_.ToU(best_.probe), probe.z, probe.applied, s_.nuisance));
  points_.back().misfit = probe.misfit;
  points_.back().label = s_.probe_runs.at(best_.module).label;
  points_.back().change = s_.probe_runs.at(best_.module).change;
  if (space_.OffAtZero()) {
    points_.push_back(Profile(0.0, s_.base, Vector(s_.nuisance.size(), 0.0), s_.nuisance));
    points_.back().misfit = s_.result.before;
    points_.back().label = "baseline";
  }
  for (const FitRun& q : points_) {
    s_.result.fit_path.push_back(PathPoint(q, q.label == "baseline" ? FitRole::kBaseline : FitRole::kProbe));
  }
}

// The nuisance steps a run at u is made with: the fitted steps of the points so far, interpolated in u
// (or extrapolated from the nearest two, at most by their distance), kept in their ranges. A module
// that trades off strongly against the friction is then measured near its friction, and the linear
// profile only corrects what is left.
Vector ModuleFitter::PredictedSteps(double u) const {
  std::vector<const FitRun*> q;
  for (const FitRun& x : points_) q.push_back(&x);
  std::sort(q.begin(), q.end(),
            [u](const FitRun* a, const FitRun* b) { return std::abs(a->u - u) < std::abs(b->u - u); });
  Vector s = q.front()->steps;
  if (q.size() > 1 && q[1]->u != q[0]->u) {
    const double a = q[0]->u, b = q[1]->u;
    const double t = std::clamp((u - a) / (b - a), -1.0, 2.0);
    for (std::size_t j = 0; j < s.size(); ++j) s[j] = q[0]->steps[j] + t * (q[1]->steps[j] - q[0]->steps[j]);
  }
  s = s_.InRange(s);
  for (double& x : s) x = std::abs(x) < kNuisanceChaos ? 0.0 : x;
  return s;
}

// The model measured at u with the nuisance parameters moved by `steps`: the point (false when the run
// failed, which is said). Every run, failed or not, joins the fit's path as `role`.
bool ModuleFitter::MeasureAt(double u, const Vector& steps, const std::vector<Vector>& columns, FitRole role,
                             FitRun* out) {
  const ModuleParameter& p = *space_.parameter;
  const double v = space_.FromU(u);
  ModelChange c;
  c.modules[best_.module][p.name] = v;
  std::string label = "fit " + best_.module + " " + p.name + "=" + Number(v);
  const Vector applied = s_.WithNuisance(steps, &c, &label);
  bool ran = false;
  FitPoint f;  // a failed run's: an infinite misfit
  f.value = v;
  f.chi2 = f.profiled = std::numeric_limits<double>::infinity();
  f.run_with = c.settings;
  f.role = role;
  try {
    const Misfit m = CompareObservables(s_.recording(), s_.MeasureOne(c, label));
    *out = Profile(u, Residual(m, s_.keys, &s_.base), applied, columns);
    out->misfit = m;
    out->label = label;
    out->change = c;
    f = PathPoint(*out, role);
    ran = true;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "explain: the fit's run at %s = %s failed (%s)\n", p.name.c_str(), Number(v).c_str(), e.what());
  }
  ++s_.result.measurements;
  s_.result.fit_path.push_back(f);
  return ran;
}

void ModuleFitter::Evaluate(double u) {
  FitRun q;
  if (MeasureAt(u, PredictedSteps(u), ColumnsNear(u), FitRole::kFit, &q)) points_.push_back(std::move(q));
}

// How far (in steps) a point's profile moves the nuisance parameters from where it was run.
double ModuleFitter::OffCentre(const FitRun& q) const {
  const Vector steps = s_.InRange(q.steps);
  double off = 0.0;
  for (std::size_t j = 0; j < steps.size(); ++j) off = std::max(off, std::abs(steps[j] - q.applied[j]));
  return off;
}

// The points in order of u, and where the best (by the profiled misfit) is among them.
std::vector<FitRun> ModuleFitter::Ordered(std::size_t* best_index) const {
  std::vector<FitRun> q = points_;
  std::sort(q.begin(), q.end(), ByU);
  *best_index = static_cast<std::size_t>(std::min_element(q.begin(), q.end(), ByProfile) - q.begin());
  return q;
}

// The vertex of the parabola through the best point and its neighbours, when they bracket it and it
// opens upwards, kept between them (and the parabola's curvature).
bool ModuleFitter::BracketedVertex(const std::vector<FitRun>& q, std::size_t b, double* u, double* curvature) const {
  if (b == 0 || b + 1 >= q.size() || !Vertex(q[b - 1], q[b], q[b + 1], u, curvature)) return false;
  *u = std::clamp(*u, q[b - 1].u, q[b + 1].u);
  return true;
}

// The next value to measure. With two points, a secant step on the residual vectors (the nuisance
// parameters refitted). With three or more, the profiled misfit's parabola through the best point and
// its neighbours: its vertex when the best is bracketed; when the best is at an end, a step beyond it
// to the vertex if the parabola opens upwards, else of the spacing. A single run's misfit carries the
// model's chaos, which differences between close runs magnify: the parabola through measured misfits
// is steadier than the secant on residual vectors once there are three.
double ModuleFitter::NextPoint() const {
  std::size_t b = 0;
  const std::vector<FitRun> q = Ordered(&b);
  if (q.size() == 2) {
    const FitRun& best_point = q[b];
    const FitRun& other = q[1 - b];
    Vector d(s_.keys.size());
    for (std::size_t i = 0; i < s_.keys.size(); ++i) d[i] = other.z[i] - best_point.z[i];
    std::vector<Vector> columns = {d};
    columns.insert(columns.end(), s_.nuisance.begin(), s_.nuisance.end());
    const Vector x = LeastSquares(best_point.z, columns, false, nullptr);
    return best_point.u + std::clamp(x[0], -kSecantReach, kSecantReach) * (other.u - best_point.u);
  }
  double u = q[b].u;
  if (b > 0 && b + 1 < q.size()) {
    if (BracketedVertex(q, b, &u)) return u;
    // Not convex: the middle of the wider side.
    return q[b].u - q[b - 1].u > q[b + 1].u - q[b].u ? 0.5 * (q[b - 1].u + q[b].u) : 0.5 * (q[b].u + q[b + 1].u);
  }
  const bool left = b == 0;
  const FitRun& n1 = left ? q[1] : q[q.size() - 2];
  const FitRun& n2 = left ? q[2] : q[q.size() - 3];
  const double spacing = std::abs(n1.u - q[b].u);
  const double outward = left ? -1.0 : 1.0;
  if (Vertex(left ? q[b] : n2, n1, left ? n2 : q[b], &u)) {
    const double beyond = (u - q[b].u) * outward;
    return q[b].u + outward * std::clamp(beyond, kLeastBeyond * spacing, kMostBeyond * spacing);
  }
  return q[b].u + outward * spacing;
}

// The first step: towards the probe's estimate (or the module's strong end), at least kFirstStep of
// the range from the probe.
double ModuleFitter::FirstStep() const {
  double next = std::clamp(space_.ToU(best_.estimate), space_.u_lo, space_.u_hi);
  const double u_probe = space_.ToU(best_.probe), least = kFirstStep * (space_.u_hi - space_.u_lo);
  const double toward = next != u_probe ? (next > u_probe ? 1.0 : -1.0) : (space_.parameter->grows > 0 ? 1.0 : -1.0);
  if (std::abs(next - u_probe) < least) next = std::clamp(u_probe + toward * least, space_.u_lo, space_.u_hi);
  return next;
}

bool ModuleFitter::Near(double u) const {
  bool n = false;
  for (const FitRun& q : points_) n = n || std::abs(q.u - u) < tolerance_;
  return n;
}

// A step to the side of the best point that no run has seen yet: the fit has converged only when the
// best point is bracketed.
bool ModuleFitter::BracketingStep(double* u) const {
  std::size_t b = 0;
  const std::vector<FitRun> q = Ordered(&b);
  if (q.size() < 2 || (b > 0 && b + 1 < q.size())) return false;
  const double neighbour = b == 0 ? q[1].u : q[q.size() - 2].u;
  *u = std::clamp(q[b].u + kBracketingStep * (q[b].u - neighbour), space_.u_lo, space_.u_hi);
  return !Near(*u);
}

// The nuisance signatures scaled by the gain two runs at one u show: the least-squares ratio of what
// the step between them did to what the signature predicted.
std::vector<Vector> ModuleFitter::GainScaled(const FitRun& first, const FitRun& again) const {
  std::vector<Vector> scaled = first.columns;
  std::vector<Vector> moved;
  std::vector<std::size_t> which;
  Vector dr(s_.keys.size());
  for (std::size_t k = 0; k < s_.keys.size(); ++k) dr[k] = again.z[k] - first.z[k];
  for (std::size_t j = 0; j < scaled.size(); ++j) {
    const double dx = again.applied[j] - first.applied[j];
    if (dx == 0.0) continue;
    Vector c = scaled[j];
    for (double& x : c) x *= dx;
    moved.push_back(c);
    which.push_back(j);
  }
  const Vector gain = LeastSquares(dr, moved, false, nullptr);
  for (std::size_t i = 0; i < which.size(); ++i) {
    const double g = std::clamp(-gain[i], kLeastGain, kMostGain);
    for (double& x : scaled[which[i]]) x *= g;
    const double total = std::sqrt(Norm2(scaled[which[i]]) / Norm2(s_.nuisance[which[i]]));
    std::fprintf(stderr, "explain: at %s = %s, %s counts %s times as much as at the model's parameters\n",
                 space_.parameter->name.c_str(), Number(space_.FromU(first.u)).c_str(),
                 s_.options.nuisance[which[i]].key.c_str(), Number(total).c_str());
  }
  return scaled;
}

// Recentring: the profile is linear about the model's parameters, where the friction's signature was
// measured, and with the module on the friction may count for more or less. Of the best point and its
// neighbours, the one with the module on that is farthest off, beyond `recentre` of a step, is measured
// again where its profile puts the nuisance parameters (each point once; never the baseline, whose
// profile is about where the signature was measured). Both runs are profiled on the signatures scaled
// by the gain they show, and the one nearer where its profile puts the friction stands for that u.
bool ModuleFitter::RecentreOne() {
  if (s_.nuisance.empty()) return false;
  std::size_t b = 0;
  const std::vector<FitRun> q = Ordered(&b);
  const FitRun* worst = nullptr;
  double worst_off = s_.options.recentre;
  std::vector<double>& recentred = outcome_.recentred;
  for (std::size_t i = b > 0 ? b - 1 : 0; i <= std::min(b + 1, q.size() - 1); ++i) {
    if (q[i].label == "baseline" || std::find(recentred.begin(), recentred.end(), q[i].u) != recentred.end())
      continue;
    const double off = OffCentre(q[i]);
    if (off > worst_off) {
      worst_off = off;
      worst = &q[i];
    }
  }
  if (!worst) return false;
  const FitRun first = *worst;
  recentred.push_back(first.u);
  std::fprintf(stderr,
               "explain: the fit's point at %s = %s is %s steps from where its profile puts the ordinary parameters: "
               "measured again there\n",
               space_.parameter->name.c_str(), Number(space_.FromU(first.u)).c_str(), Number(worst_off).c_str());
  FitRun again;
  if (!MeasureAt(first.u, first.steps, first.columns, FitRole::kAgain, &again)) return true;  // the first stands
  const std::vector<Vector> scaled = GainScaled(first, again);
  FitRun a = Profile(first.u, first.z, first.applied, scaled);
  FitRun c = Profile(first.u, again.z, again.applied, scaled);
  a.misfit = first.misfit, a.label = first.label, a.change = first.change;
  c.misfit = again.misfit, c.label = again.label, c.change = again.change;
  FitRun& stands = OffCentre(a) < OffCentre(c) ? a : c;
  s_.result.fit_path.back().profiled = c.profiled;
  s_.result.fit_path.back().refitted = s_.NuisanceValues(c.steps);
  for (FitRun& x : points_) {
    if (x.u == first.u) x = stands;
  }
  return true;
}

FitOutcome ModuleFitter::Run() {
  Start();
  double next = FirstStep();
  for (int k = 0; k < s_.options.fit_evaluations; ++k) {
    if (RecentreOne()) {
      if (points_.size() >= 2) next = std::clamp(NextPoint(), space_.u_lo, space_.u_hi);
      continue;
    }
    if (Near(next) && !BracketingStep(&next)) break;
    Evaluate(next);
    if (points_.size() < 2) break;
    next = std::clamp(NextPoint(), space_.u_lo, space_.u_hi);
  }
  Estimate();
  return std::move(outcome_);
}

// Each baseline packing's residual about their mean: how the recording's packing and the model's move
// the misfit's minimum.
std::vector<Vector> ModuleFitter::BaselineDeviations() const { return AboutTheirMean(s_.base_residuals); }

// The estimate: the regression's on the fit's runs (EstimateByRegression) when they allow one, kept
// within kRegressionReach of their span beyond them; else the vertex of the profiled misfit's parabola
// through the best point and its neighbours when they bracket it (it averages the runs' chaos); else
// the best point. Its interval is one standard deviation either side, and at least, when the value is
// poorly determined, the values whose misfit on the parabola lies within a single run's scatter of the
// minimum.
void ModuleFitter::Estimate() {
  ExplainResult& r = s_.result;
  std::sort(points_.begin(), points_.end(), ByProfile);
  const FitRun& fitted = points_.front();
  outcome_.u_fit = fitted.u;
  r.poorly_determined = r.before.chi2 - fitted.profiled < kPoorlyDetermined * r.misfit_scatter;
  outcome_.fitted_steps = fitted.steps;
  std::size_t b = 0;
  const std::vector<FitRun> q = Ordered(&b);
  double u = 0.0, curvature = 0.0;
  const bool bracketed = BracketedVertex(q, b, &u, &curvature);
  if (bracketed) outcome_.u_fit = u;
  outcome_.interval_u = u;
  outcome_.interval_curvature = curvature;
  const std::vector<Vector> deviations = BaselineDeviations();
  const auto interval = [&](double centre, double sd) {
    r.fitted_interval = Interval{space_.FromU(std::clamp(centre - sd, space_.u_lo, space_.u_hi)),
                                 space_.FromU(std::clamp(centre + sd, space_.u_lo, space_.u_hi))};
  };
  if (bracketed) r.vertex_value = space_.FromU(u);
  if (bracketed && s_.base_runs.size() > 1) {
    // J's direction from the module's signature at its probe, against the baseline on the same packing:
    // the difference of the fit's neighbouring runs is mostly their chaos.
    Vector signature(s_.keys.size());
    const Vector& probe = s_.probes.at(best_.module).z;
    for (std::size_t k = 0; k < s_.keys.size(); ++k) signature[k] = probe[k] - s_.base[k];
    const Vector j = WithoutNuisance(signature, s_.nuisance);
    const double band = r.poorly_determined ? std::sqrt(r.misfit_scatter / curvature) : 0.0;
    const double sd = VertexDeviation(q, b, curvature, j, deviations);
    if (std::isfinite(sd)) interval(u, std::max(sd, band));
  }
  const RegressionEstimate g = s_.options.regression_runs >= 3
                                   ? EstimateByRegression(q, b, q[b].columns, deviations,
                                                          static_cast<std::size_t>(s_.options.regression_runs))
                                   : RegressionEstimate{};
  if (!g.ok) return;
  outcome_.regression_slope = g.slope;
  outcome_.regression_noise = g.slope_noise;
  const double reach = kRegressionReach * (g.hi - g.lo);
  outcome_.u_fit = std::clamp(g.u, std::max(space_.u_lo, g.lo - reach), std::min(space_.u_hi, g.hi + reach));
  outcome_.fitted_steps = g.steps;
  r.estimate_runs = static_cast<int>(g.runs);
  outcome_.interval_u = outcome_.u_fit;
  if (std::isfinite(g.sd)) {
    const double band = r.poorly_determined && outcome_.interval_curvature > 0.0
                            ? std::sqrt(r.misfit_scatter / outcome_.interval_curvature)
                            : 0.0;
    interval(outcome_.u_fit, std::max(g.sd, band));
  }
}

}  // namespace

std::vector<Vector> FitOutcome::ColumnsNear(double u, const std::vector<Vector>& nuisance) const {
  const FitRun* nearest = nullptr;
  for (const FitRun& x : points) {
    if (std::find(recentred.begin(), recentred.end(), x.u) == recentred.end()) continue;
    if (!nearest || std::abs(x.u - u) < std::abs(nearest->u - u)) nearest = &x;
  }
  return nearest ? nearest->columns : nuisance;
}

FitOutcome FitModule(ExplainState& s, const ModuleSpace& space) { return ModuleFitter(s, space).Run(); }

}  // namespace dem::explain
