// The correlation of a grid of points: seeds, reliability-guided waves, statuses.
#include "dic/correlation.hpp"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <functional>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "detail/bspline.hpp"
#include "detail/fft_search.hpp"
#include "detail/gaussian.hpp"
#include "detail/grey_levels.hpp"
#include "detail/icgn.hpp"
#include "detail/rigid_offset.hpp"

namespace dic {
namespace {

using detail::EstimateNoise;
using detail::FftSearch;
using detail::Percentile;
using detail::SpecimenThreshold;
using detail::ReferenceSubset;
using detail::Refinement;
using detail::ShapeParameters;
using detail::VoxelReader;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kRetryRadius = 3;  // voxels: FFT search around a neighbour's guess that failed to refine

const char* kStatusNames[kPointStatusCount] = {"converged",    "max_iterations",   "low_texture",
                                               "out_of_bounds", "outside_specimen", "low_correlation"};

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Per-thread state: FFT plans and buffers, the reference subset, IC-GN scratch.
struct Workspace {
  Workspace(int subset, int radius) : full(subset, radius), retry(subset, kRetryRadius) {}
  FftSearch full;
  FftSearch retry;
  ReferenceSubset reference;
  detail::IcgnScratch scratch;
};

// Everything the point solver reads; shared, read-only while points are solved.
struct Problem {
  const CorrelationOptions* options = nullptr;
  VoxelReader reference;
  VoxelReader deformed;
  const detail::BSplineVolume* spline = nullptr;
  double min_stddev = 0.0;
  double noise_sigma = 0.0;
  std::array<double, 3> rigid_offset{};
  std::atomic<int64_t> fft_searches{0};
  std::atomic<int64_t> multiresolution_searches{0};
};

// No displacement and no gradient: NaN, never zeros.
void ClearMeasurement(PointResult* r) {
  r->displacement = {kNaN, kNaN, kNaN};
  r->gradient.fill(kNaN);
}

bool IsGood(const Refinement& r, double zncc) { return r.status == PointStatus::kConverged && r.zncc >= zncc; }

// The better of two refinements: converged before anything else, then the higher ZNCC.
const Refinement& Better(const Refinement& a, const Refinement& b) {
  const bool ca = a.status == PointStatus::kConverged;
  const bool cb = b.status == PointStatus::kConverged;
  if (ca != cb) return ca ? a : b;
  return b.zncc > a.zncc ? b : a;
}

enum class GuessKind { kSeed, kNeighbour, kIndependent };

class PointSolver {
 public:
  explicit PointSolver(Problem* problem) : problem_(problem) {}

  PointResult Solve(const std::array<int64_t, 3>& centre, const ShapeParameters& guess, GuessKind kind, Workspace* ws) {
    PointResult result;
    result.position = {static_cast<double>(centre[0]), static_cast<double>(centre[1]), static_cast<double>(centre[2])};
    const CorrelationOptions& o = *problem_->options;
    PointStatus prepared = detail::PrepareReference(problem_->reference, centre, o.subset, problem_->min_stddev,
                                                    problem_->noise_sigma, &ws->reference);
    result.predicted_error = prepared == PointStatus::kConverged ? ws->reference.predicted_error : kNaN;
    if (prepared == PointStatus::kConverged && ws->reference.predicted_error > o.max_predicted_error) {
      prepared = PointStatus::kLowTexture;
    }
    if (prepared != PointStatus::kConverged) {
      Invalidate(&result, prepared);
      return result;
    }
    Refinement best;
    best.status = PointStatus::kOutOfBounds;
    bool have = false;
    const auto refine = [&](const ShapeParameters& start) {
      const Refinement r =
          detail::RefineIcgn(ws->reference, *problem_->spline, start, o.max_iterations, o.convergence, &ws->scratch);
      best = have ? Better(best, r) : r;
      have = true;
      return IsGood(best, o.propagation_zncc);
    };
    const auto search = [&](FftSearch& fft, const std::array<double, 3>& around) {
      ++problem_->fft_searches;
      const detail::SearchPeak peak = fft.Search(problem_->reference, problem_->deformed, centre, around);
      if (!peak.found) return false;
      ShapeParameters start{};
      start[0] = peak.displacement[0];
      start[4] = peak.displacement[1];
      start[8] = peak.displacement[2];
      return refine(start);
    };
    const std::array<double, 3> guessed = {guess[0], guess[4], guess[8]};
    if (kind == GuessKind::kNeighbour) {
      // Where a reliable neighbour's motion carries the subset out of the deformed scan, the material
      // is not in it: searching elsewhere could only find a false match.
      const bool good = refine(guess);
      const bool out_of_view = !good && best.status == PointStatus::kOutOfBounds && best.iterations == 1;
      // A refinement that matched well but did not converge is in a valley of the criterion (a subset
      // with texture along too few directions, as against a box's floor or platen): it drifts along it,
      // and would from any other start.
      const bool valley = !good && best.status == PointStatus::kMaxIterations &&
                          best.zncc >= problem_->options->propagation_zncc;
      if (!good && !out_of_view && !valley && !search(ws->retry, guessed)) search(ws->full, guessed);
    } else {
      const bool found = search(ws->full, guessed);
      // Seeds start every wave, so a false match there would spread: unless the full-resolution match
      // is near perfect, they also search the coarse scans, and the better correlation wins.
      constexpr double kUnambiguousZncc = 0.98;
      if (kind == GuessKind::kSeed && !(found && best.zncc >= kUnambiguousZncc)) SearchCoarse(centre, guessed, ws, search);
    }
    Finish(best, o, &result);
    return result;
  }

