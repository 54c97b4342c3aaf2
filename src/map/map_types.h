#pragma once
// The entities of the sparse map (DESIGN §3 "map", §5: by value, linked by typed ids).
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "features/orb_extractor.h"
#include "geometry/se3.h"

namespace dspslam::map {

/// Ids start at 1; 0 means "none". Keyframes and points are numbered separately.
using KeyframeId = uint64_t;
using PointId = uint64_t;
using ObjectId = uint64_t;
inline constexpr uint64_t kNoId = 0;

struct Keyframe {
  KeyframeId id = kNoId;
  int frame_index = 0;  ///< position of its camera frame in the input stream
  int64_t t_ns = 0;
  int segment = 0;  ///< map segment (a new one starts after tracking is lost)
  geometry::SE3 T_world_cam;
  features::FeatureSet features;        ///< raw keypoints and descriptors
  std::vector<double> depth;            ///< per keypoint: LiDAR camera-frame z, 0 when none
  std::vector<double> depth_sigma;      ///< per keypoint, metres
  std::vector<geometry::Vec3> bearing;  ///< per keypoint: unit ray in the camera frame
  std::vector<PointId> points;          ///< per keypoint: the map point it observes, or kNoId
  std::vector<bool> movable;            ///< per keypoint: on a movable object's mask

  int size() const { return features.size(); }
};

struct MapPoint {
  PointId id = kNoId;
  geometry::Vec3 p_world = geometry::Vec3::Zero();
  cv::Mat descriptor;                      ///< 1 × 32 CV_8U, representative of its views
  std::map<KeyframeId, int> observations;  ///< keyframe → keypoint index (ordered: deterministic)
  KeyframeId reference = kNoId;            ///< keyframe that created it
  int created_keyframes = 0;               ///< keyframe count of the map at creation (culling age)
  geometry::Vec3 normal = geometry::Vec3::UnitZ();  ///< mean viewing direction (world)
  double min_distance = 0, max_distance = 0;        ///< scale-invariance range
  int visible = 1;                                  ///< frames it should have been seen in
  int found = 1;                                    ///< frames it was matched in
  int segment = 0;

  double FoundRatio() const { return visible > 0 ? double(found) / visible : 0.0; }
};

/// One observation of an object: the keyframe that saw it.
struct ObjectObservation {
  KeyframeId keyframe = kNoId;
  int frame_index = 0;
  int num_points = 0;  ///< LiDAR points of the object in that keyframe
  bool has_mask = false;
  /// The object's pose in that keyframe's camera from a reconstruction that used it as the
  /// reference (the camera–object measurement of joint BA).
  bool has_pose = false;
  geometry::SE3 T_cam_obj;
  int pose_views = 0;  ///< views that reconstruction used (more views: a better measurement)
};

/// What tracking needs of a moving object (Map::MovingObjects): no mesh, no observations.
struct MovingObject {
  ObjectId id = kNoId;
  int segment = 0;
  geometry::SE3 T_world_obj;  ///< at frame last_frame
  geometry::Vec3 dimensions = geometry::Vec3::Zero();
  geometry::Vec3 velocity = geometry::Vec3::Zero();  ///< world metres per frame
  int last_frame = 0;
};

/// An object of the map (paper Alg. 1/2): inserted at once as a placeholder from its 3D box,
/// completed when its reconstruction (pose, scale, shape code, mesh) comes back.
struct MapObject {
  ObjectId id = kNoId;
  std::string cls;
  int segment = 0;
  geometry::SE3 T_world_obj;  ///< metric pose, object frame DESIGN §5 (x forward, z up)
  double scale = 1.0;         ///< metres per normalised shape unit (mesh × scale = metres)
  geometry::Vec3 dimensions = geometry::Vec3::Zero();  ///< box it started from: l, w, h (m)
  Eigen::VectorXf code;                                ///< shape code (empty until reconstructed)
  std::vector<ObjectObservation> observations;
  bool reconstructed = false;
  bool moving = false;  ///< moved between observations: kept out of static landmarks
  /// Moving objects: world displacement per frame between their last two observations, and
  /// the frame of the latest (tracking predicts their boxes to its frames with them).
  geometry::Vec3 velocity = geometry::Vec3::Zero();
  int last_frame = 0;
  int version = 0;                             ///< of the last reconstruction applied
  std::vector<Eigen::Vector3f> mesh_vertices;  ///< metric object frame
  std::vector<Eigen::Vector3i> mesh_faces;
};

}  // namespace dspslam::map
