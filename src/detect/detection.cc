#include "detect/detection.h"

#include <cmath>

namespace dspslam::detect {

bool Detection3D::Contains(const geometry::Vec3& p_lidar, double margin) const {
  const geometry::Vec3 d = p_lidar - centre;
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double x = c * d.x() + s * d.y();  // into the box frame (rotate by -yaw)
  const double y = -s * d.x() + c * d.y();
  return std::abs(x) <= 0.5 * dimensions.x() + margin &&
         std::abs(y) <= 0.5 * dimensions.y() + margin &&
         std::abs(d.z()) <= 0.5 * dimensions.z() + margin;
}

}  // namespace dspslam::detect
