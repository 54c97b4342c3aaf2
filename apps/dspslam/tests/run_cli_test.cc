// `dspslam run` end to end as a user meets it (issue 18, issue 21): exit codes, results that
// appear whole or not at all, and a clean stop on SIGINT / SIGTERM.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "testing/test_support.h"

namespace dspslam {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

std::string Quote(const std::string& s) { return "'" + s + "'"; }

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

int Lines(const fs::path& path) {
  std::ifstream in(path);
  int n = 0;
  for (std::string line; std::getline(in, line);) n += !line.empty() && line[0] != '#';
  return n;
}

// The tiny preset, 2 s at 25 Hz (50 frames), made once for the file (the folder lives until
// the program exits).
const fs::path& Sequence() {
  static const testing::TempDir dir;
  static const fs::path seq = [] {
    const fs::path path = dir / "seq";
    const std::string command = Quote(DSPSLAM_CLI_PATH) + " sim --preset tiny --seed 7 --out " +
                                Quote(path.string()) + " --quiet >/dev/null";
    EXPECT_EQ(std::system(command.c_str()), 0) << command;
    return path;
  }();
  return seq;
}

class RunCli : public ::testing::Test {
 protected:
  // Runs `dspslam ARGS` (with `prefix`, e.g. a `timeout` that signals it); the exit code as a
  // shell reports it (128 + signal when killed).
  int Run(const std::string& args, const std::string& prefix = "") {
    const std::string command = prefix + Quote(DSPSLAM_CLI_PATH) + " " + args + " >" +
                                Quote((dir_ / "out.txt").string()) + " 2>" +
                                Quote((dir_ / "err.txt").string());
    const int status = std::system(command.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }
  std::string Err() const { return ReadText(dir_ / "err.txt"); }

  testing::TempDir dir_;
};

TEST_F(RunCli, UsageAndOutputFolderErrorsExit2BeforeTheRun) {
  EXPECT_EQ(Run("run --no-such-flag"), 2);
  EXPECT_EQ(Run("run --sequence " + Quote(Sequence().string())), 2);  // no --out
  EXPECT_THAT(Err(), HasSubstr("--out"));
  std::ofstream(dir_ / "a_file") << "x";
  EXPECT_EQ(Run("run --sequence " + Quote(Sequence().string()) + " --out " +
                Quote((dir_ / "a_file").string())),
            2);
  EXPECT_THAT(Err(), HasSubstr("is a file"));
  EXPECT_EQ(Lines(dir_ / "out.txt"), 0);  // refused before tracking anything
}

// Values out of range or out of place: exit 2 with the flag and what was expected, before any
// work (issue 21's list).
TEST_F(RunCli, OutOfRangeValuesAreRefusedWithTheFlagAndTheRange) {
  const std::string seq =
      " --sequence " + Quote(Sequence().string()) + " --out " + Quote((dir_ / "o").string());
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"run" + seq + " --max-frames -5", "--max-frames: must be > 0, got -5"},
      {"run" + seq + " --max-frames 0", "--max-frames: must be > 0, got 0"},
      {"run" + seq + " --speed 0", "--speed: must be > 0"},
      {"run" + seq + " --camera -1", "--camera: Value -1 not in range 0 to 3"},
      {"run" + seq + " --camera 2", "--camera: selects a KITTI camera"},
      {"run" + seq + " --workers -1", "--workers"},
      {"sim --preset tiny --duration -1 --out " + Quote((dir_ / "s").string()), "--duration"},
      {"sim --preset tiny --threads -3 --out " + Quote((dir_ / "s").string()), "--threads"},
      {"train-decoder --family car --width 0 --out " + Quote((dir_ / "d.dsdf").string()),
       "--width: must be > 0, got 0"},
      {"train-decoder --family car --lr-code -1 --out " + Quote((dir_ / "d.dsdf").string()),
       "--lr-code: must be > 0"},
  };
  for (const auto& [args, message] : cases) {
    EXPECT_EQ(Run(args), 2) << args;
    EXPECT_THAT(Err(), HasSubstr(message)) << args;
  }
  EXPECT_FALSE(fs::exists(dir_ / "o"));
  EXPECT_FALSE(fs::exists(dir_ / "s"));

