#pragma once
// The sparse map: keyframes and map points by value, keyed by id, behind one owner API that
// takes its own lock (DESIGN §4: no mutex per field). Readers get copies or light views, so no
// caller holds a reference into the containers while another thread edits them.
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <vector>

#include "map/map_types.h"

namespace dspslam::map {

struct MapOptions {
  double scale_factor = 1.2;  ///< ORB pyramid scale (for a point's distance range)
  int num_levels = 8;         ///< ORB pyramid levels

  void Check() const;
};

/// What tracking needs of a map point: where it is and how it looks.
struct PointView {
  PointId id = kNoId;
  geometry::Vec3 p_world;
  cv::Mat descriptor;  ///< never written in place (replaced), so sharing the buffer is safe
  geometry::Vec3 normal;
  double min_distance = 0, max_distance = 0;
};

/// A new point created together with a keyframe, from a keypoint with LiDAR depth.
struct NewPoint {
  int keypoint = 0;
  geometry::Vec3 p_world;
};

/// One measurement of a window for bundle adjustment.
struct WindowObservation {
  KeyframeId keyframe = kNoId;
  PointId point = kNoId;
  int keypoint = 0;
  geometry::Vec2 uv;
  int octave = 0;
  double depth = 0, depth_sigma = 0;
};

/// The local window of a keyframe (LocalMapper's BA): free keyframes (the keyframe and its
/// covisible ones), the points they see, fixed keyframes (others that see those points).
struct Window {
  std::map<KeyframeId, geometry::SE3> free_keyframes;   ///< T_world_cam
  std::map<KeyframeId, geometry::SE3> fixed_keyframes;  ///< T_world_cam
  std::map<PointId, geometry::Vec3> points;
  std::vector<WindowObservation> observations;
};

/// Where an erased keyframe's pose went: relative to the keyframe that replaced it.
struct ErasedKeyframe {
  KeyframeId parent = kNoId;
  geometry::SE3 T_parent_kf;
};

/// Everything a map holds, by value: what io/map_file saves and loads. Covisibility is not a
/// member because it is derived from the points' observations (stored once, never out of step).
struct MapContents {
  MapOptions options;
  std::map<KeyframeId, Keyframe> keyframes;
  std::map<PointId, MapPoint> points;
  std::map<KeyframeId, ErasedKeyframe> erased;
  std::map<int, KeyframeId> segment_roots;  ///< segment → its first keyframe
  std::map<ObjectId, MapObject> objects;
  KeyframeId next_keyframe = 1;  ///< the id counters, so a loaded map numbers on as the saved one
  PointId next_point = 1;
  ObjectId next_object = 1;
};

/// Throws std::invalid_argument naming the first inconsistency of `contents`: bad options, ids
/// that disagree with their keys or counters, per-keypoint arrays of the wrong length,
/// observations that do not point back, unknown parents or segment roots.
void CheckContents(const MapContents& contents);

class Map {
 public:
  explicit Map(const MapOptions& options = {});
  /// A map with the given contents (a loaded map); calls CheckContents.
  explicit Map(MapContents contents);
  /// A copy of everything, under the lock.
  MapContents Contents() const;

  // ---- keyframes and points ----------------------------------------------------------------
  /// Inserts a keyframe (kf.id is assigned; kf.points may reference existing points, which gain
  /// the observation; references to points that no longer exist are cleared) and creates
  /// `new_points` observed by it. Returns the id.
  KeyframeId InsertKeyframe(Keyframe kf, const std::vector<NewPoint>& new_points);
  /// Creates a point observed by keypoints of several keyframes (triangulation); the first
  /// observation is the reference. Observations whose keypoint is already taken are skipped;
  /// returns kNoId when fewer than two remain.
  PointId AddPoint(const geometry::Vec3& p_world,
                   const std::vector<std::pair<KeyframeId, int>>& observations);
  void AddObservation(PointId point, KeyframeId kf, int keypoint);
  void EraseObservation(PointId point, KeyframeId kf);
  void ErasePoint(PointId point);
  /// Removes a keyframe; its pose is kept relative to `parent` so frame poses stored relative
  /// to it still resolve (ResolvePose). Points left without observations are erased.
  void EraseKeyframe(KeyframeId kf, KeyframeId parent);

  /// Removes every keyframe and point of a segment (no pose stubs are kept).
  void EraseSegment(int segment);

  std::optional<Keyframe> GetKeyframe(KeyframeId id) const;
  std::optional<MapPoint> GetPoint(PointId id) const;
  /// Views of the given points (nullopt for erased ones), same order.
  std::vector<std::optional<PointView>> GetPointViews(const std::vector<PointId>& ids) const;
  /// Point ids per keypoint of a keyframe (empty when it does not exist).
  std::vector<PointId> KeyframePoints(KeyframeId id) const;
  /// Points of a keyframe seen by at least `min_observations` keyframes.
  int TrackedPoints(KeyframeId id, int min_observations) const;
  /// Pose of a keyframe, or of an erased one through its parent chain; nullopt if unknown.
  std::optional<geometry::SE3> ResolvePose(KeyframeId id) const;

