#pragma once
// The classical LiDAR 3D detector (REFERENCE §7; no trained weights), the default when a
// sequence comes without 3D detections. Per scan:
//  1. ground: the lowest point of every ground_seed_cell × ground_seed_cell column seeds a
//     RANSAC plane fit (normal within max_ground_slope_deg of the LiDAR z axis), refined by least
//     squares on its inliers; points less than ground_threshold above the plane are ground. One
//     plane suits the near field of a road (and the simulator's flat city); a local ground height
//     map (ground_height_cell) corrects the box bottoms for raised sidewalks;
//  2. clustering: the non-ground points below cluster_max_height are binned into a bird's-eye
//     grid of cluster_cell; occupied cells closer than cluster_gap + cluster_gap_per_m × range
//     (at least the 8 neighbours) form a cluster: far away, and on faces seen at a grazing
//     angle, neighbouring returns lie farther apart. Points
//     higher up only extend a cluster's height when they continue it without a gap, so a tree
//     crown over a car neither joins nor inflates it;
//  3. L-shape fitting: over headings in [0°, 90°) every lshape_angle_step_deg, the rectangle
//     aligned with the heading around the cluster's cell means is scored by the closeness
//     criterion (sum over points of 1 / max(distance to the nearer of the two chosen edges, d0),
//     the edge of each axis chosen as the one the points lie closer to); the best heading wins.
//     It favours headings that put many points right on two perpendicular sides, which is what
//     a LiDAR sees of a box (one or two faces);
//  4. class from size priors: each class's box ranges score the observed length / width and
//     height, times a point-count factor. Too long costs much. Too short costs much only for a
//     side that was seen whole: a face at least min_face_extent long on a cluster that nothing
//     nearer occludes at either azimuth end (the visible faces of a convex box are seen whole);
//     the depth of a one-face ("I") view or an occluded cluster is a lower bound and costs
//     little. The top may fall between two beams: a range-dependent allowance. The box is
//     completed to the class's typical size away from the sensor when seen too short;
//     Before scoring, clusters that rise without a gap above max_height (walls, pillars, trees)
//     and clusters narrower than min_footprint (poles, posts) are dropped. A cluster whose top
//     touches the top of the sensor's field of view (estimated per scan, see FitCeiling) is
//     "cut off": its height is a lower bound and its box gets the class's typical height. A
//     side's extent counts as seen only when the sensor is outside the slab of the faces that
//     show it (a car straight ahead shows its rear, not its length). The point factor scales
//     with the scan's angular density (reference_point_density);
//  5. optionally a class vote from 2D instance masks: the share of the cluster's points that
//     project into masks of each class, mixed into the score with mask_vote_weight.
// Boxes are in the LiDAR frame of the input points (deskew them first for motion-free boxes).
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "camera/camera_model.h"
#include "detect/detection.h"
#include "geometry/se3.h"
#include "lidar/lidar_scan.h"

namespace dspslam::detect {

/// Box ranges of one class (length, width, height in metres) and the size a box seen too short
/// is completed to.
struct ClassSizePrior {
  std::string cls;
  geometry::Vec3 min_lwh = geometry::Vec3::Zero();
  geometry::Vec3 max_lwh = geometry::Vec3::Zero();
  geometry::Vec3 typical_lwh = geometry::Vec3::Zero();
  /// Grow every box of the class to at least typical_lwh, not only boxes seen shorter than
  /// min_lwh: for small classes the LiDAR sees the body, not the thin limbs or handlebars that
  /// set the box.
  bool complete_to_typical = false;
};

/// car, bus, motorcycle, pedestrian: the parameter ranges of docs/shape_families.md with small
/// margins (pedestrian length = torso plus stride and feet); plus a second "bus" range for trucks
/// (box trucks, tankers, semi-trailers: the class registry has no truck, and the bus is the
/// nearest shape).
std::vector<ClassSizePrior> DefaultClassSizePriors();

/// Which side of the road traffic keeps to: tells a vehicle's front from its back, which one
/// scan does not show (LidarDetectorOptions::traffic_side).
enum class TrafficSide { kRight, kLeft, kNone };
std::string_view ToString(TrafficSide side);
std::optional<TrafficSide> ParseTrafficSide(std::string_view name);  ///< right, left, none

struct LidarDetectorOptions {
  // Input.
  double min_range = 2.0;   ///< m, horizontal: closer points are the ego vehicle or too near
  double max_range = 50.0;  ///< m, horizontal: farther points are too sparse for boxes

