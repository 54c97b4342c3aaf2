#include "geometry/ransac.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <vector>

namespace dspslam::geometry {
namespace {

TEST(Ransac, IterationCountFollowsTheFormula) {
  // log(0.01) / log(1 − 0.5³) = 34.5 → 35.
  EXPECT_EQ(RansacIterations(0.99, 0.5, 3, 1000), 35);
  EXPECT_EQ(RansacIterations(0.99, 0.5, 3, 20), 20);  // capped
  EXPECT_EQ(RansacIterations(0.99, 1.0, 3, 1000), 0);
  EXPECT_EQ(RansacIterations(0.99, 0.0, 3, 1000), 1000);
  EXPECT_EQ(RansacIterations(0.99, 1e-6, 3, 1000), 1000);  // w³ underflows log(1 − w³)
}

TEST(Ransac, SamplerDrawsDistinctIndicesReproducibly) {
  IndexSampler a(42), b(42);
  std::vector<int> counts(5, 0);
  for (int k = 0; k < 3000; ++k) {
    std::array<int, 3> sa{}, sb{};
    a.Sample(5, sa);
    b.Sample(5, sb);
    EXPECT_EQ(sa, sb);
    std::sort(sa.begin(), sa.end());
    EXPECT_TRUE(std::adjacent_find(sa.begin(), sa.end()) == sa.end());
    for (const int i : sa) {
      ASSERT_GE(i, 0);
      ASSERT_LT(i, 5);
      ++counts[static_cast<size_t>(i)];
    }
  }
  // Each index is in 3/5 of the samples: 1800 ± ~4σ (σ ≈ 27).
  for (const int c : counts) EXPECT_NEAR(c, 1800, 110);
  std::array<int, 4> too_many{};
  EXPECT_THROW(a.Sample(3, too_many), std::logic_error);
}

}  // namespace
}  // namespace dspslam::geometry
