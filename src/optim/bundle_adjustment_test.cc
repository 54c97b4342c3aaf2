#include "optim/bundle_adjustment.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>

#include "camera/camera_test_util.h"
#include "optim/optim_test_util.h"

namespace dspslam::optim {
namespace {

using geometry::SE3;
using geometry::Vec2;
using geometry::Vec3;
using test::kDeg;
using test::Rng;

struct Window {
  std::vector<SE3> T_true;       // per keyframe
  std::vector<Vec3> p_true;      // per point
  BaProblem problem;             // noisy measurements, initial values = ground truth
  std::vector<bool> is_outlier;  // per observation
};

// `num_keyframes` cameras 1 m apart along a gently curving path looking forward (+z), points
// 12–40 m ahead of the first; every keyframe that sees a point observes it, with 1 px noise and,
// on every other observation, a LiDAR-like depth with 3 cm noise. A fraction of the observations
// are replaced by random pixels (gross outliers).
Window MakeWindow(const camera::CameraModel& camera, int num_keyframes, int num_points,
                  double outlier_fraction, uint64_t seed) {
  Rng rng(seed);
  Window w;
  for (int k = 0; k < num_keyframes; ++k) {
    const double yaw = 1.5 * kDeg * k;
    const SE3 T_world_cam(geometry::ExpSO3(Vec3(0, yaw, 0)), Vec3(0.2 * std::sin(0.3 * k), 0, k));
    w.T_true.push_back(T_world_cam.Inverse());
    w.problem.keyframes.push_back({static_cast<uint64_t>(k), w.T_true.back(), false});
  }
  int n = 0;
  for (int j = 0; j < num_points; ++j) {
    // A map point is seen by at least 3 keyframes, at least 2 of them correctly (points with
    // fewer would be unconstrained along their ray, as no real map keeps them).
    Vec3 p;
    std::vector<int> seen_by;
    do {
      p = w.T_true[0].Inverse() *
          test::RandomPointInView(camera, 4.0 + num_keyframes, 40.0, 60 * kDeg, &rng);
      seen_by.clear();
      for (int k = 0; k < num_keyframes; ++k) {
        if (camera.InView(w.T_true[k] * p)) seen_by.push_back(k);
      }
    } while (seen_by.size() < 3);
    std::vector<bool> outlier(seen_by.size());
    int inliers = 0;
    for (size_t s = 0; s < seen_by.size(); ++s) {
      outlier[s] = rng.Uniform(0, 1) < outlier_fraction;
      inliers += outlier[s] ? 0 : 1;
    }
    if (inliers < 2) outlier.assign(seen_by.size(), false);
    w.p_true.push_back(p);
    w.problem.points.push_back({static_cast<uint64_t>(j), p, false});
    for (size_t s = 0; s < seen_by.size(); ++s) {
      const int k = seen_by[s];
      const Vec3 p_cam = w.T_true[k] * p;
      BaObservation o;
      o.keyframe = k;
      o.point = j;
      o.sigma_px = 1.0;
      o.sigma_depth = 0.03;
      if (outlier[s]) {
        o.uv = rng.Pixel(camera);
      } else {
        o.uv = *camera.Project(p_cam) + Vec2(rng.Normal(1.0), rng.Normal(1.0));
        if (n % 2 == 0) o.depth = p_cam.z() + rng.Normal(0.03);
      }
      ++n;
      w.problem.observations.push_back(o);
      w.is_outlier.push_back(outlier[s]);
    }
  }
  return w;
}

struct Errors {
  double position = 0, rotation = 0, point = 0;
};

Errors MeanErrors(const Window& w, const BaProblem& p) {
  Errors e;
  for (size_t k = 1; k < p.keyframes.size(); ++k) {
    e.position += test::PositionError(p.keyframes[k].T_cam_world, w.T_true[k]);
    e.rotation += test::RotationError(p.keyframes[k].T_cam_world, w.T_true[k]);
  }
  e.position /= double(p.keyframes.size() - 1);
  e.rotation /= double(p.keyframes.size() - 1);
  for (size_t j = 0; j < p.points.size(); ++j)
    e.point += (p.points[j].p_world - w.p_true[j]).norm();
  e.point /= double(p.points.size());
  return e;
}

class BundleAdjustmentTest : public ::testing::TestWithParam<std::string> {};

TEST_P(BundleAdjustmentTest, ReachesTheNoiseFloorFromAPerturbedStart) {
  const auto camera = GetParam() == "pinhole"
                          ? camera::MakeCamera(camera::test::DistortedPinholeOptions())
                          : camera::MakeCamera(camera::test::FisheyeOptions());
  const Window w = MakeWindow(*camera, 8, 500, 0.05, 42);
  ASSERT_GT(w.problem.observations.size(), 2000u);

  // Noise floor: BA started from the ground truth.
  BaProblem from_truth = w.problem;
  from_truth.keyframes[0].fixed = true;
  const BaResult r_truth = SolveBundleAdjustment(*camera, &from_truth);
  const Errors floor = MeanErrors(w, from_truth);

  // Perturbed start: 0.3 m / 2° on every keyframe but the fixed first one, 0.3 m on points.
  BaProblem perturbed = from_truth;
  perturbed.keyframes = w.problem.keyframes;
  perturbed.points = w.problem.points;
  perturbed.keyframes[0].fixed = true;
  Rng rng(5);
  for (size_t k = 1; k < perturbed.keyframes.size(); ++k) {
    perturbed.keyframes[k].T_cam_world = test::Perturb(w.T_true[k], 0.3, 2 * kDeg, &rng);
  }
  for (BaPoint& p : perturbed.points) p.p_world += 0.3 * rng.UnitVector();
  for (BaObservation& o : perturbed.observations) o.inlier = true;
  const Errors before = MeanErrors(w, perturbed);
  const BaResult r = SolveBundleAdjustment(*camera, &perturbed);
  const Errors after = MeanErrors(w, perturbed);
  EXPECT_TRUE(r.refined);  // 5 % gross outliers were removed: the second pass ran

  camera::test::RecordFigure("floor_position_m", floor.position);
  camera::test::RecordFigure("floor_rotation_deg", floor.rotation / kDeg);
  camera::test::RecordFigure("floor_point_m", floor.point);
  camera::test::RecordFigure("after_position_m", after.position);
  camera::test::RecordFigure("after_rotation_deg", after.rotation / kDeg);
  camera::test::RecordFigure("after_point_m", after.point);
  camera::test::RecordFigure("initial_cost", r.initial_cost);
  camera::test::RecordFigure("final_cost", r.final_cost);

  EXPECT_EQ(perturbed.keyframes[0].T_cam_world.Matrix(), w.T_true[0].Matrix());  // fixed
  EXPECT_GT(before.position, 0.2);
  EXPECT_GT(before.point, 0.2);
  // The outliers' Huber cost stays in both runs; the perturbation's share of it goes.
  EXPECT_LT(r.final_cost - r_truth.final_cost, 0.01 * (r.initial_cost - r_truth.final_cost));
  // Both runs end in the same minimum: errors at the noise floor, costs alike.
  EXPECT_LT(after.position, 1.5 * floor.position + 1e-3);
  EXPECT_LT(after.rotation, 1.5 * floor.rotation + 0.01 * kDeg);
  EXPECT_LT(after.point, 1.5 * floor.point + 1e-3);
  EXPECT_NEAR(r.final_cost, r_truth.final_cost, 0.02 * r_truth.final_cost);
  EXPECT_LT(r_truth.final_cost, r_truth.initial_cost);
  // The floor itself is what 1 px / 3 cm noise gives: millimetres to centimetres.
  EXPECT_LT(floor.position, 0.05);
  EXPECT_LT(floor.point, 0.2);

  int outliers = 0, outliers_flagged = 0, inliers = 0, inliers_flagged = 0, flagged = 0;
  for (size_t i = 0; i < perturbed.observations.size(); ++i) {
    const bool out = !perturbed.observations[i].inlier;
    flagged += out ? 1 : 0;
    if (w.is_outlier[i]) {
      ++outliers;
      outliers_flagged += out ? 1 : 0;
    } else {
      ++inliers;
      inliers_flagged += out ? 1 : 0;
    }
  }
  camera::test::RecordFigure("outlier_recall", double(outliers_flagged) / outliers);
  camera::test::RecordFigure("inlier_rejection", double(inliers_flagged) / inliers);
  EXPECT_EQ(flagged, r.num_outliers);
  ASSERT_GT(outliers, 50);
  EXPECT_GE(outliers_flagged, 0.95 * outliers);
  // The 95 % χ² quantile rejects about 5 % of correct observations (fewer in BA, where the
  // parameters absorb part of the noise).
  EXPECT_LE(inliers_flagged, 0.06 * inliers);
}

INSTANTIATE_TEST_SUITE_P(Cameras, BundleAdjustmentTest, ::testing::Values("pinhole", "fisheye"));

// Five keyframes seeing 200 points, the first fixed, the others 0.2 m / 1° off.
Window PerturbedWindow(const camera::CameraModel& camera) {
  Window w = MakeWindow(camera, 5, 200, 0.05, 7);
  w.problem.keyframes[0].fixed = true;
  Rng rng(3);
  for (size_t k = 1; k < w.problem.keyframes.size(); ++k) {
    w.problem.keyframes[k].T_cam_world = test::Perturb(w.T_true[k], 0.2, 1 * kDeg, &rng);
  }
  return w;
}

// The local mapper integrates finished reconstructions through the iteration hook; it runs
// once per solver iteration of both passes and leaves the solution as it is without it.
TEST(BundleAdjustment, IterationHookRunsEachIterationAndChangesNothing) {
  const auto camera = camera::MakeCamera(camera::test::DistortedPinholeOptions());
  const Window w = PerturbedWindow(*camera);
  BaProblem plain = w.problem, hooked = w.problem;
  BaOptions options;
  options.iterations = 4;
  options.refine_iterations = 3;
  SolveBundleAdjustment(*camera, &plain, options);
  int calls = 0;
  SolveBundleAdjustment(*camera, &hooked, options, [&calls] {
    ++calls;
    return true;
  });
  // Ceres calls it after iteration 0 (the start) and after each step: 2..5 in the first pass,
  // 2..4 in the second.
  EXPECT_GE(calls, 4);
  EXPECT_LE(calls, 9);
  for (size_t k = 0; k < plain.keyframes.size(); ++k) {
    EXPECT_EQ(plain.keyframes[k].T_cam_world.Matrix(), hooked.keyframes[k].T_cam_world.Matrix());
  }
}

// The global BA is aborted by a newer loop through the hook: the problem keeps its input.
TEST(BundleAdjustment, HookReturningFalseAbortsAndKeepsTheInput) {
  const auto camera = camera::MakeCamera(camera::test::DistortedPinholeOptions());
  const Window w = PerturbedWindow(*camera);
  BaProblem p = w.problem;
  int calls = 0;
  const BaResult r = SolveBundleAdjustment(*camera, &p, {}, [&calls] { return ++calls < 2; });
  EXPECT_TRUE(r.aborted);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(calls, 2);
  for (size_t k = 0; k < p.keyframes.size(); ++k) {
    EXPECT_EQ(p.keyframes[k].T_cam_world.Matrix(), w.problem.keyframes[k].T_cam_world.Matrix());
  }
  for (size_t j = 0; j < p.points.size(); ++j)
    EXPECT_EQ(p.points[j].p_world, w.problem.points[j].p_world);
}

TEST(BundleAdjustment, GaugeAndFixedBlocksAreHeldAndBadIndicesThrow) {
  const auto camera = camera::MakeCamera(camera::test::FisheyeOptions());
  Window w = MakeWindow(*camera, 4, 100, 0.0, 3);
  BaProblem p = w.problem;
  Rng rng(8);
  for (BaKeyframe& kf : p.keyframes)
    kf.T_cam_world = test::Perturb(kf.T_cam_world, 0.1, kDeg, &rng);
  for (BaPoint& pt : p.points) pt.p_world += 0.1 * rng.UnitVector();
  p.points[7].fixed = true;
  // σ three times the noise: no observation ends beyond its χ² threshold.
  for (BaObservation& o : p.observations) {
    o.sigma_px = 3.0;
    o.sigma_depth = 0.09;
  }
  const BaProblem start = p;
  // No keyframe fixed: keyframes[0] holds the gauge.
  const BaResult r = SolveBundleAdjustment(*camera, &p);
  EXPECT_FALSE(r.refined);  // nothing removed: one pass
  EXPECT_EQ(r.num_outliers, 0);
  EXPECT_EQ(p.keyframes[0].T_cam_world.Matrix(), start.keyframes[0].T_cam_world.Matrix());
  EXPECT_EQ(p.points[7].p_world, start.points[7].p_world);
  EXPECT_NE(p.keyframes[1].T_cam_world.Matrix(), start.keyframes[1].T_cam_world.Matrix());
  EXPECT_LT(r.final_cost, r.initial_cost);

  // A fixed keyframe other than the first: that one is held, the first moves.
  p = start;
  p.keyframes[2].fixed = true;
  SolveBundleAdjustment(*camera, &p);
  EXPECT_EQ(p.keyframes[2].T_cam_world.Matrix(), start.keyframes[2].T_cam_world.Matrix());
  EXPECT_NE(p.keyframes[0].T_cam_world.Matrix(), start.keyframes[0].T_cam_world.Matrix());

  // An observation whose point is behind its camera is flagged, not fatal.
  p = start;
  p.points[3].p_world = start.keyframes[0].T_cam_world.Inverse() * Vec3(0, 0, -5);
  SolveBundleAdjustment(*camera, &p);
  for (const BaObservation& o : p.observations) {
    if (o.point == 3 && o.keyframe == 0) {
      EXPECT_FALSE(o.inlier);
    }
  }

  p = start;
  p.observations[0].keyframe = 4;
  EXPECT_THROW(SolveBundleAdjustment(*camera, &p), std::invalid_argument);
  p = start;
  p.observations[0].point = -1;
  EXPECT_THROW(SolveBundleAdjustment(*camera, &p), std::invalid_argument);
  EXPECT_THROW(SolveBundleAdjustment(*camera, nullptr), std::invalid_argument);

  // Empty problem: nothing to do, nothing breaks.
  BaProblem empty;
  const BaResult r_empty = SolveBundleAdjustment(*camera, &empty);
  EXPECT_EQ(r_empty.num_outliers, 0);
}

TEST(BaOptions, CheckRejectsBadValues) {
  EXPECT_NO_THROW(BaOptions{}.Check());
  auto expect_field = [](BaOptions o, const std::string& field) {
    try {
      o.Check();
      ADD_FAILURE() << field << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  BaOptions o;
  o.iterations = 0;
  expect_field(o, "iterations");
  o = {};
  o.refine_iterations = -1;
  expect_field(o, "refine_iterations");
  o = {};
  o.chi2_2d = 0;
  expect_field(o, "chi2_2d");
  o = {};
  o.chi2_3d = std::nan("");
  expect_field(o, "chi2_3d");
  o = {};
  o.num_threads = 0;
  expect_field(o, "num_threads");
}

// Joint BA (camera–object edges): keyframes held at the truth, the object started 0.5 m and
// 10° off; exact measurements bring it back, and one grossly wrong measurement is flagged and
// does not pull it (Huber in the first pass, dropped from the second).
TEST(BundleAdjustment, ObjectEdgesRecoverTheObjectPoseAndRejectAWrongOne) {
  const auto camera = camera::MakeCamera(camera::test::DistortedPinholeOptions());
  const geometry::SE3 T_world_obj_true(
      Eigen::AngleAxisd(0.3, geometry::Vec3::UnitY()).toRotationMatrix(), geometry::Vec3(2, 0, 15));
  BaProblem problem;
  for (int k = 0; k < 4; ++k) {
    const geometry::SE3 T_world_cam(geometry::Mat3::Identity(), geometry::Vec3(0, 0, 1.5 * k));
    problem.keyframes.push_back({uint64_t(k + 1), T_world_cam.Inverse(), /*fixed=*/true});
    geometry::SE3 Z = T_world_cam.Inverse() * T_world_obj_true;
    if (k == 3) Z = geometry::SE3(Z.rotation(), Z.translation() + geometry::Vec3(5, 0, 0));
    problem.object_observations.push_back({k, 0, Z});
  }
  const geometry::SE3 start =
      geometry::SE3::Exp((geometry::Vec6() << 0.3, -0.2, 0.3, 0.0, 0.17, 0.0).finished()) *
      T_world_obj_true;
  problem.objects.push_back({7, start, false});
  SolveBundleAdjustment(*camera, &problem);
  const geometry::SE3 err = T_world_obj_true.Inverse() * problem.objects[0].T_world_obj;
  EXPECT_LT(err.translation().norm(), 1e-4);
  EXPECT_LT(geometry::RotationAngle(err.rotation()), 1e-5);
  EXPECT_TRUE(problem.object_observations[0].inlier);
  EXPECT_FALSE(problem.object_observations[3].inlier);
}

}  // namespace
}  // namespace dspslam::optim
