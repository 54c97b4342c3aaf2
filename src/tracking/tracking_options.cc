#include "tracking/tracking_options.h"

#include <stdexcept>
#include <string>

namespace dspslam::tracking {

void TrackingOptions::Check() const {
  orb.Check();
  matcher.Check();
  depth.Check();
  scans.Check();
  pose.Check();
  auto fail = [](const std::string& what) { throw std::invalid_argument("Tracking: " + what); };
  if (virtual_fov_deg < 0 || virtual_fov_deg >= 180) fail("virtual_fov_deg must be in [0, 180)");
  if (min_init_depth_points < 10) fail("min_init_depth_points must be >= 10");
  if (!(search_radius_px > 0) || !(local_radius_px > 0)) fail("search radii must be > 0");
  if (max_local_keyframes < 1) fail("max_local_keyframes must be >= 1");
  if (min_inliers < 6) fail("min_inliers must be >= 6");
  if (relocalise_min_inliers < 6) fail("relocalise_min_inliers must be >= 6");
  if (relocalise_candidates < 1) fail("relocalise_candidates must be >= 1");
  if (relocalise_min_matches < 4) fail("relocalise_min_matches must be >= 4");
  if (!(relocalise_ratio > 0 && relocalise_ratio <= 1)) fail("relocalise_ratio must be in (0, 1]");
  if (!(relocalise_max_angle_rad > 0)) fail("relocalise_max_angle_rad must be > 0");
  if (keyframe_max_frames < 1) fail("keyframe_max_frames must be >= 1");
  if (!(keyframe_track_ratio > 0 && keyframe_track_ratio <= 1)) {
    fail("keyframe_track_ratio must be in (0, 1]");
  }
  if (!(close_depth_m > 0)) fail("close_depth_m must be > 0");
  if (!(depth_point_sigma_scale >= 0)) fail("depth_point_sigma_scale must be >= 0");
  if (!(moving_chi2 > 0)) fail("moving_chi2 must be > 0");
  if (!(moving_min_displacement_m >= 0)) fail("moving_min_displacement_m must be >= 0");
  if (!(moving_box_margin_m >= 0)) fail("moving_box_margin_m must be >= 0");
  if (moving_box_max_age_frames < 0) fail("moving_box_max_age_frames must be >= 0");
}

}  // namespace dspslam::tracking
