#include "features/matcher.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <span>
#include <stdexcept>
#include <vector>

#include "features/features_test_util.h"

namespace dspslam::features {
namespace {

using geometry::Vec2;

/// A frame and its copy warped by a known rotation + shift, with features of both.
struct WarpedPair {
  cv::Mat warp;  // 2×3, prev pixel -> cur pixel
  FeatureSet prev, cur;
  std::vector<Vec2> pred;  // warp applied to prev keypoints
};

WarpedPair MakePair(const cv::Mat& image, const OrbExtractor& extractor, double deg, double dx,
                    double dy) {
  WarpedPair p;
  p.warp = test::RotationShift(image.size(), deg, dx, dy);
  cv::Mat warped;
  cv::warpAffine(image, warped, p.warp, image.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT_101);
  p.prev = extractor.Extract(image);
  p.cur = extractor.Extract(warped);
  for (const auto& kp : p.prev.keypoints) p.pred.push_back(test::Apply(p.warp, kp.uv));
  return p;
}

struct MatchStats {
  int matched = 0, correct = 0;
  std::vector<double> angle_errors_deg;  // of the correct matches, vs the known turn
};

/// True when cur keypoint j lies within 2 px of where the warp puts prev keypoint i, the 2 px
/// counted on the keypoint's own pyramid level (a level-l corner is only located to ±scale/2
/// level-0 px in each image, so 2 level-0 px would call many right coarse matches wrong).
bool IsCorrect(const WarpedPair& p, const OrbExtractor& extractor, int i, int j) {
  const double tolerance = 2.0 * extractor.ScaleOfLevel(p.prev.keypoints[i].octave);
  return (p.cur.keypoints[j].uv - p.pred[i]).norm() <= tolerance;
}

MatchStats Evaluate(const WarpedPair& p, const OrbExtractor& extractor,
                    const std::vector<int>& matches) {
  MatchStats s;
  const double turn = test::TurnDeg(p.warp);
  for (size_t i = 0; i < matches.size(); ++i) {
    if (matches[i] < 0) continue;
    ++s.matched;
    if (IsCorrect(p, extractor, static_cast<int>(i), matches[i])) {
      ++s.correct;
      s.angle_errors_deg.push_back(std::abs(test::AngleDiffDeg(
          p.cur.keypoints[matches[i]].angle_deg - p.prev.keypoints[i].angle_deg, turn)));
    }
  }
  return s;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? std::numeric_limits<double>::quiet_NaN() : v[v.size() / 2];
}

void ExpectOneToOne(const std::vector<int>& matches) {
  std::set<int> used;
  for (const int j : matches) {
    if (j >= 0) {
      EXPECT_TRUE(used.insert(j).second) << "keypoint " << j << " matched twice";
    }
  }
}

cv::Mat RandomDescriptors(int n, std::mt19937* rng) {
  cv::Mat d(n, 32, CV_8U);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 32; ++k) d.at<uint8_t>(i, k) = static_cast<uint8_t>(byte(*rng));
  }
  return d;
}

TEST(MatcherOptions, Check) {
  EXPECT_NO_THROW(MatcherOptions{}.Check());
  MatcherOptions o;
  o.ratio = 0.0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.ratio = 1.5;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.max_distance = 300;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.tight_distance = -1;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.orientation_bins = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

TEST(HammingDistance, EqualsCvNorm) {
  std::mt19937 rng(1);
  const cv::Mat a = RandomDescriptors(500, &rng), b = RandomDescriptors(500, &rng);
  for (int i = 0; i < a.rows; ++i) {
    ASSERT_EQ(HammingDistance(a.ptr<uint8_t>(i), b.ptr<uint8_t>(i)),
              static_cast<int>(cv::norm(a.row(i), b.row(i), cv::NORM_HAMMING)));
  }
  EXPECT_EQ(HammingDistance(a.ptr<uint8_t>(3), a.ptr<uint8_t>(3)), 0);
  std::vector<uint8_t> zeros(33, 0), ones(33, 0xff);
  EXPECT_EQ(HammingDistance(zeros.data() + 1, ones.data() + 1), 256);  // unaligned rows
}

TEST(FeatureGrid, NearEqualsBruteForce) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-40, 680), v(-40, 520);
  std::uniform_int_distribution<int> level(0, 7);
  std::vector<Keypoint> kps(3000);
  for (auto& kp : kps) {
    kp.uv = Vec2(u(rng), v(rng));  // some outside the 640 × 480 image: clamped into the grid
    kp.octave = level(rng);
  }
  kps[5].uv = Vec2(std::numeric_limits<double>::quiet_NaN(), 3);  // never found
  const FeatureGrid grid(kps, 640, 480, 32);
  std::uniform_real_distribution<double> radius(0, 60);
  for (int q = 0; q < 400; ++q) {
    const Vec2 uv(u(rng), v(rng));
    const double r = radius(rng);
    const int lo = q % 3 == 0 ? -1 : level(rng);
    const int hi = q % 4 == 0 ? -1 : std::max(lo, level(rng));
    std::vector<int> expected;
    for (int i = 0; i < static_cast<int>(kps.size()); ++i) {
      if (lo >= 0 && kps[i].octave < lo) continue;
      if (hi >= 0 && kps[i].octave > hi) continue;
      if ((kps[i].uv - uv).norm() <= r) expected.push_back(i);
    }
    ASSERT_EQ(grid.Near(uv, r, lo, hi), expected) << "query " << q;
  }
  EXPECT_TRUE(grid.Near(Vec2(std::nan(""), 1.0), 10).empty());
}

