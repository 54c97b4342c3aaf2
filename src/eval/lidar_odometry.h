#pragma once
// LiDAR-only odometry: point-to-plane ICP between scans, chained into a trajectory. It is the
// independent reference the visual + LiDAR-depth trajectory is checked against on real data
// without ground truth (metric path length and end point), so it uses nothing but the scans.
//
// Registration (AlignScans): both clouds are range-cropped and voxel-downsampled; the target
// gets a normal per point from its neighbours within normal_radius (points on scattered
// surfaces, e.g. foliage, get none and are left out); Gauss-Newton on SE3 with left updates
// T <- Exp(delta) * T minimises robust point-to-plane residuals n . (T p - q) over nearest-
// neighbour pairs, with a coarse-to-fine schedule of correspondence gates. The ground gets no
// special treatment: it is static and pins height, roll and pitch; the rest of the scene pins
// the other three.
//
// Moving objects (a traffic queue: many cars creeping along with the ego car) are handled by
//  - a redescending kernel (Tukey by default): a pair whose residual exceeds the kernel scale
//    has weight zero, so points on a car that moved relative to the static scene stop pulling
//    once the static majority (ground, piers, kerbs, poles, buildings) has set the pose. The
//    scale shrinks with the correspondence gate (coarse stages: wide, the whole scene votes;
//    fine stages: kernel_scale), so a poor initial guess is not captured by a mover that happens
//    to fit it (a car driving along with the ego);
//  - registering against a keyframe submap instead of the previous scan: a slowly moving car is
//    displaced only a few centimetres between consecutive scans (indistinguishable from the
//    static scene by residual) but by decimetres between the current scan and a keyframe up to
//    a metre or a second back, where the kernel rejects it. Fewer, longer registrations also
//    accumulate less drift than one per scan.
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "geometry/se3.h"

namespace dspslam::eval {

enum class IcpKernel { kNone, kHuber, kTukey };

struct IcpOptions {
  // ---- point selection ----
  double voxel_size = 0.4;  ///< downsampling voxel edge (m); one centroid per voxel
  double min_range = 3.0;   ///< drop points closer than this to the sensor (ego car, noise), m
  double max_range = 60.0;  ///< drop points farther than this (sparse, noisy normals), m

  // ---- normals (target) ----
  double normal_radius = 1.2;    ///< neighbourhood radius for a target normal (m)
  int min_normal_neighbors = 5;  ///< fewer neighbours than this: the point gets no normal
  /// smallest covariance eigenvalue / trace above this: too scattered for a plane, no normal
  double max_surface_variation = 0.1;

  // ---- Gauss-Newton ----
  /// correspondence gate per stage (m), coarse to fine; pairs farther apart are not used
  std::vector<double> max_correspondence_distances = {1.5, 0.8, 0.4};
  int max_iterations = 15;               ///< Gauss-Newton iterations per stage at most
  IcpKernel kernel = IcpKernel::kTukey;  ///< robust kernel on point-to-plane residuals
  double kernel_scale = 0.2;  ///< Tukey c / Huber delta on the residual, finest stage (m)
  /// a stage's kernel scale is at least this times its gate (see the top of the file)
  double kernel_scale_per_gate = 0.5;
  int min_correspondences = 50;  ///< fewer inlier pairs than this: no result
  /// smallest / largest eigenvalue of the normal equations below this: degenerate geometry
  /// (e.g. a single plane), no result
  double min_eigenvalue_ratio = 1e-6;
  double convergence_translation = 1e-3;  ///< a step smaller than this (m) ends a stage ...
  double convergence_rotation = 1e-4;     ///< ... together with a rotation step below this (rad)

  // ---- odometry (LidarOdometry) ----
  double keyframe_distance = 1.0;  ///< new keyframe after this much travel from the last (m)
  double keyframe_angle = 0.087;   ///< ... or this much rotation (rad, ~5 deg)
  int keyframe_max_gap = 10;       ///< ... or this many scans (also when standing still)
  int submap_keyframes = 3;        ///< the target is the union of the last this many keyframes

  /// Throws std::invalid_argument naming the field when a value is out of range.
  void Check() const;
};

/// One centroid per occupied voxel of edge `voxel_size` (> 0), in a deterministic order.
std::vector<Eigen::Vector3d> VoxelDownsample(const std::vector<Eigen::Vector3d>& points,
                                             double voxel_size);

/// T_target_source aligning `source` (points in its sensor frame) to `target` (in its own),
/// starting at `initial_T_target_source`. Both clouds are cropped to [min_range, max_range]
/// about their own origins and downsampled. nullopt when there are too few correspondences,
/// the geometry is degenerate, the last stage does not converge within max_iterations, or the
/// correction moves the origin farther than the coarsest gate (a slide, not a fit). Throws
/// std::invalid_argument for bad options.
std::optional<geometry::SE3> AlignScans(const std::vector<Eigen::Vector3d>& source,
                                        const std::vector<Eigen::Vector3d>& target,
                                        const geometry::SE3& initial_T_target_source,
                                        const IcpOptions& options = {});

struct LidarOdometryStats {
  int failed_alignments = 0;  ///< scans whose registration failed (pose from constant velocity)
  int keyframes = 0;          ///< keyframes created (including scan 0)
};

/// T_lidar0_lidarK for every scan (scan 0 is the identity). Each scan is registered to a submap
/// of the last keyframes, starting from a constant-velocity prediction; when registration
/// fails the prediction is kept (counted in `stats`) and that scan does not become a keyframe.
/// Throws std::invalid_argument for bad options.
std::vector<geometry::SE3> LidarOdometry(const std::vector<std::vector<Eigen::Vector3d>>& scans,
                                         const IcpOptions& options = {},
                                         LidarOdometryStats* stats = nullptr);

}  // namespace dspslam::eval
