// Manufactured recordings whose hidden value is known, for how often explain's intervals hold it. Each
// scene is the manufactured measurement of manufactured_explain.hpp with its own packings and chaos:
// `independent` as the explain tests make it (every observable scatters on its own between packings);
// `correlated` with the packings' scatter in a few smooth modes along the observables, as a denser
// packing shifts neighbouring regions together; `trade-off` with every module's effect growing with
// the friction, so that the two trade off along a curved valley; `chaotic` with each run's chaos half
// the packings' scatter; `look-alike` with modules in pairs whose patterns are much alike (their
// cosine 0.99), which only the misfit's finer differences tell apart. A case hides one module at a value
// drawn between 35 % and 80 % of the way from its default to its strong end, the friction moved by up to 4
// degrees, on a packing of its own.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "dem/explain.hpp"
#include "dem/physics.hpp"
#include "manufactured_explain.hpp"

namespace ctdic_test {

struct CoverageScene {
  std::string name;
  double packing = kPacking;  // scatter between packings
  double chaos = kChaos;      // between runs on one packing
  int modes = 0;              // 0: each observable's own scatter; else that many smooth modes
  double trade = 0.0;         // a module's effect grows by this share per 10 degrees of friction
  double alike = 0.0;         // modules 0-1, 2-3 and 4-5 share this much of each other's pattern
};

inline std::vector<CoverageScene> CoverageScenes() {
  return {{"independent", kPacking, kChaos, 0, 0.0},
          {"correlated", kPacking, kChaos, 3, 0.0},
          {"trade-off", kPacking, kChaos, 0, 0.6},
          {"chaotic", kPacking, 0.5 * kPacking, 0, 0.0},
          {"look-alike", kPacking, kChaos, 0, 0.0, 0.66}};
}

// One packing's deviation of observable k: independent normals, or `modes` cosines of random phase
// and amplitude along the observables (the same variance).
inline double PackingDeviation(const CoverageScene& s, uint64_t packing, int k) {
  if (s.modes == 0) return s.packing * Noise(5000 + packing, k);
  double v = 0.0;
  for (int m = 0; m < s.modes; ++m) {
    const double a = Noise(7000 + packing, 2 * m),
                 phase = 6.283185307179586 * dem::detail::UniformAt(9000 + packing, m);
    v += a * std::cos(3.141592653589793 * (m + 1) * k / kObservables + phase);
  }
  return s.packing * v * std::sqrt(2.0 / s.modes);
}

// A run of `change` on `packing` in scene `s`; `noise_seed` adds the recording's measurement noise.
inline std::vector<dem::Observable> ObserveIn(const CoverageScene& s, const dem::ModelChange& change,
                                              uint64_t packing, uint64_t noise_seed = 0) {
  std::vector<dem::Observable> out = Observe(change, packing, {}, noise_seed, 0.0, 0.0, 0.0);
  const auto& catalogue = dem::PhysicsCatalogue();
  const auto f = change.settings.find(kFrictionKey);
  const double moved = (f == change.settings.end() ? kFriction : f->second) - kFriction;
  const uint64_t chaos = Hash(change) ^ (packing * 0x9e3779b97f4a7c15ull);
  for (std::size_t m = 0; m < catalogue.size(); ++m) {
    const auto it = change.modules.find(catalogue[m].name);
    if (it == change.modules.end()) continue;
    const dem::ModuleParameter& p = catalogue[m].parameters.front();
    const double g = Strength(p, it->second.at(p.name));
    const std::size_t twin = (m ^ 1) < catalogue.size() ? m ^ 1 : m;
    const double own = std::sqrt(1.0 - s.alike * s.alike) - 1.0;
    for (int k = 0; k < kObservables; ++k) {
      out[k].value +=
          0.5 * g *
          (Pattern(m, k) * s.trade * moved / 10.0 + own * Pattern(m, k) + s.alike * Pattern(twin, k));
    }
  }
  for (int k = 0; k < kObservables; ++k) {
    out[k].value += PackingDeviation(s, packing, k) + s.chaos * Noise(chaos, k);
  }
  return out;
}

// The model in scene `s`, its packings numbered from `first_packing`: each case gets packings of its
// own, so that the model's ensemble error is drawn afresh with the recording and is not one error shared
// by every case.
inline dem::MeasureModel ModelIn(const CoverageScene& s, uint64_t first_packing = 0) {
  return [s, first_packing](const dem::ModelChange& c, const std::string&) {
    return ObserveIn(s, c, first_packing + static_cast<uint64_t>(c.realisation));
  };
}

struct CoverageCase {
  uint64_t first_packing = 0;  // the model's
  std::string scene;
  std::string module;
  double hidden = 0.0;
  double friction = 0.0;
  dem::ExplainResult result;
};

// Case `k` of module `m` in scene `s`: its hidden value, friction and recording (on a packing of its
// own), and the first of the model's packings.
inline CoverageCase MakeCoverageCase(const CoverageScene& s, std::size_t scene_index, std::size_t m,
                                     uint64_t k, std::vector<dem::Observable>* recording) {
  const dem::ModuleInfo& info = dem::PhysicsCatalogue()[m];
  const dem::ModuleParameter& p = info.parameters.front();
  const uint64_t seed = 1000003ull * (scene_index + 1) + 1009ull * m + k;
  const auto u = [&p](double x) { return p.log_scale ? std::log(x) : x; };
  const double strong = p.grows > 0 ? p.hi : p.lo;
  const double share = 0.35 + 0.45 * dem::detail::UniformAt(seed, 1);
  const double hidden_u = u(p.value) + share * (u(strong) - u(p.value));
  CoverageCase c;
  c.scene = s.name;
  c.module = info.name;
  c.hidden = p.log_scale ? std::exp(hidden_u) : hidden_u;
  c.friction = kFriction + 8.0 * (dem::detail::UniformAt(seed, 2) - 0.5);
  c.first_packing = 1000000 + 16 * seed;
  *recording = ObserveIn(s, With(info.name, p.name, c.hidden, c.friction), 100 + seed % 100000, 1 + seed);
  return c;
}

}  // namespace ctdic_test
