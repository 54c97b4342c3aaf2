#include "optim/pose_graph.h"

#include <ceres/loss_function.h>
#include <ceres/problem.h>
#include <ceres/sized_cost_function.h>
#include <ceres/solver.h>

#include <Eigen/Cholesky>
#include <array>
#include <cmath>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>

#include "optim/se3_manifold.h"

namespace dspslam::optim {

using geometry::Mat6;
using geometry::SE3;
using geometry::Vec6;

namespace {

void Require(bool ok, const char* field, const char* what) {
  if (ok) return;
  std::string message = "PoseGraphOptions.";
  message += field;
  message += " ";
  message += what;
  throw std::invalid_argument(message);
}

void Invalid(const std::string& what) {
  std::string message = "OptimizePoseGraph: ";
  message += what;
  throw std::invalid_argument(message);
}

// Lᵀ with L Lᵀ = information, so |Lᵀ e|² = eᵀ information e.
// "edge 3" (built with += : g++ 12 warns falsely on "literal" + std::string).
std::string EdgeName(size_t e) {
  std::string name = "edge ";
  name += std::to_string(e);
  return name;
}

// `edge` names the edge in the error message.
Mat6 SqrtInformation(const Mat6& information, const std::string& edge) {
  const Eigen::LLT<Mat6> llt(information);
  if (llt.info() != Eigen::Success || !(information - information.transpose()).isZero(1e-9)) {
    Invalid(edge + ": information is not symmetric positive definite");
  }
  return llt.matrixL().transpose();
}

using RowMajor67 = Eigen::Matrix<double, 6, kPoseSize, Eigen::RowMajor>;

// Blocks (T_cam_world_i, T_cam_world_j). With E = Z⁻¹ C_i C_j⁻¹ and left perturbations
// C ← Exp(δ) C:
//   Z⁻¹ Exp(δi) C_i C_j⁻¹ = Exp(Ad(Z⁻¹) δi) E,   E Exp(−δj) = Exp(−Ad(E) δj) E,
// so de/dδi = J_l⁻¹(e) Ad(Z⁻¹) and de/dδj = −J_l⁻¹(e) Ad(E). Reported with respect to the 7
// stored numbers through the manifold's MinusJacobian, as object_edge.h explains.
class PoseGraphEdgeCost final : public ceres::SizedCostFunction<6, kPoseSize, kPoseSize> {
 public:
  PoseGraphEdgeCost(const SE3& T_i_j, const Mat6& sqrt_information)
      : Z_inv_(T_i_j.Inverse()), sqrt_information_(sqrt_information) {}

  bool Evaluate(double const* const* x, double* r, double** jacobians) const override {
    const SE3 E = Z_inv_ * ParametersToPose(x[0]) * ParametersToPose(x[1]).Inverse();
    const Vec6 e = E.Log();
    Eigen::Map<Vec6>{r} = sqrt_information_ * e;
    if (jacobians == nullptr) return true;
    const Mat6 W = sqrt_information_ * geometry::LeftJacobianInverseSE3(e);
    const std::array<Mat6, 2> d_e = {W * Z_inv_.Adjoint(), -W * E.Adjoint()};
    for (int b = 0; b < 2; ++b) {
      if (jacobians[b] == nullptr) continue;
      RowMajor67 minus;
      Se3LeftManifold().MinusJacobian(x[b], minus.data());
      Eigen::Map<RowMajor67>{jacobians[b]} = d_e[static_cast<size_t>(b)] * minus;
    }
    return true;
  }

