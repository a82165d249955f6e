// Rendering speed of dem::RenderScan: a packing of textured two-sphere clumps (grains 12-20 voxels
// across, the size the DVC wants) filling n^3 voxels, with 1 and 2 threads.
//   build/bin/bench_render [--benchmark_filter=...]
#include <benchmark/benchmark.h>
#include <omp.h>

#include <cmath>

#include "dem/phantom.hpp"
#include "dem/render.hpp"

namespace {

dem::ScanState Packing(int64_t n) {
  dem::PhantomOptions o;
  o.dims = {n, n, n};
  o.radius_min = 7.0;
  o.radius_max = 10.0;
  o.solid_fraction = 0.5;
  const auto grains = dem::PlaceGrains(o);
  dem::ScanState scan;
  int id = 0;
  for (const auto& g : grains) {
    dem::ParticleState p;
    p.clump = id;
    p.material = g.phase == dem::PhantomPhase::kSand ? 0 : 1;
    // A clump of two spheres inside the phantom grain's ball (voxels of 0.1 mm).
    p.radius_mm = 0.1 * 0.72 * g.radius;
    p.half_length_mm = 0.1 * 0.28 * g.radius;
    p.position_mm = {0.1 * g.centre[0], 0.1 * g.centre[1], 0.1 * g.centre[2]};
    const double a = 0.37 * id;
    p.orientation = {std::cos(0.5 * a), std::sin(0.5 * a), 0.0, 0.0};
    scan.particles.push_back(p);
    ++id;
  }
  return scan;
}

void BM_Render(benchmark::State& state) {
  const int64_t n = state.range(0);
  const int threads = static_cast<int>(state.range(1));
  const dem::ScanState scan = Packing(n);
  dem::ImagingModel model;
  model.voxel_mm = {0.1, 0.1, 0.1};
  dem::FieldOfView fov;
  fov.dims = {n, n, n};
  fov.voxel_mm = model.voxel_mm;
  const int saved = omp_get_max_threads();
  omp_set_num_threads(threads);
  for (auto _ : state) {
    dic::Volume v = dem::RenderScan(scan, model, fov, 0);
    benchmark::DoNotOptimize(v.data());
  }
  omp_set_num_threads(saved);
  state.counters["clumps"] = static_cast<double>(scan.particles.size());
  state.counters["Mvoxels_per_s"] =
      benchmark::Counter(static_cast<double>(n * n * n) / 1e6, benchmark::Counter::kIsIterationInvariantRate);
}

BENCHMARK(BM_Render)->Args({128, 1})->Args({128, 2})->Args({256, 1})->Args({256, 2})->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
