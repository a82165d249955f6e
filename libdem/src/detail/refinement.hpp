// The explain refinement's Jacobian update and the verdict's chaos floor, for white-box tests.
#pragma once

#include <vector>

#include "dem/observables.hpp"

namespace dem::detail {

// Broyden's update of a Jacobian, given as its columns (one per parameter, one entry per residual),
// after a step `dx` in the parameters changed the residual by `dr`: the least change, in the Frobenius
// norm with each parameter scaled so that its column has unit norm, after which the Jacobian predicts
// the step exactly (J dx = dr). A step of zero leaves it as it was.
void BroydenUpdate(std::vector<std::vector<double>>* columns, const std::vector<double>& dx,
                   const std::vector<double>& dr);

// The misfit a model with the recording's own physics would be expected to score, as a mean run over
// `packings` of its packings: each term's expected z^2 when the recording and that mean differ only by
// the recording's measurement (`recording_in`'s sigma, m) and the packings' chaos. `recording` holds the
// same observables on the yardstick the misfit `measured` was taken on, sigma^2 = m^2 + 2 s^2 with s the
// baseline's scatter; the recording is one draw of that chaos and the mean run 1/K of one, so the
// expectation is (m^2 + s^2 (1 + 1/K)) / sigma^2, weighted as `measured`'s terms are. Between
// (1 + 1/K) / 2 (chaos alone) and 1 (measurement alone).
double ChaosFloor(const std::vector<Observable>& recording_in, const std::vector<Observable>& recording,
                  const Misfit& measured, int packings);

}  // namespace dem::detail
