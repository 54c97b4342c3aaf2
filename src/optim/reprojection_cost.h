#pragma once
// Reprojection residuals through a camera::CameraModel, for Ceres (pose-only, local BA).
//
// Residuals, whitened so that their squared norm is the χ² ORB-SLAM thresholds:
//   r_uv = (π(T_cam_world · p_world) − uv) / σ_px                      (2)
//   r_z  = (z_cam − depth) / σ_depth, only when the keypoint has a depth  (1, optional)
// π is the real camera model on raw pixels (pinhole with distortion, or Kannala-Brandt), whose
// analytic Jacobian the camera module provides; that is why these are hand-written analytic
// SizedCostFunctions and not AutoDiff (the model is virtual and not templated).
// Pose block: 7 numbers, see se3_manifold.h (pair it with Se3LeftManifold). Point block: 3.
#include <ceres/sized_cost_function.h>

#include <memory>
#include <optional>

#include "camera/camera_model.h"
#include "geometry/se3.h"
#include "optim/se3_manifold.h"

namespace dspslam::optim {

/// One keypoint measurement of a point.
struct ReprojectionMeasurement {
  geometry::Vec2 uv = geometry::Vec2::Zero();  ///< raw pixel
  double sigma_px = 1.0;                       ///< pixel noise, > 0
  double depth = 0;                            ///< camera-frame z, metres; ≤ 0: none
  double sigma_depth = 0.05;                   ///< metres, > 0 when depth is used

  bool has_depth() const { return depth > 0; }
  int num_residuals() const { return has_depth() ? 3 : 2; }
};

/// Evaluates the residuals (measurement.num_residuals() of them) at the pose block `pose` (7
/// stored numbers) and the point `p_world`. J_pose (num_residuals × 7, row-major, with respect
/// to the stored numbers) and J_point (num_residuals × 3, row-major) may be null. Returns false,
/// leaving the outputs unspecified, when the point does not project (behind the camera, outside
/// the model's field of view).
bool EvaluateReprojection(const camera::CameraModel& camera,
                          const ReprojectionMeasurement& measurement, const double* pose,
                          const double* p_world, double* residuals, double* J_pose,
                          double* J_point);

/// χ² = squared norm of the whitened residuals; nullopt when the point does not project.
std::optional<double> ReprojectionChi2(const camera::CameraModel& camera,
                                       const ReprojectionMeasurement& measurement,
                                       const geometry::SE3& T_cam_world,
                                       const geometry::Vec3& p_world);

/// Residual of a known (constant) world point against one pose block: the pose-only problem.
/// Keeping the point inside the cost avoids one constant parameter block per observation.
template <int kResiduals>
class PoseOnlyReprojectionCost final : public ceres::SizedCostFunction<kResiduals, kPoseSize> {
 public:
  /// Throws std::invalid_argument when measurement.num_residuals() != kResiduals.
  PoseOnlyReprojectionCost(const camera::CameraModel* camera,
                           const ReprojectionMeasurement& measurement,
                           const geometry::Vec3& p_world);

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  const camera::CameraModel* camera_;
  ReprojectionMeasurement measurement_;
  geometry::Vec3 p_world_;
};

/// Residual of a point block (3) seen from a pose block (7): bundle adjustment.
template <int kResiduals>
class ReprojectionCost final : public ceres::SizedCostFunction<kResiduals, kPoseSize, 3> {
 public:
  /// Throws std::invalid_argument when measurement.num_residuals() != kResiduals.
  ReprojectionCost(const camera::CameraModel* camera, const ReprojectionMeasurement& measurement);

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  const camera::CameraModel* camera_;
  ReprojectionMeasurement measurement_;
};

/// The depth residual r_z of a measurement with depth, alone, as a 2-row block whose second row
/// is zero. Bundle adjustment splits a depth measurement into ReprojectionCost<2> (its pixel)
/// and this, so that every residual block has 2 rows: Ceres' Schur eliminator has fixed-size
/// kernels (2 rows, point 3, pose 6) only when all blocks have the same height; mixed 2- and
/// 3-row blocks fall back to dynamic sizes. On the stress preset (sync) the linear solver's time
/// per local BA went from 13.9 to 7.1 ms and the whole local BA from 46 to 40 ms (bench/README.md
/// "bench_optim"). It does not check that the camera sees the point: its pixel block does, and
/// one block that fails fails Ceres' whole evaluation.
class DepthCost final : public ceres::SizedCostFunction<2, kPoseSize, 3> {
 public:
  /// Throws std::invalid_argument when the measurement has no depth.
  explicit DepthCost(const ReprojectionMeasurement& measurement);

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  ReprojectionMeasurement measurement_;
};

extern template class PoseOnlyReprojectionCost<2>;
extern template class PoseOnlyReprojectionCost<3>;
extern template class ReprojectionCost<2>;
extern template class ReprojectionCost<3>;

/// The 2- or 3-residual ReprojectionCost the measurement needs. The camera must outlive it.
std::unique_ptr<ceres::CostFunction> MakeReprojectionCost(
    const camera::CameraModel* camera, const ReprojectionMeasurement& measurement);

/// Same for the pose-only cost.
std::unique_ptr<ceres::CostFunction> MakePoseOnlyReprojectionCost(
    const camera::CameraModel* camera, const ReprojectionMeasurement& measurement,
    const geometry::Vec3& p_world);

}  // namespace dspslam::optim
