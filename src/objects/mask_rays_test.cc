#include "objects/mask_rays.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <memory>

#include "camera/pinhole.h"
#include "camera/virtual_pinhole.h"

namespace dspslam::objects {
namespace {

using geometry::Vec2;
using geometry::Vec3;

constexpr int kW = 200, kH = 100;

// An ideal pinhole (f = 100, centre at (99.5, 49.5)) and a fronto-parallel object at z = 10 m
// covering pixels x 60..99, y 30..69, seen by a grid of "LiDAR" points every 0.1 m; a second
// instance (an occluder) right of it at x 100..119.
struct Scene {
  camera::Pinhole cam = camera::Pinhole::Ideal(100, 100, 99.5, 49.5, kW, kH);
  cv::Mat mask = cv::Mat::zeros(kH, kW, CV_8U), any = cv::Mat::zeros(kH, kW, CV_8U);
  std::vector<Vec3> points;
  Scene() {
    cv::rectangle(mask, cv::Rect(60, 30, 40, 40), 255, cv::FILLED);
    any = mask.clone();
    cv::rectangle(any, cv::Rect(100, 30, 20, 40), 255, cv::FILLED);
    for (double x = -6.0; x <= 3.0; x += 0.1)
      for (double y = -3.0; y <= 3.0; y += 0.1) points.emplace_back(x, y, 10.0);
  }
  bool On(const cv::Mat& m, const Vec3& dir) const {
    const Vec2 uv = *cam.Project(dir);
    const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
    return u >= 0 && v >= 0 && u < kW && v < kH && m.at<uint8_t>(v, u) != 0;
  }
};

TEST(MaskRays, ForegroundThroughPointsInTheMaskBackgroundOffEveryMask) {
  const Scene s;
  MaskRayOptions o;
  o.foreground = 30;
  o.background = 40;
  const std::vector<shape::DepthRay> rays = MaskRays(s.points, s.mask, s.any, s.cam, o);
  int fg = 0, bg = 0;
  for (const shape::DepthRay& r : rays) {
    EXPECT_DOUBLE_EQ(r.direction.z(), 1.0);
    if (!r.background) {
      ++fg;
      EXPECT_DOUBLE_EQ(r.depth, 10.0);  // the point's z
      EXPECT_TRUE(s.On(s.mask, r.direction));
    } else {
      ++bg;
      EXPECT_FALSE(s.On(s.any, r.direction));  // not on the object, not on the occluder
      // Inside the mask's box grown by 10 % (4 px) on each side.
      const Vec2 uv = *s.cam.Project(r.direction);
      EXPECT_GE(uv.x(), 56 - 0.5);
      EXPECT_LE(uv.x(), 103 + 0.5);
      EXPECT_GE(uv.y(), 26 - 0.5);
      EXPECT_LE(uv.y(), 73 + 0.5);
    }
  }
  EXPECT_EQ(fg, 30);
  EXPECT_GT(bg, 20);  // the ring around the box holds far more than 40 grid pixels ...
  EXPECT_LE(bg, 40);  // ... of which at most the wanted number are kept
}

// Through a virtual pinhole turned by 60° (a fisheye's side mask camera): the rays come back in
// the camera's frame, each foreground ray through its LiDAR point (direction × depth = point),
// each background ray through a pixel off every mask of the turned image.
TEST(MaskRays, TurnedMaskCameraGivesRaysInTheCameraFrame) {
  const auto source =
      std::make_shared<camera::Pinhole>(camera::Pinhole::Ideal(100, 100, 99.5, 49.5, kW, kH));
  const camera::VirtualPinhole turned = camera::VirtualPinhole(source).Turned(60.0 * M_PI / 180.0);
  const Scene s;  // its points and masks, now in the turned camera's frame and image
  std::vector<Vec3> points_cam;
  for (const Vec3& p : s.points) points_cam.push_back(turned.R_virtual_source().transpose() * p);
  MaskRayOptions o;
  o.foreground = 30;
  o.background = 40;
  const std::vector<shape::DepthRay> rays = MaskRays(points_cam, s.mask, s.any, turned, o);
  int fg = 0, bg = 0;
  for (const shape::DepthRay& r : rays) {
    EXPECT_NEAR(r.direction.z(), 1.0, 1e-12);
    const Vec3 in_turned = turned.R_virtual_source() * r.direction;
    if (r.background) {
      ++bg;
      EXPECT_FALSE(s.On(s.any, in_turned / in_turned.z()));
      continue;
    }
    ++fg;
    const Vec3 point = r.direction * r.depth;
    double nearest = 1e9;
    for (const Vec3& p : points_cam) nearest = std::min(nearest, (p - point).norm());
    EXPECT_LT(nearest, 1e-9);
    EXPECT_TRUE(s.On(s.mask, in_turned / in_turned.z()));
  }
  EXPECT_EQ(fg, 30);
  EXPECT_GT(bg, 20);
}

TEST(MaskRays, ForegroundRaysSpreadOverTheMaskAndCountsCap) {
  const Scene s;
  MaskRayOptions o;
  o.foreground = 5000;  // more than there are points in the mask (1600): all of them
  o.background = 0;
  const std::vector<shape::DepthRay> all = MaskRays(s.points, s.mask, s.any, s.cam, o);
  // Points project to u = 99.5 + 10 x, v = 49.5 + 10 y; the mask holds u, v of 60..99 and 30..69.
  int expected = 0;
  for (const Vec3& p : s.points) expected += s.On(s.mask, p / p.z()) ? 1 : 0;
  EXPECT_EQ(static_cast<int>(all.size()), expected);
  EXPECT_GT(expected, 100);
  o.foreground = 10;
  const std::vector<shape::DepthRay> few = MaskRays(s.points, s.mask, s.any, s.cam, o);
  ASSERT_EQ(few.size(), 10u);
  // Evenly chosen: they span most of the mask's width, not its first column of points.
  double umin = 1e9, umax = -1e9;
  for (const shape::DepthRay& r : few) {
    umin = std::min(umin, s.cam.Project(r.direction)->x());
    umax = std::max(umax, s.cam.Project(r.direction)->x());
  }
  EXPECT_GT(umax - umin, 25.0);
}

TEST(MaskRays, EmptyMaskGivesNoRays) {
  const Scene s;
  const cv::Mat empty = cv::Mat::zeros(kH, kW, CV_8U);
  EXPECT_TRUE(MaskRays(s.points, empty, s.any, s.cam, {}).empty());
  EXPECT_TRUE(MaskRays(s.points, cv::Mat(), s.any, s.cam, {}).empty());
}

}  // namespace
}  // namespace dspslam::objects
