// Reader of a KITTI odometry sequence folder (docs/sequence_format.md, "KITTI odometry").
#include <cstdio>
#include <system_error>

#include "core/error.h"
#include "io/file_names.h"
#include "io/file_sequence.h"
#include "io/kitti_calib.h"
#include "io/lidar_bin.h"
#include "io/sequence.h"
#include "io/text_lines.h"
#include "io/trajectory_io.h"

namespace dspslam::io {
namespace fs = std::filesystem;

namespace {

std::string Numbered6(std::size_t index, const char* extension) {
  return NumberedFileName(static_cast<std::int64_t>(index), extension);
}

// times.txt: one time in seconds per line ("1.036000e-01").
std::vector<int64_t> ReadTimesTxt(const fs::path& path) {
  std::vector<int64_t> times;
  for (const auto& line : internal::ReadTextLines(path)) {
    const std::string where = internal::Where(path, line.number);
    const auto t = line.fields.size() == 1 ? ParseSecondsToNs(line.fields[0]) : std::nullopt;
    if (!t)
      core::ThrowInputError(where,
                            "expected one time in seconds, got '" + line.text.substr(0, 60) + "'");
    if (!times.empty() && *t <= times.back()) {
      core::ThrowInputError(where,
                            "time is not after the previous line's; times must increase strictly");
    }
    times.push_back(*t);
  }
  if (times.empty()) core::ThrowInputError(path.string(), "no times: expected one line per frame");
  return times;
}

}  // namespace

std::unique_ptr<Sequence> OpenKittiOdometry(const fs::path& root,
                                            const KittiOdometryOptions& options) {
  if (options.camera < 0 || options.camera > 3) {
    throw std::invalid_argument("KittiOdometryOptions::camera must be 0..3");
  }
  internal::RequireFolder(root, "KITTI odometry sequence folder");
  const int c = options.camera;
  const fs::path image_dir = root / ("image_" + std::to_string(c));
  internal::RequireFolder(image_dir, "image folder for camera " + std::to_string(c));
  const KittiCalib calib = ReadKittiCalibTxt(root / "calib.txt");

  SequenceInfo info;
  info.format = SequenceFormat::kKittiOdometry;
  info.root = root;
  info.name = internal::FolderName(root);
  info.frame_times_ns = ReadTimesTxt(root / "times.txt");
  const std::size_t n = info.frame_times_ns.size();

  std::error_code ec;
  std::vector<fs::path> images;
  for (std::size_t i = 0; i < n; ++i) {
    images.push_back(image_dir / Numbered6(i, ".png"));
    if (!fs::is_regular_file(images.back(), ec)) {
      core::ThrowInputError(images.back().string(), "image file not found (times.txt has " +
                                                        std::to_string(n) + " frames)");
    }
  }
  // KITTI sequences differ in image size (1241x376, 1226x370, ...): the first image decides.
  const cv::Mat first = internal::ReadImage(images.front());
  info.settings.camera = KittiPinhole(calib, c, first.cols, first.rows);

  std::vector<fs::path> scans;
  const fs::path velodyne = root / "velodyne";
  if (options.use_lidar && fs::is_directory(velodyne, ec)) {
    lidar::LidarOptions lidar;
    lidar.T_cam_lidar = geometry::SE3::FromMatrix(KittiCamFromVelo(calib, c));
    info.settings.lidar = lidar;
    for (std::size_t i = 0; i < n; ++i) {
      scans.push_back(velodyne / Numbered6(i, ".bin"));
      CheckLidarBinSize(scans.back(), kKittiFloatsPerPoint);
    }
    info.scan_times_ns = info.frame_times_ns;  // the scanner triggers the cameras
  }

  if (!options.poses_file.empty()) {
    // The poses are of camera 0; camera c sits at T_cam0_camc = [I | -t_c] from it.
    Trajectory poses = internal::ReadGroundTruth(options.poses_file, info.frame_times_ns);
    const geometry::SE3 T_cam0_camc(geometry::Mat3::Identity(), -KittiCameraOffset(calib, c));
    for (auto& p : poses) p.T_world_body = p.T_world_body * T_cam0_camc;
    info.groundtruth = std::move(poses);
  }

  std::string size_source = "the first image " + images.front().string();
  return std::make_unique<internal::FileSequence>(std::move(info), std::move(images),
                                                  std::move(scans), kKittiFloatsPerPoint,
                                                  std::move(size_source));
}

}  // namespace dspslam::io
