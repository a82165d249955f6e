// The internal building blocks of the DVC: cubic B-spline interpolation, the FFT integer search, the
// IC-GN refinement and Gaussian smoothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <vector>

#include "dem/phantom.hpp"
#include "detail/bspline.hpp"
#include "detail/fft_search.hpp"
#include "detail/gaussian.hpp"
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

// The plain sum Value() stands for: rows along x, then along y, then slabs along z, each from 0.
float PlainValue(const dic::detail::BSplineVolume& spline, double x, double y, double z) {
  const dic::Volume& c = spline.coefficients();
  const auto ix = static_cast<int64_t>(x), iy = static_cast<int64_t>(y), iz = static_cast<int64_t>(z);
  float wx[4], wy[4], wz[4];
  dic::detail::BSplineVolume::Weights(static_cast<float>(x - static_cast<double>(ix)), wx);
  dic::detail::BSplineVolume::Weights(static_cast<float>(y - static_cast<double>(iy)), wy);
  dic::detail::BSplineVolume::Weights(static_cast<float>(z - static_cast<double>(iz)), wz);
  float sum = 0.0f;
  for (int k = 0; k < 4; ++k) {
    float sy = 0.0f;
    for (int j = 0; j < 4; ++j) {
      float row = wx[0] * c(ix - 1, iy - 1 + j, iz - 1 + k);
      for (int i = 1; i < 4; ++i) row += wx[i] * c(ix - 1 + i, iy - 1 + j, iz - 1 + k);
      sy += wy[j] * row;
    }
    sum += wz[k] * sy;
  }
  return sum;
}

TEST(BSplineVolume, IsThePlainSumToTheBit) {
  // A rough volume (noise with large and small values) sampled at random points, on the voxels and
  // at the last positions Inside() allows.
  dic::Volume v({23, 19, 17});
  uint64_t state = 12345;
  for (int64_t i = 0; i < v.voxel_count(); ++i) {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    v.data()[i] = static_cast<float>(static_cast<double>(state >> 40) / 1e3 - 4000.0);
  }
  const dic::detail::BSplineVolume spline(v, 0.0f);
  std::vector<std::array<double, 3>> points = {
      {1.0, 1.0, 1.0}, {5.0, 7.0, 3.0}, {20.999999, 16.999, 14.9999999}};
  for (int n = 0; n < 20000; ++n) {
    std::array<double, 3> p{};
    const int64_t size[3] = {v.nx(), v.ny(), v.nz()};
    for (int a = 0; a < 3; ++a) {
      state = state * 6364136223846793005ULL + 1442695040888963407ULL;
      p[a] = 1.0 + static_cast<double>(state >> 11) / 9007199254740992.0 * static_cast<double>(size[a] - 3);
    }
    points.push_back(p);
  }
  int64_t checked = 0;
  for (const auto& p : points) {
    if (!spline.Inside(p[0], p[1], p[2])) continue;
    const float value = spline.Value(p[0], p[1], p[2]);
    const float plain = PlainValue(spline, p[0], p[1], p[2]);
    ASSERT_EQ(std::memcmp(&value, &plain, sizeof value), 0)
        << p[0] << "," << p[1] << "," << p[2] << ": " << value << " against " << plain;
    ++checked;
  }
  EXPECT_GT(checked, 19990);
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
// (a box's floor and platen rows spend most of a scan's iterations so). The same subsets on the truly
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
  dic::detail::IcgnScratch scratch;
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
  EXPECT_EQ(prepared, 27);
  EXPECT_LE(slowest_converged, 10);
  EXPECT_GE(stopped, 5);
  EXPECT_LE(latest_end, 30);
}

// Gaussian smoothing gives each voxel the kernel's sum along each axis in turn, in the kernel's order
// in double, the line clamped at its ends: the same bits as that sum written out plainly, on a volume
// whose rows are not a whole number of the runs it works in and whose z is shorter than the kernel; a
// non-finite voxel counts as the fill; and a constant stays constant.
TEST(GaussianSmooth, IsThePlainSeparableSumToTheBit) {
  dic::Volume v({70, 23, 5});
  uint64_t state = 12345;
  for (int64_t k = 0; k < v.voxel_count(); ++k) {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    v.data()[k] = static_cast<float>(state >> 40) / 1024.0f;
  }
  v(3, 4, 2) = std::nanf("");
  const double sigma = 1.7;
  const float fill = 7.0f;
  const dic::Volume smoothed = dic::detail::GaussianSmooth(v, sigma, fill);

  const int radius = static_cast<int>(std::ceil(3.0 * sigma));
  std::vector<double> kernel;
  double total = 0.0;
  for (int i = -radius; i <= radius; ++i) {
    kernel.push_back(std::exp(-0.5 * i * i / (sigma * sigma)));
    total += kernel.back();
  }
  for (double& k : kernel) k /= total;
  dic::Volume expected = v;
  expected(3, 4, 2) = fill;
  const int64_t n[3] = {v.nx(), v.ny(), v.nz()};
  for (int axis = 0; axis < 3; ++axis) {
    const dic::Volume before = expected;
    for (int64_t z = 0; z < n[2]; ++z) {
      for (int64_t y = 0; y < n[1]; ++y) {
        for (int64_t x = 0; x < n[0]; ++x) {
          double acc = 0.0;
          for (int t = -radius; t <= radius; ++t) {
            int64_t at[3] = {x, y, z};
            at[axis] = std::clamp<int64_t>(at[axis] + t, 0, n[axis] - 1);
            acc += kernel[static_cast<std::size_t>(t + radius)] *
                   static_cast<double>(before(at[0], at[1], at[2]));
          }
          expected(x, y, z) = static_cast<float>(acc);
        }
      }
    }
  }
  int64_t differ = 0;
  for (int64_t k = 0; k < v.voxel_count(); ++k) differ += smoothed.data()[k] != expected.data()[k];
  EXPECT_EQ(differ, 0);

  dic::Volume flat({9, 8, 7});
  std::fill(flat.data(), flat.data() + flat.voxel_count(), 3.25f);
  const dic::Volume flat_smoothed = dic::detail::GaussianSmooth(flat, 2.0, 0.0f);
  for (int64_t k = 0; k < flat.voxel_count(); ++k) ASSERT_NEAR(flat_smoothed.data()[k], 3.25f, 1e-6f);
}

}  // namespace
