// Asynchronous vs synchronous object reconstruction (paper Alg. 2; bench/README.md):
//   bench_reconstruction [--models DIR] [--tasks N] [--period-ms P] [--workers W]
//                        [--mesh-resolution R]
// N tasks (default 40; classes car, bus, motorcycle, pedestrian in turn; single view of a
// held-out family shape, 250 LiDAR points, 200 rays, box perturbed by 0.3 m / 10° / 10 %)
// arrive one every P ms (default 40: keyframe-ish arrival at 25 Hz) and go through
//   (a) the synchronous mode (SR): Submit() runs the task in the producer's thread;
//   (b) the pool with W workers (AR, default 2): Submit() queues it; the producer drains the
//       finished results after every submission, as the local mapper does (Alg. 2 line 8).
// Per mode: compute ms (optimisation + mesh), latency ms (Submit → result ready), the time the
// producer spends inside Submit() (what stalls local mapping) and the wall time from the first
// arrival to the last result; then the ratio of the maximum latencies.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <numbers>
#include <string>
#include <thread>
#include <vector>

#include "core/timing.h"
#include "objects/reconstruction_pool.h"
#include "shape/lidar_view.h"
#include "shape/sdf_samples.h"
#include "shape/shape_family.h"

#ifndef DSPSLAM_SOURCE_DIR
#define DSPSLAM_SOURCE_DIR "."
#endif

namespace {

using dspslam::core::Summarize;
using dspslam::core::Summary;
using dspslam::objects::ReconstructionPool;
using dspslam::objects::ReconstructionResult;
using dspslam::objects::ReconstructionTask;
namespace sh = dspslam::shape;
using Clock = std::chrono::steady_clock;

struct Args {
  std::filesystem::path models = std::filesystem::path(DSPSLAM_SOURCE_DIR) / "models";
  int tasks = 40;
  double period_ms = 40.0;
  int workers = 2;
  int mesh_resolution = 32;
};

// The single-view set-up of shape_fit.cc's FitSingleView, with the scene drawn per task.
ReconstructionTask MakeTask(const std::shared_ptr<const sh::SdfDecoder>& decoder,
                            const std::string& cls, int index, int mesh_resolution) {
  const double kPi = std::numbers::pi;
  const std::uint64_t seed = 1'000'000 + static_cast<std::uint64_t>(index);
  sh::DeterministicRng rng(sh::DeriveSeed(seed, 0x5f17));
  const sh::ShapeFamily& family = sh::FamilyByName(cls);
  const sh::ParametricShape truth = family.Build(family.Sample(seed));
  const sh::Vec3 dims = truth.BoxDimensions();
  const sh::Vec3 up(0.0, -1.0, 0.0), forward(0.0, 0.0, 1.0);
  const double depth = dims.norm() * rng.Uniform(1.6, 2.8);
  const double lateral = depth * rng.Uniform(-0.25, 0.25);
  const double yaw = rng.Uniform(0.0, 2.0 * kPi);
  const sh::Vec3 center(lateral, 1.65 - 0.5 * dims.z(), depth);
  sh::LidarViewOptions view;  // 250 points, 100 foreground + 100 background rays
  view.mask_stride = 2;
  view.seed = sh::DeriveSeed(seed, 0x11da7);
  const sh::SimulatedView sim =
      sh::SimulateView(truth, sh::BoxPoseFromYaw(center, yaw, up, forward), view);

  ReconstructionTask task;
  task.object_id = static_cast<std::uint64_t>(index);
  task.cls = cls;
  task.decoder = decoder;
  task.optimizer = sh::DefaultShapeOptimizerOptions(*decoder);
  task.problem.observations.push_back(sim.observation);
  task.problem.up_ref = up;
  const double theta = rng.Uniform(0.0, 2.0 * kPi);
  const sh::Vec3 dt = 0.3 * sh::Vec3(std::cos(theta), 0.0, std::sin(theta));
  const double dyaw = (rng.Uniform() < 0.5 ? -1.0 : 1.0) * 10.0 * kPi / 180.0;
  const double dscale = rng.Uniform() < 0.5 ? -0.1 : 0.1;
  task.box.T_ref_box = sh::BoxPoseFromYaw(center + dt, yaw + dyaw, up, forward);
  task.box.dimensions = dims * (1.0 + dscale);
  task.mesh_resolution = mesh_resolution;
  return task;
}

struct ModeReport {
  std::vector<double> compute_ms, latency_ms, submit_ms;
  std::vector<double> arrival_latency_ms;  ///< scheduled arrival → result ready
  double wall_ms = 0.0;
  int ok = 0;
};

ModeReport RunMode(const std::vector<ReconstructionTask>& tasks, int workers, double period_ms) {
  ModeReport report;
  std::vector<ReconstructionResult> results;
  std::map<std::uint64_t, double> lateness_ms;  // Submit() start − scheduled arrival, per task
  ReconstructionPool pool({.workers = workers});
  const Clock::time_point start = Clock::now();
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    // Arrival schedule: task i at start + i · period (at once when the producer is late, as a
    // mapper that was stalled by a synchronous reconstruction would be).
    const Clock::time_point arrival =
        start + std::chrono::duration_cast<Clock::duration>(
                    std::chrono::duration<double, std::milli>(period_ms * static_cast<double>(i)));
    std::this_thread::sleep_until(arrival);
    const Clock::time_point submit_start = Clock::now();
    lateness_ms[tasks[i].object_id] =
        std::chrono::duration<double, std::milli>(submit_start - arrival).count();
    pool.Submit(tasks[i]);
    report.submit_ms.push_back(
        std::chrono::duration<double, std::milli>(Clock::now() - submit_start).count());
    for (ReconstructionResult& r : pool.Drain()) results.push_back(std::move(r));
  }
  pool.Stop();
  for (ReconstructionResult& r : pool.Drain()) results.push_back(std::move(r));
  report.wall_ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  for (const ReconstructionResult& r : results) {
    report.compute_ms.push_back(r.compute_ms);
    report.latency_ms.push_back(r.latency_ms);
    report.arrival_latency_ms.push_back(lateness_ms.at(r.object_id) + r.latency_ms);
    report.ok += r.ok ? 1 : 0;
  }
  return report;
}

