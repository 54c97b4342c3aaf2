#include "optim/object_edge.h"

#include <gtest/gtest.h>

#include <array>

#include "optim/se3_manifold.h"

namespace dspslam::optim {
namespace {

using geometry::SE3;
using geometry::Vec6;
using RowMajor67 = Eigen::Matrix<double, 6, kPoseSize, Eigen::RowMajor>;
using RowMajor76 = Eigen::Matrix<double, kPoseSize, 6, Eigen::RowMajor>;

// The analytic Jacobians, taken to the tangent space through the manifold, against central
// differences of the residual along Plus(x, δ) — what Ceres' steps see — at a residual that is
// not small (the measurement is off by ~0.5 m and ~17°), where J_l⁻¹(e) matters.
TEST(ObjectEdge, AnalyticJacobiansMatchCentralDifferencesOnTheManifold) {
  const SE3 T_cw = SE3::Exp((Vec6() << 1.0, -0.5, 2.0, 0.1, -0.3, 0.2).finished());
  const SE3 T_wo = SE3::Exp((Vec6() << 5.0, 1.0, 12.0, 0.0, 0.0, 1.2).finished());
  const SE3 Z = SE3::Exp((Vec6() << 0.3, -0.2, 0.4, 0.1, 0.2, -0.15).finished()) * T_cw * T_wo;
  const double s = 3.0;
  std::array<double, kPoseSize> cam, obj;
  PoseToParameters(T_cw, cam.data());
  PoseToParameters(T_wo, obj.data());
  const std::unique_ptr<ceres::CostFunction> cost = MakeObjectEdgeCost(Z, s);
  const double* params[2] = {cam.data(), obj.data()};
  double r[6];
  RowMajor67 J[2];
  double* jac[2] = {J[0].data(), J[1].data()};
  ASSERT_TRUE(cost->Evaluate(params, r, jac));
  double r_ref[6];
  ObjectEdgeResidual(Z, s, cam.data(), obj.data(), r_ref);
  for (int i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(r[i], r_ref[i]);
  EXPECT_GT(Eigen::Map<const Vec6>(r).norm(), 0.5 * s);  // a large residual, as intended

  const Se3LeftManifold manifold;
  for (int b = 0; b < 2; ++b) {
    RowMajor76 plus;
    manifold.PlusJacobian(params[b], plus.data());
    const Eigen::Matrix<double, 6, 6> analytic = J[b] * plus;
    for (int k = 0; k < 6; ++k) {
      const double h = 1e-6;
      std::array<double, kPoseSize> xp, xm;
      Vec6 d = Vec6::Zero();
      d[k] = h;
      manifold.Plus(params[b], d.data(), xp.data());
      d[k] = -h;
      manifold.Plus(params[b], d.data(), xm.data());
      double rp[6], rm[6];
      ObjectEdgeResidual(Z, s, b == 0 ? xp.data() : cam.data(), b == 1 ? xp.data() : obj.data(),
                         rp);
      ObjectEdgeResidual(Z, s, b == 0 ? xm.data() : cam.data(), b == 1 ? xm.data() : obj.data(),
                         rm);
      for (int i = 0; i < 6; ++i) {
        EXPECT_NEAR(analytic(i, k), (rp[i] - rm[i]) / (2 * h), 1e-6)
            << "block " << b << " row " << i << " column " << k;
      }
    }
  }
}

}  // namespace
}  // namespace dspslam::optim
