#include "io/sequence.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <system_error>

#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "io/file_sequence.h"
#include "io/lidar_bin.h"
#include "io/text_lines.h"
#include "io/trajectory_io.h"

namespace dspslam::io {
namespace fs = std::filesystem;

std::string ToString(SequenceFormat format) {
  switch (format) {
    case SequenceFormat::kAuto:
      return "auto";
    case SequenceFormat::kGeneric:
      return "generic";
    case SequenceFormat::kKittiOdometry:
      return "kitti-odometry";
    case SequenceFormat::kKittiRaw:
      return "kitti-raw";
  }
  return "unknown";
}

std::optional<SequenceFormat> ParseSequenceFormat(const std::string& name) {
  std::string n = name;
  std::replace(n.begin(), n.end(), '_', '-');
  for (auto f : {SequenceFormat::kAuto, SequenceFormat::kGeneric, SequenceFormat::kKittiOdometry,
                 SequenceFormat::kKittiRaw}) {
    if (ToString(f) == n) return f;
  }
  return std::nullopt;
}

Sequence::Sequence(SequenceInfo info) : info_(std::move(info)) {
  auto increasing = [](const std::vector<int64_t>& t) {
    return std::adjacent_find(t.begin(), t.end(), std::greater_equal<>()) == t.end();
  };
  core::Require(increasing(info_.frame_times_ns), "Sequence: frame times strictly increasing");
  core::Require(increasing(info_.scan_times_ns), "Sequence: scan times strictly increasing");
  core::Require(info_.num_scans() == 0 || info_.settings.lidar.has_value(),
                "Sequence: scans need LiDAR settings");
  if (info_.settings.lidar) {
    lidar_offset_ns_ = std::llround(info_.settings.lidar->time_offset_s * 1e9);
  }
}

std::optional<SensorEvent> Sequence::Next() {
  const bool has_frame = next_frame_ < info_.num_frames();
  const bool has_scan = next_scan_ < info_.num_scans();
  if (!has_frame && !has_scan) return std::nullopt;
  const bool frame_first =
      has_frame && (!has_scan || info_.frame_times_ns[next_frame_] <=
                                     info_.scan_times_ns[next_scan_] + lidar_offset_ns_);
  if (frame_first) {
    CameraFrame frame = LoadFrame(next_frame_);
    ++next_frame_;
    return SensorEvent(std::move(frame));
  }
  lidar::LidarScan scan = LoadScan(next_scan_);
  ++next_scan_;
  return SensorEvent(std::move(scan));
}

void Sequence::Rewind() {
  next_frame_ = 0;
  next_scan_ = 0;
}

CameraFrame Sequence::ReadFrame(int index) const {
  if (index < 0 || index >= info_.num_frames()) {
    throw std::out_of_range("Sequence::ReadFrame: index " + std::to_string(index) + " not in [0, " +
                            std::to_string(info_.num_frames()) + ")");
  }
  return LoadFrame(index);
}

lidar::LidarScan Sequence::ReadScan(int index) const {
  if (index < 0 || index >= info_.num_scans()) {
    throw std::out_of_range("Sequence::ReadScan: index " + std::to_string(index) + " not in [0, " +
                            std::to_string(info_.num_scans()) + ")");
  }
  return LoadScan(index);
}

namespace internal {

FileSequence::FileSequence(SequenceInfo info, std::vector<fs::path> images,
                           std::vector<fs::path> scans, int floats_per_point,
                           std::string size_source)
    : Sequence(std::move(info)),
      images_(std::move(images)),
      scans_(std::move(scans)),
      floats_per_point_(floats_per_point),
      size_source_(std::move(size_source)) {
  core::Require(static_cast<int>(images_.size()) == this->info().num_frames(),
                "FileSequence: one image per frame time");
  core::Require(static_cast<int>(scans_.size()) == this->info().num_scans(),
                "FileSequence: one scan file per scan time");
}

std::optional<cv::Size> ReadImageSize(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::array<unsigned char, 4096> b{};
  in.read(reinterpret_cast<char*>(b.data()), b.size());
  const auto n = static_cast<std::size_t>(in.gcount());
  const auto be16 = [&](std::size_t i) { return (b[i] << 8) | b[i + 1]; };
  const auto be32 = [&](std::size_t i) {
    return (static_cast<uint32_t>(be16(i)) << 16) | static_cast<uint32_t>(be16(i + 2));
  };
  constexpr unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (n >= 24 && std::equal(kPng, kPng + 8, b.begin()) && std::memcmp(&b[12], "IHDR", 4) == 0) {
    const uint32_t w = be32(16), h = be32(20);
    if (w == 0 || h == 0 || w > (1u << 30) || h > (1u << 30)) return std::nullopt;
    return cv::Size(static_cast<int>(w), static_cast<int>(h));
  }
  if (n >= 4 && b[0] == 0xff && b[1] == 0xd8) {
    // JPEG: walk the marker segments to the first start-of-frame (C0-CF but C4, C8, CC).
    for (std::size_t i = 2; i + 9 < n;) {
      if (b[i] != 0xff) return std::nullopt;
      const unsigned char m = b[i + 1];
      if (m >= 0xc0 && m <= 0xcf && m != 0xc4 && m != 0xc8 && m != 0xcc) {
        return cv::Size(be16(i + 7), be16(i + 5));
      }
      i += 2 + static_cast<std::size_t>(be16(i + 2));
    }
  }
  return std::nullopt;
}

cv::Mat ReadImage(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) core::ThrowInputError(path.string(), "image file not found");
  // ANYCOLOR keeps grey images grey (no 3x copy) and gives 8-bit BGR for colour ones.
  cv::Mat image = cv::imread(path.string(), cv::IMREAD_ANYCOLOR);
  if (image.empty()) core::ThrowInputError(path.string(), "cannot decode the image");
  if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) {
    core::ThrowInputError(path.string(), "expected an 8-bit grey or colour image");
  }
  return image;
}