 private:
  // Multi-resolution search: the same subset and window on 4x, then 2x downsampled copies of the
  // scans around the seed (blocks of the window's size, box-averaged), each level refining the last,
  // then a short full-resolution search.
  template <typename Search>
  bool SearchCoarse(const std::array<int64_t, 3>& centre, std::array<double, 3> guess, Workspace* ws, Search& search) {
    ++problem_->multiresolution_searches;
    const CorrelationOptions& o = *problem_->options;
    const int64_t width = o.subset + 2 * o.search_radius + 4;  // coarse voxels per side of each block
    const int64_t middle = width / 2;
    for (int factor = 4; factor >= 2; factor /= 2) {
      std::array<int64_t, 3> shift{};
      for (int a = 0; a < 3; ++a) shift[a] = static_cast<int64_t>(std::lround(guess[a]));
      // Both blocks share one frame: block voxel i covers full-resolution voxels origin + i*factor ...
      // The reference needs only its subset (and a voxel around it); the deformed block, the window.
      const Volume ref = CoarseBlock(problem_->reference, centre, {0, 0, 0}, factor, width, middle, o.subset / 2 + 1);
      const Volume def = CoarseBlock(problem_->deformed, centre, shift, factor, width, middle, width);
      const detail::SearchPeak peak =
          ws->full.Search(VoxelReader{&ref, 0.0f}, VoxelReader{&def, 0.0f}, {middle, middle, middle}, {0, 0, 0});
      if (!peak.found) continue;
      for (int a = 0; a < 3; ++a) guess[a] = static_cast<double>(shift[a]) + peak.displacement[a] * factor;
    }
    return search(ws->retry, guess) || search(ws->full, guess);
  }

  // The `width`^3 block of `reader`'s scan, averaged over factor^3 voxels, whose voxel `middle` covers
  // the full-resolution voxels from centre + shift - factor/2; outside the scan it holds the fill value.
  // Only voxels within `reach` of the middle are computed (the rest hold the fill value).
  static Volume CoarseBlock(const VoxelReader& reader, const std::array<int64_t, 3>& centre,
                            const std::array<int64_t, 3>& shift, int factor, int64_t width, int64_t middle,
                            int64_t reach) {
    Volume block({width, width, width});
    std::fill(block.data(), block.data() + block.voxel_count(), reader.fill);
    const int64_t lo = std::max<int64_t>(0, middle - reach);
    const int64_t hi = std::min<int64_t>(width - 1, middle + reach);
    const Volume& v = *reader.volume;
    const int64_t n[3] = {v.nx(), v.ny(), v.nz()};
    std::array<int64_t, 3> origin{};
    for (int a = 0; a < 3; ++a) origin[a] = centre[a] + shift[a] - middle * factor - factor / 2;
    const double norm = 1.0 / (static_cast<double>(factor) * factor * factor);
    for (int64_t k = lo; k <= hi; ++k) {
      for (int64_t j = lo; j <= hi; ++j) {
        for (int64_t i = lo; i <= hi; ++i) {
          double sum = 0.0;
          for (int dz = 0; dz < factor; ++dz) {
            const int64_t z = origin[2] + k * factor + dz;
            for (int dy = 0; dy < factor; ++dy) {
              const int64_t y = origin[1] + j * factor + dy;
              for (int dx = 0; dx < factor; ++dx) {
                const int64_t x = origin[0] + i * factor + dx;
                const bool inside = x >= 0 && y >= 0 && z >= 0 && x < n[0] && y < n[1] && z < n[2];
                sum += inside ? reader(x, y, z) : reader.fill;
              }
            }
          }
          block(i, j, k) = static_cast<float>(sum * norm);
        }
      }
    }
    return block;
  }

