#pragma once
// The object layer's moving objects seen from one frame (issue 17): their boxes, moved to the
// frame with each object's velocity and grown by a margin, keep out the keypoints whose rays
// pass through them and the LiDAR points inside them.
#include <vector>

#include "geometry/se3.h"
#include "map/map_types.h"

namespace dspslam::tracking {

/// An oriented box in one camera's frame.
class CameraBox {
 public:
  /// `dimensions`: full extent along the box axes; `margin`: added on every side.
  CameraBox(const geometry::SE3& T_cam_box, const geometry::Vec3& dimensions, double margin);

  bool Holds(const geometry::Vec3& p_cam) const;
  /// Whether the ray from the camera centre along `ray_cam` (any length) passes through it.
  bool HitBy(const geometry::Vec3& ray_cam) const;

 private:
  geometry::SE3 T_box_cam_;
  geometry::Vec3 half_;
};

/// The boxes of `objects` that belong to `segment` and were seen at most `max_age_frames`
/// before `frame_index`, each moved by its velocity × the frames since, grown by `margin`, in
/// the camera at T_world_cam. A box that would hold the camera is left out: it would hide the
/// whole view (an object mistaken around the ego must not stop tracking).
std::vector<CameraBox> PredictBoxes(const std::vector<map::MovingObject>& objects, int frame_index,
                                    int segment, const geometry::SE3& T_world_cam, double margin,
                                    int max_age_frames);

}  // namespace dspslam::tracking
