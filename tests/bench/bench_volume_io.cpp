// Loading and saving throughput of CT volumes, and the cost of grey-level statistics.
//   build/bin/bench_volume_io [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "dem/phantom.hpp"
#include "dic/volume_io.hpp"

namespace {

// A 256^3 granular phantom written once per (format, type, compression) into $TMPDIR.
std::string Scan(const std::string& name, dic::SampleType type, dic::TiffCompression compression) {
  const char* base = std::getenv("TMPDIR");
  const std::string dir = std::string(base && *base ? base : "/tmp") + "/ctdic-bench";
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/" + name;
  if (!std::filesystem::exists(path)) {
    static dic::Volume volume = [] {
      dem::PhantomOptions o;
      o.dims = {256, 256, 256};
      return dem::RenderPhantom(dem::PlaceGrains(o), o);
    }();
    dic::SaveOptions save;
    save.sample_type = type;
    save.compression = compression;
    dic::SaveVolume(volume, path, save);
  }
  return path;
}

void ReportVoxels(benchmark::State& state, int64_t voxels) {
  state.counters["Mvoxel/s"] =
      benchmark::Counter(static_cast<double>(voxels) / 1e6, benchmark::Counter::kIsIterationInvariantRate);
}

void BM_LoadTiff(benchmark::State& state, dic::SampleType type, dic::TiffCompression compression) {
  const std::string path = Scan(std::string("scan-") + dic::ToString(type) + "-" + dic::ToString(compression) + ".tif",
                                type, compression);
  for (auto _ : state) benchmark::DoNotOptimize(dic::LoadVolume(path));
  ReportVoxels(state, 256 * 256 * 256);
}
BENCHMARK_CAPTURE(BM_LoadTiff, uint8_none, dic::SampleType::kUInt8, dic::TiffCompression::kNone)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_LoadTiff, uint8_deflate, dic::SampleType::kUInt8, dic::TiffCompression::kDeflate)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_LoadTiff, uint16_none, dic::SampleType::kUInt16, dic::TiffCompression::kNone)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_LoadTiff, float32_none, dic::SampleType::kFloat32, dic::TiffCompression::kNone)
    ->Unit(benchmark::kMillisecond);

void BM_LoadMha(benchmark::State& state) {
  const std::string path = Scan("scan-uint16.mha", dic::SampleType::kUInt16, dic::TiffCompression::kNone);
  for (auto _ : state) benchmark::DoNotOptimize(dic::LoadVolume(path));
  ReportVoxels(state, 256 * 256 * 256);
}
BENCHMARK(BM_LoadMha)->Unit(benchmark::kMillisecond);

void BM_SaveTiff(benchmark::State& state, dic::SampleType type, dic::TiffCompression compression) {
  const dic::Volume volume = dic::LoadVolume(Scan("scan-uint8-none.tif", dic::SampleType::kUInt8,
                                                  dic::TiffCompression::kNone));
  const std::string out = std::filesystem::temp_directory_path().string() + "/ctdic-bench-save.tif";
  dic::SaveOptions save;
  save.sample_type = type;
  save.compression = compression;
  for (auto _ : state) dic::SaveVolume(volume, out, save);
  std::filesystem::remove(out);
  ReportVoxels(state, volume.voxel_count());
}
BENCHMARK_CAPTURE(BM_SaveTiff, uint8_none, dic::SampleType::kUInt8, dic::TiffCompression::kNone)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SaveTiff, uint8_deflate, dic::SampleType::kUInt8, dic::TiffCompression::kDeflate)
    ->Unit(benchmark::kMillisecond);

void BM_ComputeStats(benchmark::State& state) {
  const dic::Volume volume = dic::LoadVolume(Scan("scan-uint8-none.tif", dic::SampleType::kUInt8,
                                                  dic::TiffCompression::kNone));
  for (auto _ : state) benchmark::DoNotOptimize(dic::ComputeStats(volume));
  ReportVoxels(state, volume.voxel_count());
}
BENCHMARK(BM_ComputeStats)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
