#pragma once
// Similarity transforms p' = s R p + t. Tangent vectors are (rho, phi, sigma) with sigma = log s.
// Perturbations are on the left: S' = Exp(delta) * S.
#include "geometry/se3.h"

namespace dspslam::geometry {

class Sim3 {
 public:
  Sim3() : R_(Mat3::Identity()), t_(Vec3::Zero()), s_(1.0) {}
  /// s must be > 0.
  Sim3(const Mat3& R, const Vec3& t, double s);
  explicit Sim3(const SE3& T) : R_(T.rotation()), t_(T.translation()), s_(1.0) {}
  static Sim3 Exp(const Vec7& xi);

  Vec7 Log() const;
  Sim3 Inverse() const;
  Mat4 Matrix() const;
  /// Exp(Ad * xi) = S * Exp(xi) * S^-1.
  Mat7 Adjoint() const;

  Sim3 operator*(const Sim3& o) const { return Sim3(R_ * o.R_, s_ * (R_ * o.t_) + t_, s_ * o.s_); }
  Vec3 operator*(const Vec3& p) const { return s_ * (R_ * p) + t_; }

  const Mat3& rotation() const { return R_; }
  const Vec3& translation() const { return t_; }
  double scale() const { return s_; }
  /// The rigid part (R, t), dropping the scale.
  SE3 ToSE3() const { return SE3(R_, t_); }

  /// d(Exp(delta) * S * p)/d(delta) at delta = 0: [I | -Hat(S p) | S p].
  Mat37 ActionJacobian(const Vec3& p) const;

 private:
  Mat3 R_;
  Vec3 t_;
  double s_;
};

}  // namespace dspslam::geometry
