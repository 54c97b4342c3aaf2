#include "core/worker_pool.h"

#include <gtest/gtest.h>

#include <chrono>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

namespace dspslam::core {
namespace {

WorkerPoolOptions Threads(int n, std::size_t capacity = 4) {
  WorkerPoolOptions o;
  o.threads = n;
  o.capacity = capacity;
  return o;
}

TEST(WorkerPool, OneThreadRunsEveryItemInOrderAndStopFinishesTheQueue) {
  std::vector<int> seen;  // only the worker writes it until Stop() joins
  WorkerPool<int> pool(Threads(1), [&](int i) { seen.push_back(i); });
  pool.Start();
  for (int i = 0; i < 100; ++i) ASSERT_TRUE(pool.Push(i));  // blocks at capacity 4
  pool.Stop();
  ASSERT_EQ(seen.size(), 100u);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(seen[i], i);
  EXPECT_FALSE(pool.Push(7));
  EXPECT_EQ(pool.pending(), 0);
}

TEST(WorkerPool, SeveralThreadsRunEachItemExactlyOnceAndDrainWaitsForAll) {
  std::mutex m;
  std::multiset<int> seen;
  WorkerPool<int> pool(Threads(3), [&](int i) {
    std::this_thread::sleep_for(std::chrono::microseconds(100));
    std::lock_guard lock(m);
    seen.insert(i);
  });
  pool.Start();
  for (int i = 0; i < 200; ++i) pool.Push(i);
  pool.Drain();
  EXPECT_TRUE(pool.idle());
  std::lock_guard lock(m);
  ASSERT_EQ(seen.size(), 200u);
  for (int i = 0; i < 200; ++i) EXPECT_EQ(seen.count(i), 1u) << i;
}

TEST(WorkerPool, PauseHoldsTheWorkersUntilResume) {
  std::atomic<int> done{0};
  WorkerPool<int> pool(Threads(2), [&](int) { ++done; });
  pool.Start();
  pool.Pause();
  for (int i = 0; i < 3; ++i) pool.Push(i);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(done.load(), 0);  // taken, but held
  EXPECT_EQ(pool.pending(), 3);
  pool.Resume();
  pool.Drain();
  EXPECT_EQ(done.load(), 3);
}

TEST(WorkerPool, PauseAndWaitReturnsOnlyOnceTheRunningItemIsDone) {
  std::atomic<bool> inside{false};
  std::atomic<int> done{0};
  WorkerPool<int> pool(Threads(1), [&](int) {
    inside = true;
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    inside = false;
    ++done;
  });
  pool.Start();
  for (int i = 0; i < 3; ++i) pool.Push(i);
  while (!inside) std::this_thread::yield();
  pool.PauseAndWait();
  EXPECT_FALSE(inside.load());
  const int at_pause = done.load();
  EXPECT_GE(at_pause, 1);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(done.load(), at_pause);  // nothing started while paused
  pool.Resume();
  pool.Drain();
  EXPECT_EQ(done.load(), 3);
}

TEST(WorkerPool, StopLiftsAPauseAndFinishesTheQueue) {
  std::atomic<int> done{0};
  WorkerPool<int> pool(Threads(1), [&](int) { ++done; });
  pool.Start();
  pool.Pause();
  for (int i = 0; i < 3; ++i) pool.Push(i);
  pool.Stop();
  EXPECT_EQ(done.load(), 3);
}

TEST(WorkerPool, TryPushRefusesWhenFullAndANeverStartedPoolDropsItsQueue) {
  std::atomic<int> done{0};
  WorkerPool<int> pool(Threads(1, 2), [&](int) { ++done; });
  EXPECT_TRUE(pool.TryPush(1));
  EXPECT_TRUE(pool.TryPush(2));
  EXPECT_FALSE(pool.TryPush(3));
  EXPECT_EQ(pool.pending(), 2);
  pool.Stop();
  EXPECT_EQ(done.load(), 0);
  EXPECT_EQ(pool.pending(), 0);
}

TEST(WorkerPool, BadOptionsAreRefused) {
  EXPECT_THROW(WorkerPool<int>(Threads(0), [](int) {}), std::invalid_argument);
  WorkerPoolOptions o;
  o.nice = 30;
  EXPECT_THROW(WorkerPool<int>(o, [](int) {}), std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::core
