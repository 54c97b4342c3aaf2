#pragma once
// Internal to io: the Sequence every file-based reader builds once it has the lists of image and
// scan files; loading and checking one file at a time is the same for all formats.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "io/sequence.h"

namespace dspslam::io::internal {

class FileSequence : public Sequence {
 public:
  /// images[i] belongs to info.frame_times_ns[i], scans[i] to info.scan_times_ns[i].
  /// `size_source` names where Camera.width x height came from, for the size-mismatch message.
  FileSequence(SequenceInfo info, std::vector<std::filesystem::path> images,
               std::vector<std::filesystem::path> scans, int floats_per_point,
               std::string size_source);

 protected:
  CameraFrame LoadFrame(int index) const override;
  lidar::LidarScan LoadScan(int index) const override;

 private:
  std::vector<std::filesystem::path> images_;
  std::vector<std::filesystem::path> scans_;
  int floats_per_point_;
  std::string size_source_;
};

/// Reads one image as 8-bit grey or BGR; InputError naming the file when it cannot be read.
cv::Mat ReadImage(const std::filesystem::path& path);

/// Width and height from a PNG's IHDR or a JPEG's SOF header, without decoding the image (so a
/// 20000×20000 file is refused before its gigabyte of pixels is allocated); nullopt for another
/// format or a header it cannot read (the decoder then decides).
std::optional<cv::Size> ReadImageSize(const std::filesystem::path& path);

/// InputError naming the folder ("<path>: <what> not found") when it is not an existing folder.
void RequireFolder(const std::filesystem::path& path, const std::string& what);

/// Regular files in `folder` whose extension is `extension` (".png"), ordered by the number in
/// their stem when every stem is a number (KITTI's 0000000042.png), else by name.
std::vector<std::filesystem::path> ListFiles(const std::filesystem::path& folder,
                                             const std::string& extension);

/// The last component of a folder path, also for "seq/" and "."; for SequenceInfo::name.
std::string FolderName(const std::filesystem::path& folder);

/// The stem of `file` as a number, when it is all digits.
std::optional<int64_t> NumericStem(const std::filesystem::path& file);

/// Ground truth of camera poses from a TUM or KITTI file (format guessed from the content);
/// KITTI poses get `frame_times_ns` and must number one per frame.
Trajectory ReadGroundTruth(const std::filesystem::path& path,
                           const std::vector<int64_t>& frame_times_ns);

}  // namespace dspslam::io::internal
