#pragma once
// The input options of every command that reads a sequence (run, detect, eval detections):
// exactly one of --sequence, --kitti-raw, --kitti-odometry, and the KITTI --camera.
#include <CLI/CLI.hpp>

#include <memory>
#include <string>

#include "io/sequence.h"

namespace dspslam::cli {

struct SequenceInput {
  std::string sequence, kitti_raw, kitti_odometry;
  int camera = -1;

  /// Adds the three readers as one option group (`title`, `description` in the help) and
  /// --camera to `cmd`.
  void AddOptions(CLI::App* cmd, const std::string& title, const std::string& description);
  /// Whether any of the three was given.
  bool given() const;
  /// The folder given.
  const std::string& root() const;
  /// Throws core::InputError naming `command` unless exactly one reader was given.
  void CheckOne(const std::string& command) const;
  /// Opens the sequence (CheckOne first). Throws core::InputError naming --camera when it is
  /// given for a generic sequence (it has one camera), and the reader's errors.
  std::unique_ptr<io::Sequence> Open(const std::string& command) const;
};

}  // namespace dspslam::cli
