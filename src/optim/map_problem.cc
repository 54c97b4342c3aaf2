#include "optim/map_problem.h"

#include <cmath>

namespace dspslam::optim {

BaProblem ProblemFromWindow(const map::Window& window, double scale_factor) {
  BaProblem problem;
  std::map<map::KeyframeId, int> kf_index;
  std::map<map::PointId, int> point_index;
  auto add_keyframes = [&](const std::map<map::KeyframeId, geometry::SE3>& kfs, bool fixed) {
    for (const auto& [id, T_world_cam] : kfs) {
      kf_index[id] = static_cast<int>(problem.keyframes.size());
      problem.keyframes.push_back({id, T_world_cam.Inverse(), fixed});
    }
  };
  add_keyframes(window.free_keyframes, false);
  add_keyframes(window.fixed_keyframes, true);
  problem.points.reserve(window.points.size());
  for (const auto& [id, p] : window.points) {
    point_index[id] = static_cast<int>(problem.points.size());
    problem.points.push_back({id, p, false});
  }
  problem.observations.reserve(window.observations.size());
  for (const map::WindowObservation& o : window.observations) {
    BaObservation b;
    b.keyframe = kf_index.at(o.keyframe);
    b.point = point_index.at(o.point);
    b.uv = o.uv;
    b.sigma_px = std::pow(scale_factor, o.octave);
    if (o.depth > 0) {
      b.depth = o.depth;
      b.sigma_depth = o.depth_sigma;
    }
    problem.observations.push_back(b);
  }
  return problem;
}

WindowSolution SolutionOf(const BaProblem& problem) {
  WindowSolution s;
  for (const BaKeyframe& k : problem.keyframes) {
    if (!k.fixed) s.T_world_cam[k.id] = k.T_cam_world.Inverse();
  }
  for (const BaPoint& p : problem.points) s.p_world[p.id] = p.p_world;
  for (const BaObservation& o : problem.observations) {
    if (!o.inlier)
      s.outliers.emplace_back(problem.points[o.point].id, problem.keyframes[o.keyframe].id);
  }
  return s;
}

}  // namespace dspslam::optim
