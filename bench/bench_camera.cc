// Camera module benchmarks: Kannala-Brandt projection per point, and fisheye instance-mask
// rectification by the paper's contour method against pixel-by-pixel remapping (paper,
// "Sensor Modality and Versatility": the contour method should be far cheaper).
//
// Run: ./build/bench/bench_camera [--cv_threads=N] [google benchmark flags]
// After the table it prints the contour / remap speed ratios measured in the same run.
// OpenCV runs single-threaded unless --cv_threads is given (cv::remap parallelises; the object
// front end has one core of the two-core budget).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <memory>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "camera/kannala_brandt.h"
#include "camera/mask_rectification.h"
#include "camera/virtual_pinhole.h"

namespace {

using dspslam::camera::CameraModel;
using dspslam::camera::CameraOptions;
using dspslam::camera::CameraType;
using dspslam::camera::KannalaBrandt8;
using dspslam::camera::MaskRemapper;
using dspslam::camera::VirtualPinhole;
using dspslam::geometry::Mat23;
using dspslam::geometry::Vec2;
using dspslam::geometry::Vec3;

constexpr int kPoints = 4096;

std::shared_ptr<const CameraModel> Fisheye() {
  static const std::shared_ptr<const CameraModel> camera = [] {
    CameraOptions o;
    o.type = CameraType::kKannalaBrandt8;
    o.width = 1280;
    o.height = 960;
    o.fx = 380.0;
    o.fy = 379.2;
    o.cx = 642.3;
    o.cy = 478.9;
    o.distortion = {0.05, -0.01, 0.002, -0.0003, 0};
    return dspslam::camera::MakeCamera(o);
  }();
  return camera;
}

const VirtualPinhole& Virtual() {
  static const VirtualPinhole vp = VirtualPinhole::ForFieldOfView(Fisheye(), 120, 1280, 960);
  return vp;
}

std::vector<Vec3> RandomPoints() {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> theta(0, 95 * std::numbers::pi / 180),
      phi(-std::numbers::pi, std::numbers::pi), depth(1, 50);
  std::vector<Vec3> points;
  for (int i = 0; i < kPoints; ++i) {
    const double t = theta(rng), f = phi(rng);
    points.push_back(depth(rng) *
                     Vec3(std::sin(t) * std::cos(f), std::sin(t) * std::sin(f), std::cos(t)));
  }
  return points;
}

std::vector<Vec2> RandomPixels() {
  std::vector<Vec2> pixels;
  for (const Vec3& p : RandomPoints()) pixels.push_back(*Fisheye()->Project(p));
  return pixels;
}

void BM_KB8_Project(benchmark::State& state) {
  const auto points = RandomPoints();
  const CameraModel& camera = *Fisheye();
  for (auto _ : state) {
    for (const Vec3& p : points) benchmark::DoNotOptimize(camera.Project(p));
  }
  state.SetItemsProcessed(state.iterations() * kPoints);
}
BENCHMARK(BM_KB8_Project);

void BM_KB8_ProjectWithJacobian(benchmark::State& state) {
  const auto points = RandomPoints();
  const CameraModel& camera = *Fisheye();
  Mat23 J;
  for (auto _ : state) {
    for (const Vec3& p : points) {
      benchmark::DoNotOptimize(camera.Project(p, &J));
      benchmark::DoNotOptimize(J);
    }
  }
  state.SetItemsProcessed(state.iterations() * kPoints);
}
BENCHMARK(BM_KB8_ProjectWithJacobian);

void BM_KB8_Unproject(benchmark::State& state) {
  const auto pixels = RandomPixels();
  const CameraModel& camera = *Fisheye();
  for (auto _ : state) {
    for (const Vec2& uv : pixels) benchmark::DoNotOptimize(camera.Unproject(uv));
  }
  state.SetItemsProcessed(state.iterations() * kPoints);
}
BENCHMARK(BM_KB8_Unproject);

// The tracker's step 2 (DESIGN §2): one raw keypoint into the virtual pinhole.
void BM_RectifyKeypoint(benchmark::State& state) {
  const auto pixels = RandomPixels();
  const VirtualPinhole& vp = Virtual();
  for (auto _ : state) {
    for (const Vec2& uv : pixels) benchmark::DoNotOptimize(vp.RectifyPoint(uv));
  }
  state.SetItemsProcessed(state.iterations() * kPoints);
}
BENCHMARK(BM_RectifyKeypoint);

// Ten instance masks of one 1280x960 fisheye frame, each a full-size CV_8U image as a
// segmentation network gives them: near and far cars, a bus, pedestrians, a cyclist.
struct Frame {
  std::vector<cv::Mat> masks;
  std::vector<cv::Rect> boxes;  // the detection boxes (bounding boxes of the masks)
};

const Frame& MaskFrame() {
  static const Frame frame = [] {
    Frame f;
    auto add = [&](auto draw) {
      cv::Mat m = cv::Mat::zeros(960, 1280, CV_8UC1);
      draw(m);
      f.masks.push_back(m);
      f.boxes.push_back(cv::boundingRect(m));
    };
    auto car = [&](cv::Point c, int w, int h) {
      add([=](cv::Mat& m) {
        cv::ellipse(m, c + cv::Point(0, -h / 4), cv::Size(w / 3, h / 4), 0, 180, 360, 255,
                    cv::FILLED);
        cv::rectangle(m, cv::Rect(c.x - w / 2, c.y - h / 4, w, h / 2), 255, cv::FILLED);
        cv::circle(m, c + cv::Point(-w / 3, h / 4), h / 5, 255, cv::FILLED);
        cv::circle(m, c + cv::Point(w / 3, h / 4), h / 5, 255, cv::FILLED);
      });
    };
    car({640, 560}, 360, 200);  // the car ahead, close
    car({330, 520}, 220, 120);
    car({960, 510}, 200, 110);
    car({150, 470}, 90, 50);  // far off to the side (fisheye periphery)
    car({760, 480}, 70, 40);  // far ahead
    add([](cv::Mat& m) {
      cv::rectangle(m, cv::Rect(1000, 300, 250, 220), 255, cv::FILLED);
    });                   // bus
    add([](cv::Mat& m) {  // pedestrian
      cv::ellipse(m, cv::Point(500, 430), cv::Size(14, 45), 0, 0, 360, 255, cv::FILLED);
      cv::circle(m, cv::Point(500, 378), 9, 255, cv::FILLED);
    });
    add([](cv::Mat& m) {
      cv::ellipse(m, cv::Point(860, 420), cv::Size(10, 32), 0, 0, 360, 255, cv::FILLED);
    });
    add([](cv::Mat& m) {
      cv::ellipse(m, cv::Point(230, 380), cv::Size(12, 38), 0, 0, 360, 255, cv::FILLED);
    });
    add([](cv::Mat& m) {  // cyclist, with the hole between the wheels
      cv::circle(m, cv::Point(420, 640), 40, 255, cv::FILLED);
      cv::circle(m, cv::Point(420, 640), 28, 0, cv::FILLED);
      cv::rectangle(m, cv::Rect(405, 560, 30, 60), 255, cv::FILLED);
    });
    return f;
  }();
  return frame;
}

void SetMaskCounters(benchmark::State& state) {
  state.counters["masks"] = static_cast<double>(MaskFrame().masks.size());
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(MaskFrame().masks.size()));
}

