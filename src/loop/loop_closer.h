#pragma once
// The LoopCloser (DESIGN §2; issue 16): for every keyframe the mapper finishes,
//   1 place recognition: the keyframe's bag of words against the keyframe database, keeping
//     candidates that score above every covisible neighbour, are not covisible themselves and
//     are older than a time gap;
//   2 consistency: a candidate counts only when its covisibility group was also a candidate of
//     the previous keyframes (ORB-SLAM's consistent groups), so one lucky score closes nothing;
//   3 geometric check: keypoints matched to the candidate's map points through the vocabulary
//     tree, PnP RANSAC on the bearings (works for any camera model), then the LiDAR depth of the
//     inliers must agree with the pose: the map is metric, so the loop is an SE3, not a Sim3;
//   4 correction: a pose graph over the segment's keyframes (odometry and strong covisibility
//     edges from the current poses, loop edges from the check), robust (Huber) loss; the map
//     then moves rigidly with each keyframe and the matched points are fused;
//   5 a global BA over the segment (global_ba.h) in its own thread, aborted by a newer loop.
// Steps 1-4 run in the LoopCloser's own thread (or inline in sync mode) and only read the map;
// the correction is handed to the owner (System), which applies it while tracking and local
// mapping are between frames and keyframes, so nothing optimises against a half-moved map.
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <vector>

#include "core/worker_pool.h"
#include "features/vocabulary.h"
#include "geometry/pnp.h"
#include "loop/global_ba.h"
#include "map/keyframe_database.h"
#include "map/map.h"
#include "optim/pose_graph.h"

namespace dspslam::loop {

struct LoopOptions {
  double min_gap_s = 20.0;          ///< candidates must be at least this much older than the query
  int max_candidates = 5;           ///< database results considered per keyframe
  int consistency = 3;              ///< consecutive keyframes that must agree (ORB-SLAM: 3)
  int group_size = 10;              ///< covisible keyframes forming a candidate's group
  int max_hamming = 50;             ///< descriptor distance of a match (ORB-SLAM TH_LOW)
  double match_ratio = 0.75;        ///< best / second-best distance of a match
  int min_matches = 40;             ///< matches before RANSAC
  int min_inliers = 50;             ///< PnP inliers that accept a loop
  double max_angle_rad = 0.004;     ///< PnP inlier angle (≈ 2.8 px at f = 700)
  double max_depth_error = 0.5;     ///< median |LiDAR depth − predicted depth| of inliers, m
  int cooldown_keyframes = 5;       ///< keyframes without detection after a loop is closed
  double sigma_translation = 0.05;  ///< pose-graph edge noise, m per axis
  double sigma_rotation = 0.005;    ///< pose-graph edge noise, rad per axis
  int covisibility_edges = 100;     ///< shared points for an essential-graph covisibility edge
  optim::PoseGraphOptions pose_graph;
  GlobalBaOptions global_ba;  ///< the BA over the whole segment after each correction
  int queue_capacity = 32;    ///< keyframes waiting for the loop closer

  void Check() const;
};

/// A verified loop and the correction it implies.
struct LoopCorrection {
  map::KeyframeId current = map::kNoId;
  map::KeyframeId match = map::kNoId;
  int current_frame = 0, match_frame = 0;    ///< their camera frame indices
  int64_t current_t_ns = 0, match_t_ns = 0;  ///< and times
  int matches = 0, inliers = 0;
  double depth_error_m = 0;  ///< median of the inliers with LiDAR depth
  double correction_m = 0;   ///< how far the current keyframe moves
  double correction_deg = 0;
  std::map<map::KeyframeId, geometry::SE3> T_world_cam;  ///< new poses (pose graph solution)
  /// Map merge (the match is in an older segment, e.g. from before a tracking loss): the
  /// current segment moves rigidly onto it and joins it. -1: a loop within one segment.
  int merge_from = -1, merge_into = -1;
  int segment = -1;  ///< the segment the corrected keyframes are in afterwards
  /// Loop inliers: (current keyframe's keypoint, the old map point it saw).
  std::vector<std::pair<int, map::PointId>> fusions;
  double detect_ms = 0, graph_ms = 0;  ///< place recognition + check, pose graph
};

/// Statistics of one closed loop (stats.json).
struct LoopEvent {
  int current_frame = 0, match_frame = 0;
  bool merge = false;  ///< joined two map segments
  int64_t current_t_ns = 0, match_t_ns = 0;
  int inliers = 0;
  double correction_m = 0, correction_deg = 0;
  double detect_ms = 0, graph_ms = 0, apply_ms = 0;
  int points_fused = 0;
  int objects_merged = 0;  ///< duplicates the revisit had created, merged after the correction
};

/// Applies a correction to the map: poses (Map::ApplyCorrection) and fused points. Returns the
/// per-keyframe corrections T_new_old (for the tracker) and counts the fused points.
std::map<map::KeyframeId, geometry::SE3> ApplyLoopCorrection(const LoopCorrection& correction,
                                                             map::Map* map, int* points_fused);

class LoopCloser {
 public:
  /// `map` and `database` (the keyframes' words; the loop closer adds each keyframe it
  /// processes, the tracker's relocalisation reads it) must outlive the loop closer.
  LoopCloser(std::shared_ptr<const features::Vocabulary> vocabulary, const LoopOptions& options,
             map::Map* map, map::KeyframeDatabase* database);
  ~LoopCloser();
  LoopCloser(const LoopCloser&) = delete;
  LoopCloser& operator=(const LoopCloser&) = delete;

  /// Threaded mode: `on_loop` receives each verified loop (from the loop thread; must not
  /// block). Set before Start().
  void SetLoopHandler(std::function<void(LoopCorrection)> on_loop) {
    on_loop_ = std::move(on_loop);
  }
  void Start();
  void Stop();  ///< finishes what is queued, joins
  /// Queues a keyframe (blocks while full); false after Stop().
  bool Push(map::KeyframeId kf);
  /// The owner applied (or dropped) the last loop: detection resumes.
  void CorrectionDone();

  /// Steps 1-4 for one keyframe in the calling thread (sync mode and the thread body).
  std::optional<LoopCorrection> ProcessKeyframe(map::KeyframeId kf);

 private:
  struct Group {
    std::set<map::KeyframeId> members;
    int consistency = 0;
  };
  std::vector<map::KeyframeId> Candidates(const map::Keyframe& kf, const features::BowVector& bow);
  std::optional<LoopCorrection> Verify(const map::Keyframe& kf, const features::FeatureVector& fk,
                                       map::KeyframeId candidate);
  void SolvePoseGraph(const map::Keyframe& kf, LoopCorrection* c) const;

  std::shared_ptr<const features::Vocabulary> vocabulary_;
  LoopOptions options_;
  map::Map* map_;
  map::KeyframeDatabase* database_;
  std::vector<Group> groups_;  // consistent groups of the previous keyframe
  int cooldown_ = 0;
  std::atomic<bool> correction_pending_{false};
  std::function<void(LoopCorrection)> on_loop_;
  core::WorkerPool<map::KeyframeId> worker_;  // last: stops before the members it uses go
};

}  // namespace dspslam::loop
