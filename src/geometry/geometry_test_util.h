#pragma once
// Shared helpers of the geometry tests and of tests elsewhere that use geometry's estimators
// (header only, not part of the library): random rotations and bearings, bearing noise, and the
// pose accuracy that bearing noise allows (the Cramér-Rao bound), so tolerances follow from the
// injected noise rather than being picked by hand.
#include <cmath>
#include <iomanip>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Cholesky>

#include "geometry/se3.h"

namespace dspslam::geometry::test {

/// A figure for RecordProperty, in scientific notation.
inline std::string Sci(double x) {
  std::ostringstream out;
  out << std::scientific << std::setprecision(3) << x;
  return out.str();
}

class Rng {
 public:
  explicit Rng(uint64_t seed) : gen_(seed) {}
  double Uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(gen_); }
  double Normal(double sigma) { return std::normal_distribution<double>(0.0, sigma)(gen_); }
  Vec3 NormalVec3(double sigma) { return Vec3(Normal(sigma), Normal(sigma), Normal(sigma)); }
  /// Uniform on the sphere.
  Vec3 UnitVector() { return NormalVec3(1).normalized(); }
  /// Uniform on the sphere, at most max_angle from +z.
  Vec3 UnitVectorWithin(double max_angle) {
    for (;;) {
      const Vec3 v = UnitVector();
      if (v.z() >= std::cos(max_angle)) return v;
    }
  }
  SE3 Pose(double translation_sigma) {
    Vec6 xi;
    xi << NormalVec3(translation_sigma), UnitVector() * Uniform(0, M_PI - 1e-3);
    return SE3::Exp(xi);
  }

 private:
  std::mt19937_64 gen_;
};

/// Two orthonormal vectors perpendicular to the unit vector f.
inline Eigen::Matrix<double, 3, 2> Perpendiculars(const Vec3& f) {
  const Vec3 a = std::abs(f.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  const Vec3 b1 = f.cross(a).normalized();
  Eigen::Matrix<double, 3, 2> B;
  B << b1, f.cross(b1);
  return B;
}

/// The bearing tilted by an isotropic Gaussian of `sigma` radians per tangent axis.
inline Vec3 NoisyBearing(const Vec3& f, double sigma, Rng* rng) {
  return (f + Perpendiculars(f) * Vec2(rng->Normal(sigma), rng->Normal(sigma))).normalized();
}

/// Distance between camera centres of two T_cam_world, metres.
inline double CentreError(const SE3& T_cam_world, const SE3& T_true) {
  return (T_cam_world.Inverse().translation() - T_true.Inverse().translation()).norm();
}

inline double RotationError(const SE3& T_a, const SE3& T_b) {
  return RotationAngle(T_a.rotation() * T_b.rotation().transpose());
}

/// Expected errors of the best unbiased pose estimate from bearings with isotropic noise
/// `sigma` (rad per tangent axis) at the true pose: the Cramér-Rao covariance
/// sigma² (Σ Jᵢᵀ Jᵢ)⁻¹ of the left tangent (ρ, φ) of T_cam_world, with Jᵢ the central-difference
/// Jacobian of each point's tangent-plane direction. To first order the camera centre moves by
/// −Rᵀρ and the rotation by |φ|, so the RMS errors are √tr(Σ_ρρ) and √tr(Σ_φφ).
struct PoseErrorScale {
  double centre_rms = 0;    ///< metres
  double rotation_rms = 0;  ///< radians
};

inline PoseErrorScale CramerRaoPoseError(const SE3& T_cam_world,
                                         const std::vector<Vec3>& points_world, double sigma) {
  Mat6 H = Mat6::Zero();
  const double h = 1e-6;
  for (const Vec3& p : points_world) {
    const Eigen::Matrix<double, 3, 2> B = Perpendiculars((T_cam_world * p).normalized());
    Eigen::Matrix<double, 2, 6> J;
    for (int k = 0; k < 6; ++k) {
      const Vec6 d = Vec6::Unit(k) * h;
      const Vec3 plus = (SE3::Exp(d) * T_cam_world * p).normalized();
      const Vec3 minus = (SE3::Exp(-d) * T_cam_world * p).normalized();
      J.col(k) = B.transpose() * (plus - minus) / (2 * h);
    }
    H += J.transpose() * J;
  }
  const Mat6 covariance = sigma * sigma * H.inverse();
  return {std::sqrt(covariance.topLeftCorner<3, 3>().trace()),
          std::sqrt(covariance.bottomRightCorner<3, 3>().trace())};
}

}  // namespace dspslam::geometry::test