  // ---- covisibility ------------------------------------------------------------------------
  /// Keyframes sharing at least `min_shared` points with `kf`, most shared first (ties by id).
  std::vector<std::pair<KeyframeId, int>> Covisible(KeyframeId kf, int max_count,
                                                    int min_shared = 1) const;
  /// Keyframes that observe any of `points`, with how many of them, most first.
  std::vector<std::pair<KeyframeId, int>> KeyframesObserving(
      const std::vector<PointId>& points) const;
  /// Points of the given keyframes (each once, ascending id), as views.
  std::vector<PointView> PointsOf(const std::vector<KeyframeId>& kfs) const;

  /// Fraction of a keyframe's points that at least `min_observers` other keyframes see at the
  /// same or a finer scale (level ≤ own + 1): keyframe culling's redundancy (REFERENCE §4).
  double RedundantFraction(KeyframeId id, int min_observers) const;
  /// The first keyframe of its segment (anchors the segment; never culled).
  bool IsSegmentRoot(KeyframeId id) const;

  // ---- statistics used by tracking and culling ---------------------------------------------
  void IncreaseVisible(const std::vector<PointId>& points);
  void IncreaseFound(const std::vector<PointId>& points);

  // ---- bundle adjustment -------------------------------------------------------------------
  /// The window of `kf`: it and up to `max_free - 1` covisible keyframes of its segment are
  /// free, the keyframes seeing their points (up to `max_fixed`) fixed.
  Window GetWindow(KeyframeId kf, int max_free, int max_fixed) const;
  /// Every keyframe of a segment free, with all their points (the global BA after a loop).
  Window SegmentWindow(int segment) const;
  /// Writes optimised poses and positions back (entities erased meanwhile are skipped) and
  /// removes the given outlier observations.
  void ApplyWindow(const std::map<KeyframeId, geometry::SE3>& T_world_cam,
                   const std::map<PointId, geometry::Vec3>& p_world,
                   const std::vector<std::pair<PointId, KeyframeId>>& outliers);

  // ---- loop closing ------------------------------------------------------------------------
  /// Poses of the live keyframes of a segment (T_world_cam by id).
  std::map<KeyframeId, geometry::SE3> KeyframePoses(int segment) const;
  /// Moves the map by a loop correction: keyframes in `T_world_cam` get those poses; the other
  /// keyframes of their segments (inserted after the correction was computed) move with the
  /// nearest older corrected keyframe; points move with their reference keyframe, objects with
  /// their first observing keyframe, so the local geometry stays rigid. Returns the correction
  /// T_new_old (world frame) applied to each live keyframe of those segments.
  std::map<KeyframeId, geometry::SE3> ApplyCorrection(
      const std::map<KeyframeId, geometry::SE3>& T_world_cam);
  /// Fuses two map points (a loop seen twice): `keep` takes over the observations of `drop`
  /// (skipping keyframes that already see `keep`), then `drop` is erased. False when either is
  /// missing or they are the same point.
  bool FusePoints(PointId keep, PointId drop);
  /// Map merge: every keyframe, point and object of segment `from` joins segment `into` (after
  /// ApplyCorrection has put `from` into `into`'s frame).
  void MergeSegments(int from, int into);
  /// Segments that still have keyframes.
  int num_segments() const;
  /// The highest segment id of a live keyframe, -1 for an empty map.
  int max_segment() const;

  // ---- objects -----------------------------------------------------------------------------
  /// Inserts an object (its id is assigned) and returns the id.
  ObjectId AddObject(MapObject object);
  /// Calls edit(object) under the map's lock; false when the object does not exist.
  bool EditObject(ObjectId id, const std::function<void(MapObject&)>& edit);
  void EraseObject(ObjectId id);
  std::optional<MapObject> GetObject(ObjectId id) const;
  std::vector<MapObject> Objects() const;  ///< copies, ascending id
  /// The objects flagged moving, without their meshes (read by tracking every frame).
  std::vector<MovingObject> MovingObjects() const;
  int num_objects() const;

  // ---- whole map ---------------------------------------------------------------------------
  std::vector<KeyframeId> KeyframeIds() const;
  std::vector<Keyframe> Keyframes() const;  ///< copies, ascending id
  std::vector<MapPoint> Points() const;     ///< copies, ascending id
  int num_keyframes() const;
  int num_points() const;
  /// Keyframes inserted so far (including erased ones): the age clock for point culling.
  int keyframes_inserted() const;

 private:
  void AddObservationLocked(MapPoint& point, Keyframe& kf, int keypoint);
  void ErasePointLocked(PointId id);
  void UpdatePointLocked(MapPoint& point);  // descriptor, normal, distance range
  // The points of w's free keyframes, up to max_fixed keyframes that see them most, and the
  // observations among them.
  void FillWindowLocked(int max_fixed, Window* w) const;
  std::vector<std::pair<KeyframeId, int>> CovisibleLocked(KeyframeId kf, int max_count,
                                                          int min_shared) const;

  MapOptions options_;
  mutable std::mutex mutex_;
  std::map<KeyframeId, Keyframe> keyframes_;
  std::map<PointId, MapPoint> points_;
  std::map<KeyframeId, ErasedKeyframe> erased_;
  std::map<int, KeyframeId> segment_roots_;
  std::map<ObjectId, MapObject> objects_;
  ObjectId next_object_ = 1;
  KeyframeId next_keyframe_ = 1;
  PointId next_point_ = 1;
};

}  // namespace dspslam::map
