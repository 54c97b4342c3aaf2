#include "camera/virtual_pinhole.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <vector>

#include "camera/camera_test_util.h"
#include "camera/kannala_brandt.h"

namespace dspslam::camera {
namespace {

using test::kDeg;

std::shared_ptr<const CameraModel> Fisheye() { return MakeCamera(test::FisheyeOptions()); }

TEST(VirtualPinhole, DefaultKeepsTheSourceIntrinsics) {
  const VirtualPinhole vp(Fisheye());
  const CameraOptions& o = vp.pinhole().options();
  EXPECT_EQ(o.fx, 380.0);
  EXPECT_EQ(o.fy, 379.2);
  EXPECT_EQ(o.cx, 642.3);
  EXPECT_EQ(o.cy, 478.9);
  EXPECT_EQ(vp.width(), 1280);
  EXPECT_EQ(vp.height(), 960);
  EXPECT_FALSE(vp.pinhole().has_distortion());
  // The principal point maps to itself.
  const auto centre = vp.RectifyPoint(Vec2(642.3, 478.9));
  ASSERT_TRUE(centre);
  EXPECT_LT((*centre - Vec2(642.3, 478.9)).norm(), 1e-12);
}

TEST(VirtualPinhole, ForFieldOfViewCoversTheAngle) {
  const VirtualPinhole vp = VirtualPinhole::ForFieldOfView(Fisheye(), 120, 800, 600);
  EXPECT_NEAR(vp.pinhole().options().fx, 400 / std::tan(60 * kDeg), 1e-12);
  EXPECT_EQ(vp.pinhole().options().cx, 399.5);
  EXPECT_EQ(vp.pinhole().options().cy, 299.5);
  // The left edge of the leftmost pixel (u = −0.5) looks 60° off axis.
  const auto bearing = vp.pinhole().Unproject(Vec2(-0.5, 299.5));
  ASSERT_TRUE(bearing);
  EXPECT_NEAR(std::acos(bearing->z()), 60 * kDeg, 1e-12);
  EXPECT_THROW(VirtualPinhole::ForFieldOfView(Fisheye(), 180, 800, 600), std::invalid_argument);
  EXPECT_THROW(VirtualPinhole::ForFieldOfView(Fisheye(), 0, 800, 600), std::invalid_argument);
  EXPECT_THROW(VirtualPinhole::ForFieldOfView(Fisheye(), 90, 0, 600), std::invalid_argument);
}

// Turned by +70°, the pinhole looks to the right: the fisheye pixel of the bearing 70° right of
// the axis rectifies to its principal point, one 100° right lies 30° right of its axis, and
// rectify / distort stay inverse to each other.
TEST(VirtualPinhole, TurnedLooksToTheSide) {
  const std::shared_ptr<const CameraModel> fisheye = Fisheye();
  const VirtualPinhole vp =
      VirtualPinhole::ForFieldOfView(fisheye, 100, 800, 600).Turned(70 * kDeg);
  const auto at = [&](double deg) {
    return *fisheye->Project(Vec3(std::sin(deg * kDeg), 0, std::cos(deg * kDeg)));
  };
  const auto centre = vp.RectifyPoint(at(70));
  ASSERT_TRUE(centre);
  EXPECT_NEAR((*centre - Vec2(399.5, 299.5)).norm(), 0, 1e-6);
  const auto side = vp.RectifyPoint(at(100));
  ASSERT_TRUE(side);
  const double f = vp.pinhole().options().fx;
  EXPECT_NEAR(side->x(), 399.5 + f * std::tan(30 * kDeg), 1e-6);
  EXPECT_FALSE(vp.RectifyPoint(at(-30)));  // 100° left of its axis: behind its image plane
  const auto back = vp.DistortPoint(*side);
  ASSERT_TRUE(back);
  EXPECT_NEAR((*back - at(100)).norm(), 0, 1e-6);
}

// Rectify then distort gives the raw pixel back, over every raw pixel the pinhole can take.
TEST(VirtualPinhole, RectifyDistortRoundTrip) {
  const VirtualPinhole vp = VirtualPinhole::ForFieldOfView(Fisheye(), 150, 1280, 960);
  double max_error = 0, max_inverse_error = 0;
  int rectified = 0, rejected = 0;
  for (int v = 0; v < 960; v += 4) {
    for (int u = 0; u < 1280; u += 4) {
      const Vec2 raw(u + 0.37, v + 0.81);
      const auto q = vp.RectifyPoint(raw);
      if (!q) {
        ++rejected;
        continue;
      }
      ++rectified;
      const auto back = vp.DistortPoint(*q);
      ASSERT_TRUE(back);
      max_error = std::max(max_error, (*back - raw).norm());
    }
  }
  for (int v = 0; v < 960; v += 8) {
    for (int u = 0; u < 1280; u += 8) {
      const Vec2 virt(u, v);
      const auto raw = vp.DistortPoint(virt);
      ASSERT_TRUE(raw);  // a < 180° pinhole lies inside the fisheye's 220° field
      const auto again = vp.RectifyPoint(*raw);
      ASSERT_TRUE(again);
      max_inverse_error = std::max(max_inverse_error, (*again - virt).norm());
    }
  }
  test::RecordFigure("max_rectify_distort_error_px", max_error);
  test::RecordFigure("max_distort_rectify_error_px", max_inverse_error);
  EXPECT_LT(max_error, 1e-6);
  EXPECT_LT(max_error, 1e-9);
  EXPECT_LT(max_inverse_error, 1e-6);
  EXPECT_GT(rectified, 0);
  EXPECT_GT(rejected, 0);  // the periphery beyond 90° has no pinhole image
}

TEST(VirtualPinhole, RejectsBearingsAtOrBehindThePlane) {
  const VirtualPinhole vp(Fisheye());
  const KannalaBrandt8& kb = dynamic_cast<const KannalaBrandt8&>(vp.source());
  const CameraOptions& o = kb.options();
  // A raw pixel on the +x axis at θ = 93° and one at exactly 90°.
  for (double theta_deg : {90.0, 93.0}) {
    const double radius = kb.Distortion(theta_deg * kDeg, nullptr);
    EXPECT_FALSE(vp.RectifyPoint(Vec2(o.cx + o.fx * radius, o.cy)).has_value()) << theta_deg;
  }
  const double radius = kb.Distortion(89.0 * kDeg, nullptr);
  const auto q = vp.RectifyPoint(Vec2(o.cx + o.fx * radius, o.cy));
  ASSERT_TRUE(q);
  EXPECT_NEAR(q->x(), o.cx + o.fx * std::tan(89 * kDeg), 1e-6);
  // Beyond the source model's valid field (past 110°): no bearing at all.
  EXPECT_FALSE(vp.RectifyPoint(Vec2(o.cx + o.fx * 2.2, o.cy)).has_value());
}

TEST(VirtualPinhole, UndistortsAPinholeSource) {
  const std::shared_ptr<const CameraModel> source = MakeCamera(test::DistortedPinholeOptions());
  const VirtualPinhole vp(source);
  const Vec3 p(0.8, -0.12, 2.0);
  const auto raw = source->Project(p);
  const auto ideal = vp.pinhole().Project(p);
  ASSERT_TRUE(raw && ideal);
  const auto rectified = vp.RectifyPoint(*raw);
  ASSERT_TRUE(rectified);
  EXPECT_LT((*rectified - *ideal).norm(), 1e-9);
}

TEST(VirtualPinhole, BatchVersionsMatchSinglePoints) {
  const VirtualPinhole vp = VirtualPinhole::ForFieldOfView(Fisheye(), 140, 1000, 800);
  const std::vector<Vec2> raw = {{10, 10}, {640, 480}, {1275, 480}, {900, 100}, {-2000, 5}};
  const auto rectified = vp.RectifyPoints(raw);
  ASSERT_EQ(rectified.size(), raw.size());
  std::vector<Vec2> valid;
  for (std::size_t i = 0; i < raw.size(); ++i) {
    const auto single = vp.RectifyPoint(raw[i]);
    ASSERT_EQ(single.has_value(), rectified[i].has_value()) << i;
    if (single) {
      EXPECT_EQ(*single, *rectified[i]);
      valid.push_back(*single);
    }
  }
  EXPECT_FALSE(rectified[4].has_value());
  const auto distorted = vp.DistortPoints(valid);
  ASSERT_EQ(distorted.size(), valid.size());
  for (std::size_t i = 0; i < valid.size(); ++i) {
    ASSERT_TRUE(distorted[i]);
    EXPECT_EQ(*distorted[i], *vp.DistortPoint(valid[i]));
  }
}

}  // namespace
}  // namespace dspslam::camera
