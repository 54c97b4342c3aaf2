#pragma once
// DSP-SLAM's joint object pose and shape optimisation (REFERENCE §5; paper, "Class-Specific
// Shape Reconstruction"), written against the ShapeModel interface (shape_model.h) so that it
// runs on a learned decoder (DecoderShapeModel) or on an analytic model in tests.
//
// Unknowns: the pose T_obj_ref ∈ Sim(3), mapping the reference frame "ref" into the
// *normalised* object frame (box_init.h; its scale is 1 / s, s = metres per normalised unit),
// and the shape code z. "ref" is the camera for a single view; with several views it is the
// world, and every observation carries its camera pose T_ref_cam. Updates are on the left,
// T ← Exp(δ) T with δ = (ρ, φ, σ) (Sim3::Exp), z ← z + Δz.
//
// Energy (all residuals in metres, each data term the mean over its residuals):
//   E = k1 · mean_i ρ_0.20(r_render,i) + k2 · mean_j ρ_0.025(r_surface,j)
//       + (k3 / 2) (z − μ)ᵀ P (z − μ) + (k4 / 2) |R_obj_refᵀ e_z − up_ref|²
//       + (k_s / 2) dz(log s − log s_box, log 1.2)² + (k_ψ / 2) dz(ψ, 15°)²
// with ρ_h the Huber function (ρ(r) = r²/2 for |r| ≤ h, h (|r| − h/2) beyond), the surface and
// render residuals of render_term.h, DSP-SLAM's code prior (μ = 0, P = I; with a decoder's
// training codes DefaultShapeOptimizerOptions(decoder) uses their mean and whitening), a
// gravity prior that aligns the object's up axis with the
// given up direction of the reference frame (the camera's −y for a level camera), and two box
// priors with dead zones (dz(x, w) = 0 for |x| ≤ w, |x| − w beyond): the scale may leave the
// box's by 20 % and the yaw ψ by 15° for free; beyond that they are pulled back. They are not
// in DSP-SLAM; they stop the rare fits that run away (a pedestrian grown 3×, a bus turned 90°
// when seen end-on) and cost nothing otherwise (docs/shape_optimizer.md has the measurements).
// Weights k1 = 1, k2 = 100, k3 = 0.25, k4 = 1e7 are DSP-SLAM's KITTI values (k4 makes the
// gravity prior a constraint: roll and pitch stay those of the box); per-class values:
// DefaultShapeOptimizerOptions.
//
// Solver: Levenberg-Marquardt on the 7 + code_size unknowns with analytic Jacobians: normal
// equations (Huber by iteratively reweighted least squares), LDLT, damping D + μ diag(H) with
// a small fixed D (0.01 on pose and scale; DSP-SLAM's 1 slowed convergence several-fold with
// our metric residuals) and μ adapted: a step is accepted only if it lowers E; μ starts at 0
// (plain Gauss-Newton), becomes 0.1 and grows ×10 after each rejected step, shrinks ×10 after
// an accepted one. One iteration = one evaluation of residuals and Jacobians. The render
// samples are placed around the initial pose and moved only when the object centre has moved
// by more than a quarter of its scale, so E is one fixed function during the run and the
// acceptance test is exact.
//
// Initialisation from a 3D box: rotation and centre from the box, s = half the box diagonal
// (our decoders' normalisation) times box_scale_factor, z = the given code (the decoder's mean
// code; zero by default). The 180° flip check runs flip_check_iterations from the box and from
// the box turned by π about up and continues from the flipped one only if its energy is lower
// by flip_margin (near-symmetric shapes fit both ways about equally well); the box priors of
// the flipped candidate are centred on the flipped box.
//
// Pose-only refinement (later keyframes): code fixed, surface term with the gravity and box
// priors, refine_iterations iterations; points with |r| > refine_outlier_m at the initial pose
// are dropped first.
//
// Thread-safety: a ShapeOptimizer is immutable and may be shared; each call keeps its scratch
// state locally. The ShapeModel must not be shared between threads (shape_model.h).
#include <optional>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "geometry/se3.h"
#include "geometry/sim3.h"
#include "geometry/types.h"
#include "shape/box_init.h"
#include "shape/render_term.h"
#include "shape/shape_model.h"

