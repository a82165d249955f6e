// Which vector instructions DVC's inner loops use. One binary carries every path and takes, at run
// time, the widest one this processor and its operating system run (the way FFTW and OpenCV choose).
// The baseline path is the portable build's arithmetic (SSE2 on x86-64) and gives the same result on
// every machine; the others agree with it to well under 1e-6 voxel, and each gives the same result
// for any thread count.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace dic {

enum class SimdPath { kBaseline, kAvx2, kAvx512 };

// "baseline", "avx2" (with FMA), "avx512" (F, DQ, VL, with AVX2 and FMA).
std::string_view SimdPathName(SimdPath path);

// The path named `name`, or nullopt for a name that is not one ("auto" is not a path).
std::optional<SimdPath> ParseSimdPath(std::string_view name);

// Whether this processor and operating system run `path`.
bool SimdPathRuns(SimdPath path);

// The paths that run here, baseline first.
std::vector<SimdPath> RunnableSimdPaths();

// The path correlations take: the one set last, else the environment variable CTDIC_SIMD (a path's
// name or "auto"), else the fastest that runs here.
SimdPath ActiveSimdPath();

// Makes correlations take `path` from now on. Throws std::invalid_argument, naming the path and the
// processor's lack, where it does not run here.
void SetSimdPath(SimdPath path);

// Chooses a path by name ("auto": the fastest that runs here); throws std::invalid_argument for an
// unknown name or a path that does not run here.
void SetSimdPath(std::string_view name);

}  // namespace dic
