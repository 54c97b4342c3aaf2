#pragma once
// Pose-only optimisation of one camera against known map points (DESIGN §2 step 4; REFERENCE
// §4: 4 rounds × 10 LM iterations, Huber √5.991 (2D) / √7.815 (with depth), χ² outlier
// rejection after each round, no robust loss in the last round). Residuals: reprojection
// through the real camera model (raw pixels, so fisheye keypoints need no rectification) and,
// where the keypoint has LiDAR depth, the camera-frame depth against the measurement.
#include <vector>

#include "camera/camera_model.h"
#include "geometry/se3.h"

namespace dspslam::optim {

struct PoseObservation {
  geometry::Vec3 p_world;     ///< map point
  geometry::Vec2 uv;          ///< measured raw pixel
  double sigma_px = 1.0;      ///< pixel noise (scale of the keypoint's level)
  double depth = 0;           ///< measured camera-frame z, metres; ≤ 0: no depth residual
  double sigma_depth = 0.05;  ///< metres
};

struct PoseOnlyOptions {
  int rounds = 4;                 ///< optimise → classify outliers, this many times
  int iterations_per_round = 10;  ///< Levenberg-Marquardt iterations per round
  double chi2_2d = 5.991;         ///< χ²(2 dof, 95 %): outlier threshold without depth
  double chi2_3d = 7.815;         ///< χ²(3 dof, 95 %): with depth
  int robust_rounds = 3;          ///< Huber (δ = √χ²) in the first this-many rounds
  int min_inliers = 10;           ///< fewer: stop early, the result is reported as failed

  void Check() const;
};

struct PoseOnlyResult {
  geometry::SE3 T_cam_world;
  std::vector<bool> inlier;  ///< per observation, after the last round
  int num_inliers = 0;
  bool ok = false;        ///< num_inliers ≥ min_inliers
  double final_chi2 = 0;  ///< sum of inlier χ² after the last round
};

/// Refines T_cam_world from `initial`. Observations behind the camera / outside the model
/// start as outliers. Deterministic; single-threaded.
PoseOnlyResult OptimizePose(const camera::CameraModel& camera, const geometry::SE3& initial,
                            const std::vector<PoseObservation>& observations,
                            const PoseOnlyOptions& options = {});

}  // namespace dspslam::optim
