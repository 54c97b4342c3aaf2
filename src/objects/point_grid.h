#pragma once
// A bird's-eye bucket index over a keyframe's LiDAR points, so that the per-box work of Alg. 1
// (the points of each 3D box, the occupancy check of each map object) visits the few cells
// under a box instead of every point of the sweeps: on the stress preset a keyframe has
// ≈ 110 000 points, and looping over all of them once per box and once per map object took
// 3.5 ms of the 5 ms front end (sync, multi-class).
#include <vector>

#include "geometry/types.h"

namespace dspslam::objects {

class PointGrid {
 public:
  /// Buckets `points` (x, y of the LiDAR frame) into square cells of `cell_m` over their own
  /// bounding rectangle. The points are not copied: they must outlive the grid.
  PointGrid(const std::vector<geometry::Vec3>& points, double cell_m);

  /// Indices of the points in the cells that a disc of `radius` around (x, y) touches, in
  /// ascending order: a superset of the points within the disc, for the caller to test.
  std::vector<int> Near(double x, double y, double radius) const;

 private:
  int CellX(double x) const;
  int CellY(double y) const;

  double cell_ = 1.0, min_x_ = 0.0, min_y_ = 0.0;
  int nx_ = 0, ny_ = 0;
  std::vector<int> cell_start_;  ///< points of cell c: index_[cell_start_[c] .. cell_start_[c+1])
  std::vector<int> index_;
};

}  // namespace dspslam::objects
