#pragma once
// Kannala-Brandt fisheye model, ORB-SLAM3's "KannalaBrandt8" (REFERENCE §2):
//   r = sqrt(x² + y²), θ = atan2(r, z), d(θ) = θ + k1θ³ + k2θ⁵ + k3θ⁷ + k4θ⁹,
//   u = fx·d·x/r + cx, v = fy·d·y/r + cy (pinhole limit u = fx·x/z + cx at r → 0).
// Unproject: Newton on d(θ) = θ_d = |((u−cx)/fx, (v−cy)/fy)|, bearing (sinθ·p/θ_d, cosθ).
// Works with bearings, not z = 1 rays, so fields of view of 180° and more are fine.
#include <array>
#include <numbers>
#include <optional>

#include "camera/camera_model.h"

namespace dspslam::camera {

class KannalaBrandt8 final : public CameraModel {
 public:
  /// options.type must be kKannalaBrandt8 (std::logic_error otherwise); k1..k4 are
  /// options.distortion[0..3]. max_angle_rad overrides the default valid half field of view
  /// (DefaultMaxAngle); it must lie in (0, π), and d(θ) must increase up to it (Unproject's
  /// bracketed Newton relies on a unique root).
  explicit KannalaBrandt8(const CameraOptions& options,
                          std::optional<double> max_angle_rad = std::nullopt);

  double max_angle_rad() const override { return max_angle_rad_; }

  /// d(θ), and d'(θ) when d_theta is not null.
  double Distortion(double theta, double* d_theta) const;

  /// The largest θ <= kMaxAngleCap (110°) such that d'(θ') >= kMinSlope for every θ' in [0, θ]:
  /// beyond it d(θ) stops increasing (two angles share one pixel radius) or becomes so flat that
  /// unprojection amplifies pixel noise without bound.
  static double DefaultMaxAngle(const std::array<double, 4>& k);
  static constexpr double kMaxAngleCap = 110.0 * std::numbers::pi / 180.0;
  static constexpr double kMinSlope = 0.05;

 private:
  std::optional<Vec2> DoProject(const Vec3& p_cam, Mat23* J_point) const override;
  std::optional<Vec3> DoUnproject(const Vec2& uv) const override;

  std::array<double, 4> k_;
  double max_angle_rad_;
  double max_theta_d_;  ///< d(max_angle_rad_): largest distorted radius that unprojects
};

}  // namespace dspslam::camera
