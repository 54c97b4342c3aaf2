// The paper's efficiency table (REFERENCE §1 "Efficiency table"; bench/README.md
// "bench_objects"): synchronous (SR, reconstruction inline in the mapper) against asynchronous
// (AR, 2 workers) reconstruction, single-class (cars) and multi-class, in realtime mode at the
// camera rate, on a simulator sequence with its simulated 2D and 3D detections. A plain program:
//   bench_objects --sequence DIR [--models DIR] [--runs N]
// (DIR from `dspslam sim --preset stress`).
// After each run it prints the bars (AR max object latency / SR's, AR keyframe BA
// latency, AR map objects against SR's, AR FPS); with --runs N > 1 their range over the runs.
// Object latency is the paper's: the mapping thread's time on objects per keyframe
// (FrontEndStats::object_latency_ms). The result latency (keyframe hand-over → result in the
// map, per reconstruction) is printed beside it, with its AR/SR ratio of the maxima.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>

#include <spdlog/spdlog.h>

#include "core/allocator.h"
#include "core/timing.h"
#include "runner/run_sequence.h"

using namespace dspslam;

int main(int argc, char** argv) {
  dspslam::core::KeepFreedMemoryForReuse();  // as the dspslam binary does
  spdlog::set_level(spdlog::level::warn);    // the table only (runs log their preloading)
  std::map<std::string, std::string> a;
  for (int i = 1; i + 1 < argc; i += 2) a[argv[i]] = argv[i + 1];
  if (!a.count("--sequence")) {
    std::fprintf(stderr, "usage: bench_objects --sequence DIR [--models DIR] [--runs N]\n");
    return 2;
  }
  const std::filesystem::path root = a["--sequence"];
  const std::string models = a.count("--models") ? a["--models"] : DSPSLAM_SOURCE_DIR;
  const int runs = a.count("--runs") ? std::atoi(a["--runs"].c_str()) : 1;
  if (runs < 1) {
    std::fprintf(stderr, "bench_objects: --runs must be a whole number >= 1\n");
    return 2;
  }
  // Per run and class set ("cars", "multi-class"): the figures the bars compare.
  struct Bars {
    double ratio_max = 0, ratio_result_max = 0, ar_kf_frames = 0;
    bool objects_ok = false;
  };
  std::map<std::string, std::vector<Bars>> bars;
  for (int run = 0; run < runs; ++run) {
    std::map<std::string, double> sr_max, sr_result_max;
    std::map<std::string, size_t> sr_objects;
    std::printf("%-12s %-4s %-20s %-26s %-26s %-20s %-18s %7s %6s %7s %10s\n", "classes", "mode",
                "detection ms", "object latency ms (max)", "result latency ms (max)",
                "of it after task (max)", "KF BA latency fr", "objects", "FPS", "dropped", "BA ms");
    // The first row runs without the object layer: the mapper's own keyframe cost, the floor of
    // the keyframe BA latency.
    struct Config {
      const char* classes;
      int workers;  // -1: no objects
    };
    for (const Config c : {Config{"none", -1}, Config{"cars", 0}, Config{"cars", 2},
                           Config{"multi-class", 0}, Config{"multi-class", 2}}) {
      const bool multi = std::string(c.classes) == "multi-class";
      const int workers = c.workers;
      std::unique_ptr<io::Sequence> seq = io::OpenSequence(root);
      runner::RunOptions o;
      o.system.mode = system::RunMode::kRealtime;
      o.preload = true;  // images decoded before playback, as a camera driver delivers them
      if (workers >= 0) {
        o.system.objects = objects::ObjectsOptions{};
        o.system.objects->enabled = true;
        o.system.objects->decoder_dir = models;
        if (!multi) {
          std::erase_if(o.system.objects->classes,
                        [](const objects::ClassOptions& c) { return c.name != "car"; });
        }
        o.system.front_end.pool.workers = workers;
        o.system.front_end.require_mask = true;
        o.detections_dir = root / "detections" / "2d";
        o.detections_3d_dir = root / "detections" / "3d";
      }
      const runner::RunOutput out = runner::RunSequence(*seq, seq->info().settings, o);
      const objects::FrontEndStats& s = out.object_stats;
      const core::Summary det = core::Summarize(s.detection_ms);
      const core::Summary lat = core::Summarize(s.object_latency_ms);
      const core::Summary result = core::Summarize(s.result_latency_ms);
      const core::Summary task = core::Summarize(s.task_latency_ms);
      std::vector<double> frames, ba_ms;
      for (const mapping::MappingTimes& m : out.mapping) {
        frames.push_back(m.latency_frames);
        ba_ms.push_back(m.ba_ms);
      }
      const core::Summary kf = core::Summarize(frames);
      char d[64], l[64], r[64], t[64], k[64];
      std::snprintf(d, sizeof(d), "%.1f ± %.1f", det.mean, det.stddev);
      std::snprintf(l, sizeof(l), "%.1f ± %.1f (%.1f)", lat.mean, lat.stddev, lat.max);
      std::snprintf(r, sizeof(r), "%.1f ± %.1f (%.1f)", result.mean, result.stddev, result.max);
      std::snprintf(t, sizeof(t), "%.1f (%.1f)", task.mean, task.max);
      std::snprintf(k, sizeof(k), "%.2f ± %.2f", kf.mean, kf.stddev);
      const double fps = out.wall_s > 0 ? out.frames.size() / out.wall_s : 0.0;
      std::printf("%-12s %-4s %-20s %-26s %-26s %-20s %-18s %7zu %6.1f %7d %10.1f\n", c.classes,
                  workers < 0    ? "-"
                  : workers == 0 ? "SR"
                                 : "AR",
                  d, l, r, t, k, out.objects.size(), fps, out.stats.frames_dropped,
                  core::Summarize(ba_ms).mean);
      if (workers == 0) {
        sr_max[c.classes] = lat.max;
        sr_result_max[c.classes] = result.max;
        sr_objects[c.classes] = out.objects.size();
      } else if (workers > 0) {
        const auto ratio = [](double ar, double sr) { return sr > 0 ? ar / sr : 0.0; };
        bars[c.classes].push_back({ratio(lat.max, sr_max[c.classes]),
                                   ratio(result.max, sr_result_max[c.classes]), kf.mean,
                                   out.objects.size() >= sr_objects[c.classes]});
        const Bars& b = bars[c.classes].back();
        std::printf(
            "  bars %-11s AR/SR max object latency %.2f (<= 0.35)  AR KF BA latency %.2f "
            "(<= 1.3)  AR objects >= SR %s  AR FPS %.1f (>= 25); AR/SR max result latency "
            "%.2f\n",
            c.classes, b.ratio_max, b.ar_kf_frames, b.objects_ok ? "yes" : "no", fps,
            b.ratio_result_max);
      }
    }
  }
  if (runs > 1) {
    for (const auto& [classes, list] : bars) {
      double lo = 1e9, hi = 0, r_lo = 1e9, r_hi = 0, kf_lo = 1e9, kf_hi = 0, kf_sum = 0;
      for (const Bars& b : list) {
        lo = std::min(lo, b.ratio_max);
        hi = std::max(hi, b.ratio_max);
        r_lo = std::min(r_lo, b.ratio_result_max);
        r_hi = std::max(r_hi, b.ratio_result_max);
        kf_lo = std::min(kf_lo, b.ar_kf_frames);
        kf_hi = std::max(kf_hi, b.ar_kf_frames);
        kf_sum += b.ar_kf_frames;
      }
      std::printf(
          "over %d runs, %-11s AR/SR max object latency %.2f–%.2f, AR KF BA latency "
          "%.2f–%.2f (mean %.2f), AR/SR max result latency %.2f–%.2f\n",
          runs, classes.c_str(), lo, hi, kf_lo, kf_hi, kf_sum / list.size(), r_lo, r_hi);
    }
  }
  return 0;
}
