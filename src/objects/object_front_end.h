#pragma once
// The object front end of a keyframe (paper Alg. 1; DESIGN §2 "Object front end"): 3D boxes
// (classical LiDAR detector on the keyframe's deskewed points) and 2D instances (masks) →
// per-class thresholds → fisheye masks rectified → global greedy 2D–3D matching → class-aware
// map association → observations of known objects, and placeholders for new ones inserted at
// once from their 3D box with a reconstruction task (Alg. 2). Results are integrated without
// blocking. Called from the LocalMapper thread.
#include <chrono>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <vector>

#include "camera/camera_model.h"
#include "camera/virtual_pinhole.h"
#include "detect/detection.h"
#include "detect/lidar_detector.h"
#include "map/map.h"
#include "objects/class_registry.h"
#include "objects/mask_rays.h"
#include "objects/reconstruction_pool.h"

namespace dspslam::objects {

/// What the front end needs of one keyframe (a snapshot: values, no references into the map).
struct KeyframeObjectsInput {
  map::KeyframeId keyframe = map::kNoId;
  int frame_index = 0;
  int segment = 0;
  geometry::SE3 T_world_cam;
  /// When tracking handed the keyframe to the mapper: object latency counts from here, so it
  /// includes the keyframe's wait for a mapper busy with inline (SR) reconstructions.
  std::chrono::steady_clock::time_point handed_over = std::chrono::steady_clock::now();
  std::vector<geometry::Vec3> points_cam;          ///< LiDAR points deskewed to the image time
  std::vector<detect::Detection2D> detections_2d;  ///< raw-image masks (may be empty)
  /// 3D boxes from a file (LiDAR frame, moved to the image time); unset: the classical LiDAR
  /// detector runs on points_cam.
  std::optional<std::vector<detect::Detection3D>> detections_3d;
};

struct FrontEndOptions {
  ReconstructionPoolOptions pool;         ///< workers (0: synchronous reconstruction, SR)
  detect::LidarDetectorOptions detector;  ///< the classical 3D detector
  double box_margin_m = 0.15;             ///< points within this of a box belong to it
  /// Points lower than this above a box's bottom are left out: LiDAR returns from the ground
  /// around and under an object lie inside its box and pulled the shape's underside down to
  /// the road (cars came out ~20 % too big and ~0.2 m too low on the fisheye preset).
  double ground_clearance_m = 0.15;
  int max_points_per_task = 250;  ///< surface-term points per observation (subsampled)
  /// Render-term rays per view of an object with a mask (0 and 0: the surface term only).
  MaskRayOptions rays;
  /// A static object is re-detected within decimetres: one farther than
  /// min(moving_threshold_m, moving_fraction × r_c) from its box has moved (flagged moving). The
  /// fraction keeps a walking pedestrian (≈ 0.4 m per keyframe, r_c ≈ 0.9 m) from leaving its
  /// radius before it counts as moving (it then became a duplicate). An object whose box still
  /// holds LiDAR points of the keyframe has not moved, so it takes only candidates within half
  /// its class's mean length l_c along its heading and half its mean width w_c across, instead
  /// of r_c: the next object of a row parked end to end is a length away, one parked side by side
  /// a width away, both within r_c (≈ 4.9 m for cars; such a car "moved" onto its neighbour, and
  /// a motorcycle took its neighbour's boxes), while the box centre of a long truck seen in part
  /// still slides by metres along its length between keyframes.
  double moving_threshold_m = 1.0;
  double moving_fraction = 0.4;
  /// LiDAR points of the keyframe (above the ground clearance) in an object's box that say it
  /// is still there.
  int occupied_min_points = 5;
  int refine_every = 2;      ///< re-run a reconstruction every N observations
  int max_views = 4;         ///< recent views an object's tasks use
  int mesh_resolution = 32;  ///< online marching cubes grid (REFERENCE §5)
  /// A 2D detector runs (masks come with the frames): only boxes matched to a mask become
  /// candidates (paper Alg. 1: D_valid); without one, every 3D box is a candidate.
  bool require_mask = false;
  /// Spurious objects: one seen in no keyframe but its first after this many keyframes is
  /// removed (a false detection is rarely repeated; a real object near the route is).
  int cull_after_keyframes = 4;
  /// Fisheye cameras: the masks are rectified into virtual pinholes, and the LiDAR points
  /// projected there, for the 2D–3D matching and the render term's rays. mask_fov_deg is each
  /// pinhole's horizontal field of view (degrees, < 180; 0: the camera's own focal length);
  /// with mask_turn_deg > 0 two more pinholes are turned by ± mask_turn_deg about the camera's
  /// vertical axis, and each box uses the one nearest its bearing. One pinhole of the camera's
  /// focal length covered 118° on the fisheye preset, one of 140° ±70°: objects farther to the
  /// side had all their points outside it (seed 3: four pedestrians and a motorcycle). Three of
  /// 100° turned by 60° cover ±110° (a 190° lens) and keep 2.3× the centre resolution of the
  /// 140° one (focal length 430 px against 186 px at 1024 px width).
  double mask_fov_deg = 100.0;
  double mask_turn_deg = 60.0;
  void Check() const;
};

/// The paper's efficiency columns (ms unless said).
struct FrontEndStats {
  std::vector<double> detection_ms;  ///< detection + matching + association per keyframe
  /// Object latency (the paper's table), per keyframe: how long object work holds the mapping
  /// thread, from the start of the keyframe's Alg. 1 until the next keyframe's. It counts Alg. 1,
  /// the reconstructions when they run inline (SR), and every integration of results meanwhile
  /// (at the end of Alg. 1, between local BA iterations, on wake-ups). The paper reads this
  /// column as the mapping-thread latency ("mapping latency peaks (> 500 ms)" in SR, "cutting the
  /// mean map latency to one-third" in AR): what asynchronous reconstruction takes off the mapper.
  std::vector<double> object_latency_ms;
  /// Result latency, per reconstruction: from the hand-over to the mapper of the keyframe that
  /// observed the object (the placeholder or the new observation enters the map when the mapper
  /// gets to it) to the reconstruction's result being in the map. Not in the paper's table; on
  /// two cores the workers share the CPU with tracking and mapping, so AR shortens it less.
  std::vector<double> result_latency_ms;
  /// The part of it after the task was created (queue wait + compute in AR, the inline
  /// reconstructions of the same keyframe in SR).
  std::vector<double> task_latency_ms;
  std::vector<double> object_compute_ms;
  /// LiDAR points the keyframe brought (KeyframeObjectsInput::points_cam), per keyframe.
  std::vector<double> keyframe_points;
  int keyframes = 0, candidates = 0, created = 0, associated = 0, reconstructions = 0, culled = 0;
  int merged = 0;            ///< duplicates merged after loops
  int refinement_tasks = 0;  ///< tasks that refine the pose with the code fixed (the rest fit both)
  // Ablation counts, from the source ids detections carry (the simulator's object ids; 0 when
  // unknown): 2D–3D pairs whose box and mask belong to different objects, and associations of a
  // candidate with a map object that another source object owns (the object's first source).
  int pairs = 0, wrong_pairs = 0, false_associations = 0;
};

class ObjectFrontEnd {
 public:
  /// `map` must outlive the front end; `T_cam_lidar` maps LiDAR points into the camera.
  ObjectFrontEnd(std::shared_ptr<const camera::CameraModel> camera,
                 const geometry::SE3& T_cam_lidar, ObjectsOptions objects,
                 const FrontEndOptions& options, map::Map* map);