class WarpedFrames : public ::testing::TestWithParam<bool> {
 protected:
  // Synthetic texture everywhere; the KITTI frame when the shared data is there.
  cv::Mat Image() {
    if (!GetParam()) return test::TexturedImage();
    const auto seq = testing::SharedData(test::kKittiSequence);
    if (!seq) return {};
    const auto path = test::KittiFramePath(*seq);
    return path ? cv::imread(path->string(), cv::IMREAD_GRAYSCALE) : cv::Mat();
  }
};

TEST_P(WarpedFrames, MatchFramesIsCorrectAndOrientationConsistent) {
  const cv::Mat image = Image();
  if (image.empty()) GTEST_SKIP() << "KITTI frame not found in the shared data; skipping";
  const OrbExtractor extractor(OrbOptions{});
  const WarpedPair p = MakePair(image, extractor, 8.0, 12.0, -5.0);
  const FeatureGrid grid(p.cur.keypoints, image.cols, image.rows);
  const MatcherOptions options;
  const std::vector<int> matches =
      MatchFrames(p.prev, p.cur, grid, extractor, p.pred, 15.0, options);
  ASSERT_EQ(static_cast<int>(matches.size()), p.prev.size());
  ExpectOneToOne(matches);
  const MatchStats s = Evaluate(p, extractor, matches);
  EXPECT_GE(s.matched, 0.4 * p.prev.size());
  EXPECT_GE(s.correct, 0.9 * s.matched) << s.correct << " of " << s.matched;
  // The keypoint angles turn with the image: the warp turns directions by TurnDeg (−8°).
  EXPECT_LT(Median(s.angle_errors_deg), 3.0);
  const auto within = std::count_if(s.angle_errors_deg.begin(), s.angle_errors_deg.end(),
                                    [](double e) { return e < 15.0; });
  EXPECT_GE(within, 0.95 * s.correct);
}

TEST_P(WarpedFrames, MatchByProjectionRespectsTakenAndIsCorrect) {
  const cv::Mat image = Image();
  if (image.empty()) GTEST_SKIP() << "KITTI frame not found in the shared data; skipping";
  const OrbExtractor extractor(OrbOptions{});
  const WarpedPair p = MakePair(image, extractor, -5.0, -7.0, 4.0);
  const FeatureGrid grid(p.cur.keypoints, image.cols, image.rows);
  // Map points come with a good pose prediction: a tracking-like radius of 4 px (× level scale).
  constexpr double kRadius = 4.0;
  std::vector<ProjectedPoint> points(p.prev.size());
  for (int i = 0; i < p.prev.size(); ++i) {
    points[i].uv = p.pred[i];
    points[i].predicted_level = p.prev.keypoints[i].octave;
    points[i].descriptor = p.prev.descriptor(i);
  }
  const std::vector<int> matches =
      MatchByProjection(p.cur, grid, extractor, points, kRadius, MatcherOptions{});
  ASSERT_EQ(matches.size(), points.size());
  ExpectOneToOne(matches);
  const MatchStats s = Evaluate(p, extractor, matches);
  EXPECT_GE(s.matched, 0.4 * p.prev.size());
  EXPECT_GE(s.correct, 0.9 * s.matched) << s.correct << " of " << s.matched;

  // Keypoints marked taken (here every third one the first pass chose, and every fifth
  // keypoint) are never used, and the new matches are marked.
  std::vector<bool> taken(p.cur.size(), false);
  for (size_t i = 0; i < matches.size(); i += 3) {
    if (matches[i] >= 0) taken[matches[i]] = true;
  }
  for (int j = 0; j < p.cur.size(); j += 5) taken[j] = true;
  const std::vector<bool> taken_before = taken;
  const std::vector<int> second =
      MatchByProjection(p.cur, grid, extractor, points, kRadius, MatcherOptions{}, &taken);
  ExpectOneToOne(second);
  int fresh = 0;
  for (const int j : second) {
    if (j < 0) continue;
    EXPECT_FALSE(taken_before[j]) << "used a taken keypoint";
    EXPECT_TRUE(taken[j]);
    ++fresh;
  }
  EXPECT_GT(fresh, 0);
  EXPECT_EQ(std::count(taken.begin(), taken.end(), true),
            std::count(taken_before.begin(), taken_before.end(), true) + fresh);
  std::vector<bool> wrong_size(3);
  EXPECT_THROW(
      MatchByProjection(p.cur, grid, extractor, points, kRadius, MatcherOptions{}, &wrong_size),
      std::invalid_argument);

  // Without a prediction (NaN) or descriptor nothing is matched.
  points[0].uv = Vec2(std::nan(""), 0);
  points[1].descriptor = nullptr;
  const auto again = MatchByProjection(p.cur, grid, extractor, points, kRadius, MatcherOptions{});
  EXPECT_EQ(again[0], -1);
  EXPECT_EQ(again[1], -1);
}

