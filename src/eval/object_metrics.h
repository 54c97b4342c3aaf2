#pragma once
// Evaluating a map of objects against the simulator's ground truth (`dspslam eval objects`;
// docs/eval.md has the definitions and the JSON schema).
//
//  1. alignment   the SLAM world is moved into the ground-truth world by the SE3 that fits the
//                 estimated camera trajectory to the ground-truth one (Umeyama on timestamp-
//                 associated positions, plus points 1 m along each camera axis by default: a
//                 straight drive leaves the roll about the path unobservable from positions).
//  2. counted GT  a ground-truth object counts when its instance id covers at least min_pixels
//                 pixels of the ground-truth mask in at least min_keyframes keyframes, with its
//                 centre (at that frame's time, for moving objects) within max_range of the
//                 camera. Only counted objects enter the recall and the errors.
//  3. matching    one-to-one, greedy by the ground-plane (x, y) distance of the box centres,
//                 within match_radius, over all ground-truth objects: an estimate that takes an
//                 object that does not count is "ignored" (neither true nor false positive), an
//                 unmatched estimate within the radius of a taken object is a duplicate (of an
//                 object that "moved" when the two estimates saw it in places more than the
//                 radius apart), any other unmatched estimate is a false positive.
//  4. metrics     recall, duplicate and false-positive rates, class accuracy, centre error (3D),
//                 yaw error of the forward axes on the ground plane (and modulo 180°), Chamfer
//                 distance of the meshes as % of the ground-truth box diagonal; overall and per
//                 class (ground-truth-side numbers by the ground-truth class, estimate-side
//                 numbers by the estimated class).
#include <nlohmann/json_fwd.hpp>

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/timing.h"
#include "eval/association.h"
#include "geometry/se3.h"
#include "geometry/sim3.h"
#include "io/trajectory.h"

namespace dspslam::eval {

struct ObjectEvalOptions {
  double match_radius_m = 2.0;  ///< largest ground-plane centre distance of a match, m
  double max_range_m = 25.0;    ///< a keyframe sees an object only within this range, m
  int min_keyframes = 3;        ///< keyframes that must see a ground-truth object to count it
  int min_pixels = 100;         ///< mask pixels of an object for a keyframe to see it
  int64_t max_dt_ns = kDefaultMaxDtNs;  ///< time tolerance: trajectory pairs, keyframe → frame
  bool align_with_orientations = true;  ///< also fit points along the camera axes (see above)
  int chamfer_samples = 10000;          ///< points sampled on each mesh for the Chamfer distance
  /// Throws std::invalid_argument naming the field when a value is out of range.
  void Check() const;
};

/// One object of groundtruth/objects.json.
struct GtObject {
  int id = 0;  ///< the value of its pixels in the masks
  std::string cls;
  geometry::Vec3 dimensions = geometry::Vec3::Zero();  ///< box length, width, height, m
  geometry::SE3 T_world_obj;  ///< at rest (moving objects: before their motion starts)
  bool moving = false;
  std::vector<std::pair<int64_t, geometry::SE3>> trajectory;  ///< moving: (t_ns, pose), sorted
  std::filesystem::path mesh;  ///< resolved path; empty when the file names none

