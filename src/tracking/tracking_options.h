#pragma once
// Options of the tracker (DESIGN §2 steps 1–5). Defaults follow ORB-SLAM3's RGB-D tracking
// (REFERENCE §4) where a number exists, adapted to LiDAR depth.
#include "features/matcher.h"
#include "features/orb_options.h"
#include "lidar/depth_association.h"
#include "lidar/scan_buffer.h"
#include "optim/pose_only.h"

namespace dspslam::tracking {

struct TrackingOptions {
  features::OrbOptions orb;              ///< ORBextractor.* of the settings
  features::MatcherOptions matcher;      ///< Hamming thresholds, ratio, orientation check
  lidar::DepthAssociationOptions depth;  ///< keypoint depth from LiDAR (strategy, window, σ)
  lidar::ScanBufferOptions scans;        ///< which scans serve a frame
  optim::PoseOnlyOptions pose;           ///< rounds, χ² thresholds
  /// Horizontal field of view of the virtual pinhole keypoints are rectified into (degrees);
  /// 0: the source camera's own intrinsics and size (enough for KITTI-like pinholes and, for a
  /// fisheye, keeps the centre resolution).
  double virtual_fov_deg = 0.0;
  int min_init_depth_points = 100;  ///< keypoints with depth needed to start a map (segment)
  double search_radius_px = 15.0;   ///< motion-model search radius (doubled when < 20 matches)
  double local_radius_px = 3.0;     ///< local-map search radius at level 0
  int max_local_keyframes = 80;     ///< size of the local map
  int min_inliers = 30;             ///< fewer after optimisation: tracking lost
  /// Relocalisation (with a keyframe database, Tracker::SetPlaceRecognition): inliers of the
  /// local-map optimisation that accept a pose found by PnP (ORB-SLAM: 50).
  int relocalise_min_inliers = 50;
  int relocalise_candidates = 5;            ///< database keyframes tried per lost frame
  int relocalise_min_matches = 15;          ///< BoW matches, and PnP inliers, to try a candidate
  double relocalise_ratio = 0.75;           ///< best / second-best distance of a BoW match
  double relocalise_max_angle_rad = 0.004;  ///< PnP inlier angle (≈ 2.8 px at f = 700)
  /// Track against the map without changing it (a loaded map): no keyframes, no new segments;
  /// lost frames relocalise.
  bool localize_only = false;
  int keyframe_max_frames = 10;           ///< a keyframe at least every this many frames (≈ fps)
  double keyframe_track_ratio = 0.75;     ///< ... or when tracked < ratio × the reference's points
  int keyframe_min_close_tracked = 50;    ///< ... or when close tracked points fall below this
  int keyframe_min_close_untracked = 70;  ///< ... while this many close keypoints are untracked
  double close_depth_m = 40.0;            ///< "close" for the above
  /// Keypoints on masks of movable classes neither anchor tracking nor become map points
  /// (moving objects break the static-world assumption); needs masks with the frames.
  bool ignore_movable = true;

  void Check() const;
};

}  // namespace dspslam::tracking
