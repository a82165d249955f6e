// DVC accuracy on manufactured solutions: granular phantoms rendered exactly in both states.
#include <Eigen/Dense>
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <algorithm>
#include <cstdio>
#include <limits>

#include "dem/phantom.hpp"
#include "dic/correlation.hpp"
#include "dic/strain.hpp"
#include "foreign_scenes.hpp"

namespace {

dem::PhantomOptions GranularScene(dic::Dims dims, uint64_t seed = 7) {
  dem::PhantomOptions o;
  o.dims = dims;
  o.seed = seed;
  o.noise_sigma = 2.5;  // about 1.5 % of the grey range (air 30 .. sand 190)
  return o;
}

struct ErrorStats {
  double bias[3] = {0, 0, 0};
  double stddev[3] = {0, 0, 0};
  double converged_fraction = 0;
  int64_t converged = 0;
  int64_t candidates = 0;
};

// Errors of the converged points against the true displacement at each point.
template <typename Truth>
ErrorStats Errors(const dic::DisplacementField& field, Truth truth) {
  ErrorStats s;
  double sum[3] = {0, 0, 0};
  double sum2[3] = {0, 0, 0};
  for (const dic::PointResult& p : field.points) {
    if (p.status == dic::PointStatus::kOutOfBounds || p.status == dic::PointStatus::kOutsideSpecimen) continue;
    ++s.candidates;
    if (p.status != dic::PointStatus::kConverged) continue;
    ++s.converged;
    const std::array<double, 3> t = truth(p.position);
    for (int a = 0; a < 3; ++a) {
      const double e = p.displacement[a] - t[a];
      sum[a] += e;
      sum2[a] += e * e;
    }
  }
  const double n = static_cast<double>(s.converged);
  for (int a = 0; a < 3; ++a) {
    s.bias[a] = sum[a] / n;
    s.stddev[a] = std::sqrt(std::max(0.0, sum2[a] / n - s.bias[a] * s.bias[a]));
  }
  s.converged_fraction = s.candidates > 0 ? n / static_cast<double>(s.candidates) : 0;
  return s;
}

dic::DisplacementField CorrelateTranslation(const std::array<double, 3>& shift, dic::CorrelationSummary* summary,
                                            double gain = 1.0, double offset = 0.0) {
  const dem::PhantomOptions o = GranularScene({96, 96, 96});
  const auto grains = dem::PlaceGrains(o);
  const dic::Volume ref = dem::RenderPhantom(grains, o, nullptr, 0);
  dic::Volume def = dem::RenderPhantom(grains, o, [shift](const std::array<double, 3>&) { return shift; }, 1);
  for (int64_t i = 0; i < def.voxel_count(); ++i) def.data()[i] = static_cast<float>(gain * def.data()[i] + offset);
  dic::CorrelationOptions options;
  options.step = 10;
  return dic::Correlate(ref, def, options, summary);
}

TEST(Correlation, RecoversSubVoxelTranslationsAlongEachAxis) {
  double worst_bias = 0;
  double worst_std = 0;
  double worst_converged = 1;
  for (int axis = 0; axis < 3; ++axis) {
    for (int tenth = 0; tenth <= 10; ++tenth) {
      std::array<double, 3> shift{0, 0, 0};
      shift[axis] = 0.1 * tenth;
      dic::CorrelationSummary summary;
      const dic::DisplacementField field = CorrelateTranslation(shift, &summary);
      const ErrorStats e = Errors(field, [shift](const std::array<double, 3>&) { return shift; });
      for (int a = 0; a < 3; ++a) {
        worst_bias = std::max(worst_bias, std::abs(e.bias[a]));
        worst_std = std::max(worst_std, e.stddev[a]);
      }
      worst_converged = std::min(worst_converged, e.converged_fraction);
      EXPECT_GT(e.converged_fraction, 0.95) << "axis " << axis << " shift " << shift[axis];
      for (int a = 0; a < 3; ++a) {
        EXPECT_LT(std::abs(e.bias[a]), 0.005) << "axis " << axis << " shift " << shift[axis] << " component " << a;
        EXPECT_LT(e.stddev[a], 0.012) << "axis " << axis << " shift " << shift[axis] << " component " << a;
      }
    }
  }
}

TEST(Correlation, BrightnessAndContrastChangesLeaveAccuracyUnchanged) {
  const std::array<double, 3> shift{0.3, -0.6, 0.45};
  const dic::DisplacementField field = CorrelateTranslation(shift, nullptr, 0.6, 10.0);
  const ErrorStats e = Errors(field, [shift](const std::array<double, 3>&) { return shift; });
  EXPECT_GT(e.converged_fraction, 0.95);
  for (int a = 0; a < 3; ++a) {
    EXPECT_LT(std::abs(e.bias[a]), 0.005) << a;
    EXPECT_LT(e.stddev[a], 0.012) << a;
  }
}

TEST(Correlation, RecoversAHomogeneousOnePercentAffineStrain) {
  const dem::PhantomOptions o = GranularScene({96, 96, 96}, 11);
  const auto grains = dem::PlaceGrains(o);
  // du/dx du/dy du/dz dv/dx ... dw/dz: 1 % stretch along x, shear and contraction elsewhere.
  const std::array<double, 9> g = {0.010, 0.004, -0.003, 0.002, -0.006, 0.005, -0.004, 0.003, 0.008};
  const std::array<double, 3> c0{47.5, 47.5, 47.5};
  const auto motion = [&](const std::array<double, 3>& x) {
    std::array<double, 3> u{};
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) u[a] += g[3 * a + b] * (x[b] - c0[b]);
    }
    return u;
  };
  const dic::Volume ref = dem::RenderPhantom(grains, o, nullptr, 0);
  const dic::Volume def = dem::RenderPhantom(grains, o, motion, 1, g);
  dic::CorrelationOptions options;
  options.step = 10;
  const dic::DisplacementField field = dic::Correlate(ref, def, options);
  const ErrorStats e = Errors(field, motion);
  EXPECT_GT(e.converged_fraction, 0.95);
  for (int a = 0; a < 3; ++a) EXPECT_LT(std::abs(e.bias[a]), 0.005) << a;
  // The gradient of the measured field: a least-squares fit u = u0 + G (x - xm) over all converged
  // points (as the strain stage differentiates displacements), and the mean of the subsets' own
  // shape-function gradients.
  Eigen::Matrix3d xx = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d ux = Eigen::Matrix3d::Zero();
  Eigen::Vector3d xm = Eigen::Vector3d::Zero();
  Eigen::Vector3d um = Eigen::Vector3d::Zero();
  double shape_mean[9] = {};
  int64_t n = 0;
  for (const auto& p : field.points) {
    if (p.status != dic::PointStatus::kConverged) continue;
    ++n;
    xm += Eigen::Vector3d(p.position[0], p.position[1], p.position[2]);
    um += Eigen::Vector3d(p.displacement[0], p.displacement[1], p.displacement[2]);
    for (int k = 0; k < 9; ++k) shape_mean[k] += p.gradient[k];
  }
  xm /= static_cast<double>(n);
  um /= static_cast<double>(n);
  for (const auto& p : field.points) {
    if (p.status != dic::PointStatus::kConverged) continue;
    const Eigen::Vector3d dx = Eigen::Vector3d(p.position[0], p.position[1], p.position[2]) - xm;
    const Eigen::Vector3d du = Eigen::Vector3d(p.displacement[0], p.displacement[1], p.displacement[2]) - um;
    xx += dx * dx.transpose();
    ux += du * dx.transpose();
  }
  const Eigen::Matrix3d fitted = ux * xx.inverse();
  double worst_fit = 0;
  double worst_shape = 0;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(fitted(r, c), g[3 * r + c], 2e-4) << "fitted gradient " << r << "," << c;
      worst_fit = std::max(worst_fit, std::abs(fitted(r, c) - g[3 * r + c]));
      const double shape = shape_mean[3 * r + c] / static_cast<double>(n);
      EXPECT_NEAR(shape, g[3 * r + c], 5e-4) << "shape-function gradient " << r << "," << c;
      worst_shape = std::max(worst_shape, std::abs(shape - g[3 * r + c]));
    }
  }
  // The strain stage's local fits (3x3x3 points) agree in the median.
  const dic::StrainField strain = dic::ComputeStrain(field, {1.0, 1.0, 1.0});
  double worst_local = 0;
  for (int k = 0; k < 9; ++k) {
    std::vector<double> values;
    for (const auto& sp : strain.points) {
      if (sp.valid) values.push_back(sp.gradient[k]);
    }
    ASSERT_GT(values.size(), 300u);
    std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
    EXPECT_NEAR(values[values.size() / 2], g[k], 2e-4) << "local strain fit " << k;
    worst_local = std::max(worst_local, std::abs(values[values.size() / 2] - g[k]));
  }
}

