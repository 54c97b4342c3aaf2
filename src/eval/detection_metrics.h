#pragma once
// 3D detection metrics (`dspslam eval detections`, docs/eval.md): per class, detections matched
// to the ground truth greedily by score at bird's-eye-view and 3D IoU thresholds, precision,
// recall and average precision with KITTI's 40-point interpolation (R40), and the heading error
// of the matched pairs. Boxes turn about z only (detect::Detection3D, LiDAR frame).
#include <string>
#include <utility>
#include <vector>

#include "detect/detection.h"

namespace dspslam::eval {

struct DetectionEvalOptions {
  std::vector<double> iou_thresholds = {0.5, 0.7};  ///< each at BEV and at 3D IoU
  int recall_points = 40;                           ///< KITTI's R40 (the devkit since 2019)
  /// The heading error is taken over the pairs matched at this BEV IoU.
  double yaw_iou = 0.5;
};

struct DetectionScores {
  std::string iou_kind;  ///< "bev" or "3d"
  double iou = 0;        ///< threshold
  int tp = 0, fp = 0, fn = 0;
  double precision = 0, recall = 0;  ///< over all detections (no score threshold)
  double ap = 0;                     ///< average precision, R40 interpolation, in [0, 1]
};

struct ClassDetectionReport {
  std::string cls;
  int ground_truth = 0, detections = 0;
  std::vector<DetectionScores> scores;  ///< per threshold, BEV then 3D
  int yaw_pairs = 0;                    ///< pairs matched at BEV IoU ≥ yaw_iou
  /// Median heading error of those pairs (degrees, in [0, 180]), the median of the same taken
  /// modulo 180° (the box axis, front and back alike), and the share turned by more than 90°.
  double yaw_error_median_deg = 0, axis_error_median_deg = 0, flipped_share = 0;
};

struct DetectionReport {
  int frames = 0;
  std::vector<ClassDetectionReport> classes;  ///< every class in the ground truth or detections
};

/// One frame: (ground truth, detections), boxes in the same frame.
using FrameBoxes = std::pair<std::vector<detect::Detection3D>, std::vector<detect::Detection3D>>;

DetectionReport EvaluateDetections(const std::vector<FrameBoxes>& frames,
                                   const DetectionEvalOptions& options = {});

}  // namespace dspslam::eval
