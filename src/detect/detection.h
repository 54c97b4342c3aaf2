#pragma once
// Detections the object front end consumes (DESIGN §2 "Object front end"; paper "Object
// Candidate Generation"): 2D instances (class, score, box, mask) from an instance-segmentation
// network or a file, and 3D boxes (class, score, centre, size, yaw in the LiDAR frame) from a 3D
// detector or a file.
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "geometry/types.h"

namespace dspslam::detect {

struct Detection2D {
  std::string cls;    ///< class name, e.g. "car" (the class registry maps it to a decoder)
  double score = 0;   ///< confidence in [0, 1]
  cv::Rect2d box;     ///< pixel edges: x, y top-left, width, height (pixel centres at integers)
  cv::Mat mask;       ///< CV_8U, image size, non-zero on the instance (empty: box only)
  int source_id = 0;  ///< id given by the source (e.g. the simulator's object id), 0 if none
};

/// A 3D box in the LiDAR frame: x forward (length), y left (width), z up (height) after the yaw
/// about the LiDAR's z axis, the same object frame as DESIGN §5.
struct Detection3D {
  std::string cls;
  double score = 0;
  geometry::Vec3 centre = geometry::Vec3::Zero();      ///< box centre, metres, LiDAR frame
  geometry::Vec3 dimensions = geometry::Vec3::Zero();  ///< length, width, height, metres
  double yaw = 0;                                      ///< radians about the LiDAR z axis
  int source_id = 0;

  /// True when a LiDAR-frame point lies inside the box grown by `margin` metres on every side.
  bool Contains(const geometry::Vec3& p_lidar, double margin = 0.0) const;
  /// The four footprint corners (x, y in the LiDAR frame), counter-clockwise seen from above.
  std::vector<geometry::Vec2> FootprintCorners() const;
};

/// Intersection over union of two boxes' footprints seen from above (bird's eye view), in
/// [0, 1]; 0 when either footprint is empty.
double BevIoU(const Detection3D& a, const Detection3D& b);
/// Intersection over union of the two boxes' volumes (footprint overlap × height overlap; the
/// boxes turn about z only), in [0, 1]; 0 when either box is empty.
double Iou3D(const Detection3D& a, const Detection3D& b);

struct FrameDetections {
  int frame_index = 0;
  std::vector<Detection2D> detections;
};

}  // namespace dspslam::detect