TEST(Correlation, FollowsARigidOffsetOfTensOfVoxels) {
  const dem::PhantomOptions o = GranularScene({128, 96, 96}, 5);
  const auto grains = dem::PlaceGrains(o);
  const std::array<double, 3> shift{23.4, -12.7, 8.2};
  const dic::Volume ref = dem::RenderPhantom(grains, o, nullptr, 0);
  const dic::Volume def = dem::RenderPhantom(grains, o, [shift](const std::array<double, 3>&) { return shift; }, 1);
  dic::CorrelationOptions options;
  options.step = 10;
  dic::CorrelationSummary summary;
  const dic::DisplacementField field = dic::Correlate(ref, def, options, &summary);
  // Points whose deformed subset leaves the scan are out of bounds; the rest must be right.
  int64_t converged = 0;
  int64_t inside = 0;
  for (const auto& p : field.points) {
    bool fits = true;
    const int64_t n[3] = {128, 96, 96};
    for (int a = 0; a < 3; ++a) fits = fits && p.position[a] + shift[a] - 9 >= 1 && p.position[a] + shift[a] + 9 < n[a] - 2;
    if (!fits || p.status == dic::PointStatus::kOutsideSpecimen) continue;
    ++inside;
    if (p.status != dic::PointStatus::kConverged) continue;
    ++converged;
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(p.displacement[a], shift[a], 0.05);
  }
  EXPECT_GT(static_cast<double>(converged) / static_cast<double>(inside), 0.95);
  EXPECT_EQ(summary.rigid_offset_source, "estimated");
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(summary.rigid_offset[a], shift[a], 3.0);
}

