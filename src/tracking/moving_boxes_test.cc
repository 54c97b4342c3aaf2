#include "tracking/moving_boxes.h"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

namespace dspslam::tracking {
namespace {

using geometry::SE3;
using geometry::Vec3;

// A box 10 m ahead of the camera (z forward), 2 m along its x, 1.5 m along y, 4 m along z, turned
// 90° about the camera's y axis: its x runs along the camera's depth, its z (4 m) across the view.
SE3 BoxAhead() {
  const Eigen::AngleAxisd turn(std::numbers::pi / 2, Vec3::UnitY());
  return SE3(turn.toRotationMatrix(), Vec3(0, 0, 10));
}

TEST(CameraBox, HoldsPointsWithinItsTurnedExtentAndMargin) {
  const CameraBox box(BoxAhead(), Vec3(2, 1.5, 4), 0.5);
  EXPECT_TRUE(box.Holds(Vec3(0, 0, 10)));
  EXPECT_TRUE(box.Holds(Vec3(2.4, 0, 10)));   // across the view: half of 4 m, plus 0.5
  EXPECT_FALSE(box.Holds(Vec3(2.6, 0, 10)));  // beyond the long side and the margin
  EXPECT_TRUE(box.Holds(Vec3(0, 0, 11.4)));   // depth: half of 2 m, plus 0.5
  EXPECT_FALSE(box.Holds(Vec3(0, 0, 11.6)));
  EXPECT_FALSE(box.Holds(Vec3(0, 1.3, 10)));  // height: half of 1.5 m, plus 0.5
}

TEST(CameraBox, RaysThroughItHitItAndOthersMiss) {
  const CameraBox box(BoxAhead(), Vec3(2, 1.5, 4), 0.0);
  EXPECT_TRUE(box.HitBy(Vec3(0, 0, 1)));
  EXPECT_TRUE(box.HitBy(Vec3(0.19, 0, 1)));      // x = 1.9 at z = 10, inside the 2 m half length
  EXPECT_FALSE(box.HitBy(Vec3(0.3, 0, 1)));      // x = 2.7 at the front face (z = 9): outside
  EXPECT_FALSE(box.HitBy(Vec3(0, 0, -1)));       // away from it: a box behind the camera
  EXPECT_FALSE(box.HitBy(Vec3(1, 0, 0)));        // parallel to its faces and beside it
  EXPECT_TRUE(box.HitBy(Vec3(0, 0, 1) * 1e-3));  // the ray's length does not matter
}

TEST(PredictBoxes, MovesWithVelocityAndKeepsOnlyRecentOnesOfTheSegment) {
  map::MovingObject o;
  o.segment = 0;
  o.T_world_obj = SE3(Eigen::Matrix3d::Identity(), Vec3(0, 0, 10));
  o.dimensions = Vec3(1, 1, 1);
  o.velocity = Vec3(0, 0, 0.5);  // metres per frame
  o.last_frame = 10;
  const SE3 T_world_cam;
  // Four frames later it is 2 m further: its box holds z = 12, no longer z = 10.
  const std::vector<CameraBox> boxes = PredictBoxes({o}, 14, 0, T_world_cam, 0.0, 20);
  ASSERT_EQ(boxes.size(), 1u);
  EXPECT_TRUE(boxes[0].Holds(Vec3(0, 0, 12)));
  EXPECT_FALSE(boxes[0].Holds(Vec3(0, 0, 10)));
  EXPECT_TRUE(PredictBoxes({o}, 14, 1, T_world_cam, 0.0, 20).empty());  // another segment
  EXPECT_TRUE(PredictBoxes({o}, 31, 0, T_world_cam, 0.0, 20).empty());  // seen too long ago
  EXPECT_TRUE(PredictBoxes({o}, 9, 0, T_world_cam, 0.0, 20).empty());   // in the future
  // A box that would hold the camera (it would hide the whole view) is left out.
  o.velocity = Vec3(0, 0, -2.5);
  EXPECT_TRUE(PredictBoxes({o}, 14, 0, T_world_cam, 0.0, 20).empty());
}

}  // namespace
}  // namespace dspslam::tracking
