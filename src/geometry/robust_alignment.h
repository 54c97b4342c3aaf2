#pragma once
// Robust alignment of matched 3D points (loop-closure geometric verification): RANSAC over
// 3-point Umeyama fits, then least-squares refits on the inliers until the inlier set settles.
// SE3 when the maps are metric (LiDAR depth: scale fixed to 1), Sim3 for a monocular map whose
// scale drifted.
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "geometry/sim3.h"

namespace dspslam::geometry {

struct RobustAlignmentOptions {
  bool with_scale = false;  ///< Sim3 (scale estimated) instead of SE3 (scale 1)
  /// Inlier: |dst_i − S·src_i| <= this, metres in the dst frame (used without per-match sigmas).
  double max_error_m = 0.2;
  /// With per-match sigmas: inlier when |dst_i − S·src_i| <= this · sigma_i. The error of an
  /// inlier with isotropic noise sigma_i per axis is χ(3 dof): √7.815 = 2.80 keeps 95 %.
  double max_error_sigmas = 2.80;
  double confidence = 0.999;  ///< RANSAC stops once an all-inlier sample is this likely
  int max_iterations = 300;   ///< cap on RANSAC samples
  int min_inliers = 20;       ///< fewer inliers after refitting: no transform (REFERENCE §4:
                              ///< a loop candidate needs ≥ 20 matches)
  uint64_t seed = 1;          ///< sampler seed; the same seed gives the same result
  int refit_rounds = 5;       ///< refit on inliers → re-classify, at most this many times

  void Check() const;
};

struct RobustAlignmentResult {
  Sim3 T_dst_src;            ///< dst_i ≈ T_dst_src * src_i; scale exactly 1 unless with_scale
  std::vector<bool> inlier;  ///< per match, at the final transform
  std::vector<int> inliers;  ///< indices of the inliers, ascending
  int iterations = 0;        ///< RANSAC samples drawn
  double rms_error_m = 0;    ///< RMS of |dst_i − T_dst_src * src_i| over the inliers
};

/// Matches src.col(i) ↔ dst.col(i). `sigmas`, when not empty, holds one sigma (metres) per
/// match. Throws std::invalid_argument when the sizes differ. nullopt with fewer than 3 matches,
/// when no sample is non-degenerate, or with fewer than options.min_inliers inliers.
/// Deterministic for a given options.seed; single-threaded.
std::optional<RobustAlignmentResult> RobustAlign(const Eigen::Matrix3Xd& src,
                                                 const Eigen::Matrix3Xd& dst,
                                                 const RobustAlignmentOptions& options = {},
                                                 std::span<const double> sigmas = {});

}  // namespace dspslam::geometry
