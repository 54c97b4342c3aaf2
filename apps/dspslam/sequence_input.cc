#include "sequence_input.h"

#include "core/error.h"

namespace dspslam::cli {

void SequenceInput::AddOptions(CLI::App* cmd, const std::string& title,
                               const std::string& description) {
  // The three readers are alternatives: one group in the help, one check in Open().
  CLI::Option_group* input = cmd->add_option_group(title, description);
  input->add_option("--sequence", sequence,
                    "generic sequence folder (dspslam sim writes one; docs/sequence_format.md)");
  input->add_option("--kitti-raw", kitti_raw,
                    "KITTI raw drive folder (image_0N, velodyne_points, the calib_*.txt beside "
                    "it or in it)");
  input->add_option("--kitti-odometry", kitti_odometry,
                    "KITTI odometry sequence folder (image_N, velodyne, calib.txt, times.txt)");
  cmd->add_option("--camera", camera,
                  "KITTI camera index 0-3, with --kitti-raw / --kitti-odometry (default: raw 2, "
                  "odometry 0)")
      ->check(CLI::Range(0, 3));
}

bool SequenceInput::given() const {
  return !sequence.empty() || !kitti_raw.empty() || !kitti_odometry.empty();
}

const std::string& SequenceInput::root() const {
  return !kitti_raw.empty() ? kitti_raw : !kitti_odometry.empty() ? kitti_odometry : sequence;
}

void SequenceInput::CheckOne(const std::string& command) const {
  if (!sequence.empty() + !kitti_raw.empty() + !kitti_odometry.empty() != 1) {
    core::ThrowInputError(command, "give exactly one of --sequence, --kitti-raw, --kitti-odometry");
  }
}

std::unique_ptr<io::Sequence> SequenceInput::Open(const std::string& command) const {
  CheckOne(command);
  io::SequenceOptions so;
  if (!kitti_raw.empty()) so.format = io::SequenceFormat::kKittiRaw;
  if (!kitti_odometry.empty()) so.format = io::SequenceFormat::kKittiOdometry;
  so.kitti_camera = camera;
  std::unique_ptr<io::Sequence> seq = io::OpenSequence(root(), so);
  if (camera >= 0 && seq->info().format == io::SequenceFormat::kGeneric) {
    core::ThrowInputError("--camera", "selects a KITTI camera; " + root() +
                                          " is a generic sequence, which has one camera");
  }
  return seq;
}

}  // namespace dspslam::cli
