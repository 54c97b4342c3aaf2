#pragma once
// Writes the generic sequence folder (docs/sequence_format.md); the simulator and converters use
// it. Everything goes into `<root>.partial` first, renamed to `<root>` by Finish(), so a reader
// never sees a half-written sequence.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "io/settings.h"
#include "io/trajectory.h"
#include "lidar/lidar_scan.h"

namespace dspslam::io {

struct SequenceWriterOptions {
  std::string name;  ///< written as Sequence.name (empty: not written; readers use the folder name)
  bool overwrite = false;  ///< replace an existing folder at `root` in Finish()
  /// 0: images as PNG (lossless); 1..100: JPEG at that quality (lossy, about 5x smaller).
  int jpeg_quality = 0;
  /// Scans as .pcz (lidar_pcz.h: quantised to 1 mm, about 4x smaller) instead of .bin.
  bool compact_scans = false;
};

class SequenceWriter {
 public:
  /// `settings` is the calibration written to sequence.yaml; scans may be added only when it has
  /// a LiDAR section. Throws core::InputError when `root` exists (and !overwrite) or the
  /// `.partial` folder cannot be created.
  SequenceWriter(std::filesystem::path root, Settings settings, SequenceWriterOptions options = {});
  /// Removes the `.partial` folder when Finish() was not reached.
  ~SequenceWriter();
  SequenceWriter(const SequenceWriter&) = delete;
  SequenceWriter& operator=(const SequenceWriter&) = delete;

  /// Writes camera0/images/<index>.png (or .jpg) now. The image must be 8-bit grey or BGR of the
  /// settings' width x height, and t_ns after the previous frame's (std::invalid_argument
  /// otherwise).
  void AddFrame(int64_t t_ns, const cv::Mat& image);
  /// Writes lidar/scans/<index>.bin now (5 float32 per point; .pcz with compact_scans); scan.t_ns
  /// must increase
  /// (scan.index is ignored: scans are numbered in the order added).
  void AddScan(const lidar::LidarScan& scan);
  /// Camera poses T_world_cam written to groundtruth/poses_tum.txt.
  void SetGroundTruth(Trajectory T_world_cam);
  /// Writes sequence.yaml and the timestamp lists, then renames the folder to `root`.
  void Finish();

  int num_frames() const { return static_cast<int>(frames_.size()); }
  int num_scans() const { return static_cast<int>(scans_.size()); }
  const std::filesystem::path& partial_path() const { return partial_; }

 private:
  std::filesystem::path root_;
  std::filesystem::path partial_;
  Settings settings_;
  SequenceWriterOptions options_;
  std::vector<std::pair<int64_t, std::string>> frames_;  ///< time, file name
  std::vector<std::pair<int64_t, std::string>> scans_;
  std::optional<Trajectory> groundtruth_;
  bool finished_ = false;
};

}  // namespace dspslam::io
