#include "optim/pose_graph.h"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <array>
#include <chrono>
#include <stdexcept>

#include "geometry/geometry_test_util.h"
#include "geometry/so3.h"
#include "optim/se3_manifold.h"

namespace dspslam::optim {
namespace {

using geometry::Mat3;
using geometry::Mat6;
using geometry::SE3;
using geometry::Vec3;
using geometry::Vec6;
using geometry::test::Rng;
using geometry::test::Sci;

constexpr int kNodes = 100;
constexpr double kSigmaT = 0.01;   // odometry noise per axis, metres
constexpr double kSigmaR = 0.001;  // and radians

// A 25 m × 25 m square driven once, 1 m steps, turning 90° at each corner: T_world_cam of
// node k. World z up; the camera looks along its heading (z forward, x right, y down).
SE3 SquarePose(int k) {
  const int side = k / 25;
  const double along = k % 25;
  const double yaw = side * M_PI / 2;
  const Vec3 corners[4] = {Vec3(0, 0, 0), Vec3(25, 0, 0), Vec3(25, 25, 0), Vec3(0, 25, 0)};
  const Vec3 heading(std::cos(yaw), std::sin(yaw), 0);
  Mat3 camera_axes;  // columns: camera x, y, z in the world
  camera_axes << heading.cross(Vec3::UnitZ()), -Vec3::UnitZ(), heading;
  return SE3(camera_axes, corners[side] + along * heading);
}

// Z = T_i_j,true · Exp(n), n ~ N(0, diag(σt², σr²)): the noise model the edge documents.
SE3 NoisyRelative(const SE3& T_world_i, const SE3& T_world_j, Rng* rng) {
  Vec6 n;
  n << rng->NormalVec3(kSigmaT), rng->NormalVec3(kSigmaR);
  return T_world_i.Inverse() * T_world_j * SE3::Exp(n);
}

struct Loop {
  std::vector<SE3> truth;  // T_world_cam
  PoseGraph graph;
};

// Odometry edges k → k+1 with noise; initial values chain the measurements with an extra bias
// per step (1 cm and 0.2° of yaw, 0.05° of roll), which drifts by metres around the square.
// Node 0 is fixed at the truth. The loop edges are added by the tests.
Loop MakeDriftingLoop(Rng* rng) {
  Loop loop;
  for (int k = 0; k < kNodes; ++k) loop.truth.push_back(SquarePose(k));
  Vec6 bias;
  bias << 0.01, 0, 0.01, 0, 0.0035, 0.001;
  SE3 T = loop.truth[0];
  for (int k = 0; k < kNodes; ++k) {
    loop.graph.nodes.push_back({static_cast<uint64_t>(k), T, k == 0});
    if (k + 1 == kNodes) break;
    PoseGraphEdge edge;
    edge.id_i = static_cast<uint64_t>(k);
    edge.id_j = static_cast<uint64_t>(k + 1);
    edge.T_i_j = NoisyRelative(loop.truth[k], loop.truth[k + 1], rng);
    edge.information = InformationFromSigmas(kSigmaT, kSigmaR);
    loop.graph.edges.push_back(edge);
    T = T * edge.T_i_j * SE3::Exp(bias);
  }
  return loop;
}

PoseGraphEdge LoopEdge(const Loop& loop, int i, int j, Rng* rng) {
  PoseGraphEdge edge;
  edge.id_i = static_cast<uint64_t>(i);
  edge.id_j = static_cast<uint64_t>(j);
  edge.T_i_j = NoisyRelative(loop.truth[i], loop.truth[j], rng);
  edge.information = InformationFromSigmas(kSigmaT, kSigmaR);
  return edge;
}

struct Rmse {
  double position = 0;  // camera centres, metres
  double rotation = 0;  // radians
};

Rmse TrajectoryError(const Loop& loop) {
  Rmse r;
  for (int k = 0; k < kNodes; ++k) {
    const SE3& T = loop.graph.nodes[static_cast<size_t>(k)].T_world_cam;
    r.position += (T.translation() - loop.truth[k].translation()).squaredNorm();
    r.rotation +=
        std::pow(geometry::RotationAngle(T.rotation() * loop.truth[k].rotation().transpose()), 2);
  }
  return {std::sqrt(r.position / kNodes), std::sqrt(r.rotation / kNodes)};
}

// The noise floor: the RMS error the best estimate from these measurements has, from the
// linearised information at the truth, H = Σ Jᵀ Ω J over the trusted edges (numeric Jacobians of
// e = Log(Z⁻¹ C_i C_j⁻¹) under C ← Exp(δ) C, C = T_cam_world; node 0 fixed), Σ = H⁻¹. A left
// perturbation of C moves the camera centre by −Rᵀρ and turns it by |φ|, so the expected
// squared errors of node k are tr Σ_ρρ,k and tr Σ_φφ,k.
Rmse NoiseFloor(const Loop& loop, const std::vector<PoseGraphEdge>& trusted) {
  const int free = kNodes - 1;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(6 * free, 6 * free);
  auto error = [&](const PoseGraphEdge& e, const SE3& C_i, const SE3& C_j) {
    const SE3 Z = loop.truth[e.id_i].Inverse() * loop.truth[e.id_j];
    return (Z.Inverse() * C_i * C_j.Inverse()).Log();
  };
  for (const PoseGraphEdge& e : trusted) {
    const std::array<int, 2> ends = {static_cast<int>(e.id_i), static_cast<int>(e.id_j)};
    const std::array<SE3, 2> C = {loop.truth[ends[0]].Inverse(), loop.truth[ends[1]].Inverse()};
    Eigen::Matrix<double, 6, 12> J;
    for (int b = 0; b < 2; ++b) {
      for (int k = 0; k < 6; ++k) {
        const Vec6 d = Vec6::Unit(k) * 1e-6;
        std::array<SE3, 2> plus = C, minus = C;
        plus[b] = SE3::Exp(d) * C[b];
        minus[b] = SE3::Exp(-d) * C[b];
        J.col(6 * b + k) = (error(e, plus[0], plus[1]) - error(e, minus[0], minus[1])) / 2e-6;
      }
    }
    const Eigen::Matrix<double, 12, 12> h = J.transpose() * e.information * J;
    for (int a = 0; a < 2; ++a) {
      for (int b = 0; b < 2; ++b) {
        if (ends[a] == 0 || ends[b] == 0) continue;  // fixed
        H.block<6, 6>(6 * (ends[a] - 1), 6 * (ends[b] - 1)) += h.block<6, 6>(6 * a, 6 * b);
      }
    }
  }
  const Eigen::MatrixXd covariance = H.inverse();
  Rmse floor;
  for (int k = 0; k < free; ++k) {
    floor.position += covariance.block<3, 3>(6 * k, 6 * k).trace();
    floor.rotation += covariance.block<3, 3>(6 * k + 3, 6 * k + 3).trace();
  }
  return {std::sqrt(floor.position / kNodes), std::sqrt(floor.rotation / kNodes)};
}

using RowMajor67 = Eigen::Matrix<double, 6, kPoseSize, Eigen::RowMajor>;
using RowMajor76 = Eigen::Matrix<double, kPoseSize, 6, Eigen::RowMajor>;

// The analytic Jacobians taken to the tangent space through the manifold, against central
// differences along Plus(x, δ) (what Ceres' steps see), at a large residual (≈ 0.5 m, 20°) where
// J_l⁻¹(e) matters, with a full (non-diagonal) information matrix.
TEST(PoseGraph, EdgeJacobiansMatchCentralDifferencesOnTheManifold) {
  Rng rng(3);
  PoseGraphEdge edge;
  const SE3 T_world_i = rng.Pose(3.0), T_world_j = rng.Pose(3.0);
  edge.T_i_j = T_world_i.Inverse() * rng.Pose(0.3) * T_world_j;
  const Mat6 A = Mat6::Random();
  edge.information = A * A.transpose() + Mat6::Identity();
  const std::unique_ptr<ceres::CostFunction> cost = MakePoseGraphEdgeCost(edge);
  std::array<std::array<double, kPoseSize>, 2> x;
  PoseToParameters(T_world_i.Inverse(), x[0].data());
  PoseToParameters(T_world_j.Inverse(), x[1].data());
  const double* params[2] = {x[0].data(), x[1].data()};
  Vec6 r;
  RowMajor67 J[2];
  double* jac[2] = {J[0].data(), J[1].data()};
  ASSERT_TRUE(cost->Evaluate(params, r.data(), jac));
  EXPECT_LT((r - PoseGraphEdgeError(edge, T_world_i, T_world_j)).norm(), 1e-12);
  EXPECT_GT(r.norm(), 1.0);
  const Se3LeftManifold manifold;
  double worst = 0;
  for (int b = 0; b < 2; ++b) {
    RowMajor76 plus_jacobian;
    manifold.PlusJacobian(params[b], plus_jacobian.data());
    const Mat6 analytic = J[b] * plus_jacobian;
    for (int k = 0; k < 6; ++k) {
      const double h = 1e-6;
      std::array<std::array<double, kPoseSize>, 2> xp = x, xm = x;
      Vec6 d = Vec6::Unit(k) * h;
      manifold.Plus(params[b], d.data(), xp[static_cast<size_t>(b)].data());
      d = -d;
      manifold.Plus(params[b], d.data(), xm[static_cast<size_t>(b)].data());
      Vec6 rp, rm;
      const double* pp[2] = {xp[0].data(), xp[1].data()};
      const double* pm[2] = {xm[0].data(), xm[1].data()};
      ASSERT_TRUE(cost->Evaluate(pp, rp.data(), nullptr));
      ASSERT_TRUE(cost->Evaluate(pm, rm.data(), nullptr));
      const Vec6 numeric = (rp - rm) / (2 * h);
      worst = std::max(worst, (analytic.col(k) - numeric).norm() / (1 + numeric.norm()));
    }
  }
  RecordProperty("worst_jacobian_error", Sci(worst));
  EXPECT_LT(worst, 1e-6);
}

TEST(PoseGraph, TwoNodesConvergeToTheMeasurementInFewSteps) {
  // A 2-node graph whose one free node must land on Z exactly from ~0.5 m and ~20° away is
  // solved in a few Gauss-Newton steps only with correct Jacobians.
  Rng rng(1);
  PoseGraph graph;
  const SE3 T_world_a = rng.Pose(3.0), T_world_b = rng.Pose(3.0);
  graph.nodes = {{7, T_world_a, true}, {9, T_world_b, false}};
  PoseGraphEdge edge;
  edge.id_i = 7;
  edge.id_j = 9;
  edge.T_i_j = T_world_a.Inverse() * geometry::test::Rng(2).Pose(0.3) * T_world_b;
  Mat6 A = Mat6::Random();
  edge.information = A * A.transpose() + Mat6::Identity();  // full, not diagonal
  graph.edges = {edge};
  PoseGraphOptions options;
  options.loss = PoseGraphLoss::kNone;
  const PoseGraphResult r = OptimizePoseGraph(&graph, options);
  EXPECT_TRUE(r.usable);
  EXPECT_LE(r.iterations, 6);
  EXPECT_LT(graph.edges[0].chi2, 1e-20);
  const SE3 expected = T_world_a * edge.T_i_j;
  EXPECT_LT((graph.nodes[1].T_world_cam.Matrix() - expected.Matrix()).norm(), 1e-9);
  EXPECT_EQ((graph.nodes[0].T_world_cam.Matrix() - T_world_a.Matrix()).norm(), 0.0);
}

// The loop: drift of metres, one loop edge 99 → 0. After optimisation the trajectory must be
// within 3× the noise floor of the measurements (position and rotation) and far below the drift.
TEST(PoseGraph, OneLoopEdgeRemovesTheDriftDownToTheNoiseFloor) {
  Rng rng(42);
  Loop loop = MakeDriftingLoop(&rng);
  loop.graph.edges.push_back(LoopEdge(loop, kNodes - 1, 0, &rng));
  const Rmse before = TrajectoryError(loop);
  const Rmse floor = NoiseFloor(loop, loop.graph.edges);
  const auto start = std::chrono::steady_clock::now();
  const PoseGraphResult r = OptimizePoseGraph(&loop.graph);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  const Rmse after = TrajectoryError(loop);
  RecordProperty("rmse_position_before_m", Sci(before.position));
  RecordProperty("rmse_position_after_m", Sci(after.position));
  RecordProperty("noise_floor_position_m", Sci(floor.position));
  RecordProperty("rmse_rotation_before_rad", Sci(before.rotation));
  RecordProperty("rmse_rotation_after_rad", Sci(after.rotation));
  RecordProperty("noise_floor_rotation_rad", Sci(floor.rotation));
  RecordProperty("iterations", std::to_string(r.iterations));
  RecordProperty("runtime_ms", Sci(ms));
  ASSERT_TRUE(r.usable);
  EXPECT_TRUE(r.converged);
  EXPECT_GT(before.position, 1.0);  // the drift is real
  EXPECT_LT(after.position, 3 * floor.position);
  EXPECT_LT(after.rotation, 3 * floor.rotation);
  EXPECT_LT(after.position, before.position / 20);
  EXPECT_EQ(loop.graph.nodes[0].T_world_cam.Matrix(), loop.truth[0].Matrix());  // fixed
  // Every edge ends consistent with its noise: χ²(6) of a correct edge rarely exceeds 22.5.
  for (const PoseGraphEdge& e : loop.graph.edges) EXPECT_LT(e.chi2, 22.5);
}

// Several consistent loop edges and one wrong one (says node 75 sits 3 m and 20° off from where
// node 25 sees it). With a robust loss the wrong edge cannot distort the graph: within 3× the
// noise floor of the correct edges, and its χ² stands out. Without a robust loss it does distort
// it (the test would notice a loss that does nothing).
TEST(PoseGraph, RobustLossSurvivesAWrongLoopEdge) {
  Rng rng(43);
  Loop loop = MakeDriftingLoop(&rng);
  for (const auto& [i, j] : std::vector<std::pair<int, int>>{{99, 0}, {98, 1}, {97, 2}, {96, 0}}) {
    loop.graph.edges.push_back(LoopEdge(loop, i, j, &rng));
  }
  const Rmse floor = NoiseFloor(loop, loop.graph.edges);
  PoseGraphEdge wrong = LoopEdge(loop, 25, 75, &rng);
  wrong.T_i_j = wrong.T_i_j * SE3::Exp((Vec6() << 2.0, 0.5, 2.0, 0.1, 0.3, 0.1).finished());
  loop.graph.edges.push_back(wrong);
  const size_t wrong_index = loop.graph.edges.size() - 1;
  const Loop start = loop;

  for (const PoseGraphLoss loss : {PoseGraphLoss::kHuber, PoseGraphLoss::kNone}) {
    Loop l = start;
    PoseGraphOptions options;
    options.loss = loss;
    const PoseGraphResult r = OptimizePoseGraph(&l.graph, options);
    ASSERT_TRUE(r.usable);
    const Rmse after = TrajectoryError(l);
    const std::string name = loss == PoseGraphLoss::kHuber ? "huber" : "none";
    RecordProperty(name + "_rmse_position_m", Sci(after.position));
    RecordProperty(name + "_rmse_rotation_rad", Sci(after.rotation));
    RecordProperty(name + "_wrong_edge_chi2", Sci(l.graph.edges[wrong_index].chi2));
    if (loss == PoseGraphLoss::kNone) {
      EXPECT_GT(after.position, 10 * floor.position);
      continue;
    }
    EXPECT_LT(after.position, 3 * floor.position);
    EXPECT_LT(after.rotation, 3 * floor.rotation);
    EXPECT_GT(l.graph.edges[wrong_index].chi2, 1e4);
    for (size_t e = 0; e < wrong_index; ++e) EXPECT_LT(l.graph.edges[e].chi2, 22.5) << e;
  }
  RecordProperty("noise_floor_position_m", Sci(floor.position));
  RecordProperty("noise_floor_rotation_rad", Sci(floor.rotation));
}

TEST(PoseGraph, GaugeIsTheSmallestIdWhenNothingIsFixed) {
  Rng rng(44);
  Loop loop = MakeDriftingLoop(&rng);
  loop.graph.edges.push_back(LoopEdge(loop, kNodes - 1, 0, &rng));
  loop.graph.nodes[0].fixed = false;
  std::swap(loop.graph.nodes[0], loop.graph.nodes[50]);  // order does not matter, ids do
  const SE3 node0 = loop.graph.nodes[50].T_world_cam;
  PoseGraph again = loop.graph;
  ASSERT_TRUE(OptimizePoseGraph(&loop.graph).usable);
  EXPECT_EQ(loop.graph.nodes[50].T_world_cam.Matrix(), node0.Matrix());
  EXPECT_NE(loop.graph.nodes[0].T_world_cam.Matrix(), again.nodes[0].T_world_cam.Matrix());
  // Deterministic: the same graph gives bit-identical poses.
  ASSERT_TRUE(OptimizePoseGraph(&again).usable);
  for (size_t k = 0; k < again.nodes.size(); ++k) {
    EXPECT_EQ(again.nodes[k].T_world_cam.Matrix(), loop.graph.nodes[k].T_world_cam.Matrix());
  }
}

TEST(PoseGraph, BadInputThrows) {
  PoseGraph graph;
  graph.nodes = {{1, SE3(), true}, {2, SE3(), false}};
  PoseGraphEdge edge;
  edge.id_i = 1;
  edge.id_j = 3;
  graph.edges = {edge};
  EXPECT_THROW(OptimizePoseGraph(&graph), std::invalid_argument);  // unknown node
  graph.edges[0].id_j = 1;
  EXPECT_THROW(OptimizePoseGraph(&graph), std::invalid_argument);  // self edge
  graph.edges[0].id_j = 2;
  graph.edges[0].information(0, 0) = -1;
  EXPECT_THROW(OptimizePoseGraph(&graph), std::invalid_argument);  // not positive definite
  graph.edges[0].information = Mat6::Identity();
  graph.nodes.push_back({2, SE3(), false});
  EXPECT_THROW(OptimizePoseGraph(&graph), std::invalid_argument);  // duplicate id
  EXPECT_THROW(InformationFromSigmas(0, 1), std::invalid_argument);
  PoseGraphOptions o;
  EXPECT_NO_THROW(o.Check());
  o.loss_scale = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.num_threads = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.max_iterations = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::optim
