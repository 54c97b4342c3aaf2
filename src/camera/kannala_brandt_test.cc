#include "camera/kannala_brandt.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "camera/camera_test_util.h"

namespace dspslam::camera {
namespace {

using test::AngleBetween;
using test::Direction;
using test::kDeg;

TEST(KannalaBrandt8, DefaultMaxAngleIsTheCapForRealisticCoefficients) {
  const KannalaBrandt8 camera(test::FisheyeOptions());
  // d'(θ) stays > 1 up to 110° for these coefficients, so the cap applies (220° field of view).
  EXPECT_NEAR(camera.max_angle_rad(), KannalaBrandt8::kMaxAngleCap, 1e-12);
}

TEST(KannalaBrandt8, DefaultMaxAngleStopsWhereDistortionFlattens) {
  CameraOptions o = test::FisheyeOptions();
  o.distortion = {-0.2, 0, 0, 0, 0};  // d'(θ) = 1 − 0.6θ²: flat at θ = 1.29 rad
  const KannalaBrandt8 camera(o);
  const double expected = std::sqrt((1 - KannalaBrandt8::kMinSlope) / 0.6);
  EXPECT_NEAR(camera.max_angle_rad(), expected, 1e-9);
  EXPECT_FALSE(camera.Project(Direction(camera.max_angle_rad() + 1e-6, 0.3)).has_value());
  EXPECT_TRUE(camera.Project(Direction(camera.max_angle_rad() - 1e-6, 0.3)).has_value());
}

TEST(KannalaBrandt8, BearingRoundTripUpTo95Degrees) {
  const KannalaBrandt8 camera(test::FisheyeOptions());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> theta_dist(0, 95 * kDeg),
      phi_dist(-std::numbers::pi, std::numbers::pi), depth_dist(0.2, 80);
  double max_error = 0;
  int count = 0;
  for (int i = 0; i < 20000; ++i) {
    // Include the exact axis and very small angles (the r → 0 limit).
    const double theta = i < 4 ? std::vector<double>{0, 1e-12, 1e-8, 1e-4}[i] : theta_dist(rng);
    const Vec3 bearing = Direction(theta, phi_dist(rng));
    const auto uv = camera.Project(depth_dist(rng) * bearing);
    ASSERT_TRUE(uv) << "theta " << theta;
    const auto back = camera.Unproject(*uv);
    ASSERT_TRUE(back);
    EXPECT_NEAR(back->norm(), 1.0, 1e-14);
    max_error = std::max(max_error, AngleBetween(*back, bearing));
    ++count;
  }
  test::RecordFigure("max_bearing_error_rad", max_error);
  EXPECT_LT(max_error, 1e-6);
  EXPECT_LT(max_error, 1e-12);  // Newton runs to rounding level, far below the 1e-6 demanded
  EXPECT_EQ(count, 20000);
}

TEST(KannalaBrandt8, BearingsBeyond90DegreesHaveNegativeZ) {
  const KannalaBrandt8 camera(test::FisheyeOptions());
  for (double theta_deg : {90.0, 95.0, 100.0, 109.0}) {
    const Vec3 bearing = Direction(theta_deg * kDeg, 2.0);
    const auto uv = camera.Project(bearing);
    ASSERT_TRUE(uv) << theta_deg;
    const auto back = camera.Unproject(*uv);
    ASSERT_TRUE(back);
    EXPECT_LT(AngleBetween(*back, bearing), 1e-12);
    if (theta_deg > 90) {
      EXPECT_LT(back->z(), 0);
    }
  }
  EXPECT_FALSE(camera.Project(Direction(111 * kDeg, 2.0)).has_value());
  EXPECT_FALSE(camera.Project(Vec3(0, 0, -1)).has_value());
  EXPECT_FALSE(camera.Project(Vec3(0, 0, 0)).has_value());
}

TEST(KannalaBrandt8, PixelRoundTripOverTheImage) {
  const KannalaBrandt8 camera(test::FisheyeOptions());
  double max_error = 0;
  int unprojected = 0;
  for (int v = 0; v < camera.height(); v += 7) {
    for (int u = 0; u < camera.width(); u += 7) {
      const Vec2 uv(u + 0.25, v + 0.75);
      const auto bearing = camera.Unproject(uv);
      if (!bearing) continue;  // only the extreme corners lie beyond 110°
      ++unprojected;
      const auto back = camera.Project(*bearing);
      ASSERT_TRUE(back);
      max_error = std::max(max_error, (*back - uv).norm());
    }
  }
  test::RecordFigure("max_pixel_error_px", max_error);
  EXPECT_GT(unprojected, 0.98 * (camera.height() / 7 + 1) * (camera.width() / 7 + 1));
  EXPECT_LT(max_error, 1e-9);
}

TEST(KannalaBrandt8, UnprojectRejectsRadiiBeyondTheValidField) {
  const KannalaBrandt8 camera(test::FisheyeOptions());
  const double theta_d_max = camera.Distortion(camera.max_angle_rad(), nullptr);
  const CameraOptions& o = camera.options();
  EXPECT_TRUE(camera.Unproject(Vec2(o.cx + o.fx * theta_d_max * 0.999, o.cy)).has_value());
  EXPECT_FALSE(camera.Unproject(Vec2(o.cx + o.fx * theta_d_max * 1.001, o.cy)).has_value());
  const auto axis = camera.Unproject(Vec2(o.cx, o.cy));
  ASSERT_TRUE(axis);
  EXPECT_EQ(*axis, Vec3(0, 0, 1));
}

TEST(KannalaBrandt8, AnalyticJacobianMatchesNumeric) {
  const KannalaBrandt8 camera(test::FisheyeOptions());
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> theta_dist(0, 105 * kDeg),
      phi_dist(-std::numbers::pi, std::numbers::pi), depth_dist(0.3, 60);
  double max_error = 0;
  for (int i = 0; i < 5000; ++i) {
    const Vec3 p = depth_dist(rng) * Direction(theta_dist(rng), phi_dist(rng));
    max_error = std::max(max_error, test::JacobianRelativeError(camera, p));
  }
  test::RecordFigure("max_jacobian_rel_error", max_error);
  EXPECT_LT(max_error, 1e-5);
}

TEST(KannalaBrandt8, AnalyticJacobianNearTheAxis) {
  const KannalaBrandt8 camera(test::FisheyeOptions());
  double max_error = 0;
  // Both sides of the Taylor switch (θ = 1e-3) and the exact axis.
  for (double t : {0.0, 1e-12, 1e-9, 1e-6, 1e-4, 9.9e-4, 1.01e-3, 1e-2, 0.1}) {
    for (double phi : {0.0, 0.7, 2.5, -1.9}) {
      const Vec3 p = 4.0 * Vec3(t * std::cos(phi), t * std::sin(phi), 1);
      max_error = std::max(max_error, test::JacobianRelativeError(camera, p));
    }
  }
  // On the axis it is the pinhole Jacobian.
  Mat23 J;
  ASSERT_TRUE(camera.Project(Vec3(0, 0, 2), &J));
  Mat23 expected;
  expected << 380.0 / 2, 0, 0, 0, 379.2 / 2, 0;
  EXPECT_LT((J - expected).norm(), 1e-12);
  test::RecordFigure("max_jacobian_rel_error_axis", max_error);
  EXPECT_LT(max_error, 1e-5);
}

TEST(KannalaBrandt8, ZeroCoefficientsAreTheEquidistantModel) {
  CameraOptions o = test::FisheyeOptions();
  o.distortion = {0, 0, 0, 0, 0};
  const KannalaBrandt8 camera(o);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> theta_dist(1e-6, 105 * kDeg),
      phi_dist(-std::numbers::pi, std::numbers::pi), depth_dist(0.5, 50);
  double max_error = 0;
  for (int i = 0; i < 5000; ++i) {
    const Vec3 p = depth_dist(rng) * Direction(theta_dist(rng), phi_dist(rng));
    const double r = std::hypot(p.x(), p.y());
    const double theta = std::atan2(r, p.z());
    const Vec2 expected(o.fx * theta * p.x() / r + o.cx, o.fy * theta * p.y() / r + o.cy);
    const auto uv = camera.Project(p);
    ASSERT_TRUE(uv);
    max_error = std::max(max_error, (*uv - expected).cwiseAbs().maxCoeff());
  }
  test::RecordFigure("max_equidistant_difference_px", max_error);
  EXPECT_LE(max_error, 1e-12);
}

TEST(KannalaBrandt8, ExplicitMaxAngle) {
  const KannalaBrandt8 camera(test::FisheyeOptions(), 80 * kDeg);
  EXPECT_DOUBLE_EQ(camera.max_angle_rad(), 80 * kDeg);
  EXPECT_TRUE(camera.Project(Direction(79.9 * kDeg, 1)).has_value());
  EXPECT_FALSE(camera.Project(Direction(80.1 * kDeg, 1)).has_value());
  EXPECT_THROW(KannalaBrandt8(test::FisheyeOptions(), 0.0), std::invalid_argument);
  EXPECT_THROW(KannalaBrandt8(test::FisheyeOptions(), 4.0), std::invalid_argument);
}

TEST(KannalaBrandt8, RejectsPinholeOptions) {
  EXPECT_THROW(KannalaBrandt8{test::IdealPinholeOptions()}, std::logic_error);
}

}  // namespace
}  // namespace dspslam::camera