TEST_P(WarpedFrames, MatchConstrainedUnderAnEpipolarLikePredicate) {
  const cv::Mat image = Image();
  if (image.empty()) GTEST_SKIP() << "KITTI frame not found in the shared data; skipping";
  const OrbExtractor extractor(OrbOptions{});
  const WarpedPair p = MakePair(image, extractor, 4.0, 20.0, 0.0);
  std::vector<int> a_idx, b_idx;
  for (int i = 0; i < p.prev.size(); i += 2) a_idx.push_back(i);  // a subset of each side
  for (int j = 0; j < p.cur.size(); ++j) {
    if (p.cur.keypoints[j].uv.x() > 200) b_idx.push_back(j);
  }
  int calls = 0;
  auto allowed = [&](int i, int j) {
    ++calls;
    return (p.cur.keypoints[j].uv - p.pred[i]).norm() < 25.0;
  };
  const auto pairs = MatchConstrained(p.prev, a_idx, p.cur, b_idx, allowed, MatcherOptions{});
  EXPECT_GT(calls, 0);
  const std::set<int> a_set(a_idx.begin(), a_idx.end()), b_set(b_idx.begin(), b_idx.end());
  std::set<int> used_a, used_b;
  int correct = 0;
  for (const auto& [i, j] : pairs) {
    EXPECT_TRUE(a_set.count(i));
    EXPECT_TRUE(b_set.count(j));
    EXPECT_TRUE((p.cur.keypoints[j].uv - p.pred[i]).norm() < 25.0) << "predicate ignored";
    EXPECT_TRUE(used_a.insert(i).second);
    EXPECT_TRUE(used_b.insert(j).second);
    EXPECT_LE(HammingDistance(p.prev.descriptor(i), p.cur.descriptor(j)), 50);
    correct += IsCorrect(p, extractor, i, j);
  }
  EXPECT_GE(pairs.size(), 0.25 * a_idx.size());
  EXPECT_GE(correct, 0.9 * pairs.size());
}

INSTANTIATE_TEST_SUITE_P(SyntheticAndKitti, WarpedFrames, ::testing::Values(false, true),
                         [](const auto& info) { return info.param ? "Kitti" : "Synthetic"; });

