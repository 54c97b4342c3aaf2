#include "camera/kannala_brandt.h"

#include <cmath>
#include <numbers>

#include "core/error.h"

namespace dspslam::camera {
namespace {

// Below this angle the Jacobian term (ds/dr)/r (s = d(θ)/r) is taken from its Taylor series:
// the closed form cancels catastrophically as r → 0 (REFERENCE §2 "pinhole limit").
constexpr double kSmallTheta = 1e-3;

}  // namespace

KannalaBrandt8::KannalaBrandt8(const CameraOptions& options, std::optional<double> max_angle_rad)
    : CameraModel(options),
      k_{options.distortion[0], options.distortion[1], options.distortion[2],
         options.distortion[3]} {
  core::Require(options.type == CameraType::kKannalaBrandt8,
                "KannalaBrandt8 built from non-fisheye options");
  if (max_angle_rad) {
    if (!(*max_angle_rad > 0 && *max_angle_rad < std::numbers::pi)) {
      throw std::invalid_argument("camera: KannalaBrandt8 max angle must be in (0, pi)");
    }
    max_angle_rad_ = *max_angle_rad;
  } else {
    max_angle_rad_ = DefaultMaxAngle(k_);
  }
  max_theta_d_ = Distortion(max_angle_rad_, nullptr);
}

double KannalaBrandt8::Distortion(double theta, double* d_theta) const {
  const double t2 = theta * theta;
  if (d_theta) {
    *d_theta = 1 + t2 * (3 * k_[0] + t2 * (5 * k_[1] + t2 * (7 * k_[2] + t2 * 9 * k_[3])));
  }
  return theta * (1 + t2 * (k_[0] + t2 * (k_[1] + t2 * (k_[2] + t2 * k_[3]))));
}

double KannalaBrandt8::DefaultMaxAngle(const std::array<double, 4>& k) {
  auto slope = [&](double theta) {
    const double t2 = theta * theta;
    return 1 + t2 * (3 * k[0] + t2 * (5 * k[1] + t2 * (7 * k[2] + t2 * 9 * k[3])));
  };
  constexpr int kSteps = 2200;  // 0.05° steps up to the cap
  for (int i = 1; i <= kSteps; ++i) {
    const double theta = kMaxAngleCap * i / kSteps;
    if (slope(theta) >= kMinSlope) continue;
    double lo = kMaxAngleCap * (i - 1) / kSteps, hi = theta;  // slope(lo) ok, slope(hi) too flat
    for (int it = 0; it < 60; ++it) {
      const double mid = 0.5 * (lo + hi);
      (slope(mid) >= kMinSlope ? lo : hi) = mid;
    }
    return lo;
  }
  return kMaxAngleCap;
}

std::optional<Vec2> KannalaBrandt8::DoProject(const Vec3& p, Mat23* J_point) const {
  const double x = p.x(), y = p.y(), z = p.z();
  const double r2 = x * x + y * y;
  const double r = std::sqrt(r2);
  if (r == 0 && !(z > 0)) return std::nullopt;  // the origin, or straight behind
  const double theta = std::atan2(r, z);
  if (!(theta <= max_angle_rad_)) return std::nullopt;  // also rejects NaN
  double d_prime = 0;
  const double d = Distortion(theta, J_point ? &d_prime : nullptr);
  // s = d(θ)/r is the factor from (x, y) to the normalised distorted point; at r = 0 it is the
  // pinhole limit 1/z (θ ≈ r/z, d ≈ θ).
  const double s = r > 0 ? d / r : 1 / z;
  const Vec2 uv(options_.fx * s * x + options_.cx, options_.fy * s * y + options_.cy);
  if (!J_point) return uv;

  // u = fx·s(r, z)·x + cx, so du/dx = fx (s + x·(ds/dr)·x/r), du/dz = fx·x·ds/dz, with
  // g = (ds/dr)/r and h = ds/dz = d'(θ)·(∂θ/∂z)/r = −d'(θ)/ρ², ρ² = r² + z².
  const double rho2 = r2 + z * z;
  double g;
  if (theta < kSmallTheta) {
    // Taylor in t = r/z: s = (1/z)(1 + (k1 − 1/3)t² + (1/5 − k1 + k2)t⁴ + O(t⁶)).
    const double inv_z = 1 / z;
    const double t2 = r2 * inv_z * inv_z;
    g = inv_z * inv_z * inv_z * (2 * (k_[0] - 1.0 / 3.0) + 4 * (1.0 / 5.0 - k_[0] + k_[1]) * t2);
  } else {
    // ds/dr = (d'(θ)·∂θ/∂r − s)/r with ∂θ/∂r = z/ρ².
    g = (d_prime * z / rho2 - s) / r2;
  }
  const double h = -d_prime / rho2;
  const double fx = options_.fx, fy = options_.fy;
  (*J_point) << fx * (s + x * x * g), fx * x * y * g, fx * x * h,  //
      fy * x * y * g, fy * (s + y * y * g), fy * y * h;
  return uv;
}

std::optional<Vec3> KannalaBrandt8::DoUnproject(const Vec2& uv) const {
  const Vec2 p((uv.x() - options_.cx) / options_.fx, (uv.y() - options_.cy) / options_.fy);
  const double theta_d = p.norm();
  if (!(theta_d <= max_theta_d_)) return std::nullopt;  // beyond the valid field (or NaN)
  if (theta_d == 0) return Vec3(0, 0, 1);
  // Newton on d(θ) = θ_d, kept inside a bisection bracket: d is increasing on
  // [0, max_angle], so the root is unique and the bracket always holds it. Converges in a few
  // iterations to rounding level (REFERENCE §2 asks ≤ 10 iterations to 1e-6; we go further so
  // round trips are exact to ~1e-15 rad).
  double lo = 0, hi = max_angle_rad_;
  double theta = std::min(theta_d, max_angle_rad_);
  for (int it = 0; it < 60; ++it) {
    double d_prime = 0;
    const double f = Distortion(theta, &d_prime) - theta_d;
    if (f == 0) break;
    (f > 0 ? hi : lo) = theta;
    double next = theta - f / d_prime;
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    const bool done = std::abs(next - theta) < 1e-15;
    theta = next;
    if (done) break;
  }
  const double scale = std::sin(theta) / theta_d;
  return Vec3(scale * p.x(), scale * p.y(), std::cos(theta));
}

}  // namespace dspslam::camera
