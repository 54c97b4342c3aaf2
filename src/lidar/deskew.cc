#include "lidar/deskew.h"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace dspslam::lidar {
namespace {

// Points are moved with the exact Exp at the centre of 1 ms time bins and a first-order step
// inside the bin: Exp(ξδ)·p ≈ p + δ(ρ + φ × p), whose error is ~δ²|ξ|²|p|/2 ≤ 0.02 mm for
// |δ| ≤ 0.5 ms, 1 rad/s and 80 m. A real sweep has thousands of distinct firing times (and a
// simulated one up to one per point), so one Exp per point would cost more than the rest.
constexpr double kBinS = 1e-3;

}  // namespace

CameraMotion CameraMotion::FromPoses(const geometry::SE3& T_world_a, int64_t t_a_ns,
                                     const geometry::SE3& T_world_b, int64_t t_b_ns) {
  if (t_a_ns == t_b_ns) {
    throw std::invalid_argument("CameraMotion::FromPoses: the two poses need different times");
  }
  const double dt = 1e-9 * static_cast<double>(t_b_ns - t_a_ns);
  CameraMotion motion;
  motion.twist_per_s = (T_world_a.Inverse() * T_world_b).Log() / dt;
  return motion;
}

geometry::SE3 CameraMotion::Relative(double dt_s) const {
  return geometry::SE3::Exp(twist_per_s * dt_s);
}

void DeskewToImage(const LidarScan& scan, int64_t offset_ns, const geometry::SE3& T_cam_lidar,
                   const CameraMotion& motion, int64_t t_image_ns, double min_range,
                   double max_range, std::vector<geometry::Vec3>* out) {
  if (out == nullptr) throw std::invalid_argument("DeskewToImage: out must not be null");
  const double min_r2 = min_range * min_range, max_r2 = max_range * max_range;
  // Time of the scan's reference relative to the image, in the camera clock; each point adds
  // its own offset. T_cam(t_img)_cam(t_i) = Exp(ξ (t_i − t_img)) for constant velocity.
  const double scan_dt = 1e-9 * static_cast<double>(scan.t_ns + offset_ns - t_image_ns);
  const geometry::Vec3 rho = motion.twist_per_s.head<3>();
  const geometry::Vec3 phi = motion.twist_per_s.tail<3>();
  const bool moving = !motion.twist_per_s.isZero(0.0);

  out->reserve(out->size() + scan.points.size());
  long long cached_bin = std::numeric_limits<long long>::min();
  geometry::SE3 T_bin;  // T_cam(t_img)_cam(bin centre)
  for (const LidarPoint& q : scan.points) {
    const double r2 = double(q.x) * q.x + double(q.y) * q.y + double(q.z) * q.z;
    if (!(r2 >= min_r2 && r2 <= max_r2)) continue;  // also drops NaN
    const geometry::Vec3 p_lidar(q.x, q.y, q.z);
    if (!moving) {
      out->push_back(T_cam_lidar * p_lidar);
      continue;
    }
    const double dt = scan_dt + q.time_offset;
    // Sweeps come in firing order, so consecutive points share a bin and the cache nearly
    // always hits; out-of-order points are still exact, only slower.
    const long long bin = std::llround(dt / kBinS);
    if (bin != cached_bin) {
      cached_bin = bin;
      T_bin = motion.Relative(static_cast<double>(bin) * kBinS);
    }
    const double delta = dt - static_cast<double>(bin) * kBinS;
    // p_cam(t_i) = T_cam_lidar p; move it by Exp(ξδ) to the bin centre, then by T_bin's motion.
    const geometry::Vec3 p_cam = T_cam_lidar * p_lidar;
    const geometry::Vec3 p_centre = p_cam + delta * (rho + phi.cross(p_cam));
    out->push_back(T_bin * p_centre);
  }
}

}  // namespace dspslam::lidar