namespace dspslam::shape {

/// What one camera saw of an object.
struct ShapeObservation {
  geometry::SE3 T_ref_cam;     ///< camera → ref (identity when the camera is the reference)
  std::vector<Vec3> points;    ///< LiDAR points on the object, camera frame (m)
  std::vector<DepthRay> rays;  ///< mask (foreground) and background rays, camera frame
};

/// All observations of one object.
struct ShapeProblem {
  std::vector<ShapeObservation> observations;
  Vec3 up_ref = Vec3(0.0, -1.0, 0.0);  ///< up direction in ref (camera: −y); need not be unit
};

/// Per-class settings of the optimiser (DESIGN §6: `Class.<name>.*`).
struct ShapeOptimizerOptions {
  // Energy.
  double k_render = 1.0;            ///< k1, render term weight
  double k_surface = 100.0;         ///< k2, surface term weight
  double k_code = 0.25;             ///< k3, code prior (k3 / 2) |z|²
  Eigen::VectorXf code_mean;        ///< centre μ of the code prior; empty = 0
  Eigen::MatrixXd code_precision;   ///< P of (k3/2)(z − μ)ᵀ P (z − μ); empty = identity
  double k_gravity = 1e7;           ///< k4, gravity prior; 0 disables it
  double k_scale = 10.0;            ///< scale prior weight (see scale_tolerance); 0 = off
  double scale_tolerance = 0.2;     ///< scale prior: free while |log(s / s_box)| ≤ log(1 + tol)
  double k_yaw = 10.0;              ///< yaw prior weight (see yaw_tolerance_deg); 0 = off
  double yaw_tolerance_deg = 15.0;  ///< yaw prior: free within ± this of the box's yaw
  double huber_render_m = 0.20;     ///< Huber width of the render residuals (m)
  double huber_surface_m = 0.025;   ///< Huber width of the surface residuals (m)
  RenderTermOptions render;         ///< samples, band, clamp (render_term.h)
  // Solver.
  int iterations = 10;           ///< evaluations after the initial one (accepted or not)
  double damping_pose = 0.01;    ///< fixed damping on the 6 rigid pose unknowns
  double damping_scale = 0.01;   ///< fixed damping on log scale
  double damping_code = 0.0;     ///< fixed damping on the code
  bool adaptive_damping = true;  ///< LM acceptance test; false: take every step (DSP-SLAM)
  double min_scale_m = 0.05;     ///< steps that would shrink s below this are rejected
  // Box initialisation.
  double box_scale_factor = 1.0;  ///< s = factor × half box diagonal
  bool flip_check = true;         ///< try yaw and yaw + π
  int flip_check_iterations = 3;  ///< iterations of each candidate before choosing
  double flip_margin = 0.5;       ///< the flipped box wins if E_flip < (1 − margin) E_box
  // Pose-only refinement.
  int refine_iterations = 5;       ///< iterations of RefinePose
  double refine_outlier_m = 0.05;  ///< points with |SDF| above this at the start are dropped
  bool refine_scale = true;        ///< RefinePose also estimates the scale (else 6 DoF)
  /// Throws std::invalid_argument naming the field.
  void Check() const;
};

/// The defaults for a class: ShapeOptimizerOptions{} with the per-class values measured on the
/// shipped decoders (docs/shape_optimizer.md): "car" and "bus" clamp render residuals at 1 m
/// instead of 0.3 m (fewer fits stuck with the box slid along its length), "bus" has k_code 0.1
/// (its shapes are far from the mean code more often), "pedestrian" skips the flip check (front
/// and back fit about equally well, so the check picks at random) and has a surface Huber width
/// of 0.1 m (yaw error 3° instead of 4.5°). Unknown classes get the plain defaults. Settings
/// files (`Class.<name>.*`) override these.
ShapeOptimizerOptions DefaultShapeOptimizerOptions(std::string_view class_name);
/// The same for a decoder's class, plus what the decoder file knows: the render term's bounding
/// box from the mean training box (1.6 × its half extents: the largest of 300 held-out family
/// shapes per class reaches 1.51 × the mean along one axis; ~11 % fewer evaluations) and, when
/// the file holds more training codes than code dimensions, a code prior centred at their mean
/// and whitened by their covariance Σ: P = σ̄² (Σ + 0.01 σ̄² I)⁻¹ with σ̄² = tr Σ / C, k3 = 0.1
/// (held-out single-view pose error: car 0.15 → 0.11 m, motorcycle 0.068 → 0.052 m,
/// pedestrian 0.058 → 0.040 m; bus unchanged).
ShapeOptimizerOptions DefaultShapeOptimizerOptions(const SdfDecoder& decoder);

/// Energy split by term (each as it enters E).
struct ShapeCosts {
  double render = 0.0;
  double surface = 0.0;
  double code = 0.0;
  double gravity = 0.0;
  double scale = 0.0;  ///< box prior on the scale
  double yaw = 0.0;    ///< box prior on the yaw
  double total() const { return render + surface + code + gravity + scale + yaw; }
};

struct ShapeResult {
  geometry::Sim3 T_obj_ref;  ///< ref → normalised object frame
  Eigen::VectorXf code;
  double scale = 1.0;  ///< s, metres per normalised unit
  double initial_energy = 0.0;
  double energy = 0.0;  ///< final E
  ShapeCosts costs;     ///< final E by term
  int iterations = 0;   ///< evaluations after the initial one
  int accepted_steps = 0;
  bool flipped = false;      ///< the flip check chose the box turned by π
  int num_points = 0;        ///< surface residuals used
  int num_rays = 0;          ///< render residuals used
  long sdf_evaluations = 0;  ///< model points evaluated (forward and with gradients)
  double time_ms = 0.0;