TEST(Correlation, SeedsBeyondTheSearchWindowAreFoundOnCoarseScans) {
  const dem::PhantomOptions o = GranularScene({112, 96, 96}, 13);
  const auto grains = dem::PlaceGrains(o);
  const std::array<double, 3> shift{19.6, -6.3, 4.2};
  const dic::Volume ref = dem::RenderPhantom(grains, o, nullptr, 0);
  const dic::Volume def = dem::RenderPhantom(grains, o, [shift](const std::array<double, 3>&) { return shift; }, 1);
  dic::CorrelationOptions options;
  options.step = 10;
  options.estimate_rigid_offset = false;  // start from zero: 19.6 voxels is beyond the +-8 window
  dic::CorrelationSummary summary;
  const dic::DisplacementField field = dic::Correlate(ref, def, options, &summary);
  EXPECT_GT(summary.multiresolution_searches, 0);
  int64_t converged = 0;
  for (const auto& p : field.points) {
    if (p.status != dic::PointStatus::kConverged) continue;
    ++converged;
    for (int a = 0; a < 3; ++a) {
      EXPECT_NEAR(p.displacement[a], shift[a], 0.1) << "at " << p.position[0] << "," << p.position[1] << ","
                                                     << p.position[2] << " zncc " << p.zncc;
    }
  }
  EXPECT_GT(converged, 150);
}

TEST(Correlation, ARefinementThatMatchesWellButStopsAtTheCapIsNotSearchedAgain) {
  // With a cap of three iterations, many refinements from a neighbour's guess stop there, matched well
  // (ZNCC above the propagation threshold), as where a subset sits in a valley of the criterion (a
  // box's floor or platen): another start would only drift along it again, so they are not searched
  // again. (Searching them again, as before, took 308 FFT searches here for 136 such points.)
  const dem::PhantomOptions o = GranularScene({96, 96, 96});
  const auto grains = dem::PlaceGrains(o);
  const dic::Volume ref = dem::RenderPhantom(grains, o, nullptr, 0);
  const dic::Volume def = dem::RenderPhantom(
      grains, o,
      [](const std::array<double, 3>&) {
        return std::array<double, 3>{0.4, -0.3, 0.2};
      },
      1);
  dic::CorrelationOptions options;
  options.step = 10;
  options.max_iterations = 3;
  dic::CorrelationSummary summary;
  dic::Correlate(ref, def, options, &summary);
  const int64_t capped = summary.status_counts[static_cast<int>(dic::PointStatus::kMaxIterations)];
  EXPECT_GT(capped, 50);
  EXPECT_LT(summary.fft_searches, capped);
}

