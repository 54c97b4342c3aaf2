#include "camera/pinhole.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "camera/camera_test_util.h"

namespace dspslam::camera {
namespace {

using test::AngleBetween;
using test::Direction;
using test::kDeg;

TEST(Pinhole, IdealProjectionIsK) {
  const Pinhole camera(test::IdealPinholeOptions());
  EXPECT_FALSE(camera.has_distortion());
  EXPECT_DOUBLE_EQ(camera.max_angle_rad(), std::numbers::pi / 2);
  const auto uv = camera.Project(Vec3(1.5, -0.4, 10));
  ASSERT_TRUE(uv);
  EXPECT_NEAR(uv->x(), 721.5 * 0.15 + 609.6, 1e-12);
  EXPECT_NEAR(uv->y(), 721.5 * -0.04 + 172.9, 1e-12);
}

TEST(Pinhole, RejectsPointsNotInFront) {
  for (const auto& options : {test::IdealPinholeOptions(), test::DistortedPinholeOptions()}) {
    const Pinhole camera(options);
    EXPECT_FALSE(camera.Project(Vec3(1, 2, 0)).has_value());
    EXPECT_FALSE(camera.Project(Vec3(0, 0, 0)).has_value());
    EXPECT_FALSE(camera.Project(Vec3(0.1, 0.1, -5)).has_value());
    EXPECT_FALSE(camera.Project(Vec3(0.1, 0.1, -1e-300)).has_value());
    EXPECT_FALSE(camera.InView(Vec3(0, 0, -3)));
    EXPECT_TRUE(camera.InView(Vec3(0, 0, 3)));
    EXPECT_TRUE(camera.Project(Vec3(0.1, 0.1, 1)).has_value());
  }
}

// Bearing → pixel → bearing and pixel → bearing → pixel, with and without distortion.
TEST(Pinhole, RoundTrips) {
  for (const auto& options : {test::IdealPinholeOptions(), test::DistortedPinholeOptions()}) {
    const Pinhole camera(options);
    double max_bearing_error = 0, max_pixel_error = 0;
    for (int v = -20; v < camera.height() + 20; v += 5) {
      for (int u = -20; u < camera.width() + 20; u += 5) {
        const Vec2 uv(u + 0.3, v + 0.6);
        const auto bearing = camera.Unproject(uv);
        ASSERT_TRUE(bearing) << uv.transpose();
        EXPECT_NEAR(bearing->norm(), 1.0, 1e-14);
        EXPECT_GT(bearing->z(), 0);
        const auto back = camera.Project(3.7 * *bearing);
        ASSERT_TRUE(back);
        max_pixel_error = std::max(max_pixel_error, (*back - uv).norm());
        const auto again = camera.Unproject(*back);
        ASSERT_TRUE(again);
        max_bearing_error = std::max(max_bearing_error, AngleBetween(*again, *bearing));
      }
    }
    const std::string tag = camera.has_distortion() ? "distorted" : "ideal";
    test::RecordFigure("max_pixel_error_px_" + tag, max_pixel_error);
    test::RecordFigure("max_bearing_error_rad_" + tag, max_bearing_error);
    EXPECT_LT(max_pixel_error, 1e-9) << tag;
    EXPECT_LT(max_bearing_error, 1e-12) << tag;
  }
}

TEST(Pinhole, DistortionMatchesTheFormula) {
  const Pinhole camera(test::DistortedPinholeOptions());
  const auto& k = camera.options().distortion;  // k1 k2 p1 p2 k3
  const double x = 0.31, y = -0.17, r2 = x * x + y * y;
  const double radial = 1 + k[0] * r2 + k[1] * r2 * r2 + k[4] * r2 * r2 * r2;
  const double xd = x * radial + 2 * k[2] * x * y + k[3] * (r2 + 2 * x * x);
  const double yd = y * radial + k[2] * (r2 + 2 * y * y) + 2 * k[3] * x * y;
  const auto uv = camera.Project(Vec3(x, y, 1) * 2.5);
  ASSERT_TRUE(uv);
  EXPECT_NEAR(uv->x(), 721.5 * xd + 609.6, 1e-10);
  EXPECT_NEAR(uv->y(), 721.5 * yd + 172.9, 1e-10);
}

TEST(Pinhole, AnalyticJacobianMatchesNumeric) {
  for (const auto& options : {test::IdealPinholeOptions(), test::DistortedPinholeOptions()}) {
    const Pinhole camera(options);
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> xy(-0.9, 0.9), depth(0.5, 50);
    double max_error = 0;
    for (int i = 0; i < 5000; ++i) {
      const double z = depth(rng);
      const Vec3 p(xy(rng) * z, 0.35 * xy(rng) * z, z);
      max_error = std::max(max_error, test::JacobianRelativeError(camera, p));
    }
    max_error = std::max(max_error, test::JacobianRelativeError(camera, Vec3(0, 0, 3)));
    test::RecordFigure(
        std::string("max_jacobian_rel_error_") + (camera.has_distortion() ? "distorted" : "ideal"),
        max_error);
    EXPECT_LT(max_error, 1e-5);
  }
}

TEST(Pinhole, StrongBarrelDistortionLimitsTheValidField) {
  CameraOptions o = test::IdealPinholeOptions();
  o.distortion = {-0.4, 0, 0, 0, 0};  // d(r R)/dr = 1 − 1.2 r²: folds back at r = 0.91
  const Pinhole camera(o);
  const double r_max = std::sqrt((1 - Pinhole::kMinRadialSlope) / 1.2);
  EXPECT_NEAR(camera.max_angle_rad(), std::atan(r_max), 1e-9);
  EXPECT_TRUE(camera.Project(Vec3(0.99 * r_max, 0, 1)).has_value());
  EXPECT_FALSE(camera.Project(Vec3(1.01 * r_max, 0, 1)).has_value());
  // Pixels beyond the fold have no valid undistortion.
  const double rd_max = r_max * (1 - 0.4 * r_max * r_max);
  EXPECT_TRUE(camera.Unproject(Vec2(o.cx + o.fx * rd_max * 0.99, o.cy)).has_value());
  EXPECT_FALSE(camera.Unproject(Vec2(o.cx + o.fx * rd_max * 1.05, o.cy)).has_value());
}

TEST(Pinhole, IdealFactory) {
  const Pinhole camera = Pinhole::Ideal(500, 510, 320, 240, 640, 480);
  EXPECT_FALSE(camera.has_distortion());
  EXPECT_EQ(camera.width(), 640);
  EXPECT_EQ(camera.options().fy, 510);
  EXPECT_THROW(Pinhole::Ideal(-1, 510, 320, 240, 640, 480), std::invalid_argument);
  EXPECT_THROW(Pinhole{test::FisheyeOptions()}, std::logic_error);
}

}  // namespace
}  // namespace dspslam::camera
