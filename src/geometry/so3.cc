#include "geometry/so3.h"

#include <Eigen/SVD>
#include <cmath>

namespace dspslam::geometry {

namespace {
// Below this angle the closed forms lose precision to cancellation (1 − cos θ, θ − sin θ);
// Taylor series with terms up to θ⁴ are exact to double precision there.
constexpr double kSeriesAngle = 1e-2;

struct RodriguesCoefficients {
  double a;  // sin θ / θ
  double b;  // (1 − cos θ) / θ²
  double c;  // (θ − sin θ) / θ³
};

RodriguesCoefficients Coefficients(double theta) {
  const double t2 = theta * theta;
  if (theta < kSeriesAngle) {
    return {1.0 - t2 / 6.0 + t2 * t2 / 120.0, 0.5 - t2 / 24.0 + t2 * t2 / 720.0,
            1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0};
  }
  const double s = std::sin(theta);
  return {s / theta, (1.0 - std::cos(theta)) / t2, (theta - s) / (t2 * theta)};
}
}  // namespace

Mat3 Hat(const Vec3& w) {
  Mat3 W;
  W << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return W;
}

Mat3 ExpSO3(const Vec3& w) {
  const auto k = Coefficients(w.norm());
  const Mat3 W = Hat(w);
  return Mat3::Identity() + k.a * W + k.b * W * W;
}

Vec3 LogSO3(const Mat3& R) {
  // Through the unit quaternion: stable both near 0 and near pi, unlike acos of the trace.
  Quat q(R);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const Vec3 v = q.vec();
  const double n = v.norm();
  if (n < 1e-12) return 2.0 * v;  // angle = 2 atan2(n, w) ≈ 2 n / w with w ≈ 1
  const double angle = 2.0 * std::atan2(n, q.w());
  return (angle / n) * v;
}

Mat3 LeftJacobianSO3(const Vec3& w) {
  const auto k = Coefficients(w.norm());
  const Mat3 W = Hat(w);
  return Mat3::Identity() + k.b * W + k.c * W * W;
}

Mat3 LeftJacobianInverseSO3(const Vec3& w) {
  const double theta = w.norm();
  const Mat3 W = Hat(w);
  const double t2 = theta * theta;
  const double coeff = theta < kSeriesAngle
                           ? 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
                           : 1.0 / t2 - (1.0 + std::cos(theta)) / (2.0 * theta * std::sin(theta));
  return Mat3::Identity() - 0.5 * W + coeff * W * W;
}

Mat3 RightJacobianSO3(const Vec3& w) { return LeftJacobianSO3(-w); }
Mat3 RightJacobianInverseSO3(const Vec3& w) { return LeftJacobianInverseSO3(-w); }

Mat3 NearestRotation(const Mat3& M) {
  Eigen::JacobiSVD<Mat3> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 D = Mat3::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

}  // namespace dspslam::geometry
