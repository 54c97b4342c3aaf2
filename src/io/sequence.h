#pragma once
// A recorded sequence as one time-ordered stream of camera frames and LiDAR scans. Every reader
// (generic folder, KITTI odometry, KITTI raw, and later nuScenes, ROS bags) yields the same
// stream; the formats are specified in docs/sequence_format.md.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "io/settings.h"
#include "io/trajectory.h"
#include "lidar/lidar_scan.h"

namespace dspslam::io {

struct CameraFrame {
  int64_t t_ns = 0;            ///< exposure time, nanoseconds
  int index = 0;               ///< position in the sequence's frame list
  cv::Mat image;               ///< 8-bit, 1 channel (grey) or 3 channels (BGR, as OpenCV reads)
  std::filesystem::path path;  ///< the file it came from (for messages and tools)
};

using SensorEvent = std::variant<CameraFrame, lidar::LidarScan>;

enum class SequenceFormat { kAuto, kGeneric, kKittiOdometry, kKittiRaw };

/// "auto", "generic", "kitti-odometry", "kitti-raw".
std::string ToString(SequenceFormat format);
/// Inverse of ToString (also accepts '_' for '-'); nullopt for an unknown name.
std::optional<SequenceFormat> ParseSequenceFormat(const std::string& name);

struct SequenceInfo {
  SequenceFormat format = SequenceFormat::kGeneric;
  std::filesystem::path root;  ///< the folder that was opened
  std::string name;            ///< e.g. the folder name, or Sequence.name of sequence.yaml
  /// Calibration of the sensors (camera intrinsics and image size; settings.lidar is set iff the
  /// sequence has LiDAR scans). ORB options are the defaults unless the format stores them.
  Settings settings;
  std::vector<int64_t> frame_times_ns;  ///< camera frames, strictly increasing
  std::vector<int64_t> scan_times_ns;   ///< LiDAR scans in the LiDAR clock, strictly increasing
  /// Ground-truth poses of the delivered camera, T_world_cam (TUM/KITTI poses), when known.
  std::optional<Trajectory> groundtruth;

  int num_frames() const { return static_cast<int>(frame_times_ns.size()); }
  int num_scans() const { return static_cast<int>(scan_times_ns.size()); }
};

/// Reads lazily, one image or scan per call, so sequences of thousands of frames cost no memory.
/// Order of Next(): by time in the camera clock, i.e. frames by t_ns and scans by
/// t_ns + LiDAR.time_offset (scans keep their own LiDAR-clock t_ns); at equal times the camera
/// frame comes first. Not thread-safe: one consumer.
class Sequence {
 public:
  virtual ~Sequence() = default;
  Sequence(const Sequence&) = delete;
  Sequence& operator=(const Sequence&) = delete;

  const SequenceInfo& info() const { return info_; }

  /// The next frame or scan; nullopt at the end. Throws core::InputError for a bad file (wrong
  /// image size, truncated scan, ...), naming it.
  std::optional<SensorEvent> Next();
  /// Starts the stream again from the first event.
  void Rewind();

  /// Random access (for tools and tests); index in [0, num_frames()) / [0, num_scans()).
  CameraFrame ReadFrame(int index) const;
  lidar::LidarScan ReadScan(int index) const;

 protected:
  /// Checks the invariants of `info` (strictly increasing times); throws std::logic_error.
  explicit Sequence(SequenceInfo info);
  virtual CameraFrame LoadFrame(int index) const = 0;
  virtual lidar::LidarScan LoadScan(int index) const = 0;

 private:
  SequenceInfo info_;
  int64_t lidar_offset_ns_ = 0;
  int next_frame_ = 0;
  int next_scan_ = 0;
};

// ---- readers ---------------------------------------------------------------------------------

/// The generic folder (docs/sequence_format.md): sequence.yaml, camera0/, optional lidar/,
/// groundtruth/poses_tum.txt. A non-empty `poses_file` (TUM or KITTI) replaces the latter.
std::unique_ptr<Sequence> OpenGenericSequence(const std::filesystem::path& root,
                                              const std::filesystem::path& poses_file = {});

struct KittiOdometryOptions {
  int camera = 0;  ///< 0: image_0 (grey left, P0), 2: image_2 (colour left, P2); also 1, 3
  /// Optional poses file: KITTI (poses/XX.txt: 12 numbers per line, row-major 3×4 T_world_cam0,
  /// one per frame) or TUM (T_world_cam0). Delivered as T_world_camN (same world).
  std::filesystem::path poses_file;
  bool use_lidar = true;  ///< read velodyne/ when it exists
};
/// A KITTI odometry sequence folder: calib.txt, times.txt, image_<camera>/, optional velodyne/.
std::unique_ptr<Sequence> OpenKittiOdometry(const std::filesystem::path& root,
                                            const KittiOdometryOptions& options = {});

struct KittiRawOptions {
  int camera = 2;         ///< image_0<camera>/data: 0 grey left, 2 colour left (P0 / P2); also 1, 3
  bool use_lidar = true;  ///< read velodyne_points/data when it exists
  /// Optional poses of camera <camera> (T_world_cam): TUM, or KITTI with one line per frame.
  std::filesystem::path poses_file;
};
/// A KITTI raw "sync" drive folder: image_0N/data/*.png, velodyne_points/data/*.bin, and either
/// calib.txt (KITTI-object style: P0..P3, R0_rect, Tr_velo_to_cam) in the folder or the raw pair
/// calib_cam_to_cam.txt + calib_velo_to_cam.txt in the folder or its parent (the date folder).
std::unique_ptr<Sequence> OpenKittiRaw(const std::filesystem::path& root,
                                       const KittiRawOptions& options = {});

struct SequenceOptions {
  SequenceFormat format = SequenceFormat::kAuto;
  int kitti_camera = -1;             ///< -1: the format's default (odometry 0, raw 2)
  std::filesystem::path poses_file;  ///< ground-truth poses file (optional, see each reader)
  bool use_lidar = true;             ///< KITTI: read the LiDAR scans when present
};

/// Which format the folder holds: generic if sequence.yaml exists; KITTI raw if image_0N/data
/// exists; KITTI odometry if calib.txt, times.txt and image_0 or image_2 exist. Throws
/// core::InputError naming the folder when it is missing or none matches.
SequenceFormat DetectSequenceFormat(const std::filesystem::path& root);

/// Opens `root` in the given (or detected) format.
std::unique_ptr<Sequence> OpenSequence(const std::filesystem::path& root,
                                       const SequenceOptions& options = {});

}  // namespace dspslam::io
