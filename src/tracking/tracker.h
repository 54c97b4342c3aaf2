#pragma once
// The Tracker (DESIGN §2 steps 1–5): ORB on the raw image, keypoints rectified into the virtual
// pinhole, LiDAR depth from the scans around the image time (deskewed with the motion model),
// motion-model and local-map tracking with pose-only optimisation, keyframe decision. It runs in
// whatever thread calls Track() (the System owns that thread); the map is shared with the
// LocalMapper through the map's own locks.
#include <map>
#include <memory>
#include <optional>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "camera/camera_model.h"
#include "camera/virtual_pinhole.h"
#include "features/matcher.h"
#include "features/orb_extractor.h"
#include "features/vocabulary.h"
#include "lidar/deskew.h"
#include "lidar/lidar_options.h"
#include "lidar/scan_buffer.h"
#include "map/keyframe_database.h"
#include "map/map.h"
#include "tracking/tracking_options.h"

namespace dspslam::tracking {

struct FrameInput {
  int index = 0;
  int64_t t_ns = 0;
  cv::Mat image;         ///< 8-bit grey or BGR
  cv::Mat movable_mask;  ///< optional CV_8U, non-zero on objects of movable classes
  /// The object layer's moving objects (Map::MovingObjects): their boxes, predicted to this
  /// frame, keep keypoints and LiDAR points out (TrackingOptions::moving_box_margin_m).
  std::vector<map::MovingObject> moving_objects;
};

enum class TrackingState {
  kNotInitialised,  ///< no map yet (too little depth so far)
  kOk,              ///< tracked
  kNewSegment,      ///< tracking was lost; a new map segment starts at this frame
  kLost,            ///< lost, and the frame had too little depth to start a new segment
};
const char* ToString(TrackingState state);

struct StageTimes {
  double orb_ms = 0, depth_ms = 0, motion_ms = 0, local_map_ms = 0, keyframe_ms = 0, total_ms = 0;
};

struct TrackResult {
  int frame_index = 0;
  int64_t t_ns = 0;
  TrackingState state = TrackingState::kNotInitialised;
  int segment = 0;
  /// Pose when state is kOk or kNewSegment: T_world_cam = pose(reference) · T_ref_cam, so later
  /// corrections of the reference keyframe (BA) carry over to the frame.
  geometry::SE3 T_world_cam;
  map::KeyframeId reference = map::kNoId;
  geometry::SE3 T_ref_cam;
  map::KeyframeId new_keyframe = map::kNoId;  ///< set when this frame became a keyframe
  int num_features = 0, num_depth = 0, num_matches = 0, num_inliers = 0;
  int num_moving =
      0;  ///< keypoint tracks the motion check keeps out (TrackingOptions::reject_moving)
  int num_in_moving_boxes = 0;  ///< keypoints kept out by the object layer's moving boxes
  StageTimes times;
  /// When this frame became a keyframe: its LiDAR points, camera frame, deskewed to the image
  /// time (the object front end detects objects in them). Empty otherwise.
  std::vector<geometry::Vec3> keyframe_points;
  /// The motion estimate after this frame (body twist per second), e.g. to move boxes detected
  /// in a scan to the image time.
  lidar::CameraMotion motion;
};

class Tracker {
 public:
  /// `map` must outlive the tracker. Throws std::invalid_argument when options fail Check().
  Tracker(std::shared_ptr<const camera::CameraModel> camera,
          std::optional<lidar::LidarOptions> lidar, const TrackingOptions& options, map::Map* map);

  /// LiDAR scans, in arrival order (LiDAR clock).
  void AddScan(lidar::LidarScan scan);
  /// Tracks one frame. `mapper_idle`: whether local mapping could take a keyframe now (the
  /// keyframe decision inserts more eagerly when it is).
  TrackResult Track(const FrameInput& frame, bool mapper_idle);

  /// Relocalisation: a lost frame is looked up in `database` (keyframes' words) and, when a
  /// candidate's points give a PnP pose that the local map confirms, tracking goes on in that
  /// candidate's segment instead of starting a new one. Both must outlive the tracker; the
  /// database may be filled by another thread (it locks itself).
  void SetPlaceRecognition(std::shared_ptr<const features::Vocabulary> vocabulary,
                           const map::KeyframeDatabase* database) {
    vocabulary_ = std::move(vocabulary);
    database_ = database;
  }

  /// A loop correction moved the map (T_new_old per keyframe, Map::ApplyCorrection): the last
  /// frame moves with the reference keyframe, so the motion model keeps predicting into the
  /// corrected map. `merged` (from, into): segment `from` became part of `into` (map merge), and
  /// tracking goes on in `into`. Call between frames.
  void ApplyMapCorrection(const std::map<map::KeyframeId, geometry::SE3>& T_new_old,
                          std::optional<std::pair<int, int>> merged = std::nullopt);

