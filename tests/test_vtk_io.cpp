// field.vti: the XML header describes the grid in mm, and the appended binary arrays hold the values.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "dic/vtk_io.hpp"
#include "test_support.hpp"

namespace {

dic::DisplacementField SmallField() {
  dic::DisplacementField f = ctdic_test::GridField({3, 2, 2}, {10, 20, 30}, 5, [](const std::array<double, 3>& x) {
    return std::array<double, 3>{0.1 * (x[0] - 10) / 5, -0.2, 0.01 * (x[2] - 30) / 5};
  });
  f.points[4].status = dic::PointStatus::kLowTexture;
  f.points[4].displacement = {NAN, NAN, NAN};
  return f;
}

TEST(FieldVti, DescribesTheGridInMillimetresAndHoldsTheArrays) {
  ctdic_test::TempDir tmp;
  const dic::DisplacementField field = SmallField();
  const dic::StrainField strain = dic::ComputeStrain(field, {0.1, 0.1, 0.2});
  dic::WriteFieldVti(field, &strain, {0.1, 0.1, 0.2}, tmp.file("field.vti"));
  const std::vector<uint8_t> bytes = ctdic_test::ReadFileBytes(tmp.file("field.vti"));
  const std::string text(bytes.begin(), bytes.end());
  EXPECT_NE(text.find("WholeExtent=\"0 2 0 1 0 1\""), std::string::npos);
  EXPECT_NE(text.find("Origin=\"1 2 6\""), std::string::npos) << text.substr(0, 400);
  EXPECT_NE(text.find("Spacing=\"0.5 0.5 1\""), std::string::npos);
  for (const char* name : {"displacement_mm", "zncc", "status", "strain", "volumetric", "strain_valid"}) {
    EXPECT_NE(text.find(std::string("Name=\"") + name + "\""), std::string::npos) << name;
  }
  // First block: displacement_mm, 12 points x 3 floats after a UInt64 byte count.
  const std::size_t start = text.find("<AppendedData encoding=\"raw\">\n   _") + std::strlen("<AppendedData encoding=\"raw\">\n   _");
  uint64_t size = 0;
  std::memcpy(&size, bytes.data() + start, 8);
  EXPECT_EQ(size, 12u * 3u * 4u);
  float u[6];
  std::memcpy(u, bytes.data() + start + 8, sizeof u);
  EXPECT_FLOAT_EQ(u[3], 0.1f * 0.1f);  // point 1: ux = 0.1 voxel = 0.01 mm
  EXPECT_FLOAT_EQ(u[4], -0.2f * 0.1f);
  float nan_point[3];
  std::memcpy(nan_point, bytes.data() + start + 8 + 4 * 3 * 4, sizeof nan_point);
  EXPECT_TRUE(std::isnan(nan_point[0]));
  EXPECT_NE(text.rfind("</VTKFile>"), std::string::npos);
}

}  // namespace
