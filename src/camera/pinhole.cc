#include "camera/pinhole.h"

#include <cmath>
#include <limits>
#include <numbers>

#include "core/error.h"

namespace dspslam::camera {
namespace {

constexpr double kHalfPi = std::numbers::pi / 2;

CameraOptions IdealOptions(double fx, double fy, double cx, double cy, int width, int height) {
  CameraOptions o;
  o.type = CameraType::kPinhole;
  o.fx = fx;
  o.fy = fy;
  o.cx = cx;
  o.cy = cy;
  o.width = width;
  o.height = height;
  return o;
}

}  // namespace

Pinhole::Pinhole(const CameraOptions& options)
    : CameraModel(options),
      k1_(options.distortion[0]),
      k2_(options.distortion[1]),
      p1_(options.distortion[2]),
      p2_(options.distortion[3]),
      k3_(options.distortion[4]) {
  core::Require(options.type == CameraType::kPinhole, "Pinhole built from non-pinhole options");
  has_distortion_ = k1_ != 0 || k2_ != 0 || p1_ != 0 || p2_ != 0 || k3_ != 0;
  max_angle_rad_ = kHalfPi;
  max_r2_ = std::numeric_limits<double>::infinity();
  if (!has_distortion_) return;
  // Radial map r -> r R(r) must stay increasing, otherwise two radii land on the same pixel and
  // undistortion is ambiguous. Scan the angle (r = tan θ) and refine the first bad crossing.
  auto slope = [&](double theta) {
    const double r2 = std::tan(theta) * std::tan(theta);
    return 1 + r2 * (3 * k1_ + r2 * (5 * k2_ + r2 * 7 * k3_));
  };
  constexpr int kSteps = 1800;  // 0.05° steps up to 90°
  for (int i = 1; i < kSteps; ++i) {
    const double theta = kHalfPi * i / kSteps;
    if (slope(theta) >= kMinRadialSlope) continue;
    double lo = kHalfPi * (i - 1) / kSteps, hi = theta;
    for (int it = 0; it < 60; ++it) {
      const double mid = 0.5 * (lo + hi);
      (slope(mid) >= kMinRadialSlope ? lo : hi) = mid;
    }
    max_angle_rad_ = lo;
    max_r2_ = std::tan(lo) * std::tan(lo);
    break;
  }
}

Pinhole Pinhole::Ideal(double fx, double fy, double cx, double cy, int width, int height) {
  return Pinhole(IdealOptions(fx, fy, cx, cy, width, height));
}

Vec2 Pinhole::Distort(const Vec2& xy, geometry::Mat2* J_xy) const {
  const double x = xy.x(), y = xy.y();
  const double r2 = x * x + y * y;
  const double radial = 1 + r2 * (k1_ + r2 * (k2_ + r2 * k3_));
  if (J_xy) {
    const double d_radial = k1_ + r2 * (2 * k2_ + r2 * 3 * k3_);  // dR/d(r²)
    const double cross = 2 * x * y * d_radial + 2 * p1_ * x + 2 * p2_ * y;
    (*J_xy) << radial + 2 * x * x * d_radial + 2 * p1_ * y + 6 * p2_ * x, cross,  //
        cross, radial + 2 * y * y * d_radial + 6 * p1_ * y + 2 * p2_ * x;
  }
  return {x * radial + 2 * p1_ * x * y + p2_ * (r2 + 2 * x * x),
          y * radial + p1_ * (r2 + 2 * y * y) + 2 * p2_ * x * y};
}

std::optional<Vec2> Pinhole::DoProject(const Vec3& p, Mat23* J_point) const {
  if (!(p.z() > 0)) return std::nullopt;
  const double inv_z = 1 / p.z();
  const Vec2 xy(p.x() * inv_z, p.y() * inv_z);
  if (xy.squaredNorm() > max_r2_) return std::nullopt;
  const double fx = options_.fx, fy = options_.fy;
  if (!has_distortion_) {
    if (J_point) {
      (*J_point) << fx * inv_z, 0, -fx * xy.x() * inv_z,  //
          0, fy * inv_z, -fy * xy.y() * inv_z;
    }
    return Vec2(fx * xy.x() + options_.cx, fy * xy.y() + options_.cy);
  }
  geometry::Mat2 J_d;
  const Vec2 xy_d = Distort(xy, J_point ? &J_d : nullptr);
  if (J_point) {
    Mat23 J_xy;                         // d(x, y)/d(X, Y, Z)
    J_xy << inv_z, 0, -xy.x() * inv_z,  //
        0, inv_z, -xy.y() * inv_z;
    *J_point = Eigen::DiagonalMatrix<double, 2>(fx, fy) * J_d * J_xy;
  }
  return Vec2(fx * xy_d.x() + options_.cx, fy * xy_d.y() + options_.cy);
}

std::optional<Vec2> Pinhole::Undistort(const Vec2& xy_d) const {
  const double f = std::max(options_.fx, options_.fy);  // normalised units -> pixels
  Vec2 xy = xy_d;
  if (xy.squaredNorm() > max_r2_) xy *= std::sqrt(max_r2_ / xy.squaredNorm());
  geometry::Mat2 J;
  Vec2 residual = Distort(xy, &J) - xy_d;
  for (int it = 0; it < 50 && residual.norm() * f > 1e-12; ++it) {
    const double det = J.determinant();
    if (!(std::abs(det) > 1e-12)) return std::nullopt;
    Vec2 step = J.inverse() * residual;
    // Damped Newton: never step out of the monotonic region, never increase the residual.
    double norm = residual.norm();
    for (int halve = 0; halve < 30; ++halve, step *= 0.5) {
      const Vec2 candidate = xy - step;
      if (candidate.squaredNorm() > max_r2_) continue;
      geometry::Mat2 J_candidate;
      const Vec2 r_candidate = Distort(candidate, &J_candidate) - xy_d;
      if (r_candidate.norm() < norm || step.norm() * f < 1e-14) {
        xy = candidate;
        residual = r_candidate;
        J = J_candidate;
        break;
      }
    }
    if (residual.norm() >= norm) break;  // no progress (already at rounding level)
  }
  if (!(residual.norm() * f <= 1e-10)) return std::nullopt;
  return xy;
}

std::optional<Vec3> Pinhole::DoUnproject(const Vec2& uv) const {
  Vec2 xy((uv.x() - options_.cx) / options_.fx, (uv.y() - options_.cy) / options_.fy);
  if (has_distortion_) {
    const auto undistorted = Undistort(xy);
    if (!undistorted) return std::nullopt;
    xy = *undistorted;
  }
  return Vec3(xy.x(), xy.y(), 1).normalized();
}

}  // namespace dspslam::camera
