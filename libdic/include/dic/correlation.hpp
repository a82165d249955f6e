// Digital volume correlation: the displacement of the material at every point of a regular grid,
// between a reference and a deformed scan.
//
// Per point (the subset: S^3 voxels centred on the point):
// 1. Integer search: zero-normalised cross-correlation of the subset over a window of +-R voxels
//    around an initial guess, by FFT (FFTW); the ZNCC map's peak gives the integer displacement.
// 2. Sub-voxel refinement: inverse-compositional Gauss-Newton (IC-GN) with the first-order shape
//    function (12 parameters: u, v, w and their 9 gradients) minimising the zero-normalised sum of
//    squared differences (ZNSSD, invariant to an affine change of grey levels between scans),
//        C(p) = sum_i [ (f_i - fm) / df - (g(W(x_i; p)) - gm) / dg ]^2,  ZNCC = 1 - C / 2,
//    with the reference gradients, Jacobian and Hessian precomputed once per subset, and the deformed
//    scan interpolated by cubic B-splines (prefiltered coefficients, exact interpolation).
//    Update: W(p) <- W(p) o W(dp)^-1. Convergence: the update moves the subset's edge by less than
//    `convergence` voxels, |dp|_edge = sqrt(du^2 + dv^2 + dw^2 + h^2 * sum(d grad^2)) with h = S / 2.
//
// Guesses come from a global rigid offset of the scans (coarse FFT registration), then from converged
// neighbours: points are solved in waves outward from seeds, each taking the displacement (and its
// gradient) of its best-correlated solved neighbour (reliability-guided propagation); a point whose
// refinement from that guess fails is searched again by FFT. Seeds that fail at full resolution are
// searched on 2x and 4x downsampled scans (multi-resolution) for displacements beyond the window.
// Every wave is solved in parallel and each point depends only on its guess, so the result is the
// same for any thread count.
//
// References:
//   B. Pan, K. Li, W. Tong, "Fast, robust and accurate digital image correlation calculation without
//     redundant computations", Exp. Mech. 53 (2013) 1277-1289, doi:10.1007/s11340-013-9717-6 (IC-GN).
//   B. Pan, B. Wang, D. Wu, G. Lubineau, "An efficient and accurate 3D displacements tracking strategy
//     for digital volume correlation", Opt. Lasers Eng. 58 (2014) 126-135,
//     doi:10.1016/j.optlaseng.2014.02.003 (3-D IC-GN with FFT initial guesses).
//   B. Pan, "Reliability-guided digital image correlation for image deformation measurement",
//     Appl. Opt. 48 (2009) 1535-1542, doi:10.1364/AO.48.001535 (propagation from reliable neighbours).
//   M. Unser, "Splines: a perfect fit for signal and image processing", IEEE Signal Process. Mag. 16
//     (1999) 22-38, doi:10.1109/79.799930 (cubic B-spline prefilter and interpolation).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "dic/volume.hpp"

