// The bundled synthetic scans (data_synthetic/) are what data_synthetic/regenerate.sh makes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "dic/volume_io.hpp"
#include "test_support.hpp"

namespace {

TEST(BundledData, RegeneratesWithinOneGreyLevel) {
  ctdic_test::TempDir tmp;
  const std::string script = std::string(CTDIC_SOURCE_DIR) + "/data_synthetic/regenerate.sh";
  const std::string command = "'" + script + "' '" + CTDIC_BINARY + "' '" + tmp.path() + "' granular-pair >/dev/null";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  for (const char* name : {"reference.tif", "deformed.tif"}) {
    SCOPED_TRACE(name);
    const dic::Volume bundled = dic::LoadVolume(std::string(CTDIC_SOURCE_DIR) + "/data_synthetic/granular-pair/" + name);
    const dic::Volume fresh = dic::LoadVolume(tmp.file(std::string("granular-pair/") + name));
    ASSERT_EQ(bundled.dims(), fresh.dims());
    EXPECT_EQ(bundled.spacing_mm, fresh.spacing_mm);
    // Tolerances allow last-bit floating-point differences between compilers to flip a rounding.
    int64_t off_by_one = 0;
    for (int64_t i = 0; i < bundled.voxel_count(); ++i) {
      const float d = std::abs(bundled.data()[i] - fresh.data()[i]);
      ASSERT_LE(d, 1.0f) << "voxel " << i;
      off_by_one += d > 0.0f;
    }
    EXPECT_LE(off_by_one, bundled.voxel_count() / 1000);
  }
}

}  // namespace