TEST(Correlation, GivesIdenticalResultsForOneAndTwoThreads) {
  const dem::PhantomOptions o = GranularScene({64, 64, 64}, 3);
  const auto grains = dem::PlaceGrains(o);
  const dic::Volume ref = dem::RenderPhantom(grains, o, nullptr, 0);
  const dic::Volume def = dem::RenderPhantom(
      grains, o, [](const std::array<double, 3>& c) { return std::array<double, 3>{0.4 + 0.01 * c[2], -0.2, 0.1}; }, 1);
  dic::CorrelationOptions options;
  options.step = 6;
  omp_set_num_threads(1);
  const dic::DisplacementField a = dic::Correlate(ref, def, options);
  omp_set_num_threads(2);
  const dic::DisplacementField b = dic::Correlate(ref, def, options);
  omp_set_num_threads(omp_get_num_procs());
  ASSERT_EQ(a.points.size(), b.points.size());
  for (size_t i = 0; i < a.points.size(); ++i) {
    ASSERT_EQ(a.points[i].status, b.points[i].status) << i;
    ASSERT_EQ(a.points[i].iterations, b.points[i].iterations) << i;
    for (int k = 0; k < 3; ++k) {
      if (std::isnan(a.points[i].displacement[k])) {
        ASSERT_TRUE(std::isnan(b.points[i].displacement[k]));
      } else {
        ASSERT_EQ(a.points[i].displacement[k], b.points[i].displacement[k]) << i;
      }
    }
  }
}

TEST(Correlation, RoiBoundsThePointCentresInclusively) {
  dic::Volume ref = dem::RenderPhantom(dem::PlaceGrains(GranularScene({192, 192, 192})), GranularScene({192, 192, 192}));
  dic::CorrelationOptions options;
  options.step = 10;
  options.roi = dic::GridRegion{{20, 20, 20}, {170, 170, 170}};
  options.max_iterations = 1;  // the grid is what is tested here
  const dic::DisplacementField field = dic::Correlate(ref, ref, options);
  EXPECT_EQ(field.grid, (std::array<int64_t, 3>{16, 16, 16}));
  EXPECT_EQ(field.points.size(), 4096u);
  EXPECT_EQ(field.points.back().position, (std::array<double, 3>{170, 170, 170}));
}

TEST(Correlation, AScanWithoutTextureGivesLowTextureEverywhere) {
  dic::Volume flat({48, 48, 48});
  for (int64_t i = 0; i < flat.voxel_count(); ++i) flat.data()[i] = 100.0f;
  dic::Volume faint = flat;  // noise of 0.2 grey levels: below any usable texture
  for (int64_t i = 0; i < faint.voxel_count(); ++i) faint.data()[i] += 0.2f * static_cast<float>(std::sin(i * 12.9898) > 0 ? 1 : -1);
  dic::CorrelationOptions options;
  options.step = 8;
  for (const dic::Volume* v : {&flat, &faint}) {
    dic::CorrelationSummary summary;
    const dic::DisplacementField field = dic::Correlate(*v, *v, options, &summary);
    for (const auto& p : field.points) {
      if (p.status == dic::PointStatus::kOutOfBounds) continue;
      EXPECT_EQ(p.status, dic::PointStatus::kLowTexture);
      EXPECT_TRUE(std::isnan(p.displacement[0]));
    }
    EXPECT_GT(summary.status_counts[static_cast<int>(dic::PointStatus::kLowTexture)], 0);
  }
}

TEST(Correlation, NonFiniteVoxelsAreMaskedNotPropagated) {
  const dem::PhantomOptions o = GranularScene({64, 64, 64}, 9);
  const auto grains = dem::PlaceGrains(o);
  dic::Volume ref = dem::RenderPhantom(grains, o, nullptr, 0);
  dic::Volume def = dem::RenderPhantom(grains, o, [](const std::array<double, 3>&) {
    return std::array<double, 3>{0.5, 0.25, -0.3};
  }, 1);
  for (int64_t z = 0; z < 20; ++z) {
    for (int64_t y = 0; y < 64; ++y) {
      for (int64_t x = 0; x < 64; ++x) ref(x, y, z) = std::numeric_limits<float>::quiet_NaN();
    }
  }
  def(30, 30, 40) = std::numeric_limits<float>::infinity();
  dic::CorrelationOptions options;
  options.step = 8;
  const dic::DisplacementField field = dic::Correlate(ref, def, options);
  int64_t converged = 0;
  for (const auto& p : field.points) {
    if (p.position[2] + 7 < 20) {
      EXPECT_EQ(p.status, dic::PointStatus::kOutsideSpecimen) << p.position[2];
    }
    if (p.status != dic::PointStatus::kConverged) continue;
    ++converged;
    EXPECT_TRUE(std::isfinite(p.displacement[0]));
    if (p.position[2] - 9 > 20) {
      EXPECT_NEAR(p.displacement[0], 0.5, 0.05);
    }
  }
  EXPECT_GT(converged, 20);
}