namespace dic {

// The outcome of one correlation point.
enum class PointStatus {
  kConverged,        // IC-GN converged and ZNCC >= min_zncc
  kMaxIterations,    // IC-GN hit the iteration cap
  kLowTexture,       // too little grey-level variation, or an ill-conditioned Hessian
  kOutOfBounds,      // the subset (reference or warped) leaves the scan
  kOutsideSpecimen,  // the subset lies mostly outside the specimen (air, walls, masked voxels)
  kLowCorrelation,   // converged, but ZNCC < min_zncc
};
constexpr int kPointStatusCount = 6;
// "converged", "max_iterations", "low_texture", "out_of_bounds", "outside_specimen", "low_correlation".
const char* ToString(PointStatus status);
bool PointStatusFromString(const std::string& name, PointStatus* status);

// Inclusive bounds of the point centres, in reference voxels.
struct GridRegion {
  std::array<int64_t, 3> lo{0, 0, 0};
  std::array<int64_t, 3> hi{0, 0, 0};
};
// Parses "X0:X1,Y0:Y1,Z0:Z1"; false if malformed or any lo > hi.
bool ParseGridRegion(const std::string& text, GridRegion* region);

// Raised whenever a change makes the same scans and options give other results (points, statuses,
// box motion): kept results made by another revision are made again (ct-dic explain's measurements).
// 2: a well-matched refinement stopped at max_iterations is not searched again.
// 3: a refinement that cannot converge by the cap stops early; the boxes' registration samples a
//    quarter of the wall voxels on its smoothed levels.
// 4: that forecast only after ten iterations.
// 5: the noise from fourth differences; the predicted error counts the noise of the reference's
//    gradients (subsets textured on one side become low texture); box walls found by their spread beside
//    the soil's and their plate shape; without walls, the upper box's z and tilt are the lower box's.
constexpr int kCorrelationRevision = 5;

struct CorrelationOptions {
  int subset = 15;           // voxels per side, odd
  int step = 15;             // voxels between grid points
  std::optional<GridRegion> roi;  // default: every point whose subset fits in the reference scan
  int search_radius = 8;     // voxels, +- around the guess in the FFT integer search
  int max_iterations = 50;   // IC-GN cap
  // Gaussian smoothing of both scans before correlating (voxels; 0: none). The same filter on both
  // scans leaves displacements unbiased and lowers the noise; it costs two more float volumes.
  double smoothing = 0.0;
  double convergence = 1e-3;  // voxels: |dp| at the subset edge below which IC-GN stops
  double min_zncc = 0.8;     // below this a converged point is "low correlation"
  // Below this ZNCC a neighbour's result is not used as a guess, and a refinement from a guess is
  // retried with an FFT search (one that matched better but did not converge is not: it stopped at
  // max_iterations in a valley of the criterion, which another start would drift along again).
  double propagation_zncc = 0.9;
  // Subset grey-level standard deviation below which a point is "low texture", in grey levels; unset:
  // 0.4 % of the reference's robust grey range (0.5 to 99.5 percentile), at least 0.5.
  std::optional<double> min_subset_stddev;
  // A subset with fewer specimen voxels than this share is "outside specimen". Specimen voxels: those
  // brighter than halfway between the reference's air peak and its Otsu threshold (any solid phase),
  // or the non-zero voxels of `mask`. Non-finite voxels are never specimen. A scan without contrast
  // (robust grey range under 10 x the low-texture threshold) is all specimen.
  double min_specimen_fraction = 0.15;
  // A point whose displacement the subset's texture determines worse than this is "low texture": the
  // predicted standard deviation from image noise, sigma_u = sigma_n sqrt(2 (H_s^-1 H H_s^-1)_uu) for
  // the Gauss-Newton Hessian H of raw grey levels and H_s = H less the noise the reference's gradients
  // carry, with sigma_n estimated from the reference scan (voxels). Subsets partly in air or textured
  // on one side only, whose answer noise moves far more than H^-1 says, are caught by it.
  double max_predicted_error = 0.05;
  const Volume* mask = nullptr;  // optional, same dimensions as the reference
  // Optional (x, y) columns, nx * ny of them, whose voxels are never specimen: the box walls found by
  // RegisterBoxWalls (box_motion.hpp), which move with their box, not with the soil.
  const std::vector<uint8_t>* excluded_columns = nullptr;
  // Initial displacement guess (voxels) for the seeds; unset: estimated by coarse FFT registration.
  std::optional<std::array<double, 3>> initial_guess;
  bool estimate_rigid_offset = true;  // when initial_guess is unset; false: start from zero
  // Two boxes (see box_motion.hpp): seeds and isolated points below `plane_z` start from `below`, the
  // others from `above` (voxels); overrides initial_guess and the rigid offset.
  struct TwoBoxGuess {
    double plane_z = 0.0;
    std::array<double, 3> below{};
    std::array<double, 3> above{};
  };
  std::optional<TwoBoxGuess> two_box_guess;

  bool IsValid(std::string* why) const;
};

struct PointResult {
  std::array<double, 3> position{};      // reference voxel coordinates of the point (x, y, z)
  std::array<double, 3> displacement{};  // voxels; NaN unless converged or low correlation
  std::array<double, 9> gradient{};      // du/dx du/dy du/dz dv/dx ... dw/dz; NaN as displacement
  double zncc = 0.0;                     // NaN when not computed
  double predicted_error = 0.0;          // voxels, from noise and texture (see max_predicted_error); NaN if unknown
  int iterations = 0;
  PointStatus status = PointStatus::kOutOfBounds;
};

struct DisplacementField {
  std::array<int64_t, 3> grid{0, 0, 0};   // points along x, y, z
  std::array<int64_t, 3> origin{0, 0, 0};  // first point centre (voxels)
  int step = 0;
  std::vector<PointResult> points;  // x fastest, then y, then z

  const PointResult& at(int64_t i, int64_t j, int64_t k) const {
    return points[static_cast<std::size_t>(i + grid[0] * (j + grid[1] * k))];
  }
};

struct CorrelationSummary {
  std::array<int64_t, kPointStatusCount> status_counts{};
  std::array<double, 3> rigid_offset{};  // the seeds' initial guess (voxels)
  std::string rigid_offset_source;       // "estimated", "given", "none"
  double specimen_threshold = 0.0;       // grey level above which a reference voxel is specimen
  double min_subset_stddev = 0.0;        // the low-texture threshold used (grey levels)
  double noise_sigma = 0.0;              // estimated noise of the reference scan (grey levels)
  int64_t seeds = 0;
  int64_t fft_searches = 0;
  int64_t multiresolution_searches = 0;
  double mean_iterations = 0.0;
  double median_iterations = 0.0;  // of the converged points
  // Converged points whose refinement took more than kSlowIterations times the median (and at least
  // 10 iterations): a subset whose criterion curves less than its texture suggests, its sigma_u wide.
  int64_t slow_converged = 0;
  // Seconds per stage: "smooth" (with smoothing), "mask", "prefilter", "rigid_offset", "seeds",
  // "propagation".
  std::vector<std::pair<std::string, double>> stage_seconds;
  double total_seconds = 0.0;
  int threads = 1;
};

constexpr double kSlowIterations = 4.0;

using CorrelationProgress = std::function<void(int64_t done, int64_t total)>;

// Correlates `reference` against `deformed` (same dimensions where the grid needs them). Throws
// std::invalid_argument for invalid options or volumes that do not fit them.
DisplacementField Correlate(const Volume& reference, const Volume& deformed, const CorrelationOptions& options,
                            CorrelationSummary* summary = nullptr, const CorrelationProgress& progress = nullptr);

}  // namespace dic
