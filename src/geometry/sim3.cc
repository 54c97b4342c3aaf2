#include "geometry/sim3.h"

#include <Eigen/LU>
#include <array>
#include <cassert>
#include <cmath>

#include "geometry/so3.h"

namespace dspslam::geometry {

namespace {

// I_k(sigma) = ∫_0^1 e^(sigma u) u^k du for k = 0..4: a power series for small |sigma| (the
// recursion divides by sigma), the recursion I_k = (e^sigma - k I_{k-1}) / sigma otherwise.
std::array<double, 5> ExpMoments(double sigma) {
  std::array<double, 5> I{};
  if (std::abs(sigma) < 1.0) {
    for (int k = 0; k < 5; ++k) {
      double term = 1.0, sum = 0.0;  // term = sigma^n / n!
      for (int n = 0; n < 30; ++n) {
        sum += term / (n + k + 1);
        term *= sigma / (n + 1);
      }
      I[k] = sum;
    }
    return I;
  }
  const double e = std::exp(sigma);
  I[0] = (e - 1.0) / sigma;
  for (int k = 1; k < 5; ++k) I[k] = (e - k * I[k - 1]) / sigma;
  return I;
}

// W(phi, sigma) = ∫_0^1 e^(sigma u) exp(u phi^) du, the matrix that maps rho to the translation
// in Sim(3)'s exponential: t = W rho. W = c0 I + c1 phi^ + c2 phi^².
Mat3 SimilarityV(const Vec3& phi, double sigma) {
  const double theta = phi.norm();
  const auto I = ExpMoments(sigma);
  double c1, c2;
  if (theta < 1e-3) {
    // sin(θu)/θ ≈ u − θ²u³/6 and (1 − cos θu)/θ² ≈ u²/2 − θ²u⁴/24 under the integral.
    const double t2 = theta * theta;
    c1 = I[1] - t2 / 6.0 * I[3];
    c2 = 0.5 * I[2] - t2 / 24.0 * I[4];
  } else {
    const double e = std::exp(sigma), s = std::sin(theta), c = std::cos(theta);
    const double d = sigma * sigma + theta * theta;
    const double int_sin = (e * (sigma * s - theta * c) + theta) / d;  // ∫ e^{σu} sin(θu)
    const double int_cos = (e * (sigma * c + theta * s) - sigma) / d;  // ∫ e^{σu} cos(θu)
    c1 = int_sin / theta;
    c2 = (I[0] - int_cos) / (theta * theta);
  }
  const Mat3 P = Hat(phi);
  return I[0] * Mat3::Identity() + c1 * P + c2 * P * P;
}

}  // namespace

Sim3::Sim3(const Mat3& R, const Vec3& t, double s) : R_(R), t_(t), s_(s) {
  assert(s > 0 && "Sim3: scale must be positive");
}

Sim3 Sim3::Exp(const Vec7& xi) {
  const Vec3 rho = xi.head<3>();
  const Vec3 phi = xi.segment<3>(3);
  const double sigma = xi(6);
  return Sim3(ExpSO3(phi), SimilarityV(phi, sigma) * rho, std::exp(sigma));
}

Vec7 Sim3::Log() const {
  Vec7 xi;
  const Vec3 phi = LogSO3(R_);
  const double sigma = std::log(s_);
  xi.head<3>() = SimilarityV(phi, sigma).partialPivLu().solve(t_);
  xi.segment<3>(3) = phi;
  xi(6) = sigma;
  return xi;
}

Sim3 Sim3::Inverse() const {
  const Mat3 Rt = R_.transpose();
  return Sim3(Rt, -(Rt * t_) / s_, 1.0 / s_);
}

Mat4 Sim3::Matrix() const {
  Mat4 M = Mat4::Identity();
  M.topLeftCorner<3, 3>() = s_ * R_;
  M.topRightCorner<3, 1>() = t_;
  return M;
}

Mat7 Sim3::Adjoint() const {
  // S Exp(xi) S^-1: rho' = s R rho + t × (R phi) − sigma t, phi' = R phi, sigma' = sigma.
  Mat7 Ad = Mat7::Zero();
  Ad.block<3, 3>(0, 0) = s_ * R_;
  Ad.block<3, 3>(0, 3) = Hat(t_) * R_;
  Ad.block<3, 1>(0, 6) = -t_;
  Ad.block<3, 3>(3, 3) = R_;
  Ad(6, 6) = 1.0;
  return Ad;
}

Mat37 Sim3::ActionJacobian(const Vec3& p) const {
  const Vec3 q = *this * p;
  Mat37 J;
  J.leftCols<3>() = Mat3::Identity();
  J.middleCols<3>(3) = -Hat(q);
  J.rightCols<1>() = q;
  return J;
}

}  // namespace dspslam::geometry
