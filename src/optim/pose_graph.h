#pragma once
// Pose-graph optimisation over keyframe poses (DESIGN §2 LoopCloser; REFERENCE §4: after a
// loop, the essential graph is optimised with 20 iterations, SE3 for metric sensors). With
// LiDAR depth the map's scale is metric, so nodes and edges are SE3 (no Sim3 scale drift to
// correct).
//
// Edge (i, j) measures Z = T_i_j, the pose of camera j in camera i (p_i = T_i_j p_j). Its error
//   e = Log(Z⁻¹ · T_cam_world_i · T_world_cam_j) ∈ R⁶ = (ρ, φ),
// so T_i_j,estimated = Z · Exp(e): the information is that of a noise n on the measurement's right,
// Z = T_i_j,true · Exp(n), n ~ N(0, information⁻¹) — translation and rotation in camera j's frame.
// Each edge's whitened error |L e| (LLᵀ = information) goes through the robust loss.
// Poses are stored as T_cam_world in Ceres (se3_manifold.h); Jacobians are analytic.
#include <ceres/cost_function.h>

#include <cstdint>
#include <memory>
#include <vector>

#include "geometry/se3.h"

namespace dspslam::optim {

struct PoseGraphNode {
  uint64_t id = 0;            ///< caller's id (a keyframe's), unique in the graph
  geometry::SE3 T_world_cam;  ///< initial value in, solution out
  bool fixed = false;         ///< held constant (the gauge, or keyframes outside the loop)
};

struct PoseGraphEdge {
  uint64_t id_i = 0;    ///< node whose frame the measurement is expressed in
  uint64_t id_j = 0;    ///< the other node
  geometry::SE3 T_i_j;  ///< measured pose of camera j in camera i
  /// Inverse covariance of the error (ρ, φ) above, symmetric positive definite.
  geometry::Mat6 information = geometry::Mat6::Identity();
  double chi2 = 0;  ///< out: eᵀ · information · e at the solution (outlier loops stand out)
};

/// Diagonal information for independent noise of sigma_translation_m per axis (metres) and
/// sigma_rotation_rad per axis (radians).
geometry::Mat6 InformationFromSigmas(double sigma_translation_m, double sigma_rotation_rad);

struct PoseGraph {
  std::vector<PoseGraphNode> nodes;
  std::vector<PoseGraphEdge> edges;
};

enum class PoseGraphLoss {
  kNone,    ///< plain least squares: every edge trusted
  kHuber,   ///< quadratic up to loss_scale, linear beyond: convex, pulls any drift closed
  kCauchy,  ///< log(1 + s / scale²): a wrong edge's pull vanishes, but so does that of a true
            ///< loop edge whose error is still large (non-convex; use after a first solve)
};

struct PoseGraphOptions {
  int max_iterations = 20;  ///< Levenberg-Marquardt iterations (ORB-SLAM3's essential graph)
  PoseGraphLoss loss = PoseGraphLoss::kHuber;  ///< robust loss on each edge
  /// Scale of the loss on the whitened edge error |L e| (Huber δ, Cauchy a): √χ²(6 dof, 95 %),
  /// so 95 % of correct edges stay in the quadratic part.
  double loss_scale = 3.5485;
  int num_threads = 1;                ///< Ceres threads; 1 keeps results bit-identical run to run
  bool gauge_fix_first = true;        ///< when no node is fixed, fix the one with the smallest id
  double function_tolerance = 1e-10;  ///< Ceres: stop when the cost changes by less (relative)

  void Check() const;
};

struct PoseGraphResult {
  double initial_cost = 0, final_cost = 0;  ///< Ceres costs (½ Σ ρ(|L e|²))
  int iterations = 0;                       ///< solver iterations taken
  bool converged = false;                   ///< a Ceres tolerance was met (not the iteration cap)
  bool usable = false;  ///< the solution was written back; false: nodes are left unchanged
};

/// Optimises the non-fixed nodes in place and fills each edge's chi2. Throws
/// std::invalid_argument for duplicate node ids, edges naming an unknown node or the same node
/// twice, or an information matrix that is not symmetric positive definite. Deterministic with
/// num_threads = 1.
PoseGraphResult OptimizePoseGraph(PoseGraph* graph, const PoseGraphOptions& options = {});

/// The edge's cost function: 6 residuals L e, blocks (T_cam_world_i, T_cam_world_j) stored as
/// in se3_manifold.h. Throws std::invalid_argument when the information is not SPD.
std::unique_ptr<ceres::CostFunction> MakePoseGraphEdgeCost(const PoseGraphEdge& edge);

/// The whitened error L e of one edge at the given poses (for tests and outlier checks).
geometry::Vec6 PoseGraphEdgeError(const PoseGraphEdge& edge, const geometry::SE3& T_world_cam_i,
                                  const geometry::SE3& T_world_cam_j);

}  // namespace dspslam::optim
