#include "io/sequence_writer.h"

#include "io/file_names.h"

#include <cstdio>
#include <stdexcept>
#include <system_error>

#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "core/files.h"
#include "io/lidar_bin.h"
#include "io/lidar_pcz.h"
#include "io/settings_internal.h"
#include "io/trajectory_io.h"

namespace dspslam::io {
namespace fs = std::filesystem;

namespace {

std::string Numbered(int index, const char* extension) {
  return NumberedFileName(index, extension);
}

void WriteTimestampList(const fs::path& path, const char* what,
                        const std::vector<std::pair<int64_t, std::string>>& entries) {
  core::WriteFileAtomically(path, [&](std::ostream& out) {
    out << "# " << what << ": t_ns filename (docs/sequence_format.md)\n";
    for (const auto& [t, name] : entries) out << t << ' ' << name << '\n';
  });
}

}  // namespace

SequenceWriter::SequenceWriter(fs::path root, Settings settings, SequenceWriterOptions options)
    : root_(std::move(root)), settings_(std::move(settings)), options_(std::move(options)) {
  settings_.camera.Check();
  settings_.orb.Check();
  if (settings_.lidar) settings_.lidar->Check();
  if (options_.jpeg_quality < 0 || options_.jpeg_quality > 100) {
    throw std::invalid_argument("SequenceWriter: jpeg_quality must be 0 (PNG) or 1..100");
  }
  if (options_.name.find_first_of("\"\\\n") != std::string::npos) {
    throw std::invalid_argument(
        "SequenceWriter: name must not contain quotes, backslashes or newlines");
  }
  root_ = root_.lexically_normal();
  if (!root_.has_filename()) root_ = root_.parent_path();
  partial_ = root_;
  partial_ += ".partial";
  std::error_code ec;
  if (fs::exists(root_, ec) && !options_.overwrite) {
    core::ThrowInputError(root_.string(), "already exists; remove it or ask to overwrite");
  }
  fs::remove_all(partial_, ec);  // left over from an interrupted run
  fs::create_directories(partial_ / "camera0" / "images", ec);
  if (!ec && settings_.lidar) fs::create_directories(partial_ / "lidar" / "scans", ec);
  if (ec) core::ThrowInputError(partial_.string(), "cannot create folder: " + ec.message());
}

SequenceWriter::~SequenceWriter() {
  if (!finished_) {
    std::error_code ec;
    fs::remove_all(partial_, ec);
  }
}

void SequenceWriter::AddFrame(int64_t t_ns, const cv::Mat& image) {
  if (finished_) throw std::logic_error("SequenceWriter::AddFrame after Finish");
  const auto& cam = settings_.camera;
  if (image.cols != cam.width || image.rows != cam.height ||
      (image.type() != CV_8UC1 && image.type() != CV_8UC3)) {
    throw std::invalid_argument(
        "SequenceWriter::AddFrame: expected an 8-bit grey or BGR image of " +
        std::to_string(cam.width) + "x" + std::to_string(cam.height) + ", got " +
        std::to_string(image.cols) + "x" + std::to_string(image.rows) + " with " +
        std::to_string(image.channels()) + " channel(s)");
  }
  if (!frames_.empty() && t_ns <= frames_.back().first) {
    throw std::invalid_argument("SequenceWriter::AddFrame: times must increase strictly");
  }
  const bool jpeg = options_.jpeg_quality > 0;
  const std::string name = Numbered(num_frames(), jpeg ? ".jpg" : ".png");
  const fs::path file = partial_ / "camera0" / "images" / name;
  bool ok = false;
  try {
    ok = jpeg ? cv::imwrite(file.string(), image, {cv::IMWRITE_JPEG_QUALITY, options_.jpeg_quality})
              : cv::imwrite(file.string(), image);
  } catch (const cv::Exception& e) {
    core::ThrowInputError(file.string(), "cannot write the image: " + e.err);
  }
  if (!ok) core::ThrowInputError(file.string(), "cannot write the image");
  frames_.emplace_back(t_ns, name);
}

void SequenceWriter::AddScan(const lidar::LidarScan& scan) {
  if (finished_) throw std::logic_error("SequenceWriter::AddScan after Finish");
  if (!settings_.lidar) {
    throw std::invalid_argument("SequenceWriter::AddScan: the settings have no LiDAR section");
  }
  if (!scans_.empty() && scan.t_ns <= scans_.back().first) {
    throw std::invalid_argument("SequenceWriter::AddScan: times must increase strictly");
  }
  const std::string name = Numbered(num_scans(), options_.compact_scans ? kPczExtension : ".bin");
  if (options_.compact_scans)
    WriteLidarPcz(partial_ / "lidar" / "scans" / name, scan.points);
  else
    WriteLidarBin(partial_ / "lidar" / "scans" / name, scan.points);
  scans_.emplace_back(scan.t_ns, name);
}

void SequenceWriter::SetGroundTruth(Trajectory T_world_cam) {
  groundtruth_ = std::move(T_world_cam);
}

void SequenceWriter::Finish() {
  if (finished_) throw std::logic_error("SequenceWriter::Finish called twice");
  WriteTimestampList(partial_ / "camera0" / "timestamps.txt", "camera0 frames", frames_);
  if (settings_.lidar)
    WriteTimestampList(partial_ / "lidar" / "timestamps.txt", "LiDAR scans", scans_);
  if (groundtruth_) WriteTrajectoryTum(*groundtruth_, partial_ / "groundtruth" / "poses_tum.txt");
  std::string extra = "Sequence.format_version: 1\n";
  if (!options_.name.empty()) extra += "Sequence.name: \"" + options_.name + "\"\n";
  const std::string yaml = internal::FormatSettings(settings_, extra);
  core::WriteFileAtomically(partial_ / "sequence.yaml", [&](std::ostream& out) { out << yaml; });
  std::error_code ec;
  if (fs::exists(root_, ec)) {
    if (!options_.overwrite)
      core::ThrowInputError(root_.string(), "appeared while writing; not replaced");
    fs::remove_all(root_, ec);
    if (ec)
      core::ThrowInputError(root_.string(), "cannot remove the old sequence: " + ec.message());
  }
  fs::rename(partial_, root_, ec);
  if (ec)
    core::ThrowInputError(root_.string(),
                          "cannot rename " + partial_.string() + ": " + ec.message());
  finished_ = true;
}

}  // namespace dspslam::io
