#pragma once
// Rigid transforms. Naming (DESIGN §5): T_a_b maps points from frame b into frame a,
// p_a = T_a_b * p_b, and T_a_c = T_a_b * T_b_c.
// Tangent vectors are xi = (rho, phi): translation part first, rotation vector second.
// Perturbations are on the left: T' = Exp(delta) * T.
#include "geometry/types.h"

namespace dspslam::geometry {

class SE3 {
 public:
  SE3() : R_(Mat3::Identity()), t_(Vec3::Zero()) {}
  /// R must be a rotation matrix (checked loosely in debug builds).
  SE3(const Mat3& R, const Vec3& t);
  SE3(const Quat& q, const Vec3& t);
  /// Top-left 3×3 is re-orthonormalised (nearest rotation), for matrices read from files.
  static SE3 FromMatrix(const Mat4& M);
  static SE3 Exp(const Vec6& xi);

  Vec6 Log() const;
  SE3 Inverse() const;
  Mat4 Matrix() const;
  /// Adjoint: Exp(Ad * xi) = T * Exp(xi) * T^-1.
  Mat6 Adjoint() const;

  SE3 operator*(const SE3& other) const { return SE3(R_ * other.R_, R_ * other.t_ + t_, 0); }
  Vec3 operator*(const Vec3& p) const { return R_ * p + t_; }

  const Mat3& rotation() const { return R_; }
  const Vec3& translation() const { return t_; }
  Quat quaternion() const { return Quat(R_).normalized(); }

  /// d(Exp(delta) * T * p)/d(delta) at delta = 0: [I | -Hat(T p)].
  Mat36 ActionJacobian(const Vec3& p) const;

 private:
  SE3(const Mat3& R, const Vec3& t, int /*trusted*/) : R_(R), t_(t) {}
  Mat3 R_;
  Vec3 t_;
};

/// Left Jacobian of SE(3) (6×6, for xi = (rho, phi)) and its inverse.
Mat6 LeftJacobianSE3(const Vec6& xi);
Mat6 LeftJacobianInverseSE3(const Vec6& xi);

/// Rotation angle of R in radians, in [0, pi].
double RotationAngle(const Mat3& R);

}  // namespace dspslam::geometry
