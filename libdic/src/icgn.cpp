#include "detail/icgn.hpp"

#include <Eigen/LU>
#include <cmath>
#include <limits>

namespace dic::detail {
namespace {

using Matrix4 = Eigen::Matrix4d;

// The warp of relative coordinates d -> (I + G) d + t as a 4x4 matrix.
Matrix4 WarpMatrix(const ShapeParameters& p) {
  Matrix4 m = Matrix4::Identity();
  for (int r = 0; r < 3; ++r) {
    m(r, 3) = p[static_cast<std::size_t>(4 * r)];
    for (int c = 0; c < 3; ++c) m(r, c) += p[static_cast<std::size_t>(4 * r + 1 + c)];
  }
  return m;
}

ShapeParameters FromMatrix(const Matrix4& m) {
  ShapeParameters p{};
  for (int r = 0; r < 3; ++r) {
    p[static_cast<std::size_t>(4 * r)] = m(r, 3);
    for (int c = 0; c < 3; ++c) p[static_cast<std::size_t>(4 * r + 1 + c)] = m(r, c) - (r == c ? 1.0 : 0.0);
  }
  return p;
}

// The predicted random error (voxels, largest displacement component) of IC-GN's answer for a subset of
// `size`^3 voxels with Gauss-Newton Hessian `h` of its normalised Jacobian, each scan's noise being
// `noise` in normalised grey levels (sigma_n / norm).
//
// The reference's gradients carry noise too: the 4th-order stencil passes power kappa noise^2 per axis,
// kappa = (1 + 64 + 64 + 1) / 144, and H counts it as texture. What the images determine is
// H_s = H - kappa noise^2 (I_3 (x) M), M the subset's moments of (1, x, y, z), and the fixed point of
// IC-GN (sum J e = 0) moves with the noise as H_s^-1 J e: its covariance is the sandwich
// 2 noise^2 H_s^-1 H H_s^-1. Where noise makes up much of H (a subset partly in air, or textured on
// one side) that is far wider than 2 noise^2 H^-1, and IC-GN converges slowly along the same
// directions (its steps are H^-1 b where the criterion curves as H_s). Where H_s is not positive
// definite the subset does not determine its displacement at all: the error is infinite.
double PredictedError(const Eigen::Matrix<double, 12, 12>& h, int size, double noise) {
  constexpr double kStencilNoisePower = 130.0 / 144.0;
  const int half = size / 2;
  double second_moment = 0.0;  // sum of x^2 along one axis
  for (int x = -half; x <= half; ++x) second_moment += static_cast<double>(x) * x;
  const double n = static_cast<double>(size);
  Eigen::Matrix4d moments = Eigen::Matrix4d::Zero();  // of (1, x, y, z); the odd ones vanish
  moments(0, 0) = n * n * n;
  for (int a = 1; a < 4; ++a) moments(a, a) = second_moment * n * n;
  Eigen::Matrix<double, 12, 12> information = h;
  for (int a = 0; a < 3; ++a) information.block<4, 4>(4 * a, 4 * a) -= kStencilNoisePower * noise * noise * moments;
  const Eigen::LLT<Eigen::Matrix<double, 12, 12>> llt(information);
  if (llt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
  const Eigen::Matrix<double, 12, 12> inverse = llt.solve(Eigen::Matrix<double, 12, 12>::Identity());
  const Eigen::Matrix<double, 12, 12> covariance = inverse * h * inverse;
  double worst = 0.0;
  for (int k = 0; k < 12; k += 4) worst = std::max(worst, covariance(k, k));
  return noise * std::sqrt(2.0 * worst);
}

}  // namespace

ShapeParameters MakeShape(const std::array<double, 3>& displacement, const std::array<double, 9>& gradient) {
  ShapeParameters p{};
  for (int r = 0; r < 3; ++r) {
    p[static_cast<std::size_t>(4 * r)] = displacement[static_cast<std::size_t>(r)];
    for (int c = 0; c < 3; ++c) p[static_cast<std::size_t>(4 * r + 1 + c)] = gradient[static_cast<std::size_t>(3 * r + c)];
  }
  return p;
}

PointStatus PrepareReference(const VoxelReader& reference, const std::array<int64_t, 3>& centre, int size,
                             double min_stddev, double noise_sigma, ReferenceSubset* out) {
  const int h = size / 2;
  const Dims& d = reference.volume->dims();
  const int64_t n[3] = {d.nx, d.ny, d.nz};
  for (int a = 0; a < 3; ++a) {
    if (centre[a] - h - 2 < 0 || centre[a] + h + 2 > n[a] - 1) return PointStatus::kOutOfBounds;
  }
  out->size = size;
  out->centre = centre;
  const std::size_t count = static_cast<std::size_t>(size) * size * size;
  out->f.resize(count);
  out->gx.resize(count);
  out->gy.resize(count);
  out->gz.resize(count);
  // The subset and its two-voxel margin, non-finite voxels filled, copied once so that the
  // differences below read contiguous rows.
  const int span = size + 4;
  out->block.resize(static_cast<std::size_t>(span) * span * span);
  const float* data = reference.volume->data();
  const float fill = reference.fill;
  float* block = out->block.data();
  for (int z = 0; z < span; ++z) {
    for (int y = 0; y < span; ++y) {
      const float* row = data + reference.volume->index(centre[0] - h - 2, centre[1] - h - 2 + y, centre[2] - h - 2 + z);
      float* to = block + (static_cast<std::size_t>(z) * span + y) * span;
#pragma omp simd
      for (int x = 0; x < span; ++x) to[x] = std::isfinite(row[x]) ? row[x] : fill;
    }
  }
  const std::ptrdiff_t sy = span;
  const std::ptrdiff_t sz = static_cast<std::ptrdiff_t>(span) * span;
  std::size_t i = 0;
  for (int z = 0; z < size; ++z) {
    for (int y = 0; y < size; ++y, i += static_cast<std::size_t>(size)) {
      const float* c = block + (z + 2) * sz + (y + 2) * sy + 2;
      float* f = out->f.data() + i;
      float* gx = out->gx.data() + i;
      float* gy = out->gy.data() + i;
      float* gz = out->gz.data() + i;
      // 4th-order central differences: (f[-2] - 8 f[-1] + 8 f[1] - f[2]) / 12.
#pragma omp simd
      for (int x = 0; x < size; ++x) {
        const float* v = c + x;
        f[x] = v[0];
        gx[x] = static_cast<float>((v[-2] - 8.0 * v[-1] + 8.0 * v[1] - v[2]) / 12.0);
        gy[x] = static_cast<float>((v[-2 * sy] - 8.0 * v[-sy] + 8.0 * v[sy] - v[2 * sy]) / 12.0);
        gz[x] = static_cast<float>((v[-2 * sz] - 8.0 * v[-sz] + 8.0 * v[sz] - v[2 * sz]) / 12.0);
      }
    }
  }
  double sum = 0.0;
  for (const float v : out->f) sum += v;
  const double mean = sum / static_cast<double>(count);
  double ss = 0.0;
  for (float v : out->f) ss += (v - mean) * (v - mean);
  out->stddev = std::sqrt(ss / static_cast<double>(count));
  if (!(out->stddev >= min_stddev) || ss <= 0.0) return PointStatus::kLowTexture;
  const double inv_norm = 1.0 / std::sqrt(ss);
  // Gauss-Newton Hessian H = sum J^T J with J = (gx, gx x, gx y, gx z, gy, ..., gz z): every entry is a
  // moment sum of a gradient product g_a g_b times a monomial of degree <= 2 in (x, y, z).
  double moments[6][10] = {};
  NormaliseFor(ActiveSimdPath())(out, mean, inv_norm, moments);
  // Monomial index of m_c * m_d for m = (1, x, y, z), and product index of g_a * g_b.
  constexpr int kMonomial[4][4] = {{0, 1, 2, 3}, {1, 4, 5, 6}, {2, 5, 7, 8}, {3, 6, 8, 9}};
  constexpr int kProduct[3][3] = {{0, 1, 2}, {1, 3, 4}, {2, 4, 5}};
  for (int a = 0; a < 3; ++a) {
    for (int c = 0; c < 4; ++c) {
      for (int b = 0; b < 3; ++b) {
        for (int e = 0; e < 4; ++e) out->hessian(4 * a + c, 4 * b + e) = moments[kProduct[a][b]][kMonomial[c][e]];
      }
    }
  }
  out->cholesky.compute(out->hessian);
  if (out->cholesky.info() != Eigen::Success) return PointStatus::kLowTexture;
  // Conditioning from the Cholesky factor's diagonal (a cheap bound on the eigenvalue spread).
  const auto diag = out->cholesky.matrixLLT().diagonal();
  const double lo = diag.minCoeff();
  const double hi = diag.maxCoeff();
  if (!(lo > 0.0) || (lo * lo) / (hi * hi) < 1e-10) return PointStatus::kLowTexture;
  out->predicted_error = PredictedError(out->hessian, size, noise_sigma * inv_norm);
  return PointStatus::kConverged;
}

Refinement RefineIcgn(const ReferenceSubset& subset, const BSplineVolume& deformed, const ShapeParameters& initial,
                      int max_iterations, double convergence, IcgnScratch* scratch) {
  Refinement result;
  result.p = initial;
  const int size = subset.size;
  const int h = size / 2;
  const double cx = static_cast<double>(subset.centre[0]);
  const double cy = static_cast<double>(subset.centre[1]);
  const double cz = static_cast<double>(subset.centre[2]);
  const EvaluateFunction evaluate = EvaluateFor(ActiveSimdPath());
  WarpedSubset in;
  in.subset = &subset;
  in.deformed = &deformed;
  in.centre[0] = cx;
  in.centre[1] = cy;
  in.centre[2] = cz;
  Matrix4 warp = WarpMatrix(initial);
  constexpr int kRatios = 5;         // the last steps' sizes, the last four ratios between them
  constexpr int kForecastFrom = 10;  // iterations before the first forecast
  std::array<double, kRatios> norms{};

  for (int iteration = 1; iteration <= max_iterations; ++iteration) {
    result.iterations = iteration;
    // The warped subset must stay where the B-spline is defined: its corners bound it (affine warp).
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector4d d((corner & 1) ? h : -h, (corner & 2) ? h : -h, (corner & 4) ? h : -h, 1.0);
      const Eigen::Vector4d q = warp * d;
      if (!deformed.Inside(cx + q(0), cy + q(1), cz + q(2))) {
        result.status = PointStatus::kOutOfBounds;
        return result;
      }
    }
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) in.warp[r][c] = warp(r, c);
    }
    Eigen::Matrix<double, 12, 1> b;
    double criterion = 0.0;
    if (!evaluate(in, scratch, b.data(), &criterion)) {
      result.status = PointStatus::kLowTexture;
      return result;
    }
    result.zncc = 1.0 - 0.5 * criterion;
    const Eigen::Matrix<double, 12, 1> dp = -subset.cholesky.solve(b);
    ShapeParameters step{};
    for (int k = 0; k < 12; ++k) step[static_cast<std::size_t>(k)] = dp(k);
    warp = warp * WarpMatrix(step).inverse();
    result.p = FromMatrix(warp);
    double norm2 = 0.0;
    for (int k = 0; k < 12; ++k) {
      const double scale = (k % 4 == 0) ? 1.0 : static_cast<double>(h);
      norm2 += dp(k) * dp(k) * scale * scale;
    }
    if (!std::isfinite(norm2)) {
      result.status = PointStatus::kLowTexture;
      return result;
    }
    const double norm = std::sqrt(norm2);
    if (norm < convergence) {
      result.status = PointStatus::kConverged;
      return result;
    }
    // Past the first steps the step shrinks by a roughly steady ratio. After ten iterations a
    // refinement stops here, as at the cap, when its step would still be ten times the tolerance at
    // the cap, even at the best of its last four ratios, or when it has not shrunk in four steps: a
    // subset against a box's floor or platen creeps along a valley of the criterion, and used up the
    // cap (a tenth of the points of the full-size concealed case, over half of the iterations).
    // Ratios can fall as a refinement nears its answer, hence the factor and the ten: on that case's
    // four increments 1 of about 16,000 converged points (at 46 iterations) stops short, and on the
    // sheared box-wall phantom 1 of 86 (at 47); forecasting from the sixth iteration, 1 more there
    // (at 34).
    norms[static_cast<std::size_t>(iteration % kRatios)] = norm;
    if (iteration > kForecastFrom) {
      double ratio = 1e300;
      for (int k = 0; k < kRatios - 1; ++k) {
        const double now = norms[static_cast<std::size_t>((iteration - k) % kRatios)];
        const double before = norms[static_cast<std::size_t>((iteration - k - 1 + kRatios) % kRatios)];
        ratio = std::min(ratio, now / before);
      }
      if (ratio >= 1.0 || norm * std::pow(ratio, max_iterations - iteration) > 10.0 * convergence) {
        result.status = PointStatus::kMaxIterations;
        return result;
      }
    }
  }
  result.status = PointStatus::kMaxIterations;
  return result;
}

}  // namespace dic::detail
