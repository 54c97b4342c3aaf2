// RPE and KITTI drift on trajectories whose errors are known in closed form.
#include "eval/trajectory_metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "eval/example_trajectories.h"

namespace dspslam::eval {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

AlignedPairs Pairs(const io::Trajectory& gt, const io::Trajectory& est) {
  return MakeAlignedPairs(gt, est, AssociateByIndex(gt, est), geometry::Sim3());
}

/// n poses on a straight line through `start` along `direction`, `spacing` metres apart, all
/// with the same rotation.
io::Trajectory StraightLine(std::size_t n, double spacing) {
  const geometry::Vec3 start(3.0, -2.0, 1.0);
  const geometry::Vec3 direction = geometry::Vec3(1.0, 2.0, 0.5).normalized();
  const geometry::Mat3 R = geometry::ExpSO3(geometry::Vec3(0.2, -0.1, 1.3));
  io::Trajectory t;
  for (std::size_t k = 0; k < n; ++k) {
    t.push_back({static_cast<int64_t>(k) * 100'000'000,
                 geometry::SE3(R, start + direction * (spacing * static_cast<double>(k)))});
  }
  return t;
}

/// The same trajectory with every position scaled by `factor` about the origin.
io::Trajectory Scaled(io::Trajectory t, double factor) {
  for (auto& pose : t) {
    pose.T_world_body =
        geometry::SE3(pose.T_world_body.rotation(), factor * pose.T_world_body.translation());
  }
  return t;
}

TEST(Rpe, ConstantPerStepErrorIsMeasuredExactly) {
  const io::Trajectory gt = testdata::MakeSmoothPath(300);
  // est_{k+1} = est_k · (gt_k⁻¹ gt_{k+1}) · δ, so each one-step relative error is exactly δ.
  const geometry::SE3 delta(geometry::ExpSO3(geometry::Vec3(0.001, 0.002, -0.0015)),
                            geometry::Vec3(0.01, -0.02, 0.005));
  io::Trajectory est = gt;
  for (std::size_t k = 1; k < gt.size(); ++k) {
    est[k].T_world_body =
        est[k - 1].T_world_body * (gt[k - 1].T_world_body.Inverse() * gt[k].T_world_body) * delta;
  }
  const RpeResult rpe = ComputeRpe(Pairs(gt, est));
  const double expected_t = delta.translation().norm();  // sqrt(0.000525) = 0.0229129 m
  const double expected_r = std::sqrt(0.001 * 0.001 + 0.002 * 0.002 + 0.0015 * 0.0015) / kDeg;
  EXPECT_EQ(rpe.translation_m.count, gt.size() - 1);
  EXPECT_NEAR(rpe.translation_m.rmse, expected_t, 1e-9);
  EXPECT_NEAR(rpe.translation_m.mean, expected_t, 1e-9);
  EXPECT_NEAR(rpe.translation_m.max, expected_t, 1e-9);
  EXPECT_NEAR(rpe.translation_m.min, expected_t, 1e-9);
  EXPECT_LT(rpe.translation_m.stddev, 1e-9);
  EXPECT_NEAR(rpe.rotation_deg.rmse, expected_r, 1e-9);
  EXPECT_NEAR(rpe.rotation_deg.max, expected_r, 1e-9);
  // The ATE of such a drifting trajectory grows: it is far larger than the per-step error.
  EXPECT_GT(ComputeAte(Pairs(gt, est)).translation_m.max, 10 * expected_t);
}

TEST(Rpe, FrameAndDistanceDeltas) {
  const io::Trajectory gt = StraightLine(101, 0.5);
  const io::Trajectory est = Scaled(gt, 1.01);
  RpeOptions frames;
  frames.delta_frames = 3;
  const RpeResult by_frames = ComputeRpe(Pairs(gt, est), frames);
  EXPECT_EQ(by_frames.translation_m.count, 98u);
  EXPECT_NEAR(by_frames.translation_m.mean, 0.01 * 1.5, 1e-9);  // 1 % of the 1.5 m step
  EXPECT_LT(by_frames.rotation_deg.max, 1e-9);

  RpeOptions metres;
  metres.delta_m = 2.0;  // 4 steps of 0.5 m
  const RpeResult by_distance = ComputeRpe(Pairs(gt, est), metres);
  EXPECT_EQ(by_distance.translation_m.count, 97u);
  EXPECT_NEAR(by_distance.translation_m.mean, 0.01 * 2.0, 1e-9);
  EXPECT_NEAR(by_distance.translation_m.max, 0.01 * 2.0, 1e-9);

  RpeOptions too_long;
  too_long.delta_frames = 200;
  EXPECT_EQ(ComputeRpe(Pairs(gt, est), too_long).translation_m.count, 0u);
  RpeOptions bad;
  bad.delta_frames = 0;
  EXPECT_THROW(ComputeRpe(Pairs(gt, est), bad), std::invalid_argument);
}

TEST(KittiDrift, OnePercentScaleErrorOnAStraightLine) {
  // 1200 poses 0.73 m apart (875 m). With est = 1.01 · gt and equal rotations, a segment from
  // frame f to l has error E = (T̂_f⁻¹T̂_l)⁻¹(T_f⁻¹T_l) = (I, −0.01 Rᵀ(p_l − p_f)): |t(E)| is
  // 1 % of the chord m·d, where m = floor(L/d) + 1 is the first step count whose distance
  // exceeds L. So t_rel(L) = 1 % · m·d / L (slightly above 1 %) and r_rel = 0.
  const double d = 0.73;
  const std::size_t n = 1200;
  const io::Trajectory gt = StraightLine(n, d);
  const DriftResult drift = ComputeKittiDrift(Pairs(gt, Scaled(gt, 1.01)));
  ASSERT_TRUE(drift.available);
  EXPECT_TRUE(drift.reason.empty());
  EXPECT_EQ(drift.step_frames, 10);
  ASSERT_EQ(drift.per_length.size(), 8u);
  double sum = 0;
  std::size_t total = 0;
  for (std::size_t i = 0; i < 8; ++i) {
    const double L = 100.0 * static_cast<double>(i + 1);
    const auto m = static_cast<std::size_t>(std::floor(L / d)) + 1;
    const std::size_t segments = (n - 1 - m) / 10 + 1;  // first frames 0, 10, … with f + m < n
    const double t_rel = 1.0 * static_cast<double>(m) * d / L;  // percent
    const DriftLength& per = drift.per_length[i];
    EXPECT_EQ(per.length_m, L);
    EXPECT_EQ(per.segments, segments) << L;
    EXPECT_NEAR(per.t_rel_percent, t_rel, 1e-9) << L;
    EXPECT_LT(per.r_rel_deg_per_100m, 1e-9);
    sum += t_rel * static_cast<double>(segments);
    total += segments;
  }
  EXPECT_EQ(drift.segments, total);
  EXPECT_NEAR(drift.t_rel_percent, sum / static_cast<double>(total), 1e-9);
  EXPECT_GT(drift.t_rel_percent, 1.0);
  EXPECT_LT(drift.t_rel_percent, 1.01);
  EXPECT_LT(drift.r_rel_deg_per_100m, 1e-9);
}

TEST(KittiDrift, OnePercentScaleErrorOnACurvedPath) {
  // On a curve the chord is a bit shorter than the path, so t_rel is a little under 1 %.
  const io::Trajectory gt = testdata::MakeSmoothPath(2000);  // 200 s, about 1.1 km
  const DriftResult drift = ComputeKittiDrift(Pairs(gt, Scaled(gt, 1.01)));
  ASSERT_TRUE(drift.available);
  EXPECT_EQ(drift.per_length.size(), 8u);
  EXPECT_GT(drift.t_rel_percent, 0.9);
  EXPECT_LT(drift.t_rel_percent, 1.01);
  EXPECT_LT(drift.r_rel_deg_per_100m, 1e-6);
  // A perfect estimate has no drift at all.
  const DriftResult perfect = ComputeKittiDrift(Pairs(gt, gt));
  EXPECT_LT(perfect.t_rel_percent, 1e-9);
}

TEST(KittiDrift, RotationDriftPerHundredMetres) {
  // The estimated body turns about its z axis by an extra 0.001 rad per metre travelled
  // (positions unchanged), so a segment of m steps has rotation error 0.001·m·d.
  const double d = 0.73;
  const std::size_t n = 400;  // 291 m: lengths 100 and 200
  const io::Trajectory gt = StraightLine(n, d);
  io::Trajectory est = gt;
  for (std::size_t k = 0; k < n; ++k) {
    const double s = d * static_cast<double>(k);
    est[k].T_world_body = geometry::SE3(
        gt[k].T_world_body.rotation() * geometry::ExpSO3(geometry::Vec3(0, 0, 0.001 * s)),
        gt[k].T_world_body.translation());
  }
  const DriftResult drift = ComputeKittiDrift(Pairs(gt, est));
  ASSERT_EQ(drift.per_length.size(), 2u);
  for (const DriftLength& per : drift.per_length) {
    const double m = std::floor(per.length_m / d) + 1;
    EXPECT_NEAR(per.r_rel_deg_per_100m, 0.001 * m * d / per.length_m / kDeg * 100, 1e-9);
  }
}

TEST(KittiDrift, NotAvailableOnAShortPath) {
  const io::Trajectory gt = testdata::MakeSmoothPath(90);  // 9 s, about 50 m
  const AlignedPairs pairs = Pairs(gt, gt);
  const double length = PathLength(pairs.gt);
  ASSERT_LT(length, 100.0);
  const DriftResult drift = ComputeKittiDrift(pairs);
  EXPECT_FALSE(drift.available);
  EXPECT_EQ(drift.segments, 0u);
  EXPECT_TRUE(drift.per_length.empty());
  EXPECT_EQ(drift.reason, fmt::format("path {:.1f} m < 100 m", length));

  // Exactly 100 m is not enough either: a segment must exceed its length (0.5 m steps along x
  // add up exactly in binary).
  io::Trajectory line;
  for (int k = 0; k <= 200; ++k) {
    line.push_back({k, geometry::SE3(geometry::Mat3::Identity(), geometry::Vec3(0.5 * k, 0, 0))});
  }
  const DriftResult exact = ComputeKittiDrift(Pairs(line, line));
  EXPECT_FALSE(exact.available);
  EXPECT_NE(exact.reason.find("no segment longer than 100 m"), std::string::npos) << exact.reason;

  DriftOptions bad;
  bad.step_frames = 0;
  EXPECT_THROW(ComputeKittiDrift(pairs, bad), std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::eval