 private:
  SE3 Z_inv_;
  Mat6 sqrt_information_;
};

std::unique_ptr<ceres::LossFunction> MakeLoss(const PoseGraphOptions& options) {
  switch (options.loss) {
    case PoseGraphLoss::kHuber:
      return std::make_unique<ceres::HuberLoss>(options.loss_scale);
    case PoseGraphLoss::kCauchy:
      return std::make_unique<ceres::CauchyLoss>(options.loss_scale);
    case PoseGraphLoss::kNone:
      break;
  }
  return nullptr;
}

// Node index by id; throws for duplicates.
std::map<uint64_t, size_t> IndexNodes(const std::vector<PoseGraphNode>& nodes) {
  std::map<uint64_t, size_t> index;
  for (size_t k = 0; k < nodes.size(); ++k) {
    if (!index.emplace(nodes[k].id, k).second) {
      std::string what = "node id ";
      what += std::to_string(nodes[k].id);
      Invalid(what + " appears twice");
    }
  }
  return index;
}

size_t NodeOf(const std::map<uint64_t, size_t>& index, uint64_t id, size_t edge) {
  const auto it = index.find(id);
  if (it == index.end()) {
    Invalid(EdgeName(edge) + " names unknown node " + std::to_string(id));
  }
  return it->second;
}

}  // namespace

std::unique_ptr<ceres::CostFunction> MakePoseGraphEdgeCost(const PoseGraphEdge& edge) {
  return std::make_unique<PoseGraphEdgeCost>(edge.T_i_j, SqrtInformation(edge.information, "edge"));
}

Mat6 InformationFromSigmas(double sigma_translation_m, double sigma_rotation_rad) {
  if (!(sigma_translation_m > 0) || !(sigma_rotation_rad > 0)) {
    throw std::invalid_argument("InformationFromSigmas: sigmas must be > 0");
  }
  Vec6 diagonal;
  diagonal << Eigen::Vector3d::Constant(1 / (sigma_translation_m * sigma_translation_m)),
      Eigen::Vector3d::Constant(1 / (sigma_rotation_rad * sigma_rotation_rad));
  return diagonal.asDiagonal();
}

void PoseGraphOptions::Check() const {
  Require(max_iterations >= 1, "max_iterations", "must be >= 1");
  Require(loss_scale > 0 && std::isfinite(loss_scale), "loss_scale", "must be finite and > 0");
  Require(num_threads >= 1, "num_threads", "must be >= 1");
  Require(function_tolerance > 0 && function_tolerance < 1, "function_tolerance",
          "must be in (0, 1)");
}

Vec6 PoseGraphEdgeError(const PoseGraphEdge& edge, const SE3& T_world_cam_i,
                        const SE3& T_world_cam_j) {
  const Vec6 e = (edge.T_i_j.Inverse() * T_world_cam_i.Inverse() * T_world_cam_j).Log();
  return SqrtInformation(edge.information, "edge") * e;
}

PoseGraphResult OptimizePoseGraph(PoseGraph* graph, const PoseGraphOptions& options) {
  options.Check();
  const std::map<uint64_t, size_t> index = IndexNodes(graph->nodes);
  const size_t num_edges = graph->edges.size();
  std::vector<std::array<size_t, 2>> ends(num_edges);
  std::vector<std::unique_ptr<ceres::CostFunction>> costs(num_edges);
  for (size_t e = 0; e < num_edges; ++e) {
    const PoseGraphEdge& edge = graph->edges[e];
    ends[e] = {NodeOf(index, edge.id_i, e), NodeOf(index, edge.id_j, e)};
    if (ends[e][0] == ends[e][1]) Invalid(EdgeName(e) + " joins a node to itself");
    costs[e] = std::make_unique<PoseGraphEdgeCost>(edge.T_i_j,
                                                   SqrtInformation(edge.information, EdgeName(e)));
  }

  // Ceres works on T_cam_world (se3_manifold.h); the graph speaks T_world_cam.
  std::vector<std::array<double, kPoseSize>> poses(graph->nodes.size());
  for (size_t k = 0; k < poses.size(); ++k) {
    PoseToParameters(graph->nodes[k].T_world_cam.Inverse(), poses[k].data());
  }

  const std::unique_ptr<ceres::LossFunction> loss = MakeLoss(options);
  Se3LeftManifold manifold;
  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  for (size_t e = 0; e < num_edges; ++e) {
    double* pi = poses[ends[e][0]].data();
    double* pj = poses[ends[e][1]].data();
    for (double* p : {pi, pj}) {
      if (!problem.HasParameterBlock(p)) problem.AddParameterBlock(p, kPoseSize, &manifold);
    }
    problem.AddResidualBlock(costs[e].get(), loss.get(), pi, pj);
  }

  // Gauge: a graph of relative measurements alone can move as a whole.
  bool any_fixed = false;
  for (const PoseGraphNode& n : graph->nodes) any_fixed = any_fixed || n.fixed;
  const size_t gauge = any_fixed || !options.gauge_fix_first || index.empty()
                           ? graph->nodes.size()
                           : index.begin()->second;  // smallest id
  for (size_t k = 0; k < graph->nodes.size(); ++k) {
    double* p = poses[k].data();
    if (problem.HasParameterBlock(p) && (graph->nodes[k].fixed || k == gauge)) {
      problem.SetParameterBlockConstant(p);
    }
  }

  PoseGraphResult result;
  if (problem.NumResidualBlocks() > 0) {
    ceres::Solver::Options solver_options;
    solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    // The graph is a chain plus a few loops: very sparse, hundreds to thousands of nodes.
    solver_options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    solver_options.max_num_iterations = options.max_iterations;
    solver_options.function_tolerance = options.function_tolerance;
    solver_options.num_threads = options.num_threads;
    solver_options.logging_type = ceres::SILENT;
    solver_options.minimizer_progress_to_stdout = false;
    ceres::Solver::Summary summary;
    ceres::Solve(solver_options, &problem, &summary);
    result.initial_cost = summary.initial_cost;
    result.final_cost = summary.final_cost;
    result.iterations = static_cast<int>(summary.iterations.size()) - 1;  // [0] is the start
    result.converged = summary.termination_type == ceres::CONVERGENCE;
    result.usable = summary.IsSolutionUsable();
  } else {
    result.usable = true;  // nothing to move
    result.converged = true;
  }
  if (result.usable) {
    for (size_t k = 0; k < graph->nodes.size(); ++k) {
      // Untouched: nodes without edges, and constant ones (kept bit-identical, no round trip).
      if (!problem.HasParameterBlock(poses[k].data()) || graph->nodes[k].fixed || k == gauge) {
        continue;
      }
      graph->nodes[k].T_world_cam = ParametersToPose(poses[k].data()).Inverse();
    }
  }
  for (size_t e = 0; e < num_edges; ++e) {
    PoseGraphEdge& edge = graph->edges[e];
    edge.chi2 = PoseGraphEdgeError(edge, graph->nodes[ends[e][0]].T_world_cam,
                                   graph->nodes[ends[e][1]].T_world_cam)
                    .squaredNorm();
  }
  return result;
}

}  // namespace dspslam::optim
