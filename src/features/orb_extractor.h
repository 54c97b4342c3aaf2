#pragma once
// ORB features on the raw (distorted) image with an even spatial spread (DESIGN §2 step 1;
// REFERENCE §4: 8 levels, scale 1.2, FAST 20 / 7, ~2000 features at KITTI size). cv::ORB alone
// clusters its corners on texture; here FAST runs per pyramid level in cells (falling back to
// the low threshold in cells that give nothing) and a quadtree keeps the strongest corner per
// node, so features cover the whole image.
#include <cstdint>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "features/orb_options.h"
#include "geometry/types.h"

namespace dspslam::features {

struct Keypoint {
  geometry::Vec2 uv;    ///< raw image pixel at level 0 (pixel centres at integers, camera §)
  float angle_deg = 0;  ///< orientation, degrees in [0, 360), intensity centroid
  float response = 0;   ///< FAST score
  int octave = 0;       ///< pyramid level it was detected on
};

/// Keypoints and their 256-bit descriptors (row i of `descriptors`, 32 bytes, CV_8U).
struct FeatureSet {
  std::vector<Keypoint> keypoints;
  cv::Mat descriptors;  ///< N × 32, CV_8U
  int size() const { return static_cast<int>(keypoints.size()); }
  const uint8_t* descriptor(int i) const { return descriptors.ptr<uint8_t>(i); }
};

class OrbExtractor {
 public:
  /// Minimum distance, in the level's own pixels, of a keypoint to the edge of its pyramid
  /// level: the orientation disc (radius 15) and the rotated rBRIEF tests (≤ 13·√2) fit inside.
  static constexpr int kBorderPx = 19;

  /// Calls options.Check().
  explicit OrbExtractor(const OrbOptions& options);

  /// Features of an 8-bit grey (or BGR, converted) image. Keypoints within the descriptor's
  /// border are never returned. `mask` (optional, CV_8U, same size) excludes pixels that are 0.
  /// Thread-safe (no mutable state), deterministic.
  FeatureSet Extract(const cv::Mat& image, const cv::Mat& mask = {}) const;

  const OrbOptions& options() const { return options_; }
  int num_levels() const { return options_.num_levels; }
  /// Features wanted on each level (before a level's shortfall is offered to the next).
  const std::vector<int>& level_quotas() const { return quotas_; }
  /// Size of pyramid level `level` of an image of size `image`; keypoint uv relates to level
  /// pixel (x, y) by uv = ((x + 0.5) · W / w − 0.5, (y + 0.5) · H / h − 0.5).
  cv::Size LevelSize(cv::Size image, int level) const;
  /// scale_factor^level, level in [0, num_levels).
  double ScaleOfLevel(int level) const;
  /// Pixel noise σ of a keypoint of that level: 1 px at level 0, times the level's scale.
  double SigmaOfLevel(int level) const { return ScaleOfLevel(level); }
  /// Level at which a point seen at `distance` would be detected, given that it was seen at
  /// `ref_distance` on level `ref_level` (ORB-SLAM's scale prediction), clamped to the levels.
  int PredictLevel(double distance, double ref_distance, int ref_level) const;

 private:
  OrbOptions options_;
  std::vector<double> scales_;
  std::vector<int> quotas_;
  std::vector<int> disc_rows_;  ///< half-width of the orientation disc per row
};

}  // namespace dspslam::features
