// The granular phantom: exact grain volume and centroid from grey levels, rigid motion, determinism.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>

#include "dem/phantom.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;

dem::PhantomOptions PlainOptions(dic::Dims dims) {
  dem::PhantomOptions o;
  o.dims = dims;
  o.texture_amplitude = 0.0;
  o.blur_sigma = 0.0;
  o.noise_sigma = 0.0;
  return o;
}

struct Moments {
  double volume = 0;
  std::array<double, 3> centroid{};
};

// Solid volume (voxels) and centroid from grey levels: (g - air) / (sand - air) per voxel.
Moments SolidMoments(const dic::Volume& v, const dem::PhantomOptions& o) {
  Moments m;
  for (int64_t z = 0; z < v.nz(); ++z) {
    for (int64_t y = 0; y < v.ny(); ++y) {
      for (int64_t x = 0; x < v.nx(); ++x) {
        const double f = (v(x, y, z) - o.grey_air) / (o.grey_sand - o.grey_air);
        m.volume += f;
        m.centroid[0] += f * x;
        m.centroid[1] += f * y;
        m.centroid[2] += f * z;
      }
    }
  }
  for (double& c : m.centroid) c /= m.volume;
  return m;
}

TEST(Phantom, SingleGrainHasTheSphereVolumeAndCentroidFromGreyLevels) {
  const dem::PhantomOptions o = PlainOptions({40, 40, 40});
  const std::vector<dem::PhantomGrain> grains = {{{19.3, 20.1, 18.7}, 9.0, dem::PhantomPhase::kSand, 1}};
  const dic::Volume v = dem::RenderPhantom(grains, o);
  const Moments m = SolidMoments(v, o);
  const double exact = 4.0 / 3.0 * kPi * 9.0 * 9.0 * 9.0;
  EXPECT_NEAR(m.volume / exact, 1.0, 2e-3);
  EXPECT_NEAR(m.centroid[0], 19.3, 0.01);
  EXPECT_NEAR(m.centroid[1], 20.1, 0.01);
  EXPECT_NEAR(m.centroid[2], 18.7, 0.01);
}

TEST(Phantom, MovedGrainIsRenderedAtItsNewPlace) {
  const dem::PhantomOptions o = PlainOptions({40, 40, 40});
  const std::vector<dem::PhantomGrain> grains = {{{20.0, 20.0, 20.0}, 8.0, dem::PhantomPhase::kSand, 1}};
  const dic::Volume v = dem::RenderPhantom(grains, o, [](const std::array<double, 3>&) {
    return std::array<double, 3>{0.3, -0.45, 1.7};
  });
  const Moments m = SolidMoments(v, o);
  EXPECT_NEAR(m.centroid[0], 20.3, 0.01);
  EXPECT_NEAR(m.centroid[1], 19.55, 0.01);
  EXPECT_NEAR(m.centroid[2], 21.7, 0.01);
}

TEST(Phantom, GrainsDoNotOverlapAndFillAboutTheTargetShareOfTheScan) {
  dem::PhantomOptions o = PlainOptions({80, 80, 80});
  o.tire_chip_fraction = 0.0;
  const std::vector<dem::PhantomGrain> grains = dem::PlaceGrains(o);
  for (size_t i = 0; i < grains.size(); ++i) {
    EXPECT_GE(grains[i].radius, o.radius_min);
    EXPECT_LE(grains[i].radius, o.radius_max);
    for (size_t j = 0; j < i; ++j) {
      double d2 = 0;
      for (int a = 0; a < 3; ++a) d2 += std::pow(grains[i].centre[a] - grains[j].centre[a], 2);
      ASSERT_GT(std::sqrt(d2), grains[i].radius + grains[j].radius) << i << " overlaps " << j;
    }
  }
  // Solid share of the field of view from the grey levels (sand only, no texture or noise).
  const dic::Volume v = dem::RenderPhantom(grains, o);
  const Moments m = SolidMoments(v, o);
  EXPECT_NEAR(m.volume / (80.0 * 80 * 80), o.solid_fraction, 0.05);
}

