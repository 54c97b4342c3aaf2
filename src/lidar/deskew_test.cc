#include "lidar/deskew.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "lidar/lidar_test_scene.h"

namespace dspslam::lidar {
namespace {

using geometry::SE3;
using geometry::Vec3;
using geometry::Vec6;

constexpr int64_t kMs = 1'000'000;

Vec6 Twist(double vx, double vy, double vz, double wx, double wy, double wz) {
  Vec6 xi;
  xi << vx, vy, vz, wx, wy, wz;
  return xi;
}

TEST(CameraMotion, FromPosesRoundTrip) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const Vec6 pose = Twist(5 * u(rng), 5 * u(rng), 5 * u(rng), 2 * u(rng), 2 * u(rng), u(rng));
    const Vec6 xi = Twist(10 * u(rng), u(rng), 15 * u(rng), 0.5 * u(rng), 0.8 * u(rng), u(rng));
    const SE3 T_a = SE3::Exp(pose);
    const int64_t t_a = 1'000 * kMs + trial, dt_ns = (40 + 7 * trial) * kMs;
    const double dt = 1e-9 * dt_ns;
    const SE3 T_b = T_a * SE3::Exp(xi * dt);
    const CameraMotion m = CameraMotion::FromPoses(T_a, t_a, T_b, t_a + dt_ns);
    EXPECT_LT((m.twist_per_s - xi).norm(), 1e-9 * xi.norm());
    // Relative(dt) is T_a⁻¹ T_b, and backwards in time its inverse.
    EXPECT_LT((m.Relative(dt).Matrix() - (T_a.Inverse() * T_b).Matrix()).norm(), 1e-9);
    EXPECT_LT((m.Relative(-dt).Matrix() - (T_b.Inverse() * T_a).Matrix()).norm(), 1e-9);
    // Swapping the poses and the times gives the same twist.
    const CameraMotion back = CameraMotion::FromPoses(T_b, t_a + dt_ns, T_a, t_a);
    EXPECT_LT((back.twist_per_s - xi).norm(), 1e-9 * xi.norm());
  }
  EXPECT_THROW(CameraMotion::FromPoses(SE3(), 5, SE3(), 5), std::invalid_argument);
  EXPECT_TRUE(CameraMotion{}.Relative(0.3).Matrix().isIdentity(0));
}

/// A static street swept by a LiDAR on a vehicle moving at a known twist.
struct SweepFixture {
  test::Scene scene;
  SE3 T_cam_lidar = test::KittiLikeTCamLidar();
  SE3 T_world_cam_image;  // the camera at the image time
  CameraMotion motion;
  int64_t scan_t_ns = 1'000 * kMs;  // LiDAR clock
  int64_t offset_ns = 7 * kMs;      // t_camera = t_lidar + offset
  int64_t t_image_ns = 1'043 * kMs;
  LidarScan scan;
  std::vector<Vec3> world;  // true hit of each point

  explicit SweepFixture(const Vec6& twist) {
    motion.twist_per_s = twist;
    scene.planes.push_back({Vec3(0, -1, 0), -1.65});  // ground (camera y is down)
    scene.planes.push_back({Vec3(1, 0, 0), 6.0});     // wall on the right
    scene.planes.push_back({Vec3(-1, 0, 0), 5.0});    // wall on the left
    scene.planes.push_back({Vec3(0, 0, 1), 60.0});    // far end
    scene.boxes.push_back({Vec3(-2.5, -0.2, 9.0), Vec3(-0.5, 1.65, 13.0)});  // a parked car
    T_world_cam_image = SE3::Exp(Twist(0.3, 0.0, -0.5, 0.0, 0.05, 0.0));
    test::SpinningLidar lidar;
    lidar.azimuth_steps = 900;
    lidar.beams = 32;
    // Camera pose at camera-clock time t: T_world_cam(t_img) · Exp(ξ (t − t_img)).
    const double sweep_start = 1e-9 * double(scan_t_ns + offset_ns - t_image_ns);
    scan = lidar.Sweep(
        scene,
        [&](double t) {
          return T_world_cam_image * motion.Relative(sweep_start + t) * T_cam_lidar;
        },
        scan_t_ns, 1, &world);
  }
};

