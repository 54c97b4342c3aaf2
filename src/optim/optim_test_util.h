#pragma once
// Shared helpers of the optim tests and bench (header only, not part of the library): random
// poses and points seen by a camera, pose errors.
#include <cmath>
#include <numbers>
#include <random>

#include "camera/camera_model.h"
#include "geometry/se3.h"
#include "geometry/so3.h"

namespace dspslam::optim::test {

using geometry::SE3;
using geometry::Vec2;
using geometry::Vec3;
using geometry::Vec6;

constexpr double kDeg = std::numbers::pi / 180;

class Rng {
 public:
  explicit Rng(uint64_t seed) : gen_(seed) {}
  double Uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(gen_); }
  double Normal(double sigma) { return std::normal_distribution<double>(0.0, sigma)(gen_); }
  Vec3 UnitVector() {
    Vec3 v(Normal(1), Normal(1), Normal(1));
    return v.normalized();
  }
  Vec2 Pixel(const camera::CameraModel& camera) {
    return Vec2(Uniform(-0.5, camera.width() - 0.5), Uniform(-0.5, camera.height() - 0.5));
  }

 private:
  std::mt19937_64 gen_;
};

/// T' = Exp(xi) * T with a translation step of `meters` and a rotation of `radians`, both in
/// random directions.
inline SE3 Perturb(const SE3& T, double meters, double radians, Rng* rng) {
  Vec6 xi;
  xi.head<3>() = meters * rng->UnitVector();
  xi.tail<3>() = radians * rng->UnitVector();
  return SE3::Exp(xi) * T;
}

/// A camera-frame point at range [min_range, max_range] along the bearing of a random pixel at
/// most max_angle from the optical axis (keeps fisheye points well inside the model).
inline Vec3 RandomPointInView(const camera::CameraModel& camera, double min_range, double max_range,
                              double max_angle, Rng* rng) {
  for (;;) {
    const std::optional<Vec3> bearing = camera.Unproject(rng->Pixel(camera));
    if (!bearing || bearing->z() < std::cos(max_angle)) continue;
    return *bearing * rng->Uniform(min_range, max_range);
  }
}

/// Distance between camera centres, metres.
inline double PositionError(const SE3& T_cam_world, const SE3& T_true) {
  return (T_cam_world.Inverse().translation() - T_true.Inverse().translation()).norm();
}

/// Angle of R * R_true^T, radians.
inline double RotationError(const SE3& T_cam_world, const SE3& T_true) {
  return geometry::RotationAngle(T_cam_world.rotation() * T_true.rotation().transpose());
}

}  // namespace dspslam::optim::test
