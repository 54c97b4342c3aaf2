#include "objects/object_front_end.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "camera/camera_test_util.h"
#include "camera/pinhole.h"
#include "shape/decoder_training.h"
#include "shape/sdf_decoder.h"
#include "testing/test_support.h"

namespace dspslam::objects {
namespace {

using geometry::SE3;
using geometry::Vec3;

// LiDAR (x forward, y left, z up, 1.7 m above the road) into the camera (x right, y down, z
// forward) at the same place.
SE3 CameraFromLidar() {
  geometry::Mat3 R;
  R << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  return SE3(R, Vec3::Zero());
}

// A class's mean shape in metres (object frame: x forward, z up, centred on its box), scaled
// to a length: what LiDAR returns lie on.
struct Surface {
  shape::Mesh mesh;
  Vec3 dimensions;
};

Surface ClassSurface(const std::string& cls, float length_m) {
  const shape::SdfDecoder decoder =
      shape::SdfDecoder::Load(testing::SourceDir() / "models" / (cls + ".dsdf"));
  Surface s{shape::DecoderMesh(decoder, decoder.mean_code(), 32), Vec3::Zero()};
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e9f), hi = -lo;
  for (const Eigen::Vector3f& v : s.mesh.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  const float scale = length_m / (hi.x() - lo.x());
  for (Eigen::Vector3f& v : s.mesh.vertices) v = (v - 0.5f * (lo + hi)) * scale;
  s.dimensions = ((hi - lo) * scale).cast<double>();
  return s;
}

// A car standing on the road at (x, y) of the LiDAR frame, heading `yaw`, as the 3D detector
// reports it, and LiDAR returns on the faces of its surface that the sensor sees.
struct Car {
  detect::Detection3D box;
  std::vector<Vec3> points_lidar;
};

Car MakeCar(const Surface& surface, double x, double y, double yaw, std::mt19937* rng,
            const std::string& cls = "car", double keep_share = 0.15) {
  Car car;
  car.box.cls = cls;
  car.box.score = 0.9;
  car.box.dimensions = surface.dimensions;
  car.box.centre = Vec3(x, y, -1.7 + 0.5 * surface.dimensions.z());
  car.box.yaw = yaw;
  const Eigen::AngleAxisd R(yaw, Vec3::UnitZ());
  std::normal_distribution<double> noise(0.0, 0.01);
  std::uniform_real_distribution<double> keep(0.0, 1.0);
  for (const Eigen::Vector3i& t : surface.mesh.triangles) {
    const Vec3 a = surface.mesh.vertices[t[0]].cast<double>();
    const Vec3 b = surface.mesh.vertices[t[1]].cast<double>();
    const Vec3 c = surface.mesh.vertices[t[2]].cast<double>();
    const Vec3 p = R * ((a + b + c) / 3.0) + car.box.centre;
    const Vec3 normal = R * (b - a).cross(c - a);
    // Faces the sensor, above the ground clearance, and a share of them (about 400 of a car).
    if (normal.dot(p) >= 0 || p.z() < -1.5 || keep(*rng) > keep_share) continue;
    car.points_lidar.push_back(p + Vec3(noise(*rng), noise(*rng), noise(*rng)));
  }
  return car;
}

class FrontEndTest : public ::testing::Test {
 protected:
  FrontEndTest()
      : camera_(std::make_shared<camera::Pinhole>(
            camera::Pinhole::Ideal(700, 700, 639.5, 191.5, 1280, 384))) {
    objects_.decoder_dir = testing::SourceDir().string();
    options_.pool.workers = 0;  // synchronous: every task has finished when a keyframe returns
  }

  KeyframeObjectsInput Keyframe(int index, const Car& car) const {
    KeyframeObjectsInput in;
    in.keyframe = static_cast<map::KeyframeId>(index + 1);
    in.frame_index = index;
    for (const Vec3& p : car.points_lidar) in.points_cam.push_back(T_cam_lidar_ * p);
    in.detections_3d = std::vector<detect::Detection3D>{car.box};
    return in;
  }

