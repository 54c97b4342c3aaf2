#pragma once
// The two data terms of DSP-SLAM's shape and pose energy (REFERENCE §5), with their residuals
// and analytic Jacobians with respect to the pose perturbation δ = (ρ, φ, σ) of
// T_obj_ref ∈ Sim(3) (left update Exp(δ) · T, ref → normalised object frame; box_init.h) and
// the shape code z. Jacobian columns: 0–6 = δ, 7… = z.
//
//   SurfaceTerm: r_i = s · SDF(T_obj_ref p_i; z) (metres; s = 1 / T_obj_ref.scale() metres per
//     normalised unit) on the object's LiDAR points p_i (the surface, target 0).
//   RenderTerm: one residual per camera ray through the object's mask (foreground, observed
//     depth = the LiDAR depth of the ray) or through a pixel of its 2D box outside the mask
//     (background, observed depth = 1.1 d_max). K depth samples d_k evenly over
//     [t_z − s, t_z + s] (t_z: z-depth of the object centre in the ray's camera); occupancy
//     o_k = clamp(0.5 − SDF_k / (2 band), 0, 1) with SDF and band in normalised units (band
//     0.01: DSP-SLAM's cut-off); termination probabilities φ_k = o_k Π_{j<k}(1 − o_j) and a
//     terminal bin Π_j (1 − o_j) at d_K = 1.1 d_max (d_max = t_z + s); rendered depth
//     d̂ = Σ φ_k d_k (by default a termination at sample k counts at d_k − Δ/2, Δ the spacing:
//     centred_bins); residual r = clamp(d_obs − d̂, ±0.3 m). All depths are z-depths in the
//     ray's camera: rays are pixel unprojections (x, y, 1), a sample at depth d is d · (x, y, 1).
//
// Render Jacobian (division-free): with transmittance T_m = Π_{j<m}(1 − o_j) and R_m the
// expected depth of the rest of the ray after sample m (R_m = o_{m+1} d_{m+1} +
// (1 − o_{m+1}) R_{m+1}, R_last = d_K), ∂d̂/∂o_m = T_m (d_m − R_m); ∂o_m/∂SDF = −1 / (2 band)
// inside the band and 0 outside; ∂SDF/∂δ = ∇SDFᵀ [I | −[x]× | x] (Sim3::ActionJacobian) and
// ∂SDF/∂z from the model. A clamped residual has a zero Jacobian (its exact derivative);
// DSP-SLAM keeps the unclamped one instead (option jacobian_when_clamped).
//
// The sample depths are a function of the pose; they are placed explicitly (PlaceSamples, by
// the optimiser at the start of a run) and held fixed while residuals are evaluated, so the
// residual is a smooth function of (δ, z) and the Jacobian is its exact derivative (away from
// the band edges).
//
// Cost: only samples with 0 < o < 1 have a gradient, and samples after the first fully
// occupied one do not matter, so by default ("march") each ray is traversed front to back by
// batched sphere tracing over its samples: samples farther than bound_radius from the object
// centre (normalised) or outside bound_half_extents are taken as empty, a sample with SDF > band
// skips the following samples that lie within march_safety · (SDF − band) of it, and the ray stops
// at its first sample with o = 1. The decoder's point gradients are evaluated only for the band
// samples. With an SDF that never exceeds the distance to its surface this equals dense evaluation
// of all samples (march = false, DSP-SLAM's way) exactly; a learned decoder is close to that.
#include <vector>

#include <Eigen/Core>

#include "geometry/se3.h"
#include "geometry/sim3.h"
#include "geometry/types.h"
#include "shape/shape_model.h"

namespace dspslam::shape {

using geometry::Vec3;

/// One camera ray of the render term, in its camera's frame.
struct DepthRay {
  Vec3 direction = Vec3::UnitZ();  ///< pixel unprojection with z = 1: ((u − cx)/fx, (v − cy)/fy, 1)
  double depth = 0.0;       ///< observed z-depth (m) of a foreground ray; unused for background
  bool background = false;  ///< pixel of the 2D box outside the mask (observed: 1.1 d_max)
};

/// Surface term on LiDAR points (see the file comment).
class SurfaceTerm {
 public:
  void Clear();
  /// Adds points given in a camera frame; T_ref_cam: that camera → ref.
  void AddPoints(const std::vector<Vec3>& points_cam, const geometry::SE3& T_ref_cam);
  int size() const { return static_cast<int>(points_ref_.cols()); }
  const Eigen::Matrix3Xd& points_ref() const { return points_ref_; }
  /// Keeps the points with keep[i] (size() values).
  void Select(const std::vector<bool>& keep);

  /// residuals (size()) in metres; jacobian (size() × (7 + code size)) when non-null.
  void Evaluate(const ShapeModel& model, const geometry::Sim3& T_obj_ref,
                const Eigen::VectorXf& code, Eigen::VectorXd* residuals, Eigen::MatrixXd* jacobian);

