// The SIMD paths of DVC's inner loop (dic/simd.hpp): every path this processor runs against the
// baseline, on a scene made another way than the project's phantoms, kernel by kernel and end to end.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "detail/bspline.hpp"
#include "detail/fft_search.hpp"
#include "detail/icgn.hpp"
#include "detail/icgn_kernels.hpp"
#include "dic/correlation.hpp"
#include "dic/simd.hpp"
#include "foreign_scenes.hpp"

namespace {

// Restores the path a test found when it ends.
class ScopedSimdPath {
 public:
  ScopedSimdPath() : saved_(dic::ActiveSimdPath()) {}
  ~ScopedSimdPath() { dic::SetSimdPath(saved_); }
  ScopedSimdPath(const ScopedSimdPath&) = delete;
  ScopedSimdPath& operator=(const ScopedSimdPath&) = delete;

 private:
  dic::SimdPath saved_;
};

// Ellipsoidal grains with value-noise texture through every face, the deformed state sheared (1 %
// of z in x), stretched and moved: exact in both states, no resampling.
struct ShearedSoil {
  dic::Volume reference;
  dic::Volume deformed;
  static std::array<double, 3> Truth(const std::array<double, 3>& p) {
    return {0.31 + 0.01 * (p[2] - 36.0), -0.42 + 0.004 * (p[1] - 36.0), 0.17};
  }
};

const ShearedSoil& Scene() {
  static const ShearedSoil scene = [] {
    ctdic_test::EllipsoidSoilOptions o;
    o.seed = 11;
    o.lo = {-10, -10, -10};
    o.hi = {82, 82, 82};
    const ctdic_test::EllipsoidSoil soil(o);
    ShearedSoil s;
    const dic::Dims dims{72, 72, 72};
    s.reference = ctdic_test::SampleScene(dims, [&](double x, double y, double z) { return soil(x, y, z); }, 2.0, 40);
    // x = X + u(X): inverted by a fixed-point iteration, exact to far below a voxel's millionth.
    s.deformed = ctdic_test::SampleScene(
        dims,
        [&](double x, double y, double z) {
          std::array<double, 3> q{x, y, z};
          for (int k = 0; k < 30; ++k) {
            const std::array<double, 3> u = ShearedSoil::Truth(q);
            q = {x - u[0], y - u[1], z - u[2]};
          }
          return soil(q[0], q[1], q[2]);
        },
        2.0, 41);
    return s;
  }();
  return scene;
}

dic::DisplacementField CorrelateOn(dic::SimdPath path, int threads) {
  dic::SetSimdPath(path);
  omp_set_num_threads(threads);
  dic::CorrelationOptions options;
  options.step = 6;  // the default grid: subsets to within two voxels of every face
  const dic::DisplacementField field = dic::Correlate(Scene().reference, Scene().deformed, options);
  omp_set_num_threads(omp_get_num_procs());
  return field;
}

TEST(Simd, NamesParseAndAPathThatIsNotOneIsRefused) {
  for (dic::SimdPath p : {dic::SimdPath::kBaseline, dic::SimdPath::kAvx2, dic::SimdPath::kAvx512}) {
    EXPECT_EQ(dic::ParseSimdPath(dic::SimdPathName(p)), p);
  }
  EXPECT_FALSE(dic::ParseSimdPath("sse9").has_value());
  EXPECT_FALSE(dic::ParseSimdPath("auto").has_value());
  ASSERT_FALSE(dic::RunnableSimdPaths().empty());
  EXPECT_EQ(dic::RunnableSimdPaths().front(), dic::SimdPath::kBaseline);
  EXPECT_TRUE(dic::SimdPathRuns(dic::SimdPath::kBaseline));
  ScopedSimdPath restore;
  try {
    dic::SetSimdPath("sse9");
    FAIL() << "an unknown path was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sse9"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("avx2"), std::string::npos) << e.what();
  }
  dic::SetSimdPath("auto");
  EXPECT_TRUE(dic::SimdPathRuns(dic::ActiveSimdPath()));
  for (dic::SimdPath p : {dic::SimdPath::kAvx2, dic::SimdPath::kAvx512}) {
    if (dic::SimdPathRuns(p)) continue;
    EXPECT_THROW(dic::SetSimdPath(p), std::invalid_argument) << dic::SimdPathName(p);
  }
}

