// Reader of the generic sequence folder (docs/sequence_format.md).
#include <system_error>

#include <spdlog/spdlog.h>

#include "core/error.h"
#include "io/file_sequence.h"
#include "io/lidar_bin.h"
#include "io/sequence.h"
#include "io/settings_internal.h"
#include "io/text_lines.h"
#include "io/trajectory_io.h"

namespace dspslam::io {
namespace fs = std::filesystem;

namespace {

constexpr int kFormatVersion = 1;

struct TimedFiles {
  std::vector<int64_t> times_ns;
  std::vector<fs::path> files;
};

// `t_ns filename` lines; the files live in `folder` and must exist.
TimedFiles ReadTimestampList(const fs::path& path, const fs::path& folder) {
  TimedFiles out;
  for (const auto& line : internal::ReadTextLines(path)) {
    const std::string where = internal::Where(path, line.number);
    const auto t = line.fields.size() == 2 ? internal::ParseInt64(line.fields[0]) : std::nullopt;
    if (!t) {
      core::ThrowInputError(
          where, "expected 't_ns filename' (integer nanoseconds, a file name in " +
                     folder.filename().string() + "/), got '" + line.text.substr(0, 80) + "'");
    }
    const fs::path name = line.fields[1];
    if (name.is_absolute() || name.lexically_normal().string().rfind("..", 0) == 0) {
      core::ThrowInputError(where, "file name '" + line.fields[1] + "' must be relative to " +
                                       folder.string() + " and stay inside it");
    }
    if (!out.times_ns.empty() && *t <= out.times_ns.back()) {
      core::ThrowInputError(where, "time " + std::to_string(*t) + " is not after the previous " +
                                       std::to_string(out.times_ns.back()) +
                                       "; times must increase strictly");
    }
    const fs::path file = folder / name;
    std::error_code ec;
    if (!fs::is_regular_file(file, ec))
      core::ThrowInputError(where, "file " + file.string() + " not found");
    out.times_ns.push_back(*t);
    out.files.push_back(file);
  }
  return out;
}

}  // namespace

std::unique_ptr<Sequence> OpenGenericSequence(const fs::path& root, const fs::path& poses_file) {
  internal::RequireFolder(root, "sequence folder");
  const fs::path yaml_path = root / "sequence.yaml";
  internal::YamlFile yaml(yaml_path);
  SequenceInfo info;
  info.format = SequenceFormat::kGeneric;
  info.root = root;
  info.settings = internal::ParseSettings(yaml);
  const int version =
      yaml.RequireInt("Sequence.format_version", "the generic sequence format version, 1");
  if (version != kFormatVersion) {
    yaml.Fail("Sequence.format_version",
              "got " + std::to_string(version) + ", expected 1 (the version this reader knows)");
  }
  info.name = yaml.String("Sequence.name").value_or(internal::FolderName(root));
  std::string unknown_sequence_keys;
  for (const auto& key : yaml.UnusedKeys()) {
    if (key.rfind("Sequence.", 0) == 0)
      unknown_sequence_keys += (unknown_sequence_keys.empty() ? "" : ", ") + key;
  }
  if (!unknown_sequence_keys.empty()) {
    spdlog::warn("{}: ignoring unknown keys: {}", yaml.file(), unknown_sequence_keys);
  }
  internal::ReportUnusedKeys(yaml);

  internal::RequireFolder(root / "camera0", "camera folder");
  TimedFiles frames =
      ReadTimestampList(root / "camera0" / "timestamps.txt", root / "camera0" / "images");

  TimedFiles scans;
  std::error_code ec;
  const bool has_lidar_folder = fs::exists(root / "lidar", ec);
  if (has_lidar_folder && !info.settings.lidar) {
    yaml.FailMissing("LiDAR.T_cam_lidar",
                     "the sequence has a lidar/ folder, so sequence.yaml needs its "
                     "calibration");
  }
  if (info.settings.lidar) {
    internal::RequireFolder(root / "lidar", "LiDAR folder (sequence.yaml has a LiDAR section)");
    scans = ReadTimestampList(root / "lidar" / "timestamps.txt", root / "lidar" / "scans");
    for (const auto& file : scans.files) CheckLidarScanFile(file, kGenericFloatsPerPoint);
  }

  const fs::path gt = root / "groundtruth" / "poses_tum.txt";
  if (!poses_file.empty()) {
    info.groundtruth = internal::ReadGroundTruth(poses_file, frames.times_ns);
  } else if (fs::exists(gt, ec)) {
    info.groundtruth = ReadTrajectoryTum(gt);
  }

  info.frame_times_ns = std::move(frames.times_ns);
  info.scan_times_ns = std::move(scans.times_ns);
  return std::make_unique<internal::FileSequence>(std::move(info), std::move(frames.files),
                                                  std::move(scans.files), kGenericFloatsPerPoint,
                                                  yaml_path.string());
}

}  // namespace dspslam::io