  static void Invalidate(PointResult* result, PointStatus status) {
    result->status = status;
    ClearMeasurement(result);
    result->zncc = kNaN;
  }

  static void Finish(const Refinement& r, const CorrelationOptions& o, PointResult* result) {
    result->iterations = r.iterations;
    result->zncc = r.zncc > -1.0 ? r.zncc : kNaN;
    PointStatus status = r.status;
    if (status == PointStatus::kConverged && r.zncc < o.min_zncc) status = PointStatus::kLowCorrelation;
    result->status = status;
    if (status != PointStatus::kConverged) {
      ClearMeasurement(result);  // the ZNCC reached is kept: it says how far from converging it was
      return;
    }
    for (int a = 0; a < 3; ++a) {
      result->displacement[static_cast<std::size_t>(a)] = r.p[static_cast<std::size_t>(4 * a)];
      for (int c = 0; c < 3; ++c) {
        result->gradient[static_cast<std::size_t>(3 * a + c)] = r.p[static_cast<std::size_t>(4 * a + 1 + c)];
      }
    }
  }

  Problem* problem_;
};

// Share of the subset's voxels that belong to the specimen; 0 when more than 5 % of them lie in the
// excluded columns (a subset that holds a box wall moves partly with the wall).
double SpecimenFraction(const Volume& reference, const Volume* mask, const std::vector<uint8_t>* excluded,
                        double threshold, const std::array<int64_t, 3>& c, int size) {
  const int h = size / 2;
  int64_t inside = 0;
  int64_t total = 0;
  int64_t walls = 0;
  for (int64_t z = std::max<int64_t>(0, c[2] - h); z <= std::min(reference.nz() - 1, c[2] + h); ++z) {
    for (int64_t y = std::max<int64_t>(0, c[1] - h); y <= std::min(reference.ny() - 1, c[1] + h); ++y) {
      for (int64_t x = std::max<int64_t>(0, c[0] - h); x <= std::min(reference.nx() - 1, c[0] + h); ++x) {
        ++total;
        const float v = reference(x, y, z);
        if (!std::isfinite(v)) continue;
        if (excluded && (*excluded)[static_cast<std::size_t>(x + reference.nx() * y)]) {
          ++walls;
          continue;
        }
        inside += mask ? ((*mask)(x, y, z) != 0.0f) : (v > threshold);
      }
    }
  }
  if (total == 0 || walls * 20 > total) return 0.0;
  return static_cast<double>(inside) / static_cast<double>(total);
}

}  // namespace

const char* ToString(PointStatus status) { return kStatusNames[static_cast<int>(status)]; }

bool PointStatusFromString(const std::string& name, PointStatus* status) {
  for (int i = 0; i < kPointStatusCount; ++i) {
    if (name == kStatusNames[i]) {
      *status = static_cast<PointStatus>(i);
      return true;
    }
  }
  return false;
}

bool ParseGridRegion(const std::string& text, GridRegion* region) {
  std::istringstream is(text);
  GridRegion r;
  for (int a = 0; a < 3; ++a) {
    char colon = 0;
    if (!(is >> r.lo[a] >> colon) || colon != ':' || !(is >> r.hi[a]) || r.lo[a] > r.hi[a]) return false;
    if (a < 2) {
      char comma = 0;
      if (!(is >> comma) || comma != ',') return false;
    }
  }
  std::string rest;
  if (is >> rest) return false;
  *region = r;
  return true;
}

bool CorrelationOptions::IsValid(std::string* why) const {
  const auto fail = [why](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (subset < 5 || subset > 101 || subset % 2 == 0) return fail("--subset must be odd, 5..101 voxels");
  if (step < 1 || step > 1000) return fail("--step must be 1..1000 voxels");
  if (search_radius < 1 || search_radius > 64) return fail("--search must be 1..64 voxels");
  if (max_iterations < 1 || max_iterations > 1000) return fail("max_iterations must be 1..1000");
  if (!(smoothing >= 0.0 && smoothing <= 5.0)) return fail("--smooth must be 0..5 voxels");
  if (!(convergence > 0.0 && convergence < 1.0)) return fail("convergence must be in (0, 1) voxel");
  if (!(min_zncc >= -1.0 && min_zncc <= 1.0)) return fail("min_zncc must be in -1..1");
  if (!(propagation_zncc >= -1.0 && propagation_zncc <= 1.0)) return fail("propagation_zncc must be in -1..1");
  if (!(min_specimen_fraction >= 0.0 && min_specimen_fraction <= 1.0)) {
    return fail("min_specimen_fraction must be in 0..1");
  }
  if (min_subset_stddev && !(*min_subset_stddev >= 0.0)) return fail("min_subset_stddev must be >= 0");
  if (!(max_predicted_error > 0.0)) return fail("max_predicted_error must be > 0 voxel");
  return true;
}

namespace {

// Options that cannot run and scans or masks that do not fit each other: std::invalid_argument.
void CheckInputs(const Volume& raw_reference, const Volume& raw_deformed, const CorrelationOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(why);
  if (raw_reference.empty() || raw_deformed.empty()) throw std::invalid_argument("empty volume");
  if (options.excluded_columns &&
      static_cast<int64_t>(options.excluded_columns->size()) != raw_reference.nx() * raw_reference.ny()) {
    throw std::invalid_argument("excluded columns: " + std::to_string(options.excluded_columns->size()) +
                                " given for a scan of " + std::to_string(raw_reference.nx() * raw_reference.ny()));
  }
  if (options.mask && options.mask->dims() != raw_reference.dims()) {
    throw std::invalid_argument("mask is " + ToString(options.mask->dims()) + ", the reference scan is " +
                                ToString(raw_reference.dims()));
  }
}

// The grid of point centres (the ROI, else every subset with its gradient stencil inside the scan),
// its points not yet solved.
DisplacementField EmptyGrid(const Dims& dims, const CorrelationOptions& options) {
  const int h = options.subset / 2;
  DisplacementField field;
  field.step = options.step;
  const int64_t n[3] = {dims.nx, dims.ny, dims.nz};
  for (int a = 0; a < 3; ++a) {
    int64_t lo = h + 2;
    int64_t hi = n[a] - 1 - h - 2;
    if (options.roi) {
      lo = options.roi->lo[a];
      hi = options.roi->hi[a];
      if (lo < 0 || hi > n[a] - 1) {
        throw std::invalid_argument("--roi: axis " + std::string(1, "xyz"[a]) + " bounds " + std::to_string(lo) + ":" +
                                    std::to_string(hi) + " lie outside the scan (0.." + std::to_string(n[a] - 1) + ")");
      }
    }
    if (hi < lo) {
      throw std::invalid_argument("the scan is too small for " + std::to_string(options.subset) + "-voxel subsets");
    }
    field.origin[a] = lo;
    field.grid[a] = (hi - lo) / options.step + 1;
  }
  field.points.resize(static_cast<std::size_t>(field.grid[0] * field.grid[1] * field.grid[2]));
  return field;
}

std::array<int64_t, 3> CentreOf(const DisplacementField& field, int64_t index) {
  const int64_t i = index % field.grid[0];
  const int64_t j = (index / field.grid[0]) % field.grid[1];
  const int64_t k = index / (field.grid[0] * field.grid[1]);
  return {field.origin[0] + i * field.step, field.origin[1] + j * field.step, field.origin[2] + k * field.step};
}

// Seeds: the candidates among the grid points at 1/4, 1/2 and 3/4 of the grid along each axis.
std::vector<int64_t> SeedPoints(const std::array<int64_t, 3>& grid, const std::vector<char>& candidate) {
  std::vector<int64_t> seeds;
  for (int kz = 1; kz <= 3; ++kz) {
    for (int ky = 1; ky <= 3; ++ky) {
      for (int kx = 1; kx <= 3; ++kx) {
        const int64_t i = (grid[0] - 1) * kx / 4;
        const int64_t j = (grid[1] - 1) * ky / 4;
        const int64_t k = (grid[2] - 1) * kz / 4;
        const int64_t p = i + grid[0] * (j + grid[1] * k);
        if (candidate[static_cast<std::size_t>(p)]) seeds.push_back(p);
      }
    }
  }
  std::sort(seeds.begin(), seeds.end());
  seeds.erase(std::unique(seeds.begin(), seeds.end()), seeds.end());
  return seeds;
}

// The six face neighbours of grid point p, -1 where p is on the grid's face.
void GridNeighbours(const std::array<int64_t, 3>& grid, int64_t p, int64_t out[6]) {
  const int64_t i = p % grid[0];
  const int64_t j = (p / grid[0]) % grid[1];
  const int64_t k = p / (grid[0] * grid[1]);
  const int64_t sx = 1;
  const int64_t sy = grid[0];
  const int64_t sz = grid[0] * grid[1];
  int m = 0;
  out[m++] = i > 0 ? p - sx : -1;
  out[m++] = i + 1 < grid[0] ? p + sx : -1;
  out[m++] = j > 0 ? p - sy : -1;
  out[m++] = j + 1 < grid[1] ? p + sy : -1;
  out[m++] = k > 0 ? p - sz : -1;
  out[m++] = k + 1 < grid[2] ? p + sz : -1;
}

// The status counts and the refinements' iteration statistics of a solved field.
void SummariseIterations(const DisplacementField& field, CorrelationSummary* out) {
  CorrelationSummary& summary = *out;
  int64_t iterations = 0;
  int64_t refined = 0;
  std::vector<int> converged_iterations;
  for (const PointResult& r : field.points) {
    ++summary.status_counts[static_cast<std::size_t>(r.status)];
    if (r.iterations > 0) {
      iterations += r.iterations;
      ++refined;
    }
    if (r.status == PointStatus::kConverged) converged_iterations.push_back(r.iterations);
  }
  summary.mean_iterations = refined > 0 ? static_cast<double>(iterations) / static_cast<double>(refined) : 0.0;
  if (!converged_iterations.empty()) {
    auto middle = converged_iterations.begin() + static_cast<std::ptrdiff_t>(converged_iterations.size() / 2);
    std::nth_element(converged_iterations.begin(), middle, converged_iterations.end());
    summary.median_iterations = *middle;
    const double slow = std::max(10.0, kSlowIterations * summary.median_iterations);
    summary.slow_converged = std::count_if(converged_iterations.begin(), converged_iterations.end(),
                                           [slow](int taken) { return taken > slow; });
  }
}

// The grey levels: each scan's fill for non-finite voxels, the low-texture threshold, the specimen
// threshold and the noise. Returns the reference's grey-level range (0.5 % to 99.5 %).
double MeasureGreyLevels(const Volume& reference, const Volume& deformed, Problem* problem, CorrelationSummary* summary) {
  const VolumeStats ref_stats = ComputeStats(reference, 256);
  const VolumeStats def_stats = ComputeStats(deformed, 0, /*spread=*/false);  // for its mean, the fill
  problem->reference = VoxelReader{&reference, static_cast<float>(ref_stats.mean)};
  problem->deformed = VoxelReader{&deformed, static_cast<float>(def_stats.mean)};
  const double range = Percentile(ref_stats.histogram, ref_stats.min, ref_stats.max, 0.995) -
                       Percentile(ref_stats.histogram, ref_stats.min, ref_stats.max, 0.005);
  problem->min_stddev = problem->options->min_subset_stddev.value_or(std::max(0.5, 0.004 * range));
  summary->min_subset_stddev = problem->min_stddev;
  summary->specimen_threshold = SpecimenThreshold(ref_stats);
  problem->noise_sigma =
      std::max(EstimateNoise(problem->reference, summary->specimen_threshold), 1e-3 * std::max(1.0, range));
  summary->noise_sigma = problem->noise_sigma;
  return range;
}

// The points the reference rules out before any correlation (out of bounds, outside the specimen),
// with their status set; the rest are the candidates (1).
std::vector<char> RuleOutPoints(const Volume& raw_reference, const CorrelationOptions& options,
                                double specimen_threshold, bool tell_specimen, DisplacementField* field) {
  const int h = options.subset / 2;
  const int64_t n[3] = {raw_reference.nx(), raw_reference.ny(), raw_reference.nz()};
  const int64_t total = field->grid[0] * field->grid[1] * field->grid[2];
  std::vector<char> candidate(static_cast<std::size_t>(total), 0);
#pragma omp parallel for schedule(dynamic, 16)
  for (int64_t p = 0; p < total; ++p) {
    PointResult& r = field->points[static_cast<std::size_t>(p)];
    const std::array<int64_t, 3> c = CentreOf(*field, p);
    r.position = {static_cast<double>(c[0]), static_cast<double>(c[1]), static_cast<double>(c[2])};
    ClearMeasurement(&r);
    r.zncc = kNaN;
    r.predicted_error = kNaN;
    bool fits = true;
    for (int a = 0; a < 3; ++a) fits = fits && c[a] - h - 2 >= 0 && c[a] + h + 2 <= n[a] - 1;
    if (!fits) {
      r.status = PointStatus::kOutOfBounds;
    } else if (tell_specimen &&
               SpecimenFraction(raw_reference, options.mask, options.excluded_columns, specimen_threshold, c,
                                options.subset) <
                   options.min_specimen_fraction) {
      r.status = PointStatus::kOutsideSpecimen;
    } else {
      candidate[static_cast<std::size_t>(p)] = 1;
    }
  }
  return candidate;
}

// Where points without a solved neighbour start: the lower box's motion, the given offset, one
// estimated from the whole scans, or none.
void ChooseRigidOffset(const Volume& reference, const Volume& deformed, Problem* problem, CorrelationSummary* summary) {
  if (problem->options->two_box_guess) {
    problem->rigid_offset = problem->options->two_box_guess->below;
    summary->rigid_offset_source = "two boxes";
  } else if (problem->options->initial_guess) {
    problem->rigid_offset = *problem->options->initial_guess;
    summary->rigid_offset_source = "given";
  } else if (problem->options->estimate_rigid_offset) {
    problem->rigid_offset = detail::EstimateRigidOffset(reference, deformed, problem->reference.fill, problem->deformed.fill);
    summary->rigid_offset_source = "estimated";
  } else {
    summary->rigid_offset_source = "none";
  }
  summary->rigid_offset = problem->rigid_offset;
}

// For every grid point, the nearest point `reliable` holds (breadth-first over the grid, in index
// order), or -1 where none is.
std::vector<int64_t> NearestReliable(const std::array<int64_t, 3>& grid, const std::function<bool(int64_t)>& reliable) {
  const int64_t total = grid[0] * grid[1] * grid[2];
  std::vector<int64_t> nearest(static_cast<std::size_t>(total), -1);
  std::vector<int64_t> queue;
  for (int64_t p = 0; p < total; ++p) {
    if (reliable(p)) {
      nearest[static_cast<std::size_t>(p)] = p;
      queue.push_back(p);
    }
  }
  for (std::size_t head = 0; head < queue.size(); ++head) {
    int64_t nb[6];
    GridNeighbours(grid, queue[head], nb);
    for (int64_t q : nb) {
      if (q < 0 || nearest[static_cast<std::size_t>(q)] >= 0) continue;
      nearest[static_cast<std::size_t>(q)] = nearest[static_cast<std::size_t>(queue[head])];
      queue.push_back(q);
    }
  }
  return nearest;
}

// The start of a point without a solved neighbour: its box's motion, or the rigid offset.
ShapeParameters RigidGuess(const Problem& problem, const std::array<int64_t, 3>& centre) {
  const CorrelationOptions& options = *problem.options;
  std::array<double, 3> u = problem.rigid_offset;
  if (options.two_box_guess) {
    const bool below = static_cast<double>(centre[2]) < options.two_box_guess->plane_z;
    u = below ? options.two_box_guess->below : options.two_box_guess->above;
  }
  ShapeParameters shape{};
  shape[0] = u[0];
  shape[4] = u[1];
  shape[8] = u[2];
  return shape;
}

// The guess of grid point p from its most reliable solved neighbour (one `reliable` holds, with the
// highest ZNCC): that point's displacement carried over by its gradient.
ShapeParameters CarriedGuess(const DisplacementField& field, int64_t p, const std::function<bool(int64_t)>& reliable) {
  int64_t nb[6];
  GridNeighbours(field.grid, p, nb);
  int64_t parent = -1;
  for (int64_t q : nb) {
    if (q < 0 || !reliable(q)) continue;
    if (parent < 0 || field.points[static_cast<std::size_t>(q)].zncc > field.points[static_cast<std::size_t>(parent)].zncc) {
      parent = q;
    }
  }
  const PointResult& pr = field.points[static_cast<std::size_t>(parent)];
  std::array<double, 3> u = pr.displacement;
  const std::array<int64_t, 3> c = CentreOf(field, p);
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) {
      u[static_cast<std::size_t>(a)] += pr.gradient[static_cast<std::size_t>(3 * a + b)] *
                                        (static_cast<double>(c[b]) - pr.position[static_cast<std::size_t>(b)]);
    }
  }
  return detail::MakeShape(u, pr.gradient);
}

}  // namespace

