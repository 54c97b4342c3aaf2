#pragma once
// Feeds a recorded sequence into the System (offline, realtime playback or sync) and writes what
// `dspslam run` writes: trajectory (TUM and KITTI), keyframes, map points (PLY), stats.json.
// A library of the app so the end-to-end tests and benchmarks run exactly what the CLI runs.
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "io/sequence.h"
#include "map/map_types.h"
#include "system/system.h"

namespace dspslam::runner {

struct RunOptions {
  system::SystemOptions system;  ///< mode, tracking, mapping
  int max_frames = -1;           ///< stop after this many camera frames (-1: all)
  double realtime_speed = 1.0;   ///< realtime mode: playback speed (2: twice the sensor rate)
  /// Read and decode every image and scan before playback starts, as a camera driver hands
  /// over decoded frames: in realtime mode the PNG decoder (≈ 12 ms per 1242×375 colour frame
  /// on a 2-core machine, a fifth of the CPU at 25 Hz) then does not compete with tracking
  /// and mapping for the cores. Costs the decoded sequence in memory (≈ 1.4 MB a colour frame).
  bool preload = false;
  /// Folder of per-frame 2D detections (`<frame>.json`, COCO RLE masks; the simulator writes
  /// detections/2d/): keypoints on masks of movable classes are kept out of tracking and the
  /// map (TrackingOptions::ignore_movable). Empty: no masks.
  std::filesystem::path movable_masks_dir;
  /// Folder of per-frame 2D detections handed to the object front end (same format; empty:
  /// none, objects then come from the 3D detector alone and use the surface term only).
  std::filesystem::path detections_dir;
  /// Folder of per-scan 3D detections (`<scan>.json` in the LiDAR frame, e.g. a simulated
  /// sequence's detections/3d; or KITTI label files): used instead of the classical detector.
  std::filesystem::path detections_3d_dir;
  /// YOLO-seg ONNX model (detect::InstanceSegmenter, docs/detection_format.md §4) run on every
  /// frame: its detections go to the object front end when detections_dir is empty and make
  /// the movable masks when movable_masks_dir is empty. Empty: no segmenter.
  std::filesystem::path segmenter_model;
  /// The model's class index → class name; empty: the COCO names (person → pedestrian).
  std::vector<std::string> segmenter_class_names;
  /// Classes whose masks count as movable.
  std::vector<std::string> movable_classes = {"car",     "bus",        "truck", "motorcycle",
                                              "bicycle", "pedestrian", "person"};
  /// Camera frames blank_first .. blank_first + blank_count − 1 are fed black (a covered or
  /// failed camera; LiDAR goes on): the robustness test of tracking loss, relocalisation and map
  /// merging. blank_count 0: none.
  int blank_first = 0;
  int blank_count = 0;
  /// A saved map to start from (`.dspmap`); empty: an empty map.
  std::filesystem::path load_map;
  /// Where to save the map at the end (io/map_file, `.dspmap`); empty: not saved.
  std::filesystem::path save_map;
  /// Called about every 10 frames and at the end with (frames done, frames total).
  std::function<void(int, int, double)> progress;
  /// Polled before each event is fed: true ends the feeding there, and the run finishes the
  /// frames it has as if the sequence had ended (RunOutput::interrupted; SIGINT / SIGTERM).
  std::function<bool()> stop_requested;
};

struct RunOutput {
  std::vector<system::FrameRecord> frames;
  system::SystemStats stats;
  std::vector<mapping::MappingTimes> mapping;
  std::vector<map::Keyframe> keyframes;
  std::vector<map::MapPoint> points;
  std::vector<map::MapObject> objects;
  objects::FrontEndStats object_stats;
  std::vector<loop::LoopEvent> loops;           ///< loops closed, in order
  std::vector<loop::GlobalBaStats> global_bas;  ///< the global BAs after them, in order
  double wall_s = 0;                            ///< from the first event to the end of Stop()
  int frames_total = 0;                         ///< camera frames fed (including dropped ones)
  bool interrupted = false;  ///< stop_requested ended it before the sequence's end
  /// Detections (2D and 3D files) of classes the settings do not know, by class: ignored.
  std::map<std::string, int> unknown_classes;
  std::string mode;
};

/// Settings of the run: the sequence's own calibration unless `settings_file` is given, which
/// replaces camera, ORB and LiDAR sections (throws core::InputError on a bad file).
io::Settings ResolveSettings(const io::Sequence& sequence,
                             const std::filesystem::path& settings_file);

/// The union of the movable-class masks of one frame's detection file (CV_8U, 255 on them), or
/// an empty Mat when the file does not exist. Throws core::InputError for a malformed file.
cv::Mat LoadMovableMask(const std::filesystem::path& file, const std::vector<std::string>& classes,
                        int width, int height);

/// Plays the whole sequence (from its start) through a new System.
RunOutput RunSequence(io::Sequence& sequence, const io::Settings& settings,
                      const RunOptions& options);

/// The trajectory of the tracked frames (T_world_cam), in frame order.
io::Trajectory TrackedTrajectory(const RunOutput& out);
/// One pose per input frame 0 .. frames_total − 1 (trajectory.kitti, whose line i is frame i):
/// the tracked pose, or for a frame without one (not initialised, lost, dropped in realtime
/// mode) the pose of the nearest earlier frame with one (before the first: the first). A
/// dropped frame, which has no time of its own, takes 1 ns after the previous one (the KITTI
/// file has no times). Empty when no frame was tracked.
io::Trajectory PerFrameTrajectory(const RunOutput& out);

/// Writes trajectory.tum (tracked frames), trajectory.kitti (every input frame), keyframes.tum,
/// map_points.ply, map.glb (objects placed, trajectory, points), stats.json and, with objects,
/// objects.json and meshes/<id>.ply into `dir` (created). Each file is written atomically.
void WriteRunOutputs(const RunOutput& out, const std::filesystem::path& dir);

}  // namespace dspslam::runner
