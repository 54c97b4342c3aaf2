// Simulator figures (bench/README.md):
//   bench_sim speed [--preset demo] [--seed N] [--threads N] [--duration S] [--out DIR]
//       generates the preset and prints set-up time, generation time, camera frames per second
//       (LiDAR included) and CPU seconds per frame (user + system of the whole process).
//   bench_sim snapshot --preset P --frame K --out FILE.png [--scale S] [NAME=VALUE ...]
//       a picture for the docs: the camera frame, its instance mask over it, and the LiDAR scan
//       nearest in time projected into it (each point moved to the frame time with the ground
//       truth, coloured by range).
//   bench_sim orb DIR [--every K]
//       ORB features per frame of a sequence folder, two ways:
//         cv_orb   cv::ORB (2000 features, 8 levels, 1.2, FAST 20, Harris) — what it returns;
//         orbslam  ORB-SLAM's extractor logic without descriptors: 2000 features spread over
//                  8 levels (1.2), FAST 20 in 35-pixel cells with a retry at 7 in cells that
//                  find none, and per level at most its share of the 2000 (their quadtree
//                  keeps min(share, corners found)); also the uncapped FAST-20 corners at
//                  full resolution and the share of 35-pixel cells that have one.
//       prints the median, minimum and mean of each over the frames.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "io/sequence.h"
#include "sim/presets.h"
#include "sim/random.h"
#include "sim/simulator.h"

namespace {

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

struct LevelZero {
  int fast20 = 0;         ///< FAST-20 corners at full resolution (no cap, non-max suppressed)
  double coverage = 0.0;  ///< share of the 35-pixel cells with at least one of them
};

int OrbSlamCount(const cv::Mat& grey, LevelZero* l0) {
  const int n_features = 2000, levels = 8;
  const double scale = 1.2;
  const int cell = 35, edge = 19;
  const double f = 1.0 / scale;
  double per = n_features * (1 - f) / (1 - std::pow(f, levels));
  int total = 0, assigned = 0;
  cv::Mat level = grey;
  for (int l = 0; l < levels; ++l) {
    const int share = l + 1 < levels ? static_cast<int>(std::round(per)) : n_features - assigned;
    assigned += share;
    per *= f;
    if (l > 0) {
      const double s = std::pow(scale, l);
      cv::resize(grey, level,
                 cv::Size(static_cast<int>(std::round(grey.cols / s)),
                          static_cast<int>(std::round(grey.rows / s))),
                 0, 0, cv::INTER_LINEAR);
    }
    const int x0 = edge - 3, y0 = edge - 3, x1 = level.cols - edge + 3, y1 = level.rows - edge + 3;
    if (x1 - x0 < 16 || y1 - y0 < 16) continue;
    const int nx = std::max(1, (x1 - x0) / cell), ny = std::max(1, (y1 - y0) / cell);
    const int wc = static_cast<int>(std::ceil(static_cast<double>(x1 - x0) / nx));
    const int hc = static_cast<int>(std::ceil(static_cast<double>(y1 - y0) / ny));
    int found = 0;
    for (int i = 0; i < ny; ++i) {
      for (int j = 0; j < nx; ++j) {
        const int cx = x0 + j * wc, cy = y0 + i * hc;
        if (cx >= x1 - 6 || cy >= y1 - 6) continue;
        const cv::Rect r(cx, cy, std::min(wc + 6, x1 - cx), std::min(hc + 6, y1 - cy));
        std::vector<cv::KeyPoint> kp;
        cv::FAST(level(r), kp, 20, true);
        if (l == 0) {
          l0->fast20 += static_cast<int>(kp.size());
          if (!kp.empty()) l0->coverage += 1.0;
        }
        if (kp.empty()) cv::FAST(level(r), kp, 7, true);
        found += static_cast<int>(kp.size());
      }
    }
    if (l == 0) l0->coverage /= nx * ny;
    total += std::min(share, found);
  }
  return total;
}

struct Stats {
  double median = 0, min = 0, mean = 0;
};
Stats Summarise(std::vector<int> v) {
  Stats s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  s.median = v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
  s.min = v.front();
  double sum = 0;
  for (int x : v) sum += x;
  s.mean = sum / v.size();
  return s;
}

int Orb(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: bench_sim orb DIR [--every K]\n");
    return 2;
  }
  const std::filesystem::path dir = argv[2];
  int every = 1;
  for (int i = 3; i + 1 < argc; ++i)
    if (std::string(argv[i]) == "--every") every = std::max(1, std::atoi(argv[i + 1]));
  auto seq = dspslam::io::OpenGenericSequence(dir);
  const cv::Ptr<cv::ORB> orb =
      cv::ORB::create(2000, 1.2f, 8, 31, 0, 2, cv::ORB::HARRIS_SCORE, 31, 20);
  std::vector<int> cv_counts, slam_counts, fast20, coverage;
  for (int k = 0; k < seq->info().num_frames(); k += every) {
    const auto frame = seq->ReadFrame(k);
    cv::Mat grey;
    if (frame.image.channels() == 3)
      cv::cvtColor(frame.image, grey, cv::COLOR_BGR2GRAY);
    else
      grey = frame.image;
    std::vector<cv::KeyPoint> kp;
    orb->detect(grey, kp);
    cv_counts.push_back(static_cast<int>(kp.size()));
    LevelZero l0;
    slam_counts.push_back(OrbSlamCount(grey, &l0));
    fast20.push_back(l0.fast20);
    coverage.push_back(static_cast<int>(std::lround(100.0 * l0.coverage)));
  }
  const Stats a = Summarise(cv_counts), b = Summarise(slam_counts);
  std::printf("%s: %zu frames (every %d)\n", dir.string().c_str(), cv_counts.size(), every);
  std::printf("  cv_orb   median %.0f  min %.0f  mean %.0f\n", a.median, a.min, a.mean);
  std::printf("  orbslam  median %.0f  min %.0f  mean %.0f\n", b.median, b.min, b.mean);
  const Stats c = Summarise(fast20), d = Summarise(coverage);
  std::printf("  level-0 FAST-20 corners (uncapped)  median %.0f  min %.0f  mean %.0f\n", c.median,
              c.min, c.mean);
  std::printf("  level-0 35-px cells with a FAST-20 corner  median %.0f %%  min %.0f %%\n",
              d.median, d.min);
  return 0;
}