  const features::OrbExtractor& extractor() const { return extractor_; }
  const camera::VirtualPinhole& virtual_camera() const { return *virtual_; }

 private:
  struct FrameData;  // keypoints, bearings, depth, matches of the current frame
  struct LastFrame {
    bool valid = false;
    int64_t t_ns = 0;
    geometry::SE3 T_world_cam;
    features::FeatureSet features;
    std::vector<geometry::Vec3> p_world;  // per keypoint: matched map point or depth point
    std::vector<map::PointId> points;     // per keypoint: map point id or kNoId
    std::vector<bool> has_position;
    std::vector<geometry::Vec3> anchor;  // per keypoint: its track's (FrameData::anchor)
    std::vector<bool> has_anchor;
    std::vector<bool> moving;
  };

  /// `predicted`: the motion model's pose, to place the moving objects' boxes in the camera.
  void ExtractAndAssociate(const FrameInput& input, const geometry::SE3& predicted, FrameData* f,
                           TrackResult* r);
  /// PnP against the best database candidates, confirmed by the local map; true when the frame
  /// is tracked again (f->T_world_cam, reference_ and segment_ set).
  bool Relocalise(FrameData* f, TrackResult* r);
  bool StartSegment(const FrameInput& input, FrameData* f, const geometry::SE3& T_world_cam,
                    TrackResult* r);
  int TrackLastFrame(FrameData* f, const geometry::SE3& predicted);
  int TrackLocalMap(FrameData* f);
  int Optimise(FrameData* f);
  /// Matches (after Optimise: inliers) that are map points, not the last frame's depth points.
  static int MapInliers(const FrameData& f);
  /// The motion check (TrackingOptions::reject_moving) after the pose is found: tracks whose
  /// depth point lies off their anchor, or off the map point they were matched to
  /// (`map_matches`: keypoint, point before the optimisation), are flagged moving and lose their
  /// match, and such map points are erased; tracks with depth and no anchor yet get one.
  /// Returns how many inlier matches it removed (the pose is then optimised again).
  int CheckTrackMotion(FrameData* f, const std::vector<std::pair<int, map::PointId>>& map_matches);
  /// Whether keypoint i's present LiDAR point `p_cam` (camera frame; T_cam_world the frame's
  /// pose) lies off `p_world` beyond the noise of both (TrackingOptions::moving_chi2,
  /// moving_min_displacement_m).
  bool MovedOff(const FrameData& f, int i, const geometry::Vec3& p_cam,
                const geometry::SE3& T_cam_world, const geometry::Vec3& p_world) const;
  bool NeedKeyframe(const FrameData& f, bool mapper_idle) const;
  map::KeyframeId InsertKeyframe(const FrameInput& input, const FrameData& f);
  void Remember(const FrameData& f);
  /// A new keyframe's LiDAR points in the camera frame at its image time (TrackResult::
  /// keyframe_points): `depth_points`, those of the keypoint depth, unless the keyframe gap
  /// selects other scans.
  std::vector<geometry::Vec3> KeyframePoints(int64_t t_image_ns,
                                             std::vector<geometry::Vec3> depth_points) const;

  std::shared_ptr<const camera::CameraModel> camera_;
  std::optional<lidar::LidarOptions> lidar_;
  TrackingOptions options_;
  map::Map* map_;
  double rad_per_px_ = 1e-3;  // angle of one pixel at the image centre
  features::OrbExtractor extractor_;
  std::shared_ptr<const camera::VirtualPinhole> virtual_;
  lidar::DepthAssociator depth_;
  std::optional<lidar::ScanBuffer> scans_;
  std::shared_ptr<const features::Vocabulary> vocabulary_;  // relocalisation (may be null)
  const map::KeyframeDatabase* database_ = nullptr;

  int segment_ = -1;      // the segment being tracked (-1: none yet)
  int next_segment_ = 0;  // id of the next new segment (merged ones are never reused)
  LastFrame last_;
  lidar::CameraMotion motion_;  // body twist per second from the last two tracked frames
  bool motion_known_ = false;   // motion_ was estimated (not the initial zero)
  bool provisional_ = false;    // the segment's map was made from LiDAR points not deskewed
  map::KeyframeId reference_ = map::kNoId;
  int reference_tracked_ = 0;  // tracked points of the reference keyframe when inserted
  int last_keyframe_frame_ = 0;
  int frames_since_keyframe_ = 0;
};

}  // namespace dspslam::tracking
