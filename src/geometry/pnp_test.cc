#include "geometry/pnp.h"

#include <gtest/gtest.h>

#include <chrono>
#include <stdexcept>

#include "geometry/geometry_test_util.h"

namespace dspslam::geometry {
namespace {

using test::CentreError;
using test::Rng;
using test::RotationError;

struct Scene {
  SE3 T_cam_world;
  std::vector<Vec3> bearings;  // measured, camera frame
  std::vector<Vec3> points;    // world
  std::vector<bool> outlier;
};

// n matches with bearings anywhere within max_angle of the optical axis (π: the whole sphere,
// so half the rays have z < 0), depths 2–20 m; a fraction of them replaced by a random bearing
// at least 10 thresholds away from the true ray.
Scene MakeScene(int n, double max_angle, double outlier_ratio, double sigma, double threshold,
                Rng* rng) {
  Scene s;
  s.T_cam_world = rng->Pose(5.0);
  const SE3 T_world_cam = s.T_cam_world.Inverse();
  for (int i = 0; i < n; ++i) {
    const Vec3 f = rng->UnitVectorWithin(max_angle);
    s.points.push_back(T_world_cam * (f * rng->Uniform(2.0, 20.0)));
    const bool outlier = i < static_cast<int>(outlier_ratio * n);
    Vec3 measured = sigma > 0 ? test::NoisyBearing(f, sigma, rng) : f;
    while (outlier && BearingAngle(measured, f) < 10 * threshold) measured = rng->UnitVector();
    s.bearings.push_back(measured);
    s.outlier.push_back(outlier);
  }
  return s;
}

TEST(P3P, OneSolutionIsTheTruePoseForRaysOverTheWholeSphere) {
  Rng rng(7);
  int worst_trial = -1;
  double worst = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const Scene s = MakeScene(3, M_PI, 0, 0, 1, &rng);
    const std::vector<SE3> poses = SolveP3P({s.bearings[0], s.bearings[1], s.bearings[2]},
                                            {s.points[0], s.points[1], s.points[2]});
    ASSERT_FALSE(poses.empty()) << trial;
    ASSERT_LE(poses.size(), 4u);
    double best = 1e9;
    for (const SE3& T : poses) {
      // Every solution explains its own three rays exactly.
      for (int i = 0; i < 3; ++i) EXPECT_LT(BearingAngle(s.bearings[i], T * s.points[i]), 1e-8);
      best = std::min(best, (T.Matrix() - s.T_cam_world.Matrix()).norm());
    }
    if (best > worst) {
      worst = best;
      worst_trial = trial;
    }
  }
  RecordProperty("worst_pose_error", test::Sci(worst));
  EXPECT_LT(worst, 1e-7) << "trial " << worst_trial;
}

TEST(P3P, DegenerateSamplesGiveNoPose) {
  const std::array<Vec3, 3> f = {Vec3(0, 0, 1), Vec3(0.1, 0, 1).normalized(),
                                 Vec3(0, 0.1, 1).normalized()};
  EXPECT_TRUE(SolveP3P(f, {Vec3(0, 0, 5), Vec3(1, 0, 5), Vec3(2, 0, 5)}).empty());  // collinear
  EXPECT_TRUE(SolveP3P({f[0], f[0], f[2]}, {Vec3(0, 0, 5), Vec3(1, 0, 5), Vec3(0, 1, 5)})
                  .empty());  // two parallel bearings
}

TEST(PnpRansac, ExactDataGivesThePoseToMachinePrecision) {
  Rng rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    const Scene s = MakeScene(40, M_PI, 0, 0, 1e-3, &rng);
    PnpOptions options;
    options.max_angle_rad = 1e-6;
    const std::optional<PnpResult> r = SolvePnpRansac(s.bearings, s.points, options);
    ASSERT_TRUE(r.has_value()) << trial;
    EXPECT_EQ(r->inliers.size(), 40u);
    EXPECT_LT(CentreError(r->T_cam_world, s.T_cam_world), 1e-9) << trial;
    EXPECT_LT(RotationError(r->T_cam_world, s.T_cam_world), 1e-9) << trial;
    EXPECT_LT(r->rms_angle_rad, 1e-12);
    EXPECT_LE(r->iterations, 3);  // the first clean sample ends RANSAC (w = 1)
  }
}