void Print(const char* name, const ModeReport& r) {
  const Summary c = Summarize(r.compute_ms), l = Summarize(r.latency_ms),
                a = Summarize(r.arrival_latency_ms), s = Summarize(r.submit_ms);
  std::printf("%s: %zu results (%d ok), wall %.0f ms\n", name, r.compute_ms.size(), r.ok,
              r.wall_ms);
  std::printf("  compute                  %7.1f ± %5.1f ms\n", c.mean, c.stddev);
  std::printf("  latency Submit → ready   %7.1f ± %5.1f ms  max %7.1f\n", l.mean, l.stddev, l.max);
  std::printf("  latency arrival → ready  %7.1f ± %5.1f ms  max %7.1f\n", a.mean, a.stddev, a.max);
  std::printf("  producer in Submit()     %7.2f ± %5.2f ms  max %7.2f\n", s.mean, s.stddev, s.max);
}

bool ParseArgs(int argc, char** argv, Args* args) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) return false;
    const char* v = argv[++i];
    if (a == "--models") {
      args->models = v;
    } else if (a == "--tasks") {
      args->tasks = std::atoi(v);
    } else if (a == "--period-ms") {
      args->period_ms = std::atof(v);
    } else if (a == "--workers") {
      args->workers = std::atoi(v);
    } else if (a == "--mesh-resolution") {
      args->mesh_resolution = std::atoi(v);
    } else {
      return false;
    }
  }
  return args->tasks > 0 && args->period_ms >= 0.0 && args->workers > 0 &&
         args->mesh_resolution >= 0;
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  if (!ParseArgs(argc, argv, &args)) {
    std::fprintf(stderr,
                 "usage: bench_reconstruction [--models DIR] [--tasks N] [--period-ms P] "
                 "[--workers W] [--mesh-resolution R]\n");
    return 2;
  }
  const std::vector<std::string> classes = {"car", "bus", "motorcycle", "pedestrian"};
  std::map<std::string, std::shared_ptr<const sh::SdfDecoder>> decoders;
  try {
    for (const std::string& c : classes) {
      decoders[c] =
          std::make_shared<const sh::SdfDecoder>(sh::SdfDecoder::Load(args.models / (c + ".dsdf")));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_reconstruction: %s\n", e.what());
    return 2;
  }
  std::vector<ReconstructionTask> tasks;
  for (int i = 0; i < args.tasks; ++i) {
    const std::string& c = classes[static_cast<std::size_t>(i) % classes.size()];
    tasks.push_back(MakeTask(decoders[c], c, i, args.mesh_resolution));
  }
  std::printf(
      "%d tasks (car/bus/motorcycle/pedestrian, single view, 250 points, 200 rays, "
      "mesh %d³), one every %.0f ms; %u hardware threads\n",
      args.tasks, args.mesh_resolution, args.period_ms, std::thread::hardware_concurrency());
  const ModeReport sync = RunMode(tasks, 0, args.period_ms);
  const ModeReport async = RunMode(tasks, args.workers, args.period_ms);
  Print("SR (synchronous)", sync);
  const std::string name = "AR (" + std::to_string(args.workers) + " workers)";
  Print(name.c_str(), async);
  // Submit → ready is what the pool reports (in SR it is the compute time); arrival → ready also
  // counts the time a task waited for a producer stalled by the previous synchronous task.
  std::printf("max latency AR / SR: Submit → ready %.2f, arrival → ready %.2f\n",
              Summarize(async.latency_ms).max / Summarize(sync.latency_ms).max,
              Summarize(async.arrival_latency_ms).max / Summarize(sync.arrival_latency_ms).max);
  return 0;
}