  // Ground (step 1).
  double ground_seed_cell = 2.0;       ///< m: the lowest point of each cell seeds the plane fit
  int ransac_iterations = 100;         ///< plane hypotheses from 3 seeds each
  double ransac_threshold = 0.06;      ///< m: seeds closer to a hypothesis are its inliers
  double max_ground_slope_deg = 12.0;  ///< planes steeper than this are no ground
  double ground_threshold = 0.25;      ///< m above the plane: below is ground (kerbs are 0.15 m)
  double ground_height_cell = 1.0;     ///< m: cells of the local ground height map (box bottoms)
  uint64_t seed = 1;                   ///< RANSAC sampling: same seed, same boxes

  // Clustering (step 2).
  double cluster_cell = 0.2;        ///< m: bird's-eye grid cell
  double cluster_gap = 0.2;         ///< m: cells this close join (at least the 8 neighbours) ...
  double cluster_gap_per_m = 0.02;  ///< ... plus this per metre of range (sparser far away)
  double cluster_max_height = 2.2;  ///< m above ground: only points below connect cells
  double max_height = 4.0;  ///< m above ground: higher points only tell structures (see below)
  /// m above max_height: points up to this much higher are kept to find structures. A cluster
  /// whose points continue without a gap (max_vertical_gap) above max_height is a wall, pillar,
  /// tree or pole, not a vehicle (trucks are at most 4 m tall).
  double structure_check_band = 1.0;
  double max_vertical_gap = 0.6;     ///< m: a higher point extends a cluster's top within this gap
  int min_points = 8;                ///< clusters with fewer (low) points are dropped
  double max_cluster_extent = 20.0;  ///< m: clusters with a larger footprint diagonal are dropped
  /// m: clusters whose footprint is narrower than this along both axes are poles, posts or
  /// trunks (a pedestrian's shoulders span 0.36 m), not objects.
  double min_footprint = 0.25;

  // L-shape fitting (step 3).
  double lshape_angle_step_deg = 1.0;  ///< heading search step over [0°, 90°)
  double lshape_min_distance = 0.02;   ///< m: d0 of the closeness criterion (caps one point's say)

  // Field of view (step 4). A sensor with a low top beam (the HDL-64E's +2°, 1.73 m high, sees
  // only ~2.1 m above the road at 5 m) cuts off tall objects: their observed height is a lower
  // bound. The top of the field of view is estimated from every scan as the upper envelope
  // z = z0 + t · range of the points (the beams of a multi-laser head do not share one origin,
  // hence z0), the line touched by the most range bins.
  double fov_range_bin = 0.5;      ///< m: range bins of the envelope fit
  double fov_touch = 0.05;         ///< m: bins whose highest point is this close touch the line
  int fov_min_touching_bins = 10;  ///< fewer touching bins: no estimate (nothing is cut off)
  double fov_margin = 0.12;        ///< m: a cluster point this close to the envelope is cut off

  // Classes (step 4).
  std::vector<ClassSizePrior> classes = DefaultClassSizePriors();  ///< the classes to detect
  double vertical_resolution_deg = 1.3;  ///< beam spacing: an object's top may hide between beams
  double too_long_sigma = 0.15;          ///< m + 5 % of the max: score falloff above a class range
  double min_face_extent = 0.35;  ///< m: a side at least this long was seen (not a hidden depth)
  double too_short_sigma_seen = 0.2;    ///< × the min: falloff below for a seen, unoccluded side
  double too_short_sigma = 1.5;         ///< × the min: falloff below for a hidden or occluded side
  double occlusion_bin_deg = 0.5;       ///< azimuth bins of the occlusion test beside a cluster
  double height_sigma = 0.12;           ///< m: falloff of the height outside its range
  double points_for_full_score = 15.0;  ///< n0 of the point factor 1 − exp(−n / n0) ...
  /// ... at this angular density of returns (points per square degree of the field of view; the
  /// simulator's 32 beams over 40° and 0.2° steps give 3.9). A denser sensor (the HDL-64E: ~12)
  /// puts proportionally more points on an object, so n0 grows with the scan's measured density:
  /// a fragment of 8 points is a whole pedestrian at 30 m to the 32-beam sensor, not to a 64-beam.
  double reference_point_density = 3.9;
  /// × the class's min width: a cluster whose longer footprint side is shorter is no object of
  /// the class, even when occluded (a 0.2 m patch is no bus).
  double min_visible_fraction = 0.5;
  double min_score = 0.3;  ///< weaker boxes are dropped

