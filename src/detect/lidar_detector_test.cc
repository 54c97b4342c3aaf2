// The classical LiDAR detector on synthetic scans cast in the test: a 32-beam sensor 1.95 m
// above a flat ground with boxes of known pose and size (cars, a bus, a motorcycle, pedestrians)
// and clutter that must not become objects (a wall, a pole, a low bin). Plus the pieces: BEV IoU,
// the ground fit, the mask vote and the option checks.
#include "detect/lidar_detector.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <numbers>
#include <random>

#include <opencv2/core.hpp>

#include "io/lidar_bin.h"
#include "testing/test_support.h"

namespace dspslam::detect {
namespace {

using geometry::Vec2;
using geometry::Vec3;
constexpr double kPi = std::numbers::pi;
constexpr double kSensorHeight = 1.95;

struct Box {
  std::string cls;  ///< "" for clutter
  Vec3 centre;      ///< LiDAR frame
  Vec3 lwh;
  double yaw = 0;
};

Detection3D AsDetection(const Box& b) {
  Detection3D d;
  d.cls = b.cls;
  d.centre = b.centre;
  d.dimensions = b.lwh;
  d.yaw = b.yaw;
  return d;
}

/// Box standing on the ground (z = −kSensorHeight) at (x, y).
Box Standing(std::string cls, double x, double y, double yaw, Vec3 lwh) {
  return {std::move(cls), Vec3(x, y, -kSensorHeight + 0.5 * lwh.z()), lwh, yaw};
}

/// Ray parameter of the first hit of origin + t·dir with an oriented box (slab method).
double HitBox(const Box& b, const Vec3& dir) {
  const double c = std::cos(b.yaw), s = std::sin(b.yaw);
  const Vec3 o = -b.centre;
  const Vec3 ol(c * o.x() + s * o.y(), -s * o.x() + c * o.y(), o.z());
  const Vec3 dl(c * dir.x() + s * dir.y(), -s * dir.x() + c * dir.y(), dir.z());
  double t0 = 0, t1 = 1e9;
  for (int a = 0; a < 3; ++a) {
    const double half = 0.5 * b.lwh(a);
    if (std::abs(dl(a)) < 1e-12) {
      if (std::abs(ol(a)) > half) return 1e18;
      continue;
    }
    double ta = (-half - ol(a)) / dl(a), tb = (half - ol(a)) / dl(a);
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return 1e18;
  }
  return t0 > 0 ? t0 : 1e18;
}

/// A rotating 32-beam LiDAR (−25° … +15°, 0.2° azimuth steps: 57 600 rays), 2 cm range noise.
std::vector<Vec3> CastScan(const std::vector<Box>& boxes, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.02);
  std::vector<Vec3> pts;
  for (int col = 0; col < 1800; ++col) {
    const double az = col * 0.2 * kPi / 180.0;
    for (int beam = 0; beam < 32; ++beam) {
      const double el = (-25.0 + beam * 40.0 / 31.0) * kPi / 180.0;
      const Vec3 dir(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      double t = dir.z() < 0 ? -kSensorHeight / dir.z() : 1e18;
      for (const Box& b : boxes) t = std::min(t, HitBox(b, dir));
      if (t > 120.0) continue;
      pts.push_back(dir * (t + noise(rng)));
    }
  }
  return pts;
}

std::vector<Box> TestScene() {
  return {
      Standing("car", 9.0, 4.0, 0.05, {4.4, 1.8, 1.5}),  // parked ahead on the right
      Standing("car", -12.0, -4.5, 0.0, {4.6, 1.9, 1.6}),
      Standing("car", 16.0, -5.0, 0.6, {4.2, 1.75, 1.45}),  // turned
      Standing("car", 4.0, -12.0, 1.5, {4.8, 1.9, 1.7}),    // side-on to the left
      Standing("car", 25.0, 4.5, -0.1, {4.5, 1.8, 1.5}),
      Standing("bus", -20.0, 5.0, 0.02, {11.5, 2.5, 3.1}),
      Standing("motorcycle", 7.0, -5.0, 0.9, {2.1, 0.75, 1.15}),
      Standing("pedestrian", 6.0, 8.0, 0.3, {0.5, 0.45, 1.75}),
      Standing("pedestrian", -6.0, -8.0, 1.2, {0.6, 0.45, 1.65}),
      Standing("", 0.0, 14.0, 0.0, {30.0, 0.3, 6.0}),   // a wall
      Standing("", 10.0, 9.0, 0.0, {0.15, 0.15, 5.0}),  // a pole
      Standing("", -3.0, 7.0, 0.0, {0.5, 0.5, 0.9}),    // a bin
  };
}

double YawError(double a, double b) {
  return std::abs(std::remainder(a - b, kPi));  // boxes are symmetric under a half turn
}

TEST(LidarDetector, SyntheticSceneRecallAndAccuracy) {
  const std::vector<Box> scene = TestScene();
  const std::vector<Vec3> pts = CastScan(scene, 3);
  LidarDetector detector;
  LidarDetectorStats stats;
  const std::vector<Detection3D> dets = detector.Detect(pts, {}, &stats);
  ASSERT_TRUE(stats.plane);
  EXPECT_NEAR(stats.plane->c, -kSensorHeight, 0.02);
  EXPECT_NEAR(stats.plane->a, 0.0, 0.002);

  std::vector<bool> used(dets.size(), false);
  int objects = 0, found = 0;
  for (const Box& b : scene) {
    if (b.cls.empty()) continue;
    ++objects;
    const Detection3D truth = AsDetection(b);
    int best = -1;
    double best_iou = 0.5;
    for (size_t j = 0; j < dets.size(); ++j) {
      const double iou = BevIoU(dets[j], truth);
      if (!used[j] && dets[j].cls == b.cls && iou >= best_iou) {
        best_iou = iou;
        best = static_cast<int>(j);
      }
    }
    SCOPED_TRACE(b.cls + " at " + std::to_string(b.centre.x()) + ", " +
                 std::to_string(b.centre.y()));
    ASSERT_GE(best, 0) << "not detected at BEV IoU >= 0.5 with its class";
    used[best] = true;
    ++found;
    const Detection3D& d = dets[best];
    // Exact boxes and 2 cm noise: the L-shape fit is good to a few centimetres and degrees on
    // the vehicles; pedestrians (a handful of columns) only get the class and a rough box.
    if (b.cls == "car" || b.cls == "bus") {
      EXPECT_LT((d.centre.head<2>() - b.centre.head<2>()).norm(), 0.35);
      EXPECT_LT(YawError(d.yaw, b.yaw), 4.0 * kPi / 180);
      EXPECT_LT(std::abs(d.dimensions.x() - b.lwh.x()), 0.7);
      EXPECT_LT(std::abs(d.dimensions.y() - b.lwh.y()), 0.3);
      EXPECT_LT(std::abs(d.dimensions.z() - b.lwh.z()), 0.35);
      // The box bottom sits on the local ground; the lowest returns near a car include its own
      // bottom edge, so it may sit a little high, more so far away where the ground is sparse.
      EXPECT_NEAR(d.centre.z() - 0.5 * d.dimensions.z(), -kSensorHeight, 0.12);
    }
  }
  EXPECT_EQ(found, objects);
  // The wall, the pole and the bin are no objects.
  int false_positives = 0;
  for (size_t j = 0; j < dets.size(); ++j) false_positives += !used[j];
  EXPECT_EQ(false_positives, 0);
}

TEST(LidarDetector, GroundPlaneTilted) {
  // A scan of a plane tilted by 3° about y plus a raised 0.15 m "sidewalk" strip: the fit
  // keeps the larger road plane.
  std::vector<Vec3> pts;
  const double slope = std::tan(3.0 * kPi / 180.0);
  for (double x = -40; x <= 40; x += 0.5) {
    for (double y = -40; y <= 40; y += 0.5) {
      const double z = -1.8 + slope * x + (y > 25 ? 0.15 : 0.0);
      pts.emplace_back(x, y, z);
    }
  }
  const auto plane = LidarDetector().FitGround(pts);
  ASSERT_TRUE(plane);
  EXPECT_NEAR(plane->a, slope, 1e-6);
  EXPECT_NEAR(plane->b, 0.0, 1e-6);
  EXPECT_NEAR(plane->c, -1.8, 1e-6);
  EXPECT_FALSE(LidarDetector().FitGround({Vec3(1, 2, 3)}));
}

TEST(LidarDetector, MaskVoteDecidesAmbiguousClusters) {
  // A motorcycle-sized cluster with every point in a "pedestrian" mask: the vote (weight 0.5)
  // outweighs the size prior; points outside the camera leave the size prior alone.
  const std::vector<Box> scene = {Standing("motorcycle", 6.0, 3.0, 0.3, {2.1, 0.75, 1.15})};
  const std::vector<Vec3> pts = CastScan(scene, 5);
  LidarDetector detector;
  const auto by_size = detector.Detect(pts);
  ASSERT_EQ(by_size.size(), 1u);
  EXPECT_EQ(by_size[0].cls, "motorcycle");
  const PointMaskClass all_pedestrian = [](const Vec3&) -> std::optional<std::string_view> {
    return std::string_view("pedestrian");
  };
  const auto voted = detector.Detect(pts, all_pedestrian);
  ASSERT_EQ(voted.size(), 1u);
  EXPECT_EQ(voted[0].cls, "pedestrian");
  const PointMaskClass unseen = [](const Vec3&) -> std::optional<std::string_view> {
    return std::nullopt;
  };
  EXPECT_EQ(detector.Detect(pts, unseen)[0].cls, "motorcycle");
}

TEST(LidarDetector, PointMaskClassProjectsThroughTheCamera) {
  camera::CameraOptions co;
  co.width = 200;
  co.height = 100;
  co.fx = co.fy = 100;
  co.cx = 99.5;
  co.cy = 49.5;
  std::shared_ptr<const camera::CameraModel> cam = camera::MakeCamera(co);
  // LiDAR x forward, y left, z up → camera x right, y down, z forward.
  geometry::Mat3 R;
  R << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  const geometry::SE3 T_cam_lidar(R, Vec3::Zero());
  std::vector<Detection2D> dets(2);
  dets[0].cls = "car";
  dets[0].score = 0.9;
  dets[0].mask = cv::Mat(100, 200, CV_8U, cv::Scalar(0));
  dets[0].mask(cv::Rect(100, 0, 100, 100)).setTo(255);  // right half
  dets[1].cls = "bus";
  dets[1].score = 0.5;  // under the car where they overlap
  dets[1].box = cv::Rect2d(49.5, -0.5, 100, 100);
  const PointMaskClass f = MakePointMaskClass(cam, T_cam_lidar, dets);
  EXPECT_EQ(f(Vec3(10, -2, 0)).value(), "car");  // right of the axis
  EXPECT_EQ(f(Vec3(10, 1, 0)).value(), "bus");   // left, inside the box
  EXPECT_EQ(f(Vec3(10, 8, 0)).value(), "");      // left edge, no detection
  EXPECT_FALSE(f(Vec3(-10, 0, 0)));              // behind the camera
  EXPECT_FALSE(f(Vec3(10, 40, 0)));              // outside the image
}

TEST(BevIoU, KnownOverlaps) {
  Detection3D a;
  a.dimensions = Vec3(2, 2, 1);
  Detection3D b = a;
  EXPECT_NEAR(BevIoU(a, b), 1.0, 1e-12);
  b.yaw = kPi / 2;  // a square turned by 90° is itself
  EXPECT_NEAR(BevIoU(a, b), 1.0, 1e-12);
  b.yaw = 0;
  b.centre = Vec3(1, 0, 5);  // half overlap (height ignored): 2 / (4 + 4 − 2)
  EXPECT_NEAR(BevIoU(a, b), 1.0 / 3.0, 1e-12);
  b.yaw = kPi / 4;
  b.centre = Vec3::Zero();  // square vs the same square at 45°: octagon 8(√2 − 1)
  const double inter = 8 * (std::sqrt(2.0) - 1);
  EXPECT_NEAR(BevIoU(a, b), inter / (8 - inter), 1e-9);
  b.centre = Vec3(5, 0, 0);
  EXPECT_EQ(BevIoU(a, b), 0.0);
  b.dimensions = Vec3::Zero();
  EXPECT_EQ(BevIoU(a, b), 0.0);
}

TEST(Iou3D, FootprintTimesHeightOverlap) {
  Detection3D a;
  a.dimensions = Vec3(2, 2, 2);
  Detection3D b = a;
  EXPECT_NEAR(Iou3D(a, b), 1.0, 1e-12);
  b.centre = Vec3(1, 0, 0);  // half the footprint, all the height: 4 / (8 + 8 − 4)
  EXPECT_NEAR(Iou3D(a, b), 1.0 / 3.0, 1e-12);
  b.centre = Vec3(1, 0, 1);  // and half the height: 2 / (8 + 8 − 2)
  EXPECT_NEAR(Iou3D(a, b), 2.0 / 14.0, 1e-12);
  EXPECT_NEAR(BevIoU(a, b), 1.0 / 3.0, 1e-12);  // the bird's eye view ignores the height
  b.centre = Vec3(0, 0, 2.5);                   // above it: no volume in common
  EXPECT_EQ(Iou3D(a, b), 0.0);
  b.centre = Vec3::Zero();
  b.dimensions = Vec3(2, 2, 0);
  EXPECT_EQ(Iou3D(a, b), 0.0);
}

TEST(LidarDetectorOptions, CheckNamesTheField) {
  LidarDetectorOptions o;
  EXPECT_NO_THROW(o.Check());
  o.min_range = 60;
  try {
    o.Check();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("min_range"), std::string::npos);
  }
  o = LidarDetectorOptions();
  o.classes[0].typical_lwh.x() = 10;
  try {
    LidarDetector d(o);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("classes.car"), std::string::npos);
  }
  o = LidarDetectorOptions();
  o.mask_vote_weight = 2;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

// Real HDL-64E scan (KITTI raw, frame 40 of ../shared/data/kitti_raw_0052_78: a traffic queue
// under a bridge). The expected places were measured on the scan's points (non-ground: more than
// 0.3 m above the plane z = 0.017 x − 0.001 y − 1.811 the detector fits there):
//  - the grey VW straight ahead: points at x 5.05 … 8.07, y −1.06 … 0.50 (its rear face at 5.05 m;
//    the hood is hidden behind the roof). A 4.2–4.8 m car there has its centre at x ≈ 5.05 + 2.2,
//    y ≈ −0.28;
//  - the tanker on the right: its left side at x 3.17 … 12.96, y −2.46 (to −5.0 with the wheels
//    and the frame), up to the top of the field of view (2.2 m above the road there: the HDL-64E
//    sees at most 2° up);
//  - a thin post at (8.03, 0.57), 11 points 1.0–1.1 m above the ground (the rest hidden by the VW).
// Before the field-of-view, post and density checks the tanker was dropped (too low for a bus),
// the post was a motorcycle and far posts became buses and pedestrians.
TEST(LidarDetectorKitti, Frame40QueueUnderTheBridge) {
  DSPSLAM_SHARED_DATA_OR_SKIP(root, "kitti_raw_0052_78");
  std::vector<Vec3> points;
  for (const lidar::LidarPoint& p :
       io::ReadLidarBin(root / "velodyne_points/data/0000000040.bin", io::kKittiFloatsPerPoint)) {
    points.emplace_back(p.x, p.y, p.z);
  }
  const LidarDetector detector;
  LidarDetectorStats stats;
  const std::vector<Detection3D> boxes = detector.Detect(points, {}, &stats);
  ASSERT_TRUE(stats.plane.has_value());
  // The sensor is 1.73 m above the road.
  EXPECT_NEAR(stats.plane->c, -1.73, 0.15);
  ASSERT_TRUE(stats.ceiling.has_value());

  const Vec3 vw_rear(5.05, -0.28, 0);
  const Detection3D* vw = nullptr;
  for (const Detection3D& d : boxes) {
    if (d.cls == "car" &&
        (d.centre.head<2>() - Vec2(vw_rear.x() + 2.2, vw_rear.y())).norm() < 1.0) {
      vw = &d;
    }
  }
  ASSERT_NE(vw, nullptr) << "no car box within 1 m of the car ahead";
  // Completed away from the sensor: the near edge stays at the rear face.
  double near_x = 1e9;
  for (const geometry::Vec2& c : vw->FootprintCorners()) near_x = std::min(near_x, c.x());
  EXPECT_NEAR(near_x, vw_rear.x(), 0.4);

  const Detection3D* tanker = nullptr;
  for (const Detection3D& d : boxes) {
    if (d.cls == "bus" && d.Contains(Vec3(8.0, -3.2, -1.0), 0.2) &&
        d.Contains(Vec3(4.0, -3.2, -1.0), 0.5)) {
      tanker = &d;
    }
  }
  ASSERT_NE(tanker, nullptr) << "the tanker on the right is not a large vehicle";
  EXPECT_GE(tanker->dimensions.x(), 8.0);
  EXPECT_NEAR(tanker->centre.y(), -3.8, 0.6);

  for (const Detection3D& d : boxes) {
    SCOPED_TRACE(d.cls + " at " + std::to_string(d.centre.x()) + ", " +
                 std::to_string(d.centre.y()));
    // No pedestrian (or anything small) on the post.
    if (d.cls == "pedestrian" || d.cls == "motorcycle") {
      EXPECT_GT((d.centre.head<2>() - Vec2(8.03, 0.57)).norm(), 1.5);
    }
    // Nothing above the vehicles (the bridge, trees): box tops at most 4.2 m above the road.
    const double ground =
        stats.plane->a * d.centre.x() + stats.plane->b * d.centre.y() + stats.plane->c;
    EXPECT_LE(d.centre.z() + 0.5 * d.dimensions.z() - ground, 4.2);
    // The posts, pillars and trees beside the road (15–35 m to the side) are no objects.
    EXPECT_LT(std::abs(d.centre.y()), 15.0);
  }
  // Every box of this scan is a vehicle: there is nobody on foot in the queue.
  for (const Detection3D& d : boxes) EXPECT_NE(d.cls, "pedestrian");
}

}  // namespace
}  // namespace dspslam::detect
