#include "camera/mask_rectification.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "camera/camera_test_util.h"

namespace dspslam::camera {
namespace {

std::shared_ptr<const CameraModel> Fisheye() { return MakeCamera(test::FisheyeOptions()); }

cv::Mat Blank() { return cv::Mat::zeros(960, 1280, CV_8UC1); }

struct NamedMask {
  std::string name;
  cv::Mat mask;
};

// Synthetic instance masks on the 1280x960 fisheye, of the sizes a detector gives for cars and
// pedestrians at a few metres to a few tens of metres.
std::vector<NamedMask> SyntheticMasks() {
  std::vector<NamedMask> masks;
  auto add = [&](const std::string& name, const std::function<void(cv::Mat&)>& draw) {
    cv::Mat m = Blank();
    draw(m);
    masks.push_back({name, m});
  };
  add("central_ellipse", [](cv::Mat& m) {
    cv::ellipse(m, cv::Point(700, 520), cv::Size(150, 90), 25, 0, 360, 255, cv::FILLED);
  });
  add("offcentre_ellipse", [](cv::Mat& m) {
    cv::ellipse(m, cv::Point(300, 250), cv::Size(110, 70), -40, 0, 360, 255, cv::FILLED);
  });
  add("rectangle",
      [](cv::Mat& m) { cv::rectangle(m, cv::Rect(820, 180, 200, 120), 255, cv::FILLED); });
  add("pedestrian",
      [](cv::Mat& m) { cv::rectangle(m, cv::Rect(420, 380, 28, 90), 255, cv::FILLED); });
  add("ring_with_hole", [](cv::Mat& m) {
    cv::ellipse(m, cv::Point(500, 600), cv::Size(140, 100), 0, 0, 360, 255, cv::FILLED);
    cv::ellipse(m, cv::Point(500, 600), cv::Size(60, 40), 0, 0, 360, 0, cv::FILLED);
  });
  add("several_blobs", [](cv::Mat& m) {
    cv::circle(m, cv::Point(250, 500), 40, 255, cv::FILLED);
    cv::circle(m, cv::Point(640, 300), 25, 255, cv::FILLED);
    cv::ellipse(m, cv::Point(900, 650), cv::Size(90, 50), 10, 0, 360, 255, cv::FILLED);
    cv::rectangle(m, cv::Rect(560, 700, 120, 60), 255, cv::FILLED);
    // A ring with an island inside its hole.
    cv::circle(m, cv::Point(1000, 420), 70, 255, cv::FILLED);
    cv::circle(m, cv::Point(1000, 420), 40, 0, cv::FILLED);
    cv::circle(m, cv::Point(1000, 420), 15, 255, cv::FILLED);
  });
  add("near_right_edge",
      [](cv::Mat& m) { cv::rectangle(m, cv::Rect(1130, 380, 150, 200), 255, cv::FILLED); });
  add("near_top_edge", [](cv::Mat& m) {
    cv::ellipse(m, cv::Point(700, 40), cv::Size(120, 60), 0, 0, 360, 255, cv::FILLED);
  });
  // The bottom-right corner sees up to 108° off axis: about half of this mask's contour points
  // lie beyond 90°, where no pinhole can take them (clamped or dropped).
  add("corner_beyond_90deg",
      [](cv::Mat& m) { cv::rectangle(m, cv::Rect(1000, 700, 280, 260), 255, cv::FILLED); });
  return masks;
}

struct VirtualCase {
  std::string name;
  VirtualPinhole camera;
};

std::vector<VirtualCase> VirtualCameras() {
  return {{"same_focal", VirtualPinhole(Fisheye())},
          {"fov120", VirtualPinhole::ForFieldOfView(Fisheye(), 120, 1280, 960)},
          {"fov160", VirtualPinhole::ForFieldOfView(Fisheye(), 160, 1280, 960)}};
}

// The paper's claim: the contour method keeps the shape of pixel-by-pixel rectification.
TEST(MaskRectification, ContourMatchesRemapOnFisheye) {
  double min_iou = 1;
  int compared = 0;
  for (const auto& [camera_name, vp] : VirtualCameras()) {
    const MaskRemapper remapper(vp);
    for (const auto& [mask_name, mask] : SyntheticMasks()) {
      const cv::Mat by_remap = remapper.Rectify(mask);
      const cv::Mat by_contour = RectifyMaskByContour(mask, vp);
      ASSERT_EQ(by_contour.size(), cv::Size(vp.width(), vp.height()));
      ASSERT_EQ(by_contour.type(), CV_8UC1);
      const int area = cv::countNonZero(by_remap);
      if (area < 200) continue;  // (nearly) outside this virtual view: nothing to compare
      const double iou = MaskIoU(by_contour, by_remap);
      test::RecordFigure("iou_" + camera_name + "_" + mask_name, iou);
      EXPECT_GE(iou, 0.97) << camera_name << " " << mask_name << " remap area " << area;
      min_iou = std::min(min_iou, iou);
      ++compared;
    }
  }
  test::RecordFigure("min_iou", min_iou);
  EXPECT_GE(compared, 21);
}

TEST(MaskRectification, HolesAndIslandsAreKept) {
  for (const auto& [camera_name, vp] : VirtualCameras()) {
    const cv::Mat ring = SyntheticMasks()[4].mask;
    const cv::Mat out = RectifyMaskByContour(ring, vp);
    auto at = [&](const Vec2& raw) {
      const auto q = vp.RectifyPoint(raw);
      EXPECT_TRUE(q);
      return out.at<uint8_t>(static_cast<int>(std::lround(q->y())),
                             static_cast<int>(std::lround(q->x())));
    };
    EXPECT_EQ(at(Vec2(500, 600)), 0) << camera_name << ": hole centre";
    EXPECT_EQ(at(Vec2(540, 600)), 0) << camera_name << ": inside the hole";
    EXPECT_EQ(at(Vec2(600, 600)), 255) << camera_name << ": on the ring";
    EXPECT_EQ(at(Vec2(500, 520)), 255) << camera_name << ": on the ring";
    EXPECT_EQ(at(Vec2(500, 450)), 0) << camera_name << ": outside";

    const cv::Mat blobs = RectifyMaskByContour(SyntheticMasks()[5].mask, vp);
    const auto island = vp.RectifyPoint(Vec2(1000, 420));
    const auto hole = vp.RectifyPoint(Vec2(1000, 450));
    ASSERT_TRUE(island && hole);
    if (!vp.pinhole().InImage(*island)) continue;
    EXPECT_EQ(blobs.at<uint8_t>(std::lround(island->y()), std::lround(island->x())), 255)
        << camera_name << ": island in a hole";
    EXPECT_EQ(blobs.at<uint8_t>(std::lround(hole->y()), std::lround(hole->x())), 0)
        << camera_name << ": hole around the island";
  }
}

// Without a lens the contour → polygon round trip must give the mask back: this pins down the
// pixel-centre conventions (half-pixel offsets cancel exactly).
TEST(MaskRectification, IdentityReproducesTheMask) {
  CameraOptions o = test::IdealPinholeOptions();
  o.width = 1280;
  o.height = 960;
  o.cx = 640;
  o.cy = 480;
  const VirtualPinhole vp(MakeCamera(o));
  for (const auto& [name, mask] : SyntheticMasks()) {
    const cv::Mat out = RectifyMaskByContour(mask, vp);
    const int differing = cv::countNonZero(out != mask);
    test::RecordFigure("identity_differing_px_" + name, differing);
    EXPECT_EQ(differing, 0) << name;
    EXPECT_EQ(cv::countNonZero(MaskRemapper(vp).Rectify(mask) != mask), 0) << name;
  }
}

TEST(MaskRectification, HalfPixelCompensationImprovesTheMatch) {
  const VirtualPinhole vp = VirtualPinhole::ForFieldOfView(Fisheye(), 160, 1280, 960);
  const MaskRemapper remapper(vp);
  MaskRectificationOptions plain;
  plain.half_pixel_compensation = false;
  const std::vector<NamedMask> masks = SyntheticMasks();
  for (int i : {0, 1, 3}) {
    const cv::Mat& mask = masks[i].mask;
    const cv::Mat reference = remapper.Rectify(mask);
    const double with = MaskIoU(RectifyMaskByContour(mask, vp), reference);
    const double without = MaskIoU(RectifyMaskByContour(mask, vp, plain), reference);
    test::RecordFigure("iou_uncompensated_" + masks[i].name, without);
    EXPECT_GT(with, without) << masks[i].name;
  }
}

TEST(MaskRectification, DropPolicyAlsoWorksInsideTheView) {
  const VirtualPinhole vp = VirtualPinhole::ForFieldOfView(Fisheye(), 120, 1280, 960);
  MaskRectificationOptions drop;
  drop.failed_points = FailedPointPolicy::kDrop;
  const cv::Mat mask = SyntheticMasks()[0].mask;  // every point rectifies: same result
  EXPECT_EQ(
      cv::countNonZero(RectifyMaskByContour(mask, vp, drop) != RectifyMaskByContour(mask, vp)), 0);
}

TEST(MaskRectification, BothPoliciesHandlePointsBeyond90Degrees) {
  const cv::Mat mask = SyntheticMasks().back().mask;
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  ASSERT_EQ(contours.size(), 1u);
  for (double fov : {120.0, 160.0}) {
    const VirtualPinhole vp = VirtualPinhole::ForFieldOfView(Fisheye(), fov, 1280, 960);
    int failed = 0;
    for (const cv::Point& p : contours[0]) failed += !vp.RectifyPoint(Vec2(p.x, p.y));
    EXPECT_GT(failed, static_cast<int>(contours[0].size()) / 3);
    const cv::Mat reference = MaskRemapper(vp).Rectify(mask);
    ASSERT_GT(cv::countNonZero(reference), 1000);
    for (FailedPointPolicy policy : {FailedPointPolicy::kClamp, FailedPointPolicy::kDrop}) {
      MaskRectificationOptions options;
      options.failed_points = policy;
      const double iou = MaskIoU(RectifyMaskByContour(mask, vp, options), reference);
      test::RecordFigure("iou_corner_fov" + std::to_string(static_cast<int>(fov)) +
                             (policy == FailedPointPolicy::kClamp ? "_clamp" : "_drop"),
                         iou);
      EXPECT_GE(iou, 0.97) << fov;
    }
  }
}

TEST(MaskRectification, RoiOverloadAndLabelValues) {
  const VirtualPinhole vp = VirtualPinhole::ForFieldOfView(Fisheye(), 120, 1280, 960);
  const cv::Mat mask = SyntheticMasks()[4].mask;
  const cv::Mat full = RectifyMaskByContour(mask, vp);
  cv::Mat roi(5, 5, CV_32F);  // wrong size and type: reallocated
  RectifyMaskByContour(mask, cv::Rect(340, 480, 320, 240), vp, &roi);
  EXPECT_EQ(cv::countNonZero(full != roi), 0);
  // A reused buffer is cleared first.
  RectifyMaskByContour(Blank(), cv::Rect(0, 0, 1280, 960), vp, &roi);
  EXPECT_EQ(cv::countNonZero(roi), 0);
  // A mask with label 1 instead of 255 gives the same 0/255 result.
  cv::Mat ones = mask / 255;
  EXPECT_EQ(cv::countNonZero(RectifyMaskByContour(ones, vp) != full), 0);
  EXPECT_EQ(cv::countNonZero(MaskRemapper(vp).Rectify(ones) != MaskRemapper(vp).Rectify(mask)), 0);
  // Degenerate inputs.
  EXPECT_EQ(cv::countNonZero(RectifyMaskByContour(Blank(), vp)), 0);
  cv::Mat outside;
  RectifyMaskByContour(mask, cv::Rect(5000, 0, 10, 10), vp, &outside);
  EXPECT_EQ(outside.size(), cv::Size(1280, 960));
  EXPECT_EQ(cv::countNonZero(outside), 0);
  EXPECT_THROW(RectifyMaskByContour(cv::Mat::zeros(10, 10, CV_8UC1), vp), std::logic_error);
  EXPECT_THROW(MaskRemapper(vp).Rectify(cv::Mat::zeros(960, 1280, CV_32F)), std::logic_error);
  EXPECT_DOUBLE_EQ(MaskIoU(Blank(), Blank()), 1.0);
}

TEST(MaskRectification, SinglePixelsAndThinLinesSurvive) {
  const VirtualPinhole vp = VirtualPinhole::ForFieldOfView(Fisheye(), 120, 1280, 960);
  cv::Mat m = Blank();
  m.at<uint8_t>(480, 642) = 255;                                  // one pixel at the centre
  cv::line(m, cv::Point(300, 700), cv::Point(500, 760), 255, 1);  // 1-pixel-wide line
  const cv::Mat out = RectifyMaskByContour(m, vp);
  const auto centre = vp.RectifyPoint(Vec2(642, 480));
  ASSERT_TRUE(centre);
  EXPECT_EQ(out.at<uint8_t>(std::lround(centre->y()), std::lround(centre->x())), 255);
  EXPECT_GT(cv::countNonZero(out), 100);
}

TEST(MaskRectification, RemapWithoutCacheEqualsRemapper) {
  const VirtualPinhole vp = VirtualPinhole::ForFieldOfView(Fisheye(), 120, 640, 480);
  const cv::Mat mask = SyntheticMasks()[1].mask;
  EXPECT_EQ(cv::countNonZero(RectifyMaskByRemap(mask, vp) != MaskRemapper(vp).Rectify(mask)), 0);
}

TEST(MaskRectification, OptionsCheck) {
  MaskRectificationOptions o;
  EXPECT_NO_THROW(o.Check());
  o.clamp_bearing_z = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o.clamp_bearing_z = 1;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::camera