// The one-call API: finds the mask's bounding box itself, returns a new output image.
void BM_MaskContour(benchmark::State& state) {
  const Frame& frame = MaskFrame();
  for (auto _ : state) {
    for (const cv::Mat& m : frame.masks) {
      benchmark::DoNotOptimize(dspslam::camera::RectifyMaskByContour(m, Virtual()).data);
    }
  }
  SetMaskCounters(state);
}
BENCHMARK(BM_MaskContour)->Unit(benchmark::kMillisecond);

// With the detector's box as the search region and one reused output buffer.
void BM_MaskContourInBox(benchmark::State& state) {
  const Frame& frame = MaskFrame();
  cv::Mat out;
  for (auto _ : state) {
    for (std::size_t i = 0; i < frame.masks.size(); ++i) {
      dspslam::camera::RectifyMaskByContour(frame.masks[i], frame.boxes[i], Virtual(), &out);
      benchmark::DoNotOptimize(out.data);
    }
  }
  SetMaskCounters(state);
}
BENCHMARK(BM_MaskContourInBox)->Unit(benchmark::kMillisecond);

// Map built once outside the timing, one reused output buffer (the fastest remap can be).
void BM_MaskRemapPrecomputed(benchmark::State& state) {
  const Frame& frame = MaskFrame();
  const MaskRemapper remapper(Virtual());  // built once, outside the timing
  cv::Mat out;
  for (auto _ : state) {
    for (const cv::Mat& m : frame.masks) {
      remapper.Rectify(m, &out);
      benchmark::DoNotOptimize(out.data);
    }
  }
  SetMaskCounters(state);
}
BENCHMARK(BM_MaskRemapPrecomputed)->Unit(benchmark::kMillisecond);

