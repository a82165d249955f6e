// The real notched-cylinder CT pair (../shared/data/real), skipped when absent.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "dic/correlation.hpp"
#include "dic/volume_io.hpp"
#include "test_support.hpp"

namespace {

std::string RealScan(const std::string& name) {
  return ctdic_test::RealDataDir() + "/notched-cylinder/" + name;
}

#define SKIP_IF_ABSENT(path)                                                                   \
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "real CT data not found at " << (path) \
                                                   << " (set CTDIC_REAL_DATA to its folder)"

TEST(RealData, IntactScanLoadsAs288By288By256UInt8) {
  const std::string path = RealScan("intact.tif");
  SKIP_IF_ABSENT(path);
  const dic::Volume v = dic::LoadVolume(path);
  EXPECT_EQ(v.dims(), (dic::Dims{288, 288, 256}));
  EXPECT_EQ(v.source_type, dic::SampleType::kUInt8);
  const dic::VolumeStats s = dic::ComputeStats(v);
  EXPECT_EQ(s.nonfinite_count, 0);
  // Its README gives a mean grey level of about 98 for the intact state and 55 after loading.
  EXPECT_NEAR(s.mean, 98.0, 3.0);
}

TEST(RealData, DeformedScanMatchesTheIntactOneInSizeAndIsDarker) {
  const std::string path = RealScan("deformed.tif");
  SKIP_IF_ABSENT(path);
  const dic::Volume v = dic::LoadVolume(path);
  EXPECT_EQ(v.dims(), (dic::Dims{288, 288, 256}));
  EXPECT_NEAR(dic::ComputeStats(v).mean, 55.0, 3.0);
}

TEST(RealData, InfoPrintsTheSize) {
  const std::string path = RealScan("intact.tif");
  SKIP_IF_ABSENT(path);
  const auto r = ctdic_test::RunCtDic("info '" + path + "'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("288 x 288 x 256"), std::string::npos) << r.out;
}

// Trilinear interpolation of a field's converged displacements at p (voxels); false if a corner is
// missing.
bool Interpolate(const dic::DisplacementField& f, const std::array<double, 3>& p, std::array<double, 3>* u) {
  double t[3];
  int64_t i0[3];
  for (int a = 0; a < 3; ++a) {
    const double g = (p[a] - static_cast<double>(f.origin[a])) / f.step;
    i0[a] = static_cast<int64_t>(std::floor(g));
    t[a] = g - static_cast<double>(i0[a]);
    if (i0[a] < 0 || i0[a] + 1 >= f.grid[a]) return false;
  }
  *u = {0, 0, 0};
  for (int c = 0; c < 8; ++c) {
    const int64_t i = i0[0] + (c & 1), j = i0[1] + ((c >> 1) & 1), k = i0[2] + ((c >> 2) & 1);
    const dic::PointResult& r = f.at(i, j, k);
    if (r.status != dic::PointStatus::kConverged) return false;
    const double w = ((c & 1) ? t[0] : 1 - t[0]) * (((c >> 1) & 1) ? t[1] : 1 - t[1]) * (((c >> 2) & 1) ? t[2] : 1 - t[2]);
    for (int a = 0; a < 3; ++a) (*u)[a] += w * r.displacement[a];
  }
  return true;
}

TEST(RealData, CorrelatesDespiteTheGreyLevelDropAndShowsTheCrack) {
  const std::string intact = RealScan("intact.tif");
  const std::string deformed = RealScan("deformed.tif");
  SKIP_IF_ABSENT(intact);
  const dic::Volume ref = dic::LoadVolume(intact);
  const dic::Volume def = dic::LoadVolume(deformed);
  dic::CorrelationOptions options;
  options.step = 10;
  options.smoothing = 0.8;  // low contrast after loading: smooth both scans the same way
  dic::CorrelationSummary summary;
  const dic::DisplacementField forward = dic::Correlate(ref, def, options, &summary);
  int64_t inside = 0;
  int64_t good = 0;
  for (const auto& p : forward.points) {
    if (p.status == dic::PointStatus::kOutsideSpecimen || p.status == dic::PointStatus::kOutOfBounds) continue;
    ++inside;
    good += p.status == dic::PointStatus::kConverged && p.zncc > 0.9;
  }
  const double share = static_cast<double>(good) / static_cast<double>(inside);
  EXPECT_GT(share, 0.85);

  // The crack: displacement jumps between neighbouring points far above the measurement noise (the
  // forward-backward closure below).
  std::vector<double> jumps;
  for (int64_t k = 0; k < forward.grid[2]; ++k) {
    for (int64_t j = 0; j < forward.grid[1]; ++j) {
      for (int64_t i = 0; i + 1 < forward.grid[0]; ++i) {
        const auto& a = forward.at(i, j, k);
        const auto& b = forward.at(i + 1, j, k);
        if (a.status != dic::PointStatus::kConverged || b.status != dic::PointStatus::kConverged) continue;
        double d2 = 0;
        for (int c = 0; c < 3; ++c) d2 += std::pow(a.displacement[c] - b.displacement[c], 2);
        jumps.push_back(std::sqrt(d2));
      }
    }
  }
  std::sort(jumps.begin(), jumps.end());
  const double p999_jump = jumps[jumps.size() * 999 / 1000];

  // Forward-backward consistency: u_f(x) + u_b(x + u_f(x)) should vanish.
  const dic::DisplacementField backward = dic::Correlate(def, ref, options);
  std::vector<double> closure;
  for (const auto& p : forward.points) {
    if (p.status != dic::PointStatus::kConverged) continue;
    std::array<double, 3> at{};
    for (int a = 0; a < 3; ++a) at[a] = p.position[a] + p.displacement[a];
    std::array<double, 3> ub{};
    if (!Interpolate(backward, at, &ub)) continue;
    double e2 = 0;
    for (int a = 0; a < 3; ++a) e2 += std::pow(p.displacement[a] + ub[a], 2);
    closure.push_back(std::sqrt(e2));
  }
  std::sort(closure.begin(), closure.end());
  const double median_closure = closure[closure.size() / 2];
  EXPECT_LT(median_closure, 0.1);
  EXPECT_GT(p999_jump, 0.4);
  EXPECT_GT(p999_jump, 10.0 * median_closure);
}

}  // namespace
