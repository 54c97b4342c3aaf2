#include "optim/bundle_adjustment.h"

#include <ceres/iteration_callback.h>
#include <ceres/loss_function.h>
#include <ceres/ordered_groups.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

#include <array>
#include <cmath>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>

#include "optim/object_edge.h"
#include "optim/reprojection_cost.h"
#include "optim/se3_manifold.h"

namespace dspslam::optim {
namespace {

// Runs a caller's function after each Ceres iteration (Ceres calls it in the solving thread);
// its false aborts the solve.
class CallbackEachIteration final : public ceres::IterationCallback {
 public:
  explicit CallbackEachIteration(const std::function<bool()>& f) : f_(f) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary&) override {
    if (f_()) return ceres::SOLVER_CONTINUE;
    aborted = true;
    return ceres::SOLVER_ABORT;
  }
  bool aborted = false;

 private:
  const std::function<bool()>& f_;
};

void Require(bool ok, const char* field, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("BaOptions.") + field + " " + what);
}

void CheckProblem(const BaProblem& p) {
  for (size_t i = 0; i < p.object_observations.size(); ++i) {
    const BaObjectObservation& o = p.object_observations[i];
    if (o.keyframe < 0 || o.keyframe >= static_cast<int>(p.keyframes.size()) || o.object < 0 ||
        o.object >= static_cast<int>(p.objects.size())) {
      throw std::invalid_argument("BaProblem.object_observations[" + std::to_string(i) +
                                  "]: keyframe or object index out of range");
    }
  }
  const int num_keyframes = static_cast<int>(p.keyframes.size());
  const int num_points = static_cast<int>(p.points.size());
  for (size_t i = 0; i < p.observations.size(); ++i) {
    const BaObservation& o = p.observations[i];
    const std::string where = "BaProblem.observations[" + std::to_string(i) + "].";
    if (o.keyframe < 0 || o.keyframe >= num_keyframes) {
      throw std::invalid_argument(where + "keyframe " + std::to_string(o.keyframe) +
                                  " out of range [0, " + std::to_string(num_keyframes) + ")");
    }
    if (o.point < 0 || o.point >= num_points) {
      throw std::invalid_argument(where + "point " + std::to_string(o.point) +
                                  " out of range [0, " + std::to_string(num_points) + ")");
    }
    if (!(o.sigma_px > 0)) throw std::invalid_argument(where + "sigma_px must be > 0");
    if (o.depth > 0 && !(o.sigma_depth > 0)) {
      throw std::invalid_argument(where + "sigma_depth must be > 0 when depth is given");
    }
  }
}
}  // namespace

void BaOptions::Check() const {
  Require(iterations >= 1, "iterations", "must be >= 1");
  Require(refine_iterations >= 0, "refine_iterations", "must be >= 0");
  Require(chi2_2d > 0 && std::isfinite(chi2_2d), "chi2_2d", "must be finite and > 0");
  Require(chi2_3d > 0 && std::isfinite(chi2_3d), "chi2_3d", "must be finite and > 0");
  Require(chi2_depth > 0 && std::isfinite(chi2_depth), "chi2_depth", "must be finite and > 0");
  Require(num_threads >= 1, "num_threads", "must be >= 1");
  Require(object_information > 0 && std::isfinite(object_information), "object_information",
          "must be finite and > 0");
  Require(object_chi2 > 0 && std::isfinite(object_chi2), "object_chi2", "must be finite and > 0");
}

