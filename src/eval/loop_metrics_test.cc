#include "eval/loop_metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace dspslam::eval {
namespace {

// A camera pose at (x, y) on the ground looking along `yaw` (camera z forward, y down).
io::StampedPose Pose(double t_s, double x, double y, double yaw) {
  const geometry::Vec3 z(std::cos(yaw), std::sin(yaw), 0), down(0, 0, -1);
  geometry::Mat3 R;
  R.col(0) = down.cross(z);
  R.col(1) = down;
  R.col(2) = z;
  return {static_cast<int64_t>(std::llround(t_s * 1e9)), geometry::SE3(R, {x, y, 0})};
}

// Two counter-clockwise laps of a 100 m square at 10 m/s (40 s a lap), then the first side
// driven back the other way (10 s).
io::Trajectory SquareDrive() {
  io::Trajectory t;
  const double pi = std::numbers::pi;
  for (int i = 0; i <= 900; ++i) {
    const double s = i * 0.1;  // seconds
    if (s <= 80) {
      const double d = std::fmod(s * 10, 400);  // metres along the lap
      const int side = static_cast<int>(d / 100);
      const double a = d - 100 * side;
      const double x[] = {a, 100, 100 - a, 0}, y[] = {0, a, 100, 100 - a};
      t.push_back(Pose(s, x[side], y[side], side * pi / 2));
    } else {
      t.push_back(Pose(s, 100 - (s - 80) * 10, 0, pi));
    }
  }
  return t;
}

TEST(LoopMetrics, CountsTrueAndFalseLoopsAndTheRevisitsFound) {
  const io::Trajectory gt = SquareDrive();
  // A true loop 5 s into the second lap (back at x = 50, y = 0) and a false one joining
  // opposite corners of the square.
  const std::vector<LoopTimes> loops = {{45.0, 5.0}, {70.0, 50.0}};
  const LoopReport r = EvaluateLoops(gt, loops);
  EXPECT_EQ(r.loops, 2);
  EXPECT_EQ(r.true_loops, 1);
  EXPECT_EQ(r.false_loops, 1);
  EXPECT_NEAR(r.loop_distance_m[0], 0.0, 1e-6);
  EXPECT_GT(r.loop_distance_m[1], 100.0);
  // The second lap is one same-direction revisit (from 40 s on),
  // the way back one opposite-direction revisit; the true loop found the first.
  EXPECT_EQ(r.same_direction, 1);
  EXPECT_EQ(r.same_direction_detected, 1);
  EXPECT_EQ(r.opposite, 1);
  EXPECT_EQ(r.opposite_detected, 0);
  ASSERT_EQ(r.revisits.size(), 2u);
  EXPECT_NEAR(r.revisits[0].start_s, 40.0, 0.51);
  EXPECT_NEAR(r.revisits[0].end_s, 80.0, 0.51);
  EXPECT_FALSE(r.revisits[1].same_direction);
  EXPECT_NEAR(r.revisits[1].start_s, 80.5, 0.51);
}

TEST(LoopMetrics, NoLoopsFindNothingAndBadOptionsAreRefused) {
  const LoopReport r = EvaluateLoops(SquareDrive(), {});
  EXPECT_EQ(r.loops, 0);
  EXPECT_EQ(r.same_direction, 1);
  EXPECT_EQ(r.same_direction_detected, 0);
  LoopEvalOptions o;
  o.max_heading_deg = 95;
  EXPECT_THROW(EvaluateLoops(SquareDrive(), {}, o), std::invalid_argument);
  EXPECT_THROW(EvaluateLoops({}, {}), std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::eval
