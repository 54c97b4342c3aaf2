#pragma once
// Each subcommand family registers itself on the root app; main() wires them up.
#include <CLI/CLI.hpp>

namespace dspslam::cli {

/// `dspslam eval traj ...` (and later `eval objects`).
void AddEvalCommands(CLI::App& app);

/// `dspslam train-decoder --family NAME | --meshes DIR --out FILE`: class decoders.
void AddTrainDecoderCommand(CLI::App& app);

}  // namespace dspslam::cli
