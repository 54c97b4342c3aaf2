#include "eval/lidar_odometry.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "eval/trajectory_metrics.h"
#include "io/sequence.h"
#include "testing/test_support.h"

namespace dspslam::eval {
namespace {

using geometry::SE3;
using geometry::Vec3;
using Points = std::vector<Vec3>;

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kInf = std::numeric_limits<double>::infinity();

// ---- a small ray-cast world: ground plane z = 0, yawed boxes, vertical poles -----------------

struct Box {
  Vec3 center;
  Vec3 half;                     // half extents along the box's own x, y, z
  double yaw = 0.0;              // about world z
  Vec3 velocity = Vec3::Zero();  // world metres per scan (zero: static)
};

struct Pole {
  double x = 0, y = 0, radius = 0.15, height = 6.0;
};

struct World {
  std::vector<Box> boxes;
  std::vector<Pole> poles;
};

// Distance along the unit ray o + s d to the box at scan k, or +inf.
double HitBox(const Box& box, int k, const Vec3& o, const Vec3& d) {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(box.yaw, Vec3::UnitZ()).toRotationMatrix();
  const Vec3 c = box.center + static_cast<double>(k) * box.velocity;
  const Vec3 ol = R.transpose() * (o - c), dl = R.transpose() * d;
  double lo = 0.0, hi = kInf;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(dl[a]) < 1e-12) {
      if (std::abs(ol[a]) > box.half[a]) return kInf;
      continue;
    }
    double t0 = (-box.half[a] - ol[a]) / dl[a], t1 = (box.half[a] - ol[a]) / dl[a];
    if (t0 > t1) std::swap(t0, t1);
    lo = std::max(lo, t0);
    hi = std::min(hi, t1);
    if (lo > hi) return kInf;
  }
  return lo > 0.0 ? lo : kInf;
}

double HitPole(const Pole& pole, const Vec3& o, const Vec3& d) {
  const double ox = o.x() - pole.x, oy = o.y() - pole.y;
  const double a = d.x() * d.x() + d.y() * d.y();
  if (a < 1e-12) return kInf;
  const double b = 2.0 * (ox * d.x() + oy * d.y());
  const double c = ox * ox + oy * oy - pole.radius * pole.radius;
  const double disc = b * b - 4.0 * a * c;
  if (disc < 0.0) return kInf;
  const double s = (-b - std::sqrt(disc)) / (2.0 * a);
  if (s <= 0.0) return kInf;
  const double z = o.z() + s * d.z();
  return z >= 0.0 && z <= pole.height ? s : kInf;
}

struct SimScan {
  Points points;  // sensor frame
  int moving_hits = 0;
};