  /// Alg. 1 for one keyframe; submits reconstruction tasks; integrates finished results.
  void ProcessKeyframe(const KeyframeObjectsInput& input);
  /// Applies finished reconstructions to the map without waiting (Alg. 2: drain the results).
  int IntegrateResults();
  /// Called when a worker finishes a result (asynchronous mode), e.g. to wake the mapper.
  void SetResultCallback(std::function<void()> on_result) {
    pool_.SetResultCallback(std::move(on_result));
  }
  /// Waits for every task, integrates everything, stops the workers.
  void Finish();

  /// A loop correction moved the map (T_new_old per keyframe, map::Map::ApplyCorrection): the
  /// objects' recent views and reference cameras move with their keyframes, so reconstructions
  /// still running land in the corrected map. Call while the mapper is held.
  void OnMapCorrected(const std::map<map::KeyframeId, geometry::SE3>& T_new_old);
  /// The paper's global re-association after a loop: objects of one class whose centres are
  /// within half the class's association radius r_c on the ground are one object seen twice
  /// (before and after the revisit). The older keeps the other's observations and views and is
  /// refitted at its next observation; the other is erased. Returns how many were merged.
  int MergeDuplicates();

  FrontEndStats stats() const;
  const ClassRegistry& registry() const { return registry_; }

 private:
  /// Distance beyond which a re-detected object of class `cls` has moved (see the options).
  double MovingThreshold(const std::string& cls) const;

  struct ObjectRecord {  // front-end bookkeeping per object (not map state)
    int version = 0;
    int observations_since_task = 0;
    bool multi_view_fitted = false;  // a pose + shape fit over max_views views is in the map
    int created_at = 0;              // keyframe count of the front end when created
    int source_id = 0;               // source id of the detection that created it (ablation counts)
    int last_frame = 0;              // frame index of its latest observation
    // Moving objects: world-frame displacement per frame between their last two observations,
    // so that association looks for them where they have gone meanwhile.
    geometry::Vec3 velocity = geometry::Vec3::Zero();
    map::KeyframeId ref_keyframe = map::kNoId;           // reference keyframe of the latest task
    std::chrono::steady_clock::time_point observed;      // keyframe hand-over, latest version
    std::chrono::steady_clock::time_point task_created;  // of the latest version
    geometry::SE3 T_world_ref;                           // reference camera of the last task
    // Recent views: T_world_cam and what that camera saw (points, mask rays; T_ref_cam unset).
    std::deque<std::pair<geometry::SE3, shape::ShapeObservation>> views;
  };

  std::shared_ptr<const camera::CameraModel> camera_;
  /// Fisheye cameras: the virtual pinholes of the mask rectification (FrontEndOptions
  /// mask_fov_deg, mask_turn_deg); empty for a pinhole camera, whose raw masks are used.
  std::vector<camera::VirtualPinhole> mask_cameras_;
  geometry::SE3 T_cam_lidar_;
  ClassRegistry registry_;
  FrontEndOptions options_;
  map::Map* map_;
  detect::LidarDetector detector_;
  ReconstructionPool pool_;
  std::map<map::ObjectId, ObjectRecord> records_;
  mutable std::mutex stats_mutex_;
  FrontEndStats stats_;
};

}  // namespace dspslam::objects
