#pragma once
// Ego motion: a smooth drive through the streets of the city, on the right-hand lane, visiting
// a list of intersections. Straight lane segments are joined at every turn by a curve whose
// curvature rises and falls smoothly (κ(σ) = κmax sin²(πσ/L)), so heading and curvature are
// continuous; the curve is placed so that it is tangent to both lanes. Speed follows a slowly
// varying cruise speed, limited by the lateral acceleration in the turns and by acceleration
// limits, then smoothed; the body pitches with the longitudinal and rolls with the lateral
// acceleration and picks up small road bumps.
//
// Body frame: x forward, y left, z up, origin on the road under the vehicle. Time t is in
// seconds from the start of the drive (s = 0); the pose is defined for every t (before the
// start and after the end the vehicle moves on straight at its first / last speed), so LiDAR
// sweeps that start before the first camera frame have ground truth too.
#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "geometry/se3.h"
#include "sim/world.h"

namespace dspslam::sim {

/// A stop at an intersection of the route: the vehicle brakes to rest with its front at the stop
/// line (world.h), waits, and starts again.
struct RouteStop {
  int node = 1;          ///< index into RouteOptions::nodes (1 .. nodes.size() - 1)
  double dwell_s = 3.0;  ///< time at rest, s
};

struct RouteOptions {
  /// Intersections (i, j) visited in order (i indexes World::street_x, j street_y); neighbours
  /// must share a street, no U-turns. The drive starts between the first two and ends at the
  /// last one.
  std::vector<std::array<int, 2>> nodes = {{0, 1}, {1, 1}, {1, 2}, {2, 2}};
  double start_fraction = 0.25;    ///< start point along the first street segment, in [0, 0.9]
  double speed_min = 5.0;          ///< m/s, hard lower limit
  double speed_max = 12.0;         ///< m/s, hard upper limit
  double cruise_speed = 9.0;       ///< mean speed on straight streets, m/s
  double speed_variation = 1.5;    ///< amplitude of the slow cruise-speed changes, m/s
  double speed_wavelength = 80.0;  ///< distance over which the cruise speed changes, m
  double lateral_accel = 3.2;      ///< limit in the turns, m/s²
  double accel = 1.2;              ///< longitudinal acceleration limit, m/s²
  double decel = 2.0;              ///< braking limit, m/s²
  double right_turn_radius = 7.0;  ///< 1/κmax of right turns, m
  double left_turn_radius = 11.0;  ///< 1/κmax of left turns, m
  double bump_amplitude = 0.008;   ///< vertical road bumps, m
  double pitch_per_accel = 0.006;  ///< body pitch per m/s² of acceleration, rad
  double roll_per_accel = 0.008;   ///< body roll per m/s² of lateral acceleration, rad
  /// Share of the intersections after the first node where the vehicle stops (drawn from the
  /// seed), and how long it waits there (±50 %), s.
  double stop_share = 0.0;
  double stop_dwell_s = 4.0;
  std::vector<RouteStop> stops;  ///< stops set by the caller (traffic), on top of stop_share
};

/// Where the sensors sit on the vehicle (body frame: x forward, y left, z up).
struct RigOptions {
  double camera_x = 1.2, camera_y = 0.0, camera_z = 1.6;  ///< camera centre, m
  double camera_pitch_deg = 1.0;                          ///< positive looks down
  double camera_yaw_deg = 0.0;                            ///< positive looks left
  double camera_roll_deg = 0.0;
  double lidar_x = 0.6, lidar_y = 0.0, lidar_z = 1.95;  ///< LiDAR centre, m
  double lidar_yaw_deg = 0.0;  ///< LiDAR x axis from the body x axis, positive to the left
  double lidar_pitch_deg = 0.0;
  double lidar_roll_deg = 0.0;
};

/// T_body_cam: camera axes x right, y down, z forward (DESIGN §5).
geometry::SE3 BodyFromCamera(const RigOptions& rig);
/// T_body_lidar: LiDAR axes x forward, y left, z up (before the mounting angles).
geometry::SE3 BodyFromLidar(const RigOptions& rig);

/// A straight stretch of the route along one street, one block long.
struct RouteLeg {
  int axis = 0;          ///< 0: street along x (index into street_y), 1: along y (street_x)
  int street = 0;        ///< index of the street
  int direction = 1;     ///< +1: driving towards increasing x (axis 0) / y (axis 1)
  double along_min = 0;  ///< extent driven on this street (world x for axis 0, y for axis 1)
  double along_max = 0;
  double segment_min = 0;  ///< the street segment between the two intersections of the leg
  double segment_max = 0;
};

class Route {
 public:
  /// Throws std::invalid_argument naming route.* options that do not fit the city (bad nodes,
  /// turns that do not fit between the intersections, ...).
  Route(const World& world, const RouteOptions& options, uint64_t seed);

  const RouteOptions& options() const { return options_; }
  double length() const { return length_; }
  /// Time to drive the whole path, seconds.
  double duration() const { return t_.back(); }

  /// Distance driven at time t (extrapolated linearly outside [0, duration]).
  double DistanceAt(double t) const;
  /// Time at which the distance s is reached (the first time, for a stop: its arrival).
  double TimeAt(double s) const;
  /// The path at distance s, any s (straight on beyond the ends): x, y (world) and heading.
  Eigen::Vector3d Planar(double s) const;
  /// Distance at which the path comes closest to the centre of intersection nodes[k].
  double NodeDistance(int k) const { return node_s_.at(static_cast<size_t>(k)); }
  /// The stops of the drive: distance, arrival and departure time.
  struct Stop {
    double s = 0.0, t_arrive = 0.0, t_depart = 0.0;
  };
  const std::vector<Stop>& stops() const { return stops_; }
  /// T_world_body at time t (any t).
  geometry::SE3 BodyPose(double t) const;
  /// Velocity of the body origin in the world, m/s.
  Eigen::Vector3d BodyVelocity(double t) const;
  double Speed(double t) const;

  /// The legs driven during [0, t_end], with their driven extents.
  std::vector<RouteLeg> Legs(double t_end) const;
  /// Smallest horizontal distance from p to the path driven during [0, t_end].
  double DistanceToPath(const Eigen::Vector2d& p, double t_end) const;

 private:
  struct Sample {
    double x, y, heading, curvature, speed, accel;
  };
  Sample At(double s) const;
  /// Time of leaving sample i (later than arriving only at a stop).
  double DepartAt(int i) const { return depart_.empty() ? t_[i] : depart_[i]; }

  RouteOptions options_;
  double ds_ = 0.05;
  double length_ = 0.0;
  std::vector<Sample> samples_;  ///< every ds_ metres
  std::vector<double> t_;        ///< time at each sample (arrival, for a stop)
  std::vector<double> depart_;   ///< time leaving each sample (empty: no stops, = t_)
  std::vector<Stop> stops_;      ///< in order of distance
  std::vector<double> node_s_;
  std::vector<RouteLeg> legs_;
  std::vector<std::array<double, 2>> leg_s_;  ///< arc-length range of each leg's straight line
  uint32_t seed_ = 0;
};

/// Checks route options; throws std::invalid_argument("route.<name> = <value>: expected ...").
void CheckRouteOptions(const RouteOptions& options);

}  // namespace dspslam::sim
