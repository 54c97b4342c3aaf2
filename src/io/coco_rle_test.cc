// COCO RLE: known strings (checked against pycocotools' rules by hand), round trips, and the ROI
// encoder agreeing with the full-image one.
#include "io/coco_rle.h"

#include <gtest/gtest.h>

#include <random>

#include <opencv2/core.hpp>

namespace dspslam::io {
namespace {

cv::Mat RandomMask(int h, int w, uint64_t seed, double p) {
  std::mt19937_64 rng(seed);
  cv::Mat m(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m.at<uint8_t>(y, x) = (rng() >> 11) * 0x1.0p-53 < p ? 1 : 0;
  return m;
}

int UniformInt(std::mt19937_64& rng, int lo, int hi) {
  return std::uniform_int_distribution<int>(lo, hi)(rng);
}

TEST(Rle, KnownStrings) {
  // 3×3 with only the centre set: column-major index 4 → runs 4, 1, 4.
  cv::Mat m(3, 3, CV_8UC1, cv::Scalar(0));
  m.at<uint8_t>(1, 1) = 1;
  const Rle rle = EncodeRle(m);
  EXPECT_EQ(rle.counts, (std::vector<uint32_t>{4, 1, 4}));
  EXPECT_EQ(RleToString(rle), "414");
  // From the fourth run on, COCO stores the difference to the run two places before, which
  // may be negative: 5 - 20 = -15 → the single character 'A' (17 + 48, sign bit 0x10 set).
  Rle r2{1, 38, {10, 20, 3, 5}};
  EXPECT_EQ(RleToString(r2), ":d03A");  // 20 needs two groups: bit 4 would read as a sign
  const auto back = RleFromString(":d03A", 1, 38);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->counts, r2.counts);
  // A mask starting with foreground begins with an empty background run.
  cv::Mat full(2, 2, CV_8UC1, cv::Scalar(1));
  EXPECT_EQ(EncodeRle(full).counts, (std::vector<uint32_t>{0, 4}));
  EXPECT_FALSE(RleFromString("414", 3, 4));  // does not add up to 12
  EXPECT_FALSE(RleFromString("4\x7f", 3, 3));
  EXPECT_THROW(DecodeRle(Rle{3, 3, {4, 1}}), std::invalid_argument);
}

TEST(Rle, RoundTripAndRoi) {
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    const int h = 5 + static_cast<int>(seed % 7), w = 3 + static_cast<int>(seed % 11);
    const cv::Mat m = RandomMask(h, w, seed, seed % 3 == 0 ? 0.9 : 0.4);
    const Rle rle = EncodeRle(m);
    EXPECT_EQ(RleArea(rle), cv::countNonZero(m));
    const cv::Mat d = DecodeRle(rle);
    EXPECT_EQ(cv::countNonZero(d != m), 0);
    const auto parsed = RleFromString(RleToString(rle), h, w);
    ASSERT_TRUE(parsed);
    EXPECT_EQ(parsed->counts, rle.counts);
    // The ROI encoder gives the same runs as the full one, also for ROIs touching the borders.
    std::mt19937_64 rng(seed + 100);
    for (int k = 0; k < 10; ++k) {
      const int x0 = UniformInt(rng, 0, w - 1), y0 = UniformInt(rng, 0, h - 1);
      const int x1 = UniformInt(rng, x0 + 1, w), y1 = UniformInt(rng, y0 + 1, h);
      const cv::Rect roi(x0, y0, x1 - x0, y1 - y0);
      cv::Mat inside(h, w, CV_8UC1, cv::Scalar(0));
      m(roi).copyTo(inside(roi));
      EXPECT_EQ(EncodeRle(m(roi).clone(), roi, h, w).counts, EncodeRle(inside).counts)
          << "seed " << seed << " roi " << roi;
    }
  }
  EXPECT_THROW(EncodeRle(cv::Mat(2, 2, CV_8UC1), cv::Rect(3, 0, 2, 2), 4, 4),
               std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::io
