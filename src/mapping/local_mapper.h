#pragma once
// The LocalMapper (DESIGN §2): for every keyframe the tracker inserts, culls recent points,
// triangulates new points for keypoints without LiDAR depth, runs local BA (Ceres,
// SPARSE_SCHUR) and culls redundant keyframes. Owns its thread (Start/Stop); ProcessKeyframe()
// runs the same work inline for the synchronous mode.
#include <chrono>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <vector>

#include "camera/camera_model.h"
#include "core/worker_pool.h"
#include "map/map.h"
#include "objects/object_front_end.h"
#include "optim/bundle_adjustment.h"

namespace dspslam::mapping {

struct MappingOptions {
  optim::BaOptions ba;               ///< local BA iterations and χ² thresholds
  bool local_ba = true;              ///< run local BA per keyframe
  bool object_edges = true;          ///< joint BA: camera–object edges of reconstructed objects
  int ba_free_keyframes = 10;        ///< keyframes optimised (the new one and covisible ones)
  int ba_fixed_keyframes = 20;       ///< keyframes that see the window's points, held fixed
  int triangulation_neighbours = 5;  ///< covisible keyframes searched for new points
  double min_parallax_deg = 1.0;     ///< triangulated rays must differ by at least this
  double cull_found_ratio = 0.25;    ///< recent points found in fewer of their views: erased
  int cull_min_observations = 2;     ///< recent points seen by fewer keyframes after 2: erased
  double keyframe_redundancy = 0.9;  ///< a keyframe whose points are this much seen by ...
  int keyframe_redundant_observers = 3;  ///< ... this many other keyframes is culled
  double scale_factor = 1.2;             ///< ORB pyramid scale (pixel σ per level)
  int queue_capacity = 16;               ///< keyframes waiting for the mapper

  void Check() const;
};

/// A keyframe handed to the mapper, with what only the tracker had: its deskewed LiDAR points and
/// the frame's 2D detections (for the object front end; both may be empty).
struct KeyframeJob {
  map::KeyframeId keyframe = map::kNoId;
  std::vector<geometry::Vec3> points_cam;
  std::vector<detect::Detection2D> detections_2d;
  int frames_at_push = 0;  ///< frames tracked when the keyframe was handed over
  std::chrono::steady_clock::time_point handed_over = std::chrono::steady_clock::now();
  // 3D boxes from a file (see KeyframeObjectsInput); a flag rather than std::optional because
  // g++ 12 warns falsely (-Wuninitialized) on moving an optional vector through the queue.
  bool has_detections_3d = false;
  std::vector<detect::Detection3D> detections_3d;
};

/// Per-keyframe timings (milliseconds) for stats.json.
struct MappingTimes {
  int frame_index = 0;
  double cull_points_ms = 0, triangulate_ms = 0, ba_ms = 0, cull_keyframes_ms = 0, objects_ms = 0,
         total_ms = 0;
  int new_points = 0, culled_points = 0, culled_keyframes = 0, ba_outliers = 0;
  /// Keyframe BA latency (paper's efficiency table): frames tracked while the mapper was busy
  /// with this keyframe, from its hand-over to the end of its processing.
  int latency_frames = 0;
};

class LocalMapper {
 public:
  /// `map` must outlive the mapper.
  LocalMapper(std::shared_ptr<const camera::CameraModel> camera, const MappingOptions& options,
              map::Map* map);
  ~LocalMapper();
  LocalMapper(const LocalMapper&) = delete;
  LocalMapper& operator=(const LocalMapper&) = delete;

  void Start();
  /// Processes what is queued, then joins the thread.
  void Stop();
  /// Queues a keyframe (blocks while the queue is full). False after Stop().
  bool Push(KeyframeJob job);
  /// Objects: the front end runs before local BA on every keyframe (not owned; may be null).
  /// Finished reconstructions put a "results ready" note in the mapper's inbox so they reach
  /// the map at once (Alg. 2: the mapper drains the results without blocking).
  void SetObjectFrontEnd(objects::ObjectFrontEnd* front_end);
  /// Called with each keyframe once the mapper is done with it (e.g. to hand it to the
  /// LoopCloser), in the mapper's thread (sync mode: the caller's). Set before Start().
  void SetKeyframeDone(std::function<void(map::KeyframeId)> done) {
    keyframe_done_ = std::move(done);
  }
  /// Waits for the keyframe being processed, then holds the mapper until Resume(): the caller
  /// may move the map (loop correction) without racing local BA. No-op before Start().
  void PauseAndWait() { inbox_.PauseAndWait(); }
  void Resume() { inbox_.Resume(); }
  /// How many frames have been tracked so far (for MappingTimes::latency_frames).
  void SetFrameCounter(std::function<int()> frames_done) { frames_done_ = std::move(frames_done); }
  /// Whether the mapper has nothing queued or running (for the tracker's keyframe decision).
  bool idle() const { return inbox_.idle(); }

  /// The whole per-keyframe work, in the calling thread (synchronous mode, and the thread body).
  void ProcessKeyframe(KeyframeJob job);
  /// Applies the finished reconstructions (what a "results ready" note in the inbox does).
  void IntegrateObjectResults();

  std::vector<MappingTimes> times() const;

 private:
  // One inbox for both kinds of work: a keyframe, or (none) "reconstruction results are
  // ready". The job sits behind a pointer because g++ 12 warns falsely (-Wuninitialized) on
  // moving a variant of it through the queue.
  struct InboxItem {
    std::unique_ptr<KeyframeJob> keyframe;
  };

  int CullRecentPoints(map::KeyframeId kf);
  int Triangulate(map::KeyframeId kf);
  int LocalBundleAdjustment(map::KeyframeId kf);
  int CullKeyframes(map::KeyframeId kf);

  std::shared_ptr<const camera::CameraModel> camera_;
  MappingOptions options_;
  map::Map* map_;
  objects::ObjectFrontEnd* objects_ = nullptr;
  std::function<int()> frames_done_;
  std::function<void(map::KeyframeId)> keyframe_done_;
  std::deque<map::PointId> recent_;  // points created lately, checked by CullRecentPoints
  mutable std::mutex times_mutex_;
  std::vector<MappingTimes> times_;
  core::WorkerPool<InboxItem> inbox_;  // last: its thread stops before the members it uses go
};

}  // namespace dspslam::mapping