TEST(DeskewToImage, MovingSweepMatchesTheSceneSeenAtTheImageTime) {
  const Vec6 xi = Twist(0.2, 0.0, 12.0, 0.01, 0.35, 0.02);  // 12 m/s, 20°/s yaw
  SweepFixture f(xi);
  ASSERT_GT(f.scan.points.size(), 10000u);
  std::vector<Vec3> out;
  DeskewToImage(f.scan, f.offset_ns, f.T_cam_lidar, f.motion, f.t_image_ns, 0.0, 1e9, &out);
  ASSERT_EQ(out.size(), f.scan.points.size());
  const SE3 T_cam_world = f.T_world_cam_image.Inverse();
  double max_err = 0;
  for (size_t k = 0; k < out.size(); ++k) {
    max_err = std::max(max_err, (out[k] - T_cam_world * f.world[k]).norm());
  }
  ::testing::Test::RecordProperty("max_error_mm", std::to_string(1e3 * max_err));
  EXPECT_LT(max_err, 0.01);  // float storage of the points: ~10 µm at 60 m

  // Without the motion, each point is off by how far the vehicle carried it between its firing
  // and the image: |Exp(ξ dt)·p − p| with dt up to 0.1 s, i.e. up to ~0.8 m here.
  std::vector<Vec3> raw;
  DeskewToImage(f.scan, f.offset_ns, f.T_cam_lidar, CameraMotion{}, f.t_image_ns, 0.0, 1e9, &raw);
  ASSERT_EQ(raw.size(), out.size());
  double max_off = 0, max_mismatch = 0;
  for (size_t k = 0; k < raw.size(); ++k) {
    const double dt =
        1e-9 * double(f.scan.t_ns + f.offset_ns - f.t_image_ns) + f.scan.points[k].time_offset;
    const Vec3 truth = T_cam_world * f.world[k];
    const double expected = (truth - f.motion.Relative(-dt) * truth).norm();
    const double off = (raw[k] - truth).norm();
    max_off = std::max(max_off, off);
    max_mismatch = std::max(max_mismatch, std::abs(off - expected));
  }
  EXPECT_GT(max_off, 0.5);
  EXPECT_LT(max_mismatch, 1e-3);
}

TEST(DeskewToImage, PointsWithoutTimeUseTheScanTimeAndRangesAreApplied) {
  // KITTI raw: every time_offset is 0, so the whole scan moves with one transform.
  const Vec6 xi = Twist(0, 0, 10.0, 0, 0.2, 0);
  CameraMotion motion;
  motion.twist_per_s = xi;
  const SE3 T_cam_lidar = test::KittiLikeTCamLidar();
  LidarScan scan;
  scan.t_ns = 500 * kMs;
  for (float r : {0.5f, 2.0f, 10.0f, 50.0f, 150.0f}) {
    LidarPoint p;
    p.x = r;
    p.y = 0.3f * r;
    p.z = -0.1f * r;
    scan.points.push_back(p);
  }
  LidarPoint bad;
  bad.x = std::numeric_limits<float>::quiet_NaN();
  scan.points.push_back(bad);
  std::vector<Vec3> out{Vec3(1, 2, 3)};  // appended to, not replaced
  const int64_t t_image = 540 * kMs, offset = -10 * kMs;
  DeskewToImage(scan, offset, T_cam_lidar, motion, t_image, 1.0, 120.0, &out);
  ASSERT_EQ(out.size(), 4u);  // 2, 10 and 50 m kept; 0.5, 150 m and NaN dropped
  EXPECT_EQ(out[0], Vec3(1, 2, 3));
  const SE3 T = motion.Relative(1e-9 * double(scan.t_ns + offset - t_image)) * T_cam_lidar;
  int k = 1;
  for (int i : {1, 2, 3}) {
    const auto& p = scan.points[i];
    EXPECT_LT((out[k++] - T * Vec3(p.x, p.y, p.z)).norm(), 1e-9);
  }
  EXPECT_THROW(DeskewToImage(scan, 0, T_cam_lidar, motion, 0, 1, 2, nullptr),
               std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::lidar
