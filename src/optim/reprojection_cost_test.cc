#include "optim/reprojection_cost.h"

#include <gtest/gtest.h>

#include <memory>
#include <stdexcept>
#include <string>

#include "camera/camera_test_util.h"
#include "optim/optim_test_util.h"
#include "optim/se3_manifold.h"

namespace dspslam::optim {
namespace {

using geometry::SE3;
using geometry::Vec3;
using geometry::Vec6;
using test::kDeg;
using test::Rng;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

std::unique_ptr<camera::CameraModel> Camera(const std::string& name) {
  if (name == "pinhole") return camera::MakeCamera(camera::test::DistortedPinholeOptions());
  return camera::MakeCamera(camera::test::FisheyeOptions());
}

// Residuals of a cost at (pose, point), through Ceres' Evaluate.
Eigen::VectorXd Residuals(const ceres::CostFunction& cost, const double* pose,
                          const double* point) {
  Eigen::VectorXd r(cost.num_residuals());
  const double* params[2] = {pose, point};
  EXPECT_TRUE(cost.Evaluate(params, r.data(), nullptr));
  return r;
}

struct JacobianCase {
  std::string camera;
  bool depth;
};

class ReprojectionJacobianTest : public ::testing::TestWithParam<JacobianCase> {};

// The analytic Jacobians, taken through the manifold (J_ambient · PlusJacobian), against central
// differences of r(Plus(x, δ)) and r(p + δ).
TEST_P(ReprojectionJacobianTest, MatchesCentralDifferencesThroughThePlus) {
  const auto camera = Camera(GetParam().camera);
  const Se3LeftManifold manifold;
  Rng rng(7);
  double worst_pose = 0, worst_point = 0;
  for (int trial = 0; trial < 50; ++trial) {
    const SE3 T = test::Perturb(SE3(), 5.0, 60 * kDeg, &rng);
    const Vec3 p_cam = test::RandomPointInView(*camera, 1.0, 30.0, 80 * kDeg, &rng);
    const Vec3 p_world = T.Inverse() * p_cam;
    ReprojectionMeasurement m;
    m.uv = *camera->Project(p_cam) + Eigen::Vector2d(rng.Normal(3), rng.Normal(3));
    m.sigma_px = 1.3;
    if (GetParam().depth) {
      m.depth = p_cam.z() + 0.1;
      m.sigma_depth = 0.04;
    }
    const int nr = m.num_residuals();
    const auto cost = MakeReprojectionCost(camera.get(), m);
    const auto pose_only = MakePoseOnlyReprojectionCost(camera.get(), m, p_world);
    ASSERT_EQ(cost->num_residuals(), nr);

    double x[kPoseSize];
    PoseToParameters(T, x);
    RowMat J_pose(nr, kPoseSize), J_point(nr, 3), J_pose_only(nr, kPoseSize);
    Eigen::VectorXd r(nr), r_pose_only(nr);
    {
      const double* params[2] = {x, p_world.data()};
      double* jacobians[2] = {J_pose.data(), J_point.data()};
      ASSERT_TRUE(cost->Evaluate(params, r.data(), jacobians));
      double* jacobians_pose_only[1] = {J_pose_only.data()};
      ASSERT_TRUE(pose_only->Evaluate(params, r_pose_only.data(), jacobians_pose_only));
      if (GetParam().depth) {
        // Bundle adjustment's depth block is the third row of this cost, padded with a zero row.
        const DepthCost depth(m);
        double r_depth[2];
        RowMat J_depth_pose(2, kPoseSize), J_depth_point(2, 3);
        double* jacobians_depth[2] = {J_depth_pose.data(), J_depth_point.data()};
        ASSERT_TRUE(depth.Evaluate(params, r_depth, jacobians_depth));
        EXPECT_NEAR(r_depth[0], r[2], 1e-12);
        EXPECT_EQ(r_depth[1], 0.0);
        EXPECT_LT((J_depth_pose.row(0) - J_pose.row(2)).norm(), 1e-12 * J_pose.row(2).norm());
        EXPECT_LT((J_depth_point.row(0) - J_point.row(2)).norm(), 1e-12 * J_point.row(2).norm());
        EXPECT_EQ(J_depth_pose.row(1).norm() + J_depth_point.row(1).norm(), 0.0);
      }
    }
    EXPECT_LT((r - r_pose_only).norm(), 1e-12);
    EXPECT_LT((J_pose - J_pose_only).norm(), 1e-12 * J_pose.norm());
    // Residuals are the whitened measurement errors.
    EXPECT_NEAR(r[0], (camera->Project(p_cam)->x() - m.uv.x()) / m.sigma_px, 1e-9);
    if (GetParam().depth) {
      EXPECT_NEAR(r[2], -0.1 / 0.04, 1e-9);
    }

    RowMat plus_jacobian(kPoseSize, kPoseTangentSize);
    ASSERT_TRUE(manifold.PlusJacobian(x, plus_jacobian.data()));
    const RowMat J_tangent = J_pose * plus_jacobian;

    RowMat N_pose(nr, kPoseTangentSize), N_point(nr, 3);
    const double h = 1e-6;
    for (int k = 0; k < kPoseTangentSize; ++k) {
      Vec6 d = Vec6::Zero();
      d[k] = h;
      double xp[kPoseSize], xm[kPoseSize];
      manifold.Plus(x, d.data(), xp);
      d[k] = -h;
      manifold.Plus(x, d.data(), xm);
      N_pose.col(k) =
          (Residuals(*cost, xp, p_world.data()) - Residuals(*cost, xm, p_world.data())) / (2 * h);
    }
    const double hp = 1e-6 * p_world.norm();
    for (int k = 0; k < 3; ++k) {
      Vec3 pp = p_world, pm = p_world;
      pp[k] += hp;
      pm[k] -= hp;
      N_point.col(k) = (Residuals(*cost, x, pp.data()) - Residuals(*cost, x, pm.data())) / (2 * hp);
    }
    worst_pose = std::max(worst_pose, (J_tangent - N_pose).norm() / N_pose.norm());
    worst_point = std::max(worst_point, (J_point - N_point).norm() / N_point.norm());
  }
  camera::test::RecordFigure("worst_pose_rel_error", worst_pose);
  camera::test::RecordFigure("worst_point_rel_error", worst_point);
  EXPECT_LT(worst_pose, 1e-6);
  EXPECT_LT(worst_point, 1e-6);
}

INSTANTIATE_TEST_SUITE_P(
    Cameras, ReprojectionJacobianTest,
    ::testing::Values(JacobianCase{"pinhole", false}, JacobianCase{"pinhole", true},
                      JacobianCase{"fisheye", false}, JacobianCase{"fisheye", true}),
    [](const auto& info) { return info.param.camera + (info.param.depth ? "_depth" : "_2d"); });

TEST(Se3LeftManifold, PlusIsLeftExpAndMinusInvertsIt) {
  const Se3LeftManifold manifold;
  Rng rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const SE3 T = test::Perturb(SE3(), 3.0, 2.0, &rng);
    Vec6 delta;
    for (int k = 0; k < 6; ++k) delta[k] = rng.Uniform(-0.5, 0.5);
    double x[kPoseSize], y[kPoseSize];
    PoseToParameters(T, x);
    ASSERT_TRUE(manifold.Plus(x, delta.data(), y));
    const SE3 expected = SE3::Exp(delta) * T;
    EXPECT_LT((ParametersToPose(y).Matrix() - expected.Matrix()).norm(), 1e-12);
    EXPECT_NEAR(Eigen::Map<const geometry::Quat>(y).norm(), 1.0, 1e-14);
    Vec6 back;
    ASSERT_TRUE(manifold.Minus(y, x, back.data()));
    EXPECT_LT((back - delta).norm(), 1e-10);

    RowMat plus(kPoseSize, kPoseTangentSize), minus(kPoseTangentSize, kPoseSize);
    ASSERT_TRUE(manifold.PlusJacobian(x, plus.data()));
    ASSERT_TRUE(manifold.MinusJacobian(x, minus.data()));
    EXPECT_LT((minus * plus - Eigen::Matrix<double, 6, 6>::Identity()).norm(), 1e-12);
    // PlusJacobian against central differences of Plus.
    const double h = 1e-6;
    for (int k = 0; k < 6; ++k) {
      Vec6 d = Vec6::Zero();
      d[k] = h;
      double xp[kPoseSize], xm[kPoseSize];
      manifold.Plus(x, d.data(), xp);
      d[k] = -h;
      manifold.Plus(x, d.data(), xm);
      for (int i = 0; i < kPoseSize; ++i) {
        EXPECT_NEAR(plus(i, k), (xp[i] - xm[i]) / (2 * h), 1e-8) << "row " << i << " col " << k;
      }
    }
  }
}

TEST(ReprojectionCost, FailsBehindTheCamera) {
  const auto camera = Camera("pinhole");
  ReprojectionMeasurement m;
  m.uv = {600, 170};
  const Vec3 behind(0.1, 0.2, -5.0);
  double x[kPoseSize];
  PoseToParameters(SE3(), x);
  double r[2], J[2 * kPoseSize];
  double* jacobians[1] = {J};
  const double* params[1] = {x};
  const auto cost = MakePoseOnlyReprojectionCost(camera.get(), m, behind);
  EXPECT_FALSE(cost->Evaluate(params, r, jacobians));
  EXPECT_FALSE(ReprojectionChi2(*camera, m, SE3(), behind).has_value());
  const auto ba_cost = MakeReprojectionCost(camera.get(), m);
  const double* ba_params[2] = {x, behind.data()};
  EXPECT_FALSE(ba_cost->Evaluate(ba_params, r, nullptr));
  const Vec3 front(0.1, 0.2, 5.0);
  const double* front_params[2] = {x, front.data()};
  EXPECT_TRUE(ba_cost->Evaluate(front_params, r, nullptr));
}

TEST(ReprojectionCost, RejectsInconsistentMeasurements) {
  const auto camera = Camera("pinhole");
  ReprojectionMeasurement m;
  m.depth = 3.0;
  EXPECT_THROW(ReprojectionCost<2>(camera.get(), m), std::invalid_argument);
  m.depth = 0;
  EXPECT_THROW(ReprojectionCost<3>(camera.get(), m), std::invalid_argument);
  m.sigma_px = 0;
  EXPECT_THROW(ReprojectionCost<2>(camera.get(), m), std::invalid_argument);
  m.sigma_px = 1;
  m.depth = 2;
  m.sigma_depth = -1;
  EXPECT_THROW(MakeReprojectionCost(camera.get(), m), std::invalid_argument);
  m.sigma_depth = 0.1;
  m.depth = 0;
  EXPECT_THROW(DepthCost{m}, std::invalid_argument);  // no depth to fit
}

TEST(ReprojectionCost, Chi2IsTheSquaredWhitenedError) {
  const auto camera = Camera("fisheye");
  const Vec3 p(1.0, -0.5, 4.0);
  ReprojectionMeasurement m;
  m.uv = *camera->Project(p) + Eigen::Vector2d(3.0, -4.0);
  m.sigma_px = 2.0;
  EXPECT_NEAR(*ReprojectionChi2(*camera, m, SE3(), p), 25.0 / 4.0, 1e-9);
  m.depth = 4.3;
  m.sigma_depth = 0.1;
  EXPECT_NEAR(*ReprojectionChi2(*camera, m, SE3(), p), 25.0 / 4.0 + 9.0, 1e-9);
}

}  // namespace
}  // namespace dspslam::optim
