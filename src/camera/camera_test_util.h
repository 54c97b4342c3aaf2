#pragma once
// Shared helpers of the camera tests (header only, so it is not part of the library).
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <random>
#include <string>

#include "camera/camera_model.h"

namespace dspslam::camera::test {

constexpr double kDeg = std::numbers::pi / 180;

/// A realistic 1280x960 fisheye (≈ 190° diagonal field of view) with KB8 coefficients of the
/// size real calibrations give.
inline CameraOptions FisheyeOptions() {
  CameraOptions o;
  o.type = CameraType::kKannalaBrandt8;
  o.width = 1280;
  o.height = 960;
  o.fx = 380.0;
  o.fy = 379.2;
  o.cx = 642.3;
  o.cy = 478.9;
  o.distortion = {0.05, -0.01, 0.002, -0.0003, 0};
  return o;
}

/// KITTI-like pinhole with radial-tangential distortion.
inline CameraOptions DistortedPinholeOptions() {
  CameraOptions o;
  o.type = CameraType::kPinhole;
  o.width = 1242;
  o.height = 375;
  o.fx = 721.5;
  o.fy = 721.5;
  o.cx = 609.6;
  o.cy = 172.9;
  o.distortion = {-0.28, 0.07, 2e-4, -1.5e-4, 0.01};
  return o;
}

inline CameraOptions IdealPinholeOptions() {
  CameraOptions o = DistortedPinholeOptions();
  o.distortion = {0, 0, 0, 0, 0};
  return o;
}

/// Unit vector at angle theta from +z with azimuth phi.
inline Vec3 Direction(double theta, double phi) {
  return Vec3(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
}

/// Angle between two vectors, accurate for tiny angles.
inline double AngleBetween(const Vec3& a, const Vec3& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

/// Central differences of Project with a step relative to the point's size.
inline Mat23 NumericJacobian(const CameraModel& camera, const Vec3& p) {
  Mat23 J;
  const double h = 1e-6 * p.norm();
  for (int k = 0; k < 3; ++k) {
    Vec3 plus = p, minus = p;
    plus[k] += h;
    minus[k] -= h;
    const auto up = camera.Project(plus), um = camera.Project(minus);
    EXPECT_TRUE(up && um);
    if (!up || !um) return Mat23::Zero();
    J.col(k) = (*up - *um) / (2 * h);
  }
  return J;
}

/// ‖J_analytic − J_numeric‖_F / ‖J_numeric‖_F.
inline double JacobianRelativeError(const CameraModel& camera, const Vec3& p) {
  Mat23 J;
  const auto uv = camera.Project(p, &J);
  EXPECT_TRUE(uv.has_value());
  const Mat23 J_numeric = NumericJacobian(camera, p);
  return (J - J_numeric).norm() / J_numeric.norm();
}

/// Records a measured figure in the test's XML output (--gtest_output=xml) and shows it in the
/// failure message context.
inline void RecordFigure(const std::string& name, double value) {
  ::testing::Test::RecordProperty(name, fmt::format("{:.3e}", value));
}

}  // namespace dspslam::camera::test
