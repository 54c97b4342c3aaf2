#pragma once
// A trajectory: poses of one body (camera) in the world, in time order.
#include <cstdint>
#include <vector>

#include "geometry/se3.h"

namespace dspslam::io {

struct StampedPose {
  int64_t t_ns = 0;            ///< nanoseconds
  geometry::SE3 T_world_body;  ///< body-to-world (TUM and KITTI files store this)
};

using Trajectory = std::vector<StampedPose>;

}  // namespace dspslam::io
