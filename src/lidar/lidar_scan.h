#pragma once
// One LiDAR sweep as it arrives: points in the LiDAR frame, each with its own time offset from
// the scan's reference time (rotating sensors sweep while the vehicle moves).
#include <cstdint>
#include <vector>

#include "geometry/types.h"

namespace dspslam::lidar {

/// Per-point time offsets (LidarPoint::time_offset) larger than this in magnitude are no sweep
/// (one lasts 0.05–0.2 s): the readers refuse them and ScanBuffer::Add throws, so that time
/// arithmetic in nanoseconds cannot overflow.
inline constexpr double kMaxTimeOffsetS = 10.0;

struct LidarPoint {
  float x = 0, y = 0, z = 0;  ///< metres, LiDAR frame
  float intensity = 0;        ///< reflectance as the sensor gives it
  float time_offset = 0;      ///< seconds relative to LidarScan::t_ns (0 when unknown)
};

struct LidarScan {
  int64_t t_ns = 0;  ///< reference time of the sweep (nanoseconds)
  int index = 0;     ///< position in the sequence's scan list
  std::vector<LidarPoint> points;
};

}  // namespace dspslam::lidar
