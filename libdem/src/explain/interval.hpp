// The fitted value's interval at a stated level, from the ensembles the refinement ended with: the
// least-squares estimate's covariance with the nuisance parameters fitted alongside, the recording's
// packing and the model's ensemble from their scatter, a Student-t widening for the few packings that
// scatter is estimated from, the linear step still left to the ensembles' best, and the misfit left
// above the chaos floor. Also the trade-off between the module and each nuisance parameter, and the
// observables that tell them apart.
#pragma once

#include <string>
#include <vector>

#include "dem/explain.hpp"
#include "explain/linear.hpp"

namespace dem::explain {

// The normal distribution's quantile at probability p (0 < p < 1).
double NormalQuantile(double p);

// Student's t quantile at probability p with `dof` degrees of freedom: exact at 1 and 2, linear in
// 1 / dof between (and 1 below it); above 2, Cornish-Fisher to 1/dof^3, within 0.5 % of the exact for
// p <= 0.9, which the interval's level needs (at p = 0.977 and 3 degrees of freedom, about 1 % short).
double StudentQuantile(double p, double dof);

// What the covariance is made of, in the parameters x = [u, the nuisance parameters' steps], on the
// residuals of the ensemble means (sqrt(w) z on the baseline's sigma).
struct CovarianceInputs {
  std::vector<Vector> columns;  // the Jacobian: the module's per unit of u, then the nuisance's per step
  Vector residual;              // the fitted model's ensemble mean's
  Vector measurement;           // the recording's measurement variance per key
  // Per ensemble (the fitted model's, the baseline's), each packing's residual about the ensemble's
  // mean. The ensembles are run on the same packings, so their scatters are nearly one: they are
  // averaged, with the degrees of freedom of one.
  std::vector<std::vector<Vector>> deviations;
  int packings = 1;  // K: the fitted model's ensemble size
};

struct Covariance {
  bool ok = false;
  std::vector<Vector> known;      // from the measurement (known variance)
  std::vector<Vector> estimated;  // from the packings' scatter (estimated with `dof` degrees of freedom)
  double dof = 0.0;
  Vector remaining;  // the linear step from the fitted model to the ensembles' least squares

  double Total(std::size_t i, std::size_t j) const { return known[i][j] + estimated[i][j]; }
};

// The least-squares estimate's covariance, to first order: G J' C J G with G = (J'J)^-1 and C the
// residual's covariance, diag(measurement) + (1 + 1/K) S, S the packings' covariance (the recording's
// specimen is one packing, the ensemble mean K of them).
Covariance EstimateCovariance(const CovarianceInputs& in);

// The interval's half-width in u at `level` and its parts. `excess` (at least 1) scales the variance:
// the fitted model's misfit over what the recording's own physics would score (Birge's ratio), where
// a mismatch beyond the noise is left that the covariance does not know.
struct IntervalWidth {
  double sd = 0.0;          // sqrt(the module's variance + the remaining step^2)
  double dof = 0.0;         // Satterthwaite's effective degrees of freedom
  double widening = 1.0;    // t quantile at (1 + level) / 2 over the normal's
  double half_width = 0.0;  // the normal quantile x widening x sd
};
IntervalWidth WidthAt(const Covariance& c, double level, double excess = 1.0);

// The trade-off with nuisance parameter j (in the parameters' own units: `du_dvalue` per unit of the
// module's value, `step` the nuisance's step).
FitTradeOff TradeOffWith(const Covariance& c, std::size_t j, const std::string& key, double du_dvalue,
                         double step, const std::vector<Vector>& columns,
                         const std::vector<std::string>& names);

}  // namespace dem::explain