// A 32-beam spinning LiDAR (elevations -22..+4 deg, 0.5 deg azimuth steps), instantaneous
// sweep, 1 cm range noise, returns up to 80 m.
SimScan Scan(const World& world, const SE3& T_world_lidar, int k, std::mt19937_64* rng) {
  std::normal_distribution<double> noise(0.0, 0.01);
  SimScan out;
  const Vec3 o = T_world_lidar.translation();
  constexpr int kBeams = 32, kAzimuths = 720;
  for (int b = 0; b < kBeams; ++b) {
    const double el = (-22.0 + 26.0 * b / (kBeams - 1)) * kDeg;
    for (int a = 0; a < kAzimuths; ++a) {
      const double az = 2.0 * std::numbers::pi * a / kAzimuths;
      const Vec3 dl(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      const Vec3 d = T_world_lidar.rotation() * dl;
      double best = d.z() < -1e-9 ? -o.z() / d.z() : kInf;
      bool moving = false;
      for (const Box& box : world.boxes) {
        const double s = HitBox(box, k, o, d);
        if (s < best) {
          best = s;
          moving = box.velocity.squaredNorm() > 0.0;
        }
      }
      for (const Pole& pole : world.poles) {
        const double s = HitPole(pole, o, d);
        if (s < best) {
          best = s;
          moving = false;
        }
      }
      if (best > 80.0) continue;
      out.points.push_back((best + noise(*rng)) * dl);
      if (moving) ++out.moving_hits;
    }
  }
  return out;
}

// A street: buildings with gaps on both sides, parked cars, poles; optionally vehicles moving
// along the street (one in the ego's direction at a similar speed, the hardest case).
World Street(bool with_moving) {
  World w;
  for (int i = 0; i < 6; ++i) {
    const double x = -10.0 + 12.0 * i;
    w.boxes.push_back({Vec3(x, 17.0, 5.0), Vec3(4.0, 3.0, 5.0), 0.0, Vec3::Zero()});
    w.boxes.push_back({Vec3(x + 5.0, -15.0, 4.0), Vec3(3.5, 3.0, 4.0), 0.1, Vec3::Zero()});
  }
  const double parked[][2] = {{6, -6.5}, {17, 9}, {25, -6.5}, {33, 11}, {-3, 7}};
  for (const auto& p : parked) {
    w.boxes.push_back({Vec3(p[0], p[1], 0.75), Vec3(2.25, 0.9, 0.75), 0.05, Vec3::Zero()});
  }
  for (int i = 0; i < 8; ++i) {
    w.poles.push_back({-4.0 + 7.0 * i, (i % 2 ? 7.5 : -8.0), 0.15, 6.0});
  }
  if (with_moving) {
    w.boxes.push_back({Vec3(9.0, -3.0, 1.2), Vec3(3.0, 1.1, 1.2), 0.0, Vec3(0.9, 0.05, 0.0)});
    w.boxes.push_back({Vec3(40.0, 4.0, 0.8), Vec3(2.3, 0.9, 0.8), 0.2, Vec3(-1.0, -0.2, 0.0)});
    w.boxes.push_back({Vec3(-6.0, -3.5, 0.8), Vec3(2.3, 0.9, 0.8), 0.0, Vec3(1.1, 0.1, 0.0)});
  }
  return w;
}

// 1 m forward per scan, turning left by 1 deg per scan; sensor 1.73 m above the ground.
std::vector<SE3> Trajectory(int n) {
  std::vector<SE3> poses;
  SE3 T(Eigen::Matrix3d::Identity(), Vec3(0, 0, 1.73));
  const SE3 step(Eigen::AngleAxisd(1.0 * kDeg, Vec3::UnitZ()).toRotationMatrix(), Vec3(1, 0, 0));
  for (int k = 0; k < n; ++k) {
    poses.push_back(T);
    T = T * step;
  }
  return poses;
}

struct SimSequence {
  std::vector<SE3> gt;  // T_world_lidar
  std::vector<Points> scans;
  double moving_fraction = 0.0;
};

SimSequence Simulate(bool with_moving, int n = 20) {
  const World world = Street(with_moving);
  std::mt19937_64 rng(7);
  SimSequence seq;
  seq.gt = Trajectory(n);
  long total = 0, moving = 0;
  for (int k = 0; k < n; ++k) {
    SimScan s = Scan(world, seq.gt[static_cast<std::size_t>(k)], k, &rng);
    total += static_cast<long>(s.points.size());
    moving += s.moving_hits;
    seq.scans.push_back(std::move(s.points));
  }
  seq.moving_fraction = static_cast<double>(moving) / static_cast<double>(total);
  return seq;
}

double AngleDeg(const SE3& a, const SE3& b) {
  return geometry::RotationAngle(a.rotation().transpose() * b.rotation()) / kDeg;
}

// End-point translation error of LidarOdometry over the sequence (m), and its path length.
std::pair<double, double> EndError(const SimSequence& seq, const IcpOptions& options) {
  const std::vector<SE3> est = LidarOdometry(seq.scans, options);
  const SE3 gt_end = seq.gt.front().Inverse() * seq.gt.back();
  std::vector<SE3> gt;
  for (const SE3& T : seq.gt) gt.push_back(seq.gt.front().Inverse() * T);
  return {(est.back().translation() - gt_end.translation()).norm(), PathLength(gt)};
}

void ExpectRecovers(const SimSequence& seq) {
  LidarOdometryStats stats;
  const std::vector<SE3> est = LidarOdometry(seq.scans, {}, &stats);
  ASSERT_EQ(est.size(), seq.scans.size());
  EXPECT_EQ(stats.failed_alignments, 0);
  const SE3 T0_inv = seq.gt.front().Inverse();
  std::vector<SE3> gt;
  for (const SE3& T : seq.gt) gt.push_back(T0_inv * T);
  const double length = PathLength(gt);
  double max_t = 0.0, max_r = 0.0;
  for (std::size_t k = 0; k < gt.size(); ++k) {
    max_t = std::max(max_t, (est[k].translation() - gt[k].translation()).norm());
    max_r = std::max(max_r, AngleDeg(est[k], gt[k]));
  }
  const double end_t = (est.back().translation() - gt.back().translation()).norm();
  const double end_r = AngleDeg(est.back(), gt.back());
  std::printf(
      "path %.2f m, end error %.4f m (%.3f %%), %.4f deg; max %.4f m, %.4f deg; "
      "keyframes %d\n",
      length, end_t, 100.0 * end_t / length, end_r, max_t, max_r, stats.keyframes);
  EXPECT_LT(end_t, 0.01 * length);
  EXPECT_LT(end_r, 0.5);
  EXPECT_LT(max_t, 0.01 * length);
  EXPECT_LT(max_r, 0.5);
}

TEST(LidarOdometryTest, RecoversSyntheticTrajectoryInStaticScene) {
  const SimSequence seq = Simulate(false);
  EXPECT_EQ(seq.moving_fraction, 0.0);
  ExpectRecovers(seq);
}

TEST(LidarOdometryTest, RecoversSyntheticTrajectoryWithMovingVehicles) {
  const SimSequence seq = Simulate(true);
  std::printf("moving points: %.1f %%\n", 100.0 * seq.moving_fraction);
  EXPECT_GT(seq.moving_fraction, 0.07);  // the test is only meaningful with enough of them
  ExpectRecovers(seq);
}

TEST(LidarOdometryTest, RobustKernelIsWhatRejectsTheMovers) {
  // The same sequence with plain least squares (the fine gate still drops gross outliers): the
  // movers pull the estimate off by more than twice as much.
  const SimSequence seq = Simulate(true);
  IcpOptions plain;
  plain.kernel = IcpKernel::kNone;
  const auto [plain_error, length] = EndError(seq, plain);
  const auto [robust_error, unused] = EndError(seq, {});
  std::printf("end error: least squares %.3f m, Tukey %.3f m (path %.1f m)\n", plain_error,
              robust_error, length);
  EXPECT_GT(plain_error, 2.0 * robust_error);
  EXPECT_LT(robust_error, 0.01 * length);
}

TEST(LidarOdometryTest, AlignScansRecoversPerturbedTransform) {
  const SimSequence seq = Simulate(false, 4);
  // Target scan 0, source scan 3: 3 m and 3 deg apart, started 0.5 m and 2 deg off.
  const SE3 truth = seq.gt[0].Inverse() * seq.gt[3];
  geometry::Vec6 perturbation;
  perturbation << 0.4, -0.25, 0.1, 0.5 * kDeg, -0.5 * kDeg, 2.0 * kDeg;
  const SE3 initial = SE3::Exp(perturbation) * truth;
  const std::optional<SE3> T = AlignScans(seq.scans[3], seq.scans[0], initial);
  ASSERT_TRUE(T.has_value());
  EXPECT_LT((T->translation() - truth.translation()).norm(), 0.02);
  EXPECT_LT(AngleDeg(*T, truth), 0.1);
  // The initial guess was clearly wrong, so this is not the identity passing through.
  EXPECT_GT((initial.translation() - truth.translation()).norm(), 0.3);
}

TEST(LidarOdometryTest, AlignScansReturnsNulloptForTooFewPoints) {
  const SimSequence seq = Simulate(false, 2);
  Points few(seq.scans[1].begin(), seq.scans[1].begin() + 20);
  EXPECT_FALSE(AlignScans(few, seq.scans[0], SE3()).has_value());
  EXPECT_FALSE(AlignScans(seq.scans[1], Points{}, SE3()).has_value());
}

TEST(LidarOdometryTest, AlignScansReturnsNulloptForAPlane) {
  // Only the ground: translation in the plane and yaw are unobservable.
  const World empty;
  std::mt19937_64 rng(3);
  const std::vector<SE3> gt = Trajectory(2);
  const Points target = Scan(empty, gt[0], 0, &rng).points;
  const Points source = Scan(empty, gt[1], 1, &rng).points;
  ASSERT_GT(target.size(), 1000u);
  EXPECT_FALSE(AlignScans(source, target, SE3()).has_value());
}

TEST(LidarOdometryTest, VoxelDownsampleAveragesPerVoxel) {
  const Points in = {Vec3(0.1, 0.1, 0.1), Vec3(0.3, 0.3, 0.3), Vec3(1.2, 0.1, 0.1),
                     Vec3(-0.1, 0.1, 0.1)};
  const Points out = VoxelDownsample(in, 0.5);
  ASSERT_EQ(out.size(), 3u);
  EXPECT_TRUE(out[0].isApprox(Vec3(0.2, 0.2, 0.2)));
  EXPECT_TRUE(out[1].isApprox(Vec3(1.2, 0.1, 0.1)));
  EXPECT_TRUE(out[2].isApprox(Vec3(-0.1, 0.1, 0.1)));
  EXPECT_THROW(VoxelDownsample(in, 0.0), std::invalid_argument);
}

TEST(LidarOdometryTest, OptionsCheckNamesTheField) {
  const auto message = [](IcpOptions o) {
    try {
      o.Check();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(message({}), "");
  IcpOptions o;
  o.voxel_size = 0.0;
  EXPECT_NE(message(o).find("voxel_size"), std::string::npos);
  o = {};
  o.max_range = o.min_range;
  EXPECT_NE(message(o).find("max_range"), std::string::npos);
  o = {};
  o.max_correspondence_distances = {};
  EXPECT_NE(message(o).find("max_correspondence_distances"), std::string::npos);
  o = {};
  o.kernel_scale = -1.0;
  EXPECT_NE(message(o).find("kernel_scale"), std::string::npos);
  o = {};
  o.submap_keyframes = 0;
  EXPECT_NE(message(o).find("submap_keyframes"), std::string::npos);
  o = {};
  o.min_correspondences = 2;
  EXPECT_THROW(LidarOdometry({}, o), std::invalid_argument);
}

// ---- real data: KITTI raw 0052, 78 scans, the ego car creeping forward in a traffic queue ----

TEST(LidarOdometryTest, KittiRawTrafficQueueIsPlausible) {
  DSPSLAM_SHARED_DATA_OR_SKIP(root, "kitti_raw_0052_78");
  const auto sequence = io::OpenKittiRaw(root);
  const io::SequenceInfo& info = sequence->info();
  ASSERT_EQ(info.num_scans(), 78);
  ASSERT_TRUE(info.settings.lidar.has_value());
  std::vector<Points> scans;
  for (int i = 0; i < info.num_scans(); ++i) {
    const lidar::LidarScan scan = sequence->ReadScan(i);
    Points points;
    points.reserve(scan.points.size());
    for (const lidar::LidarPoint& p : scan.points) points.emplace_back(p.x, p.y, p.z);
    scans.push_back(std::move(points));
  }
  LidarOdometryStats stats;
  const std::vector<SE3> poses = LidarOdometry(scans, {}, &stats);
  ASSERT_EQ(poses.size(), scans.size());

  const double length = PathLength(poses);
  const Vec3 end = poses.back().translation();
  const double rotation_deg = geometry::RotationAngle(poses.back().rotation()) / kDeg;
  const SE3 T_cam_lidar = info.settings.lidar->T_cam_lidar;
  const Vec3 end_cam = (T_cam_lidar * poses.back() * T_cam_lidar.Inverse()).translation();
  std::printf(
      "KITTI 0052: path %.3f m, end (lidar0) %.3f %.3f %.3f m, end (cam2 of scan 0) "
      "%.3f %.3f %.3f m, rotation %.3f deg, keyframes %d, failed %d\n",
      length, end.x(), end.y(), end.z(), end_cam.x(), end_cam.y(), end_cam.z(), rotation_deg,
      stats.keyframes, stats.failed_alignments);
  std::printf("per-step translation (lidar0 frame) dx dy dz:\n");
  double min_dx = kInf;
  for (std::size_t k = 1; k < poses.size(); ++k) {
    const Vec3 d = poses[k].translation() - poses[k - 1].translation();
    min_dx = std::min(min_dx, d.x());
    std::printf("  %2zu %+.4f %+.4f %+.4f\n", k, d.x(), d.y(), d.z());
  }
  RecordProperty("path_length_m", std::to_string(length));
  RecordProperty("end_lidar0_m", std::to_string(end.x()) + " " + std::to_string(end.y()) + " " +
                                     std::to_string(end.z()));
  RecordProperty("end_cam2_m", std::to_string(end_cam.x()) + " " + std::to_string(end_cam.y()) +
                                   " " + std::to_string(end_cam.z()));

  EXPECT_EQ(stats.failed_alignments, 0);
  EXPECT_GT(length, 2.0);
  EXPECT_LT(length, 10.0);
  EXPECT_GT(end.x(), 0.9 * end.norm());  // mostly forward
  EXPECT_LT(std::abs(end.y()), 1.0);     // lateral
  EXPECT_LT(std::abs(end.z()), 0.5);
  EXPECT_LT(rotation_deg, 10.0);
  EXPECT_GT(min_dx, -0.02);  // forward progress scan after scan (a few mm of jitter allowed)
  // The camera looks forward: the same motion is along +z in the camera frame.
  EXPECT_GT(end_cam.z(), 0.9 * end_cam.norm());
}

}  // namespace
}  // namespace dspslam::eval