BaResult SolveBundleAdjustment(const camera::CameraModel& camera, BaProblem* problem,
                               const BaOptions& options,
                               const std::function<bool()>& between_iterations) {
  options.Check();
  if (problem == nullptr) throw std::invalid_argument("SolveBundleAdjustment: problem is null");
  CheckProblem(*problem);
  BaProblem& ba = *problem;
  const size_t num_obs = ba.observations.size();

  // Parameter blocks: sized once, never reallocated (Ceres keeps pointers into them). Poses
  // and objects share one buffer, poses first: Ceres orders the blocks of one elimination group
  // by address, so with two buffers the order, and with it the result, would follow the heap's
  // layout.
  std::vector<std::array<double, kPoseSize>> pose_blocks(ba.keyframes.size() + ba.objects.size());
  const std::span<std::array<double, kPoseSize>> poses(pose_blocks.data(), ba.keyframes.size());
  const std::span<std::array<double, kPoseSize>> objects(pose_blocks.data() + ba.keyframes.size(),
                                                         ba.objects.size());
  for (size_t k = 0; k < ba.keyframes.size(); ++k) {
    PoseToParameters(ba.keyframes[k].T_cam_world, poses[k].data());
  }
  std::vector<geometry::Vec3> points(ba.points.size());
  for (size_t j = 0; j < ba.points.size(); ++j) points[j] = ba.points[j].p_world;
  for (size_t m = 0; m < ba.objects.size(); ++m) {
    PoseToParameters(ba.objects[m].T_world_obj, objects[m].data());
  }
  const size_t num_obj_obs = ba.object_observations.size();
  const double sqrt_info = std::sqrt(options.object_information);
  std::vector<std::unique_ptr<ceres::CostFunction>> object_costs(num_obj_obs);
  std::vector<uint8_t> use_object(num_obj_obs, 1);
  for (size_t i = 0; i < num_obj_obs; ++i) {
    object_costs[i] = MakeObjectEdgeCost(ba.object_observations[i].T_cam_obj, sqrt_info);
  }
  auto object_chi2_of = [&](size_t i) {
    const BaObjectObservation& o = ba.object_observations[i];
    double r[6];
    ObjectEdgeResidual(o.T_cam_obj, sqrt_info, poses[o.keyframe].data(), objects[o.object].data(),
                       r);
    double chi2 = 0;
    for (double v : r) chi2 += v * v;
    return chi2;
  };
  ceres::HuberLoss huber_object(std::sqrt(options.object_chi2));

  std::vector<ReprojectionMeasurement> measurements(num_obs);
  for (size_t i = 0; i < num_obs; ++i) {
    const BaObservation& o = ba.observations[i];
    measurements[i] = {o.uv, o.sigma_px, o.depth, o.sigma_depth};
  }

  // χ² of observation i at the current parameters, nullopt when it does not project.
  auto chi2_of = [&](size_t i) -> std::optional<double> {
    const BaObservation& o = ba.observations[i];
    double r[3];
    if (!EvaluateReprojection(camera, measurements[i], poses[o.keyframe].data(),
                              points[o.point].data(), r, nullptr, nullptr)) {
      return std::nullopt;
    }
    return r[0] * r[0] + r[1] * r[1] + (measurements[i].has_depth() ? r[2] * r[2] : 0.0);
  };
  auto threshold_of = [&](size_t i) {
    return measurements[i].has_depth() ? options.chi2_3d : options.chi2_2d;
  };

  // Costs are shared by both passes (two Ceres problems), so they, the losses and the manifold
  // are owned here and the problems own nothing. A measurement with depth is two 2-row blocks,
  // pixel and depth (DepthCost: every block the same height keeps Ceres' fixed-size Schur
  // kernels), each with its own Huber; outliers are still judged on the 3-dof χ² of both.
  std::vector<std::unique_ptr<ceres::CostFunction>> pixel_costs(num_obs), depth_costs(num_obs);
  std::vector<uint8_t> use(num_obs, 0);
  for (size_t i = 0; i < num_obs; ++i) {
    // One that does not project at the start would make Ceres' first evaluation fail.
    if (!chi2_of(i)) continue;
    use[i] = 1;
    ReprojectionMeasurement pixel = measurements[i];
    pixel.depth = 0;
    pixel_costs[i] = MakeReprojectionCost(&camera, pixel);
    if (measurements[i].has_depth()) {
      depth_costs[i] = std::make_unique<DepthCost>(measurements[i]);
    }
  }
  ceres::HuberLoss huber_pixel(std::sqrt(options.chi2_2d));
  ceres::HuberLoss huber_depth(std::sqrt(options.chi2_depth));
  Se3LeftManifold manifold;

  bool any_fixed_keyframe = false;
  for (const BaKeyframe& kf : ba.keyframes) any_fixed_keyframe = any_fixed_keyframe || kf.fixed;
  // Gauge: without a fixed keyframe the window could move as a whole (and, without depth, scale).
  // Fixing keyframes[0] removes the rigid part; LM's damping copes with a free monocular scale.
  const bool gauge_fixed = !any_fixed_keyframe && options.gauge_fix_first;

  ceres::Solver::Options solver_options;
  solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  // A local window's reduced camera system is small (≤ 30 keyframes, 180 unknowns): dense
  // Cholesky of it is faster than the sparse one (stress preset: 33.7 → 31.1 ms per local BA).
  solver_options.linear_solver_type =
      ba.keyframes.size() <= 50 ? ceres::DENSE_SCHUR : ceres::SPARSE_SCHUR;
  solver_options.num_threads = options.num_threads;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  CallbackEachIteration hook(between_iterations);
  if (between_iterations) solver_options.callbacks.push_back(&hook);

  // Builds a problem over the observations with use[i] set and solves it.
  auto solve = [&](bool robust, int iterations, ceres::Solver::Summary* summary) {
    ceres::Problem::Options problem_options;
    problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.disable_all_safety_checks = true;  // built here from checked input
    ceres::Problem p(problem_options);
    for (size_t i = 0; i < num_obs; ++i) {
      if (use[i] == 0) continue;
      const BaObservation& o = ba.observations[i];
      double* pose = poses[o.keyframe].data();
      if (!p.HasParameterBlock(pose)) p.AddParameterBlock(pose, kPoseSize, &manifold);
      double* point = points[o.point].data();
      p.AddResidualBlock(pixel_costs[i].get(), robust ? &huber_pixel : nullptr, pose, point);
      if (depth_costs[i]) {
        p.AddResidualBlock(depth_costs[i].get(), robust ? &huber_depth : nullptr, pose, point);
      }
    }
    for (size_t i = 0; i < num_obj_obs; ++i) {
      if (use_object[i] == 0) continue;
      const BaObjectObservation& o = ba.object_observations[i];
      double* pose = poses[o.keyframe].data();
      double* object = objects[o.object].data();
      if (!p.HasParameterBlock(pose)) p.AddParameterBlock(pose, kPoseSize, &manifold);
      if (!p.HasParameterBlock(object)) p.AddParameterBlock(object, kPoseSize, &manifold);
      p.AddResidualBlock(object_costs[i].get(), robust ? &huber_object : nullptr, pose, object);
    }
    if (p.NumResidualBlocks() == 0) return false;

    // Schur elimination order: points first (group 0), then the poses.
    auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
    for (size_t k = 0; k < poses.size(); ++k) {
      double* pose = poses[k].data();
      if (!p.HasParameterBlock(pose)) continue;
      if (ba.keyframes[k].fixed || (gauge_fixed && k == 0)) p.SetParameterBlockConstant(pose);
      ordering->AddElementToGroup(pose, 1);
    }
    for (size_t j = 0; j < points.size(); ++j) {
      double* point = points[j].data();
      if (!p.HasParameterBlock(point)) continue;
      if (ba.points[j].fixed) p.SetParameterBlockConstant(point);
      ordering->AddElementToGroup(point, 0);
    }
    for (size_t m = 0; m < objects.size(); ++m) {
      double* object = objects[m].data();
      if (!p.HasParameterBlock(object)) continue;
      if (ba.objects[m].fixed) p.SetParameterBlockConstant(object);
      ordering->AddElementToGroup(object, 1);  // not eliminated: few, linked to poses only
    }
    ceres::Solver::Options o = solver_options;
    o.max_num_iterations = iterations;
    o.linear_solver_ordering = ordering;
    ceres::Solve(o, &p, summary);
    return true;
  };

  BaResult result;
  ceres::Solver::Summary first, second;
  bool usable = true;
  bool converged = false;
  if (solve(/*robust=*/true, options.iterations, &first)) {
    result.initial_cost = first.initial_cost;
    result.final_cost = first.final_cost;
    usable = first.IsSolutionUsable();
    converged = first.termination_type == ceres::CONVERGENCE;
  }
  if (hook.aborted) usable = false;  // keep the input: the caller discards an aborted solve
  if (usable && options.refine_iterations > 0) {
    // Second pass without the outliers and without the robust loss (as ORB-SLAM2's local BA).
    bool removed = false;
    for (size_t i = 0; i < num_obs; ++i) {
      if (use[i] == 0) continue;
      const std::optional<double> chi2 = chi2_of(i);
      use[i] = chi2 && *chi2 <= threshold_of(i) ? 1 : 0;
      removed = removed || use[i] == 0;
    }
    for (size_t i = 0; i < num_obj_obs; ++i) {
      use_object[i] = object_chi2_of(i) <= options.object_chi2 ? 1 : 0;
      removed = removed || use_object[i] == 0;
    }
    // With nothing removed the second problem is the first with plain squares, which differ
    // only where a block sits in the linear part of its Huber. Most keyframes remove nothing
    // (fisheye preset: median 0, at most 0.03 %); skipping them cuts local BA by 25–50 %, and the
    // ATE over eight sequences moved by noise (bench/README.md "bench_optim").
    if (removed && solve(/*robust=*/false, options.refine_iterations, &second)) {
      result.refined = true;
      usable = second.IsSolutionUsable();
      converged = second.termination_type == ceres::CONVERGENCE;
    }
  }
  if (hook.aborted) usable = false;
  result.aborted = hook.aborted;
  result.converged = usable && converged;

  if (!usable) {
    // Ceres gave nothing trustworthy: report and classify at the values the caller passed in.
    for (size_t k = 0; k < poses.size(); ++k) {
      PoseToParameters(ba.keyframes[k].T_cam_world, poses[k].data());
    }
    for (size_t j = 0; j < points.size(); ++j) points[j] = ba.points[j].p_world;
    for (size_t m = 0; m < objects.size(); ++m) {
      PoseToParameters(ba.objects[m].T_world_obj, objects[m].data());
    }
  }
  for (size_t i = 0; i < num_obj_obs; ++i) {
    ba.object_observations[i].inlier = object_chi2_of(i) <= options.object_chi2;
  }
  // Final classification of every observation at the solution.
  for (size_t i = 0; i < num_obs; ++i) {
    const std::optional<double> chi2 = chi2_of(i);
    const bool inlier = chi2 && *chi2 <= threshold_of(i);
    ba.observations[i].inlier = inlier;
    result.num_outliers += inlier ? 0 : 1;
  }
  if (usable) {
    // Held blocks keep the caller's exact values (the quaternion round trip would touch the last
    // bits of a fixed keyframe).
    for (size_t k = 0; k < poses.size(); ++k) {
      if (ba.keyframes[k].fixed || (gauge_fixed && k == 0)) continue;
      ba.keyframes[k].T_cam_world = ParametersToPose(poses[k].data());
    }
    for (size_t j = 0; j < points.size(); ++j) {
      if (!ba.points[j].fixed) ba.points[j].p_world = points[j];
    }
    for (size_t m = 0; m < objects.size(); ++m) {
      if (!ba.objects[m].fixed) ba.objects[m].T_world_obj = ParametersToPose(objects[m].data());
    }
  }
  return result;
}

}  // namespace dspslam::optim
