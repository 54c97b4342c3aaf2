#pragma once
// Trajectory error metrics on associated, aligned pose pairs (docs/eval.md has the formulas).
//
//  ATE    absolute trajectory error, per pair k: translation |p_gt,k − p̂_k| (m) and rotation
//         angle(R_gt,kᵀ · R̂_k) (deg), where p̂, R̂ is the estimate after alignment.
//  RPE    relative pose error over pairs (k, l): E = (T_gt,k⁻¹ T_gt,l)⁻¹ (T̂_k⁻¹ T̂_l);
//         translation |t(E)| (m), rotation angle(R(E)) (deg). l = k + delta frames, or the first
//         pair whose ground-truth path length from k reaches delta metres.
//  drift  KITTI odometry devkit: for first frames 0, 10, 20, … (of the pair list) and lengths
//         100, 200, …, 800 m, the last frame is the first whose ground-truth path length from
//         the first frame exceeds the length; E = (T̂_f⁻¹ T̂_l)⁻¹ (T_gt,f⁻¹ T_gt,l); the
//         segment's errors are |t(E)| / length and angle(R(E)) / length; t_rel (%) and r_rel
//         (deg / 100 m) are their means over all segments of all lengths (as the devkit does).
#include <cstddef>
#include <string>
#include <vector>

#include "core/timing.h"
#include "eval/alignment.h"
#include "eval/association.h"
#include "geometry/se3.h"
#include "geometry/sim3.h"

namespace dspslam::eval {

/// The associated poses, both in the ground-truth world: gt[k] with est[k] (aligned).
struct AlignedPairs {
  std::vector<geometry::SE3> gt;
  std::vector<geometry::SE3> est;
  std::vector<int64_t> t_ns;  ///< ground-truth time of each pair
};

/// Picks the associated poses and applies T_gt_est to the estimated ones.
AlignedPairs MakeAlignedPairs(const io::Trajectory& gt, const io::Trajectory& est,
                              const Association& association, const geometry::Sim3& T_gt_est);

/// Sum of the distances between consecutive positions (m).
double PathLength(const std::vector<geometry::SE3>& poses);

struct AteResult {
  core::Summary translation_m;  ///< |p_gt − p̂| per pair
  core::Summary rotation_deg;   ///< angle(R_gtᵀ R̂) per pair
};
AteResult ComputeAte(const AlignedPairs& pairs);

struct RpeOptions {
  int delta_frames = 1;  ///< pair offset l − k, used when delta_m <= 0; must be >= 1
  /// > 0: l is the first pair whose ground-truth path length from k reaches delta_m (to a
  /// relative 1e-9, for rounding) instead of k + delta_frames
  double delta_m = 0.0;
  /// Throws std::invalid_argument naming the field when a value is out of range.
  void Check() const;
};

struct RpeResult {
  RpeOptions options;
  core::Summary translation_m;  ///< |t(E)| per pair (k, l); count 0 when no pair fits
  core::Summary rotation_deg;   ///< angle(R(E)) per pair
};
RpeResult ComputeRpe(const AlignedPairs& pairs, const RpeOptions& options = {});

struct DriftOptions {
  std::vector<double> lengths_m = {100, 200, 300, 400, 500, 600, 700, 800};  ///< KITTI's
  int step_frames = 10;  ///< first frames 0, step, 2·step, … (KITTI: 10 = one second)
  /// Throws std::invalid_argument naming the field when a value is out of range.
  void Check() const;
};

struct DriftLength {
  double length_m = 0;
  std::size_t segments = 0;
  double t_rel_percent = 0;       ///< mean |t(E)| / length × 100 over this length's segments
  double r_rel_deg_per_100m = 0;  ///< mean angle(R(E)) / length, in deg per 100 m
};

struct DriftResult {
  bool available = false;  ///< false when no segment fits (path shorter than every length)
  std::string reason;      ///< why not available, e.g. "path 42.1 m < 100 m"
  int step_frames = 10;    ///< first-frame step used
  std::size_t segments = 0;
  double t_rel_percent = 0;             ///< over all segments of all lengths
  double r_rel_deg_per_100m = 0;        ///< over all segments of all lengths
  std::vector<DriftLength> per_length;  ///< lengths with at least one segment
};
DriftResult ComputeKittiDrift(const AlignedPairs& pairs, const DriftOptions& options = {});

}  // namespace dspslam::eval
