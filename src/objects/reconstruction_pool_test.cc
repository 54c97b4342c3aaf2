// ReconstructionPool (paper Alg. 2): the asynchronous pool gives the same results as the
// synchronous mode and as RunReconstruction, honours Pause/Resume, finishes its queue on Stop,
// and refinement keeps the shape code. Tasks are single views of held-out family shapes fitted
// with the shipped decoders (models/<class>.dsdf), set up like shape_fit.cc's single view.
#include "objects/reconstruction_pool.h"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "shape/lidar_view.h"
#include "shape/shape_family.h"
#include "testing/test_support.h"

namespace dspslam::objects {
namespace {

using geometry::SE3;
using shape::Vec3;

std::shared_ptr<const shape::SdfDecoder> Decoder(const std::string& name) {
  // Loaded once per class for the whole test program; shared read-only like in the system.
  static std::map<std::string, std::shared_ptr<const shape::SdfDecoder>> cache;
  auto it = cache.find(name);
  if (it == cache.end()) {
    const std::filesystem::path file = dspslam::testing::SourceDir() / "models" / (name + ".dsdf");
    it =
        cache
            .emplace(name, std::make_shared<const shape::SdfDecoder>(shape::SdfDecoder::Load(file)))
            .first;
  }
  return it->second;
}

// A held-out family shape in front of a level camera (y down), seen by the simulated LiDAR and
// camera, with the true box moved by 0.3 m, turned by 10° and scaled by 10 %.
ReconstructionTask MakeTask(const std::string& cls, std::uint64_t seed, uint64_t object_id) {
  const double kPi = std::numbers::pi;
  const shape::ParametricShape truth =
      shape::FamilyByName(cls).Build(shape::FamilyByName(cls).Sample(1'000'000 + seed));
  const Vec3 dims = truth.BoxDimensions();
  const Vec3 up(0.0, -1.0, 0.0), forward(0.0, 0.0, 1.0);
  const double depth = 2.0 * dims.norm();
  const double yaw = 0.7 + 1.3 * static_cast<double>(seed);
  const Vec3 center(0.1 * depth, 1.65 - 0.5 * dims.z(), depth);
  const SE3 T_cam_obj = shape::BoxPoseFromYaw(center, yaw, up, forward);
  shape::LidarViewOptions view;
  view.mask_stride = 3;
  view.max_points = 120;  // small problems keep the test fast
  view.foreground_rays = 40;
  view.background_rays = 40;
  view.seed = seed + 1;
  const shape::SimulatedView sim = shape::SimulateView(truth, T_cam_obj, view);

  ReconstructionTask task;
  task.object_id = object_id;
  task.cls = cls;
  task.decoder = Decoder(cls);
  task.optimizer = shape::DefaultShapeOptimizerOptions(*task.decoder);
  task.problem.observations.push_back(sim.observation);
  task.problem.up_ref = up;
  const double theta = 0.9 * static_cast<double>(seed);
  const Vec3 dt = 0.3 * Vec3(std::cos(theta), 0.0, std::sin(theta));
  task.box.T_ref_box = shape::BoxPoseFromYaw(center + dt, yaw + 10.0 * kPi / 180.0, up, forward);
  task.box.dimensions = dims * 1.1;
  task.mesh_resolution = 16;
  return task;
}

std::vector<ReconstructionTask> MixedTasks() {
  const std::vector<std::string> classes = {"car", "bus", "motorcycle", "pedestrian"};
  std::vector<ReconstructionTask> tasks;
  for (int i = 0; i < 4; ++i) {
    tasks.push_back(MakeTask(classes[static_cast<std::size_t>(i)], static_cast<std::uint64_t>(i),
                             static_cast<uint64_t>(100 + i)));
  }
  return tasks;
}

std::map<uint64_t, ReconstructionResult> ById(std::vector<ReconstructionResult> results) {
  std::map<uint64_t, ReconstructionResult> out;
  for (ReconstructionResult& r : results) out.emplace(r.object_id, std::move(r));
  return out;
}

void ExpectIdentical(const ReconstructionResult& a, const ReconstructionResult& b) {
  ASSERT_TRUE(a.ok);
  ASSERT_TRUE(b.ok);
  EXPECT_EQ(a.version, b.version);
  EXPECT_EQ(a.cls, b.cls);
  EXPECT_EQ(a.shape.T_obj_ref.Matrix(), b.shape.T_obj_ref.Matrix()) << a.cls;
  EXPECT_EQ(a.shape.code, b.shape.code) << a.cls;
  EXPECT_EQ(a.shape.energy, b.shape.energy) << a.cls;
  EXPECT_EQ(a.shape.scale, b.shape.scale) << a.cls;
  EXPECT_EQ(a.mesh.vertices.size(), b.mesh.vertices.size()) << a.cls;
}

class ReconstructionPoolTest : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const char* cls : {"car", "bus", "motorcycle", "pedestrian"}) {
      const auto file = dspslam::testing::SourceDir() / "models" / (std::string(cls) + ".dsdf");
      if (!std::filesystem::exists(file)) GTEST_SKIP() << file << " not found; skipping";
    }
  }
};