// Half the matches are wrong, the rest carry 1 mrad of noise (≈ 0.7 px at f = 700). The
// refined pose must be as good as the data allow: within 4× the Cramér-Rao RMS of the true
// inliers, and the inlier set must be exactly the true one (threshold 5σ: a true inlier falls
// outside with probability e^(−12.5) ≈ 4e-6).
TEST(PnpRansac, FiftyPercentOutliersAndNoiseGiveThePoseWithinTheNoiseBound) {
  const double sigma = 1e-3;
  Rng rng(3);
  double worst_ratio = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const Scene s = MakeScene(200, 60 * M_PI / 180, 0.5, sigma, 5 * sigma, &rng);
    PnpOptions options;
    options.max_angle_rad = 5 * sigma;
    options.seed = 100 + trial;
    const auto start = std::chrono::steady_clock::now();
    const std::optional<PnpResult> r = SolvePnpRansac(s.bearings, s.points, options);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    ASSERT_TRUE(r.has_value()) << trial;
    std::vector<Vec3> inlier_points;
    for (size_t i = 0; i < s.points.size(); ++i) {
      EXPECT_EQ(r->inlier[i], !s.outlier[i]) << "trial " << trial << " match " << i;
      if (!s.outlier[i]) inlier_points.push_back(s.points[i]);
    }
    const test::PoseErrorScale bound =
        test::CramerRaoPoseError(s.T_cam_world, inlier_points, sigma);
    const double centre = CentreError(r->T_cam_world, s.T_cam_world);
    const double rotation = RotationError(r->T_cam_world, s.T_cam_world);
    EXPECT_LT(centre, 4 * bound.centre_rms) << trial;
    EXPECT_LT(rotation, 4 * bound.rotation_rms) << trial;
    worst_ratio = std::max({worst_ratio, centre / bound.centre_rms, rotation / bound.rotation_rms});
    // The RMS angle of the inliers estimates sigma·√2 (two tangent axes).
    EXPECT_NEAR(r->rms_angle_rad, sigma * std::sqrt(2.0), 0.3 * sigma);
    if (trial == 0) {
      RecordProperty("centre_error_m", test::Sci(centre));
      RecordProperty("centre_crb_rms_m", test::Sci(bound.centre_rms));
      RecordProperty("rotation_error_rad", test::Sci(rotation));
      RecordProperty("rotation_crb_rms_rad", test::Sci(bound.rotation_rms));
      RecordProperty("iterations", std::to_string(r->iterations));
      RecordProperty("runtime_ms", test::Sci(ms));
    }
  }
  RecordProperty("worst_error_over_crb_rms", test::Sci(worst_ratio));
}

TEST(PnpRansac, SameSeedSameResult) {
  Rng rng(5);
  const Scene s = MakeScene(100, 1.0, 0.4, 1e-3, 5e-3, &rng);
  PnpOptions options;
  options.max_angle_rad = 5e-3;
  const std::optional<PnpResult> a = SolvePnpRansac(s.bearings, s.points, options);
  const std::optional<PnpResult> b = SolvePnpRansac(s.bearings, s.points, options);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->T_cam_world.Matrix(), b->T_cam_world.Matrix());
  EXPECT_EQ(a->inliers, b->inliers);
  EXPECT_EQ(a->iterations, b->iterations);
}

TEST(PnpRansac, DegenerateInputGivesNoPose) {
  Rng rng(9);
  const Scene s = MakeScene(30, 1.0, 0, 0, 1e-3, &rng);
  PnpOptions options;
  options.min_inliers = 4;
  // Fewer than 4 matches.
  const std::vector<Vec3> f3(s.bearings.begin(), s.bearings.begin() + 3);
  const std::vector<Vec3> p3(s.points.begin(), s.points.begin() + 3);
  EXPECT_FALSE(SolvePnpRansac(f3, p3, options).has_value());
  EXPECT_FALSE(SolvePnpRansac({}, {}, options).has_value());
  // Collinear world points, exact bearings.
  std::vector<Vec3> line_points, line_bearings;
  for (int i = 0; i < 20; ++i) {
    const Vec3 p = Vec3(-3, 1, 8) + i * Vec3(0.5, 0.1, 0.3);
    line_points.push_back(s.T_cam_world.Inverse() * p);
    line_bearings.push_back(p.normalized());
  }
  EXPECT_FALSE(SolvePnpRansac(line_bearings, line_points, options).has_value());
  // Nothing consistent: every bearing random.
  std::vector<Vec3> random_bearings;
  for (size_t i = 0; i < s.points.size(); ++i) random_bearings.push_back(rng.UnitVector());
  options.min_inliers = 10;
  EXPECT_FALSE(SolvePnpRansac(random_bearings, s.points, options).has_value());
  // Mismatched sizes are a caller bug.
  EXPECT_THROW(SolvePnpRansac(f3, s.points, options), std::invalid_argument);
}

TEST(PnpRansac, OptionsAreChecked) {
  PnpOptions o;
  EXPECT_NO_THROW(o.Check());
  o.max_angle_rad = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.confidence = 1.0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.min_inliers = 3;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.max_iterations = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::geometry