// One evaluation of the criterion on every path, for subsets whose rows end at each of the possible
// remainders of four, under warps with gradients and sub-voxel shifts.
TEST(Simd, EveryPathEvaluatesTheCriterionAsTheBaselineDoes) {
  const dic::Volume& ref = Scene().reference;
  const dic::detail::BSplineVolume deformed(Scene().deformed, 0.0f);
  const dic::detail::VoxelReader reader{&ref, 0.0f};
  std::mt19937 random(5);
  std::uniform_real_distribution<double> shift(-2.0, 2.0);
  std::uniform_real_distribution<double> gradient(-0.03, 0.03);
  int compared = 0;
  for (const int size : {5, 7, 9, 11, 15, 21}) {
    for (int trial = 0; trial < 6; ++trial) {
      std::uniform_int_distribution<int64_t> at(size / 2 + 6, 72 - size / 2 - 7);
      const std::array<int64_t, 3> centre{at(random), at(random), at(random)};
      dic::detail::ReferenceSubset subset;
      if (dic::detail::PrepareReference(reader, centre, size, 0.5, 2.0, &subset) != dic::PointStatus::kConverged) {
        continue;
      }
      dic::detail::WarpedSubset in;
      in.subset = &subset;
      in.deformed = &deformed;
      for (int a = 0; a < 3; ++a) {
        in.centre[a] = static_cast<double>(centre[static_cast<std::size_t>(a)]);
        in.warp[a][3] = shift(random);
        for (int c = 0; c < 3; ++c) in.warp[a][c] = (a == c ? 1.0 : 0.0) + gradient(random);
      }
      dic::detail::IcgnScratch scratch;
      double base_b[12];
      double base_criterion = 0.0;
      ASSERT_TRUE(dic::detail::EvaluateFor(dic::SimdPath::kBaseline)(in, &scratch, base_b, &base_criterion));
      double scale = 0.0;
      for (double v : base_b) scale = std::max(scale, std::abs(v));
      for (dic::SimdPath path : dic::RunnableSimdPaths()) {
        SCOPED_TRACE(std::string(dic::SimdPathName(path)) + ", subset " + std::to_string(size));
        double b[12];
        double criterion = 0.0;
        ASSERT_TRUE(dic::detail::EvaluateFor(path)(in, &scratch, b, &criterion));
        // The samples are sums of 64 floats in another order: about 1e-7 of a grey level apart.
        EXPECT_NEAR(criterion, base_criterion, 1e-5 * std::max(1.0, base_criterion));
        for (int k = 0; k < 12; ++k) EXPECT_NEAR(b[k], base_b[k], 1e-5 * scale + 1e-9) << k;
      }
      ++compared;
    }
  }
  EXPECT_GE(compared, 30);
}

// End to end: the displacements of every path agree with the baseline's to 1e-6 voxel wherever a point
// is ok, the statuses are the same everywhere, and the answer is right.
TEST(Simd, EveryPathMatchesTheBaselineUpToTheFaces) {
  ScopedSimdPath restore;
  const dic::DisplacementField base = CorrelateOn(dic::SimdPath::kBaseline, 2);
  int64_t ok = 0;
  double squared_error = 0.0;
  for (const dic::PointResult& p : base.points) {
    if (p.status != dic::PointStatus::kConverged) continue;
    ++ok;
    const std::array<double, 3> truth = ShearedSoil::Truth(p.position);
    for (int a = 0; a < 3; ++a) squared_error += std::pow(p.displacement[a] - truth[a], 2);
  }
  ASSERT_GT(ok, 700);
  EXPECT_LT(std::sqrt(squared_error / static_cast<double>(ok)), 0.05);
  for (dic::SimdPath path : dic::RunnableSimdPaths()) {
    if (path == dic::SimdPath::kBaseline) continue;
    SCOPED_TRACE(dic::SimdPathName(path));
    const dic::DisplacementField field = CorrelateOn(path, 2);
    ASSERT_EQ(field.points.size(), base.points.size());
    double worst = 0.0;
    for (std::size_t i = 0; i < field.points.size(); ++i) {
      const dic::PointResult& a = base.points[i];
      const dic::PointResult& b = field.points[i];
      ASSERT_EQ(a.status, b.status) << "point " << i;
      if (a.status != dic::PointStatus::kConverged) continue;
      for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(a.displacement[k] - b.displacement[k]));
    }
    EXPECT_LT(worst, 1e-6);
  }
}

TEST(Simd, EachPathGivesTheSameBitsForAnyThreadCount) {
  ScopedSimdPath restore;
  for (dic::SimdPath path : dic::RunnableSimdPaths()) {
    SCOPED_TRACE(dic::SimdPathName(path));
    const dic::DisplacementField one = CorrelateOn(path, 1);
    const dic::DisplacementField three = CorrelateOn(path, 3);
    ASSERT_EQ(one.points.size(), three.points.size());
    for (std::size_t i = 0; i < one.points.size(); ++i) {
      ASSERT_EQ(one.points[i].status, three.points[i].status) << i;
      ASSERT_EQ(one.points[i].iterations, three.points[i].iterations) << i;
      for (int k = 0; k < 3; ++k) {
        const double a = one.points[i].displacement[k];
        const double b = three.points[i].displacement[k];
        ASSERT_TRUE(a == b || (std::isnan(a) && std::isnan(b))) << i;
      }
    }
  }
}

}  // namespace