// A soil of ellipsoidal grains, made another way than the phantoms, translated by `shift`; with
// `margin`, no grain reaches within a few voxels of the faces (air there, as where a specimen ends
// inside the field of view).
struct TranslatedSoil {
  dic::Volume reference;
  dic::Volume deformed;
};
TranslatedSoil TranslateSoil(dic::Dims dims, const std::array<double, 3>& shift, bool margin, uint64_t noise_seed,
                             uint64_t seed = 3) {
  ctdic_test::EllipsoidSoilOptions o;
  o.seed = seed;
  const double n[3] = {static_cast<double>(dims.nx), static_cast<double>(dims.ny), static_cast<double>(dims.nz)};
  for (int a = 0; a < 3; ++a) {
    o.lo[a] = margin ? 12.0 : -10.0;
    o.hi[a] = margin ? n[a] - 12.0 : n[a] + 10.0;
  }
  const ctdic_test::EllipsoidSoil soil(o);
  TranslatedSoil t;
  t.reference = ctdic_test::SampleScene(dims, [&](double x, double y, double z) { return soil(x, y, z); }, 3.0,
                                        2 * noise_seed);
  t.deformed = ctdic_test::SampleScene(
      dims, [&](double x, double y, double z) { return soil(x - shift[0], y - shift[1], z - shift[2]); }, 3.0,
      2 * noise_seed + 1);
  return t;
}

TEST(Correlation, PointsUpToTheFacesAreRightOrFlagged) {
  // The default grid: subsets to within 2 voxels of every face. Near a face where the grains stop, a
  // subset is textured on one side only; its answer then moves with noise far more than its Hessian
  // says, and either its sigma_u says so or it is refused.
  const std::array<double, 3> shift{0.37, -0.23, 0.41};
  for (const bool margin : {false, true}) {
    SCOPED_TRACE(margin ? "grains kept off the faces" : "grains through the faces");
    const TranslatedSoil scene = TranslateSoil({112, 112, 112}, shift, margin, 1);
    dic::CorrelationOptions options;
    options.step = 8;
    options.estimate_rigid_offset = false;
    dic::CorrelationSummary summary;
    const dic::DisplacementField field = dic::Correlate(scene.reference, scene.deformed, options, &summary);
    double sum2 = 0.0;
    double normalised2 = 0.0;
    double worst = 0.0;
    int64_t ok = 0;
    int64_t at_faces = 0;
    int64_t ok_at_faces = 0;
    for (const dic::PointResult& p : field.points) {
      // How close the subset's edge comes to a face (voxels).
      const int half = options.subset / 2;
      const double last = static_cast<double>(scene.reference.nx() - 1);  // the scan is a cube
      double to_face = 1e9;
      for (int a = 0; a < 3; ++a) to_face = std::min({to_face, p.position[a] - half, last - p.position[a] - half});
      const bool face = to_face < 3;
      at_faces += face;
      if (p.status != dic::PointStatus::kConverged) continue;
      ok_at_faces += face;
      double e2 = 0.0;
      for (int a = 0; a < 3; ++a) e2 += (p.displacement[a] - shift[a]) * (p.displacement[a] - shift[a]);
      sum2 += e2;
      normalised2 += e2 / (3.0 * p.predicted_error * p.predicted_error);
      worst = std::max(worst, std::sqrt(e2));
      ++ok;
    }
    ASSERT_GT(ok, 1000);
    const double rms = std::sqrt(sum2 / static_cast<double>(ok));
    const double z = std::sqrt(normalised2 / static_cast<double>(ok));
    EXPECT_LT(worst, 0.1);
    EXPECT_LT(rms, 0.02);
    // sigma_u is the largest component's deviation: the errors, component by component, stay within it.
    EXPECT_LT(z, 1.0);
    // Most points at the faces are measured: only those the texture does not determine are refused.
    EXPECT_GT(static_cast<double>(ok_at_faces) / static_cast<double>(at_faces), 0.6);
    // A point that converges only after many times the usual iterations has a criterion that curves
    // less than its texture says: such points are the refused ones, not the ok ones.
    EXPECT_LE(summary.slow_converged, 2);
  }
}

