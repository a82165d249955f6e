// The ranks of a job in one process: how tasks are dealt, and what a task that fails does to the rest.
#include <gtest/gtest.h>

#include <stdexcept>

#include "ctdic/cluster.hpp"

namespace {

TEST(Cluster, DealsTasksRoundRobinSoEveryTaskHasOneRank) {
  for (const int size : {1, 2, 3, 7}) {
    std::vector<int> owner(23, -1);
    for (int r = 0; r < size; ++r) {
      for (const std::size_t k : ctdic::ShareOf(owner.size(), r, size)) {
        EXPECT_EQ(owner[k], -1) << k;
        owner[k] = r;
      }
    }
    for (std::size_t k = 0; k < owner.size(); ++k) EXPECT_EQ(owner[k], static_cast<int>(k) % size);
  }
  EXPECT_TRUE(ctdic::ShareOf(2, 2, 3).empty());
}

TEST(Cluster, OneProcessRunsEveryTaskInOrderAndStopsAtTheFirstFailure) {
  const ctdic::Cluster& one = ctdic::Cluster::Get();
  ASSERT_EQ(one.size(), 1);
  EXPECT_EQ(one.Broadcast("x"), "x");
  std::vector<std::size_t> ran;
  const auto out = ctdic::RunOverRanks(
      one, 5,
      [&](std::size_t k) {
        ran.push_back(k);
        if (k == 2) throw std::runtime_error("task 2: its scan is truncated");
        return nlohmann::json{{"twice", 2 * k}};
      },
      "test");
  ASSERT_EQ(out.size(), 5u);
  EXPECT_EQ(ran, (std::vector<std::size_t>{0, 1, 2}));
  EXPECT_TRUE(out[0].ok);
  EXPECT_EQ(out[1].report["twice"], 2);
  EXPECT_FALSE(out[2].ok);
  EXPECT_EQ(out[2].failure, "task 2: its scan is truncated");
  for (const std::size_t k : {3u, 4u}) {
    EXPECT_FALSE(out[k].ok);
    EXPECT_NE(out[k].failure.find("not run: an earlier one on rank 0 of 1"), std::string::npos) << out[k].failure;
  }
  // The set-up's error is the root's own: it reaches the caller unchanged.
  EXPECT_THROW(ctdic::SetUpOnRoot(one, []() -> nlohmann::json { throw std::invalid_argument("bad"); }),
               std::invalid_argument);
  EXPECT_EQ(ctdic::SetUpOnRoot(one, [] { return nlohmann::json{{"a", 1}}; })["a"], 1);
}

}  // namespace
