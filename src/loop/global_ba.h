#pragma once
// The global bundle adjustment after a loop (DESIGN §2 LoopCloser; ORB-SLAM's "full BA after a
// loop"): the pose graph moves keyframes rigidly, and every point with them, which leaves the
// points of the two sides of the loop slightly apart and the drift spread along the graph's
// edges rather than where it happened. A BA over the whole segment (all keyframes, points, and
// their observations with LiDAR depth) settles both. It can take seconds on a long drive, so it
// runs in its own thread on a copy of the segment, while tracking and local mapping go on; a
// newer loop aborts it (its copy is out of date) and requests a new one. The owner applies a
// finished one like a loop: keyframes and points of the copy take their solution, keyframes
// and points made meanwhile move with their reference keyframe (Map::ApplyCorrection).
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>

#include "core/worker_pool.h"
#include "map/map.h"
#include "optim/bundle_adjustment.h"
#include "optim/map_problem.h"

namespace dspslam::loop {

struct GlobalBaOptions {
  bool enabled = true;        ///< run one after each closed loop and map merge
  int iterations = 10;        ///< LM iterations of the robust pass (ORB-SLAM: 10)
  int refine_iterations = 5;  ///< a second pass without the outliers (0: none)
  int solver_threads = 1;     ///< Ceres threads (the others are busy tracking and mapping)
  /// Niceness of its thread (as the reconstruction workers', ReconstructionPoolOptions): it uses
  /// the time tracking and local mapping leave, so it does not make realtime runs drop frames.
  int nice = 10;

  void Check() const;
};

/// What one global BA did (stats.json "global_ba").
struct GlobalBaStats {
  int segment = -1;
  int keyframes = 0, points = 0, observations = 0, outliers = 0;
  bool aborted = false;  ///< a newer request stopped it
  bool converged = false;
  bool applied = false;  ///< set by the owner: it was current when it arrived and was applied
  double initial_cost = 0, final_cost = 0;
  double ms = 0;        ///< copy + solve (in the adjuster's thread)
  double apply_ms = 0;  ///< writing it into the map (set by the owner)
};

/// One global BA, finished or aborted.
struct GlobalBaResult {
  uint64_t generation = 0;  ///< the request it answers (stale when a newer one came)
  GlobalBaStats stats;
  optim::WindowSolution solution;  ///< empty when aborted
};

class GlobalBundleAdjuster {
 public:
  /// `map` must outlive the adjuster; `scale_factor` is the ORB pyramid's (pixel σ per level).
  GlobalBundleAdjuster(std::shared_ptr<const camera::CameraModel> camera,
                       const GlobalBaOptions& options, double scale_factor, const map::Map* map);
  ~GlobalBundleAdjuster();
  GlobalBundleAdjuster(const GlobalBundleAdjuster&) = delete;
  GlobalBundleAdjuster& operator=(const GlobalBundleAdjuster&) = delete;

  /// Threaded mode: receives each result, aborted ones included (from the adjuster's thread;
  /// must not block). Set before Start().
  void SetResultHandler(std::function<void(GlobalBaResult)> on_result) {
    on_result_ = std::move(on_result);
  }
  void Start();
  /// Finishes the queued request (so the final map has it), joins.
  void Stop();
  /// Aborts the running one and queues a global BA of `segment` (threaded mode).
  void Request(int segment);
  /// No request came after the one `result` answers, so its copy of the map is the latest.
  bool IsCurrent(const GlobalBaResult& result) const { return result.generation == generation_; }

  /// Copies the segment and solves it in the calling thread (sync mode and the thread body);
  /// aborted when a request newer than `generation` arrives meanwhile.
  GlobalBaResult Run(int segment, uint64_t generation) const;
  /// The generation a Run() in sync mode should carry.
  uint64_t generation() const { return generation_; }

 private:
  struct Job {
    int segment = -1;
    uint64_t generation = 0;
  };
  std::shared_ptr<const camera::CameraModel> camera_;
  GlobalBaOptions options_;
  double scale_factor_;
  const map::Map* map_;
  std::atomic<uint64_t> generation_{0};
  std::function<void(GlobalBaResult)> on_result_;
  core::WorkerPool<Job> worker_;  // last: stops before the members it uses go
};

}  // namespace dspslam::loop