TEST(ReconstructionPoolOptionsTest, CheckNamesTheField) {
  ReconstructionPoolOptions o;
  EXPECT_NO_THROW(o.Check());
  o.workers = -1;
  try {
    o.Check();
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("workers"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ReconstructionPool{o}, std::invalid_argument);
  o = {};
  o.queue_capacity = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.result_capacity = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.worker_nice = 20;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

// The nice value of each thread of this process (Linux: /proc/self/task/<tid>/stat field 19).
std::vector<int> ThreadNiceValues() {
  std::vector<int> values;
  for (const auto& entry : std::filesystem::directory_iterator("/proc/self/task")) {
    std::ifstream in(entry.path() / "stat");
    std::string line;
    std::getline(in, line);
    const size_t close = line.rfind(')');  // the thread's name may hold spaces
    if (close == std::string::npos) continue;
    std::istringstream fields(line.substr(close + 2));
    std::string field;
    for (int i = 3; i <= 19 && fields >> field; ++i) {
      if (i == 19) values.push_back(std::stoi(field));
    }
  }
  return values;
}

// Workers lower their own priority by worker_nice, so that they take the cores tracking and
// mapping leave idle; the caller's threads keep theirs.
TEST(ReconstructionPoolNice, WorkersLowerTheirPriorityOnly) {
  const int own = getpriority(PRIO_PROCESS, static_cast<id_t>(gettid()));
  if (own + 7 > 19) GTEST_SKIP() << "the test already runs at nice " << own;
  ReconstructionPoolOptions options;
  options.workers = 2;
  options.worker_nice = 7;
  ReconstructionPool pool(options);
  int lowered = 0, others = 0;
  for (int attempt = 0; attempt < 200 && lowered < 2; ++attempt) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const std::vector<int> nice = ThreadNiceValues();
    lowered = static_cast<int>(std::ranges::count(nice, own + 7));
    others = static_cast<int>(nice.size()) - lowered;
  }
  EXPECT_EQ(lowered, 2);
  EXPECT_GE(others, 1);  // this thread
  EXPECT_EQ(getpriority(PRIO_PROCESS, static_cast<id_t>(gettid())), own);
  pool.Stop();
}

TEST_F(ReconstructionPoolTest, AsyncEqualsSynchronousEqualsDirect) {
  const std::vector<ReconstructionTask> tasks = MixedTasks();
  std::map<uint64_t, ReconstructionResult> direct;
  for (const ReconstructionTask& t : tasks) direct.emplace(t.object_id, RunReconstruction(t));

  ReconstructionPool sync_pool({.workers = 0});
  ASSERT_TRUE(sync_pool.synchronous());
  for (const ReconstructionTask& t : tasks) {
    ASSERT_TRUE(sync_pool.Submit(t));
    EXPECT_EQ(sync_pool.pending(), 0);  // SR: done inline
  }
  const auto sync_results = ById(sync_pool.Drain());

  ReconstructionPool async_pool({.workers = 2});
  ASSERT_FALSE(async_pool.synchronous());
  for (const ReconstructionTask& t : tasks) ASSERT_TRUE(async_pool.Submit(t));
  async_pool.Stop();
  EXPECT_EQ(async_pool.pending(), 0);
  const auto async_results = ById(async_pool.Drain());

  ASSERT_EQ(sync_results.size(), tasks.size());
  ASSERT_EQ(async_results.size(), tasks.size());
  for (const ReconstructionTask& t : tasks) {
    const ReconstructionResult& d = direct.at(t.object_id);
    EXPECT_FALSE(d.mesh.empty()) << t.cls;
    ExpectIdentical(d, sync_results.at(t.object_id));
    ExpectIdentical(d, async_results.at(t.object_id));
  }
}

TEST_F(ReconstructionPoolTest, NoTaskCompletesWhilePaused) {
  ReconstructionPool pool({.workers = 2});
  pool.Pause();
  const std::vector<ReconstructionTask> tasks = MixedTasks();
  for (const ReconstructionTask& t : tasks) ASSERT_TRUE(pool.Submit(t));
  // Bounded wait: long enough for several fits (~10–30 ms each) had the pause been ignored.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(300);
  std::size_t completed = 0;
  while (std::chrono::steady_clock::now() < deadline && completed == 0) {
    completed += pool.Drain().size();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(completed, 0u);
  EXPECT_EQ(pool.pending(), static_cast<int>(tasks.size()));
  pool.Resume();
  pool.Stop();
  const std::vector<ReconstructionResult> results = pool.Drain();
  EXPECT_EQ(results.size(), tasks.size());
  for (const ReconstructionResult& r : results) EXPECT_TRUE(r.ok) << r.cls << ": " << r.error;
  EXPECT_EQ(pool.pending(), 0);
}

TEST_F(ReconstructionPoolTest, StopFinishesQueuedTasksAndRefusesNewOnes) {
  ReconstructionPool pool({.workers = 2});
  std::vector<ReconstructionTask> tasks = MixedTasks();
  for (ReconstructionTask& t : tasks) ASSERT_TRUE(pool.Submit(t));
  for (ReconstructionTask& t : MixedTasks()) {
    t.object_id += 10;
    ASSERT_TRUE(pool.Submit(std::move(t)));
  }
  pool.Stop();
  EXPECT_EQ(pool.pending(), 0);
  EXPECT_EQ(pool.Drain().size(), 2 * tasks.size());
  EXPECT_FALSE(pool.Submit(tasks[0]));
  EXPECT_EQ(pool.pending(), 0);
  pool.Stop();  // idempotent
  EXPECT_TRUE(pool.Drain().empty());

  ReconstructionPool sync_pool({.workers = 0});
  sync_pool.Stop();
  EXPECT_FALSE(sync_pool.Submit(tasks[0]));
  EXPECT_TRUE(sync_pool.Drain().empty());
}

TEST_F(ReconstructionPoolTest, StopWhilePausedStillFinishesTheQueue) {
  ReconstructionPool pool({.workers = 1});
  pool.Pause();
  for (ReconstructionTask& t : MixedTasks()) ASSERT_TRUE(pool.Submit(std::move(t)));
  pool.Stop();
  EXPECT_EQ(pool.Drain().size(), 4u);
}

TEST_F(ReconstructionPoolTest, TooFewPointsIsNotOk) {
  ReconstructionTask task = MakeTask("car", 0, 7);
  task.problem.observations[0].points.resize(kMinReconstructionPoints - 1);
  ReconstructionResult direct;
  ASSERT_NO_THROW(direct = RunReconstruction(task));
  EXPECT_FALSE(direct.ok);
  EXPECT_FALSE(direct.error.empty());
  EXPECT_TRUE(direct.mesh.empty());
  EXPECT_EQ(direct.object_id, 7u);

  ReconstructionTask empty = task;
  empty.problem.observations.clear();
  EXPECT_FALSE(RunReconstruction(empty).ok);

  ReconstructionPool pool({.workers = 2});
  ASSERT_TRUE(pool.Submit(task));
  pool.Stop();
  const std::vector<ReconstructionResult> results = pool.Drain();
  ASSERT_EQ(results.size(), 1u);
  EXPECT_FALSE(results[0].ok);
  EXPECT_EQ(results[0].object_id, 7u);
}

TEST_F(ReconstructionPoolTest, BrokenTaskGivesAFailedResultNotACrash) {
  ReconstructionTask task = MakeTask("car", 0, 8);
  task.decoder = nullptr;
  EXPECT_THROW(RunReconstruction(task), std::invalid_argument);
  for (int workers : {0, 2}) {
    ReconstructionPool pool({.workers = workers});
    ASSERT_TRUE(pool.Submit(task));
    pool.Stop();
    const std::vector<ReconstructionResult> results = pool.Drain();
    ASSERT_EQ(results.size(), 1u);
    EXPECT_FALSE(results[0].ok);
    EXPECT_NE(results[0].error.find("decoder"), std::string::npos) << results[0].error;
  }
}

TEST_F(ReconstructionPoolTest, LatencyCoversCompute) {
  for (int workers : {0, 2}) {
    ReconstructionPool pool({.workers = workers});
    for (ReconstructionTask& t : MixedTasks()) ASSERT_TRUE(pool.Submit(std::move(t)));
    pool.Stop();
    const std::vector<ReconstructionResult> results = pool.Drain();
    ASSERT_EQ(results.size(), 4u);
    for (const ReconstructionResult& r : results) {
      EXPECT_GT(r.compute_ms, 0.0) << r.cls;
      EXPECT_GT(r.latency_ms, 0.0) << r.cls;
      EXPECT_GE(r.latency_ms, r.compute_ms) << r.cls << " workers " << workers;
    }
  }
}

TEST_F(ReconstructionPoolTest, RefineKeepsTheCode) {
  std::vector<ReconstructionTask> tasks = MixedTasks();
  std::vector<ReconstructionTask> refine;
  for (const ReconstructionTask& t : tasks) {
    const ReconstructionResult first = RunReconstruction(t);
    ASSERT_TRUE(first.ok) << t.cls;
    ReconstructionTask r = t;
    r.version = 1;
    r.previous_T_obj_ref = first.shape.T_obj_ref;
    r.previous_code = first.shape.code;
    refine.push_back(std::move(r));
  }
  ReconstructionPool pool({.workers = 2});
  for (const ReconstructionTask& r : refine) ASSERT_TRUE(pool.Submit(r));
  pool.Stop();
  const auto results = ById(pool.Drain());
  ASSERT_EQ(results.size(), refine.size());
  for (const ReconstructionTask& r : refine) {
    const ReconstructionResult& out = results.at(r.object_id);
    ASSERT_TRUE(out.ok) << r.cls << ": " << out.error;
    EXPECT_EQ(out.version, 1);
    EXPECT_EQ(out.shape.code, r.previous_code) << r.cls;
    // Started at the previous optimum, so the refinement stays close to it.
    const double moved = (out.shape.T_ref_obj().translation() -
                          shape::MetricPose(*r.previous_T_obj_ref).translation())
                             .norm();
    EXPECT_LT(moved, 0.2) << r.cls;
    EXPECT_FALSE(out.mesh.empty()) << r.cls;
  }
  // A refinement with a code of the wrong size is a broken task.
  ReconstructionTask bad = refine[0];
  bad.previous_code = Eigen::VectorXf::Zero(bad.decoder->code_size() + 1);
  EXPECT_THROW(RunReconstruction(bad), std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::objects
