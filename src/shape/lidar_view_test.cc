// Simulated single view: LiDAR points on the visible surface, mask, foreground and background
// rays; determinism.
#include "shape/lidar_view.h"

#include <gtest/gtest.h>

#include "shape/shape_optimizer_test_util.h"

namespace dspslam::shape {
namespace {

using testing::CameraForward;
using testing::CameraUp;
using testing::Deg;

TEST(SphereTrace, HitsASphereAtTheRightDistance) {
  auto sphere = [](const Vec3& p) { return p.norm() - 1.0; };
  const Eigen::AlignedBox3d box(Vec3::Constant(-1.0), Vec3::Constant(1.0));
  EXPECT_NEAR(SphereTrace(sphere, box, Vec3(0, 0, -5), Vec3(0, 0, 1), 100, 1e-6, 100), 4.0, 1e-5);
  EXPECT_LT(SphereTrace(sphere, box, Vec3(0, 2, -5), Vec3(0, 0, 1), 100, 1e-6, 100), 0.0);
  EXPECT_LT(SphereTrace(sphere, box, Vec3(0, 0, -5), Vec3(0, 0, 1), 3.0, 1e-6, 100), 0.0);
}

TEST(SimulateView, CarFamilyShape) {
  const ShapeFamily& car = FamilyByName("car");
  const ParametricShape shape = car.Build(car.Sample(7));
  const geometry::SE3 T_cam_obj =
      BoxPoseFromYaw(Vec3(2.0, 1.0, 10.0), Deg(30), CameraUp(), CameraForward());
  LidarViewOptions options;
  options.mask_stride = 2;
  const SimulatedView view = SimulateView(shape, T_cam_obj, options);
  ASSERT_GT(view.lidar_points_cam.size(), 300u);
  const geometry::SE3 T_obj_cam = T_cam_obj.Inverse();
  for (const Vec3& p : view.lidar_points_cam) {
    EXPECT_LT(std::abs(shape.Sdf(T_obj_cam * p)), 1e-3);
  }
  // Only the side facing the sensor is seen: every point is closer than the box centre + half
  // its diagonal and most are closer than the centre.
  int nearer = 0;
  for (const Vec3& p : view.lidar_points_cam) nearer += p.norm() < T_cam_obj.translation().norm();
  EXPECT_GT(nearer, static_cast<int>(0.8 * view.lidar_points_cam.size()));
  EXPECT_EQ(view.observation.points.size(), 250u);
  EXPECT_GT(view.mask_pixels, 3000);
  int fg = 0, bg = 0;
  for (const DepthRay& r : view.observation.rays) {
    EXPECT_DOUBLE_EQ(r.direction.z(), 1.0);
    const double u = options.camera.fx * r.direction.x() + options.camera.cx;
    const double v = options.camera.fy * r.direction.y() + options.camera.cy;
    const std::size_t pix = static_cast<std::size_t>(v) * view.width + static_cast<std::size_t>(u);
    if (r.background) {
      ++bg;
      EXPECT_EQ(view.mask[pix], 0);
    } else {
      ++fg;
      EXPECT_EQ(view.mask[pix], 1);
      EXPECT_GT(r.depth, 5.0);
    }
  }
  EXPECT_EQ(fg, 100);
  EXPECT_EQ(bg, 100);
  // Same options, same view; noise changes the ranges.
  const SimulatedView again = SimulateView(shape, T_cam_obj, options);
  ASSERT_EQ(again.lidar_points_cam.size(), view.lidar_points_cam.size());
  EXPECT_EQ(again.lidar_points_cam[10], view.lidar_points_cam[10]);
  options.range_noise_m = 0.02;
  const SimulatedView noisy = SimulateView(shape, T_cam_obj, options);
  double rms = 0.0;
  for (const Vec3& p : noisy.lidar_points_cam) rms += std::pow(shape.Sdf(T_obj_cam * p), 2);
  rms = std::sqrt(rms / noisy.lidar_points_cam.size());
  EXPECT_GT(rms, 0.005);
  EXPECT_LT(rms, 0.03);
}

TEST(SimulateView, ObjectOutsideTheImageGivesNoMask) {
  const ShapeFamily& car = FamilyByName("car");
  const ParametricShape shape = car.Build(car.DefaultParams());
  const geometry::SE3 T_cam_obj =
      BoxPoseFromYaw(Vec3(0.0, 0.5, -10.0), 0.0, CameraUp(), CameraForward());  // behind
  LidarViewOptions options;
  options.mask_stride = 4;
  const SimulatedView view = SimulateView(shape, T_cam_obj, options);
  EXPECT_GT(view.lidar_points_cam.size(), 100u);  // the LiDAR sees all around
  EXPECT_EQ(view.mask_pixels, 0);
  EXPECT_TRUE(view.observation.points.empty());
  EXPECT_TRUE(view.observation.rays.empty());
}

}  // namespace
}  // namespace dspslam::shape
