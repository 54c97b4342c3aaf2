#pragma once
// The objects of the synthetic world: cars, buses, motorcycles and pedestrians, each an instance
// of its parametric shape family (src/shape, the single source of shapes), placed along the
// streets the route drives: vehicles parked in the parking strips along the kerbs (a car right
// behind or in front of every bus, motorcycles parked at an angle in groups), pedestrians
// standing on the sidewalks alone and in groups, and optionally cars driving in the opposite
// lane and pedestrians walking along the sidewalks with known trajectories.
//
// Objects are only placed along the stretches the route drives (not beyond its end or in side
// streets), so every object comes within a few metres of the route.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/se3.h"
#include "shape/mesh.h"
#include "shape/shape_family.h"
#include "sim/route.h"
#include "sim/textures.h"
#include "sim/world.h"

namespace dspslam::sim {

struct ObjectOptions {
  double parking_density = 0.7;  ///< chance that a kerb slot holds a vehicle (0–1)
  double bus_share = 0.1;  ///< share of parked vehicles that are buses (each with a car next to it)
  double motorcycle_share = 0.15;    ///< share of parked slots holding a group of 2–4 motorcycles
  double pedestrian_density = 0.06;  ///< standing pedestrians per metre of sidewalk (each side)
  double group_share = 0.6;          ///< share of standing pedestrians in groups of 2–5
  int moving_cars = 1;               ///< cars driving in the opposite lane, per leg of the route
  int moving_pedestrians = 1;        ///< pedestrians walking along the sidewalks, per leg
  // Traffic that follows the streets (turns, stops and starts; see docs/simulator.md).
  int queue_ahead = 0;        ///< vehicles ahead of the ego in its lane, following it
  int queue_behind = 0;       ///< vehicles behind the ego in its lane
  int queue_left = 0;         ///< vehicles in a second lane on the ego's left, same direction
  double queue_gap_m = 3.0;   ///< mean bumper-to-bumper gap in the queues at rest, m
  double queue_lead_s = 1.0;  ///< each vehicle ahead does what the one behind does this much later
  int oncoming = 0;           ///< vehicles per leg coming the other way, turning or going on
  int cross_traffic = 0;      ///< vehicles per intersection passed that wait for the ego to pass
  int crossing_pedestrians = 0;   ///< pedestrians per leg crossing the street on a zebra
  double traffic_speed = 8.0;     ///< cruise speed of the oncoming and crossing traffic, m/s
  int max_objects = 400;          ///< upper limit on the number of objects
  bool all_classes = true;        ///< make sure every class appears at least once
  double mesh_cell = 0.045;       ///< marching-cubes cell size of the object meshes, m
  int mesh_resolution_min = 40;   ///< cells along the longest box axis, at least
  int mesh_resolution_max = 160;  ///< and at most
};

/// How an object moves. Without `path`: a straight line with a smooth start and stop
/// (trapezoidal speed profile, 15 % of the time accelerating and 15 % braking), at rest before
/// t0 and after t1. With `path`: the object drives along a route of its own (turns, stops at
/// intersections) or along the ego's route in a queue, its centre at arc length
/// path->DistanceAt(t + time_shift) + distance_shift, moved `lateral_shift` to the left of it.
struct ObjectMotion {
  static constexpr double kRamp = 0.15;  ///< share of a straight motion spent accelerating

  bool moving = false;
  Eigen::Vector3d start = Eigen::Vector3d::Zero();       ///< position at t <= t0 (world)
  Eigen::Vector3d direction = Eigen::Vector3d::UnitX();  ///< unit
  double distance = 0.0;                                 ///< metres travelled from t0 to t1
  double t0 = 0.0, t1 = 1.0;                             ///< seconds (route time)

  std::shared_ptr<const Route> path;
  double time_shift = 0.0;      ///< s
  double distance_shift = 0.0;  ///< m
  double lateral_shift = 0.0;   ///< m, to the left of the path

  /// Distance travelled at t (straight-line motion).
  double DistanceAt(double t) const;
  double SpeedAt(double t) const;
};

struct SimObject {
  int id = 0;  ///< instance id in masks and files, 1..N (0 = no object)
  ObjectClass cls = ObjectClass::kCar;
  std::string placement;      ///< "parked", "sidewalk", "group", "driving", "walking"
  shape::ShapeParams params;  ///< family parameters
  std::shared_ptr<const shape::ParametricShape> shape;
  ObjectAppearance appearance;
  geometry::SE3 T_world_obj;  ///< pose at rest (static objects: always; moving: at t <= t0)
  ObjectMotion motion;
  shape::Mesh mesh;                      ///< object-frame mesh (rendering and ground truth)
  std::vector<TriangleShading> shading;  ///< per mesh triangle: corner normals (object frame)

  Eigen::Vector3d dimensions() const { return shape->BoxDimensions(); }
  /// T_world_obj at route time t (seconds).
  geometry::SE3 PoseAt(double t) const;
  /// Velocity of the object origin in the world at t.
  Eigen::Vector3d VelocityAt(double t) const;
};

/// Places the objects along the legs driven in [0, duration]. Deterministic in `seed`.
std::vector<SimObject> PlaceObjects(const World& world, const Route& route, double duration,
                                    const ObjectOptions& options, uint64_t seed);

/// Computes SimObject::mesh for every object with `threads` threads (the result does not
/// depend on the thread count).
void BuildObjectMeshes(std::vector<SimObject>* objects, const ObjectOptions& options, int threads);

/// Checks object options; throws std::invalid_argument("objects.<name> = <value>: expected ...").
void CheckObjectOptions(const ObjectOptions& options);

}  // namespace dspslam::sim