int Speed(int argc, char** argv) {
  std::string preset = "demo", out = "/tmp/bench_sim_out";
  uint64_t seed = 1;
  int threads = 0;
  double duration = -1;
  for (int i = 2; i + 1 < argc; i += 2) {
    const std::string a = argv[i], v = argv[i + 1];
    if (a == "--preset")
      preset = v;
    else if (a == "--seed")
      seed = std::strtoull(v.c_str(), nullptr, 10);
    else if (a == "--threads")
      threads = std::atoi(v.c_str());
    else if (a == "--duration")
      duration = std::atof(v.c_str());
    else if (a == "--out")
      out = v;
  }
  dspslam::sim::SimOptions o = dspslam::sim::MakePreset(preset, seed);
  o.threads = threads;
  o.output.overwrite = true;
  if (duration >= 0) o.duration_s = duration;
  const double cpu0 = CpuSeconds();
  const auto w0 = std::chrono::steady_clock::now();
  dspslam::sim::Simulator sim(o);
  const double cpu1 = CpuSeconds();
  const dspslam::sim::SimSummary s = sim.Run(out);
  const double cpu2 = CpuSeconds();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
  std::printf("preset %s seed %llu threads %d: %d frames %dx%d, %d scans, %d objects (%d seen)\n",
              preset.c_str(), static_cast<unsigned long long>(seed), sim.threads(), s.frames,
              o.camera.width, o.camera.height, s.scans, s.objects, s.objects_seen);
  std::printf("  set-up      %.2f s wall, %.2f s CPU\n", s.setup_s, cpu1 - cpu0);
  std::printf("  generation  %.2f s wall, %.2f s CPU: %.2f frames/s, %.1f ms CPU per frame\n",
              s.run_s, cpu2 - cpu1, s.frames_per_s, 1e3 * (cpu2 - cpu1) / std::max(1, s.frames));
  std::printf("  total       %.2f s wall (%.2f frames/s including set-up)\n", wall,
              s.frames / wall);
  std::printf("  objects within 30 m: %d, fewest LiDAR points (best scan) %d\n", s.objects_near,
              s.min_points_near);
  return 0;
}

