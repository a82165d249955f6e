// DVC throughput: points per second for 15^3 subsets, with 1 and 2 threads, and peak memory.
//   build/bin/bench_correlation [--benchmark_filter=...]
// Scenes: granular phantoms (dem::RenderPhantom) moved by a sub-voxel translation plus a gentle
// shear, 8-bit quantised like a scanner's output.
#include <benchmark/benchmark.h>
#include <omp.h>
#include <sys/resource.h>

#include <cmath>

#include "dem/phantom.hpp"
#include "dic/correlation.hpp"

namespace {

struct Pair {
  dic::Volume reference;
  dic::Volume deformed;
};

Pair MakePair(int64_t n) {
  dem::PhantomOptions o;
  o.dims = {n, n, n};
  o.noise_sigma = 2.5;
  const auto grains = dem::PlaceGrains(o);
  const double c = 0.5 * static_cast<double>(n);
  Pair p{dem::RenderPhantom(grains, o, nullptr, 0),
         dem::RenderPhantom(grains, o,
                            [c](const std::array<double, 3>& x) {
                              return std::array<double, 3>{0.37 + 0.004 * (x[2] - c), -0.21, 0.52};
                            },
                            1)};
  for (dic::Volume* v : {&p.reference, &p.deformed}) {
    for (int64_t i = 0; i < v->voxel_count(); ++i) v->data()[i] = std::round(v->data()[i]);
  }
  return p;
}

const Pair& Scene(int64_t n) {
  static Pair p200 = MakePair(200);
  static Pair p256 = MakePair(256);
  return n == 200 ? p200 : p256;
}

void Run(benchmark::State& state, int64_t n, const dic::CorrelationOptions& options) {
  const Pair& pair = Scene(n);
  omp_set_num_threads(static_cast<int>(state.range(0)));
  int64_t points = 0;
  int64_t converged = 0;
  for (auto _ : state) {
    dic::CorrelationSummary summary;
    const dic::DisplacementField field = dic::Correlate(pair.reference, pair.deformed, options, &summary);
    points = static_cast<int64_t>(field.points.size());
    converged = summary.status_counts[0];
  }
  state.counters["points"] = static_cast<double>(points);
  state.counters["converged"] = static_cast<double>(converged);
  state.counters["points/s"] =
      benchmark::Counter(static_cast<double>(points), benchmark::Counter::kIsIterationInvariantRate);
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  state.counters["peak_MiB"] = static_cast<double>(usage.ru_maxrss) / 1024.0;
  omp_set_num_threads(omp_get_num_procs());
}

// OpenCorr's published case: 4096 points (16^3, step 10, centres 20..170) on a 200^3 pair.
void BM_Correlate200_4096Points(benchmark::State& state) {
  dic::CorrelationOptions o;
  o.step = 10;
  o.roi = dic::GridRegion{{20, 20, 20}, {170, 170, 170}};
  Run(state, 200, o);
}
BENCHMARK(BM_Correlate200_4096Points)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// A 256^3 scan at the default step of 15 voxels.
void BM_Correlate256_Step15(benchmark::State& state) {
  dic::CorrelationOptions o;
  Run(state, 256, o);
}
BENCHMARK(BM_Correlate256_Step15)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
