#pragma once
// A tiny ray-cast world and a simulated spinning LiDAR for the lidar tests and bench_lidar
// (header only, not part of the library; no gtest so the bench can include it). The sim module
// has a full renderer but depends on io, which depends on this module.
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <numbers>
#include <optional>
#include <random>
#include <vector>

#include "geometry/se3.h"
#include "lidar/lidar_scan.h"

namespace dspslam::lidar::test {

using geometry::SE3;
using geometry::Vec3;

constexpr double kDeg = std::numbers::pi / 180;

/// Plane n·x = d (world frame).
struct Plane {
  Vec3 n;
  double d;
};

/// Axis-aligned box [lo, hi] (world frame).
struct Box {
  Vec3 lo, hi;
};

struct Scene {
  std::vector<Plane> planes;
  std::vector<Box> boxes;

  /// Distance t > 0 along the unit ray o + t·dir to the nearest surface, if any.
  std::optional<double> Hit(const Vec3& o, const Vec3& dir) const {
    double best = std::numeric_limits<double>::infinity();
    for (const Plane& p : planes) {
      const double den = p.n.dot(dir);
      if (std::abs(den) < 1e-12) continue;
      const double t = (p.d - p.n.dot(o)) / den;
      if (t > 1e-9 && t < best) best = t;
    }
    for (const Box& b : boxes) {  // slab method
      double t0 = 0, t1 = best;
      bool miss = false;
      for (int k = 0; k < 3 && !miss; ++k) {
        if (std::abs(dir[k]) < 1e-15) {
          miss = o[k] < b.lo[k] || o[k] > b.hi[k];
          continue;
        }
        double ta = (b.lo[k] - o[k]) / dir[k], tb = (b.hi[k] - o[k]) / dir[k];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
        miss = t0 > t1;
      }
      if (!miss && t0 > 1e-9 && t0 < best) best = t0;
    }
    if (!std::isfinite(best)) return std::nullopt;
    return best;
  }
};

/// KITTI-like mounting (DESIGN §5: T_cam_lidar maps LiDAR points into the camera): LiDAR x
/// forward, y left, z up; camera x right, y down, z forward; the LiDAR 0.27 m behind and 0.08 m
/// above the camera (Tr_velo_to_cam of KITTI, rounded).
inline SE3 KittiLikeTCamLidar() {
  geometry::Mat3 R;
  R << 0, -1, 0,  //
      0, 0, -1,   //
      1, 0, 0;
  return SE3(R, Vec3(0.0, -0.08, -0.27));
}

/// A rotating multi-beam LiDAR: `beams` elevations evenly from top to bottom, `azimuth_steps`
/// firings over [az_begin, az_end) (LiDAR frame, 0 = forward, positive to the left), one sweep
/// taking sweep_s; each firing has its own time (the column's time offset).
struct SpinningLidar {
  int beams = 64;
  double elevation_top = 2 * kDeg;
  double elevation_bottom = -24.9 * kDeg;
  int azimuth_steps = 4500;  ///< over the azimuth range below (0.08° for the full circle)
  double az_begin = -std::numbers::pi, az_end = std::numbers::pi;
  double sweep_s = 0.1;
  double range_noise_m = 0.0;  ///< Gaussian σ on the range
  double max_range = 120.0;

  /// One sweep starting at t_ns (its reference time): the sensor at T_world_lidar(t) for the
  /// firing time t (seconds since t_ns) casts every beam into `scene`. When `world_hits` is not
  /// null it receives each point's true world position, in the scan's order.
  LidarScan Sweep(const Scene& scene, const std::function<SE3(double)>& T_world_lidar, int64_t t_ns,
                  uint32_t seed = 1, std::vector<Vec3>* world_hits = nullptr) const {
    LidarScan scan;
    scan.t_ns = t_ns;
    std::mt19937 rng(seed);
    std::normal_distribution<double> noise(0.0, 1.0);
    for (int a = 0; a < azimuth_steps; ++a) {
      // Rotation direction: a real sensor spins clockwise seen from above; any order works here.
      const double az = az_begin + (az_end - az_begin) * (a + 0.5) / azimuth_steps;
      const double t = sweep_s * a / azimuth_steps;
      const SE3 T = T_world_lidar(t);
      for (int b = 0; b < beams; ++b) {
        const double el =
            beams == 1 ? elevation_top
                       : elevation_top + (elevation_bottom - elevation_top) * b / (beams - 1);
        const Vec3 dir_lidar(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az),
                             std::sin(el));
        const auto range = scene.Hit(T.translation(), T.rotation() * dir_lidar);
        if (!range || *range > max_range) continue;
        const double r = *range + range_noise_m * noise(rng);
        const Vec3 p = r * dir_lidar;
        LidarPoint q;
        q.x = static_cast<float>(p.x());
        q.y = static_cast<float>(p.y());
        q.z = static_cast<float>(p.z());
        q.intensity = 0.5f;
        q.time_offset = static_cast<float>(t);
        scan.points.push_back(q);
        if (world_hits) world_hits->push_back(T * (*range * dir_lidar));
      }
    }
    return scan;
  }
};

/// The pose function of a sensor that does not move.
inline std::function<SE3(double)> Static(const SE3& T_world_lidar) {
  return [T_world_lidar](double) { return T_world_lidar; };
}

/// Camera-frame points of a scan taken by a static sensor (no deskew needed).
inline std::vector<Vec3> ToCamera(const LidarScan& scan, const SE3& T_cam_lidar) {
  std::vector<Vec3> out;
  out.reserve(scan.points.size());
  for (const LidarPoint& p : scan.points) out.push_back(T_cam_lidar * Vec3(p.x, p.y, p.z));
  return out;
}

}  // namespace dspslam::lidar::test
