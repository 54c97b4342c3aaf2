#pragma once
// One call that evaluates an estimated trajectory against the ground truth (associate, align,
// ATE, RPE, KITTI drift) and its two presentations: JSON (schema in docs/eval.md) and a
// readable table.
#include <nlohmann/json_fwd.hpp>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "eval/alignment.h"
#include "eval/association.h"
#include "eval/trajectory_metrics.h"
#include "geometry/sim3.h"
#include "io/trajectory.h"

namespace dspslam::eval {

struct TrajectoryEvalOptions {
  AssociationMode association = AssociationMode::kTimestamp;  ///< by time (TUM) or index (KITTI)
  int64_t max_dt_ns = kDefaultMaxDtNs;  ///< timestamp association tolerance (default 10 ms)
  AlignmentMode alignment = AlignmentMode::kSE3;  ///< none, SE3 (evo -a) or Sim3 (evo -as)
  RpeOptions rpe;                                 ///< RPE step (default 1 frame)
  DriftOptions drift;                             ///< KITTI drift lengths and step
  /// Set: applied instead of fitting `alignment` to this pair. A drive localised in a saved map
  /// is measured in the map's frame, with the alignment fitted to the run that made the map.
  std::optional<geometry::Sim3> given_alignment;
  /// Throws std::invalid_argument naming the field when a value is out of range.
  void Check() const;
};

/// One associated pose: where both were and how far apart (the report's plots over time).
struct PoseError {
  int64_t t_ns = 0;                                                          ///< ground-truth time
  geometry::Vec3 gt = geometry::Vec3::Zero(), est = geometry::Vec3::Zero();  ///< est aligned
  double translation_m = 0, rotation_deg = 0;
};

struct TrajectoryReport {
  std::string gt_name;     ///< free text for the output, e.g. the file name
  std::string est_name;    ///< free text for the output, e.g. the file name
  std::string gt_format;   ///< "tum", "kitti" or empty when not from a file
  std::string est_format;  ///< "tum", "kitti" or empty when not from a file
  std::size_t gt_poses = 0;
  std::size_t est_poses = 0;

  AssociationMode association_mode = AssociationMode::kTimestamp;
  int64_t max_dt_ns = 0;       ///< tolerance used (timestamp mode)
  std::size_t associated = 0;  ///< number of pose pairs every metric uses
  double mean_abs_dt_s = 0;    ///< mean |t_gt − t_est| over the pairs
  double max_abs_dt_s = 0;     ///< max |t_gt − t_est| over the pairs

  AlignmentMode alignment_mode = AlignmentMode::kSE3;
  bool alignment_given = false;  ///< T_gt_est came from the options, not from this pair
  geometry::Sim3 T_gt_est;       ///< applied to the estimate (identity for none)

  double gt_length_m = 0;   ///< ground-truth path length over the associated poses
  double est_length_m = 0;  ///< aligned estimate's path length over the associated poses
  /// Straight-line distance from the first to the last associated pose. Their ratio
  /// (estimate / ground truth) shows a path that comes out short (< 1) or long, alignment-free
  /// for se3 and none.
  double gt_displacement_m = 0;
  double est_displacement_m = 0;
  double duration_s = 0;  ///< ground-truth time span of the associated poses
  /// End-point error: the last estimated position when the estimate is started at the ground
  /// truth's first pose (alignment-free; the drift a loop closure removes), metres.
  double end_error_m = 0;

  AteResult ate;
  std::vector<PoseError> per_pose;  ///< every associated pair, in order (JSON "per_pose")
  RpeResult rpe;
  DriftResult drift;
  std::vector<std::string> warnings;  ///< e.g. index association with different lengths
};

/// Associates, aligns and measures. Throws core::InputError ("trajectory evaluation: ...")
/// when the data cannot be evaluated: an empty trajectory, fewer than 3 associated poses
/// (2 with AlignmentMode::kNone), or positions too degenerate to align. Throws
/// std::invalid_argument for bad options and std::logic_error for unsorted trajectories.
TrajectoryReport EvaluateTrajectory(const io::Trajectory& gt, const io::Trajectory& est,
                                    const TrajectoryEvalOptions& options = {});

/// All numbers of the report as JSON, keys in a fixed readable order (schema in docs/eval.md;
/// values that are not available are null).
nlohmann::ordered_json ToJson(const TrajectoryReport& report);
/// Writes ToJson(report), indented, atomically.
void WriteReportJson(const TrajectoryReport& report, const std::filesystem::path& path);
/// A readable multi-line table of the report (ends with a newline).
std::string FormatReportTable(const TrajectoryReport& report);

}  // namespace dspslam::eval
