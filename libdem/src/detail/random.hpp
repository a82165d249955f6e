// Counter-based random numbers (splitmix64): the same on every machine and for every thread count.
#pragma once

#include <cmath>
#include <cstdint>

namespace dem::detail {

inline uint64_t SplitMix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// A 64-bit hash as a uniform double in [0, 1) (its top 53 bits).
inline double ToUnit(uint64_t h) { return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0); }

// Uniform in [0, 1) from the counter `i` of stream `key`.
inline double UniformAt(uint64_t key, uint64_t i) { return ToUnit(SplitMix64(key ^ SplitMix64(i))); }

// Standard normal from the counter `i` of stream `key` (Box-Muller from counters 2i and 2i + 1).
inline double NormalAt(uint64_t key, uint64_t i) {
  const double u = UniformAt(key, 2 * i);
  const double u1 = u > 1e-300 ? u : 1e-300;
  const double u2 = UniformAt(key, 2 * i + 1);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
}

}  // namespace dem::detail
