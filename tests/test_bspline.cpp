// The internal building blocks of the DVC: cubic B-spline interpolation, the FFT integer search and
// the IC-GN refinement.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "dem/phantom.hpp"
#include "detail/bspline.hpp"
#include "detail/fft_search.hpp"
#include "detail/icgn.hpp"

namespace {

double Smooth(double x, double y, double z) { return 100.0 + 40.0 * std::sin(0.31 * x) * std::cos(0.23 * y) + 3.0 * z; }

dic::Volume SmoothVolume() {
  dic::Volume v({40, 36, 32});
  for (int64_t z = 0; z < v.nz(); ++z) {
    for (int64_t y = 0; y < v.ny(); ++y) {
      for (int64_t x = 0; x < v.nx(); ++x) v(x, y, z) = static_cast<float>(Smooth(x, y, z));
    }
  }
  return v;
}

TEST(BSplineVolume, PassesThroughEveryVoxelValue) {
  const dic::Volume v = SmoothVolume();
  const dic::detail::BSplineVolume spline(v, 0.0f);
  for (int64_t z = 1; z < v.nz() - 2; z += 3) {
    for (int64_t y = 1; y < v.ny() - 2; y += 2) {
      for (int64_t x = 1; x < v.nx() - 2; ++x) {
        ASSERT_NEAR(spline.Value(x, y, z), v(x, y, z), 2e-3) << x << "," << y << "," << z;
      }
    }
  }
}

TEST(BSplineVolume, InterpolatesASmoothFieldBetweenVoxels) {
  const dic::Volume v = SmoothVolume();
  const dic::detail::BSplineVolume spline(v, 0.0f);
  double worst = 0.0;
  for (double z = 6.3; z < 25; z += 1.37) {
    for (double y = 6.1; y < 29; y += 1.53) {
      for (double x = 6.7; x < 33; x += 0.91) worst = std::max(worst, std::abs(spline.Value(x, y, z) - Smooth(x, y, z)));
    }
  }
  // Wavelengths of 20-27 voxels: the interpolation error is a small fraction of the 40 grey-level amplitude.
  EXPECT_LT(worst, 0.02);
}

TEST(BSplineVolume, TreatsNonFiniteVoxelsAsTheFillValue) {
  dic::Volume v({12, 12, 12});
  for (int64_t i = 0; i < v.voxel_count(); ++i) v.data()[i] = 50.0f;
  v(6, 6, 6) = std::nanf("");
  const dic::detail::BSplineVolume spline(v, 50.0f);
  EXPECT_NEAR(spline.Value(6.5, 6.25, 5.75), 50.0, 1e-4);
}

TEST(FftSearch, FindsAnIntegerShiftAndItsSubVoxelPart) {
  dem::PhantomOptions o;
  o.dims = {64, 64, 64};
  o.noise_sigma = 0.0;
  const auto grains = dem::PlaceGrains(o);
  const dic::Volume ref = dem::RenderPhantom(grains, o);
  const dic::Volume def =
      dem::RenderPhantom(grains, o, [](const std::array<double, 3>&) { return std::array<double, 3>{5.3, -3.0, 2.8}; });
  dic::detail::FftSearch search(15, 8);
  const dic::detail::SearchPeak peak = search.Search(dic::detail::VoxelReader{&ref, 0.0f},
                                                     dic::detail::VoxelReader{&def, 0.0f}, {32, 32, 32}, {0, 0, 0});
  ASSERT_TRUE(peak.found);
  EXPECT_GT(peak.zncc, 0.9);
  EXPECT_NEAR(peak.displacement[0], 5.3, 0.25);
  EXPECT_NEAR(peak.displacement[1], -3.0, 0.25);
  EXPECT_NEAR(peak.displacement[2], 2.8, 0.25);
}

TEST(FftSearch, IgnoresShiftsThatLeaveTheScan) {
  dem::PhantomOptions o;
  o.dims = {40, 40, 40};
  const auto grains = dem::PlaceGrains(o);
  const dic::Volume ref = dem::RenderPhantom(grains, o);
  dic::detail::FftSearch search(15, 8);
  // Near the face, only shifts that keep the subset inside are tried; the true shift (0) is among them.
  const dic::detail::SearchPeak peak =
      search.Search(dic::detail::VoxelReader{&ref, 0.0f}, dic::detail::VoxelReader{&ref, 0.0f}, {8, 20, 20}, {0, 0, 0});
  ASSERT_TRUE(peak.found);
  EXPECT_NEAR(peak.displacement[0], 0.0, 0.1);  // integer peak 0, parabolic refinement within noise
  EXPECT_NEAR(peak.zncc, 1.0, 1e-4);
}

// A subset refined against a scan that does not hold it (another packing's phantom) takes steps that
// do not shrink towards the tolerance. Most wander out of the scan within 15 iterations; the others
// IC-GN stops soon after its tenth, with the status it gives at the cap, instead of running to the cap
// (a box's floor and platen rows used more than half of a full-size case's iterations so). Measured:
// 20 out of bounds by iteration 15, 7 stopped at iterations 11-22. The same subsets on the truly
// shifted scan converge, each in a few iterations.
TEST(IcGn, StopsARefinementThatCannotConvergeLongBeforeTheCap) {
  dem::PhantomOptions o;
  o.dims = {64, 64, 64};
  o.noise_sigma = 1.0;
  const auto grains = dem::PlaceGrains(o);
  const dic::Volume ref = dem::RenderPhantom(grains, o, nullptr, 0);
  const dic::detail::BSplineVolume shifted(dem::RenderPhantom(
                                               grains, o,
                                               [](const std::array<double, 3>&) {
                                                 return std::array<double, 3>{0.4, -0.3, 0.2};
                                               },
                                               1),
                                           0.0f);
  dem::PhantomOptions other = o;
  other.seed = o.seed + 1;
  const dic::detail::BSplineVolume unrelated(dem::RenderPhantom(dem::PlaceGrains(other), other, nullptr, 0),
                                             0.0f);
  const dic::detail::VoxelReader reader{&ref, 0.0f};
  constexpr int kCap = 200;
  std::vector<double> scratch;
  int prepared = 0, stopped = 0, latest_stop = 0, latest_end = 0, slowest_converged = 0;
  for (int64_t z = 24; z <= 40; z += 8) {
    for (int64_t y = 24; y <= 40; y += 8) {
      for (int64_t x = 24; x <= 40; x += 8) {
        dic::detail::ReferenceSubset subset;
        if (dic::detail::PrepareReference(reader, {x, y, z}, 15, 1.0, o.noise_sigma, &subset) !=
            dic::PointStatus::kConverged)
          continue;
        ++prepared;
        const dic::detail::ShapeParameters start = dic::detail::MakeShape({0, 0, 0}, {});
        const dic::detail::Refinement right =
            dic::detail::RefineIcgn(subset, shifted, start, kCap, 1e-3, &scratch);
        EXPECT_EQ(right.status, dic::PointStatus::kConverged) << x << "," << y << "," << z;
        EXPECT_NEAR(right.p[0], 0.4, 0.05);
        slowest_converged = std::max(slowest_converged, right.iterations);
        const dic::detail::Refinement wrong =
            dic::detail::RefineIcgn(subset, unrelated, start, kCap, 1e-3, &scratch);
        EXPECT_NE(wrong.status, dic::PointStatus::kConverged) << x << "," << y << "," << z;
        latest_end = std::max(latest_end, wrong.iterations);
        if (wrong.status == dic::PointStatus::kMaxIterations) {
          ++stopped;
          latest_stop = std::max(latest_stop, wrong.iterations);
        }
      }
    }
  }
  std::printf(
      "%d subsets: converged on the shifted scan within %d iterations; on an unrelated scan %d stopped "
      "(the latest at iteration %d of %d), the others left the scan; every one ended by iteration %d\n",
      prepared, slowest_converged, stopped, latest_stop, kCap, latest_end);
  EXPECT_EQ(prepared, 27);
  EXPECT_LE(slowest_converged, 10);
  EXPECT_GE(stopped, 5);
  EXPECT_LE(latest_end, 30);
}

}  // namespace
