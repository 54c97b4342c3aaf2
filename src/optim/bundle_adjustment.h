#pragma once
// Local bundle adjustment over keyframes, map points and objects (DESIGN §2 LocalMapper;
// REFERENCE §4: 10 LM iterations, robust losses, a Schur solver). Works on a plain problem
// description so the map's locks are not held while solving: the LocalMapper copies the local
// window in, solves, and writes the results back. Objects join through camera–object
// relative-pose edges (joint BA, paper; object_edge.h).
#include <cstdint>
#include <functional>
#include <vector>

#include "camera/camera_model.h"
#include "geometry/se3.h"

namespace dspslam::optim {

struct BaKeyframe {
  uint64_t id = 0;            ///< caller's id, carried through
  geometry::SE3 T_cam_world;  ///< initial value in, solution out
  bool fixed = false;         ///< held constant (keyframes that see the window's points)
};

struct BaPoint {
  uint64_t id = 0;
  geometry::Vec3 p_world;  ///< initial value in, solution out
  bool fixed = false;
};

struct BaObservation {
  int keyframe = 0;   ///< index into BaProblem::keyframes
  int point = 0;      ///< index into BaProblem::points
  geometry::Vec2 uv;  ///< raw pixel
  double sigma_px = 1.0;
  double depth = 0;  ///< camera-frame z, ≤ 0: none
  double sigma_depth = 0.05;
  bool inlier = true;  ///< out: false when χ² exceeded the threshold at the end
};

/// An object of the window (joint BA, paper "Joint BA"): its metric pose, scale held fixed.
struct BaObject {
  uint64_t id = 0;
  geometry::SE3 T_world_obj;  ///< initial value in, solution out
  bool fixed = false;
};

/// A camera–object relative-pose measurement (REFERENCE §5): e = Log(Z⁻¹ T_cam_world T_world_obj),
/// whitened by √information, Huber; dropped from the second pass above object_chi2.
struct BaObjectObservation {
  int keyframe = 0;         ///< index into BaProblem::keyframes
  int object = 0;           ///< index into BaProblem::objects
  geometry::SE3 T_cam_obj;  ///< Z: the object's pose in that camera, from its reconstruction
  bool inlier = true;       ///< out
};

struct BaProblem {
  std::vector<BaKeyframe> keyframes;
  std::vector<BaPoint> points;
  std::vector<BaObservation> observations;
  std::vector<BaObject> objects;
  std::vector<BaObjectObservation> object_observations;
};

struct BaOptions {
  int iterations = 10;          ///< LM iterations of the first (robust) pass
  int refine_iterations = 5;    ///< a second pass when outliers were removed (0: never)
  double chi2_2d = 5.991;       ///< outliers: χ² above this (2 dof) ...
  double chi2_3d = 7.815;       ///< ... or this (with depth, 3 dof)
  double chi2_depth = 3.841;    ///< Huber of the depth residual alone (1 dof, 95 %)
  int num_threads = 1;          ///< Ceres threads
  bool gauge_fix_first = true;  ///< fix keyframes[0] when no keyframe is fixed
  /// Camera–object edges: information · I6. DSP-SLAM uses 1e3 (σ ≈ 3 cm / 2°); here the
  /// objects' own errors are ~0.1–0.2 m (surface fits) and the same for every edge of an object
  /// (its shape's bias, not noise per keyframe), and 1e3 made the demo ATE 4× worse. With 3
  /// (σ ≈ 0.6 m / 33°) the ATE with objects against without was +0.0 % on demo and +0.4 %,
  /// +5.8 %, +0.0 % on fisheye seeds 1–3; with 10: −2.7 %, +5.3 %, +5.8 %, −0.3 %, for the
  /// same object errors (docs/objects.md, "Joint BA").
  double object_information = 3;
  double object_chi2 = 12.59;  ///< χ²(6 dof, 95 %): Huber √ of this, outlier above it

  void Check() const;
};

struct BaResult {
  double initial_cost = 0, final_cost = 0;  ///< Ceres costs of the first pass
  int num_outliers = 0;
  bool refined = false;    ///< the second pass ran (the first removed some outlier)
  bool converged = false;  ///< the last pass met a Ceres tolerance (not the iteration cap) and
                           ///< its solution is usable; when unusable nothing is written back
  bool aborted = false;    ///< `between_iterations` stopped it: the problem keeps its input
};

/// Solves in place. Throws std::invalid_argument for indices out of range. `between_iterations`,
/// when set, is called in the calling thread after every solver iteration: the local mapper
/// integrates finished reconstructions there (paper Alg. 2, line 8: it checks the result queue
/// periodically), so a result does not wait for the whole BA. It must not touch `problem`.
/// Returning false aborts the solve (a newer loop aborts the global BA): `problem` then keeps the
/// caller's values and `aborted` is set.
BaResult SolveBundleAdjustment(const camera::CameraModel& camera, BaProblem* problem,
                               const BaOptions& options = {},
                               const std::function<bool()>& between_iterations = {});

}  // namespace dspslam::optim
