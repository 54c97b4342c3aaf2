#pragma once
// The System (DESIGN §2, §4): wires the Tracker thread and the LocalMapper thread around one
// map, in three modes:
//  - offline:  every frame is tracked, as fast as possible (the caller blocks when the tracker
//              falls behind by more than a few events);
//  - realtime: the caller plays the sensors at their rate; a frame that arrives while the
//              previous one still waits for the tracker is dropped (counted), so latency stays
//              bounded by one frame;
//  - sync:     every stage runs inline in the caller's thread, in order: deterministic.
// The system never reads files (apps feed it from a reader; DESIGN §3).
#include <atomic>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "camera/camera_model.h"
#include "core/worker_pool.h"
#include "lidar/lidar_options.h"
#include "loop/loop_closer.h"
#include "map/map.h"
#include "mapping/local_mapper.h"
#include "tracking/tracker.h"

namespace dspslam::system {

enum class RunMode { kOffline, kRealtime, kSync };
const char* ToString(RunMode mode);
std::optional<RunMode> ParseRunMode(const std::string& name);

struct SystemOptions {
  RunMode mode = RunMode::kOffline;    ///< see the file comment
  tracking::TrackingOptions tracking;  ///< features, depth, tracking thresholds
  mapping::MappingOptions mapping;     ///< local mapping and BA
  int input_queue_capacity = 8;        ///< sensor events waiting for the tracker
  /// Objects (paper Alg. 1/2): set to map objects (needs LiDAR for the 3D detector).
  std::optional<objects::ObjectsOptions> objects;
  objects::FrontEndOptions front_end;  ///< detector, reconstruction workers (0: SR)
  /// Loop closing (issue 16): set to run the LoopCloser; needs `vocabulary`. With a vocabulary
  /// the tracker also relocalises in the map after a loss.
  std::optional<loop::LoopOptions> loop;
  std::shared_ptr<const features::Vocabulary> vocabulary;  ///< place recognition's words

  void Check() const;
};

/// One input frame's outcome with its final pose (resolved against the optimised map).
struct FrameRecord {
  tracking::TrackResult track;
  geometry::SE3 T_world_cam;  ///< final pose (valid when track.state is kOk or kNewSegment)
  bool has_pose() const {
    return track.state == tracking::TrackingState::kOk ||
           track.state == tracking::TrackingState::kNewSegment;
  }
};

struct SystemStats {
  int frames_received = 0;
  int frames_dropped = 0;  ///< realtime mode only
  int frames_tracked = 0;  ///< state ok or new segment
  int frames_lost = 0;     ///< state lost
  int frames_not_initialised = 0;
  int segments = 0;      ///< map segments started (tracking losses + 1)
  int map_segments = 0;  ///< segments left in the map at the end (merges join them)
  int keyframes = 0, keyframes_inserted = 0, map_points = 0;
};

class System {
 public:
  /// `lidar`: calibration when the sequence has a LiDAR (metric scale needs it). `initial_map`:
  /// a saved map to start from (io::ReadMapFile); with tracking.localize_only the system tracks
  /// against it without changing it.
  System(std::shared_ptr<const camera::CameraModel> camera,
         std::optional<lidar::LidarOptions> lidar, const SystemOptions& options,
         std::optional<map::MapContents> initial_map = std::nullopt);
  ~System();
  System(const System&) = delete;
  System& operator=(const System&) = delete;

  /// Starts the threads (no-op in sync mode).
  void Start();
  /// Feeds one scan (never dropped) and, optionally, the 3D boxes detected in it (LiDAR frame
  /// at the scan time; used for keyframes instead of the classical detector). Events must come
  /// in time order (camera clock).
  void AddScan(lidar::LidarScan scan,
               std::optional<std::vector<detect::Detection3D>> detections = std::nullopt);
  /// Feeds one frame with its 2D detections (may be empty). Returns false when realtime mode
  /// dropped it.
  bool AddFrame(tracking::FrameInput frame, std::vector<detect::Detection2D> detections = {});
  /// Processes everything queued, then joins the threads. Idempotent.
  void Stop();

  /// Every received frame in order (dropped ones excluded), with final poses. Call after Stop().
  std::vector<FrameRecord> Frames() const;
  SystemStats Stats() const;
  std::vector<mapping::MappingTimes> MappingTimes() const { return mapper_.times(); }
  /// The loops closed so far (thread-safe).
  std::vector<loop::LoopEvent> Loops() const;
  /// The global BAs run after them so far, aborted ones included (thread-safe).
  std::vector<loop::GlobalBaStats> GlobalBas() const;
  /// The object front end's figures (empty without objects).
  objects::FrontEndStats ObjectStats() const;
  const map::Map& map() const { return map_; }
  const SystemOptions& options() const { return options_; }
  /// Frames processed so far (for progress lines; thread-safe).
  int frames_done() const { return frames_done_.load(); }

 private:
  struct FrameEvent {
    tracking::FrameInput frame;
    std::vector<detect::Detection2D> detections;
  };
  struct ScanEvent {
    lidar::LidarScan scan;
    bool has_detections = false;  // (not std::optional: see mapping::KeyframeJob)
    std::vector<detect::Detection3D> detections;
  };
  using Event = std::variant<FrameEvent, ScanEvent>;
  /// The boxes of the scan nearest the keyframe time, moved to the image time.
  std::optional<std::vector<detect::Detection3D>> BoxesFor(const tracking::TrackResult& r) const;
  void Handle(Event event);
  /// Applies a verified loop while the tracker is between frames and the mapper is held.
  void ApplyLoop(const loop::LoopCorrection& correction, bool rebase_tracker);
  /// Threaded modes: applies the loop the LoopCloser and the global BA the adjuster left, if
  /// any (tracker thread, or Stop()).
  void ApplyPendingLoop(bool rebase_tracker);
  /// Writes a global BA into the map when no newer loop made it stale (mapper held).
  void ApplyGlobalBa(loop::GlobalBaResult result, bool rebase_tracker);

  SystemOptions options_;
  map::Map map_;
  tracking::Tracker tracker_;
  std::unique_ptr<objects::ObjectFrontEnd> objects_;
  mapping::LocalMapper mapper_;
  map::KeyframeDatabase database_;  // keyframes' words: loop closing and relocalisation
  std::unique_ptr<loop::LoopCloser> loop_;
  std::unique_ptr<loop::GlobalBundleAdjuster> global_ba_;
  mutable std::mutex loop_mutex_;
  std::optional<loop::LoopCorrection> pending_loop_;  ///< guarded by loop_mutex_
  std::optional<loop::GlobalBaResult> pending_ba_;    ///< guarded by loop_mutex_
  std::atomic<bool> loop_waiting_{false};             ///< pending_loop_ or pending_ba_ is set
  std::vector<loop::LoopEvent> loops_;                ///< guarded by loop_mutex_
  std::vector<loop::GlobalBaStats> global_bas_;       ///< guarded by loop_mutex_
  std::atomic<int> frames_waiting_{0};
  std::atomic<int> frames_done_{0};
  std::atomic<int> frames_dropped_{0};
  int frames_received_ = 0;
  bool stopped_ = false;
  mutable std::mutex results_mutex_;
  std::vector<tracking::TrackResult> results_;
  std::optional<lidar::LidarOptions> lidar_;
  std::deque<std::pair<int64_t, std::vector<detect::Detection3D>>> scan_boxes_;  // camera clock
  core::WorkerPool<Event> tracking_;  // the tracker thread; last, so it stops first
};

}  // namespace dspslam::system