/// Time of each part of the frame loop, single-threaded, CPU seconds.
int Parts(int argc, char** argv) {
  std::string preset = argc > 2 ? argv[2] : "demo";
  dspslam::sim::SimOptions o = dspslam::sim::MakePreset(preset, 1);
  o.threads = 1;
  o.duration_s = 2.0;
  int n = 10;
  for (int i = 3; i < argc; ++i) {  // NAME=VALUE overrides, frames=N
    const std::string kv = argv[i];
    const auto eq = kv.find('=');
    if (eq == std::string::npos) continue;
    if (kv.substr(0, eq) == "frames")
      n = std::max(1, std::atoi(kv.c_str() + eq + 1));
    else
      dspslam::sim::SetSimOption(&o, kv.substr(0, eq), kv.substr(eq + 1));
  }
  dspslam::sim::Simulator sim(o);
  double t_render = 0, t_png = 0, t_mask = 0, t_stats = 0, t_det = 0, t_scan = 0;
  for (int k = 0; k < n; ++k) {
    double c = CpuSeconds();
    dspslam::sim::RenderedFrame f = sim.RenderFrame(k * 4);
    t_render += CpuSeconds() - c;
    c = CpuSeconds();
    std::vector<uchar> buf;
    cv::imencode(".png", f.image, buf);
    t_png += CpuSeconds() - c;
    c = CpuSeconds();
    cv::imencode(".png", f.mask, buf);
    t_mask += CpuSeconds() - c;
    c = CpuSeconds();
    const auto ms = dspslam::sim::ComputeMaskStats(f.mask, static_cast<int>(sim.objects().size()));
    t_stats += CpuSeconds() - c;
    c = CpuSeconds();
    const auto d = dspslam::sim::Detect2D(f.mask, ms, sim.objects(), o.detector, k);
    t_det += CpuSeconds() - c;
  }
  for (int k = 0; k < n; ++k) {
    const double c = CpuSeconds();
    std::vector<uint16_t> labels;
    sim.SimulateScan(k, &labels);
    t_scan += CpuSeconds() - c;
  }
  std::printf(
      "per frame (ms CPU): render %.1f, image png %.1f, mask png %.1f, mask stats %.1f, detect2d "
      "%.1f; per scan: %.1f\n",
      1e3 * t_render / n, 1e3 * t_png / n, 1e3 * t_mask / n, 1e3 * t_stats / n, 1e3 * t_det / n,
      1e3 * t_scan / n);
  return 0;
}

cv::Vec3b IdColor(int id) {
  const uint64_t h = dspslam::sim::Mix64(static_cast<uint64_t>(id) * 0x9e3779b97f4a7c15ULL);
  return cv::Vec3b(static_cast<uchar>(60 + (h & 0xbf)), static_cast<uchar>(60 + ((h >> 8) & 0xbf)),
                   static_cast<uchar>(60 + ((h >> 16) & 0xbf)));
}

