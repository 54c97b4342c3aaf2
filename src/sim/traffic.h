#pragma once
// Street traffic: vehicles and pedestrians that move through the city on their own paths, kept
// clear of the ego vehicle and of each other at every moment of the recording.
// - Queues: vehicles ahead of and behind the ego in its lane, and in a second lane on its left,
//   that follow the ego's route and speed (each one a little ahead in time of the one behind),
//   so they move with the ego as in slow traffic.
// - Oncoming vehicles on every leg, which may stop at the intersection behind the ego and then
//   go straight on or turn right.
// - Cross traffic at every intersection the ego drives through: it arrives on a side street,
//   stops at the stop line until the ego has passed, and then goes straight on or turns right.
// - Pedestrians crossing the ego's street on the zebra before the next intersection, done before
//   the ego reaches it.
// Everything is drawn from the seed; the counts and speeds are ObjectOptions.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "geometry/se3.h"
#include "sim/objects.h"
#include "sim/route.h"
#include "sim/world.h"

namespace dspslam::sim {

/// Where PlaceTraffic puts its objects (the object placer).
class TrafficSink {
 public:
  virtual ~TrafficSink() = default;
  /// Draws the shape of the next object of class `cls`; returns its box dimensions.
  virtual Eigen::Vector3d Draw(ObjectClass cls) = 0;
  /// Places the object drawn last: pose at rest and motion; false when there is no room.
  virtual bool Place(const geometry::SE3& T_world_obj, const ObjectMotion& motion,
                     const char* placement) = 0;
};

/// True when object `o` (box dimensions `dims`) never touches the ego vehicle driving `route`
/// during the recording (checked every 0.1 s with a safety margin).
bool ClearOfEgo(const Route& route, double duration, const SimObject& o,
                const Eigen::Vector3d& dims);

/// Adds the traffic of `options` (queue_*, oncoming, cross_traffic, crossing_pedestrians) for a
/// recording of `duration` seconds of the ego's `route`. `moving` are the moving objects placed
/// already; the traffic keeps clear of them.
void PlaceTraffic(const World& world, const Route& route, double duration,
                  const ObjectOptions& options, uint64_t seed, const std::vector<SimObject>& moving,
                  TrafficSink* sink);

}  // namespace dspslam::sim
