#pragma once
// Motion compensation of LiDAR points (paper "Fisheye-LiDAR Depth Integration"): a rotating
// sensor takes ~0.1 s per sweep while the vehicle moves, and the image is taken at yet another
// time; every point is moved to the image time with the motion estimate.
#include <cstdint>
#include <vector>

#include "geometry/se3.h"
#include "lidar/lidar_scan.h"

namespace dspslam::lidar {

/// Constant-velocity motion of the camera: T_world_cam(t) = T_world_cam(t_ref) · Exp(ξ·(t − t_ref))
/// with ξ = (v, ω) the body-frame twist per second (geometry tangent order: rho, phi).
struct CameraMotion {
  geometry::Vec6 twist_per_s = geometry::Vec6::Zero();
  /// The twist that carries T_world_a (at t_a) to T_world_b (at t_b): Log(T_a⁻¹ T_b) / (t_b − t_a).
  static CameraMotion FromPoses(const geometry::SE3& T_world_a, int64_t t_a_ns,
                                const geometry::SE3& T_world_b, int64_t t_b_ns);
  /// T_cam(t_ref)_cam(t): the pose at t relative to the pose at t_ref.
  geometry::SE3 Relative(double dt_s) const;
};

/// The points of `scan` in the camera frame at the image time:
/// p = T_cam(t_img)_cam(t_i) · T_cam_lidar · p_lidar, t_i = scan.t_ns + offset_ns + time_offset.
/// Points outside [min_range, max_range] (LiDAR frame) are dropped. Appends to *out.
void DeskewToImage(const LidarScan& scan, int64_t offset_ns, const geometry::SE3& T_cam_lidar,
                   const CameraMotion& motion, int64_t t_image_ns, double min_range,
                   double max_range, std::vector<geometry::Vec3>* out);

}  // namespace dspslam::lidar
