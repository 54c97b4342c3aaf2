// Backbone figures (bench/README.md "bench_tracking"): tracking time per frame (median, p95) in
// offline mode, frames dropped in realtime mode at 10 Hz and 25 Hz, and the depth association
// time per frame for both strategies, on simulator sequences (generated on the fly when no
// folder is given). A plain program: one run of a sequence is the measurement.
//
//   bench_tracking [--sequence DIR | --preset demo|fisheye] [--seed N] [--runs
//   offline,realtime,depth]
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

#include "core/timing.h"
#include "eval/trajectory_report.h"
#include "runner/run_sequence.h"
#include "sim/presets.h"
#include "sim/simulator.h"

namespace {

using namespace dspslam;

struct Args {
  std::string sequence, preset = "demo", runs = "offline,realtime,depth";
  uint64_t seed = 1;
};

std::vector<double> Stage(const runner::RunOutput& out, double tracking::StageTimes::*field) {
  std::vector<double> v;
  for (const system::FrameRecord& f : out.frames) v.push_back(f.track.times.*field);
  return v;
}

void Report(const char* name, const runner::RunOutput& out, const io::Sequence& seq) {
  const core::Summary total = core::Summarize(Stage(out, &tracking::StageTimes::total_ms));
  const core::Summary orb = core::Summarize(Stage(out, &tracking::StageTimes::orb_ms));
  const core::Summary depth = core::Summarize(Stage(out, &tracking::StageTimes::depth_ms));
  const core::Summary local = core::Summarize(Stage(out, &tracking::StageTimes::local_map_ms));
  std::printf(
      "%-22s frames %4d  tracked %4d  dropped %4d (%5.2f %%)  lost %d  segments %d  kf %d\n", name,
      out.frames_total, out.stats.frames_tracked, out.stats.frames_dropped,
      100.0 * out.stats.frames_dropped / std::max(1, out.frames_total), out.stats.frames_lost,
      out.stats.segments, out.stats.keyframes_inserted);
  std::printf(
      "%-22s tracking ms: total median %.1f p95 %.1f max %.1f | orb %.1f depth %.2f "
      "local map %.1f (medians) | %.1f frames/s wall\n",
      "", total.median, total.p95, total.max, orb.median, depth.median, local.median,
      out.wall_s > 0 ? out.frames.size() / out.wall_s : 0.0);
  if (seq.info().groundtruth && out.stats.frames_tracked >= 3) {
    const eval::TrajectoryReport r =
        eval::EvaluateTrajectory(*seq.info().groundtruth, runner::TrackedTrajectory(out));
    std::printf("%-22s ATE %.3f m = %.3f %% of %.1f m, rotation %.3f deg (SE3 alignment)\n", "",
                r.ate.translation_m.rmse, 100 * r.ate.translation_m.rmse / r.gt_length_m,
                r.gt_length_m, r.ate.rotation_deg.rmse);
  }
}

runner::RunOutput Run(io::Sequence& seq, system::RunMode mode, double speed,
                      lidar::DepthStrategy strategy) {
  runner::RunOptions o;
  o.system.mode = mode;
  o.realtime_speed = speed;
  o.system.tracking.depth.strategy = strategy;
  return runner::RunSequence(seq, seq.info().settings, o);
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--sequence")
      a.sequence = v;
    else if (k == "--preset")
      a.preset = v;
    else if (k == "--seed")
      a.seed = std::stoull(v);
    else if (k == "--runs")
      a.runs = v;
    else {
      std::fprintf(stderr, "unknown option %s\n", k.c_str());
      return 2;
    }
  }
  std::filesystem::path root = a.sequence;
  std::filesystem::path temp;
  if (root.empty()) {
    temp = std::filesystem::temp_directory_path() / ("bench_tracking_" + a.preset);
    std::filesystem::remove_all(temp);
    std::printf("generating preset %s (seed %llu) in %s ...\n", a.preset.c_str(),
                static_cast<unsigned long long>(a.seed), temp.c_str());
    sim::Simulator(sim::MakePreset(a.preset, a.seed)).Run(temp);
    root = temp;
  }
  std::unique_ptr<io::Sequence> seq = io::OpenSequence(root);
  const camera::CameraOptions& cam = seq->info().settings.camera;
  std::printf("sequence %s: %d frames %dx%d at %.0f Hz, %d scans, %u hardware threads\n",
              seq->info().name.c_str(), seq->info().num_frames(), cam.width, cam.height, cam.fps,
              seq->info().num_scans(), std::thread::hardware_concurrency());
  const double fps = cam.fps > 0 ? cam.fps : 10.0;
  const auto has = [&](const char* r) { return a.runs.find(r) != std::string::npos; };
  using lidar::DepthStrategy;
  if (has("offline")) {
    Report("offline", Run(*seq, system::RunMode::kOffline, 1.0, DepthStrategy::kRectifyKeypoints),
           *seq);
  }
  if (has("realtime")) {
    for (double hz : {10.0, 25.0}) {
      char name[64];
      std::snprintf(name, sizeof(name), "realtime %.0f Hz", hz);
      Report(name,
             Run(*seq, system::RunMode::kRealtime, hz / fps, DepthStrategy::kRectifyKeypoints),
             *seq);
    }
  }
  if (has("depth")) {
    const runner::RunOutput rect =
        Run(*seq, system::RunMode::kSync, 1.0, DepthStrategy::kRectifyKeypoints);
    const runner::RunOutput dist =
        Run(*seq, system::RunMode::kSync, 1.0, DepthStrategy::kDistortPoints);
    Report("sync, rectify keypoints", rect, *seq);
    Report("sync, distort points", dist, *seq);
    const double mr = core::Summarize(Stage(rect, &tracking::StageTimes::depth_ms)).median;
    const double md = core::Summarize(Stage(dist, &tracking::StageTimes::depth_ms)).median;
    std::printf(
        "depth association per frame (median, incl. deskew): rectify %.2f ms, distort "
        "%.2f ms, ratio distort/rectify %.2f\n",
        mr, md, md / mr);
  }
  if (!temp.empty()) std::filesystem::remove_all(temp);
  return 0;
}
