#include "features/orb_extractor.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <thread>
#include <vector>

#include <opencv2/features2d.hpp>

#include "features/features_test_util.h"

namespace dspslam::features {
namespace {

cv::Mat KittiFrame(const std::filesystem::path& seq) {
  const auto path = test::KittiFramePath(seq);
  if (!path) return {};
  return cv::imread(path->string(), cv::IMREAD_GRAYSCALE);
}

struct Spread {
  double covered;    // share of grid cells holding a keypoint
  double max_share;  // largest share of the keypoints in one cell
};

Spread SpreadOf(const std::vector<geometry::Vec2>& pts, cv::Size size, int cols, int rows) {
  std::vector<int> count(cols * rows, 0);
  for (const auto& p : pts) {
    const int c = std::clamp(static_cast<int>(p.x() * cols / size.width), 0, cols - 1);
    const int r = std::clamp(static_cast<int>(p.y() * rows / size.height), 0, rows - 1);
    ++count[r * cols + c];
  }
  const int covered =
      static_cast<int>(std::count_if(count.begin(), count.end(), [](int n) { return n > 0; }));
  const int most = *std::max_element(count.begin(), count.end());
  return {static_cast<double>(covered) / count.size(), static_cast<double>(most) / pts.size()};
}

std::vector<geometry::Vec2> Positions(const FeatureSet& f) {
  std::vector<geometry::Vec2> p;
  for (const auto& kp : f.keypoints) p.push_back(kp.uv);
  return p;
}

void ExpectWellFormed(const FeatureSet& f, const OrbExtractor& extractor, cv::Size size) {
  ASSERT_EQ(f.descriptors.rows, f.size());
  if (f.size() > 0) {
    EXPECT_EQ(f.descriptors.cols, 32);
    EXPECT_EQ(f.descriptors.type(), CV_8U);
  }
  for (const auto& kp : f.keypoints) {
    ASSERT_GE(kp.octave, 0);
    ASSERT_LT(kp.octave, extractor.num_levels());
    EXPECT_GE(kp.angle_deg, 0.0f);
    EXPECT_LT(kp.angle_deg, 360.0f);
    EXPECT_GE(kp.response, extractor.options().min_fast_threshold);
    // Back to the keypoint's own level: it must lie kBorderPx inside that level's image.
    const cv::Size ls = extractor.LevelSize(size, kp.octave);
    const double x = (kp.uv.x() + 0.5) * ls.width / size.width - 0.5;
    const double y = (kp.uv.y() + 0.5) * ls.height / size.height - 0.5;
    EXPECT_NEAR(x, std::round(x), 1e-6);
    EXPECT_NEAR(y, std::round(y), 1e-6);
    EXPECT_GE(std::round(x), OrbExtractor::kBorderPx);
    EXPECT_GE(std::round(y), OrbExtractor::kBorderPx);
    EXPECT_LE(std::round(x), ls.width - 1 - OrbExtractor::kBorderPx);
    EXPECT_LE(std::round(y), ls.height - 1 - OrbExtractor::kBorderPx);
  }
}

TEST(OrbExtractor, QuotasFollowTheLevelAreas) {
  const OrbExtractor extractor(OrbOptions{});
  const auto& q = extractor.level_quotas();
  ASSERT_EQ(static_cast<int>(q.size()), 8);
  EXPECT_EQ(std::accumulate(q.begin(), q.end(), 0), 2000);
  for (size_t l = 0; l + 2 < q.size(); ++l) {  // the last level takes the rounding remainder
    EXPECT_NEAR(static_cast<double>(q[l + 1]) / q[l], 1 / (1.2 * 1.2), 0.02) << "level " << l;
  }
}

TEST(OrbExtractor, ScaleAndLevelPrediction) {
  const OrbExtractor extractor(OrbOptions{});
  EXPECT_DOUBLE_EQ(extractor.ScaleOfLevel(0), 1.0);
  EXPECT_NEAR(extractor.ScaleOfLevel(3), 1.728, 1e-12);
  EXPECT_DOUBLE_EQ(extractor.SigmaOfLevel(2), 1.44);
  EXPECT_THROW(extractor.ScaleOfLevel(8), std::out_of_range);
  EXPECT_EQ(extractor.PredictLevel(10.0, 10.0, 3), 3);
  // Twice closer: 2 = 1.2^3.8, so the point appears 4 levels up; farther: lower levels.
  EXPECT_EQ(extractor.PredictLevel(5.0, 10.0, 3), 7);
  EXPECT_EQ(extractor.PredictLevel(10.0 / 1.2, 10.0, 3), 4);
  EXPECT_EQ(extractor.PredictLevel(12.0, 10.0, 3), 2);
  EXPECT_EQ(extractor.PredictLevel(100.0, 10.0, 3), 0);
  EXPECT_EQ(extractor.PredictLevel(0.1, 10.0, 3), 7);
}

TEST(OrbExtractor, RejectsBadOptionsAndInput) {
  OrbOptions bad;
  bad.scale_factor = 1.0;
  EXPECT_THROW(OrbExtractor{bad}, std::invalid_argument);
  const OrbExtractor extractor(OrbOptions{});
  const cv::Mat image = test::TexturedImage(200, 100);
  EXPECT_THROW(extractor.Extract(image, cv::Mat(50, 50, CV_8U, cv::Scalar(255))),
               std::invalid_argument);
  EXPECT_THROW(extractor.Extract(cv::Mat(100, 200, CV_32F, cv::Scalar(0))), std::invalid_argument);
  const FeatureSet none = extractor.Extract(cv::Mat());
  EXPECT_EQ(none.size(), 0);
  EXPECT_EQ(none.descriptors.rows, 0);
  // Too small for any level: nothing, no crash.
  EXPECT_EQ(extractor.Extract(test::TexturedImage(30, 30)).size(), 0);
  // A flat image has no corners.
  EXPECT_EQ(extractor.Extract(cv::Mat(375, 1242, CV_8U, cv::Scalar(90))).size(), 0);
}

TEST(OrbExtractor, CountCloseToTargetOnSyntheticImage) {
  const cv::Mat image = test::TexturedImage();
  const OrbExtractor extractor(OrbOptions{});
  const FeatureSet f = extractor.Extract(image);
  EXPECT_GE(f.size(), 1960);
  EXPECT_LE(f.size(), 2000);
  ExpectWellFormed(f, extractor, image.size());
  std::vector<int> per_level(extractor.num_levels(), 0);
  for (const auto& kp : f.keypoints) ++per_level[kp.octave];
  for (int l = 0; l < extractor.num_levels(); ++l) {
    EXPECT_GE(per_level[l], 0.8 * extractor.level_quotas()[l]) << "level " << l;
  }
  // Other sizes and feature counts.
  OrbOptions o;
  o.num_features = 500;
  const OrbExtractor small(o);
  const cv::Mat vga = test::TexturedImage(640, 480, 3);
  const FeatureSet g = small.Extract(vga);
  EXPECT_GE(g.size(), 490);
  EXPECT_LE(g.size(), 500);
  ExpectWellFormed(g, small, vga.size());
}

TEST(OrbExtractor, CountCloseToTargetOnKitti) {
  DSPSLAM_SHARED_DATA_OR_SKIP(seq, test::kKittiSequence);
  const cv::Mat image = KittiFrame(seq);
  ASSERT_FALSE(image.empty());
  ASSERT_EQ(image.size(), cv::Size(test::kKittiWidth, test::kKittiHeight));
  const OrbExtractor extractor(OrbOptions{});
  const FeatureSet f = extractor.Extract(image);
  EXPECT_GE(f.size(), 1960);
  EXPECT_LE(f.size(), 2000);
  ExpectWellFormed(f, extractor, image.size());
}

TEST(OrbExtractor, BgrInputEqualsItsGreyConversion) {
  const cv::Mat grey = test::TexturedImage(400, 300);
  cv::Mat bgr;
  cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
  const OrbExtractor extractor(OrbOptions{});
  const FeatureSet a = extractor.Extract(grey), b = extractor.Extract(bgr);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(cv::norm(a.descriptors, b.descriptors, cv::NORM_HAMMING), 0.0);
}

TEST(OrbExtractor, SpreadsFeaturesBetterThanCvOrbOnKitti) {
  DSPSLAM_SHARED_DATA_OR_SKIP(seq, test::kKittiSequence);
  const cv::Mat image = KittiFrame(seq);
  ASSERT_FALSE(image.empty());
  const OrbExtractor extractor(OrbOptions{});
  const FeatureSet ours = extractor.Extract(image);
  const auto orb = cv::ORB::create(2000, 1.2f, 8, 31, 0, 2, cv::ORB::HARRIS_SCORE, 31, 20);
  std::vector<cv::KeyPoint> theirs;
  orb->detect(image, theirs);
  ASSERT_GE(theirs.size(), 1900u);
  std::vector<geometry::Vec2> p_cv;
  for (const auto& kp : theirs) p_cv.emplace_back(kp.pt.x, kp.pt.y);
  // 20 × 6 cells of about 62 px.
  const Spread a = SpreadOf(Positions(ours), image.size(), 20, 6);
  const Spread b = SpreadOf(p_cv, image.size(), 20, 6);
  EXPECT_GE(a.covered, 0.85);
  EXPECT_GE(a.covered, b.covered + 0.2) << "cv::ORB covers " << b.covered;
  EXPECT_LE(a.max_share, 0.6 * b.max_share) << "cv::ORB max share " << b.max_share;
}

TEST(OrbExtractor, SpreadsFeaturesOverASyntheticImage) {
  const cv::Mat image = test::TexturedImage();
  const FeatureSet f = OrbExtractor(OrbOptions{}).Extract(image);
  const Spread s = SpreadOf(Positions(f), image.size(), 20, 6);
  EXPECT_GE(s.covered, 0.95);
  EXPECT_LE(s.max_share, 0.03);  // uniform would be 1/120 ≈ 0.008
}

TEST(OrbExtractor, MaskExcludesPixelsAndKeepsTheCount) {
  const cv::Mat image = test::TexturedImage();
  cv::Mat mask(image.size(), CV_8U, cv::Scalar(255));
  mask(cv::Rect(0, 0, 400, image.rows)).setTo(0);
  mask(cv::Rect(700, 100, 200, 150)).setTo(0);
  const OrbExtractor extractor(OrbOptions{});
  const FeatureSet f = extractor.Extract(image, mask);
  EXPECT_GE(f.size(), 1900);
  ExpectWellFormed(f, extractor, image.size());
  for (const auto& kp : f.keypoints) {
    const int u = static_cast<int>(std::lround(kp.uv.x()));
    const int v = static_cast<int>(std::lround(kp.uv.y()));
    ASSERT_NE(mask.at<uint8_t>(v, u), 0) << "keypoint at " << kp.uv.transpose();
  }
  // Everything masked: nothing.
  EXPECT_EQ(extractor.Extract(image, cv::Mat::zeros(image.size(), CV_8U)).size(), 0);
}

TEST(OrbExtractor, DeterministicAndThreadSafe) {
  const cv::Mat image = test::TexturedImage();
  const OrbExtractor extractor(OrbOptions{});
  const FeatureSet ref = extractor.Extract(image);
  FeatureSet results[2];
  std::thread t0([&] { results[0] = extractor.Extract(image); });
  std::thread t1([&] { results[1] = extractor.Extract(image); });
  t0.join();
  t1.join();
  for (const auto& r : results) {
    ASSERT_EQ(r.size(), ref.size());
    for (int i = 0; i < r.size(); ++i) {
      ASSERT_EQ(r.keypoints[i].uv, ref.keypoints[i].uv);
      ASSERT_EQ(r.keypoints[i].angle_deg, ref.keypoints[i].angle_deg);
      ASSERT_EQ(r.keypoints[i].octave, ref.keypoints[i].octave);
    }
    EXPECT_EQ(cv::norm(r.descriptors, ref.descriptors, cv::NORM_HAMMING), 0.0);
  }
}

TEST(OrbExtractor, OrientationAndDescriptorFollowAQuarterTurn) {
  // A square image turned by 90° exactly (a pixel permutation): the pyramid, FAST and the cells
  // turn with it, so most keypoints reappear at the turned position, 90° further round (y down:
  // a clockwise turn on screen adds 90°), with nearly the same descriptor.
  const cv::Mat image = test::TexturedImage(360, 360, 11);
  cv::Mat turned;
  cv::rotate(image, turned, cv::ROTATE_90_CLOCKWISE);  // (x, y) -> (H - 1 - y, x)
  const OrbExtractor extractor(OrbOptions{});
  const FeatureSet a = extractor.Extract(image), b = extractor.Extract(turned);
  int found = 0, angle_ok = 0, desc_ok = 0;
  for (int i = 0; i < a.size(); ++i) {
    const auto& kp = a.keypoints[i];
    const geometry::Vec2 expected(image.rows - 1 - kp.uv.y(), kp.uv.x());
    for (int j = 0; j < b.size(); ++j) {
      if (b.keypoints[j].octave != kp.octave || (b.keypoints[j].uv - expected).norm() > 1e-6) {
        continue;
      }
      ++found;
      if (std::abs(test::AngleDiffDeg(b.keypoints[j].angle_deg, kp.angle_deg + 90.0)) < 1.0) {
        ++angle_ok;
      }
      if (cv::norm(a.descriptors.row(i), b.descriptors.row(j), cv::NORM_HAMMING) <= 25) ++desc_ok;
      break;
    }
  }
  EXPECT_GE(found, 0.7 * a.size());
  EXPECT_GE(angle_ok, 0.97 * found);
  EXPECT_GE(desc_ok, 0.9 * found);
}

}  // namespace
}  // namespace dspslam::features