  /// The pose at a time: interpolated along the trajectory (held before its first and after its
  /// last sample); T_world_obj for a static object.
  geometry::SE3 PoseAt(int64_t t_ns) const;
};

/// A sequence folder's ground truth, as far as object evaluation needs it.
struct ObjectGroundTruth {
  std::filesystem::path root;           ///< the sequence folder
  std::vector<GtObject> objects;        ///< in file order
  io::Trajectory poses;                 ///< groundtruth/poses_tum.txt, T_world_cam
  std::vector<int64_t> frame_times_ns;  ///< camera0/timestamps.txt; frame i is line i
  /// groundtruth/masks/<frame>.png (16-bit instance ids).
  std::filesystem::path MaskPath(int frame) const;
};

/// One object of a run's objects.json.
struct EstObject {
  int id = 0;
  std::string cls;
  std::string state;          ///< "reconstructed" or "placeholder"
  geometry::SE3 T_world_obj;  ///< SLAM world
  double scale = 1.0;
  geometry::Vec3 dimensions = geometry::Vec3::Zero();
  bool moving = false;
  std::vector<int> observed_frames;  ///< frame indices of its observations (may be empty)
  std::filesystem::path mesh;        ///< resolved path; empty when absent
};

/// A run's output folder, as far as object evaluation needs it.
struct ObjectEstimate {
  std::filesystem::path root;
  std::vector<EstObject> objects;
  io::Trajectory trajectory;  ///< trajectory.tum
  io::Trajectory keyframes;   ///< keyframes.tum
};

/// Reads groundtruth/objects.json, groundtruth/poses_tum.txt and camera0/timestamps.txt (masks
/// and meshes are read during the evaluation). Throws core::InputError naming the file and the
/// field for a missing or malformed file.
ObjectGroundTruth ReadObjectGroundTruth(const std::filesystem::path& sequence_dir);
/// Reads objects.json, trajectory.tum and keyframes.tum of a run; InputError as above.
ObjectEstimate ReadObjectEstimate(const std::filesystem::path& out_dir);
/// The object lists alone (`root` resolves their relative mesh paths).
std::vector<GtObject> ReadGtObjectsJson(const std::filesystem::path& path,
                                        const std::filesystem::path& root);
std::vector<EstObject> ReadEstObjectsJson(const std::filesystem::path& path,
                                          const std::filesystem::path& root);

/// What happened to one ground-truth object.
struct GtObjectResult {
  int id = 0;
  std::string cls;
  int keyframes_seen = 0;  ///< keyframes with >= min_pixels pixels within max_range
  bool counted = false;    ///< keyframes_seen >= min_keyframes
  int matched_est = -1;    ///< index into ObjectReport::est, -1 when unmatched
};

enum class EstOutcome {
  kMatched,        ///< matched to a counted ground-truth object
  kIgnored,        ///< matched to a ground-truth object that does not count
  kDuplicate,      ///< unmatched, within the radius of an already matched object
  kFalsePositive,  ///< unmatched, near nothing
};
/// "matched", "ignored", "duplicate", "false_positive".
std::string ToString(EstOutcome outcome);

/// What happened to one estimated object; the errors are set for kMatched and kIgnored.
struct EstObjectResult {
  int id = 0;
  std::string cls;
  std::string state;
  EstOutcome outcome = EstOutcome::kFalsePositive;
  int gt_id = 0;  ///< the matched (or, for a duplicate, the nearest taken) object; 0 for none
  std::string gt_cls;
  /// A duplicate of an object that had moved between the two sightings (the estimate that took
  /// it saw it elsewhere): both are right for their time, and the map keeps an object that left
  /// (forgetting it is the moving world's part), not the same object twice where it stands.
  bool moved = false;
  geometry::Vec3 center = geometry::Vec3::Zero();  ///< box centre in the ground-truth world
  double ground_distance_m = 0;                ///< to the ground-truth centre, on the ground plane
  double position_error_m = 0;                 ///< 3D centre distance
  std::optional<double> yaw_error_deg;         ///< [0, 180]; absent for a vertical x axis
  std::optional<double> yaw_error_mod180_deg;  ///< [0, 90]
  std::optional<double> chamfer_m;             ///< two-sided mean, when the estimate has a mesh
  std::optional<double> chamfer_percent;       ///< chamfer_m / ground-truth box diagonal × 100
};

/// The numbers of one group (all objects or one class). Rates are nullopt when their
/// denominator is 0.
struct ObjectMetrics {
  int gt_counted = 0;     ///< counted ground-truth objects
  int matched = 0;        ///< of them, matched
  int class_correct = 0;  ///< of the matched, with the same class
  int estimated = 0;      ///< estimated objects
  int ignored = 0;        ///< estimates matched to objects that do not count
  int duplicates = 0;
  int duplicates_moved = 0;  ///< of them, of an object that had moved (EstObjectResult::moved)
  int false_positives = 0;
  std::optional<double> recall;          ///< matched / gt_counted
  std::optional<double> duplicate_rate;  ///< duplicates / estimated
  /// (duplicates − duplicates_moved) / estimated: objects mapped twice where they stand, what a
  /// revisit without loop closing (or a missed merge) leaves
  std::optional<double> same_place_duplicate_rate;
  std::optional<double> false_positive_rate;  ///< false_positives / estimated
  std::optional<double> class_accuracy;       ///< class_correct / matched
  core::Summary position_error_m;
  core::Summary yaw_error_deg;
  core::Summary yaw_error_mod180_deg;
  core::Summary chamfer_m;
  core::Summary chamfer_percent;
};

struct ObjectReport {
  std::string gt_name;   ///< free text, e.g. the sequence folder
  std::string est_name;  ///< free text, e.g. the run folder
  ObjectEvalOptions options;
  std::size_t gt_objects = 0;
  std::size_t est_objects = 0;
  std::size_t keyframes = 0;         ///< in keyframes.tum
  std::size_t keyframes_used = 0;    ///< mapped to a frame with a ground-truth pose
  std::size_t trajectory_pairs = 0;  ///< associated camera poses of the alignment
  geometry::Sim3 T_gt_est;           ///< SLAM world → ground-truth world (scale 1)
  double alignment_rmse_m = 0;       ///< ATE of the aligned camera positions
  std::vector<GtObjectResult> gt;
  std::vector<EstObjectResult> est;
  ObjectMetrics overall;
  std::map<std::string, ObjectMetrics> per_class;  ///< every class of either side
  std::vector<std::string> warnings;
};

/// Aligns, counts, matches and measures (masks and meshes are read here). Throws
/// core::InputError ("object evaluation: ..." or naming a file) when the data cannot be
/// evaluated: fewer than 3 associated camera poses, a degenerate trajectory, a missing or
/// unreadable mask or mesh. std::invalid_argument for bad options.
ObjectReport EvaluateObjects(const ObjectGroundTruth& gt, const ObjectEstimate& est,
                             const ObjectEvalOptions& options = {});

/// All numbers as JSON (schema `dspslam.eval.objects/1`, docs/eval.md); null where not
/// available.
nlohmann::ordered_json ToJson(const ObjectReport& report);
/// Writes ToJson(report), indented, atomically.
void WriteReportJson(const ObjectReport& report, const std::filesystem::path& path);
/// A readable table of the report (ends with a newline).
std::string FormatReportTable(const ObjectReport& report);

}  // namespace dspslam::eval
