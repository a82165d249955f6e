// Counter-based random numbers (splitmix64): the same on every machine and for every thread count.
#pragma once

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

}  // namespace dem::detail
