#include "dic/simd.hpp"

#include <atomic>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace dic {
namespace {

#if defined(__x86_64__) || defined(__i386__)
// libgcc's feature bits include the operating system's consent (XGETBV) for the AVX and AVX-512
// register state, so a path reported here also runs.
bool Supports(SimdPath path) {
  __builtin_cpu_init();
  switch (path) {
    case SimdPath::kBaseline:
      return true;
    case SimdPath::kAvx2:
      return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    case SimdPath::kAvx512:
      return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
             __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  }
  return false;
}
#else
bool Supports(SimdPath path) { return path == SimdPath::kBaseline; }
#endif

std::string Lack(SimdPath path) {
  return "this processor (or its operating system) does not run the " + std::string(SimdPathName(path)) +
         " path; paths that run here:" + [] {
           std::string names;
           for (SimdPath p : RunnableSimdPaths()) names += " " + std::string(SimdPathName(p));
           return names;
         }();
}

// AVX-512 is not the default: on the processor measured (AMD Zen 4) its wider registers did not beat
// AVX2 in this loop, which is bound by loading the 64 coefficients of each sample (see
// tests/bench/dvc_side_by_side.sh); it stays selectable and tested.
SimdPath Fastest() { return Supports(SimdPath::kAvx2) ? SimdPath::kAvx2 : SimdPath::kBaseline; }

// The path `name` stands for ("auto": the fastest); throws std::invalid_argument for a name that is not
// one or a path that does not run here.
SimdPath Resolve(std::string_view name) {
  if (name == "auto") return Fastest();
  const std::optional<SimdPath> path = ParseSimdPath(name);
  if (!path) throw std::invalid_argument(std::string(name) + ": not a SIMD path (auto, baseline, avx2, avx512)");
  if (!Supports(*path)) throw std::invalid_argument(Lack(*path));
  return *path;
}

SimdPath FromEnvironment() {
  const char* chosen = std::getenv("CTDIC_SIMD");
  if (chosen == nullptr || *chosen == '\0') return Fastest();
  try {
    return Resolve(chosen);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("CTDIC_SIMD=") + chosen + ": " + e.what());
  }
}

std::atomic<int>& Chosen() {
  static std::atomic<int> chosen{-1};
  return chosen;
}

}  // namespace

std::string_view SimdPathName(SimdPath path) {
  switch (path) {
    case SimdPath::kBaseline:
      return "baseline";
    case SimdPath::kAvx2:
      return "avx2";
    case SimdPath::kAvx512:
      return "avx512";
  }
  return "?";
}

std::optional<SimdPath> ParseSimdPath(std::string_view name) {
  for (SimdPath p : {SimdPath::kBaseline, SimdPath::kAvx2, SimdPath::kAvx512}) {
    if (name == SimdPathName(p)) return p;
  }
  return std::nullopt;
}

bool SimdPathRuns(SimdPath path) { return Supports(path); }

std::vector<SimdPath> RunnableSimdPaths() {
  std::vector<SimdPath> paths;
  for (SimdPath p : {SimdPath::kBaseline, SimdPath::kAvx2, SimdPath::kAvx512}) {
    if (Supports(p)) paths.push_back(p);
  }
  return paths;
}

SimdPath ActiveSimdPath() {
  int chosen = Chosen().load(std::memory_order_relaxed);
  if (chosen < 0) {
    chosen = static_cast<int>(FromEnvironment());
    int unset = -1;
    if (!Chosen().compare_exchange_strong(unset, chosen)) chosen = unset;
  }
  return static_cast<SimdPath>(chosen);
}

void SetSimdPath(SimdPath path) {
  if (!Supports(path)) throw std::invalid_argument(Lack(path));
  Chosen().store(static_cast<int>(path));
}

void SetSimdPath(std::string_view name) { Chosen().store(static_cast<int>(Resolve(name))); }

}  // namespace dic
