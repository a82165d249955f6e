// Rendering speed of dem::RenderScan: a packing of textured two-sphere clumps (grains 14-20 voxels
// across, the size the DVC wants) filling n^3 voxels, with 1 and 2 threads.
//   build/bin/bench_render [--benchmark_filter=...]
#include <benchmark/benchmark.h>
#include <omp.h>

#include <cmath>

#include "clump_packing.hpp"
#include "dem/render.hpp"

namespace {

void BM_Render(benchmark::State& state) {
  const int64_t n = state.range(0);
  const int threads = static_cast<int>(state.range(1));
  const dem::ScanState scan = ctdic_test::ClumpPacking({n, n, n}, 1);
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