TEST(Correlation, PredictedErrorMatchesTheScatterOverNoiseEvenForASubsetPartlyInAir) {
  // Subsets inside the soil, partly and mostly in the air above it (grain centres end at z = 22), each
  // correlated on 30 noise realisations of the same scenes: the spread of the answers against sigma_u.
  // sigma_u must never understate the spread; where a subset is measurable it must be close to it, and
  // where it is not, it must say so (above max_predicted_error, so that the point is refused).
  const std::array<double, 3> shift{0.3, -0.2, 0.25};
  ctdic_test::EllipsoidSoilOptions o;
  o.lo = {-10, -10, -10};
  o.hi = {58, 58, 22};
  o.seed = 8;
  const ctdic_test::EllipsoidSoil soil(o);
  const dic::Dims dims{48, 48, 48};
  const dic::CorrelationOptions defaults;
  for (const int64_t z : {14, 26, 30}) {
    SCOPED_TRACE(z);
    const std::array<int64_t, 3> point{24, 24, z};
    std::array<double, 3> sum{}, sum2{};
    std::vector<double> predicted;
    for (uint64_t realisation = 0; realisation < 30; ++realisation) {
      const dic::Volume ref = ctdic_test::SampleScene(
          dims, [&](double x, double y, double zz) { return soil(x, y, zz); }, 3.0, 100 + 2 * realisation);
      const dic::Volume def = ctdic_test::SampleScene(
          dims, [&](double x, double y, double zz) { return soil(x - shift[0], y - shift[1], zz - shift[2]); }, 3.0,
          101 + 2 * realisation);
      dic::CorrelationOptions options;
      options.roi = dic::GridRegion{point, point};
      options.estimate_rigid_offset = false;
      options.max_predicted_error = std::numeric_limits<double>::infinity();  // measure it, however poorly determined
      options.min_specimen_fraction = 0.0;
      const dic::PointResult r = dic::Correlate(ref, def, options).points.at(0);
      if (r.status != dic::PointStatus::kConverged) continue;
      for (int a = 0; a < 3; ++a) {
        sum[a] += r.displacement[a];
        sum2[a] += r.displacement[a] * r.displacement[a];
      }
      predicted.push_back(r.predicted_error);
    }
    const auto n = static_cast<double>(predicted.size());
    ASSERT_GE(n, 25);
    double spread = 0.0;  // the largest component's standard deviation over the realisations
    for (int a = 0; a < 3; ++a) spread = std::max(spread, std::sqrt(sum2[a] / n - (sum[a] / n) * (sum[a] / n)));
    std::sort(predicted.begin(), predicted.end());
    const double median = predicted[predicted.size() / 2];
    const auto refused = std::count_if(predicted.begin(), predicted.end(),
                                       [&](double e) { return e > defaults.max_predicted_error; });
    EXPECT_GT(median, 0.75 * spread);
    if (spread < defaults.max_predicted_error) {
      EXPECT_LT(median, 1.6 * spread);
    } else {
      EXPECT_GE(static_cast<double>(refused), 0.8 * n);
    }
  }
}

TEST(CorrelationOptions, RejectOutOfRangeValuesWithTheOptionName) {
  dic::CorrelationOptions o;
  std::string why;
  EXPECT_TRUE(o.IsValid(&why));
  o.subset = 14;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("--subset"), std::string::npos);
  o = dic::CorrelationOptions();
  o.step = 0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("--step"), std::string::npos);
}

TEST(PointStatus, NamesRoundTrip) {
  for (int k = 0; k < dic::kPointStatusCount; ++k) {
    dic::PointStatus s{};
    ASSERT_TRUE(dic::PointStatusFromString(dic::ToString(static_cast<dic::PointStatus>(k)), &s));
    EXPECT_EQ(static_cast<int>(s), k);
  }
  EXPECT_STREQ(dic::ToString(dic::PointStatus::kOutsideSpecimen), "outside_specimen");
}

}  // namespace
