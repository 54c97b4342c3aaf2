#pragma once
// How a pose is stored in a Ceres parameter block, and its ceres::Manifold.
//
// Storage: 7 doubles (qx, qy, qz, qw, tx, ty, tz) of T_cam_world — the quaternion in Eigen's
// storage order (so Eigen::Map<const Quat> reads it in place), then the translation.
// Tangent: 6 doubles xi = (rho, phi) as in geometry::SE3, applied on the left:
//   Plus(T, xi) = SE3::Exp(xi) * T.
// The left perturbation makes the camera-frame point move by d p_cam = rho + phi x p_cam, so the
// tangent Jacobian of a residual is J_proj * [I | -Hat(p_cam)], independent of the pose.
// Cost functions still report the Jacobian with respect to the 7 stored numbers (the true
// derivative of the polynomial rotation formula), so Ceres' GradientChecker and covariance
// code see consistent derivatives; Ceres multiplies it by PlusJacobian.
#include <ceres/manifold.h>

#include "geometry/se3.h"

namespace dspslam::optim {

inline constexpr int kPoseSize = 7;         ///< stored numbers of a pose block
inline constexpr int kPoseTangentSize = 6;  ///< its tangent (rho, phi)

/// Writes T as the 7 stored numbers.
void PoseToParameters(const geometry::SE3& T, double* x);
/// Reads the 7 stored numbers (the quaternion is normalised).
geometry::SE3 ParametersToPose(const double* x);

/// SE(3) with left perturbation over the (q, t) storage above.
class Se3LeftManifold final : public ceres::Manifold {
 public:
  int AmbientSize() const override { return kPoseSize; }
  int TangentSize() const override { return kPoseTangentSize; }
  /// x_plus_delta = Exp(delta) * x.
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override;
  /// d Plus(x, delta) / d delta at delta = 0, 7x6 row-major.
  bool PlusJacobian(const double* x, double* jacobian) const override;
  /// y_minus_x = Log(y * x^-1), so Plus(x, Minus(y, x)) = y.
  bool Minus(const double* y, const double* x, double* y_minus_x) const override;
  /// d Minus(y, x) / d y at y = x, 6x7 row-major (a left inverse of PlusJacobian).
  bool MinusJacobian(const double* x, double* jacobian) const override;
};

}  // namespace dspslam::optim
