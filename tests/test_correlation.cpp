// DVC accuracy on manufactured solutions: granular phantoms rendered exactly in both states.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstdio>

#include "dem/phantom.hpp"
#include "dic/correlation.hpp"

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
  std::printf("sub-voxel translations: worst |bias| %.4f, worst std %.4f voxel, worst converged share %.3f\n",
              worst_bias, worst_std, worst_converged);
}

}  // namespace