  std::shared_ptr<const camera::CameraModel> camera_;
  SE3 T_cam_lidar_ = CameraFromLidar();
  Surface surface_ = ClassSurface("car", 4.4f);
  ObjectsOptions objects_;
  FrontEndOptions options_;
};

// A car passing at 2.7 m a keyframe, missed by the 3D detector in two keyframes (its points are
// still there): when it is detected again it is 8.1 m from its last box, beyond the car's r_c
// (4.8 m), and only the constant-velocity prediction finds it; otherwise it becomes a second
// object.
TEST_F(FrontEndTest, MovingCarMissedTwiceIsFoundWhereItHasGone) {
  map::Map map;
  ObjectFrontEnd front_end(camera_, T_cam_lidar_, objects_, options_, &map);
  std::mt19937 rng(11);
  for (int i = 0; i < 7; ++i) {
    KeyframeObjectsInput in = Keyframe(i, MakeCar(surface_, 12.0 + 2.7 * i, 4.0, 0.0, &rng));
    if (i == 3 || i == 4) in.detections_3d = std::vector<detect::Detection3D>{};
    front_end.ProcessKeyframe(in);
  }
  front_end.Finish();
  ASSERT_EQ(map.Objects().size(), 1u);
  EXPECT_TRUE(map.Objects()[0].moving);
  EXPECT_EQ(map.Objects()[0].observations.size(), 5u);
}

// A car driving along the LiDAR's x axis: once it has moved farther than a static object is
// re-detected it is flagged moving, and it faces the way it moves even when its box says the
// opposite (the classical detector's L-shape box does not know front from back).
TEST_F(FrontEndTest, MovingObjectFacesItsMotion) {
  const Vec3 forward_world = (T_cam_lidar_.rotation() * Vec3::UnitX());
  for (const double box_yaw : {0.0, std::numbers::pi}) {
    map::Map map;
    ObjectFrontEnd front_end(camera_, T_cam_lidar_, objects_, options_, &map);
    std::mt19937 rng(7);
    front_end.ProcessKeyframe(Keyframe(0, MakeCar(surface_, 12.0, 4.0, box_yaw, &rng)));
    ASSERT_EQ(map.Objects().size(), 1u);
    EXPECT_FALSE(map.Objects()[0].moving);
    // 1.6 m on: farther than min(1 m, 0.4 r_c) and within the footprint gate (l_c / 2).
    front_end.ProcessKeyframe(Keyframe(1, MakeCar(surface_, 13.6, 4.0, box_yaw, &rng)));
    front_end.Finish();
    ASSERT_EQ(map.Objects().size(), 1u) << "yaw " << box_yaw;
    const map::MapObject o = map.Objects()[0];
    EXPECT_TRUE(o.moving) << "yaw " << box_yaw;
    const Vec3 heading = o.T_world_obj.rotation().col(0);
    EXPECT_GT(heading.dot(forward_world), 0.99) << "yaw " << box_yaw;
    EXPECT_NEAR((o.T_world_obj.translation() -
                 T_cam_lidar_ * Vec3(13.6, 4.0, -1.7 + 0.5 * surface_.dimensions.z()))
                    .norm(),
                0, 1e-9);
  }
}

// A pedestrian walking 0.55 m a keyframe along the LiDAR's x axis (the fisheye preset's
// walkers) overlaps its last box with its new one. Those points are its own: it is not held to
// the footprint gate (±0.3 m along) as a standing one is, so it stays one object, flagged
// moving, instead of a new object in every keyframe.
TEST_F(FrontEndTest, WalkingPedestrianStaysOneObject) {
  const Surface walker = ClassSurface("pedestrian", 0.8f);
  map::Map map;
  ObjectFrontEnd front_end(camera_, T_cam_lidar_, objects_, options_, &map);
  std::mt19937 rng(5);
  for (int i = 0; i < 4; ++i) {
    const Car p = MakeCar(walker, 8.0 + 0.55 * i, 2.0, 0.0, &rng, "pedestrian", 1.0);
    ASSERT_GE(p.points_lidar.size(), 40u);
    front_end.ProcessKeyframe(Keyframe(i, p));
  }
  front_end.Finish();
  ASSERT_EQ(map.Objects().size(), 1u);
  EXPECT_TRUE(map.Objects()[0].moving);
  EXPECT_EQ(map.Objects()[0].observations.size(), 4u);
}

// A parked car seen in 12 keyframes: a task every refine_every (2) observations, 6 in all. The
// first fits pose and shape from the box; so does the one whose views first reach max_views
// (4), once; the other four refine the pose with the code fixed.
TEST_F(FrontEndTest, PoseAndShapeFitOnceAtMaxViewsThenRefinements) {
  map::Map map;
  ObjectFrontEnd front_end(camera_, T_cam_lidar_, objects_, options_, &map);
  std::mt19937 rng(3);
  for (int i = 0; i < 12; ++i)
    front_end.ProcessKeyframe(Keyframe(i, MakeCar(surface_, 12, 4, 0.0, &rng)));
  front_end.Finish();
  ASSERT_EQ(map.Objects().size(), 1u);
  EXPECT_FALSE(map.Objects()[0].moving);
  EXPECT_TRUE(map.Objects()[0].reconstructed);
  const FrontEndStats stats = front_end.stats();
  EXPECT_EQ(stats.reconstructions, 6);
  EXPECT_EQ(stats.refinement_tasks, 4);
  // Object latency is the mapper's time on objects, one figure per keyframe; in SR it holds the
  // inline reconstructions (their compute time is measured inside it).
  ASSERT_EQ(stats.object_latency_ms.size(), 12u);
  ASSERT_EQ(stats.object_compute_ms.size(), 6u);
  double latency = 0, compute = 0;
  for (double ms : stats.object_latency_ms) latency += ms;
  for (double ms : stats.object_compute_ms) compute += ms;
  EXPECT_GE(latency, compute);
  EXPECT_EQ(stats.result_latency_ms.size(), 6u);
}

// A fisheye sees a car 84° to the side (lying along the bearing, so it spans about 80–88°).
// The virtual pinhole of the camera's own focal length covers ±59° and one of 140° ±70°, so all
// its points fall outside them and it never matches its mask; the default three pinholes of
// 100° (the side ones turned by ±60°, covering ±110°) take them, and the render term's rays,
// made in the turned pinhole and turned back, fit the car where it is.
TEST_F(FrontEndTest, FisheyeMasksAreMatchedInThePeriphery) {
  const std::shared_ptr<const camera::CameraModel> fisheye =
      camera::MakeCamera(camera::test::FisheyeOptions());
  const double bearing = 84.0 * std::numbers::pi / 180.0;
  std::mt19937 rng(5);
  const Car car = MakeCar(surface_, 10 * std::cos(bearing), 10 * std::sin(bearing), bearing, &rng);
  KeyframeObjectsInput in = Keyframe(0, car);
  detect::Detection2D mask{
      "car", 0.9, {}, cv::Mat::zeros(fisheye->height(), fisheye->width(), CV_8U)};
  for (const Vec3& p : in.points_cam) {
    if (const auto uv = fisheye->Project(p)) {
      cv::circle(mask.mask, cv::Point(static_cast<int>(uv->x()), static_cast<int>(uv->y())), 8, 255,
                 cv::FILLED);
    }
  }
  mask.box = cv::boundingRect(mask.mask);
  ASSERT_GT(cv::countNonZero(mask.mask), 500);
  in.detections_2d = {mask};
  options_.require_mask = true;
  struct Config {
    double fov_deg, turn_deg;
    size_t objects;
  };
  for (const Config c : {Config{0, 0, 0}, Config{140, 0, 0}, Config{100, 60, 1}}) {
    options_.mask_fov_deg = c.fov_deg;
    options_.mask_turn_deg = c.turn_deg;
    map::Map map;
    ObjectFrontEnd front_end(fisheye, T_cam_lidar_, objects_, options_, &map);
    front_end.ProcessKeyframe(in);
    front_end.Finish();
    ASSERT_EQ(map.Objects().size(), c.objects) << "field of view " << c.fov_deg;
    if (c.objects == 0) continue;
    const map::MapObject& o = map.Objects()[0];
    EXPECT_TRUE(o.reconstructed);
    ASSERT_EQ(o.observations.size(), 1u);
    EXPECT_TRUE(o.observations[0].has_mask);
    EXPECT_LT((o.T_world_obj.translation() - T_cam_lidar_ * car.box.centre).norm(), 0.3);
  }
}

}  // namespace
}  // namespace dspslam::objects