// The map rebuilt for every mask (one DistortPoint per virtual pixel).
void BM_MaskRemapNoPrecompute(benchmark::State& state) {
  const Frame& frame = MaskFrame();
  for (auto _ : state) {
    for (const cv::Mat& m : frame.masks) {
      benchmark::DoNotOptimize(dspslam::camera::RectifyMaskByRemap(m, Virtual()).data);
    }
  }
  SetMaskCounters(state);
}
BENCHMARK(BM_MaskRemapNoPrecompute)->Unit(benchmark::kMillisecond);

// Console output as usual, and remembers each benchmark's time per iteration (seconds): CPU
// time of the benchmark thread when OpenCV is single-threaded (the figure that stays stable
// while other jobs share the two cores), wall time when OpenCV may use more threads (CPU time
// would then miss the helper threads' work).
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  explicit RatioReporter(bool cpu_time) : cpu_time_(cpu_time) {}
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& run : runs) {
      if (run.error_occurred) continue;
      const bool median = run.run_type == Run::RT_Aggregate && run.aggregate_name == "median";
      if (run.run_type != Run::RT_Iteration && !median) continue;
      const double t = cpu_time_ ? run.GetAdjustedCPUTime() : run.GetAdjustedRealTime();
      seconds_[run.run_name.function_name] = t / benchmark::GetTimeUnitMultiplier(run.time_unit);
    }
  }
  const std::map<std::string, double>& seconds() const { return seconds_; }
  bool cpu_time() const { return cpu_time_; }

 private:
  bool cpu_time_;
  std::map<std::string, double> seconds_;
};

void PrintRatios(const std::map<std::string, double>& s, bool cpu_time) {
  const auto has = [&](const char* name) { return s.count(name) > 0; };
  std::printf("\nPer point (%s):\n", cpu_time ? "CPU time" : "wall time");
  for (const char* name :
       {"BM_KB8_Project", "BM_KB8_ProjectWithJacobian", "BM_KB8_Unproject", "BM_RectifyKeypoint"}) {
    if (has(name)) std::printf("  %-26s %7.1f ns\n", name, 1e9 * s.at(name) / kPoints);
  }
  const double masks = static_cast<double>(MaskFrame().masks.size());
  std::printf("Mask rectification, 1280x960 fisheye frame, %.0f instance masks (%s):\n", masks,
              cpu_time ? "CPU time" : "wall time");
  for (const char* name : {"BM_MaskContour", "BM_MaskContourInBox", "BM_MaskRemapPrecomputed",
                           "BM_MaskRemapNoPrecompute"}) {
    if (has(name)) {
      std::printf("  %-26s %9.3f ms per frame  %8.3f ms per mask\n", name, 1e3 * s.at(name),
                  1e3 * s.at(name) / masks);
    }
  }
  const auto ratio = [&](const char* slow, const char* fast) {
    if (has(slow) && has(fast)) {
      std::printf("  ratio %s / %s = %.1fx\n", slow, fast, s.at(slow) / s.at(fast));
    }
  };
  ratio("BM_MaskRemapPrecomputed", "BM_MaskContour");
  ratio("BM_MaskRemapNoPrecompute", "BM_MaskContour");
  ratio("BM_MaskRemapPrecomputed", "BM_MaskContourInBox");
  ratio("BM_MaskRemapNoPrecompute", "BM_MaskContourInBox");
  // Agreement of the two methods on this frame (shape consistency the paper claims).
  const MaskRemapper remapper(Virtual());
  double min_iou = 1;
  for (const cv::Mat& m : MaskFrame().masks) {
    const cv::Mat by_remap = remapper.Rectify(m);
    if (cv::countNonZero(by_remap) == 0) continue;
    min_iou = std::min(min_iou, dspslam::camera::MaskIoU(
                                    dspslam::camera::RectifyMaskByContour(m, Virtual()), by_remap));
  }
  std::printf("  min IoU contour vs remap over the frame's masks: %.4f\n", min_iou);
}

}  // namespace

int main(int argc, char** argv) {
  int cv_threads = 1;
  std::vector<char*> args;
  for (int i = 0; i < argc; ++i) {
    if (std::strncmp(argv[i], "--cv_threads=", 13) == 0) {
      cv_threads = std::atoi(argv[i] + 13);
    } else {
      args.push_back(argv[i]);
    }
  }
  cv::setNumThreads(cv_threads);
  int new_argc = static_cast<int>(args.size());
  benchmark::Initialize(&new_argc, args.data());
  if (benchmark::ReportUnrecognizedArguments(new_argc, args.data())) return 1;
  RatioReporter reporter(/*cpu_time=*/cv_threads == 1);
  benchmark::RunSpecifiedBenchmarks(&reporter);
  PrintRatios(reporter.seconds(), reporter.cpu_time());
  std::printf("  (OpenCV threads: %d)\n", cv_threads);
  benchmark::Shutdown();
  return 0;
}
