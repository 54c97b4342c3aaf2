#pragma once
// Metric depth for keypoints from LiDAR points (paper "Fisheye-LiDAR Depth Integration";
// REFERENCE §3 "do better than RGB-L"). Two strategies:
//  - kRectifyKeypoints (the paper's, default): keypoints are rectified into the virtual pinhole
//    (cheap: ~2000 of them) and the LiDAR points are projected into that pinhole with a z-buffer;
//  - kDistortPoints: every LiDAR point is projected through the real (e.g. fisheye) model into
//    the raw image and looked up at the raw keypoint (kept to compare, bench_lidar).
// A keypoint whose window spans a depth discontinuity (spread > max(min_edge, rel_edge·z)) gets
// no depth; otherwise its depth comes from a least-squares plane in inverse depth over the
// window's points (exact for planar patches, so slanted surfaces such as the road are not biased
// towards the camera as the window minimum would be), and σ_z grows with range.
// Both strategies z-buffer the camera-frame z (nearest point per pixel wins, so occluded points
// cannot leak) and report that z, so they agree wherever their windows see the same points.
//
// Window shape: LiDAR points are sparse in the image and much sparser vertically than
// horizontally (an HDL-64 fires every ~0.1-0.2° in azimuth but its beams are ~0.4° apart, i.e.
// ~1-2 px by ~5 px at KITTI's f = 721 px; a 32-beam unit's ~1.3° are ~9 px at a fisheye's
// f = 380 px). A square 5×5 window then falls between two beam rows for many keypoints, so the
// window is elongated vertically:
// (2·window_radius_px + 1) columns × (2·window_radius_v_px + 1) rows, 5 × 7 by default. Taller
// windows reach more beam rows but also span more depth on surfaces seen at a grazing angle
// (the road: ~0.08 m per pixel row at 10 m on KITTI), which the spread test then rejects.
// Measured (bench/README.md): 5 × 7 against the square 5 × 5 gains a third more coverage
// with a 32-beam LiDAR (the paper's own sensor) and loses 3 points of coverage on a KITTI
// HDL-64 frame; two columns each side are needed to reject every keypoint within 1 px of a
// silhouette (3 columns let up to a quarter of them through).

#include <memory>
#include <optional>
#include <vector>

#include "camera/virtual_pinhole.h"
#include "geometry/types.h"

namespace dspslam::lidar {

enum class DepthStrategy { kRectifyKeypoints, kDistortPoints };

struct DepthAssociationOptions {
  DepthStrategy strategy = DepthStrategy::kRectifyKeypoints;  ///< see the file comment
  int window_radius_px = 2;    ///< window half-width r: 2r+1 columns around the keypoint
  int window_radius_v_px = 3;  ///< window half-height: 2r_v+1 rows (r_v = r: (2r+1)² square)
  double min_depth = 1.0;      ///< metres; nearer points ignored
  double max_depth = 80.0;     ///< metres; farther points ignored
  double min_edge_m = 0.3;     ///< discontinuity: window spread above max(min_edge_m, ...)
  double rel_edge = 0.03;      ///< ... rel_edge · depth, the keypoint gets no depth
  double sigma_base_m = 0.03;  ///< σ_z = sigma_base_m + sigma_rel · z + spread / 4 (LiDAR
  double sigma_rel = 0.005;    ///<   range noise, the footprint's growth with range, and a
                               ///<   share of the window's z spread for non-planar patches)

  /// Throws std::invalid_argument naming the field when a value is out of range.
  void Check() const;
};

/// Depth of one keypoint: z in the camera frame (= the virtual pinhole's depth) and its σ.
struct KeypointDepth {
  double depth = 0;  ///< metres, 0 when none
  double sigma = 0;  ///< metres
  bool valid() const { return depth > 0; }
};

/// What happened to the keypoints of the last Associate() call (coverage figures, tests).
struct DepthAssociationStats {
  int keypoints = 0;    ///< keypoints asked for
  int no_pixel = 0;     ///< no rectified pixel (strategy 1) or window outside the image
  int no_points = 0;    ///< no LiDAR point in the window
  int edge = 0;         ///< rejected: window spread above the discontinuity threshold
  int valid = 0;        ///< got a depth
  int points_used = 0;  ///< points inside [min_depth, max_depth] that landed in the image
};

class DepthAssociator {
 public:
  /// `camera` rectifies keypoints (strategy 1) and projects points (strategy 2, through its
  /// source model). Calls options.Check().
  DepthAssociator(std::shared_ptr<const camera::VirtualPinhole> camera,
                  const DepthAssociationOptions& options);

  /// Depth per raw keypoint. `rectified` holds each keypoint's virtual pinhole pixel
  /// (nullopt when it has none; strategy 1 uses it, strategy 2 the raw pixel) so callers that
  /// rectify anyway do not pay twice; it is either empty (strategy 1 then rectifies raw_uv
  /// itself) or as long as raw_uv (std::invalid_argument otherwise); `points_cam` are LiDAR points
  /// in the camera frame at the image time (DeskewToImage). Keeps its z-buffer between calls (not
  /// thread-safe).
  std::vector<KeypointDepth> Associate(const std::vector<geometry::Vec2>& raw_uv,
                                       const std::vector<std::optional<geometry::Vec2>>& rectified,
                                       const std::vector<geometry::Vec3>& points_cam);

  const DepthAssociationOptions& options() const { return options_; }
  const DepthAssociationStats& last_stats() const { return stats_; }

 private:
  // Fills the z-buffer of a w×h image with the nearest z per pixel; `project` maps a
  // camera-frame point to a pixel (false when it has none).
  template <typename Project>
  void FillZBuffer(const std::vector<geometry::Vec3>& points_cam, int w, int h,
                   const Project& project);
  KeypointDepth LookUp(const geometry::Vec2& uv, int w, int h);
  void ClearZBuffer();

  std::shared_ptr<const camera::VirtualPinhole> camera_;
  DepthAssociationOptions options_;
  std::vector<float> zbuffer_;  // scratch, width × height of the image the strategy uses
  std::vector<int> touched_;    // pixels written, to clear cheaply
  DepthAssociationStats stats_;
};

}  // namespace dspslam::lidar
