// The friction search of `ct-dic conceal` (dem::NextFrictionMove) on chaotic mean stresses.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>

#include "dem/conceal.hpp"

namespace {

// A chaotic mean stress: a line in the friction move with a pseudo-random term of up to +-amplitude
// that changes completely from one move to the next (as a DEM run's chaos does).
double ChaoticMean(double move, double base, double slope, double amplitude, uint64_t seed) {
  uint64_t h = seed ^ static_cast<uint64_t>(std::llround(move * 1000.0 + 1e6));
  h = (h ^ (h >> 33)) * 0xff51afd7ed558ccdull;
  h = (h ^ (h >> 33)) * 0xc4ceb9fe1a85ec53ull;
  h ^= h >> 33;
  const double u = static_cast<double>(h >> 11) / 9007199254740992.0;
  return base + slope * move + amplitude * (2.0 * u - 1.0);
}

}  // namespace

TEST(Conceal, TheFirstMoveFollowsTheTanScaling) {
  // At 35 degrees, tan scaling gives 3.51 kPa per degree at 94.4 kPa.
  const double prior = dem::TanScalingSlope(94.4, 35.0);
  EXPECT_NEAR(prior, 94.4 / (std::sin(35.0 * M_PI / 180) * std::cos(35.0 * M_PI / 180)) * M_PI / 180, 1e-12);
  EXPECT_NEAR(prior, 3.51, 0.01);
  const auto first = dem::NextFrictionMove({}, 106.0, prior);
  ASSERT_TRUE(first.has_value());
  EXPECT_EQ(*first, 0.0);
  const auto next = dem::NextFrictionMove({{0.0, 94.4}}, 106.0, prior);
  ASSERT_TRUE(next.has_value());
  EXPECT_NEAR(*next, (106.0 - 94.4) / prior, 1e-12);
}

TEST(Conceal, TwoTriesThatOrderTheWrongWayDoNotTurnTheSearchBack) {
  // Tries as the full-size stiffness control gave them: +0 gave 94.4 kPa and +3.17 gave 93.4, against a goal of
  // 106. The secant then stepped to -6.83 (86.2 kPa), back to +3.17, and ended at +13.17 (111.4 kPa, 5 %
  // over, outside the 3 % tolerance). The line's slope is held to a quarter of tan scaling's, so the
  // search keeps going up, by at most 10 degrees.
  const double prior = dem::TanScalingSlope(94.4, 35.0);
  const auto next = dem::NextFrictionMove({{0.0, 94.4}, {3.17, 93.4}}, 106.0, prior);
  ASSERT_TRUE(next.has_value());
  EXPECT_GT(*next, 3.17);
  EXPECT_LE(*next, 10.0);  // from +0, the try nearest the goal
  // With the +13.17 try too, the line through the three puts the root between them.
  const auto third = dem::NextFrictionMove({{0.0, 94.4}, {3.17, 93.4}, {13.17, 111.4}}, 106.0, prior);
  ASSERT_TRUE(third.has_value());
  EXPECT_GT(*third, 7.0);
  EXPECT_LT(*third, 12.0);
  // A move tried already is not tried again: the line through these three has its root at +5.
  EXPECT_FALSE(dem::NextFrictionMove({{0.0, 100.0}, {10.0, 112.0}, {5.0, 106.0}}, 106.0, 1.2).has_value());
  EXPECT_TRUE(dem::NextFrictionMove({{0.0, 100.0}, {10.0, 112.0}, {5.0, 105.0}}, 106.0, 1.2).has_value());
}

TEST(Conceal, ChaoticStressesAreMatchedWithinTheToleranceInAFewTries) {
  // Mean stresses along 1.26 kPa per degree (the stiffness control's, a third of tan scaling's) with
  // +-2.5 kPa of chaos, along 4 kPa per degree from 166 kPa (the rolling-resistance case's, 17
  // degrees off) and along 3 from 120 kPa, each on 200 chaos seeds: every search ends within 3 % of the goal
  // in 6 tries.
  struct Case {
    double base, slope, friction;
  };
  for (const Case& c : {Case{94.4, 1.26, 35.0}, Case{166.6, 4.0, 35.0}, Case{120.0, 3.0, 35.0}}) {
    int worst = 0, total = 0;
    for (uint64_t seed = 1; seed <= 200; ++seed) {
      std::vector<dem::FrictionTry> tries;
      double prior = 0.0;
      bool matched = false;
      std::optional<double> next = 0.0;
      for (int k = 0; k < 6 && next && !matched; ++k) {
        const double mean = ChaoticMean(*next, c.base, c.slope, 2.5, seed);
        tries.push_back({*next, mean});
        matched = std::abs(mean - 106.0) <= 0.03 * 106.0;
        if (k == 0) prior = dem::TanScalingSlope(mean, c.friction + *next);
        if (!matched) next = dem::NextFrictionMove(tries, 106.0, prior);
      }
      EXPECT_TRUE(matched) << "base " << c.base << ", slope " << c.slope << ", seed " << seed;
      worst = std::max(worst, static_cast<int>(tries.size()));
      total += static_cast<int>(tries.size());
    }
  }
}
