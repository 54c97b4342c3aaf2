// Optim module benchmarks: pose-only optimisation (the tracker runs it twice per frame inside a
// 30 ms budget) and local bundle adjustment (the LocalMapper, once per keyframe).
//
// Run: ./bench_optim [google benchmark flags]; see bench/README.md.
// Inputs are synthetic, seeded (seed 1): a KITTI-like pinhole with radial-tangential distortion
// or a 1280x960 Kannala-Brandt fisheye, points 3–40 m away, 1 px / 3 cm noise, depth on half of
// the observations, 20 % gross outliers for pose-only and 5 % for BA.
#include <benchmark/benchmark.h>

#include <memory>
#include <vector>

#include "camera/camera_model.h"
#include "optim/bundle_adjustment.h"
#include "optim/optim_test_util.h"
#include "optim/pose_only.h"
#include "optim/reprojection_cost.h"

namespace {

using dspslam::camera::CameraModel;
using dspslam::camera::CameraOptions;
using dspslam::camera::CameraType;
using dspslam::geometry::SE3;
using dspslam::geometry::Vec2;
using dspslam::geometry::Vec3;
namespace optim = dspslam::optim;
namespace test = dspslam::optim::test;
using test::kDeg;

std::unique_ptr<CameraModel> MakeCamera(bool fisheye) {
  CameraOptions o;
  if (fisheye) {
    o.type = CameraType::kKannalaBrandt8;
    o.width = 1280;
    o.height = 960;
    o.fx = 380.0;
    o.fy = 379.2;
    o.cx = 642.3;
    o.cy = 478.9;
    o.distortion = {0.05, -0.01, 0.002, -0.0003, 0};
  } else {
    o.type = CameraType::kPinhole;
    o.width = 1242;
    o.height = 375;
    o.fx = 721.5;
    o.fy = 721.5;
    o.cx = 609.6;
    o.cy = 172.9;
    o.distortion = {-0.28, 0.07, 2e-4, -1.5e-4, 0.01};
  }
  return dspslam::camera::MakeCamera(o);
}

struct PoseScene {
  SE3 T_true, initial;
  std::vector<optim::PoseObservation> observations;
};

PoseScene MakePoseScene(const CameraModel& camera, int n) {
  test::Rng rng(1);
  PoseScene s;
  s.T_true = test::Perturb(SE3(), 10.0, 40 * kDeg, &rng);
  // What a constant-velocity motion model typically misses by between two frames.
  s.initial = test::Perturb(s.T_true, 0.1, 1 * kDeg, &rng);
  const SE3 T_world_cam = s.T_true.Inverse();
  for (int i = 0; i < n; ++i) {
    const Vec3 p_cam = test::RandomPointInView(camera, 3.0, 40.0, 75 * kDeg, &rng);
    optim::PoseObservation o;
    o.p_world = T_world_cam * p_cam;
    o.sigma_depth = 0.03;
    if (i < n / 5) {
      o.uv = rng.Pixel(camera);
    } else {
      o.uv = *camera.Project(p_cam) + Vec2(rng.Normal(1.0), rng.Normal(1.0));
      if (i % 2 == 0) o.depth = p_cam.z() + rng.Normal(0.03);
    }
    s.observations.push_back(o);
  }
  return s;
}

void BM_PoseOnly(benchmark::State& state) {
  const auto camera = MakeCamera(state.range(1) != 0);
  const PoseScene s = MakePoseScene(*camera, static_cast<int>(state.range(0)));
  optim::PoseOnlyOptions options;  // 4 rounds x 10 iterations
  int inliers = 0;
  for (auto _ : state) {
    const optim::PoseOnlyResult r =
        optim::OptimizePose(*camera, s.initial, s.observations, options);
    inliers = r.num_inliers;
    benchmark::DoNotOptimize(r);
  }
  state.counters["inliers"] = inliers;
}
BENCHMARK(BM_PoseOnly)
    ->ArgNames({"obs", "fisheye"})
    ->Args({300, 0})
    ->Args({1000, 0})
    ->Args({1500, 0})
    ->Args({300, 1})
    ->Args({1000, 1})
    ->Unit(benchmark::kMicrosecond);

// The model cost under BM_PoseOnly: one pass of residuals + Jacobians (through the real camera
// model) over every observation, i.e. what one LM iteration costs without Ceres.
void BM_ReprojectionEvaluation(benchmark::State& state) {
  const auto camera = MakeCamera(state.range(1) != 0);
  const PoseScene s = MakePoseScene(*camera, static_cast<int>(state.range(0)));
  double pose[optim::kPoseSize];
  optim::PoseToParameters(s.initial, pose);
  double r[3], J[3 * optim::kPoseSize];
  for (auto _ : state) {
    for (const optim::PoseObservation& o : s.observations) {
      const optim::ReprojectionMeasurement m{o.uv, o.sigma_px, o.depth, o.sigma_depth};
      benchmark::DoNotOptimize(
          optim::EvaluateReprojection(*camera, m, pose, o.p_world.data(), r, J, nullptr));
    }
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_ReprojectionEvaluation)
    ->ArgNames({"obs", "fisheye"})
    ->Args({1000, 0})
    ->Args({1000, 1})
    ->Unit(benchmark::kMicrosecond);

// A local BA window: keyframes 1 m apart along a gently curving path, points ahead, each seen by
// `obs_per_point` of the keyframes that see it; the first two keyframes fixed (as the
// LocalMapper fixes the keyframes outside the window that see its points).
optim::BaProblem MakeWindow(const CameraModel& camera, int num_keyframes, int num_points,
                            int obs_per_point, std::vector<SE3>* T_true) {
  test::Rng rng(1);
  optim::BaProblem p;
  for (int k = 0; k < num_keyframes; ++k) {
    const SE3 T_world_cam(dspslam::geometry::ExpSO3(Vec3(0, 1.5 * kDeg * k, 0)),
                          Vec3(0.2 * std::sin(0.3 * k), 0, k));
    T_true->push_back(T_world_cam.Inverse());
    p.keyframes.push_back({static_cast<uint64_t>(k), T_true->back(), k < 2});
  }
  int n = 0;
  while (static_cast<int>(p.points.size()) < num_points) {
    const Vec3 pw = T_true->at(0).Inverse() *
                    test::RandomPointInView(camera, 4.0 + num_keyframes, 40.0, 60 * kDeg, &rng);
    std::vector<int> seen_by;
    for (int k = 0; k < num_keyframes; ++k) {
      if (camera.InView(T_true->at(k) * pw)) seen_by.push_back(k);
    }
    if (static_cast<int>(seen_by.size()) < obs_per_point) continue;
    // A random run of obs_per_point consecutive keyframes, as tracked points are.
    const int first = static_cast<int>(rng.Uniform(0, seen_by.size() - obs_per_point + 1));
    const int j = static_cast<int>(p.points.size());
    p.points.push_back({static_cast<uint64_t>(j), pw + 0.1 * rng.UnitVector(), false});
    for (int s = first; s < first + obs_per_point; ++s) {
      const Vec3 p_cam = T_true->at(seen_by[s]) * pw;
      optim::BaObservation o;
      o.keyframe = seen_by[s];
      o.point = j;
      o.sigma_depth = 0.03;
      if (rng.Uniform(0, 1) < 0.05) {
        o.uv = rng.Pixel(camera);
      } else {
        o.uv = *camera.Project(p_cam) + Vec2(rng.Normal(1.0), rng.Normal(1.0));
        if (n % 2 == 0) o.depth = p_cam.z() + rng.Normal(0.03);
      }
      ++n;
      p.observations.push_back(o);
    }
  }
  for (int k = 2; k < num_keyframes; ++k) {
    p.keyframes[k].T_cam_world = test::Perturb(T_true->at(k), 0.05, 0.5 * kDeg, &rng);
  }
  return p;
}

void BM_LocalBundleAdjustment(benchmark::State& state) {
  const auto camera = MakeCamera(state.range(1) != 0);
  std::vector<SE3> T_true;
  const optim::BaProblem window =
      MakeWindow(*camera, 10, static_cast<int>(state.range(0)), 5, &T_true);
  optim::BaOptions options;  // 10 + 5 iterations, one thread
  optim::BaResult result;
  for (auto _ : state) {
    state.PauseTiming();
    optim::BaProblem p = window;
    state.ResumeTiming();
    result = optim::SolveBundleAdjustment(*camera, &p, options);
    benchmark::DoNotOptimize(p);
  }
  state.counters["observations"] = static_cast<double>(window.observations.size());
  state.counters["outliers"] = result.num_outliers;
}
BENCHMARK(BM_LocalBundleAdjustment)
    ->ArgNames({"points", "fisheye"})
    ->Args({2000, 0})
    ->Args({2000, 1})
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
