// Strain from displacement fields with known gradients: affine fields, rotations, shear, anisotropy.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "dic/strain.hpp"
#include "test_support.hpp"

namespace {

// A converged field on a grid starting at voxel 10 on every axis.
template <typename U>
dic::DisplacementField MakeField(std::array<int64_t, 3> grid, int step, U u) {
  return ctdic_test::GridField(grid, {10, 10, 10}, step, u);
}

TEST(Strain, RecoversTheGradientOfAnAffineFieldWithAnisotropicSpacing) {
  // Physical gradient H (dimensionless), spacing 0.1 x 0.1 x 0.25 mm: u_vox,a = sum_b H_ab x_b s_b / s_a.
  const std::array<double, 9> h = {0.010, 0.004, -0.003, 0.002, -0.006, 0.005, -0.004, 0.003, 0.008};
  const std::array<double, 3> s = {0.1, 0.1, 0.25};
  const auto field = MakeField({6, 5, 4}, 8, [&](const std::array<double, 3>& x) {
    std::array<double, 3> u{};
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) u[a] += h[3 * a + b] * (x[b] * s[b]) / s[a];
    }
    return u;
  });
  const dic::StrainField strain = dic::ComputeStrain(field, s);
  for (const auto& p : strain.points) {
    ASSERT_TRUE(p.valid);
    for (int k = 0; k < 9; ++k) ASSERT_NEAR(p.gradient[k], h[k], 1e-12);
    EXPECT_NEAR(p.small[3], 0.5 * (h[1] + h[3]), 1e-12);  // exy
    EXPECT_NEAR(p.volumetric, h[0] + h[4] + h[8], 1e-12);
    EXPECT_NEAR(p.gamma_xz, h[2] + h[6], 1e-12);
  }
}

TEST(Strain, GreenLagrangeIsZeroForARigidRotationWhereSmallStrainIsNot) {
  const double theta = 0.05;  // rad, about y
  const auto field = MakeField({5, 5, 5}, 10, [&](const std::array<double, 3>& x) {
    const double c = std::cos(theta) - 1.0;
    const double sn = std::sin(theta);
    return std::array<double, 3>{c * x[0] + sn * x[2], 0.0, -sn * x[0] + c * x[2]};
  });
  const dic::StrainField strain = dic::ComputeStrain(field, {1, 1, 1});
  const dic::StrainPoint& p = strain.at(2, 2, 2);
  ASSERT_TRUE(p.valid);
  for (double e : p.green) EXPECT_NEAR(e, 0.0, 1e-12);
  EXPECT_NEAR(p.volumetric_finite, 0.0, 1e-12);
  EXPECT_NEAR(p.small[0], std::cos(theta) - 1.0, 1e-12);  // -theta^2/2: small strain is not rotation-free
}

TEST(Strain, SimpleShearGivesGammaXzAndMaximumShearWithoutVolumeChange) {
  const double gamma = 0.02;
  const auto field = MakeField({5, 4, 5}, 10, [&](const std::array<double, 3>& x) {
    return std::array<double, 3>{gamma * x[2], 0.0, 0.0};
  });
  const dic::StrainPoint p = dic::ComputeStrain(field, {1, 1, 1}).at(2, 2, 2);
  EXPECT_NEAR(p.gamma_xz, gamma, 1e-12);
  EXPECT_NEAR(p.max_shear, gamma / 2, 1e-12);
  EXPECT_NEAR(p.volumetric, 0.0, 1e-12);
  EXPECT_NEAR(p.principal[0], gamma / 2, 1e-12);
  EXPECT_NEAR(p.principal[2], -gamma / 2, 1e-12);
  EXPECT_NEAR(p.principal[0] + p.principal[1] + p.principal[2], p.volumetric, 1e-12);
}

TEST(Strain, IgnoresInvalidPointsAndMarksPointsWithTooFewNeighbours) {
  auto field = MakeField({5, 5, 5}, 10, [](const std::array<double, 3>& x) {
    return std::array<double, 3>{0.01 * x[0], 0.0, 0.0};
  });
  // Knock out a slab: its NaN displacements must not leak into the fits around it.
  for (auto& p : field.points) {
    if (p.position[2] == 30.0) {
      p.status = dic::PointStatus::kLowCorrelation;
      p.displacement = {NAN, NAN, NAN};
    }
  }
  const dic::StrainField strain = dic::ComputeStrain(field, {1, 1, 1});
  int valid = 0;
  for (const auto& p : strain.points) {
    if (!p.valid) {
      EXPECT_TRUE(std::isnan(p.small[0]));
      continue;
    }
    ++valid;
    EXPECT_NEAR(p.gradient[0], 0.01, 1e-12);
  }
  // Beside the slab a fit keeps 18 of its 27 points, above the default 60 %; a corner has 8 in-grid
  // positions, all converged. Every fit uses only converged points, so all gradients are exact.
  EXPECT_TRUE(strain.at(0, 0, 0).valid);
  EXPECT_TRUE(strain.at(2, 2, 1).valid);
  EXPECT_EQ(strain.at(2, 2, 1).points_used, 18);
  EXPECT_EQ(valid, 125);

  // With a stricter minimum (20 points) the points beside the slab, and the faces, become invalid.
  dic::StrainOptions strict;
  strict.min_points = 20;
  const dic::StrainField s2 = dic::ComputeStrain(field, {1, 1, 1}, strict);
  EXPECT_FALSE(s2.at(2, 2, 1).valid);
  EXPECT_FALSE(s2.at(2, 2, 0).valid);
  EXPECT_TRUE(std::isnan(s2.at(2, 2, 1).volumetric));
}

TEST(Strain, WritesOneCsvRowPerPoint) {
  ctdic_test::TempDir tmp;
  const auto field = MakeField({3, 3, 3}, 10, [](const std::array<double, 3>& x) {
    return std::array<double, 3>{0.0, 0.0, 0.005 * x[2]};
  });
  const dic::StrainField strain = dic::ComputeStrain(field, {0.1, 0.1, 0.1});
  dic::WriteStrainCsv(strain, tmp.file("strain.csv"));
  std::ifstream in(tmp.file("strain.csv"));
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("x,y,z,x_mm,y_mm,z_mm,valid,exx,eyy,ezz,exy,exz,eyz,vol,", 0), 0u);
  int rows = 0;
  std::string line;
  while (std::getline(in, line)) ++rows;
  EXPECT_EQ(rows, 27);
}

TEST(StrainOptions, RejectEvenOrTinyWindows) {
  dic::StrainOptions o;
  std::string why;
  EXPECT_TRUE(o.IsValid(&why));
  o.window = 4;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("--strain-window"), std::string::npos);
}

}  // namespace
