#pragma once
// 2D–3D matching of the object front end (paper, "Object Candidate Generation", Alg. 1 line 3,
// Eq. 1–3): which instance mask belongs to which 3D detection.
//
// Input per 3D detection i: its class and the integer pixels of its LiDAR points projected into
// the image the masks live in (for a fisheye camera: the virtual pinhole, after the masks were
// rectified with camera::RectifyMaskByContour). Input per 2D detection j: its class and mask
// (CV_8U, non-zero = object; an empty mask stands for its box).
//
// Score (Eq. 1): S_ij = |P_3D,i ∩ M_2D,j| / |P_3D,i|, the share of i's pixels inside mask j, if
// class(i) == class(j), else −1. GlobalGreedyAssignment (Eq. 2–3): repeatedly take the global
// maximum S_i*j*; stop when it is ≤ 0; accept the pair if S_i*j* ≥ the class's point ratio and
// then set row i* and column j* to −1 (one-to-one), otherwise drop that single entry. Taking the
// global maximum instead of each box's own best resolves nested masks (a pedestrian in front of
// a bus) and a box spilling into a neighbour's mask. Ties go to the smaller i, then smaller j.
//
// PerBoxBestAssignment is DSP-SLAM's baseline kept for the ablation: each 3D box independently
// takes the mask with its highest share of points, whatever the classes, if that share passes
// the box class's point ratio; several boxes may take the same mask.
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "camera/camera_model.h"
#include "detect/detection.h"
#include "geometry/types.h"

namespace dspslam::objects {

class ClassRegistry;

/// A 3D detection as the matching sees it: class and projected LiDAR points.
struct ProjectedDetection3D {
  std::string cls;
  std::vector<cv::Point> pixels;  ///< integer pixels (x = column, y = row) of its points
  int view = 0;  ///< the image its pixels are in when masks come in several (MaskView::views)
};

/// A 2D detection as the matching sees it (a view into a detect::Detection2D).
struct MaskView {
  std::string cls;
  cv::Mat mask;    ///< CV_8U, non-zero inside; may be empty (then `box` is the region)
  cv::Rect2d box;  ///< pixel edges, used when mask is empty
  /// When not empty: the mask in each of several images (a fisheye's turned virtual pinholes),
  /// used instead of `mask` and `box`; a 3D detection of view v is scored against views[v],
  /// and an empty views[v] (the mask is not in that image) scores 0.
  std::vector<cv::Mat> views = {};
};

/// One accepted pair.
struct MaskMatch {
  int det3d = -1;      ///< index into the 3D detections
  int det2d = -1;      ///< index into the 2D detections
  double score = 0.0;  ///< S_ij, share of the 3D detection's points inside the mask
};

struct MatchingResult {
  std::vector<MaskMatch> matches;  ///< in acceptance order (global greedy: decreasing score)
  std::vector<int> unmatched_3d;   ///< increasing; candidates without a mask
  std::vector<int> unmatched_2d;   ///< increasing; masks no box took
};

/// Class → point-ratio threshold.
using PointRatioFn = std::function<double(std::string_view cls)>;

/// P_3D,i: the pixels of a 3D detection's points (camera frame of `camera`, e.g. the virtual
/// pinhole's), rounded to the nearest pixel centre; points the model cannot project or that fall
/// outside the image are left out (they could not be inside any mask).
std::vector<cv::Point> ProjectToPixels(const std::vector<geometry::Vec3>& points_cam,
                                       const camera::CameraModel& camera);

/// Views of detections (class, mask, box) for the functions below.
std::vector<MaskView> ToMaskViews(const std::vector<detect::Detection2D>& detections);

/// Share of `pixels` inside the region (mask, or box when the mask is empty); 0 for no pixels.
/// Pixels outside the mask's image count as outside. Throws std::invalid_argument for a mask
/// that is not CV_8U single-channel.
double ShareInside(const std::vector<cv::Point>& pixels, const MaskView& region);

/// The score matrix S of Eq. 1 (n3D × n2D): the share of points inside (in the detection's
/// view when the masks have views), −1 for different classes. class_agnostic = true scores every
/// pair (the baseline).
Eigen::MatrixXd ScoreMatrix(const std::vector<ProjectedDetection3D>& dets3d,
                            const std::vector<MaskView>& masks, bool class_agnostic = false);

/// The paper's one-to-one class-consistent matching (Alg. 1 line 3, Eq. 1–3).
MatchingResult GlobalGreedyAssignment(const std::vector<ProjectedDetection3D>& dets3d,
                                      const std::vector<MaskView>& masks,
                                      const PointRatioFn& point_ratio);
MatchingResult GlobalGreedyAssignment(const std::vector<ProjectedDetection3D>& dets3d,
                                      const std::vector<MaskView>& masks,
                                      const ClassRegistry& registry);

/// The DSP-SLAM baseline: every box its best mask (class-agnostic, not one-to-one).
MatchingResult PerBoxBestAssignment(const std::vector<ProjectedDetection3D>& dets3d,
                                    const std::vector<MaskView>& masks,
                                    const PointRatioFn& point_ratio);

/// Either of the two, as ObjectsOptions::matching of the registry says; unknown classes get
/// a point ratio above 1 (never matched).
MatchingResult MatchDetections(const std::vector<ProjectedDetection3D>& dets3d,
                               const std::vector<MaskView>& masks, const ClassRegistry& registry);

}  // namespace dspslam::objects
