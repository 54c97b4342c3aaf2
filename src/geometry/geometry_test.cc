#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "geometry/se3.h"
#include "geometry/sim3.h"
#include "geometry/so3.h"
#include "geometry/umeyama.h"

namespace dspslam::geometry {
namespace {

class GeometryTest : public ::testing::Test {
 protected:
  Vec3 RandomVec3(double scale) {
    std::normal_distribution<double> n(0.0, scale);
    return Vec3(n(rng_), n(rng_), n(rng_));
  }
  // Rotation vectors over the whole range, including tiny and near-pi angles.
  Vec3 RandomRotationVector(int i) {
    const double angles[] = {0.0, 1e-9, 1e-6, 1e-4, 1e-2, 0.3, 1.0, 2.5, M_PI - 1e-4};
    const double a = angles[i % 9];
    return RandomVec3(1.0).normalized() * a;
  }
  std::mt19937 rng_{42};
};

TEST_F(GeometryTest, So3ExpLogRoundTrip) {
  for (int i = 0; i < 90; ++i) {
    const Vec3 w = RandomRotationVector(i);
    const Mat3 R = ExpSO3(w);
    EXPECT_NEAR((R.transpose() * R - Mat3::Identity()).norm(), 0.0, 1e-12);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
    EXPECT_LT((LogSO3(R) - w).norm(), 1e-9) << "angle " << w.norm();
    EXPECT_NEAR(RotationAngle(R), w.norm(), 1e-9);
  }
}

TEST_F(GeometryTest, So3JacobiansMatchNumeric) {
  // Exp(w + dw) = Exp(Jl dw) Exp(w)  and  = Exp(w) Exp(Jr dw).
  const double h = 1e-6;
  for (int i = 0; i < 36; ++i) {
    const Vec3 w = RandomRotationVector(i);
    if (w.norm() > 3.0) continue;  // the log wraps near pi; Jacobians are for the interior
    Mat3 Jl_num, Jr_num;
    for (int k = 0; k < 3; ++k) {
      const Vec3 dw = Vec3::Unit(k) * h;
      Jl_num.col(k) = (LogSO3(ExpSO3(w + dw) * ExpSO3(w).transpose()) -
                       LogSO3(ExpSO3(w - dw) * ExpSO3(w).transpose())) /
                      (2 * h);
      Jr_num.col(k) = (LogSO3(ExpSO3(w).transpose() * ExpSO3(w + dw)) -
                       LogSO3(ExpSO3(w).transpose() * ExpSO3(w - dw))) /
                      (2 * h);
    }
    EXPECT_LT((LeftJacobianSO3(w) - Jl_num).norm(), 1e-7) << w.norm();
    EXPECT_LT((RightJacobianSO3(w) - Jr_num).norm(), 1e-7) << w.norm();
    EXPECT_LT((LeftJacobianInverseSO3(w) * LeftJacobianSO3(w) - Mat3::Identity()).norm(), 1e-9);
    EXPECT_LT((RightJacobianInverseSO3(w) * RightJacobianSO3(w) - Mat3::Identity()).norm(), 1e-9);
  }
}

TEST_F(GeometryTest, Se3RoundTripsAndComposition) {
  for (int i = 0; i < 45; ++i) {
    Vec6 xi;
    xi << RandomVec3(5.0), RandomRotationVector(i);
    const SE3 T = SE3::Exp(xi);
    EXPECT_LT((T.Log() - xi).norm(), 1e-8);
    const SE3 I = T * T.Inverse();
    EXPECT_LT((I.Matrix() - Mat4::Identity()).norm(), 1e-12);
    const SE3 U = SE3::Exp(Vec6::Random());
    EXPECT_LT(((T * U).Matrix() - T.Matrix() * U.Matrix()).norm(), 1e-12);
    const Vec3 p = RandomVec3(3.0);
    EXPECT_LT((T * p - (T.Matrix() * p.homogeneous()).head<3>()).norm(), 1e-12);
    EXPECT_LT((SE3::FromMatrix(T.Matrix()).Matrix() - T.Matrix()).norm(), 1e-12);
    EXPECT_LT((SE3(T.quaternion(), T.translation()).Matrix() - T.Matrix()).norm(), 1e-12);
  }
}

TEST_F(GeometryTest, Se3AdjointConjugatesTangentVectors) {
  for (int i = 0; i < 20; ++i) {
    const SE3 T = SE3::Exp((Vec6() << RandomVec3(2.0), RandomRotationVector(i)).finished());
    const Vec6 xi = 0.5 * Vec6::Random();
    const SE3 lhs = T * SE3::Exp(xi) * T.Inverse();
    const SE3 rhs = SE3::Exp(T.Adjoint() * xi);
    EXPECT_LT((lhs.Matrix() - rhs.Matrix()).norm(), 1e-10);
  }
}

TEST_F(GeometryTest, Se3LeftJacobianMatchesNumeric) {
  const double h = 1e-6;
  for (int i = 0; i < 36; ++i) {
    Vec6 xi;
    xi << RandomVec3(2.0), RandomRotationVector(i);
    if (xi.tail<3>().norm() > 3.0) continue;
    Mat6 J_num;
    for (int k = 0; k < 6; ++k) {
      const Vec6 d = Vec6::Unit(k) * h;
      const SE3 T_inv = SE3::Exp(xi).Inverse();
      J_num.col(k) =
          ((SE3::Exp(xi + d) * T_inv).Log() - (SE3::Exp(xi - d) * T_inv).Log()) / (2 * h);
    }
    const Mat6 J = LeftJacobianSE3(xi);
    EXPECT_LT((J - J_num).norm() / J.norm(), 1e-7) << "angle " << xi.tail<3>().norm();
    EXPECT_LT((LeftJacobianInverseSE3(xi) * J - Mat6::Identity()).norm(), 1e-9);
  }
}

TEST_F(GeometryTest, ActionJacobiansMatchNumeric) {
  const double h = 1e-6;
  const SE3 T = SE3::Exp((Vec6() << 1, -2, 3, 0.3, -0.2, 0.5).finished());
  const Sim3 S(T.rotation(), T.translation(), 1.7);
  const Vec3 p(0.4, -1.1, 2.3);
  Mat36 Jt_num;
  Mat37 Js_num;
  for (int k = 0; k < 7; ++k) {
    const Vec7 d = Vec7::Unit(k) * h;
    if (k < 6) {
      Jt_num.col(k) = (SE3::Exp(d.head<6>()) * T * p - SE3::Exp(-d.head<6>()) * T * p) / (2 * h);
    }
    Js_num.col(k) = (Sim3::Exp(d) * S * p - Sim3::Exp(-d) * S * p) / (2 * h);
  }
  EXPECT_LT((T.ActionJacobian(p) - Jt_num).norm(), 1e-8);
  EXPECT_LT((S.ActionJacobian(p) - Js_num).norm(), 1e-8);
}

TEST_F(GeometryTest, Sim3RoundTripsAcrossScalesAndAngles) {
  const double sigmas[] = {0.0, 1e-8, 1e-4, 0.05, -0.7, 1.5, -3.0};
  for (int i = 0; i < 63; ++i) {
    Vec7 xi;
    xi << RandomVec3(3.0), RandomRotationVector(i), sigmas[i % 7];
    const Sim3 S = Sim3::Exp(xi);
    EXPECT_NEAR(S.scale(), std::exp(xi(6)), 1e-12);
    EXPECT_LT((S.Log() - xi).norm(), 1e-8)
        << "angle " << xi.segment<3>(3).norm() << " sigma " << xi(6);
    EXPECT_LT(((S * S.Inverse()).Matrix() - Mat4::Identity()).norm(), 1e-10);
    const Sim3 U = Sim3::Exp(0.3 * Vec7::Random());
    EXPECT_LT(((S * U).Matrix() - S.Matrix() * U.Matrix()).norm(), 1e-10);
  }
}

TEST_F(GeometryTest, Sim3ExpMatchesNumericIntegralOfTheGenerator) {
  // Independent check of the closed form: exp of the 4x4 generator by scaling and squaring.
  for (int i = 0; i < 20; ++i) {
    Vec7 xi;
    xi << RandomVec3(2.0), RandomRotationVector(i), 0.4 * (i % 5 - 2);
    Mat4 G = Mat4::Zero();
    G.topLeftCorner<3, 3>() = Hat(xi.segment<3>(3)) + xi(6) * Mat3::Identity();
    G.topRightCorner<3, 1>() = xi.head<3>();
    Mat4 E = Mat4::Identity(), term = Mat4::Identity();
    const Mat4 Gs = G / 1024.0;
    for (int n = 1; n < 20; ++n) {
      term = term * Gs / n;
      E += term;
    }
    for (int k = 0; k < 10; ++k) E = E * E;
    EXPECT_LT((Sim3::Exp(xi).Matrix() - E).norm(), 1e-9);
  }
}

TEST_F(GeometryTest, Sim3AdjointConjugatesTangentVectors) {
  for (int i = 0; i < 20; ++i) {
    Vec7 xi_s;
    xi_s << RandomVec3(2.0), RandomRotationVector(i), 0.3;
    const Sim3 S = Sim3::Exp(xi_s);
    const Vec7 xi = 0.4 * Vec7::Random();
    const Sim3 lhs = S * Sim3::Exp(xi) * S.Inverse();
    const Sim3 rhs = Sim3::Exp(S.Adjoint() * xi);
    EXPECT_LT((lhs.Matrix() - rhs.Matrix()).norm(), 1e-9);
  }
}

TEST_F(GeometryTest, UmeyamaRecoversKnownTransforms) {
  const int n = 200;
  Eigen::Matrix3Xd src(3, n);
  for (int i = 0; i < n; ++i) src.col(i) = RandomVec3(10.0);
  const Sim3 truth(ExpSO3(Vec3(0.3, -1.2, 2.0)), Vec3(5, -3, 1), 2.5);
  Eigen::Matrix3Xd dst(3, n);
  for (int i = 0; i < n; ++i) dst.col(i) = truth * src.col(i);

  const auto sim = Umeyama(src, dst, /*with_scale=*/true);
  ASSERT_TRUE(sim);
  EXPECT_NEAR(sim->scale(), 2.5, 1e-10);
  EXPECT_LT((sim->Matrix() - truth.Matrix()).norm(), 1e-9);

  const Sim3 rigid(truth.rotation(), truth.translation(), 1.0);
  for (int i = 0; i < n; ++i) dst.col(i) = rigid * src.col(i);
  const auto se3 = Umeyama(src, dst, /*with_scale=*/false);
  ASSERT_TRUE(se3);
  EXPECT_DOUBLE_EQ(se3->scale(), 1.0);
  EXPECT_LT((se3->Matrix() - rigid.Matrix()).norm(), 1e-9);
}

TEST_F(GeometryTest, UmeyamaRejectsDegenerateInput) {
  Eigen::Matrix3Xd line(3, 10);
  for (int i = 0; i < 10; ++i) line.col(i) = Vec3(i, 2 * i, 3 * i);
  EXPECT_FALSE(Umeyama(line, line, true));
  EXPECT_FALSE(Umeyama(Eigen::Matrix3Xd::Random(3, 2), Eigen::Matrix3Xd::Random(3, 2), true));
  EXPECT_FALSE(Umeyama(Eigen::Matrix3Xd::Random(3, 5), Eigen::Matrix3Xd::Random(3, 6), true));
}

TEST_F(GeometryTest, NearestRotationRepairsRoundedMatrices) {
  const Mat3 R = ExpSO3(Vec3(0.2, 0.1, -0.4));
  Mat3 noisy = R;
  noisy(0, 1) += 1e-4;
  const Mat3 fixed = NearestRotation(noisy);
  EXPECT_NEAR((fixed.transpose() * fixed - Mat3::Identity()).norm(), 0.0, 1e-12);
  EXPECT_LT((fixed - R).norm(), 1e-4);
}

}  // namespace
}  // namespace dspslam::geometry
