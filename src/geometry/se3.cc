#include "geometry/se3.h"

#include <cassert>
#include <cmath>

#include "geometry/so3.h"

namespace dspslam::geometry {

SE3::SE3(const Mat3& R, const Vec3& t) : R_(R), t_(t) {
  assert((R.transpose() * R - Mat3::Identity()).norm() < 1e-6 && "SE3: R is not a rotation");
}

SE3::SE3(const Quat& q, const Vec3& t) : R_(q.normalized().toRotationMatrix()), t_(t) {}

SE3 SE3::FromMatrix(const Mat4& M) {
  return SE3(NearestRotation(M.topLeftCorner<3, 3>()), M.topRightCorner<3, 1>());
}

SE3 SE3::Exp(const Vec6& xi) {
  const Vec3 rho = xi.head<3>();
  const Vec3 phi = xi.tail<3>();
  return SE3(ExpSO3(phi), LeftJacobianSO3(phi) * rho);
}

Vec6 SE3::Log() const {
  Vec6 xi;
  const Vec3 phi = LogSO3(R_);
  xi.head<3>() = LeftJacobianInverseSO3(phi) * t_;
  xi.tail<3>() = phi;
  return xi;
}

SE3 SE3::Inverse() const {
  const Mat3 Rt = R_.transpose();
  return SE3(Rt, -(Rt * t_), 0);
}

Mat4 SE3::Matrix() const {
  Mat4 M = Mat4::Identity();
  M.topLeftCorner<3, 3>() = R_;
  M.topRightCorner<3, 1>() = t_;
  return M;
}

Mat6 SE3::Adjoint() const {
  // T Exp(xi) T^-1 = Exp(Ad xi) with xi = (rho, phi): rho' = R rho + t × (R phi), phi' = R phi.
  Mat6 Ad = Mat6::Zero();
  Ad.topLeftCorner<3, 3>() = R_;
  Ad.topRightCorner<3, 3>() = Hat(t_) * R_;
  Ad.bottomRightCorner<3, 3>() = R_;
  return Ad;
}

Mat36 SE3::ActionJacobian(const Vec3& p) const {
  Mat36 J;
  J.leftCols<3>() = Mat3::Identity();
  J.rightCols<3>() = -Hat(*this * p);
  return J;
}

namespace {
// The coupling block Q(rho, phi) of the SE(3) left Jacobian (Barfoot, State Estimation for
// Robotics, eq. 7.86), with its Taylor limit for small angles.
Mat3 LeftJacobianCouplingSE3(const Vec3& rho, const Vec3& phi) {
  const Mat3 P = Hat(phi);
  const Mat3 Rh = Hat(rho);
  const double theta = phi.norm();
  double c1, c2, c3;
  if (theta < 1e-2) {  // series: the closed forms cancel catastrophically for small angles
    const double t2 = theta * theta;
    c1 = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0;
    c2 = 1.0 / 24.0 - t2 / 720.0 + t2 * t2 / 40320.0;
    c3 = 1.0 / 120.0 - t2 / 2520.0 + t2 * t2 / 120960.0;
  } else {
    const double t2 = theta * theta, t3 = t2 * theta, t4 = t3 * theta, t5 = t4 * theta;
    const double s = std::sin(theta), c = std::cos(theta);
    c1 = (theta - s) / t3;
    c2 = (t2 + 2.0 * c - 2.0) / (2.0 * t4);
    c3 = (2.0 * theta - 3.0 * s + theta * c) / (2.0 * t5);
  }
  const Mat3 PR = P * Rh, RP = Rh * P, PRP = P * Rh * P;
  return 0.5 * Rh + c1 * (PR + RP + PRP) + c2 * (P * PR + RP * P - 3.0 * PRP) +
         c3 * (PRP * P + P * PRP);
}
}  // namespace

Mat6 LeftJacobianSE3(const Vec6& xi) {
  const Vec3 rho = xi.head<3>(), phi = xi.tail<3>();
  const Mat3 J = LeftJacobianSO3(phi);
  Mat6 out = Mat6::Zero();
  out.topLeftCorner<3, 3>() = J;
  out.bottomRightCorner<3, 3>() = J;
  out.topRightCorner<3, 3>() = LeftJacobianCouplingSE3(rho, phi);
  return out;
}

Mat6 LeftJacobianInverseSE3(const Vec6& xi) {
  const Vec3 rho = xi.head<3>(), phi = xi.tail<3>();
  const Mat3 Jinv = LeftJacobianInverseSO3(phi);
  Mat6 out = Mat6::Zero();
  out.topLeftCorner<3, 3>() = Jinv;
  out.bottomRightCorner<3, 3>() = Jinv;
  out.topRightCorner<3, 3>() = -Jinv * LeftJacobianCouplingSE3(rho, phi) * Jinv;
  return out;
}

double RotationAngle(const Mat3& R) {
  // atan2 of sine and cosine parts keeps precision for small angles (acos does not).
  const Vec3 axis(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  return std::atan2(0.5 * axis.norm(), 0.5 * (R.trace() - 1.0));
}

}  // namespace dspslam::geometry