  // A sequence whose camera timestamps list is empty: refused, not "0 of 0 frames tracked".
  const fs::path empty = dir_ / "empty";
  fs::copy(Sequence(), empty, fs::copy_options::recursive);
  std::ofstream(empty / "camera0" / "timestamps.txt") << "# camera0 frames: t_ns filename\n";
  EXPECT_EQ(
      Run("run --sequence " + Quote(empty.string()) + " --out " + Quote((dir_ / "o").string())), 2);
  EXPECT_THAT(Err(), HasSubstr("has no camera frames"));
}

TEST_F(RunCli, KittiTrajectoryHasALinePerInputFrameAndANewRunLeavesNoOldFile) {
  const fs::path out = dir_ / "run";
  fs::create_directories(out);
  std::ofstream(out / "objects.json") << "{}";  // from an earlier run with --objects
  ASSERT_EQ(Run("run --sequence " + Quote(Sequence().string()) + " --out " + Quote(out.string()) +
                " --quiet"),
            0)
      << Err();
  const nlohmann::json stats = nlohmann::json::parse(ReadText(out / "stats.json"));
  EXPECT_TRUE(stats["complete"].get<bool>());
  const int fed = stats["frames"]["fed"].get<int>();
  EXPECT_EQ(Lines(out / "trajectory.kitti"), fed);
  EXPECT_EQ(Lines(out / "trajectory.tum"), stats["frames"]["tracked"].get<int>());
  EXPECT_FALSE(fs::exists(out / "objects.json"));
  EXPECT_FALSE(fs::exists(dir_ / "run.partial"));
}

// A detector's class that the settings do not know is reported with its count, not dropped
// without a word.
TEST_F(RunCli, DetectionsOfUnknownClassesAreCountedAndReported) {
  const fs::path dets = dir_ / "dets";
  fs::create_directories(dets);
  int renamed = 0;
  for (const auto& entry : fs::directory_iterator(Sequence() / "detections" / "3d")) {
    std::string text = ReadText(entry.path());
    for (std::size_t at = 0; (at = text.find("\"class\":\"car\"", at)) != std::string::npos;) {
      text.replace(at, 13, "\"class\":\"van\"");
      ++renamed;
    }
    std::ofstream(dets / entry.path().filename()) << text;
  }
  ASSERT_GT(renamed, 0);
  const fs::path out = dir_ / "run";
  ASSERT_EQ(Run("run --sequence " + Quote(Sequence().string()) + " --out " + Quote(out.string()) +
                " --quiet --objects --detections-3d " + Quote(dets.string())),
            0)
      << Err();
  EXPECT_THAT(Err(), HasSubstr("detections of class 'van' ignored: not a class of the settings"));
  const nlohmann::json stats = nlohmann::json::parse(ReadText(out / "stats.json"));
  EXPECT_EQ(stats["unknown_detection_classes"]["van"].get<int>(), renamed);
}

