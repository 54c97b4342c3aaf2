#include "optim/pose_only.h"

#include <ceres/loss_function.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>

#include "optim/reprojection_cost.h"
#include "optim/se3_manifold.h"

namespace dspslam::optim {

namespace {
void Require(bool ok, const char* field, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("PoseOnlyOptions.") + field + " " + what);
}

ReprojectionMeasurement ToMeasurement(const PoseObservation& o) {
  return {o.uv, o.sigma_px, o.depth, o.sigma_depth};
}
}  // namespace

void PoseOnlyOptions::Check() const {
  Require(rounds >= 1, "rounds", "must be >= 1");
  Require(iterations_per_round >= 1, "iterations_per_round", "must be >= 1");
  Require(chi2_2d > 0 && std::isfinite(chi2_2d), "chi2_2d", "must be finite and > 0");
  Require(chi2_3d > 0 && std::isfinite(chi2_3d), "chi2_3d", "must be finite and > 0");
  Require(robust_rounds >= 0, "robust_rounds", "must be >= 0");
  Require(min_inliers >= 0, "min_inliers", "must be >= 0");
}

PoseOnlyResult OptimizePose(const camera::CameraModel& camera, const geometry::SE3& initial,
                            const std::vector<PoseObservation>& observations,
                            const PoseOnlyOptions& options) {
  options.Check();
  const size_t n = observations.size();
  PoseOnlyResult result;
  result.T_cam_world = initial;
  result.inlier.assign(n, false);

  // The costs are built once per call and shared by the rounds' problems, which own nothing
  // (costs, losses and the manifold live here). Each round builds a fresh Problem over the
  // current inliers only: cheaper than keeping outliers in one problem with zeroed residuals
  // (measured, bench/README.md), since Ceres' per-block evaluation overhead exceeds the
  // cost of AddResidualBlock with the safety checks off.
  std::vector<std::unique_ptr<ceres::CostFunction>> costs;
  costs.reserve(n);
  std::vector<ReprojectionMeasurement> measurements;
  measurements.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    const PoseObservation& o = observations[i];
    measurements.push_back(ToMeasurement(o));
    costs.push_back(MakePoseOnlyReprojectionCost(&camera, measurements.back(), o.p_world));
  }
  ceres::HuberLoss huber_2d(std::sqrt(options.chi2_2d));
  ceres::HuberLoss huber_3d(std::sqrt(options.chi2_3d));
  Se3LeftManifold manifold;
  double pose[kPoseSize];
  PoseToParameters(initial, pose);

  ceres::Solver::Options solver_options;
  solver_options.minimizer_type = ceres::TRUST_REGION;
  solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  // Normal equations: the Jacobian is (2–3 n) x 6, and forming the 6x6 J^T J is ~10x cheaper
  // than Ceres' DENSE_QR on it (0.02 vs 0.2 ms per iteration at 1500 observations); a 6-dof pose
  // with hundreds of points is far from the conditioning where QR's accuracy would matter.
  solver_options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  solver_options.max_num_iterations = options.iterations_per_round;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;

  // χ² classification at the current pose; returns the inlier count and their χ² sum.
  auto classify = [&](double* chi2_sum) {
    const geometry::SE3 T = ParametersToPose(pose);
    int inliers = 0;
    *chi2_sum = 0;
    for (size_t i = 0; i < n; ++i) {
      const std::optional<double> chi2 =
          ReprojectionChi2(camera, measurements[i], T, observations[i].p_world);
      const double threshold = measurements[i].has_depth() ? options.chi2_3d : options.chi2_2d;
      const bool ok = chi2.has_value() && *chi2 <= threshold;
      result.inlier[i] = ok;
      if (ok) {
        ++inliers;
        *chi2_sum += *chi2;
      }
    }
    return inliers;
  };

  // Start: every observation that projects is in (ORB-SLAM starts with all matches as inliers;
  // points behind the camera would make the first evaluation fail).
  for (size_t i = 0; i < n; ++i) {
    const bool projects = camera.Project(initial * observations[i].p_world).has_value();
    result.inlier[i] = projects;
    result.num_inliers += projects ? 1 : 0;
  }

  for (int round = 0; round < options.rounds; ++round) {
    if (result.num_inliers < options.min_inliers || result.num_inliers == 0) break;
    const bool robust = round < options.robust_rounds;
    ceres::LossFunction* loss_2d = robust ? &huber_2d : nullptr;
    ceres::LossFunction* loss_3d = robust ? &huber_3d : nullptr;
    ceres::Problem::Options problem_options;
    problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.disable_all_safety_checks = true;  // blocks are distinct by construction
    ceres::Problem problem(problem_options);
    problem.AddParameterBlock(pose, kPoseSize, &manifold);
    for (size_t i = 0; i < n; ++i) {
      if (!result.inlier[i]) continue;
      problem.AddResidualBlock(costs[i].get(), measurements[i].has_depth() ? loss_3d : loss_2d,
                               pose);
    }
    ceres::Solver::Summary summary;
    ceres::Solve(solver_options, &problem, &summary);
    // A failed solve leaves the last accepted iterate in `pose`, still a valid estimate; the
    // classification decides what it is worth.
    result.num_inliers = classify(&result.final_chi2);
  }
  result.T_cam_world = ParametersToPose(pose);
  result.ok = result.num_inliers >= options.min_inliers && result.num_inliers > 0;
  return result;
}

}  // namespace dspslam::optim
