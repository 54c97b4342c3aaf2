#include "loop/global_ba.h"

#include <stdexcept>
#include <string>

#include "core/timing.h"

namespace dspslam::loop {

void GlobalBaOptions::Check() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("GlobalBaOptions." + what);
  };
  if (iterations < 1) fail("iterations must be >= 1");
  if (refine_iterations < 0) fail("refine_iterations must be >= 0");
  if (solver_threads < 1) fail("solver_threads must be >= 1");
  if (nice < 0 || nice > 19) fail("nice must be in [0, 19]");
}

namespace {

core::WorkerPoolOptions WorkerOptions(const GlobalBaOptions& options) {
  options.Check();
  // Requests come one per closed loop, seconds apart; queued stale ones are skipped.
  core::WorkerPoolOptions o = core::WorkerPoolOptions::OneThread(8, "global BA");
  o.nice = options.nice;
  return o;
}

}  // namespace

GlobalBundleAdjuster::GlobalBundleAdjuster(std::shared_ptr<const camera::CameraModel> camera,
                                           const GlobalBaOptions& options, double scale_factor,
                                           const map::Map* map)
    : camera_(std::move(camera)),
      options_(options),
      scale_factor_(scale_factor),
      map_(map),
      worker_(WorkerOptions(options), [this](Job job) {
        // A request overtaken while it waited is not worth starting.
        if (job.generation != generation_) return;
        GlobalBaResult r = Run(job.segment, job.generation);
        if (on_result_) on_result_(std::move(r));
      }) {
  if (!camera_) throw std::invalid_argument("GlobalBundleAdjuster: no camera");
  if (map_ == nullptr) throw std::invalid_argument("GlobalBundleAdjuster: no map");
}

GlobalBundleAdjuster::~GlobalBundleAdjuster() { Stop(); }

void GlobalBundleAdjuster::Start() { worker_.Start(); }

void GlobalBundleAdjuster::Stop() { worker_.Stop(); }

void GlobalBundleAdjuster::Request(int segment) {
  const uint64_t generation = ++generation_;  // aborts the running one at its next iteration
  // Queued requests older than this one are skipped when their turn comes (the worker checks
  // the generation), so the queue only ever holds a few.
  worker_.Push({segment, generation});
}

GlobalBaResult GlobalBundleAdjuster::Run(int segment, uint64_t generation) const {
  const core::Timer timer;
  GlobalBaResult r;
  r.generation = generation;
  GlobalBaStats& s = r.stats;
  s.segment = segment;
  const map::Window window = map_->SegmentWindow(segment);
  optim::BaProblem problem = optim::ProblemFromWindow(window, scale_factor_);
  s.keyframes = static_cast<int>(problem.keyframes.size());
  s.points = static_cast<int>(problem.points.size());
  s.observations = static_cast<int>(problem.observations.size());
  if (s.keyframes < 2 || s.points == 0) return r;
  optim::BaOptions ba;
  ba.iterations = options_.iterations;
  ba.refine_iterations = options_.refine_iterations;
  ba.num_threads = options_.solver_threads;
  ba.gauge_fix_first = true;  // the segment's oldest keyframe: what the pose graph moved least
  const optim::BaResult solved = optim::SolveBundleAdjustment(
      *camera_, &problem, ba, [this, generation] { return generation_ == generation; });
  s.aborted = solved.aborted;
  s.converged = solved.converged;
  s.outliers = solved.num_outliers;
  s.initial_cost = solved.initial_cost;
  s.final_cost = solved.final_cost;
  if (!s.aborted) r.solution = optim::SolutionOf(problem);
  s.ms = timer.ElapsedMs();
  return r;
}

}  // namespace dspslam::loop
