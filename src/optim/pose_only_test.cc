#include "optim/pose_only.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include "camera/camera_test_util.h"
#include "optim/optim_test_util.h"

namespace dspslam::optim {
namespace {

using geometry::SE3;
using geometry::Vec3;
using test::kDeg;
using test::Rng;

struct Scene {
  SE3 T_true;
  std::vector<PoseObservation> observations;
  std::vector<bool> is_outlier;
};

// `n` points 3–40 m in front of the true camera, 1 px pixel noise, 3 cm depth noise on every
// point when with_depth, and a fraction of gross outliers (a random pixel, a random depth).
Scene MakeScene(const camera::CameraModel& camera, int n, double outlier_fraction, bool with_depth,
                uint64_t seed) {
  Rng rng(seed);
  Scene s;
  s.T_true = test::Perturb(SE3(), 10.0, 40 * kDeg, &rng);
  const SE3 T_world_cam = s.T_true.Inverse();
  for (int i = 0; i < n; ++i) {
    const Vec3 p_cam = test::RandomPointInView(camera, 3.0, 40.0, 75 * kDeg, &rng);
    PoseObservation o;
    o.p_world = T_world_cam * p_cam;
    o.sigma_px = 1.0;
    o.sigma_depth = 0.03;
    const bool outlier = i < outlier_fraction * n;
    if (outlier) {
      o.uv = rng.Pixel(camera);
      if (with_depth) o.depth = rng.Uniform(1.0, 40.0);
    } else {
      o.uv = *camera.Project(p_cam) + geometry::Vec2(rng.Normal(1.0), rng.Normal(1.0));
      if (with_depth) o.depth = p_cam.z() + rng.Normal(0.03);
    }
    s.observations.push_back(o);
    s.is_outlier.push_back(outlier);
  }
  return s;
}

struct Case {
  std::string camera;
  bool depth;
};

class OptimizePoseTest : public ::testing::TestWithParam<Case> {};

TEST_P(OptimizePoseTest, RecoversThePoseAndFlagsTheOutliers) {
  const auto camera = GetParam().camera == "pinhole"
                          ? camera::MakeCamera(camera::test::DistortedPinholeOptions())
                          : camera::MakeCamera(camera::test::FisheyeOptions());
  int outliers_total = 0, outliers_flagged = 0, inliers_total = 0, inliers_flagged = 0;
  double worst_position = 0, worst_rotation = 0;
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    const Scene s = MakeScene(*camera, 500, 0.2, GetParam().depth, seed);
    Rng rng(100 + seed);
    const SE3 initial = test::Perturb(s.T_true, 0.5, 3 * kDeg, &rng);
    const PoseOnlyResult r = OptimizePose(*camera, initial, s.observations);
    ASSERT_TRUE(r.ok);
    ASSERT_EQ(r.inlier.size(), s.observations.size());
    worst_position = std::max(worst_position, test::PositionError(r.T_cam_world, s.T_true));
    worst_rotation = std::max(worst_rotation, test::RotationError(r.T_cam_world, s.T_true));
    int counted = 0;
    for (size_t i = 0; i < s.observations.size(); ++i) {
      counted += r.inlier[i] ? 1 : 0;
      if (s.is_outlier[i]) {
        ++outliers_total;
        outliers_flagged += r.inlier[i] ? 0 : 1;
      } else {
        ++inliers_total;
        inliers_flagged += r.inlier[i] ? 0 : 1;
      }
    }
    EXPECT_EQ(counted, r.num_inliers);
    // The inliers' χ² are χ²(dof) distributed: their sum is near dof per inlier.
    const double dof = GetParam().depth ? 3.0 : 2.0;
    EXPECT_GT(r.final_chi2, 0.6 * dof * r.num_inliers);
    EXPECT_LT(r.final_chi2, 1.1 * dof * r.num_inliers);
  }
  const double outlier_recall = double(outliers_flagged) / outliers_total;
  const double inlier_rejection = double(inliers_flagged) / inliers_total;
  camera::test::RecordFigure("worst_position_m", worst_position);
  camera::test::RecordFigure("worst_rotation_deg", worst_rotation / kDeg);
  camera::test::RecordFigure("outlier_recall", outlier_recall);
  camera::test::RecordFigure("inlier_rejection", inlier_rejection);
  EXPECT_LT(worst_position, 0.02);
  EXPECT_LT(worst_rotation, 0.1 * kDeg);
  EXPECT_GE(outlier_recall, 0.95);
  // A χ² test at the 95 % quantile rejects 5 % of correct observations by construction (a bit
  // less, since the pose is fitted to them), so "≤ 5 %" is the expectation, not a bound: allow
  // 3 binomial standard deviations over the 2000 inliers, and expect the rate not to be far
  // below 5 % either (which would mean the thresholds are not the 95 % quantiles).
  const double sd = std::sqrt(0.05 * 0.95 / inliers_total);
  EXPECT_LE(inlier_rejection, 0.05 + 3 * sd);
  EXPECT_GE(inlier_rejection, 0.05 - 4 * sd);
}

INSTANTIATE_TEST_SUITE_P(Cameras, OptimizePoseTest,
                         ::testing::Values(Case{"pinhole", true}, Case{"pinhole", false},
                                           Case{"fisheye", true}, Case{"fisheye", false}),
                         [](const auto& info) {
                           return info.param.camera + (info.param.depth ? "_depth" : "_mono");
                         });

TEST(OptimizePose, PointsBehindTheCameraStartAsOutliersAndStayOut) {
  const auto camera = camera::MakeCamera(camera::test::IdealPinholeOptions());
  Scene s = MakeScene(*camera, 100, 0.0, true, 11);
  // Mirror 5 points through the camera: behind it, never projectable.
  const SE3 T_world_cam = s.T_true.Inverse();
  for (int i = 0; i < 5; ++i) {
    const Vec3 p_cam = s.T_true * s.observations[i].p_world;
    s.observations[i].p_world = T_world_cam * Vec3(p_cam.x(), p_cam.y(), -p_cam.z());
  }
  const PoseOnlyResult r = OptimizePose(*camera, s.T_true, s.observations);
  ASSERT_TRUE(r.ok);
  for (int i = 0; i < 5; ++i) EXPECT_FALSE(r.inlier[i]);
  EXPECT_LT(test::PositionError(r.T_cam_world, s.T_true), 0.02);
}

TEST(OptimizePose, TooFewObservationsFailAndIsDeterministic) {
  const auto camera = camera::MakeCamera(camera::test::FisheyeOptions());
  const Scene few = MakeScene(*camera, 8, 0.0, false, 5);
  const PoseOnlyResult r_few = OptimizePose(*camera, few.T_true, few.observations);
  EXPECT_FALSE(r_few.ok);
  EXPECT_EQ(r_few.inlier.size(), 8u);
  const PoseOnlyResult r_none = OptimizePose(*camera, few.T_true, {});
  EXPECT_FALSE(r_none.ok);
  EXPECT_EQ(r_none.num_inliers, 0);

  const Scene s = MakeScene(*camera, 300, 0.2, true, 6);
  Rng rng(1);
  const SE3 initial = test::Perturb(s.T_true, 0.3, 2 * kDeg, &rng);
  const PoseOnlyResult a = OptimizePose(*camera, initial, s.observations);
  const PoseOnlyResult b = OptimizePose(*camera, initial, s.observations);
  EXPECT_EQ(a.T_cam_world.Matrix(), b.T_cam_world.Matrix());
  EXPECT_EQ(a.inlier, b.inlier);
}

TEST(OptimizePose, NoRobustRoundsStillWorksWithoutOutliers) {
  const auto camera = camera::MakeCamera(camera::test::DistortedPinholeOptions());
  const Scene s = MakeScene(*camera, 300, 0.0, false, 9);
  Rng rng(2);
  PoseOnlyOptions options;
  options.robust_rounds = 0;
  options.rounds = 1;
  const PoseOnlyResult r =
      OptimizePose(*camera, test::Perturb(s.T_true, 0.3, 2 * kDeg, &rng), s.observations, options);
  ASSERT_TRUE(r.ok);
  EXPECT_LT(test::PositionError(r.T_cam_world, s.T_true), 0.03);
  EXPECT_LT(test::RotationError(r.T_cam_world, s.T_true), 0.1 * kDeg);
}

TEST(PoseOnlyOptions, CheckRejectsBadValues) {
  EXPECT_NO_THROW(PoseOnlyOptions{}.Check());
  auto expect_field = [](PoseOnlyOptions o, const std::string& field) {
    try {
      o.Check();
      ADD_FAILURE() << field << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  PoseOnlyOptions o;
  o.rounds = 0;
  expect_field(o, "rounds");
  o = {};
  o.iterations_per_round = 0;
  expect_field(o, "iterations_per_round");
  o = {};
  o.chi2_2d = -1;
  expect_field(o, "chi2_2d");
  o = {};
  o.chi2_3d = std::numeric_limits<double>::infinity();
  expect_field(o, "chi2_3d");
  o = {};
  o.robust_rounds = -1;
  expect_field(o, "robust_rounds");
  o = {};
  o.min_inliers = -3;
  expect_field(o, "min_inliers");
  const auto camera = camera::MakeCamera(camera::test::IdealPinholeOptions());
  o = {};
  o.rounds = -2;
  EXPECT_THROW(OptimizePose(*camera, SE3(), {}, o), std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::optim