CameraFrame FileSequence::LoadFrame(int index) const {
  CameraFrame frame;
  frame.t_ns = info().frame_times_ns[index];
  frame.index = index;
  frame.path = images_[index];
  const auto& cam = info().settings.camera;
  const auto check_size = [&](const cv::Size& size) {
    if (size.width != cam.width || size.height != cam.height) {
      core::ThrowInputError(frame.path.string(),
                            "image is " + std::to_string(size.width) + "x" +
                                std::to_string(size.height) + ", expected " +
                                std::to_string(cam.width) + "x" + std::to_string(cam.height) +
                                " (Camera.width x Camera.height from " + size_source_ + ")");
    }
  };
  // From the header first: a wrong size is refused before the pixels are decoded.
  if (std::optional<cv::Size> size = ReadImageSize(frame.path)) check_size(*size);
  frame.image = ReadImage(frame.path);
  check_size(frame.image.size());
  return frame;
}

lidar::LidarScan FileSequence::LoadScan(int index) const {
  lidar::LidarScan scan;
  scan.t_ns = info().scan_times_ns[index];
  scan.index = index;
  scan.points = ReadLidarScanFile(scans_[index], floats_per_point_);
  return scan;
}

void RequireFolder(const fs::path& path, const std::string& what) {
  std::error_code ec;
  if (!fs::exists(path, ec)) core::ThrowInputError(path.string(), what + " not found");
  if (!fs::is_directory(path, ec)) core::ThrowInputError(path.string(), what + " is not a folder");
}

std::string FolderName(const fs::path& folder) {
  fs::path p = fs::absolute(folder).lexically_normal();
  if (!p.has_filename()) p = p.parent_path();
  return p.filename().string();
}

std::optional<int64_t> NumericStem(const fs::path& file) {
  const std::string stem = file.stem().string();
  if (stem.empty() || stem.find_first_not_of("0123456789") != std::string::npos)
    return std::nullopt;
  return ParseInt64(stem);
}

std::vector<fs::path> ListFiles(const fs::path& folder, const std::string& extension) {
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(folder, ec)) {
    if (entry.is_regular_file(ec) && entry.path().extension() == extension)
      files.push_back(entry.path());
  }
  if (ec) core::ThrowInputError(folder.string(), "cannot list the folder: " + ec.message());
  const bool numeric = std::all_of(files.begin(), files.end(),
                                   [](const fs::path& f) { return NumericStem(f).has_value(); });
  std::sort(files.begin(), files.end(), [numeric](const fs::path& a, const fs::path& b) {
    return numeric ? *NumericStem(a) < *NumericStem(b) : a.filename() < b.filename();
  });
  return files;
}

Trajectory ReadGroundTruth(const fs::path& path, const std::vector<int64_t>& frame_times_ns) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    core::ThrowInputError(path.string(), "ground-truth poses file not found");
  if (GuessTrajectoryFormat(path) == TrajectoryFormat::kKitti) {
    return ReadTrajectoryKitti(path, &frame_times_ns);
  }
  return ReadTrajectoryTum(path);
}

}  // namespace internal

SequenceFormat DetectSequenceFormat(const fs::path& root) {
  internal::RequireFolder(root, "sequence folder");
  std::error_code ec;
  auto exists = [&](const char* name) { return fs::exists(root / name, ec); };
  if (exists("sequence.yaml")) return SequenceFormat::kGeneric;
  for (const char* camera : {"image_00/data", "image_01/data", "image_02/data", "image_03/data"}) {
    if (fs::is_directory(root / camera, ec)) return SequenceFormat::kKittiRaw;
  }
  if (exists("calib.txt") && exists("times.txt") &&
      (exists("image_0") || exists("image_1") || exists("image_2") || exists("image_3"))) {
    return SequenceFormat::kKittiOdometry;
  }
  core::ThrowInputError(root.string(),
                        "not a known sequence folder: expected sequence.yaml (generic), "
                        "image_02/data/ (KITTI raw) or calib.txt + times.txt + image_0/ "
                        "(KITTI odometry)");
}

std::unique_ptr<Sequence> OpenSequence(const fs::path& root, const SequenceOptions& options) {
  const SequenceFormat format =
      options.format == SequenceFormat::kAuto ? DetectSequenceFormat(root) : options.format;
  switch (format) {
    case SequenceFormat::kGeneric:
      return OpenGenericSequence(root, options.poses_file);
    case SequenceFormat::kKittiOdometry: {
      KittiOdometryOptions o;
      if (options.kitti_camera >= 0) o.camera = options.kitti_camera;
      o.poses_file = options.poses_file;
      o.use_lidar = options.use_lidar;
      return OpenKittiOdometry(root, o);
    }
    case SequenceFormat::kKittiRaw: {
      KittiRawOptions o;
      if (options.kitti_camera >= 0) o.camera = options.kitti_camera;
      o.use_lidar = options.use_lidar;
      o.poses_file = options.poses_file;
      return OpenKittiRaw(root, o);
    }
    case SequenceFormat::kAuto:
      break;
  }
  throw std::logic_error("OpenSequence: unreachable");
}

}  // namespace dspslam::io
