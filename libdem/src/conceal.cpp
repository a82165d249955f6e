#include "dem/conceal.hpp"

#include <algorithm>
#include <cmath>

namespace dem {

double TanScalingSlope(double mean_kpa, double friction_deg) {
  const double phi = std::clamp(friction_deg, 1.0, 85.0) * M_PI / 180.0;
  // d(mean)/d(phi) = mean / (sin(phi) cos(phi)), per degree.
  return mean_kpa / (std::sin(phi) * std::cos(phi)) * M_PI / 180.0;
}

std::optional<double> NextFrictionMove(const std::vector<FrictionTry>& tries, double goal_kpa,
                                       double prior_slope, double max_step_deg) {
  if (tries.empty()) return 0.0;
  std::vector<FrictionTry> near = tries;
  std::stable_sort(near.begin(), near.end(), [goal_kpa](const FrictionTry& a, const FrictionTry& b) {
    return std::abs(a.mean_kpa - goal_kpa) < std::abs(b.mean_kpa - goal_kpa);
  });
  if (near.size() > 3) near.resize(3);
  double md = 0.0, mm = 0.0;
  for (const FrictionTry& t : near) {
    md += t.move_deg;
    mm += t.mean_kpa;
  }
  md /= static_cast<double>(near.size());
  mm /= static_cast<double>(near.size());
  double sdd = 0.0, sdm = 0.0;
  for (const FrictionTry& t : near) {
    sdd += (t.move_deg - md) * (t.move_deg - md);
    sdm += (t.move_deg - md) * (t.mean_kpa - mm);
  }
  const double floor = 0.25 * std::abs(prior_slope);
  const double slope = sdd > 0.0 ? std::max(sdm / sdd, floor) : std::abs(prior_slope);
  double next = slope > 0.0 ? md + (goal_kpa - mm) / slope : md;
  const double from = near.front().move_deg;
  next = std::clamp(next, from - max_step_deg, from + max_step_deg);
  for (const FrictionTry& t : tries) {
    if (std::abs(t.move_deg - next) < 0.01) return std::nullopt;
  }
  return next;
}

}  // namespace dem
