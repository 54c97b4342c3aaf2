#pragma once
// Every option of the simulator in one struct (presets.h fills it for the named presets). The
// fields are grouped by part; each has a default and a one-line comment where it is declared.
// SimOptionTable() lists every numeric / boolean option with its name as used on the command
// line (`--set lidar.beams=64`) and its accepted range; Check() enforces those ranges and the
// relations between options, naming the option and the range in its message.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "camera/camera_options.h"
#include "sim/ground_truth.h"
#include "sim/lidar_sim.h"
#include "sim/objects.h"
#include "sim/renderer.h"
#include "sim/route.h"
#include "sim/world.h"

namespace dspslam::sim {

struct OutputOptions {
  bool masks = true;           ///< groundtruth/masks/<frame>.png
  bool detections = true;      ///< detections/2d and detections/3d
  bool meshes = true;          ///< groundtruth/meshes/<id>.ply
  bool lidar_labels = true;    ///< groundtruth/lidar_labels/<scan>.bin
  bool overwrite = false;      ///< replace an existing output folder
  int jpeg_quality = 0;        ///< 0: images as PNG; 1..100: JPEG at that quality (lossy)
  bool compact_scans = false;  ///< scans as .pcz (quantised to 1 mm, zstd) instead of .bin
};

/// What the recording gets wrong about itself: the calibration and time stamps written to the
/// sequence differ from the true ones the world was simulated with, and some frames are lost.
/// Directions and signs are drawn from the seed; the magnitudes are fixed.
struct RigErrorOptions {
  double intrinsics_error = 0;          ///< written fx, fy off by this fraction (signs at random)
  double principal_point_error_px = 0;  ///< written cx, cy off by this many pixels
  double distortion_error = 0;          ///< written k1 off by this much
  double extrinsic_rotation_deg = 0;    ///< written T_cam_lidar turned by this about a random axis
  double extrinsic_translation_m = 0;   ///< and moved by this in a random direction
  double lidar_time_offset_s = 0;       ///< LiDAR time stamps = true time + this
  double timestamp_jitter_s = 0;        ///< σ of the camera time stamps' error (clamped to ±3σ)
  double frame_drop = 0;                ///< probability that a camera frame is missing
};

struct SimOptions {
  std::string preset = "custom";  ///< name written as Sequence.name
  uint64_t seed = 1;              ///< everything random derives from it
  double duration_s = 20.0;       ///< length of the recording (route time), s; 0: the whole route
  int threads = 0;                ///< rendering / LiDAR / meshing threads; 0 = all cores
  int64_t start_time_ns = 1'700'000'000'000'000'000;  ///< time stamp of route time 0

  CityOptions city;
  RouteOptions route;
  RigOptions rig;
  ObjectOptions objects;
  /// Camera model (type, size, intrinsics, distortion, fps): pinhole 1242×375 KITTI-like.
  camera::CameraOptions camera = DefaultCamera();
  RenderOptions render;
  LidarSimOptions lidar;
  RigErrorOptions errors;
  int realism = 0;  ///< the level ApplyRealism last set (0 ideal, 1 typical rig, 2 poor rig)
  DetectorOptions detector;
  OutputOptions output;

  /// Throws std::invalid_argument("sim option <name> = <value>: expected ...") for the first
  /// option out of range or inconsistent with another.
  void Check() const;

  static camera::CameraOptions DefaultCamera();
};

/// One numeric or boolean option: its command-line name and range.
struct SimOptionInfo {
  std::string name;  ///< e.g. "lidar.beams"
  char kind = 'd';   ///< 'd' number, 'i' integer, 'b' boolean (0 / 1)
  double min = 0.0;  ///< accepted range (inclusive)
  double max = 0.0;
  std::string help;
  std::function<double(const SimOptions&)> get;
  std::function<void(SimOptions&, double)> set;
};
const std::vector<SimOptionInfo>& SimOptionTable();

/// Sets option `name` from text: every entry of SimOptionTable() and the special options
/// seed, start_time_ns, camera.type ("PinHole" or "KannalaBrandt8") and route.nodes
/// ("i,j;i,j;..."). Throws core::InputError("sim option <name>: ...") for an unknown name, a
/// value that does not parse, or one out of range.
void SetSimOption(SimOptions* options, const std::string& name, const std::string& value);

/// A table of every option with its value in `options` and its range (for --list-options).
std::string FormatSimOptions(const SimOptions& options);

/// Sets every sensor imperfection (LiDAR noise model, beam offsets and dark-surface dropouts;
/// camera shot and read noise, vignetting, rolling shutter, auto-exposure; calibration, time stamp
/// and frame-drop errors) to the values of a level: 0 = the ideal world of the presets, 1 = a
/// typical automotive rig, 2 = a poor one (docs/simulator.md names the source of each value).
/// `--set realism=N` calls it, so options set after it override single values.
void ApplyRealism(SimOptions* options, int level);

/// "i,j;i,j;..." for route.nodes.
std::string FormatNodes(const std::vector<std::array<int, 2>>& nodes);

}  // namespace dspslam::sim
