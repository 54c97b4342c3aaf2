#pragma once
// LiDAR calibration and limits, from the `LiDAR.*` section of the settings file.
#include "geometry/se3.h"

namespace dspslam::lidar {

struct LidarOptions {
  geometry::SE3 T_cam_lidar;  ///< maps LiDAR-frame points into the camera frame (LiDAR.T_cam_lidar)
  double time_offset_s = 0.0;  ///< t_camera_clock = t_lidar + offset (LiDAR.time_offset)
  double rate_hz = 10.0;       ///< nominal sweep rate (LiDAR.rate)
  double min_range = 1.0;      ///< points closer than this are dropped, metres (LiDAR.min_range)
  double max_range = 120.0;    ///< points farther than this are dropped, metres (LiDAR.max_range)

  /// Throws std::invalid_argument naming the field when a value is out of range.
  void Check() const;
};

}  // namespace dspslam::lidar
