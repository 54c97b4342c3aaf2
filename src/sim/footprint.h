#pragma once
// Oriented rectangles on the ground, for keeping objects, street furniture and moving traffic
// apart when the world is built.
#include <cmath>

#include <Eigen/Core>

#include "geometry/se3.h"

namespace dspslam::sim {

struct Footprint {
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  Eigen::Vector2d half = Eigen::Vector2d::Zero();  ///< half extents along the yaw axis / across
  double yaw = 0.0;
};

/// Heading of a pose about the world z axis.
inline double YawOf(const geometry::SE3& T) {
  return std::atan2(T.rotation()(1, 0), T.rotation()(0, 0));
}

/// The footprint of a box with half extents `half` (along its x axis, across) posed at T.
inline Footprint FootprintAt(const geometry::SE3& T, const Eigen::Vector2d& half) {
  return {T.translation().head<2>(), half, YawOf(T)};
}

/// Separating-axis test of two oriented rectangles.
inline bool Overlap(const Footprint& a, const Footprint& b) {
  const Eigen::Vector2d ax[2] = {{std::cos(a.yaw), std::sin(a.yaw)},
                                 {-std::sin(a.yaw), std::cos(a.yaw)}};
  const Eigen::Vector2d bx[2] = {{std::cos(b.yaw), std::sin(b.yaw)},
                                 {-std::sin(b.yaw), std::cos(b.yaw)}};
  const Eigen::Vector2d d = b.c - a.c;
  auto separated = [&](const Eigen::Vector2d& n) {
    const double ra = a.half.x() * std::abs(ax[0].dot(n)) + a.half.y() * std::abs(ax[1].dot(n));
    const double rb = b.half.x() * std::abs(bx[0].dot(n)) + b.half.y() * std::abs(bx[1].dot(n));
    return std::abs(d.dot(n)) > ra + rb;
  };
  return !(separated(ax[0]) || separated(ax[1]) || separated(bx[0]) || separated(bx[1]));
}

}  // namespace dspslam::sim