  /// Metric object pose T_ref_obj (rigid part) and the Sim3 normalised object → ref.
  geometry::SE3 T_ref_obj() const { return MetricPose(T_obj_ref); }
  geometry::Sim3 T_ref_objnorm() const { return T_obj_ref.Inverse(); }
};

/// Residuals, Jacobians and normal equations at one point (exposed for tests and tools).
struct ShapeLinearization {
  ShapeCosts costs;
  Eigen::VectorXd surface_residuals, render_residuals;
  Eigen::MatrixXd surface_jacobian, render_jacobian;  ///< rows × (7 + code size)
  Eigen::MatrixXd H;                                  ///< Gauss-Newton Hessian of E (weighted)
  Eigen::VectorXd g;                                  ///< gradient of E
};

class ShapeOptimizer {
 public:
  explicit ShapeOptimizer(ShapeOptimizerOptions options = {});
  const ShapeOptimizerOptions& options() const { return options_; }

  /// Joint pose and shape optimisation from a given pose and code.
  ShapeResult Optimize(const ShapeModel& model, const ShapeProblem& problem,
                       const geometry::Sim3& T_obj_ref, const Eigen::VectorXf& code) const;

  /// Initialisation from a 3D box (with the flip check when enabled), then Optimize.
  /// code: initial code (default zero).
  ShapeResult OptimizeFromBox(const ShapeModel& model, const ShapeProblem& problem,
                              const ObjectBox& box,
                              const std::optional<Eigen::VectorXf>& code = std::nullopt) const;

  /// Pose-only refinement with the code fixed (surface term and gravity prior).
  ShapeResult RefinePose(const ShapeModel& model, const ShapeProblem& problem,
                         const geometry::Sim3& T_obj_ref, const Eigen::VectorXf& code) const;

  /// Energy, residuals and Jacobians at (T_obj_ref, code), with the render samples placed at
  /// `T_samples` (usually T_obj_ref itself).
  ShapeLinearization Linearize(const ShapeModel& model, const ShapeProblem& problem,
                               const geometry::Sim3& T_obj_ref, const Eigen::VectorXf& code,
                               const geometry::Sim3& T_samples) const;

 private:
  ShapeOptimizerOptions options_;
};

/// Options of FitCodeToSamples.
struct CodeFitOptions {
  int iterations = 20;       ///< LM iterations
  double clamp = 0.1;        ///< DeepSDF's clamp δ on predicted and target SDF (normalised)
  double code_prior = 1e-4;  ///< λ: E = mean (r²) / 2 + (λ / 2) |z|²
  void Check() const;        ///< throws std::invalid_argument
};

struct CodeFitResult {
  Eigen::VectorXf code;
  double initial_energy = 0.0;
  double energy = 0.0;
  double rms = 0.0;  ///< RMS of the clamped residuals (normalised units)
  int iterations = 0;
  double time_ms = 0.0;
};

/// Code-only fit to SDF samples given in the normalised object frame (the full-view fit):
/// residual clamp(SDF(x; z), ±δ) − clamp(target, ±δ), Levenberg-Marquardt from `code`.
CodeFitResult FitCodeToSamples(const ShapeModel& model, const Eigen::Matrix3Xf& points,
                               const Eigen::VectorXf& sdf, const Eigen::VectorXf& code,
                               const CodeFitOptions& options = {});

}  // namespace dspslam::shape
