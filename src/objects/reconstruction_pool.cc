#include "objects/reconstruction_pool.h"

#include <spdlog/spdlog.h>
#include <exception>
#include <stdexcept>
#include <string>
#include <utility>

#include "core/timing.h"
#include "shape/decoder_training.h"
#include "shape/shape_model.h"

namespace dspslam::objects {

namespace {

double MsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

int CountPoints(const shape::ShapeProblem& problem) {
  std::size_t n = 0;
  for (const shape::ShapeObservation& o : problem.observations) n += o.points.size();
  return static_cast<int>(n);
}

// RunReconstruction that never throws: a broken task becomes a failed result, so a worker
// thread cannot die (std::terminate) and every accepted task still yields one result, which
// keeps pending() and the mapper's bookkeeping of versions right.
ReconstructionResult RunGuarded(const ReconstructionTask& task) {
  try {
    return RunReconstruction(task);
  } catch (const std::exception& e) {
    spdlog::error("reconstruction of object {} ({}) v{} failed: {}", task.object_id, task.cls,
                  task.version, e.what());
    ReconstructionResult result;
    result.object_id = task.object_id;
    result.version = task.version;
    result.cls = task.cls;
    result.error = e.what();
    return result;
  }
}

// Checks before any member is built, so that bad options throw before a thread starts.
const ReconstructionPoolOptions& Checked(const ReconstructionPoolOptions& options) {
  options.Check();
  return options;
}

}  // namespace

void ReconstructionPoolOptions::Check() const {
  auto fail = [](const std::string& field, int value, const std::string& expected) {
    throw std::invalid_argument("ReconstructionPoolOptions." + field + ": got " +
                                std::to_string(value) + ", expected " + expected);
  };
  // The upper bound only catches nonsense (a negative number read as unsigned, a typo).
  if (workers < 0 || workers > 64) fail("workers", workers, "a value in [0, 64]");
  if (queue_capacity < 1) fail("queue_capacity", queue_capacity, "a value >= 1");
  if (result_capacity < 1) fail("result_capacity", result_capacity, "a value >= 1");
  if (worker_nice < 0 || worker_nice > 19) fail("worker_nice", worker_nice, "a value in [0, 19]");
}

// Alg. 2 line 16, ReconstructShape(T): pose + shape optimisation, then the mesh.
ReconstructionResult RunReconstruction(const ReconstructionTask& task) {
  if (!task.decoder) throw std::invalid_argument("ReconstructionTask: no decoder");
  if (task.mesh_resolution < 0) {
    throw std::invalid_argument("ReconstructionTask.mesh_resolution: got " +
                                std::to_string(task.mesh_resolution) + ", expected >= 0");
  }
  const shape::SdfDecoder& decoder = *task.decoder;
  ReconstructionResult result;
  result.object_id = task.object_id;
  result.version = task.version;
  result.cls = task.cls;
  result.views = static_cast<int>(task.problem.observations.size());
  result.pose_only = task.previous_T_obj_ref.has_value();
  const core::Timer timer;
  const int points = CountPoints(task.problem);
  if (points < kMinReconstructionPoints) {
    result.error = "too few points: " + std::to_string(points) + " < " +
                   std::to_string(kMinReconstructionPoints);
    result.compute_ms = timer.ElapsedMs();
    return result;
  }
  // One model per call: it owns the decoder workspace, the only mutable state of an
  // evaluation, so workers share the decoder itself read-only.
  const shape::DecoderShapeModel model(decoder);
  const shape::ShapeOptimizer optimizer(task.optimizer);
  if (task.previous_T_obj_ref) {
    // A later keyframe of a known object: pose-only refinement, the shape stays.
    const Eigen::VectorXf& code =
        task.previous_code.size() > 0 ? task.previous_code : decoder.mean_code();
    if (code.size() != decoder.code_size()) {
      throw std::invalid_argument("ReconstructionTask.previous_code: got " +
                                  std::to_string(code.size()) + " values, the decoder has " +
                                  std::to_string(decoder.code_size()));
    }
    result.shape = optimizer.RefinePose(model, task.problem, *task.previous_T_obj_ref, code);
  } else {
    // A new object: from its detected box and the class's mean shape (as DSP-SLAM does).
    result.shape = optimizer.OptimizeFromBox(model, task.problem, task.box, decoder.mean_code());
  }
  if (task.mesh_resolution > 0) {
    result.mesh = shape::DecoderMesh(decoder, result.shape.code, task.mesh_resolution);
  }
  result.ok = true;
  result.compute_ms = timer.ElapsedMs();
  if (!spdlog::should_log(spdlog::level::debug)) return result;
  std::size_t rays = 0;
  for (const shape::ShapeObservation& o : task.problem.observations) rays += o.rays.size();
  spdlog::debug("reconstruction: object {} ({}) v{} {}: {} views, {} points, {} rays, {:.1f} ms",
                task.object_id, task.cls, task.version,
                result.pose_only ? "pose refinement" : "from the box", result.views, points, rays,
                result.compute_ms);
  return result;
}

namespace {

core::WorkerPoolOptions WorkerOptions(const ReconstructionPoolOptions& o) {
  core::WorkerPoolOptions w;
  w.threads = o.workers;
  w.capacity = static_cast<std::size_t>(o.queue_capacity);
  w.nice = o.worker_nice;
  w.name = "reconstruction worker";
  return w;
}

}  // namespace

ReconstructionPool::ReconstructionPool(const ReconstructionPoolOptions& options)
    : options_(Checked(options)), results_(static_cast<std::size_t>(options.result_capacity)) {
  if (synchronous()) return;
  // Alg. 2 lines 13-17, one thread of the pool: run the task, queue its result (blocking while
  // the result queue is full), tell the mapper.
  workers_.emplace(WorkerOptions(options_), [this](ReconstructionTask task) {
    ReconstructionResult result = RunGuarded(task);
    result.latency_ms = MsSince(task.queued);
    results_.Push(std::move(result));
    if (on_result_) on_result_();
  });
  workers_->Start();
}

ReconstructionPool::~ReconstructionPool() { Stop(); }

// Alg. 2 lines 4-6: the producer packages the task and pushes it, then returns at once.
bool ReconstructionPool::Submit(ReconstructionTask task) {
  task.queued = std::chrono::steady_clock::now();
  if (!synchronous()) return workers_->Push(std::move(task));
  // SR: the same work inline, in the caller's thread (the baseline of Fig. "(a)").
  if (stopped_) return false;
  ReconstructionResult result = RunGuarded(task);
  result.latency_ms = MsSince(task.queued);
  if (!results_.TryPush(std::move(result))) {
    throw std::length_error("ReconstructionPool: the result queue is full (" +
                            std::to_string(options_.result_capacity) + " results); Drain() it");
  }
  return true;
}

// Alg. 2 lines 8-10: the mapper takes whatever is finished, never waiting.
std::vector<ReconstructionResult> ReconstructionPool::Drain() {
  std::vector<ReconstructionResult> out;
  while (std::optional<ReconstructionResult> r = results_.TryPop()) out.push_back(std::move(*r));
  return out;
}

void ReconstructionPool::Pause() {
  if (workers_) workers_->Pause();
}

void ReconstructionPool::Resume() {
  if (workers_) workers_->Resume();
}

int ReconstructionPool::pending() const { return workers_ ? workers_->pending() : 0; }

void ReconstructionPool::Stop() {
  stopped_ = true;
  if (workers_) workers_->Stop();
}

}  // namespace dspslam::objects
