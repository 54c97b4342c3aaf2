#include "lidar/lidar_options.h"

#include <cmath>
#include <stdexcept>

namespace dspslam::lidar {

void LidarOptions::Check() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("lidar: " + what); };
  if (!(rate_hz > 0)) fail("rate must be > 0");
  if (!(min_range >= 0)) fail("min_range must be >= 0");
  if (!(max_range > min_range)) fail("max_range must be > min_range");
  if (!std::isfinite(time_offset_s)) fail("time_offset must be finite");
  if (!T_cam_lidar.Matrix().allFinite()) fail("T_cam_lidar must be finite");
}

}  // namespace dspslam::lidar