int Snapshot(int argc, char** argv) {
  std::string preset = "demo", out = "snapshot.png";
  int frame = 0;
  double scale = 1.0;
  std::vector<std::string> sets;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--preset" && i + 1 < argc)
      preset = argv[++i];
    else if (a == "--frame" && i + 1 < argc)
      frame = std::atoi(argv[++i]);
    else if (a == "--out" && i + 1 < argc)
      out = argv[++i];
    else if (a == "--scale" && i + 1 < argc)
      scale = std::atof(argv[++i]);
    else
      sets.push_back(a);
  }
  dspslam::sim::SimOptions o = dspslam::sim::MakePreset(preset, 1);
  for (const std::string& kv : sets) {
    const auto eq = kv.find('=');
    if (eq != std::string::npos)
      dspslam::sim::SetSimOption(&o, kv.substr(0, eq), kv.substr(eq + 1));
  }
  dspslam::sim::Simulator sim(o);
  const dspslam::sim::RenderedFrame f = sim.RenderFrame(frame);
  const double t = sim.frame_times()[frame];
  cv::Mat image = f.image.channels() == 3 ? f.image : cv::Mat();
  if (image.empty()) cv::cvtColor(f.image, image, cv::COLOR_GRAY2BGR);
  // Mask overlay.
  cv::Mat masked = image * 0.45;
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      const int id = f.mask.at<uint16_t>(y, x);
      if (id) masked.at<cv::Vec3b>(y, x) = 0.35 * image.at<cv::Vec3b>(y, x) + 0.65 * IdColor(id);
    }
  // LiDAR: the scan closest in time, every point moved to the frame time.
  cv::Mat lidar = image * 0.35;
  if (!sim.scan_times().empty()) {
    int best = 0;
    for (int s = 0; s < static_cast<int>(sim.scan_times().size()); ++s)
      if (std::abs(sim.scan_times()[s] - t) < std::abs(sim.scan_times()[best] - t)) best = s;
    std::vector<uint16_t> labels;
    const auto scan = sim.SimulateScan(best, &labels);
    const dspslam::geometry::SE3 T_cam_world = sim.CameraPose(t).Inverse();
    const double t_ref = sim.scan_times()[best];
    for (const auto& p : scan.points) {
      const auto pw = sim.LidarPose(t_ref + p.time_offset) * dspslam::geometry::Vec3(p.x, p.y, p.z);
      const auto pc = T_cam_world * pw;
      const auto uv = sim.camera()->Project(pc);
      if (!uv || !sim.camera()->InImage(*uv)) continue;
      const double r = std::min(1.0, pc.norm() / 40.0);
      cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(static_cast<int>(120 * r), 255, 255)), bgr;
      cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
      cv::circle(
          lidar,
          cv::Point(static_cast<int>(std::lround(uv->x())), static_cast<int>(std::lround(uv->y()))),
          1, cv::Scalar(bgr.at<cv::Vec3b>(0, 0)), cv::FILLED);
    }
  }
  cv::Mat small_a, small_b;
  const cv::Size half(image.cols / 2, image.rows / 2);
  cv::resize(masked, small_a, half, 0, 0, cv::INTER_AREA);
  cv::resize(lidar, small_b, half, 0, 0, cv::INTER_AREA);
  cv::Mat bottom;
  cv::hconcat(small_a, small_b, bottom);
  cv::Mat top = image(cv::Rect(0, 0, bottom.cols, image.rows));
  cv::Mat all;
  cv::vconcat(top, bottom, all);
  if (scale != 1.0) cv::resize(all, all, cv::Size(), scale, scale, cv::INTER_AREA);
  cv::imwrite(out, all, {cv::IMWRITE_PNG_COMPRESSION, 9});
  std::printf("wrote %s (%dx%d) from %s frame %d\n", out.c_str(), all.cols, all.rows,
              preset.c_str(), frame);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && std::string(argv[1]) == "snapshot") return Snapshot(argc, argv);
  if (argc >= 2 && std::string(argv[1]) == "parts") return Parts(argc, argv);
  if (argc >= 2 && std::string(argv[1]) == "orb") return Orb(argc, argv);
  if (argc >= 2 && std::string(argv[1]) == "speed") return Speed(argc, argv);
  std::fprintf(
      stderr,
      "usage: bench_sim speed [--preset P] [--seed N] [--threads N] [--duration S] [--out DIR]\n"
      "       bench_sim orb DIR [--every K]\n");
  return 2;
}
