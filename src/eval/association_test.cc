#include "eval/association.h"

#include <gtest/gtest.h>

#include <map>

#include "eval/example_trajectories.h"

namespace dspslam::eval {
namespace {

io::Trajectory WithTimes(const std::vector<int64_t>& times_ns) {
  io::Trajectory t;
  for (int64_t time : times_ns) t.push_back({time, geometry::SE3()});
  return t;
}

std::vector<std::pair<std::size_t, std::size_t>> Pairs(const Association& a) {
  std::vector<std::pair<std::size_t, std::size_t>> out;
  for (const PosePair& p : a.pairs) out.emplace_back(p.gt, p.est);
  return out;
}

constexpr int64_t kMs = 1'000'000;

TEST(Association, JitteredStampsAndMissingPosesFindTheirTruePartner) {
  const io::Trajectory gt = testdata::MakeSmoothPath(400, 1'000 * kMs);
  testdata::DeterministicRng rng(3);
  io::Trajectory est;
  std::map<std::size_t, std::size_t> expected;  // est index -> gt index
  std::size_t unmatched = 0;
  for (std::size_t k = 0; k < gt.size(); ++k) {
    if (k % 7 == 3 || (k >= 150 && k < 170)) continue;  // dropped poses and a gap
    // Jitter within ±8 ms (inside the 10 ms tolerance); every 50th pose 30–40 ms late (outside).
    int64_t jitter = static_cast<int64_t>((2 * rng.Uniform() - 1) * 8 * kMs);
    const bool late = k % 50 == 10;
    if (late) jitter = 30 * kMs + static_cast<int64_t>(rng.Uniform() * 10 * kMs);
    if (!late) expected[est.size()] = k;
    unmatched += late ? 1 : 0;
    est.push_back({gt[k].t_ns + jitter, gt[k].T_world_body});
  }
  // Estimates before the first and after the last ground-truth pose.
  est.insert(est.begin(), {gt.front().t_ns - 200 * kMs, geometry::SE3()});
  est.push_back({gt.back().t_ns + 500 * kMs, geometry::SE3()});
  std::map<std::size_t, std::size_t> shifted;
  for (const auto& [e, g] : expected) shifted[e + 1] = g;

  const Association a = AssociateByTimestamp(gt, est, 10 * kMs);
  EXPECT_EQ(a.mode, AssociationMode::kTimestamp);
  EXPECT_EQ(a.max_dt_ns, 10 * kMs);
  ASSERT_EQ(a.pairs.size(), shifted.size());
  EXPECT_EQ(est.size(), a.pairs.size() + unmatched + 2);
  std::size_t i = 0;
  for (const auto& [e, g] : shifted) {
    EXPECT_EQ(a.pairs[i].est, e);
    EXPECT_EQ(a.pairs[i].gt, g);
    ++i;
  }
  EXPECT_TRUE(a.warnings.empty());
}

TEST(Association, OneToOneMonotoneNearestWins) {
  const io::Trajectory gt = WithTimes({0, 100 * kMs, 200 * kMs, 300 * kMs});
  // Three estimates near gt 1 (the middle one is nearest), one near gt 3, one in between.
  const io::Trajectory est =
      WithTimes({96 * kMs, 101 * kMs, 104 * kMs, 150 * kMs, 298 * kMs, 302 * kMs});
  const Association a = AssociateByTimestamp(gt, est, 10 * kMs);
  const std::vector<std::pair<std::size_t, std::size_t>> expected = {{1, 1}, {3, 4}};
  EXPECT_EQ(Pairs(a), expected);  // 302 ms ties 298 ms on |dt| = 2 ms: the earlier keeps it
}

TEST(Association, TiesGoToTheEarlierGroundTruthPose) {
  const io::Trajectory gt = WithTimes({0, 10 * kMs});
  const io::Trajectory est = WithTimes({5 * kMs});
  const std::vector<std::pair<std::size_t, std::size_t>> expected = {{0, 0}};
  EXPECT_EQ(Pairs(AssociateByTimestamp(gt, est, 5 * kMs)), expected);
  EXPECT_TRUE(AssociateByTimestamp(gt, est, 4 * kMs).pairs.empty());
}

TEST(Association, HigherRateEstimateKeepsOnlyNearestPerGroundTruthPose) {
  const io::Trajectory gt = testdata::MakeSmoothPath(50, 0, 100 * kMs);           // 10 Hz
  const io::Trajectory est = testdata::MakeSmoothPath(150, 1 * kMs, 33'333'333);  // 30 Hz
  const Association a = AssociateByTimestamp(gt, est, 10 * kMs);
  ASSERT_GE(a.pairs.size(), 45u);
  for (std::size_t i = 0; i < a.pairs.size(); ++i) {
    const int64_t dt = std::abs(est[a.pairs[i].est].t_ns - gt[a.pairs[i].gt].t_ns);
    EXPECT_LE(dt, 10 * kMs);
    if (i > 0) {
      EXPECT_GT(a.pairs[i].gt, a.pairs[i - 1].gt);
      EXPECT_GT(a.pairs[i].est, a.pairs[i - 1].est);
    }
    // No other estimate is nearer to this ground-truth pose.
    for (const auto& pose : est) {
      EXPECT_GE(std::abs(pose.t_ns - gt[a.pairs[i].gt].t_ns), dt);
    }
  }
  EXPECT_TRUE(a.warnings.empty());
}

TEST(Association, WarnsWhenFewEstimatesMatch) {
  const io::Trajectory gt = WithTimes({0, 1000 * kMs, 2000 * kMs, 3000 * kMs});
  const io::Trajectory est = WithTimes({0, 300 * kMs, 600 * kMs, 900 * kMs, 1200 * kMs});
  const Association a = AssociateByTimestamp(gt, est, 10 * kMs);
  EXPECT_EQ(a.pairs.size(), 1u);
  ASSERT_EQ(a.warnings.size(), 1u);
  EXPECT_NE(a.warnings[0].find("only 1 of 5 estimated poses"), std::string::npos) << a.warnings[0];
}

TEST(Association, ByIndexUsesTheShorterWithAWarning) {
  const io::Trajectory gt = WithTimes({0, 1, 2, 3, 4});
  const io::Trajectory est = WithTimes({10, 20, 30});
  const Association a = AssociateByIndex(gt, est);
  const std::vector<std::pair<std::size_t, std::size_t>> expected = {{0, 0}, {1, 1}, {2, 2}};
  EXPECT_EQ(Pairs(a), expected);
  ASSERT_EQ(a.warnings.size(), 1u);
  EXPECT_NE(a.warnings[0].find("ground truth has 5 poses, estimate 3"), std::string::npos);
  EXPECT_TRUE(AssociateByIndex(est, est).warnings.empty());
}

TEST(Association, EmptyInputsAndModeNames) {
  EXPECT_TRUE(AssociateByTimestamp({}, WithTimes({1})).pairs.empty());
  EXPECT_TRUE(AssociateByTimestamp(WithTimes({1}), {}).pairs.empty());
  EXPECT_THROW(AssociateByTimestamp(WithTimes({2, 1}), WithTimes({1})), std::logic_error);
  EXPECT_EQ(ParseAssociationMode("time"), AssociationMode::kTimestamp);
  EXPECT_EQ(ParseAssociationMode("index"), AssociationMode::kIndex);
  EXPECT_EQ(ParseAssociationMode("x"), std::nullopt);
  EXPECT_EQ(ToString(AssociationMode::kIndex), "index");
}

}  // namespace
}  // namespace dspslam::eval