  // 2D mask vote (step 5).
  double mask_vote_weight = 0.5;  ///< score = (1 − w) · size score + w · mask share of the class
  int mask_vote_min_points = 5;   ///< the vote needs this many cluster points in the image

  // Heading. The L-shape gives a vehicle's axis, not which end is its front. On a road along
  // the sensor's heading (x forward, y left) vehicles keep to their side: with right-hand
  // traffic the ones left of the road's centre line, oncoming_offset_m left of the sensor (the
  // ego in the right lane), face the other way; with left-hand traffic, mirrored. Boxes across
  // the heading, and pedestrians, keep the front the fit gave (facing away from the sensor).
  TrafficSide traffic_side = TrafficSide::kRight;
  double oncoming_offset_m = 1.75;  ///< m: half a lane, the centre line from the ego's lane

  /// Throws std::invalid_argument naming the first bad field.
  void Check() const;
};

/// For the class vote: the class of the 2D instance mask a LiDAR point (LiDAR frame) projects
/// into, "" when it lands in the image outside every mask, nullopt when it is not seen by the
/// camera (outside the image or behind it).
using PointMaskClass = std::function<std::optional<std::string_view>(const geometry::Vec3&)>;

/// A PointMaskClass for one image's 2D detections: points go through T_cam_lidar and the camera
/// model; where masks overlap the higher score wins; detections without a mask use their box.
PointMaskClass MakePointMaskClass(std::shared_ptr<const camera::CameraModel> camera,
                                  const geometry::SE3& T_cam_lidar,
                                  const std::vector<Detection2D>& detections);

/// Ground plane z = a·x + b·y + c in the LiDAR frame.
struct GroundPlane {
  double a = 0, b = 0, c = 0;
  int inlier_seeds = 0;
  double HeightAbove(const geometry::Vec3& p) const { return p.z() - (a * p.x() + b * p.y() + c); }
};

/// The top of the sensor's field of view: z = z0 + slope · horizontal range (LiDAR frame).
struct FovCeiling {
  double z0 = 0, slope = 0;
  int touching_bins = 0;
  double ZAt(double range) const { return z0 + slope * range; }
};

/// What one Detect call did (for benchmarks and tests).
struct LidarDetectorStats {
  int input_points = 0;
  int ground_points = 0;
  int clusters = 0;  ///< clusters with at least min_points points
  int boxes = 0;
  double ground_ms = 0, cluster_ms = 0, fit_ms = 0;  ///< wall time of steps 1, 2, 3–5
  std::optional<GroundPlane> plane;
  std::optional<FovCeiling> ceiling;  ///< nullopt: no top of the field of view in sight
  double point_density = 0;           ///< returns per square degree of the field of view
};

class LidarDetector {
 public:
  /// Checks the options.
  explicit LidarDetector(LidarDetectorOptions options = {});

  /// Boxes in the points' frame, best score first. Thread-safe (no state between calls).
  std::vector<Detection3D> Detect(const std::vector<geometry::Vec3>& points,
                                  const PointMaskClass& mask_class = {},
                                  LidarDetectorStats* stats = nullptr) const;
  /// Same on a scan's points as they are (no deskewing).
  std::vector<Detection3D> Detect(const lidar::LidarScan& scan,
                                  const PointMaskClass& mask_class = {},
                                  LidarDetectorStats* stats = nullptr) const;

  /// Step 1 alone; nullopt when fewer than 3 seeds or no hypothesis is flat enough.
  std::optional<GroundPlane> FitGround(const std::vector<geometry::Vec3>& points) const;

  /// The top of the field of view; nullopt when fewer than fov_min_touching_bins touch it.
  std::optional<FovCeiling> FitCeiling(const std::vector<geometry::Vec3>& points) const;

  const LidarDetectorOptions& options() const { return options_; }

 private:
  LidarDetectorOptions options_;
};

}  // namespace dspslam::detect
