// Reader of a KITTI raw "sync" drive folder (docs/sequence_format.md, "KITTI raw").
#include <array>
#include <cstdio>
#include <system_error>

#include "core/error.h"
#include "io/file_sequence.h"
#include "io/kitti_calib.h"
#include "io/lidar_bin.h"
#include "io/sequence.h"
#include "io/text_lines.h"

namespace dspslam::io {
namespace fs = std::filesystem;

namespace {

constexpr int64_t kNominalPeriodNs = 100'000'000;  // KITTI records at 10 Hz

// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's days_from_civil).
int64_t DaysFromCivil(int64_t y, int64_t m, int64_t d) {
  y -= m <= 2 ? 1 : 0;
  const int64_t era = (y >= 0 ? y : y - 399) / 400;
  const int64_t yoe = y - era * 400;
  const int64_t doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
  const int64_t doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + doe - 719468;
}

// "2011-09-26 13:02:25.964389445" (UTC) to nanoseconds since the epoch.
std::optional<int64_t> ParseKittiTime(const std::vector<std::string>& fields) {
  if (fields.size() != 2) return std::nullopt;
  int y = 0, mo = 0, d = 0, h = 0, mi = 0;
  char frac[16] = {0};
  int s = 0, consumed = 0;
  if (std::sscanf(fields[0].c_str(), "%4d-%2d-%2d%n", &y, &mo, &d, &consumed) != 3 ||
      consumed != static_cast<int>(fields[0].size())) {
    return std::nullopt;
  }
  const int got =
      std::sscanf(fields[1].c_str(), "%2d:%2d:%2d.%9[0-9]%n", &h, &mi, &s, frac, &consumed);
  if (got != 4 || consumed != static_cast<int>(fields[1].size())) return std::nullopt;
  if (mo < 1 || mo > 12 || d < 1 || d > 31 || h > 23 || mi > 59 || s > 60) return std::nullopt;
  int64_t nanos = 0;
  for (int i = 0; i < 9; ++i) nanos = nanos * 10 + (frac[i] != 0 ? frac[i] - '0' : 0);
  const int64_t seconds = DaysFromCivil(y, mo, d) * 86400 + h * 3600 + mi * 60 + s;
  return seconds * 1'000'000'000 + nanos;
}

std::vector<int64_t> ReadKittiTimestamps(const fs::path& path, std::size_t expected_count,
                                         const std::string& what) {
  std::vector<int64_t> times;
  for (const auto& line : internal::ReadTextLines(path)) {
    const std::string where = internal::Where(path, line.number);
    const auto t = ParseKittiTime(line.fields);
    if (!t) {
      core::ThrowInputError(
          where, "expected 'YYYY-MM-DD HH:MM:SS.fffffffff', got '" + line.text.substr(0, 60) + "'");
    }
    if (!times.empty() && *t <= times.back()) {
      core::ThrowInputError(where,
                            "time is not after the previous line's; times must increase strictly");
    }
    times.push_back(*t);
  }
  if (times.size() != expected_count) {
    core::ThrowInputError(path.string(), std::to_string(times.size()) + " timestamps for " +
                                             std::to_string(expected_count) + " " + what +
                                             "; expected one per file");
  }
  return times;
}

// Without timestamps.txt: file k (by its number, or its position) at k x 0.1 s.
std::vector<int64_t> NominalTimes(const std::vector<fs::path>& files) {
  std::vector<int64_t> times;
  for (std::size_t i = 0; i < files.size(); ++i) {
    times.push_back(internal::NumericStem(files[i]).value_or(static_cast<int64_t>(i)) *
                    kNominalPeriodNs);
  }
  return times;
}

std::vector<int64_t> Times(const fs::path& sensor_dir, const std::vector<fs::path>& files,
                           const std::string& what) {
  std::error_code ec;
  const fs::path stamps = sensor_dir / "timestamps.txt";
  if (fs::exists(stamps, ec)) return ReadKittiTimestamps(stamps, files.size(), what);
  std::vector<int64_t> times = NominalTimes(files);
  for (std::size_t i = 1; i < times.size(); ++i) {
    if (times[i] <= times[i - 1]) {
      core::ThrowInputError(files[i].string(),
                            "has the same number as " + files[i - 1].filename().string() +
                                "; without timestamps.txt the file numbers are the frame times");
    }
  }
  return times;
}

KittiCalib FindCalibration(const fs::path& root) {
  std::error_code ec;
  if (fs::exists(root / "calib.txt", ec)) return ReadKittiCalibTxt(root / "calib.txt");
  // Raw downloads keep the pair in the date folder, one level up from the drive.
  for (const fs::path& dir : {root, fs::absolute(root).lexically_normal().parent_path()}) {
    if (fs::exists(dir / "calib_cam_to_cam.txt", ec) &&
        fs::exists(dir / "calib_velo_to_cam.txt", ec)) {
      return ReadKittiRawCalib(dir / "calib_cam_to_cam.txt", dir / "calib_velo_to_cam.txt");
    }
  }
  core::ThrowInputError(root.string(),
                        "no calibration: expected calib.txt (P0..P3, R0_rect, "
                        "Tr_velo_to_cam) in the folder, or calib_cam_to_cam.txt + "
                        "calib_velo_to_cam.txt in it or its parent");
}

}  // namespace

std::unique_ptr<Sequence> OpenKittiRaw(const fs::path& root, const KittiRawOptions& options) {
  if (options.camera < 0 || options.camera > 3)
    throw std::invalid_argument("KittiRawOptions::camera must be 0..3");
  internal::RequireFolder(root, "KITTI raw drive folder");
  const int c = options.camera;
  const fs::path camera_dir = root / ("image_0" + std::to_string(c));
  internal::RequireFolder(camera_dir / "data", "image folder for camera " + std::to_string(c));
  const KittiCalib calib = FindCalibration(root);

  SequenceInfo info;
  info.format = SequenceFormat::kKittiRaw;
  info.root = root;
  info.name = internal::FolderName(root);
  std::vector<fs::path> images = internal::ListFiles(camera_dir / "data", ".png");
  if (images.empty()) core::ThrowInputError((camera_dir / "data").string(), "no .png images");
  info.frame_times_ns = Times(camera_dir, images, "images");

  std::string size_source;
  std::array<int, 2> size{};
  if (calib.image_size[c]) {
    size = *calib.image_size[c];
    size_source = "S_rect_0" + std::to_string(c) + " of " + calib.source;
  } else {
    const cv::Mat first = internal::ReadImage(images.front());
    size = {first.cols, first.rows};
    size_source = "the first image " + images.front().string();
  }
  info.settings.camera = KittiPinhole(calib, c, size[0], size[1]);

  std::vector<fs::path> scans;
  std::error_code ec;
  const fs::path velodyne = root / "velodyne_points";
  if (options.use_lidar && fs::is_directory(velodyne / "data", ec)) {
    scans = internal::ListFiles(velodyne / "data", ".bin");
    for (const auto& f : scans) CheckLidarBinSize(f, kKittiFloatsPerPoint);
    info.scan_times_ns = Times(velodyne, scans, "scans");
    lidar::LidarOptions lidar;
    lidar.T_cam_lidar = geometry::SE3::FromMatrix(KittiCamFromVelo(calib, c));
    info.settings.lidar = lidar;
  }

  if (!options.poses_file.empty()) {
    info.groundtruth = internal::ReadGroundTruth(options.poses_file, info.frame_times_ns);
  }
  return std::make_unique<internal::FileSequence>(std::move(info), std::move(images),
                                                  std::move(scans), kKittiFloatsPerPoint,
                                                  std::move(size_source));
}

}  // namespace dspslam::io
