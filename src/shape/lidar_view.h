#pragma once
// One simulated view of an object: a spinning multi-beam LiDAR and a pinhole camera look at a
// shape placed at a known pose; the result is what the object front end would hand to the
// shape optimiser — the LiDAR points on the visible surface, the instance mask, and the render
// term's foreground rays (through the LiDAR points in the mask, observed depth = the point's
// z-depth) and background rays (pixels of the mask's 2D box outside the mask). Used by the
// tests and by `dspslam shape fit --view single`.
//
// Both sensors ray-cast the shape by sphere tracing a distance function given in the object
// frame (metres): a family shape's SDF, or an unsigned distance (a mesh's, through
// MeshDistance) — sphere tracing needs only |distance|, so meshes work too.
//
// Frames: camera x right, y down, z forward; LiDAR x forward, y left, z up (beams at fixed
// elevations, azimuth steps about z); T_cam_lidar maps LiDAR to camera (default: same origin,
// LidarToCameraRotation()). The object sits at T_cam_obj.
#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/se3.h"
#include "geometry/types.h"
#include "shape/shape_family.h"
#include "shape/shape_optimizer.h"

namespace dspslam::shape {

/// Distance (metres, signed or unsigned) at a point of the object frame.
using PointDistance = std::function<double(const Vec3& p_obj)>;

struct PinholeCamera {
  double fx = 500.0, fy = 500.0;  ///< focal lengths (pixels)
  double cx = 320.0, cy = 240.0;  ///< principal point (pixels)
  int width = 640, height = 480;  ///< image size (pixels)
  /// Ray with z = 1 through pixel centre (u, v) (pixel (0, 0) spans [0, 1)²).
  Vec3 Unproject(double u, double v) const { return Vec3((u - cx) / fx, (v - cy) / fy, 1.0); }
  /// False when z ≤ 0 or the point falls outside the image.
  bool Project(const Vec3& p_cam, Eigen::Vector2d* uv) const;
  void Check() const;  ///< throws std::invalid_argument
};

/// Rotation from the LiDAR axes (x fwd, y left, z up) to the camera axes (x right, y down, z fwd).
geometry::Mat3 LidarToCameraRotation();

struct LidarViewOptions {
  // LiDAR.
  int beams = 32;                    ///< elevation channels, evenly spaced
  double elevation_min_deg = -16.0;  ///< lowest beam
  double elevation_max_deg = 10.0;   ///< highest beam
  double azimuth_step_deg = 0.2;     ///< horizontal resolution
  double max_range_m = 120.0;        ///< farthest return
  double range_noise_m = 0.0;        ///< standard deviation of Gaussian range noise
  std::uint64_t seed = 1;            ///< noise and ray sampling seed
  geometry::SE3 T_cam_lidar = geometry::SE3(LidarToCameraRotation(), Vec3::Zero());
  // Camera.
  PinholeCamera camera;
  int mask_stride = 1;  ///< cast every n-th pixel of the mask (blocks filled)
  // Observation handed to the optimiser.
  bool points_in_mask_only = true;  ///< keep only LiDAR points that project into the mask
  int max_points = 250;             ///< surface points, evenly subsampled (0 = all)
  int foreground_rays = 100;        ///< rays through LiDAR points in the mask (0 = all)
  int background_rays = 100;        ///< pixels of the 2D box outside the mask
  double box_margin = 0.1;          ///< 2D box grown by this fraction on each side
  // Sphere tracing.
  double hit_epsilon_m = 1e-4;  ///< distance at which a ray counts as a hit
  int max_steps = 256;          ///< per ray
  void Check() const;           ///< throws std::invalid_argument naming the field
};

struct SimulatedView {
  std::vector<Vec3> lidar_points_cam;  ///< every LiDAR return on the object, camera frame
  ShapeObservation observation;        ///< points and rays for the optimiser (T_ref_cam = I)
  std::vector<std::uint8_t> mask;      ///< width × height, row-major, 1 = object
  int width = 0, height = 0;
  Eigen::AlignedBox2i mask_box;  ///< pixel box of the mask (empty when no pixel)
  int mask_pixels = 0;
  double time_ms = 0.0;
};

/// Casts one ray (origin, unit direction, object frame) against the distance function inside
/// `bounds`; the hit distance along the ray, or a negative value on a miss.
double SphereTrace(const PointDistance& distance, const Eigen::AlignedBox3d& bounds,
                   const Vec3& origin, const Vec3& direction, double max_t, double epsilon,
                   int max_steps);

/// Simulates the view of an object with distance function `distance` (object frame, metres)
/// whose surface lies inside `bounds` (object frame).
SimulatedView SimulateView(const PointDistance& distance, const Eigen::AlignedBox3d& bounds,
                           const geometry::SE3& T_cam_obj, const LidarViewOptions& options = {});
/// Same for a family shape (its SDF and box).
SimulatedView SimulateView(const ParametricShape& shape, const geometry::SE3& T_cam_obj,
                           const LidarViewOptions& options = {});

}  // namespace dspslam::shape
