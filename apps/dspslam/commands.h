#pragma once
// Each subcommand family registers itself on the root app; main() wires them up.
#include <CLI/CLI.hpp>

#include <stdexcept>
#include <string>

namespace dspslam::cli {

/// A command stopped by a signal after writing what it had: main() prints the message and exits
/// with `exit_code` (128 + the signal, as a shell reports it).
struct Interrupted : std::runtime_error {
  Interrupted(const std::string& what, int code) : std::runtime_error(what), exit_code(code) {}
  int exit_code;
};

/// `dspslam eval traj ...` (and later `eval objects`).
void AddEvalCommands(CLI::App& app);
/// `dspslam eval loops ...` (cmd_eval_loops.cc), registered by AddEvalCommands.
void AddEvalLoopsCommand(CLI::App* eval);

/// `dspslam eval detections --gt DIR --est DIR` (cmd_detect.cc), registered by AddEvalCommands.
void AddEvalDetectionsCommand(CLI::App* eval);
/// `dspslam detect --sequence DIR | --kitti-raw DIR ... --out DIR`: the 3D detector alone.
void AddDetectCommand(CLI::App& app);

/// `dspslam run --sequence DIR | --kitti-raw DIR | --kitti-odometry DIR --out DIR`: SLAM.
void AddRunCommand(CLI::App& app);

/// `dspslam sim --preset NAME [--seed N] --out DIR`: synthetic sequences with ground truth.
void AddSimCommand(CLI::App& app);

/// `dspslam train-decoder --family NAME | --meshes DIR --out FILE`: class decoders.
void AddTrainDecoderCommand(CLI::App& app);

/// `dspslam train-vocabulary --images DIR|FILE... --out FILE`: place recognition vocabulary.
void AddTrainVocabularyCommand(CLI::App& app);

/// `dspslam sweep SPEC --out DIR ...`, `sweep report DIR`, `sweep cell DIR --index I`.
void AddSweepCommand(CLI::App& app);

/// `dspslam shape fit|eval ...`: evaluate class decoders (cmd_shape.cc).
void AddShapeCommands(CLI::App& app);

}  // namespace dspslam::cli
