#pragma once
// How well loops were closed (issue 16), against the ground-truth trajectory: which of the
// run's loops join places that really are the same (a false loop bends the map), and how many
// of the revisits the drive offered were found. A revisit is a stretch of the drive that passes
// within `revisit_radius_m` of where the camera was at least `min_gap_s` earlier; it is "same
// direction" when the headings then differ by less than `max_heading_deg` (what a forward
// camera can recognise), "opposite" when they differ by more than 180° − max_heading_deg.
#include <vector>

#include "io/trajectory.h"

namespace dspslam::eval {

struct LoopEvalOptions {
  double true_loop_distance_m = 10.0;  ///< a loop whose two cameras were closer is true
  double revisit_radius_m = 5.0;       ///< a pass this close to an older one is a revisit
  double min_gap_s = 20.0;             ///< ... when the older one is at least this much earlier
  double max_heading_deg = 45.0;       ///< same direction below, opposite above 180° − this
  double sample_s = 0.5;               ///< ground truth is scanned at this step
  double join_s = 3.0;                 ///< revisit samples closer in time form one revisit
  void Check() const;
};

/// One closed loop: the times of its two keyframes (seconds, camera clock).
struct LoopTimes {
  double t_s = 0, match_t_s = 0;
};

struct Revisit {
  double start_s = 0, end_s = 0;
  bool same_direction = true;
  bool detected = false;  ///< a true loop closed during it (± join_s)
};

struct LoopReport {
  int loops = 0, true_loops = 0, false_loops = 0;
  std::vector<double> loop_distance_m;  ///< per loop: ground-truth distance of its two cameras
  std::vector<Revisit> revisits;
  int same_direction = 0, same_direction_detected = 0;
  int opposite = 0, opposite_detected = 0;
};

/// Throws std::invalid_argument for bad options or an empty ground truth.
LoopReport EvaluateLoops(const io::Trajectory& gt, const std::vector<LoopTimes>& loops,
                         const LoopEvalOptions& options = {});

}  // namespace dspslam::eval
