#pragma once
// Pinhole camera with optional radial-tangential distortion in OpenCV order
// (distortion = k1 k2 p1 p2 k3; all zero = ideal pinhole):
//   x = X/Z, y = Y/Z, r² = x² + y², R = 1 + k1 r² + k2 r⁴ + k3 r⁶
//   x_d = x R + 2 p1 x y + p2 (r² + 2x²),  y_d = y R + p1 (r² + 2y²) + 2 p2 x y
//   u = fx x_d + cx,  v = fy y_d + cy.
#include "camera/camera_model.h"
#include "geometry/types.h"

namespace dspslam::camera {

class Pinhole final : public CameraModel {
 public:
  /// options.type must be kPinhole (std::logic_error otherwise); calls options.Check().
  explicit Pinhole(const CameraOptions& options);
  /// A distortion-free pinhole (the virtual camera keypoints and masks are rectified into).
  static Pinhole Ideal(double fx, double fy, double cx, double cy, int width, int height);

  bool has_distortion() const { return has_distortion_; }
  /// Without distortion: π/2 (any z > 0). With distortion: the angle up to which the radial
  /// factor r·R(r) still increases with slope >= kMinRadialSlope, so that Unproject has a
  /// unique answer; points beyond it are rejected by Project.
  double max_angle_rad() const override { return max_angle_rad_; }

  /// Normalised undistorted (x, y) → normalised distorted (x_d, y_d), with d(x_d,y_d)/d(x,y).
  Vec2 Distort(const Vec2& xy, geometry::Mat2* J_xy) const;

  /// Smallest slope d(r R(r))/dr accepted inside the valid region (keeps undistortion stable).
  static constexpr double kMinRadialSlope = 0.05;

 private:
  std::optional<Vec2> DoProject(const Vec3& p_cam, Mat23* J_point) const override;
  std::optional<Vec3> DoUnproject(const Vec2& uv) const override;
  /// Newton on Distort(xy) = xy_d, converged to 1e-12 px.
  std::optional<Vec2> Undistort(const Vec2& xy_d) const;

  double k1_, k2_, p1_, p2_, k3_;
  bool has_distortion_;
  double max_angle_rad_;
  double max_r2_;  ///< tan²(max_angle_rad_), or +inf without distortion
};

}  // namespace dspslam::camera