TEST(Phantom, IsIdenticalForOneAndTwoThreadsAndRepeatable) {
  dem::PhantomOptions o;
  o.dims = {48, 40, 36};
  const auto grains = dem::PlaceGrains(o);
  omp_set_num_threads(1);
  const dic::Volume a = dem::RenderPhantom(grains, o);
  omp_set_num_threads(2);
  const dic::Volume b = dem::RenderPhantom(grains, o);
  omp_set_num_threads(omp_get_num_procs());
  const dic::Volume c = dem::RenderPhantom(dem::PlaceGrains(o), o);
  for (int64_t i = 0; i < a.voxel_count(); ++i) {
    ASSERT_EQ(a.data()[i], b.data()[i]) << i;
    ASSERT_EQ(a.data()[i], c.data()[i]) << i;
  }
}

TEST(Phantom, NoiseHasTheRequestedStandardDeviation) {
  dem::PhantomOptions o = PlainOptions({64, 64, 16});
  o.noise_sigma = 4.0;
  const dic::Volume v = dem::RenderPhantom({}, o);  // air only
  double sum = 0, sum2 = 0;
  for (int64_t i = 0; i < v.voxel_count(); ++i) {
    sum += v.data()[i] - o.grey_air;
    sum2 += std::pow(v.data()[i] - o.grey_air, 2);
  }
  const double n = static_cast<double>(v.voxel_count());
  EXPECT_NEAR(sum / n, 0.0, 0.05);
  EXPECT_NEAR(std::sqrt(sum2 / n), 4.0, 0.05);
}

TEST(Phantom, BoxWallsHaveTheirExactVolumeAndMoveWithTheirHalf) {
  dem::PhantomOptions o = PlainOptions({64, 56, 40});
  o.box.enabled = true;
  o.box.margin = 6;
  o.box.thickness = 5;
  o.box.gap = 3;
  const auto wall_share = [&o](const dic::Volume& v) {
    double sum = 0;
    for (int64_t i = 0; i < v.voxel_count(); ++i) sum += (v.data()[i] - o.grey_air) / (o.box.grey - o.grey_air);
    return sum;
  };
  const dic::Volume still = dem::RenderPhantom({}, o);  // walls only
  const double frame = (64.0 - 12) * (56.0 - 12) - (64.0 - 22) * (56.0 - 22);
  EXPECT_NEAR(wall_share(still) / (frame * (40.0 - 3)), 1.0, 2e-3);
  // The lower half moved by 2.5 voxels along x: the same volume, and its right wall 2.5 voxels on.
  dem::PhantomScene scene;
  scene.lower_box.translation = {2.5, 0, 0};
  const dic::Volume moved = dem::RenderPhantom({}, o, scene, 0);
  EXPECT_NEAR(wall_share(moved) / wall_share(still), 1.0, 1e-4);
  const auto edge = [&o](const dic::Volume& v, int64_t z) {  // x where the right wall's outer face falls to half
    for (int64_t x = v.nx() - 1; x > 0; --x) {
      const double a = v(x, 28, z) - o.grey_air;
      const double b = v(x - 1, 28, z) - o.grey_air;
      const double half = 0.5 * (o.box.grey - o.grey_air);
      if (a < half && b >= half) return static_cast<double>(x - 1) + (b - half) / (b - a);
    }
    return -1.0;
  };
  EXPECT_NEAR(edge(moved, 5) - edge(still, 5), 2.5, 0.01);   // lower half
  EXPECT_NEAR(edge(moved, 35) - edge(still, 35), 0.0, 1e-6);  // upper half
  EXPECT_NEAR(edge(still, 5), 64 - 0.5 - 6, 0.01);
}

TEST(Phantom, RotationMatrixIsARotation) {
  const auto r = dem::RotationMatrix({0.0, 0.0, 1.5707963267948966});  // 90 degrees about z: x -> y
  EXPECT_NEAR(r[0], 0.0, 1e-12);
  EXPECT_NEAR(r[3], 1.0, 1e-12);
  const auto q = dem::RotationMatrix({0.3, -0.2, 0.5});
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      double dot = 0;
      for (int k = 0; k < 3; ++k) dot += q[3 * k + i] * q[3 * k + j];
      EXPECT_NEAR(dot, i == j ? 1.0 : 0.0, 1e-12);
    }
  }
}

TEST(PhantomOptions, RejectsImpossibleSettings) {
  dem::PhantomOptions o;
  std::string why;
  EXPECT_TRUE(o.IsValid(&why));
  o.radius_max = 1.0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("radius"), std::string::npos);
}

}  // namespace
