// dspslam: the command-line front end of DSP-SLAM++. Errors in user input end with a message
// naming the file / option and exit code 2; other failures exit with 1.
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>

#include <iostream>

#include "commands.h"
#include "core/allocator.h"
#include "core/error.h"
#include "core/logging.h"

int main(int argc, char** argv) {
  dspslam::core::KeepFreedMemoryForReuse();
  CLI::App app{
      "DSP-SLAM++: object-aware SLAM for a monocular pinhole or fisheye camera with LiDAR.\n"
      "Metric trajectory, sparse map and a map of objects with meshes from learned SDF priors."};
  app.require_subcommand(1);
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error or off")
      ->capture_default_str();
  app.set_version_flag("--version", "dspslam 0.1.0");
  app.parse_complete_callback([&] { dspslam::core::SetupLogging(log_level); });

  dspslam::cli::AddRunCommand(app);
  dspslam::cli::AddDetectCommand(app);
  dspslam::cli::AddEvalCommands(app);
  dspslam::cli::AddSimCommand(app);
  dspslam::cli::AddShapeCommands(app);
  dspslam::cli::AddTrainDecoderCommand(app);
  dspslam::cli::AddTrainVocabularyCommand(app);
  dspslam::cli::AddSweepCommand(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // CLI11 prints the help, the version or the error; every usage error is exit code 2 (its
    // own codes, 101-120, are not what a shell script or the README expect).
    return app.exit(e) == 0 ? 0 : 2;
  } catch (const dspslam::cli::Interrupted& e) {
    std::cerr << e.what() << "\n";
    return e.exit_code;
  } catch (const dspslam::core::InputError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
