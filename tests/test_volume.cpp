#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <limits>

#include "dic/volume.hpp"

TEST(Volume, StoresXFastestThenYThenZ) {
  dic::Volume v({4, 3, 2});
  v(1, 2, 1) = 7.0f;
  EXPECT_EQ(v.index(1, 2, 1), 1 + 4 * (2 + 3 * 1));
  EXPECT_EQ(v.data()[v.index(1, 2, 1)], 7.0f);
  EXPECT_EQ(v.slice(1)[1 + 4 * 2], 7.0f);
  EXPECT_EQ(v.voxel_count(), 24);
  EXPECT_EQ(v.memory_bytes(), 24u * 4u);
}

TEST(Volume, RefusesNonPositiveDimensions) {
  EXPECT_THROW(dic::Volume({0, 3, 2}), std::invalid_argument);
  EXPECT_THROW(dic::Volume({4, -1, 2}), std::invalid_argument);
}

TEST(Volume, DimsPrintAsXByYByZ) { EXPECT_EQ(dic::ToString(dic::Dims{288, 288, 256}), "288 x 288 x 256"); }

TEST(SampleType, NamesRoundTrip) {
  for (auto t : {dic::SampleType::kUInt8, dic::SampleType::kUInt16, dic::SampleType::kFloat32}) {
    dic::SampleType back{};
    ASSERT_TRUE(dic::SampleTypeFromString(dic::ToString(t), &back));
    EXPECT_EQ(back, t);
  }
  dic::SampleType t{};
  EXPECT_FALSE(dic::SampleTypeFromString("int16", &t));
}

TEST(ComputeStats, MatchesClosedFormAndSkipsNonFiniteVoxels) {
  dic::Volume v({10, 10, 10});
  for (int64_t i = 0; i < v.voxel_count(); ++i) v.data()[i] = static_cast<float>(i % 10);
  v(0, 0, 0) = std::numeric_limits<float>::quiet_NaN();
  v(1, 0, 0) = std::numeric_limits<float>::infinity();
  const dic::VolumeStats s = dic::ComputeStats(v, 10);
  EXPECT_EQ(s.nonfinite_count, 2);
  EXPECT_EQ(s.finite_count, 998);
  EXPECT_EQ(s.min, 0.0);
  EXPECT_EQ(s.max, 9.0);
  // 100 of each digit 0..9, less one 0 and one 1.
  const double mean = (4500.0 - 0.0 - 1.0) / 998.0;
  EXPECT_NEAR(s.mean, mean, 1e-12);
  double m2 = 0;
  for (int d = 0; d < 10; ++d) m2 += (d < 2 ? 99 : 100) * (d - mean) * (d - mean);
  EXPECT_NEAR(s.stddev, std::sqrt(m2 / 998.0), 1e-12);
  ASSERT_EQ(s.histogram.size(), 10u);
  EXPECT_EQ(s.histogram[0], 99);
  EXPECT_EQ(s.histogram[9], 100);
}

TEST(ComputeStats, IsIdenticalForOneAndTwoThreads) {
  dic::Volume v({64, 48, 33});
  for (int64_t i = 0; i < v.voxel_count(); ++i) v.data()[i] = static_cast<float>(std::sin(0.37 * i) * 1000.0);
  omp_set_num_threads(1);
  const dic::VolumeStats a = dic::ComputeStats(v);
  omp_set_num_threads(2);
  const dic::VolumeStats b = dic::ComputeStats(v);
  EXPECT_EQ(a.mean, b.mean);
  EXPECT_EQ(a.stddev, b.stddev);
  EXPECT_EQ(a.histogram, b.histogram);
  omp_set_num_threads(omp_get_num_procs());
}
