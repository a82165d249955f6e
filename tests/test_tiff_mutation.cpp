// Mutated TIFF files (flipped bytes, truncation) either load or fail with VolumeIoError: never a
// crash, a hang or another exception. The libFuzzer target (tests/fuzz) explores further.
#include <gtest/gtest.h>
#include <tiffio.h>

#include "detail/tiff_internal.hpp"
#include "test_support.hpp"

namespace {

uint64_t Next(uint64_t* state) {
  *state ^= *state << 13;
  *state ^= *state >> 7;
  *state ^= *state << 17;
  return *state;
}

struct Outcome {
  int loaded = 0;
  int refused = 0;
};

Outcome MutateAndLoad(const std::vector<uint8_t>& original, int trials, uint64_t seed) {
  Outcome outcome;
  uint64_t state = seed;
  for (int t = 0; t < trials; ++t) {
    std::vector<uint8_t> bytes = original;
    const int kind = static_cast<int>(Next(&state) % 3);
    if (kind == 0) {
      bytes.resize(Next(&state) % bytes.size());
    } else {
      const int flips = 1 + static_cast<int>(Next(&state) % 8);
      // Most of the structure is in the header and the directories: favour the first and last 512 bytes.
      for (int f = 0; f < flips; ++f) {
        size_t at = Next(&state) % bytes.size();
        if (kind == 1) at = (Next(&state) % 2) ? at % 512 : bytes.size() - 1 - at % 512;
        bytes[at] = static_cast<uint8_t>(Next(&state));
      }
    }
    try {
      dic::detail::ReadTiffFromMemory(bytes.data(), bytes.size(), "mutant", 1 << 22);
      ++outcome.loaded;
    } catch (const dic::VolumeIoError&) {
      ++outcome.refused;
    }
    // Any other exception escapes and fails the test.
  }
  return outcome;
}

TEST(TiffMutation, EveryMutantLoadsOrIsRefusedCleanly) {
  ctdic_test::TempDir tmp;
  for (uint16_t compression : {COMPRESSION_NONE, COMPRESSION_ADOBE_DEFLATE, COMPRESSION_LZW}) {
    SCOPED_TRACE(compression);
    ctdic_test::TiffSpec spec;
    spec.width = 40;
    spec.height = 30;
    spec.pages = 3;
    spec.bits = 16;
    spec.compression = compression;
    spec.rows_per_strip = 8;
    ctdic_test::WriteTiff(tmp.file("seed.tif"), spec);
    const std::vector<uint8_t> original = ctdic_test::ReadFileBytes(tmp.file("seed.tif"));
    const Outcome o = MutateAndLoad(original, 700, 0x9e3779b97f4a7c15ull + compression);
    EXPECT_EQ(o.loaded + o.refused, 700);
    // Truncation alone (a third of the trials) is always refused, so many must be.
    EXPECT_GT(o.refused, 200);
  }
}

TEST(TiffMutation, TheUnmutatedSeedLoads) {
  ctdic_test::TempDir tmp;
  ctdic_test::TiffSpec spec;
  spec.pages = 2;
  ctdic_test::WriteTiff(tmp.file("seed.tif"), spec);
  const std::vector<uint8_t> bytes = ctdic_test::ReadFileBytes(tmp.file("seed.tif"));
  const dic::Volume v = dic::detail::ReadTiffFromMemory(bytes.data(), bytes.size(), "seed", 1 << 22);
  EXPECT_EQ(v.dims(), (dic::Dims{16, 12, 2}));
}

}  // namespace
