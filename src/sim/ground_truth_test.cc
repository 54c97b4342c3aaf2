// COCO RLE, the simulated detectors and the option checks.
#include "sim/ground_truth.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "sim/presets.h"
#include "sim/random.h"
#include "sim/sim_options.h"

namespace dspslam::sim {
namespace {

cv::Mat RandomMask(int h, int w, uint64_t seed, double p) {
  Rng rng(seed);
  cv::Mat m(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m.at<uint8_t>(y, x) = rng.Uniform() < p ? 1 : 0;
  return m;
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
    Rng rng(seed + 100);
    for (int k = 0; k < 10; ++k) {
      const int x0 = rng.UniformInt(0, w - 1), y0 = rng.UniformInt(0, h - 1);
      const int x1 = rng.UniformInt(x0 + 1, w), y1 = rng.UniformInt(y0 + 1, h);
      const cv::Rect roi(x0, y0, x1 - x0, y1 - y0);
      cv::Mat inside(h, w, CV_8UC1, cv::Scalar(0));
      m(roi).copyTo(inside(roi));
      EXPECT_EQ(EncodeRle(m(roi).clone(), roi, h, w).counts, EncodeRle(inside).counts)
          << "seed " << seed << " roi " << roi;
    }
  }
}

TEST(Detector, PerfectAndNoisy) {
  cv::Mat mask(60, 80, CV_16UC1, cv::Scalar(0));
  cv::rectangle(mask, cv::Rect(10, 10, 20, 15), cv::Scalar(1), cv::FILLED);
  cv::circle(mask, cv::Point(55, 40), 9, cv::Scalar(2), cv::FILLED);
  std::vector<SimObject> objects(2);
  objects[0].id = 1;
  objects[0].cls = ObjectClass::kCar;
  objects[1].id = 2;
  objects[1].cls = ObjectClass::kPedestrian;
  const MaskStats ms = ComputeMaskStats(mask, 2);
  EXPECT_EQ(ms.area[1], 300);
  EXPECT_EQ(ms.box[1], cv::Rect(10, 10, 20, 15));
  DetectorOptions perfect;
  perfect.min_mask_pixels = 10;
  const auto dets = Detect2D(mask, ms, objects, perfect, 7);
  ASSERT_EQ(dets.size(), 2u);
  EXPECT_EQ(dets[0].cls, "car");
  EXPECT_EQ(dets[0].object_id, 1);
  EXPECT_DOUBLE_EQ(dets[0].box.x, 9.5);
  EXPECT_DOUBLE_EQ(dets[0].box.width, 20.0);
  cv::Mat expect;
  cv::compare(mask, cv::Scalar(1), expect, cv::CMP_EQ);
  EXPECT_EQ(cv::countNonZero(DecodeRle(dets[0].mask) * 255 != expect), 0);

  DetectorOptions noisy = perfect;
  noisy.mask_morph_px = -1;
  noisy.false_positives = 3.0;
  const auto eroded = Detect2D(mask, ms, objects, noisy, 7);
  int fp = 0;
  for (const auto& d : eroded) {
    if (d.object_id == 1) {
      EXPECT_LT(RleArea(d.mask), 300);
    }
    if (d.object_id == 0) ++fp;
  }
  EXPECT_GT(fp + static_cast<int>(eroded.size()), 0);
  noisy.miss_rate = 1.0;
  for (const auto& d : Detect2D(mask, ms, objects, noisy, 7)) EXPECT_EQ(d.object_id, 0);
}

TEST(Options, BadValuesNameTheOptionAndRange) {
  SimOptions o = MakePreset("tiny");
  try {
    SetSimOption(&o, "lidar.beams", "0");
    FAIL() << "expected an error";
  } catch (const core::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("lidar.beams"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("[1, 256]"), std::string::npos) << e.what();
  }
  EXPECT_THROW(SetSimOption(&o, "lidar.beam", "32"), core::InputError);
  EXPECT_THROW(SetSimOption(&o, "render.shadows", "maybe"), core::InputError);
  EXPECT_THROW(SetSimOption(&o, "route.nodes", "1,2"), core::InputError);
  SetSimOption(&o, "route.nodes", "0,1;1,1;1,2");
  EXPECT_EQ(o.route.nodes.size(), 3u);
  o.lidar.beams = 0;
  try {
    o.Check();
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("lidar.beams = 0"), std::string::npos) << e.what();
  }
  o = MakePreset("tiny");
  o.route.speed_min = 20;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = MakePreset("tiny");
  o.lidar.azimuth_step_deg = 0.7;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  EXPECT_THROW(MakePreset("huge"), core::InputError);
  for (const std::string& name : PresetNames()) EXPECT_NO_THROW(MakePreset(name).Check()) << name;
}

}  // namespace
}  // namespace dspslam::sim
