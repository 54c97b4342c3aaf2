#pragma once
// Threads that take items from one bounded queue and run the owner's work on each (DESIGN §4):
// the tracker's event loop, the LocalMapper, the LoopCloser and the reconstruction pool are all
// one of these. Started by Start(), joined by Stop() and the destructor; Stop() finishes what is
// queued first. Pause() holds the workers before their next item (a running one finishes), so
// the object front end can give detection priority over reconstruction (Alg. 2). No detached
// threads, no sleep-polling: every wait is on a condition variable.
#include <atomic>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "core/bounded_queue.h"

namespace dspslam::core {

struct WorkerPoolOptions {
  int threads = 1;            ///< worker threads (at least 1; synchronous modes run inline instead)
  std::size_t capacity = 16;  ///< items waiting; Push() blocks beyond that
  /// Niceness added to each worker thread (Linux schedules threads by their own nice value), so
  /// background work uses the cores the real-time threads leave idle. 0: the caller's priority.
  int nice = 0;
  std::string name = "worker";  ///< for log lines

  void Check() const;
  /// One thread with a queue of `capacity`: what the tracker, mapper and loop closer use.
  static WorkerPoolOptions OneThread(std::size_t capacity, std::string name) {
    WorkerPoolOptions o;
    o.capacity = capacity;
    o.name = std::move(name);
    return o;
  }
};

/// Lowers the calling thread's priority by `nice` (no privilege needed); logs a warning and
/// carries on at the caller's priority when the system refuses.
void LowerThreadPriority(int nice, const std::string& name);

template <typename T>
class WorkerPool {
 public:
  using Work = std::function<void(T)>;

  /// `work` runs in the worker threads, one item per call; it must not throw (an exception ends
  /// the program, as in any std::thread).
  WorkerPool(const WorkerPoolOptions& options, Work work)
      : options_(Checked(options)), queue_(options.capacity), work_(std::move(work)) {}
  ~WorkerPool() { Stop(); }
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  /// Starts the threads (once; later calls and calls after Stop() do nothing).
  void Start() {
    std::lock_guard lock(state_mutex_);
    if (started_ || stopped_) return;
    started_ = true;
    for (int i = 0; i < options_.threads; ++i) threads_.emplace_back([this] { Run(); });
  }

  /// Queues an item; blocks while the queue is full. False (item dropped) after Stop().
  bool Push(T item) {
    ++pending_;  // before the push, so pending() never reads 0 while an item is in flight
    if (queue_.Push(std::move(item))) return true;
    Done();
    return false;
  }
  /// Never blocks: false when the queue is full or closed.
  bool TryPush(T item) {
    ++pending_;
    if (queue_.TryPush(std::move(item))) return true;
    Done();
    return false;
  }

  /// Workers take no new item until Resume(); a running one finishes.
  void Pause() {
    std::lock_guard lock(state_mutex_);
    paused_ = true;
  }
  void Resume() {
    {
      std::lock_guard lock(state_mutex_);
      paused_ = false;
    }
    state_cv_.notify_all();
  }

  /// Pause(), then blocks until no item is running: the caller then has the workers' data to
  /// itself until Resume(). Must not be called from a worker.
  void PauseAndWait() {
    std::unique_lock lock(state_mutex_);
    paused_ = true;
    state_cv_.wait(lock, [&] { return running_ == 0; });
  }

  /// Blocks until nothing is queued or running (a paused pool with work queued waits for
  /// Resume()). Must not be called from a worker.
  void Drain() {
    std::unique_lock lock(state_mutex_);
    state_cv_.wait(lock, [&] { return pending_.load() == 0; });
  }

  /// Items queued or running.
  int pending() const { return pending_.load(); }
  bool idle() const { return pending_.load() == 0; }

  /// Closes the queue, lifts a pause, lets the workers finish what is queued and joins them.
  /// Idempotent; items queued on a pool that was never started are dropped.
  void Stop() {
    queue_.Close();
    std::vector<std::thread> threads;
    {
      std::lock_guard lock(state_mutex_);
      stopped_ = true;
      threads.swap(threads_);
    }
    state_cv_.notify_all();
    for (std::thread& t : threads) t.join();
    while (queue_.TryPop()) Done();  // never started: nothing will run them
  }

 private:
  static const WorkerPoolOptions& Checked(const WorkerPoolOptions& o) {
    o.Check();
    return o;
  }

  void Run() {
    if (options_.nice > 0) LowerThreadPriority(options_.nice, options_.name);
    // Pop() returns nullopt only once Stop() has closed the queue and it is empty.
    while (std::optional<T> item = queue_.Pop()) {
      {
        // Paused: hold the item taken until Resume() (or Stop(), which finishes the queue).
        std::unique_lock lock(state_mutex_);
        state_cv_.wait(lock, [&] { return !paused_ || stopped_; });
        ++running_;
      }
      work_(std::move(*item));
      {
        std::lock_guard lock(state_mutex_);
        --running_;
      }
      state_cv_.notify_all();
      Done();
    }
  }

  void Done() {
    if (--pending_ == 0) {
      std::lock_guard lock(state_mutex_);  // so Drain() cannot miss the notification
      state_cv_.notify_all();
    }
  }

  const WorkerPoolOptions options_;
  BoundedQueue<T> queue_;
  Work work_;
  std::atomic<int> pending_{0};
  std::mutex state_mutex_;
  std::condition_variable state_cv_;
  bool started_ = false;  ///< guarded by state_mutex_
  bool stopped_ = false;  ///< guarded by state_mutex_
  bool paused_ = false;   ///< guarded by state_mutex_
  int running_ = 0;       ///< items being worked on; guarded by state_mutex_
  std::vector<std::thread> threads_;
};

}  // namespace dspslam::core
