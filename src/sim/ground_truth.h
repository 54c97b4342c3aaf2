#pragma once
// Ground truth and simulated detections written next to the sequence (docs/sequence_format.md
// §2 and docs/simulator.md list the files):
//   groundtruth/objects.json            every object: class, family parameters, box, pose(s), mesh
//   groundtruth/meshes/<id>.ply         its mesh in the object frame
//   groundtruth/masks/<frame>.png       16-bit instance ids per pixel (0 = none)
//   groundtruth/lidar_labels/<scan>.bin uint16 object id per LiDAR point (0 = none)
//   detections/2d/<frame>.json          class, score, box, mask (COCO RLE) per detection
//   detections/3d/<scan>.json           class, score, 3D box in the LiDAR frame per detection
//
// Masks in detections are COCO run-length encodings (io/coco_rle.h).
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "geometry/se3.h"
#include "io/coco_rle.h"
#include "sim/objects.h"

namespace dspslam::sim {

// ---- COCO run-length encoding: moved to io, the names stay usable as sim:: ------------------

using io::DecodeRle;
using io::EncodeRle;
using io::Rle;
using io::RleArea;
using io::RleFromString;
using io::RleToString;

// ---- simulated detectors ----------------------------------------------------------------------

struct DetectorOptions {
  double miss_rate = 0.0;           ///< probability that a visible object is not detected
  double false_positives = 0.0;     ///< mean false detections per image
  double false_positives_3d = 0.0;  ///< mean false 3D detections per scan
  int mask_morph_px = 0;            ///< mask dilation (> 0) or erosion (< 0), pixels
  int mask_morph_jitter_px = 0;  ///< plus a random extra dilation/erosion in [-j, j] per detection
  double box_noise = 0.0;        ///< σ of the 2D box edges, as a fraction of the box size
  double class_confusion =
      0.0;  ///< probability of a confusable class (car↔bus, motorcycle↔pedestrian)
  double score_noise = 0.03;   ///< σ of the score noise
  int min_mask_pixels = 80;    ///< objects with fewer visible pixels are not detected (2D)
  int min_points_3d = 10;      ///< objects with fewer LiDAR points are not detected (3D)
  double center_noise = 0.0;   ///< σ of the 3D box centre, m
  double size_noise = 0.0;     ///< σ of the 3D box size, fraction
  double yaw_noise_deg = 0.0;  ///< σ of the 3D box yaw, degrees
};

struct Detection2D {
  std::string cls;
  double score = 0.0;
  cv::Rect2d
      box;  ///< pixel edges: x, y = top-left corner, width, height (pixel centres at integers)
  Rle mask;
  int object_id = 0;  ///< ground-truth object, 0 for a false positive (for evaluation only)
};

struct Detection3D {
  std::string cls;
  double score = 0.0;
  geometry::SE3 T_lidar_obj;  ///< box pose: centre and orientation in the LiDAR frame
  Eigen::Vector3d dimensions = Eigen::Vector3d::Zero();  ///< length, width, height
  int num_points = 0;
  int object_id = 0;
};

/// Per-object visible pixel counts and bounding boxes from an instance mask (index = id).
struct MaskStats {
  std::vector<int64_t> area;
  std::vector<cv::Rect> box;
};
MaskStats ComputeMaskStats(const cv::Mat& mask, int max_id);

std::vector<Detection2D> Detect2D(const cv::Mat& mask, const MaskStats& stats,
                                  const std::vector<SimObject>& objects,
                                  const DetectorOptions& options, uint64_t key);

/// labels: object id per point of the scan; T_lidar_obj[k] is object k's pose in the LiDAR
/// frame at the scan's reference time.
std::vector<Detection3D> Detect3D(const std::vector<uint16_t>& labels,
                                  const std::vector<SimObject>& objects,
                                  const std::vector<geometry::SE3>& T_lidar_obj,
                                  const DetectorOptions& options, uint64_t key);

// ---- files ----------------------------------------------------------------------------------

void WriteDetections2D(const std::filesystem::path& path, int frame, int64_t t_ns, int width,
                       int height, const std::vector<Detection2D>& detections);
void WriteDetections3D(const std::filesystem::path& path, int scan, int64_t t_ns,
                       const std::vector<Detection3D>& detections);
/// 16-bit PNG of the instance ids.
void WriteMask(const std::filesystem::path& path, const cv::Mat& mask);
void WriteLabels(const std::filesystem::path& path, const std::vector<uint16_t>& labels);

/// What the run measured about each object (objects.json "stats").
struct ObjectStats {
  int frames_visible = 0;      ///< frames with at least min_mask_pixels visible pixels
  int64_t max_pixels = 0;      ///< most visible pixels in one frame
  int scans_with_points = 0;   ///< scans with at least one point on the object
  int max_points = 0;          ///< most points in one scan
  double min_distance = 1e18;  ///< closest horizontal distance to the driven path, m
};

/// groundtruth/objects.json. times_ns / route_times: where moving objects' poses are sampled.
void WriteObjectsJson(const std::filesystem::path& path, const std::vector<SimObject>& objects,
                      const std::vector<ObjectStats>& stats, const std::vector<int64_t>& times_ns,
                      const std::vector<double>& route_times, int64_t time_origin_ns);

void CheckDetectorOptions(const DetectorOptions& options);

}  // namespace dspslam::sim