 private:
  Eigen::Matrix3Xd points_ref_;
  Eigen::Matrix3Xf batch_;
  Eigen::VectorXf sdf_;
  Eigen::Matrix3Xf grad_point_;
  Eigen::MatrixXf grad_code_;
};

struct RenderTermOptions {
  int samples = 50;                ///< depth samples per ray (DSP-SLAM: 50)
  double range = 1.0;              ///< samples over [t_z − range·s, t_z + range·s]
  double band = 0.01;              ///< occupancy band half width, normalised SDF units
  double residual_clamp_m = 0.3;   ///< |d_obs − d̂| clamped to this (m)
  double background_factor = 1.1;  ///< terminal bin and background depth = factor · d_max
  /// Keep the Jacobian of clamped residuals (DSP-SLAM does). Off by default: the linearisation
  /// of a ray that misses is valid only inside the thin band, and Gauss-Newton steps built from
  /// it overshoot (measured on the single-view tests: 18 cm pose error instead of 2 cm).
  bool jacobian_when_clamped = false;
  bool march = true;          ///< sphere-trace the samples (false: evaluate all)
  double bound_radius = 1.1;  ///< march: samples beyond this normalised radius are empty
  /// march: samples outside the box [−h, h] (normalised object frame) are empty too; zero = no
  /// box. DefaultShapeOptimizerOptions(decoder) sets 1.6 × half the class's mean box.
  Eigen::Vector3d bound_half_extents = Eigen::Vector3d::Zero();
  double march_safety = 0.9;  ///< march: fraction of (SDF − band) that may be skipped
  double min_depth_m = 0.05;  ///< nearest sample depth (objects next to the camera)
  /// Count a termination at sample k at d_k − Δ/2 (Δ the sample spacing), the middle of the
  /// interval in which the surface was crossed; DSP-SLAM counts it at d_k, which renders every
  /// surface Δ/2 too far on average (≈ 4 cm for a car) and pulls objects towards the camera.
  bool centred_bins = true;
  void Check() const;  ///< throws std::invalid_argument naming the field
};

/// Work counters of the last RenderTerm::Evaluate.
struct RenderStats {
  long sdf_evaluations = 0;       ///< points passed to Evaluate (forward only)
  long gradient_evaluations = 0;  ///< points passed to EvaluateWithGradients
  int rounds = 0;                 ///< batched marching rounds
  int hits = 0;                   ///< rays that reached a fully occupied sample
};

/// Render term on mask and background rays (see the file comment).
class RenderTerm {
 public:
  explicit RenderTerm(RenderTermOptions options = {});
  const RenderTermOptions& options() const { return options_; }

  void Clear();
  /// Adds the rays of one camera; T_ref_cam: that camera → ref.
  void AddRays(const std::vector<DepthRay>& rays, const geometry::SE3& T_ref_cam);
  int size() const { return static_cast<int>(rays_.size()); }

  /// Places every ray's depth samples, terminal bin and background depth around the object at
  /// pose T_obj_ref; they stay fixed until the next call.
  void PlaceSamples(const geometry::Sim3& T_obj_ref);

  /// residuals (size(), metres, clamped); jacobian (size() × (7 + code size)) when non-null.
  /// Call PlaceSamples first.
  void Evaluate(const ShapeModel& model, const geometry::Sim3& T_obj_ref,
                const Eigen::VectorXf& code, Eigen::VectorXd* residuals, Eigen::MatrixXd* jacobian,
                RenderStats* stats = nullptr);

  /// Rendered depths d̂ of the last Evaluate (m).
  const Eigen::VectorXd& rendered_depths() const { return rendered_; }
  /// Observed depths (m) with the current sample placement (background: 1.1 d_max).
  Eigen::VectorXd ObservedDepths() const;

 private:
  struct Ray {
    Vec3 origin_ref;     ///< camera centre in ref
    Vec3 direction_ref;  ///< R_ref_cam (x, y, 1): a sample at z-depth d is origin + d · dir
    int camera = 0;      ///< index into cameras_
    double depth = 0.0;  ///< observed depth of a foreground ray
    bool background = false;
    // Placed by PlaceSamples:
    double d_min = 0.0, d_step = 0.0, d_terminal = 0.0, observed = 0.0;
  };
  struct Sample {
    int k = 0;         ///< sample index
    double occ = 0.0;  ///< occupancy o_k > 0
    int grad = -1;     ///< column in the gradient batch (band samples), or -1
  };

  RenderTermOptions options_;
  std::vector<geometry::SE3> cameras_;  ///< T_cam_ref of each added camera
  std::vector<Ray> rays_;
  std::vector<std::vector<Sample>> samples_;  ///< per ray, increasing k, only o > 0
  Eigen::VectorXd rendered_;
  // Scratch.
  Eigen::Matrix3Xf batch_;
  Eigen::VectorXf sdf_;
  Eigen::Matrix3Xf grad_point_;
  Eigen::MatrixXf grad_code_;
  std::vector<int> active_, next_active_, cursor_, last_;
};

}  // namespace dspslam::shape
