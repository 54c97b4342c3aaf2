#pragma once
// Absolute camera pose from 2D–3D matches (relocalisation, loop-closure checks).
//
// Observations are unit bearing vectors in the camera frame (CameraModel::Unproject), not z = 1
// rays, so a fisheye ray more than 90° off the optical axis (z < 0) is as valid as any other:
// nothing here assumes points in front of a z = 0 plane. A point is "in front" when it lies
// along its bearing (positive depth along the ray).
//
//   SolveP3P        minimal solver, 3 matches → up to 4 poses (Grunert's distance equations).
//   SolvePnpRansac  RANSAC over SolveP3P, then Levenberg-Marquardt refinement on the inliers.
//   RefinePose      that refinement alone, from a given pose.
//
// Errors are angles between the measured bearing f and the predicted ray p_cam = T * p_world.
// The refinement minimises the tangent-plane residual r = B^T p_cam / |p_cam| (B: 2 orthonormal
// vectors perpendicular to f), whose norm is sin(angle) ≈ angle for the small errors of inliers.
#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "geometry/se3.h"

namespace dspslam::geometry {

struct PnpOptions {
  /// Inlier threshold: angle between the bearing and the predicted ray, radians (not pixels).
  /// Pixel equivalent near the image centre: k px ≈ k / focal_px rad (2 px at f = 700: 0.003).
  double max_angle_rad = 0.003;
  double confidence = 0.999;   ///< RANSAC stops once an all-inlier sample is this likely
  int max_iterations = 1000;   ///< cap on RANSAC samples
  int min_inliers = 10;        ///< fewer inliers after refinement: no pose. Callers add
                               ///< their own success count (REFERENCE §4: ≥ 50 to relocalise)
  uint64_t seed = 1;           ///< sampler seed; the same seed gives the same result
  int refine_rounds = 3;       ///< refine → re-classify inliers, at most this many times
  int refine_iterations = 20;  ///< Levenberg-Marquardt iterations per round

  void Check() const;
};

struct PnpResult {
  SE3 T_cam_world;           ///< maps world points into the camera frame
  std::vector<bool> inlier;  ///< per match, at the final pose
  std::vector<int> inliers;  ///< indices of the inliers, ascending
  int iterations = 0;        ///< RANSAC samples drawn
  double rms_angle_rad = 0;  ///< RMS angular error of the inliers at the final pose
};

/// Poses T_cam_world (0 to 4) that map each world point onto its bearing exactly. Empty when
/// the world points are (nearly) collinear or coincident or two bearings are (nearly) parallel.
/// Bearings must be unit vectors.
std::vector<SE3> SolveP3P(const std::array<Vec3, 3>& bearings_cam,
                          const std::array<Vec3, 3>& points_world);

/// Robust pose from n matches bearings_cam[i] ↔ points_world[i] (same sizes, throws
/// std::invalid_argument otherwise). nullopt with fewer than 4 matches, with (nearly) collinear
/// world points among the inliers, or with fewer than options.min_inliers inliers.
/// Deterministic for a given options.seed; single-threaded.
std::optional<PnpResult> SolvePnpRansac(const std::vector<Vec3>& bearings_cam,
                                        const std::vector<Vec3>& points_world,
                                        const PnpOptions& options = {});

/// Levenberg-Marquardt on the tangent-plane residuals of the matches listed in `indices`, from
/// `T_cam_world`. nullopt when the normal equations are singular (fewer than 3 matches, or
/// degenerate geometry).
std::optional<SE3> RefinePose(const std::vector<Vec3>& bearings_cam,
                              const std::vector<Vec3>& points_world,
                              const std::vector<int>& indices, const SE3& T_cam_world,
                              int max_iterations);

/// Angle between a bearing and the ray to p_cam, radians in [0, π]; π for p_cam = 0.
double BearingAngle(const Vec3& bearing_cam, const Vec3& p_cam);

}  // namespace dspslam::geometry
