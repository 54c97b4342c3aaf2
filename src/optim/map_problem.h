#pragma once
// A bundle-adjustment problem made from a map window and its solution in map terms: what the
// LocalMapper's keyframe BA and the loop closer's global BA both solve. The map's locks are not
// held while solving; the caller copies the window out (Map::GetWindow, Map::SegmentWindow),
// solves, and writes the solution back (Map::ApplyWindow).
#include <map>
#include <utility>
#include <vector>

#include "map/map.h"
#include "optim/bundle_adjustment.h"

namespace dspslam::optim {

/// Free keyframes first (in id order, so keyframes[0] is the window's oldest one, the gauge when
/// nothing is fixed), then the fixed ones; points in id order; each observation with the pixel
/// σ of its pyramid level (`scale_factor`^octave) and its LiDAR depth when it has one.
BaProblem ProblemFromWindow(const map::Window& window, double scale_factor);

struct WindowSolution {
  std::map<map::KeyframeId, geometry::SE3> T_world_cam;  ///< the free keyframes
  std::map<map::PointId, geometry::Vec3> p_world;
  std::vector<std::pair<map::PointId, map::KeyframeId>> outliers;  ///< observations to drop
};

/// The solved problem's free keyframes, points and outlier observations, by map id.
WindowSolution SolutionOf(const BaProblem& problem);

}  // namespace dspslam::optim
