// The explain refinement's Jacobian update, for white-box tests.
#pragma once

#include <vector>

namespace dem::detail {

// Broyden's update of a Jacobian, given as its columns (one per parameter, one entry per residual),
// after a step `dx` in the parameters changed the residual by `dr`: the least change, in the Frobenius
// norm with each parameter scaled so that its column has unit norm, after which the Jacobian predicts
// the step exactly (J dx = dr). A step of zero leaves it as it was.
void BroydenUpdate(std::vector<std::vector<double>>* columns, const std::vector<double>& dx,
                   const std::vector<double>& dr);

}  // namespace dem::detail
