#pragma once
// The asynchronous reconstruction of the paper's Algorithm 2 (DESIGN §2 "ReconstructionPool"):
// local mapping is the producer; each task carries a snapshot of what one object needs (the
// decoder of its class, its LiDAR points and mask rays in a reference camera frame, the box to
// start from or the previous estimate to refine), never references to map entities that may be
// culled meanwhile. N workers run the pose + shape optimisation and extract the mesh, and push
// results; the mapper drains the result queue without blocking. Detection has priority: while
// Pause() holds, workers do not start new tasks. The synchronous mode (SR) runs the same work
// inline in the caller's thread, for comparison.
//
// Determinism: a task's result depends only on the task (each run builds its own
// DecoderShapeModel, hence its own decoder workspace), so SR, AR and RunReconstruction agree bit
// for bit; only the order of the results differs in AR.
//
// Thread-safety: Submit, Drain, Pause, Resume, pending and Stop may be called from any thread.
// The decoder is shared read-only by the workers (SdfDecoder's evaluation is const and keeps
// its scratch state in a per-call workspace).
#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/bounded_queue.h"
#include "core/worker_pool.h"
#include "geometry/sim3.h"
#include "shape/box_init.h"
#include "shape/mesh.h"
#include "shape/sdf_decoder.h"
#include "shape/shape_optimizer.h"

namespace dspslam::objects {

/// Fewer LiDAR points than this over all observations: the task is not optimised (ok = false);
/// the surface term would be fitted to noise.
inline constexpr int kMinReconstructionPoints = 10;

struct ReconstructionTask {
  uint64_t object_id = 0;
  int version = 0;  ///< increases per task of the same object; stale results are ignored
  std::string cls;
  std::shared_ptr<const shape::SdfDecoder> decoder;
  shape::ShapeOptimizerOptions optimizer;  ///< the class's options (registry)
  shape::ShapeProblem problem;             ///< observations in the reference camera frame
  shape::ObjectBox box;                    ///< initial box in the reference frame
  /// When set: refine from this estimate (pose-only, code fixed) instead of the box.
  std::optional<geometry::Sim3> previous_T_obj_ref;
  Eigen::VectorXf previous_code;  ///< the code kept by a refinement; empty: the decoder's mean
  int mesh_resolution = 32;       ///< marching cubes grid (0: no mesh)
  std::chrono::steady_clock::time_point queued;  ///< set by Submit()
};

struct ReconstructionResult {
  uint64_t object_id = 0;
  int version = 0;
  std::string cls;
  bool ok = false;           ///< the optimisation ran (enough points)
  int views = 0;             ///< observations (keyframes) the task's problem held
  bool pose_only = false;    ///< a refinement of the pose with the code fixed (no mesh change)
  std::string error;         ///< why ok is false ("" when ok)
  shape::ShapeResult shape;  ///< T_obj_ref (reference camera → normalised object), code, scale
  shape::Mesh mesh;          ///< normalised object frame (scale by shape.scale for metres)
  double compute_ms = 0;     ///< optimisation + mesh
  double latency_ms = 0;     ///< from Submit() to the result being ready
};

struct ReconstructionPoolOptions {
  int workers = 2;             ///< worker threads (0: synchronous mode, SR); the paper uses 2
  int queue_capacity = 64;     ///< tasks waiting; Submit() blocks beyond that (DESIGN §4)
  int result_capacity = 1024;  ///< finished results not yet drained; workers block beyond that
  /// Niceness added to the worker threads (Linux schedules each thread by its own nice value;
  /// 0: as the caller). Workers should use the cores tracking and mapping leave idle, not take
  /// cores from them: on 2 cores at 25 Hz the tracker needs most of one, and at equal priority
  /// a burst of reconstructions made it drop frames. At 10 a worker gets about a tenth of the
  /// share of a busy tracker or mapper thread (CFS weights 110 against 1024), and all it wants
  /// when they wait.
  int worker_nice = 10;
  /// Throws std::invalid_argument("ReconstructionPoolOptions.<field>: ...") naming the field.
  void Check() const;
};

/// Runs one task in the calling thread (what a worker does). ok = false, without an exception,
/// when the problem has fewer than kMinReconstructionPoints points. Throws
/// std::invalid_argument for a broken task (no decoder, a code of the wrong size, a negative
/// mesh resolution).
ReconstructionResult RunReconstruction(const ReconstructionTask& task);

class ReconstructionPool {
 public:
  /// Starts options.workers threads (none in synchronous mode). Throws std::invalid_argument
  /// for bad options.
  explicit ReconstructionPool(const ReconstructionPoolOptions& options);
  ~ReconstructionPool();  ///< Stop()
  ReconstructionPool(const ReconstructionPool&) = delete;
  ReconstructionPool& operator=(const ReconstructionPool&) = delete;

  /// Queues a task (synchronous mode: runs it now and queues the result). Blocks while the task
  /// queue is full. False after Stop(). A task that throws (broken task) yields a result with
  /// ok = false and the message in `error`, in both modes, so every accepted task gives exactly
  /// one result. Synchronous mode throws std::length_error when the result queue is full (the
  /// caller would otherwise wait for itself to drain).
  bool Submit(ReconstructionTask task);
  /// Called by a worker after each result it pushes (e.g. to wake the mapper so it drains the
  /// results at once). Set before the first Submit(); must not block.
  void SetResultCallback(std::function<void()> on_result) { on_result_ = std::move(on_result); }
  /// Every result finished so far, without blocking.
  std::vector<ReconstructionResult> Drain();
  /// Detection priority: workers start no new task until Resume() (a running one finishes).
  void Pause();
  void Resume();
  /// Tasks queued or running (0 in synchronous mode, which runs each task in Submit()).
  int pending() const;
  /// Waits for every queued task, then joins the workers. Idempotent. Lifts a pause, so that
  /// the queued tasks can finish. The results stay available to Drain(). Workers block while
  /// the result queue is full, so drain first when more than result_capacity results may be
  /// outstanding.
  void Stop();
  bool synchronous() const { return options_.workers == 0; }

 private:
  ReconstructionPoolOptions options_;
  core::BoundedQueue<ReconstructionResult> results_;
  std::optional<core::WorkerPool<ReconstructionTask>> workers_;  ///< none in synchronous mode
  std::function<void()> on_result_;
  std::atomic<bool> stopped_{false};
};

}  // namespace dspslam::objects
