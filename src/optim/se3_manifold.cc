#include "optim/se3_manifold.h"

#include <Eigen/Core>

#include "geometry/so3.h"

namespace dspslam::optim {

using geometry::Mat3;
using geometry::Quat;
using geometry::SE3;
using geometry::Vec3;
using geometry::Vec6;

namespace {
// d q / d phi of q' = q_delta (x) q at phi = 0, with q_delta ≈ (phi / 2, 1): 4x3, rows
// (x, y, z, w). Its columns are orthogonal with norm 1/2, so 4 A^T is its left inverse.
Eigen::Matrix<double, 4, 3> QuaternionLeftJacobian(const Quat& q) {
  Eigen::Matrix<double, 4, 3> A;
  A.topRows<3>() = 0.5 * (q.w() * Mat3::Identity() - geometry::Hat(q.vec()));
  A.bottomRows<1>() = -0.5 * q.vec().transpose();
  return A;
}
}  // namespace

void PoseToParameters(const SE3& T, double* x) {
  Eigen::Map<Quat>{x} = T.quaternion();
  Eigen::Map<Vec3>{x + 4} = T.translation();
}

SE3 ParametersToPose(const double* x) {
  return SE3(Eigen::Map<const Quat>(x).normalized(), Eigen::Map<const Vec3>(x + 4));
}

bool Se3LeftManifold::Plus(const double* x, const double* delta, double* x_plus_delta) const {
  // Composed on the quaternion rather than through SE3's rotation matrix, so the stored sign of q
  // does not flip between iterations (harmless for the maths, confusing when debugging).
  const SE3 E = SE3::Exp(Eigen::Map<const Vec6>(delta));
  const Quat q = Eigen::Map<const Quat>(x);
  Eigen::Map<Quat>{x_plus_delta} = (Quat(E.rotation()) * q).normalized();
  Eigen::Map<Vec3>{x_plus_delta + 4} = E * Eigen::Map<const Vec3>(x + 4);
  return true;
}

bool Se3LeftManifold::PlusJacobian(const double* x, double* jacobian) const {
  const Quat q = Eigen::Map<const Quat>(x).normalized();
  const Vec3 t = Eigen::Map<const Vec3>(x + 4);
  Eigen::Map<Eigen::Matrix<double, 7, 6, Eigen::RowMajor>> J(jacobian);
  J.setZero();
  J.block<4, 3>(0, 3) = QuaternionLeftJacobian(q);
  // t' = ExpSO3(phi) t + Jl(phi) rho ≈ t + rho + phi x t.
  J.block<3, 3>(4, 0) = Mat3::Identity();
  J.block<3, 3>(4, 3) = -geometry::Hat(t);
  return true;
}

bool Se3LeftManifold::Minus(const double* y, const double* x, double* y_minus_x) const {
  Eigen::Map<Vec6>{y_minus_x} = (ParametersToPose(y) * ParametersToPose(x).Inverse()).Log();
  return true;
}

bool Se3LeftManifold::MinusJacobian(const double* x, double* jacobian) const {
  const Quat q = Eigen::Map<const Quat>(x).normalized();
  const Vec3 t = Eigen::Map<const Vec3>(x + 4);
  const Eigen::Matrix<double, 3, 4> A_inv = 4.0 * QuaternionLeftJacobian(q).transpose();
  Eigen::Map<Eigen::Matrix<double, 6, 7, Eigen::RowMajor>> J(jacobian);
  J.setZero();
  // phi = A_inv dq; rho = dt - phi x t = dt + Hat(t) phi (inverting the PlusJacobian blocks).
  J.block<3, 4>(3, 0) = A_inv;
  J.block<3, 4>(0, 0) = geometry::Hat(t) * A_inv;
  J.block<3, 3>(0, 4) = Mat3::Identity();
  return true;
}

}  // namespace dspslam::optim
