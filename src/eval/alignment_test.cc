// Alignment (SE3 / Sim3 / none) and ATE on a ~220 m smooth path with known transforms.
#include "eval/alignment.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "eval/example_trajectories.h"
#include "eval/trajectory_metrics.h"

namespace dspslam::eval {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

geometry::Sim3 TrueTransform(double scale) {
  return geometry::Sim3(geometry::ExpSO3(geometry::Vec3(0.3, -0.5, 0.8).normalized() * 30 * kDeg),
                        geometry::Vec3(100.0, -50.0, 7.0), scale);
}

/// The ground truth seen through T_gt_est⁻¹, with Gaussian noise applied in the ground-truth
/// world (position sigma in metres, rotation sigma in radians per axis).
io::Trajectory MakeEstimate(const io::Trajectory& gt, const geometry::Sim3& T_gt_est,
                            double position_sigma, double rotation_sigma, uint32_t seed) {
  testdata::DeterministicRng rng(seed);
  const geometry::Sim3 S_est_gt = T_gt_est.Inverse();
  io::Trajectory est;
  for (const auto& pose : gt) {
    const geometry::Vec3 p = pose.T_world_body.translation() + position_sigma * rng.Normal3();
    const geometry::Mat3 R =
        pose.T_world_body.rotation() * geometry::ExpSO3(rotation_sigma * rng.Normal3());
    est.push_back({pose.t_ns, geometry::SE3(S_est_gt.rotation() * R, S_est_gt * p)});
  }
  return est;
}

double AngleBetweenDeg(const geometry::Mat3& A, const geometry::Mat3& B) {
  return geometry::RotationAngle(A.transpose() * B) / kDeg;
}

/// Sum of squared position residuals |p_gt − S p_est|² over the pairs.
double SquaredError(const io::Trajectory& gt, const io::Trajectory& est, const Association& a,
                    const geometry::Sim3& S) {
  double sum = 0;
  for (const PosePair& p : a.pairs) {
    sum += (gt[p.gt].T_world_body.translation() - S * est[p.est].T_world_body.translation())
               .squaredNorm();
  }
  return sum;
}

class AlignmentTest : public ::testing::Test {
 protected:
  const io::Trajectory gt_ = testdata::MakeSmoothPath(400);
};

TEST_F(AlignmentTest, PathIsLongEnoughToMeanSomething) {
  std::vector<geometry::SE3> poses;
  for (const auto& p : gt_) poses.push_back(p.T_world_body);
  EXPECT_GT(PathLength(poses), 150.0);
}

TEST_F(AlignmentTest, Se3RecoversTheTransformUnderNoise) {
  const geometry::Sim3 truth = TrueTransform(1.0);
  const io::Trajectory est = MakeEstimate(gt_, truth, 0.05, 0.2 * kDeg, 1);
  const Association a = AssociateByIndex(gt_, est);
  const auto S = AlignTrajectories(gt_, est, a, AlignmentMode::kSE3);
  ASSERT_TRUE(S);
  EXPECT_EQ(S->scale(), 1.0);
  EXPECT_LT(AngleBetweenDeg(S->rotation(), truth.rotation()), 0.01);
  EXPECT_LT((S->translation() - truth.translation()).norm(), 0.01);
}

TEST_F(AlignmentTest, Sim3RecoversTheTransformAndScaleUnderNoise) {
  const geometry::Sim3 truth = TrueTransform(2.5);
  const io::Trajectory est = MakeEstimate(gt_, truth, 0.05, 0.2 * kDeg, 2);
  const Association a = AssociateByIndex(gt_, est);
  const auto S = AlignTrajectories(gt_, est, a, AlignmentMode::kSim3);
  ASSERT_TRUE(S);
  EXPECT_NEAR(S->scale(), 2.5, 1e-3);
  EXPECT_LT(AngleBetweenDeg(S->rotation(), truth.rotation()), 0.01);
  EXPECT_LT((S->translation() - truth.translation()).norm(), 0.01);
  // SE3 on the same data keeps the scale at 1 and so fits worse.
  const auto rigid = AlignTrajectories(gt_, est, a, AlignmentMode::kSE3);
  ASSERT_TRUE(rigid);
  EXPECT_EQ(rigid->scale(), 1.0);
  EXPECT_GT(SquaredError(gt_, est, a, *rigid), 100 * SquaredError(gt_, est, a, *S));
}

TEST_F(AlignmentTest, WithoutNoiseAteIsZeroAfterAlignment) {
  for (const auto& [mode, scale] :
       {std::pair{AlignmentMode::kSE3, 1.0}, std::pair{AlignmentMode::kSim3, 2.5}}) {
    const geometry::Sim3 truth = TrueTransform(scale);
    const io::Trajectory est = MakeEstimate(gt_, truth, 0.0, 0.0, 3);
    const Association a = AssociateByIndex(gt_, est);
    const auto S = AlignTrajectories(gt_, est, a, mode);
    ASSERT_TRUE(S);
    EXPECT_NEAR(S->scale(), scale, 1e-9);
    EXPECT_LT(AngleBetweenDeg(S->rotation(), truth.rotation()), 1e-9);
    EXPECT_LT((S->translation() - truth.translation()).norm(), 1e-9);
    const AteResult ate = ComputeAte(MakeAlignedPairs(gt_, est, a, *S));
    EXPECT_EQ(ate.translation_m.count, gt_.size());
    EXPECT_LT(ate.translation_m.rmse, 1e-9);
    EXPECT_LT(ate.translation_m.max, 1e-9);
    EXPECT_LT(ate.rotation_deg.rmse, 1e-9);
    EXPECT_LT(ate.rotation_deg.max, 1e-9);
  }
}

TEST_F(AlignmentTest, NoisyAteEqualsADirectComputationAndTheFitIsOptimal) {
  const double sigma_p = 0.05;
  const double sigma_r = 0.2 * kDeg;
  const geometry::Sim3 truth = TrueTransform(2.5);
  io::Trajectory est = MakeEstimate(gt_, truth, sigma_p, sigma_r, 4);
  // Drop some estimates and shift the rest by 2 ms, so the pairs are not simply k ↔ k.
  io::Trajectory sparse;
  for (std::size_t k = 0; k < est.size(); ++k) {
    if (k % 9 == 4) continue;
    sparse.push_back({est[k].t_ns + 2'000'000, est[k].T_world_body});
  }
  const Association a = AssociateByTimestamp(gt_, sparse);
  ASSERT_EQ(a.pairs.size(), sparse.size());
  const auto S = AlignTrajectories(gt_, sparse, a, AlignmentMode::kSim3);
  ASSERT_TRUE(S);
  const AteResult ate = ComputeAte(MakeAlignedPairs(gt_, sparse, a, *S));

  // Direct computation over the same pairs with the returned alignment.
  double sum_t = 0;
  double sum_r = 0;
  double max_t = 0;
  double mean_t = 0;
  for (const PosePair& p : a.pairs) {
    const geometry::SE3& G = gt_[p.gt].T_world_body;
    const geometry::SE3& E = sparse[p.est].T_world_body;
    const double et =
        (G.translation() - (S->scale() * S->rotation() * E.translation() + S->translation()))
            .norm();
    const double er = AngleBetweenDeg(G.rotation(), S->rotation() * E.rotation());
    sum_t += et * et;
    sum_r += er * er;
    max_t = std::max(max_t, et);
    mean_t += et;
  }
  const double n = static_cast<double>(a.pairs.size());
  EXPECT_EQ(ate.translation_m.count, a.pairs.size());
  EXPECT_NEAR(ate.translation_m.rmse, std::sqrt(sum_t / n), 1e-9);
  EXPECT_NEAR(ate.translation_m.mean, mean_t / n, 1e-9);
  EXPECT_NEAR(ate.translation_m.max, max_t, 1e-9);
  EXPECT_NEAR(ate.rotation_deg.rmse, std::sqrt(sum_r / n), 1e-9);

  // The noise level: 3D Gaussian of sigma per axis has RMS norm sigma·√3.
  EXPECT_NEAR(ate.translation_m.rmse, sigma_p * std::sqrt(3.0), 0.1 * sigma_p * std::sqrt(3.0));
  const double expected_rot_deg = sigma_r / kDeg * std::sqrt(3.0);
  EXPECT_NEAR(ate.rotation_deg.rmse, expected_rot_deg, 0.1 * expected_rot_deg);

  // Least squares: the returned alignment fits at least as well as the true transform and
  // better than any small perturbation of itself.
  const double best = SquaredError(gt_, sparse, a, *S);
  EXPECT_LE(best, SquaredError(gt_, sparse, a, truth));
  EXPECT_GT(best, 0.99 * SquaredError(gt_, sparse, a, truth));
  for (int i = 0; i < 7; ++i) {
    for (double sign : {-1.0, 1.0}) {
      geometry::Vec7 delta = geometry::Vec7::Zero();
      delta(i) = sign * 1e-4;
      EXPECT_GT(SquaredError(gt_, sparse, a, geometry::Sim3::Exp(delta) * *S), best) << i;
    }
  }
}

TEST_F(AlignmentTest, NoneIsIdentityAndDegenerateInputsGiveNullopt) {
  const io::Trajectory est = MakeEstimate(gt_, TrueTransform(2.0), 0.0, 0.0, 5);
  const Association a = AssociateByIndex(gt_, est);
  const auto none = AlignTrajectories(gt_, est, a, AlignmentMode::kNone);
  ASSERT_TRUE(none);
  EXPECT_EQ(none->scale(), 1.0);
  EXPECT_TRUE(none->rotation().isIdentity(0));
  EXPECT_TRUE(none->translation().isZero(0));

  Association two = a;
  two.pairs.resize(2);
  EXPECT_FALSE(AlignTrajectories(gt_, est, two, AlignmentMode::kSE3));

  io::Trajectory line;
  for (int k = 0; k < 20; ++k) {
    line.push_back({k, geometry::SE3(geometry::Mat3::Identity(), geometry::Vec3(k, 2.0 * k, 0))});
  }
  const Association la = AssociateByIndex(line, line);
  EXPECT_FALSE(AlignTrajectories(line, line, la, AlignmentMode::kSim3));
  EXPECT_FALSE(AlignTrajectories(line, line, la, AlignmentMode::kSE3));

  EXPECT_EQ(ParseAlignmentMode("sim3"), AlignmentMode::kSim3);
  EXPECT_EQ(ParseAlignmentMode("se3"), AlignmentMode::kSE3);
  EXPECT_EQ(ParseAlignmentMode("none"), AlignmentMode::kNone);
  EXPECT_EQ(ParseAlignmentMode("SE3"), std::nullopt);
  EXPECT_EQ(ToString(AlignmentMode::kSim3), "sim3");
}

TEST_F(AlignmentTest, ApplyAlignmentScalesPositionsNotRotations) {
  const geometry::Sim3 S = TrueTransform(3.0);
  const geometry::SE3 T(geometry::ExpSO3(geometry::Vec3(0.1, 0.2, 0.3)), geometry::Vec3(1, 2, 3));
  const geometry::SE3 A = ApplyAlignment(S, T);
  EXPECT_LT((A.rotation() - S.rotation() * T.rotation()).norm(), 1e-15);
  EXPECT_LT((A.translation() - (3.0 * S.rotation() * T.translation() + S.translation())).norm(),
            1e-12);
}

}  // namespace
}  // namespace dspslam::eval
