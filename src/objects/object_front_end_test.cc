#include "objects/object_front_end.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "camera/pinhole.h"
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

// A car-sized box standing on the road at (x, y) of the LiDAR frame, heading `yaw`, as the 3D
// detector reports it, and LiDAR returns on the faces the sensor sees (its side and end).
struct Car {
  detect::Detection3D box;
  std::vector<Vec3> points_lidar;
};

Car MakeCar(double x, double y, double yaw, std::mt19937* rng) {
  Car car;
  car.box.cls = "car";
  car.box.score = 0.9;
  car.box.dimensions = Vec3(4.4, 1.8, 1.5);
  car.box.centre = Vec3(x, y, -1.7 + 0.75);
  car.box.yaw = yaw;
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  const Eigen::AngleAxisd R(yaw, Vec3::UnitZ());
  const Vec3& d = car.box.dimensions;
  for (int i = 0; i < 300; ++i) {
    // Points on the box surface in the box frame: a side (|y| = w/2) or an end (|x| = l/2),
    // from 0.2 m above the road up; the one facing the sensor is kept.
    Vec3 p(u(*rng) * d.x(), u(*rng) * d.y(), 0.2 + (u(*rng) + 0.5) * (d.z() - 0.2) - 0.5 * d.z());
    if (i % 2 == 0) {
      p.y() = 0.5 * d.y();
    } else {
      p.x() = 0.5 * d.x();
    }
    for (const double sign : {1.0, -1.0}) {
      Vec3 q = p;
      if (i % 2 == 0) q.y() *= sign;
      if (i % 2 == 1) q.x() *= sign;
      const Vec3 world = R * q + car.box.centre;
      const Vec3 normal = R * (i % 2 == 0 ? Vec3(0, sign, 0) : Vec3(sign, 0, 0));
      if (normal.dot(world) < 0) car.points_lidar.push_back(world);  // faces the sensor
    }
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
  ObjectsOptions objects_;
  FrontEndOptions options_;
};

// A car driving along the LiDAR's x axis: once it has moved farther than a static object is
// re-detected it is flagged moving, and it faces the way it moves even when its box says the
// opposite (the classical detector's L-shape box does not know front from back).
TEST_F(FrontEndTest, MovingObjectFacesItsMotion) {
  const Vec3 forward_world = (T_cam_lidar_.rotation() * Vec3::UnitX());
  for (const double box_yaw : {0.0, std::numbers::pi}) {
    map::Map map;
    ObjectFrontEnd front_end(camera_, T_cam_lidar_, objects_, options_, &map);
    std::mt19937 rng(7);
    front_end.ProcessKeyframe(Keyframe(0, MakeCar(12.0, 4.0, box_yaw, &rng)));
    ASSERT_EQ(map.Objects().size(), 1u);
    EXPECT_FALSE(map.Objects()[0].moving);
    // 1.6 m on: farther than min(1 m, 0.4 r_c) and within the footprint gate (l_c / 2).
    front_end.ProcessKeyframe(Keyframe(1, MakeCar(13.6, 4.0, box_yaw, &rng)));
    front_end.Finish();
    ASSERT_EQ(map.Objects().size(), 1u) << "yaw " << box_yaw;
    const map::MapObject o = map.Objects()[0];
    EXPECT_TRUE(o.moving) << "yaw " << box_yaw;
    const Vec3 heading = o.T_world_obj.rotation().col(0);
    EXPECT_GT(heading.dot(forward_world), 0.99) << "yaw " << box_yaw;
    EXPECT_NEAR((o.T_world_obj.translation() - T_cam_lidar_ * Vec3(13.6, 4.0, -0.95)).norm(), 0,
                1e-9);
  }
}

}  // namespace
}  // namespace dspslam::objects
