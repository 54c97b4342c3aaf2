// The simulated detectors and the option checks (the COCO RLE tests are in io/coco_rle_test.cc).
#include "sim/ground_truth.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "sim/presets.h"
#include "sim/random.h"
#include "sim/sim_options.h"

namespace dspslam::sim {
namespace {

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