TEST(MatchConstrained, RespectsThePredicateAndIsOneToOne) {
  std::mt19937 rng(3);
  FeatureSet a, b;
  a.descriptors = RandomDescriptors(300, &rng);
  a.keypoints.resize(300);
  // b: noisy copies of a in reverse order (≤ 8 flipped bits), then 100 distractors.
  b.descriptors.create(400, 32, CV_8U);
  std::uniform_int_distribution<int> bit(0, 255), flips(0, 8);
  for (int i = 0; i < 300; ++i) {
    a.descriptors.row(i).copyTo(b.descriptors.row(299 - i));
    for (int f = flips(rng); f > 0; --f) {
      const int k = bit(rng);
      b.descriptors.at<uint8_t>(299 - i, k / 8) ^= static_cast<uint8_t>(1 << (k % 8));
    }
  }
  RandomDescriptors(100, &rng).copyTo(b.descriptors.rowRange(300, 400));
  b.keypoints.resize(400);
  std::vector<int> a_idx(300), b_idx(400);
  for (int i = 0; i < 300; ++i) a_idx[i] = i;
  for (int j = 0; j < 400; ++j) b_idx[j] = j;
  // The true partner of every 5th keypoint is forbidden; each such keypoint then only has
  // random candidates (distance ~128), which fail the tight threshold.
  auto allowed = [](int i, int j) { return !(i % 5 == 0 && j == 299 - i); };
  const auto pairs = MatchConstrained(a, a_idx, b, b_idx, allowed, MatcherOptions{});
  std::set<int> used_b;
  int right = 0;
  for (const auto& [i, j] : pairs) {
    EXPECT_TRUE(allowed(i, j));
    EXPECT_TRUE(used_b.insert(j).second);
    right += j == 299 - i;
  }
  EXPECT_EQ(right, static_cast<int>(pairs.size()));
  EXPECT_EQ(right, 240);  // every allowed true pair

  // Two a keypoints with the same descriptor want the same b: only the mutual best (the
  // first) gets it, the other stays unmatched.
  a.descriptors.row(1).copyTo(a.descriptors.row(2));
  const auto dup = MatchConstrained(
      a, {1, 2}, b, b_idx, [](int, int) { return true; }, MatcherOptions{});
  ASSERT_EQ(dup.size(), 1u);
  EXPECT_EQ(dup[0], std::make_pair(1, 298));

  // Nothing allowed: nothing matched.
  EXPECT_TRUE(MatchConstrained(
                  a, a_idx, b, b_idx, [](int, int) { return false; }, MatcherOptions{})
                  .empty());

  // Candidate lists instead of a predicate (the mapper's epipolar search): the allowed b's of
  // each a, in reverse and with every third one left out, give the pairs the predicate with
  // the same pairs left out gives; a bad candidate index throws.
  auto kept = [&](int i, int j) { return allowed(i, j) && (i + j) % 3 != 0; };
  std::vector<int> list;
  auto reversed = [&](int i) {
    list.clear();
    for (auto it = b_idx.rbegin(); it != b_idx.rend(); ++it) {
      if (kept(i, *it)) list.push_back(*it);
    }
    return std::span<const int>(list);
  };
  const auto by_list = MatchCandidates(a, a_idx, b, reversed, MatcherOptions{});
  const auto by_predicate = MatchConstrained(a, a_idx, b, b_idx, kept, MatcherOptions{});
  EXPECT_EQ(by_list, by_predicate);
  EXPECT_GT(by_list.size(), 100u);
  EXPECT_LT(by_list.size(), pairs.size());
  const std::vector<int> bad = {400};
  EXPECT_THROW(MatchCandidates(
                   a, a_idx, b, [&](int) { return std::span<const int>(bad); }, MatcherOptions{}),
               std::out_of_range);
}

TEST(FilterByOrientation, RemovesInjectedWrongMatches) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> angle(0, 360), noise(-3, 3), wrong(60, 340);
  constexpr int kGood = 200, kBad = 60;
  std::vector<Keypoint> a(kGood + kBad), b(kGood + kBad);
  std::vector<int> matches(kGood + kBad);
  for (int i = 0; i < kGood + kBad; ++i) {
    a[i].angle_deg = static_cast<float>(angle(rng));
    // True rotation +30° (bins of 12°: all in bin 2); wrong ones anywhere at least 30° away.
    const double d = i < kGood ? 30.0 + noise(rng) : 30.0 + wrong(rng);
    b[kGood + kBad - 1 - i].angle_deg = static_cast<float>(std::fmod(a[i].angle_deg + d, 360.0));
    matches[i] = kGood + kBad - 1 - i;
  }
  matches[7] = -1;  // unmatched entries stay unmatched
  FilterByOrientation(a, b, 30, &matches);
  EXPECT_EQ(matches[7], -1);
  for (int i = 0; i < kGood; ++i) {
    if (i != 7) {
      EXPECT_EQ(matches[i], kGood + kBad - 1 - i) << "good match " << i << " removed";
    }
  }
  for (int i = kGood; i < kGood + kBad; ++i) EXPECT_EQ(matches[i], -1) << "wrong match kept";
}

TEST(FilterByOrientation, KeepsARotationSplitOverTwoBins) {
  // A true rotation on a bin edge (36°) fills two neighbouring bins about equally: both stay.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> angle(0, 360), noise(-2, 2);
  std::vector<Keypoint> a(100), b(100);
  std::vector<int> matches(100);
  for (int i = 0; i < 100; ++i) {
    a[i].angle_deg = static_cast<float>(angle(rng));
    b[i].angle_deg =
        static_cast<float>(std::fmod(a[i].angle_deg + 36.0 + noise(rng) + 360.0, 360.0));
    matches[i] = i;
  }
  FilterByOrientation(a, b, 30, &matches);
  EXPECT_EQ(std::count(matches.begin(), matches.end(), -1), 0);
}

}  // namespace
}  // namespace dspslam::features
