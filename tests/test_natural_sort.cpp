#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

#include "dic/volume_io.hpp"

TEST(NaturalLess, OrdersNumbersByValue) {
  EXPECT_TRUE(dic::NaturalLess("s_2.tif", "s_10.tif"));
  EXPECT_FALSE(dic::NaturalLess("s_10.tif", "s_2.tif"));
  EXPECT_TRUE(dic::NaturalLess("slice9", "slice10"));
}

TEST(NaturalLess, TreatsLeadingZerosAsTheSameNumberAndBreaksTiesByString) {
  EXPECT_TRUE(dic::NaturalLess("s_002.tif", "s_10.tif"));
  EXPECT_TRUE(dic::NaturalLess("s_01.tif", "s_1.tif") != dic::NaturalLess("s_1.tif", "s_01.tif"));
}

TEST(NaturalLess, SortsAScannerFolderIntoAcquisitionOrder) {
  std::vector<std::string> names = {"rec_100.tif", "rec_20.tif", "rec_3.tif", "REC_4.tif", "rec_1.tif"};
  std::sort(names.begin(), names.end(), dic::NaturalLess);
  const std::vector<std::string> expected = {"rec_1.tif", "rec_3.tif", "REC_4.tif", "rec_20.tif", "rec_100.tif"};
  EXPECT_EQ(names, expected);
}

TEST(NaturalLess, IsAStrictWeakOrder) {
  const std::vector<std::string> names = {"a", "a1", "a01", "a2", "b", "a10b", "a10a", "", "10", "9"};
  for (const auto& x : names) {
    EXPECT_FALSE(dic::NaturalLess(x, x)) << x;
    for (const auto& y : names) {
      if (x != y) {
        EXPECT_NE(dic::NaturalLess(x, y), dic::NaturalLess(y, x)) << x << " vs " << y;
      }
    }
  }
}

TEST(ParseSpacing, AcceptsOneOrThreeValues) {
  std::array<double, 3> s{};
  ASSERT_TRUE(dic::ParseSpacing("0.1", &s));
  EXPECT_EQ(s, (std::array<double, 3>{0.1, 0.1, 0.1}));
  ASSERT_TRUE(dic::ParseSpacing("0.1,0.1,0.25", &s));
  EXPECT_EQ(s[2], 0.25);
  ASSERT_TRUE(dic::ParseSpacing("0.1x0.2x0.3", &s));
  EXPECT_EQ(s[1], 0.2);
}

TEST(ParseSpacing, RejectsMalformedOrNonPositiveValues) {
  std::array<double, 3> s{};
  EXPECT_FALSE(dic::ParseSpacing("", &s));
  EXPECT_FALSE(dic::ParseSpacing("0.1,0.2", &s));
  EXPECT_FALSE(dic::ParseSpacing("0,1,1", &s));
  EXPECT_FALSE(dic::ParseSpacing("-0.1", &s));
  EXPECT_FALSE(dic::ParseSpacing("abc", &s));
  EXPECT_FALSE(dic::ParseSpacing("0.1,nan,0.1", &s));
  EXPECT_FALSE(dic::ParseSpacing("0.1mm", &s));
}