DisplacementField Correlate(const Volume& raw_reference, const Volume& raw_deformed, const CorrelationOptions& options,
                            CorrelationSummary* summary_out, const CorrelationProgress& progress) {
  CheckInputs(raw_reference, raw_deformed, options);
  const Clock::time_point start = Clock::now();
  CorrelationSummary summary;
  summary.threads = omp_get_max_threads();
  // Optional smoothing of both scans (the specimen mask is still taken from the raw reference).
  Volume smoothed_reference;
  Volume smoothed_deformed;
  if (options.smoothing > 0.0) {
    const Clock::time_point ts = Clock::now();
    smoothed_reference = detail::GaussianSmooth(raw_reference, options.smoothing,
                                                static_cast<float>(ComputeStats(raw_reference, 0).mean));
    smoothed_deformed = detail::GaussianSmooth(raw_deformed, options.smoothing,
                                               static_cast<float>(ComputeStats(raw_deformed, 0).mean));
    summary.stage_seconds.emplace_back("smooth", SecondsSince(ts));
  }
  const Volume& reference = options.smoothing > 0.0 ? smoothed_reference : raw_reference;
  const Volume& deformed = options.smoothing > 0.0 ? smoothed_deformed : raw_deformed;

  DisplacementField field = EmptyGrid(reference.dims(), options);
  const int64_t total = field.grid[0] * field.grid[1] * field.grid[2];
  const auto centre_of = [&field](int64_t index) { return CentreOf(field, index); };

  // Grey levels: fill for non-finite voxels, low-texture threshold, specimen threshold.
  Clock::time_point t = Clock::now();
  Problem problem;
  problem.options = &options;
  const double range = MeasureGreyLevels(reference, deformed, &problem, &summary);

  // A scan without grey-level contrast has no air to tell the specimen from: all of it is specimen,
  // and its points are judged on texture alone.
  const bool tell_specimen = options.mask != nullptr || options.excluded_columns != nullptr || range > 10.0 * problem.min_stddev;
  const std::vector<char> candidate =
      RuleOutPoints(raw_reference, options, summary.specimen_threshold, tell_specimen, &field);
  summary.stage_seconds.emplace_back("mask", SecondsSince(t));

  t = Clock::now();
  const detail::BSplineVolume spline(deformed, problem.deformed.fill);
  problem.spline = &spline;
  summary.stage_seconds.emplace_back("prefilter", SecondsSince(t));

  t = Clock::now();
  ChooseRigidOffset(reference, deformed, &problem, &summary);
  summary.stage_seconds.emplace_back("rigid_offset", SecondsSince(t));

  const int threads = omp_get_max_threads();
  std::vector<std::unique_ptr<Workspace>> workspaces(static_cast<std::size_t>(threads));
  for (auto& w : workspaces) w = std::make_unique<Workspace>(options.subset, options.search_radius);
  PointSolver solver(&problem);
  std::vector<char> solved(static_cast<std::size_t>(total), 0);
  std::atomic<int64_t> done{0};
  const int64_t candidates = std::count(candidate.begin(), candidate.end(), 1);
  const auto report = [&] {
    if (progress && omp_get_thread_num() == 0) progress(done.load(), candidates);
  };
  // Solves `points` in parallel from their guesses.
  const auto solve_all = [&](const std::vector<int64_t>& points, const std::vector<ShapeParameters>& guesses,
                             GuessKind kind) {
    const auto count = static_cast<int64_t>(points.size());
#pragma omp parallel for schedule(dynamic, 2)
    for (int64_t q = 0; q < count; ++q) {
      const int64_t p = points[static_cast<std::size_t>(q)];
      Workspace* ws = workspaces[static_cast<std::size_t>(omp_get_thread_num())].get();
      field.points[static_cast<std::size_t>(p)] = solver.Solve(centre_of(p), guesses[static_cast<std::size_t>(q)], kind, ws);
      solved[static_cast<std::size_t>(p)] = 1;
      ++done;
      report();
    }
  };
  // The start of a point without a solved neighbour: its box's motion, or the rigid offset.
  const auto rigid_guesses = [&](const std::vector<int64_t>& points) {
    std::vector<ShapeParameters> g;
    for (int64_t p : points) g.push_back(RigidGuess(problem, centre_of(p)));
    return g;
  };

  t = Clock::now();
  const std::vector<int64_t> seeds = SeedPoints(field.grid, candidate);
  solve_all(seeds, rigid_guesses(seeds), GuessKind::kSeed);
  summary.seeds = static_cast<int64_t>(seeds.size());
  summary.stage_seconds.emplace_back("seeds", SecondsSince(t));

  // Waves: every unsolved candidate next to a reliable solved point takes that point's guess.
  t = Clock::now();
  const std::function<bool(int64_t)> reliable = [&](int64_t p) {
    const PointResult& r = field.points[static_cast<std::size_t>(p)];
    return solved[static_cast<std::size_t>(p)] && r.status == PointStatus::kConverged &&
           r.zncc >= options.propagation_zncc;
  };
  std::vector<int64_t> sources = seeds;
  while (true) {
    std::vector<int64_t> front;
    for (int64_t s : sources) {
      if (!reliable(s)) continue;
      int64_t nb[6];
      GridNeighbours(field.grid, s, nb);
      for (int64_t q : nb) {
        if (q >= 0 && candidate[static_cast<std::size_t>(q)] && !solved[static_cast<std::size_t>(q)]) front.push_back(q);
      }
    }
    std::sort(front.begin(), front.end());
    front.erase(std::unique(front.begin(), front.end()), front.end());
    if (front.empty()) break;
    std::vector<ShapeParameters> guesses(front.size());
    for (std::size_t f = 0; f < front.size(); ++f) guesses[f] = CarriedGuess(field, front[f], reliable);
    solve_all(front, guesses, GuessKind::kNeighbour);
    sources = std::move(front);
  }
  // Candidates no wave reached (cut off by unreliable or out-of-bounds points) take the motion of the
  // nearest reliable point (breadth-first over the grid, in index order): where that motion carries
  // them out of the scan they are out of bounds, elsewhere it seeds their search. Without any
  // reliable point they are searched around the rigid offset.
  const std::vector<int64_t> nearest = NearestReliable(field.grid, reliable);
  std::vector<int64_t> rest_guided;
  std::vector<ShapeParameters> rest_guesses;
  std::vector<int64_t> rest_alone;
  for (int64_t p = 0; p < total; ++p) {
    if (!candidate[static_cast<std::size_t>(p)] || solved[static_cast<std::size_t>(p)]) continue;
    const int64_t source = nearest[static_cast<std::size_t>(p)];
    if (source < 0) {
      rest_alone.push_back(p);
      continue;
    }
    const PointResult& pr = field.points[static_cast<std::size_t>(source)];
    rest_guided.push_back(p);
    rest_guesses.push_back(detail::MakeShape(pr.displacement, std::array<double, 9>{}));
  }
  solve_all(rest_guided, rest_guesses, GuessKind::kNeighbour);
  solve_all(rest_alone, rigid_guesses(rest_alone), GuessKind::kIndependent);
  summary.stage_seconds.emplace_back("propagation", SecondsSince(t));

  SummariseIterations(field, &summary);
  summary.fft_searches = problem.fft_searches.load();
  summary.multiresolution_searches = problem.multiresolution_searches.load();
  summary.total_seconds = SecondsSince(start);
  if (progress) progress(candidates, candidates);
  if (summary_out) *summary_out = summary;
  return field;
}

}  // namespace dic
