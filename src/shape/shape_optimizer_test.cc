// Convergence of the joint pose + shape optimisation on the analytic egg model: single-view fit
// from a perturbed box, the 180° flip check, pose-only refinement, the code-only fit; box
// initialisation helpers.
#include "shape/shape_optimizer.h"

#include <gtest/gtest.h>

#include <numbers>
#include <random>

#include "geometry/so3.h"

#include "shape/box_init.h"
#include "shape/shape_optimizer_test_util.h"

namespace dspslam::shape {
namespace {

using geometry::Sim3;
using geometry::Vec7;
using testing::CameraForward;
using testing::CameraUp;
using testing::Deg;
using testing::EggScene;
using testing::MakeEggScene;
using testing::PerturbBox;

PoseError ErrorOf(const ShapeResult& r, const EggScene& scene) {
  return ComputePoseError(r.T_ref_obj(), scene.T_cam_obj, CameraUp());
}

TEST(BoxInit, PoseFromYawScaleAndFlip) {
  const geometry::SE3 T = BoxPoseFromYaw(Vec3(1, 2, 3), Deg(30), CameraUp(), CameraForward());
  const geometry::Mat3& R = T.rotation();
  EXPECT_NEAR((R.transpose() * R - geometry::Mat3::Identity()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  EXPECT_NEAR((R.col(2) - CameraUp()).norm(), 0.0, 1e-12);
  // Yaw 30° from the optical axis about camera up (−y): x turns from +z towards −x... about
  // −y a positive angle turns z towards −x.
  EXPECT_NEAR(R.col(0).dot(CameraForward()), std::cos(Deg(30)), 1e-12);
  ObjectBox box;
  box.T_ref_box = T;
  box.dimensions = Vec3(4.0, 2.0, 1.0);
  const Sim3 S = InitialPoseFromBox(box);
  EXPECT_NEAR(MetricScale(S), 0.5 * std::sqrt(21.0), 1e-12);
  EXPECT_NEAR((S * Vec3(1, 2, 3)).norm(), 0.0, 1e-12);  // box centre → origin
  EXPECT_NEAR((MetricPose(S).rotation() - R).norm(), 0.0, 1e-12);
  const Sim3 F = FlipAboutUp(S);
  const PoseError e = ComputePoseError(MetricPose(F), T, CameraUp());
  EXPECT_NEAR(e.yaw_rad, std::numbers::pi, 1e-9);
  EXPECT_NEAR(e.translation_m, 0.0, 1e-12);
  EXPECT_NEAR(MetricScale(F), MetricScale(S), 1e-12);
  const PoseError e2 = ComputePoseError(
      BoxPoseFromYaw(Vec3(1.3, 2, 3.4), Deg(37), CameraUp(), CameraForward()), T, CameraUp());
  EXPECT_NEAR(e2.translation_m, 0.5, 1e-12);
  EXPECT_NEAR(e2.yaw_rad, Deg(7), 1e-12);
  EXPECT_THROW(BoxPoseFromYaw(Vec3::Zero(), 0.0, CameraUp(), CameraUp()), std::invalid_argument);
}

TEST(ShapeOptimizer, OptionsAreChecked) {
  ShapeOptimizerOptions o;
  EXPECT_NO_THROW(o.Check());
  o.huber_surface_m = 0.0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.render.samples = 1;
  EXPECT_THROW(ShapeOptimizer{o}, std::invalid_argument);
}

TEST(ShapeOptimizer, TruthIsAMinimum) {
  const EggScene scene = MakeEggScene();
  ShapeOptimizerOptions options;
  options.k_code = 0.0;
  const ShapeOptimizer optimizer(options);
  const ShapeResult r =
      optimizer.Optimize(scene.model, scene.Problem(), scene.TruePose(), scene.code.cast<float>());
  const PoseError e = ErrorOf(r, scene);
  EXPECT_LT(e.translation_m, 0.005);
  EXPECT_LT(e.yaw_rad, Deg(0.2));
  EXPECT_LE(r.energy, r.initial_energy);
  EXPECT_LT(r.costs.surface, 1e-4);
}

// The single-view case: box perturbed by 0.3 m, 10° yaw and 10 % scale.
TEST(ShapeOptimizer, SingleViewFitFromPerturbedBoxConverges) {
  struct Case {
    Vec3 center;
    double yaw;
    Vec3 dt;
    double dyaw, dscale;
  };
  const Case cases[] = {
      {Vec3(1.5, 0.6, 9.0), Deg(35), Vec3(0.3, 0.0, 0.0), Deg(10), 0.1},
      {Vec3(-2.0, 0.7, 12.0), Deg(-60), Vec3(0.0, 0.0, -0.3), Deg(-10), -0.1},
      {Vec3(3.0, 0.5, 8.0), Deg(100), Vec3(0.3, 0.0, 0.3) / std::sqrt(2.0), Deg(10), 0.1},
  };
  const ShapeOptimizer optimizer;
  for (const Case& c : cases) {
    const EggScene scene = MakeEggScene(c.center, c.yaw);
    const ObjectBox box = PerturbBox(scene.TrueBox(), c.dt, c.dyaw, c.dscale);
    const PoseError e0 = ComputePoseError(box.T_ref_box, scene.T_cam_obj, CameraUp());
    EXPECT_NEAR(e0.translation_m, 0.3, 1e-3);
    const ShapeResult r = optimizer.OptimizeFromBox(scene.model, scene.Problem(), box);
    const PoseError e = ErrorOf(r, scene);
    EXPECT_LT(e.translation_m, 0.05) << "yaw " << c.yaw;
    EXPECT_LT(e.yaw_rad, Deg(2)) << "yaw " << c.yaw;
    EXPECT_LT(r.energy, r.initial_energy);
    EXPECT_FALSE(r.flipped);
    EXPECT_EQ(r.iterations, 10 + 3);  // 3 more for the rejected flip candidate
  }
}

TEST(ShapeOptimizer, FlipCheckPicksTheRightOrientation) {
  const EggScene scene = MakeEggScene(Vec3(1.0, 0.6, 10.0), Deg(20));
  ObjectBox box = PerturbBox(scene.TrueBox(), Vec3(0.1, 0, 0.1), Deg(180 + 5), 0.05);
  const ShapeOptimizer optimizer;
  const ShapeResult r = optimizer.OptimizeFromBox(scene.model, scene.Problem(), box);
  EXPECT_TRUE(r.flipped);
  const PoseError e = ErrorOf(r, scene);
  EXPECT_LT(e.translation_m, 0.05);
  EXPECT_LT(e.yaw_rad, Deg(2));
  // Without the check it stays the wrong way round.
  ShapeOptimizerOptions no_flip;
  no_flip.flip_check = false;
  const ShapeResult w = ShapeOptimizer(no_flip).OptimizeFromBox(scene.model, scene.Problem(), box);
  EXPECT_GT(ErrorOf(w, scene).yaw_rad, Deg(90));
  EXPECT_GT(w.energy, r.energy);
}

TEST(ShapeOptimizer, PoseOnlyRefinementRecoversPerturbedPose) {
  const EggScene scene = MakeEggScene(Vec3(-1.0, 0.6, 11.0), Deg(-25));
  const ShapeOptimizer optimizer;
  Vec7 d;
  d << 0.05, 0.0, -0.06, 0.0, 0.04, 0.0, 0.03;  // normalised units / rad: ~0.17 m, 2.3°, 3 %
  const Sim3 T0 = Sim3::Exp(d) * scene.TruePose();
  const PoseError e0 = ComputePoseError(MetricPose(T0), scene.T_cam_obj, CameraUp());
  EXPECT_GT(e0.translation_m, 0.1);
  const ShapeResult r =
      optimizer.RefinePose(scene.model, scene.Problem(), T0, scene.code.cast<float>());
  const PoseError e = ErrorOf(r, scene);
  EXPECT_LT(e.translation_m, 0.01);
  EXPECT_LT(e.yaw_rad, Deg(0.5));
  EXPECT_NEAR(r.scale, scene.scale, 0.01 * scene.scale);
  EXPECT_LE(r.iterations, 5);
  EXPECT_EQ(r.num_rays, 0);
  EXPECT_GT(r.num_points, 0);
  EXPECT_LE(r.num_points, static_cast<int>(scene.view.observation.points.size()));
}

TEST(ShapeOptimizer, SeveralViewsInAWorldFrame) {
  // Two cameras (the second 3 m to the right and turned 20°) see the same egg; the optimiser
  // works in the first camera's frame used as the world.
  const EggScene a = MakeEggScene(Vec3(1.0, 0.6, 10.0), Deg(40));
  const geometry::SE3 T_world_cam2(geometry::ExpSO3(Vec3(0, Deg(-20), 0)), Vec3(3.0, 0.0, 0.5));
  const geometry::SE3 T_cam2_obj = T_world_cam2.Inverse() * a.T_cam_obj;
  const EggShapeModel model = a.model;
  const Eigen::Vector4d code = a.code;
  const double s = a.scale;
  const Vec3 half = 0.5 * s * model.BoxDimensions(code);
  LidarViewOptions lo;
  lo.mask_stride = 2;
  const SimulatedView v2 =
      SimulateView([model, code, s](const Vec3& p) { return s * model.Sdf(p / s, code); },
                   Eigen::AlignedBox3d(-half, half), T_cam2_obj, lo);
  ShapeProblem problem = a.Problem();
  ShapeObservation o2 = v2.observation;
  o2.T_ref_cam = T_world_cam2;
  problem.observations.push_back(o2);
  const ObjectBox box = PerturbBox(a.TrueBox(), Vec3(-0.3, 0, 0), Deg(-10), 0.1);
  const ShapeResult r = ShapeOptimizer().OptimizeFromBox(model, problem, box);
  const PoseError e = ErrorOf(r, a);
  EXPECT_LT(e.translation_m, 0.05);
  EXPECT_LT(e.yaw_rad, Deg(2));
  EXPECT_EQ(r.num_points,
            static_cast<int>(a.view.observation.points.size() + v2.observation.points.size()));
}

TEST(FitCodeToSamples, RecoversTheCodeOfTheEgg) {
  const EggShapeModel model;
  const Eigen::Vector4d truth(0.1, -0.08, 0.06, -0.05);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.1, 1.1);
  const int n = 3000;
  Eigen::Matrix3Xf points(3, n);
  Eigen::VectorXf sdf(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), 0.7 * u(rng));
    points.col(i) = p.cast<float>();
    sdf(i) = static_cast<float>(model.Sdf(p, truth));
  }
  CodeFitOptions options;
  options.code_prior = 1e-7;
  const CodeFitResult r = FitCodeToSamples(model, points, sdf, Eigen::VectorXf::Zero(4), options);
  EXPECT_LT((r.code.cast<double>() - truth).norm(), 1e-3) << r.code.transpose();
  EXPECT_LT(r.energy, 1e-3 * r.initial_energy);
  EXPECT_LT(r.rms, 1e-3);
}

}  // namespace
}  // namespace dspslam::shape
