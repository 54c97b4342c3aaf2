#pragma once
// Evaluation of a class decoder on a known shape (what `dspslam shape fit` and `shape eval`
// run, and the per-class tests): fit the decoder to the shape, mesh the result and compare it
// with the truth.
//
//   full view:   dense SDF samples of the shape at its known pose and scale (sdf_samples.h),
//                code-only fit (FitCodeToSdfSamples, decoder_training.h);
//   single view: the shape placed in front of a level camera with a LiDAR (lidar_view.h);
//                the optimiser (shape_optimizer.h) starts from the true 3D box perturbed by
//                perturb_m (ground plane, random direction), perturb_yaw_deg (random sign)
//                and perturb_scale (dimensions × (1 ± perturb_scale)), with the flip check.
//
// Metrics (shape_metrics.h): two-sided mean Chamfer distance (metres, not squared) and F-score
// at 1 % of the largest box dimension of the truth. `chamfer` compares shapes in their own
// object frames (the fitted mesh at its estimated scale, centred at its estimated centre — the
// shape error alone); `chamfer_placed` compares them where they are in the camera frame (shape
// and pose error together). Pose error: distance of the centres and heading difference.
#include <cstdint>
#include <optional>
#include <string>

#include "shape/box_init.h"
#include "shape/lidar_view.h"
#include "shape/mesh.h"
#include "shape/sdf_decoder.h"
#include "shape/shape_family.h"
#include "shape/shape_optimizer.h"

namespace dspslam::shape {

/// A ground-truth shape in its object frame (DESIGN §5: origin at the box centre, metres).
struct TruthShape {
  std::string name;                             ///< "car seed 1000000", a file name
  PointDistance distance;                       ///< signed (or unsigned) distance, object frame
  Eigen::AlignedBox3d box;                      ///< tight box, centred at the origin
  Mesh mesh;                                    ///< reference surface for the metrics
  std::optional<ParametricShape> family_shape;  ///< set for family shapes (exact SDF samples)
};

/// A family shape (mesh at `mesh_resolution`).
TruthShape TruthFromFamily(const ShapeFamily& family, std::uint64_t seed,
                           int mesh_resolution = 128);
/// A mesh in the object frame's axes (x forward, y left, z up), moved so that the centre of its
/// tight box is the origin. Throws std::invalid_argument for a mesh without triangles.
TruthShape TruthFromMesh(const Mesh& mesh, const std::string& name);

struct ShapeFitOptions {
  // Scene of the single view (seeded per shape).
  double camera_height_m = 1.65;  ///< level camera above the ground (KITTI)
  /// Object centre depth, uniform in [min, max] × the truth's box diagonal (a car of 4.9 m:
  /// 7.8–13.7 m; a bus of 13 m: 21–36 m), so every class fills a similar part of the image.
  double min_depth_diagonals = 1.6;
  double max_depth_diagonals = 2.8;
  double max_lateral_ratio = 0.25;  ///< |x| of the centre ≤ ratio × depth (inside the image)
  std::optional<double> yaw_deg;    ///< heading (deg); default uniform in [0, 360)
  // Box perturbation.
  double perturb_m = 0.3;         ///< centre offset in the ground plane (m)
  double perturb_yaw_deg = 10.0;  ///< yaw offset (deg, random sign)
  double perturb_scale = 0.1;     ///< relative size error (random sign)
  std::uint64_t seed = 0;         ///< scene, perturbation and noise seed
  LidarViewOptions view;          ///< sensors
  /// Single-view optimisation; default DefaultShapeOptimizerOptions(decoder).
  std::optional<ShapeOptimizerOptions> optimizer;
  bool use_mean_code = true;  ///< start from the decoder's mean code (else zeros)
  // Full view.
  int full_samples = 25000;  ///< dense SDF samples
  // Metrics.
  int mesh_resolution = 64;    ///< decoder marching cubes over [−1.05, 1.05]³
  int metric_samples = 20000;  ///< points sampled on each mesh
  void Check() const;          ///< throws std::invalid_argument
};

struct ShapeFitReport {
  std::string shape;              ///< TruthShape::name
  std::string view;               ///< "full" or "single"
  double diagonal_m = 0.0;        ///< box diagonal of the truth
  double chamfer_m = 0.0;         ///< shape only (own object frames)
  double chamfer_percent = 0.0;   ///< of the diagonal
  double chamfer_placed_m = 0.0;  ///< in the camera frame (single view; = chamfer_m for full)
  double chamfer_placed_percent = 0.0;
  double fscore = 0.0;  ///< shape only, at fscore_threshold_m
  double fscore_threshold_m = 0.0;
  double translation_error_m = 0.0;           ///< single view
  Vec3 translation_error_obj = Vec3::Zero();  ///< estimated − true centre in the true object
                                              ///< frame (along length, width, height)
  double yaw_error_deg = 0.0;                 ///< single view
  double scale_error = 0.0;                   ///< |s_est / s_true − 1| (single view)
  bool flipped = false;                       ///< the flip check chose yaw + π
  int points = 0;                             ///< LiDAR points / SDF samples used
  int rays = 0;                               ///< render rays (single view)
  int iterations = 0;
  double energy = 0.0;   ///< final optimiser energy / fit loss
  double fit_ms = 0.0;   ///< optimisation time
  double mesh_ms = 0.0;  ///< decoder mesh extraction time
  Mesh fitted_mesh;      ///< the fitted mesh in the truth's object frame (metres)
};

/// Full-view fit: dense samples at the known pose and scale, code-only fit.
ShapeFitReport FitFullView(const SdfDecoder& decoder, const TruthShape& truth,
                           const ShapeFitOptions& options = {});
/// Single-view fit from a perturbed box (see the file comment).
ShapeFitReport FitSingleView(const SdfDecoder& decoder, const TruthShape& truth,
                             const ShapeFitOptions& options = {});

}  // namespace dspslam::shape
