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
  /// The last frame's LiDAR depth points (keypoints with depth that are no map points yet): in a
  /// frame with at least min_inliers map-point matches their noise (pixel and depth σ) counts
  /// this many times larger. 4: they still help where the map is thin (a fisheye's periphery)
  /// but no longer pull the pose along with a creeping queue; 1: as map points (the tracker
  /// before issue 17); 0: left out (ORB-SLAM3's SLAM mode). Below min_inliers map matches they
  /// count in full; in localize_only mode they are always left out then.
  double depth_point_sigma_scale = 4.0;
  /// Motion check without a detector (issue 17): every keypoint track keeps the world point of
  /// its first LiDAR depth (its anchor) for as long as it is matched frame to frame; once the
  /// track's present depth point, placed with the tracked pose, lies off its anchor beyond
  /// what the noise allows, the track is on something that moves and neither anchors tracking
  /// nor becomes a map point again. A static point stays at its anchor however long the track.
  bool reject_moving = true;
  /// χ² (3 dof: depth and the two lateral directions) of present point against anchor above
  /// which a track moves; 16.27 is χ²(3, 99.9 %), so about one static track in a thousand is
  /// dropped per frame.
  double moving_chi2 = 16.27;
  /// ... and the displacement must exceed this (metres), so that the pose's own error at range
  /// never flags static structure (a creeping vehicle passes it within a few frames).
  double moving_min_displacement_m = 0.15;
  /// Use the object layer's moving objects (FrameInput::moving_objects; `run --moving-boxes`).
  /// Off by default: on the simulated queue they keep the convoy out (seed 101: ATE 0.30 m →
  /// 0.03 m with the old tracker), but on the real KITTI clip the classical detector's boxes of
  /// the creeping queue hid 65–85 % of the keypoints and tracking broke into 3 segments.
  bool use_moving_boxes = false;
  /// Each box of a moving object, moved to the
  /// frame with the object's velocity and grown by this on every side (metres: the prediction's
  /// and the box's error), keeps out the keypoints whose rays pass through it and the LiDAR
  /// points inside it (so they give no depth either).
  double moving_box_margin_m = 0.5;
  /// Boxes of moving objects last seen longer ago than this many frames are not predicted any
  /// more (an object that stopped or left would keep a box moving on without it).
  int moving_box_max_age_frames = 20;

  void Check() const;
};

}  // namespace dspslam::tracking
