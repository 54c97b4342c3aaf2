// Street traffic and stops (traffic.h, route.h): stops at the stop line for their dwell time
// within the braking limits; queues, oncoming and cross traffic and crossing pedestrians that
// never touch the ego or each other, stay on the road, move with the ego (queues) or wait for
// it (cross traffic); and determinism of a sequence with traffic.
#include "sim/traffic.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <string>

#include "sim/footprint.h"
#include "sim/presets.h"
#include "sim/random.h"
#include "sim/sim_test_util.h"
#include "sim/simulator.h"
#include "testing/test_support.h"

namespace dspslam::sim {
namespace {

Footprint Box(const geometry::SE3& T, const Eigen::Vector3d& dims) {
  return FootprintAt(T, 0.5 * dims.head<2>());
}

// The ego's box as traffic.cc assumes it, without margins.
Footprint EgoBox(const Route& route, double t) {
  const geometry::SE3 T = route.BodyPose(t);
  const double yaw = YawOf(T);
  return {T.translation().head<2>() + 0.9 * Eigen::Vector2d(std::cos(yaw), std::sin(yaw)),
          Eigen::Vector2d(2.3, 0.9), yaw};
}

SimOptions DemoWithTraffic(uint64_t seed) {
  SimOptions o = MakePreset("demo", seed);
  o.objects.queue_ahead = 3;
  o.objects.queue_behind = 1;
  o.objects.oncoming = 2;
  o.objects.cross_traffic = 2;
  o.objects.crossing_pedestrians = 2;
  o.route.stop_share = 0.5;
  return o;
}

struct Scene {
  explicit Scene(const SimOptions& o)
      : world(o.city, Hash(o.seed, 1)),
        route(world, o.route, Hash(o.seed, 2)),
        objects(PlaceObjects(world, route, o.duration_s, o.objects, Hash(o.seed, 3))) {}
  World world;
  Route route;
  std::vector<SimObject> objects;
};

TEST(RouteStops, TheVehicleRestsAtTheStopLineForItsDwellTimeWithinTheBrakingLimits) {
  SimOptions o = MakePreset("demo");
  o.route.stops = {{2, 5.0}};
  World world(o.city, Hash(o.seed, 1));
  const Route route(world, o.route, Hash(o.seed, 2));
  const Route free_route(world, MakePreset("demo").route, Hash(o.seed, 2));
  ASSERT_EQ(route.stops().size(), 1u);
  const Route::Stop& stop = route.stops()[0];
  EXPECT_NEAR(stop.t_depart - stop.t_arrive, 5.0, 1e-9);
  EXPECT_NEAR(route.duration(), free_route.duration() + 5.0, 8.0);  // braking costs a few s
  EXPECT_GT(route.duration(), free_route.duration() + 5.0);
  // At rest with the body origin road_half_width + 5.7 m before the intersection centre (the
  // front of a car at the stop line), along the approach.
  const auto& n = o.route.nodes;
  const Eigen::Vector2d c = world.Intersection(n[2][0], n[2][1]);
  const Eigen::Vector2d d = (c - world.Intersection(n[1][0], n[1][1])).normalized();
  for (double t = stop.t_arrive; t <= stop.t_depart; t += 0.25) {
    EXPECT_DOUBLE_EQ(route.DistanceAt(t), stop.s);
    EXPECT_NEAR(route.Speed(t), 0.0, 1e-9);
  }
  const Eigen::Vector3d p = route.Planar(stop.s);
  EXPECT_NEAR((p.head<2>() - c).dot(d), -(o.city.road_half_width + 5.7), 0.06);
  // TimeAt inverts DistanceAt outside the stop; speed changes within the braking and
  // acceleration limits (and the speed stays within its limits away from the stop).
  const double dt = 0.02;
  double v_prev = route.Speed(0.0);
  for (double t = dt; t < route.duration(); t += dt) {
    if (t < stop.t_arrive - 0.01 || t > stop.t_depart + 0.01) {
      EXPECT_NEAR(route.TimeAt(route.DistanceAt(t)), t, 1e-6) << t;
    }
    const double v = route.Speed(t);
    EXPECT_LE(v, o.route.speed_max + 1e-9);
    EXPECT_LT((v - v_prev) / dt, o.route.accel * 1.1) << t;
    EXPECT_GT((v - v_prev) / dt, -o.route.decel * 1.1) << t;
    if (std::abs(route.DistanceAt(t) - stop.s) > 30.0) {
      EXPECT_GE(v, o.route.speed_min - 1e-9) << t;
    }
    v_prev = v;
  }
}

TEST(RouteStops, StopShareStopsAtThatShareOfTheIntersections) {
  SimOptions o = MakePreset("loop");
  World world(o.city, Hash(o.seed, 1));
  o.route.stop_share = 1.0;
  EXPECT_EQ(Route(world, o.route, 5).stops().size(), o.route.nodes.size() - 1);
  o.route.stop_share = 0.0;
  EXPECT_TRUE(Route(world, o.route, 5).stops().empty());
  o.route.stops = {{0, 1.0}};
  EXPECT_THROW(Route(world, o.route, 5), std::invalid_argument);
}

TEST(Traffic, NeverTouchesTheEgoOrEachOtherAndStaysOnTheRoad) {
  std::map<std::string, int> kinds;
  // Demo with every kind of traffic, and the whole city drive, whose streets are driven again
  // the other way (in the lane of the first pass's oncoming traffic).
  for (uint64_t seed : {1, 2, 3, 0}) {
    SimOptions o = DemoWithTraffic(seed);
    if (seed == 0) {
      o = MakePreset("city", 1);
      o.duration_s = Route(World(o.city, Hash(o.seed, 1)), o.route, Hash(o.seed, 2)).duration();
    }
    const double step = seed == 0 ? 0.1 : 0.05;
    const Scene s(o);
    std::vector<const SimObject*> moving;
    std::vector<Footprint> still;
    for (const SimObject& obj : s.objects) {
      if (!obj.motion.moving) {
        still.push_back(Box(obj.T_world_obj, obj.dimensions()));
        continue;
      }
      moving.push_back(&obj);
      ++kinds[obj.placement];
    }
    for (double t = 0.0; t <= o.duration_s; t += step) {
      const Footprint ego = EgoBox(s.route, t);
      for (const Footprint& f : still) {
        ASSERT_FALSE(Overlap(f, ego)) << "seed " << seed << " t " << t << " a parked object";
      }
      for (size_t a = 0; a < moving.size(); ++a) {
        const geometry::SE3 Ta = moving[a]->PoseAt(t);
        const Footprint fa = Box(Ta, moving[a]->dimensions());
        EXPECT_FALSE(Overlap(fa, ego)) << "seed " << seed << " t " << t << " object "
                                       << moving[a]->id << " (" << moving[a]->placement << ")";
        if (moving[a]->cls != ObjectClass::kPedestrian) {
          EXPECT_TRUE(s.world.OnRoad(Ta.translation().x(), Ta.translation().y()))
              << "seed " << seed << " t " << t << " object " << moving[a]->id;
        }
        for (size_t b = a + 1; b < moving.size(); ++b) {
          EXPECT_FALSE(Overlap(fa, Box(moving[b]->PoseAt(t), moving[b]->dimensions())))
              << "seed " << seed << " t " << t << " objects " << moving[a]->id << " "
              << moving[b]->id;
        }
      }
    }
  }
  EXPECT_GE(kinds["queue"], 3 * 4 - 1);
  EXPECT_GE(kinds["oncoming"], 3);
  EXPECT_GE(kinds["cross"], 3);
  EXPECT_GE(kinds["crossing"], 3);
}

TEST(Traffic, QueuesMoveWithTheEgoAndCrossTrafficWaitsForIt) {
  const SimOptions o = DemoWithTraffic(4);
  const Scene s(o);
  int queue = 0, cross = 0;
  for (const SimObject& obj : s.objects) {
    if (obj.placement == "queue") {
      ++queue;
      // Same speed as the ego has `time_shift` later: it moves with it.
      for (double t = 0.5; t < o.duration_s; t += 0.5) {
        EXPECT_NEAR(obj.VelocityAt(t).norm(),
                    s.route.BodyVelocity(t + obj.motion.time_shift).norm(), 0.05)
            << "object " << obj.id << " t " << t;
      }
    }
    if (obj.placement == "cross") {
      ++cross;
      // At rest whenever the ego's box is inside the intersection it waits at.
      Eigen::Vector2d x = Eigen::Vector2d::Zero();
      double best = 1e18;
      for (double t = 0.0; t < o.duration_s; t += 0.1) {
        if (obj.VelocityAt(t).norm() > 1e-6) continue;
        for (size_t i = 0; i < s.world.street_x().size(); ++i) {
          for (size_t j = 0; j < s.world.street_y().size(); ++j) {
            const Eigen::Vector2d c =
                s.world.Intersection(static_cast<int>(i), static_cast<int>(j));
            const double d = (obj.PoseAt(t).translation().head<2>() - c).norm();
            if (d < best) {
              best = d;
              x = c;
            }
          }
        }
      }
      ASSERT_LT(best, 15.0) << "cross-traffic object " << obj.id
                            << " never waits at an intersection";
      const double rhw = o.city.road_half_width;
      for (double t = 0.0; t < o.duration_s; t += 0.05) {
        const Eigen::Vector2d e = EgoBox(s.route, t).c;
        if (std::abs(e.x() - x.x()) < rhw && std::abs(e.y() - x.y()) < rhw) {
          EXPECT_LT(obj.VelocityAt(t).norm(), 1e-6) << "object " << obj.id << " t " << t;
        }
      }
    }
  }
  EXPECT_EQ(queue, 4);
  EXPECT_GE(cross, 1);
}

TEST(Traffic, SequenceWithTrafficIsTheSameWhateverTheThreadCount) {
  SimOptions o = MakePreset("tiny", 3);
  o.duration_s = 1.0;
  o.objects.queue_ahead = 2;
  o.objects.queue_left = 2;
  o.objects.crossing_pedestrians = 1;
  testing::TempDir dir;
  o.threads = 1;
  Simulator(o).Run(dir.path() / "a");
  o.threads = 2;
  Simulator(o).Run(dir.path() / "b");
  const auto a = AllFiles(dir.path() / "a"), b = AllFiles(dir.path() / "b");
  EXPECT_EQ(a.size(), b.size());
  EXPECT_TRUE(a == b);
}

}  // namespace
}  // namespace dspslam::sim