// `dspslam detect` then `dspslam eval detections` against the simulator's true boxes: the KITTI
// labels read back to the same scores as the JSON, the simulated detector (noise, misses) is
// scored near its settings, and the classical detector finds the cars (issue 17).
TEST_F(RunCli, DetectWritesLabelsThatEvalDetectionsScores) {
  const fs::path det = dir_ / "det";
  ASSERT_EQ(Run("detect --sequence " + Quote(Sequence().string()) + " --out " +
                Quote(det.string()) + " --quiet"),
            0)
      << Err();
  const int scans = Lines(Sequence() / "lidar" / "timestamps.txt");
  int json_files = 0, label_files = 0;
  for (const auto& e : fs::directory_iterator(det / "3d")) json_files += e.is_regular_file();
  for (const auto& e : fs::directory_iterator(det / "label_2")) label_files += e.is_regular_file();
  EXPECT_EQ(json_files, scans);
  EXPECT_EQ(label_files, scans);
  const fs::path truth = Sequence() / "groundtruth" / "boxes_3d";
  const auto score = [&](const fs::path& est, const std::string& extra) {
    const fs::path json = dir_ / "eval.json";
    EXPECT_EQ(Run("eval detections --gt " + Quote(truth.string()) + " --est " +
                  Quote(est.string()) + " --json " + Quote(json.string()) + extra),
              0)
        << Err();
    return nlohmann::json::parse(ReadText(json))["classes"];
  };
  const nlohmann::json classical = score(det / "3d", "");
  EXPECT_GE(classical["car"]["bev_0.50"]["recall"].get<double>(), 0.8);
  EXPECT_GE(classical["car"]["bev_0.50"]["ap"].get<double>(), 0.7);
  // The camera-frame labels, read with the sequence's calibration, score like the JSON but for
  // the boxes the camera does not see (left out of KITTI labels): no more true positives.
  const nlohmann::json labels = score(det / "label_2", " --sequence " + Quote(Sequence().string()));
  EXPECT_LE(labels["car"]["bev_0.50"]["tp"].get<int>(),
            classical["car"]["bev_0.50"]["tp"].get<int>());
  EXPECT_GT(labels["car"]["bev_0.50"]["tp"].get<int>(), 0);
  const nlohmann::json simulated = score(Sequence() / "detections" / "3d", "");
  EXPECT_GE(simulated["car"]["bev_0.50"]["recall"].get<double>(), 0.85);
  EXPECT_GE(simulated["car"]["bev_0.50"]["precision"].get<double>(), 0.9);
  EXPECT_LT(simulated["car"]["yaw"]["axis_error_median_deg"].get<double>(), 5.0);
  EXPECT_EQ(Run("eval detections --gt " + Quote(truth.string()) + " --est " +
                Quote((dir_ / "nothing").string())),
            2);
  EXPECT_THAT(Err(), HasSubstr("not a folder"));
}

// SIGINT and SIGTERM stop the feeding; what was fed is written, marked incomplete. kill -9
// mid-run leaves the previous result as it was.
TEST_F(RunCli, SignalsStopCleanlyAndKillLeavesThePreviousResult) {
  const fs::path out = dir_ / "run";
  const std::string run = "run --sequence " + Quote(Sequence().string()) + " --out " +
                          Quote(out.string()) + " --quiet --mode realtime --speed 0.25";
  // Realtime at a quarter speed: the 2 s sequence takes 8 s, the signal comes after 4.
  EXPECT_EQ(Run(run, "timeout --preserve-status -s INT 4 "), 130) << Err();
  EXPECT_THAT(Err(), HasSubstr("interrupted by SIGINT"));
  nlohmann::json stats = nlohmann::json::parse(ReadText(out / "stats.json"));
  EXPECT_FALSE(stats["complete"].get<bool>());
  const int fed = stats["frames"]["fed"].get<int>();
  EXPECT_GT(fed, 0);
  EXPECT_LT(fed, 50);
  EXPECT_EQ(Lines(out / "trajectory.kitti"), fed);

  EXPECT_EQ(Run(run, "timeout --preserve-status -s TERM 4 "), 143) << Err();
  const std::string previous = ReadText(out / "stats.json");
  EXPECT_FALSE(nlohmann::json::parse(previous)["complete"].get<bool>());

  EXPECT_EQ(Run(run, "timeout -s KILL 3 "), 137);
  EXPECT_EQ(ReadText(out / "stats.json"), previous);  // the previous result, untouched
  EXPECT_TRUE(fs::exists(dir_ / "run.partial"));      // the killed run's, removed next time
  ASSERT_EQ(Run("run --sequence " + Quote(Sequence().string()) + " --out " + Quote(out.string()) +
                " --quiet"),
            0);
  EXPECT_FALSE(fs::exists(dir_ / "run.partial"));
}

}  // namespace
}  // namespace dspslam
