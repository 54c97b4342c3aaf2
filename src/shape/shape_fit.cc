#include "shape/shape_fit.h"

#include <cmath>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>

#include "core/timing.h"
#include "shape/decoder_training.h"
#include "shape/sdf_samples.h"
#include "shape/shape_metrics.h"
#include "shape/shape_model.h"

namespace dspslam::shape {

using geometry::SE3;
using geometry::Sim3;

TruthShape TruthFromFamily(const ShapeFamily& family, std::uint64_t seed, int mesh_resolution) {
  TruthShape t;
  t.name = family.name() + " seed " + std::to_string(seed);
  ParametricShape shape = family.Build(family.Sample(seed));
  t.box = shape.Box();
  t.mesh = shape.ToMesh(mesh_resolution);
  t.family_shape = shape;
  t.distance = [shape](const Vec3& p) { return shape.Sdf(p); };
  return t;
}

TruthShape TruthFromMesh(const Mesh& mesh_in, const std::string& name) {
  if (mesh_in.empty()) throw std::invalid_argument("TruthFromMesh: the mesh has no triangles");
  TruthShape t;
  t.name = name;
  const Eigen::AlignedBox3d bounds = MeshBounds(mesh_in);
  const Eigen::Vector3f c = bounds.center().cast<float>();
  t.mesh = mesh_in;
  for (Eigen::Vector3f& v : t.mesh.vertices) v -= c;
  t.box = MeshBounds(t.mesh);
  auto sdf = std::make_shared<MeshSdf>(t.mesh);
  // Ray casting needs only |distance|; the sign test would cost more than the distance.
  t.distance = [sdf](const Vec3& p) { return sdf->UnsignedDistance(p); };
  return t;
}

void ShapeFitOptions::Check() const {
  auto fail = [](const std::string& field, const std::string& what) {
    throw std::invalid_argument("ShapeFitOptions." + field + ": " + what);
  };
  if (!(min_depth_diagonals > 0.0 && max_depth_diagonals >= min_depth_diagonals)) {
    fail("min/max_depth_diagonals", "need 0 < min <= max");
  }
  if (!(max_lateral_ratio >= 0.0)) fail("max_lateral_ratio", "must be >= 0");
  if (!(perturb_m >= 0.0)) fail("perturb_m", "must be >= 0");
  if (!(perturb_scale >= 0.0 && perturb_scale < 0.9)) fail("perturb_scale", "must be in [0, 0.9)");
  if (full_samples < 100) fail("full_samples", "must be >= 100");
  if (mesh_resolution < 8) fail("mesh_resolution", "must be >= 8");
  if (metric_samples < 100) fail("metric_samples", "must be >= 100");
  view.Check();
  if (optimizer) optimizer->Check();
}

namespace {

Mesh ScaleMesh(const Mesh& mesh, double s) {
  return TransformMesh(mesh, Sim3(geometry::Mat3::Identity(), Vec3::Zero(), s));
}

void FillShapeMetrics(const Mesh& fitted_obj, const TruthShape& truth,
                      const ShapeFitOptions& options, ShapeFitReport* report) {
  report->diagonal_m = truth.box.diagonal().norm();
  if (fitted_obj.empty()) {
    report->chamfer_m = report->chamfer_placed_m = truth.box.diagonal().norm();
    report->chamfer_percent = report->chamfer_placed_percent = 100.0;
    return;
  }
  ShapeMetricsOptions mo;
  mo.num_samples = options.metric_samples;
  mo.seed = options.seed;
  const ShapeComparison c = CompareMeshes(fitted_obj, truth.mesh, mo);
  report->chamfer_m = c.chamfer.chamfer;
  report->chamfer_percent = 100.0 * c.chamfer.chamfer / report->diagonal_m;
  report->fscore = c.fscore.fscore;
  report->fscore_threshold_m = c.fscore.threshold;
}

}  // namespace

ShapeFitReport FitFullView(const SdfDecoder& decoder, const TruthShape& truth,
                           const ShapeFitOptions& options) {
  options.Check();
  ShapeFitReport report;
  report.shape = truth.name;
  report.view = "full";
  SdfSampleOptions so;
  so.num_samples = options.full_samples;
  const SdfSamples samples = truth.family_shape
                                 ? SampleShapeSdf(*truth.family_shape, so, options.seed)
                                 : SampleMeshSdf(truth.mesh, so, options.seed);
  const Eigen::VectorXf code0 =
      options.use_mean_code ? decoder.mean_code() : Eigen::VectorXf::Zero(decoder.code_size());
  const SdfFitResult fit = FitCodeToSdfSamples(decoder, samples, {}, &code0);
  report.fit_ms = fit.time_ms;
  report.iterations = fit.iterations;
  report.energy = fit.loss;
  report.points = static_cast<int>(samples.size());
  const core::Timer mesh_timer;
  const Mesh mesh_norm = DecoderMesh(decoder, fit.code, options.mesh_resolution);
  report.mesh_ms = mesh_timer.ElapsedMs();
  report.fitted_mesh = DenormaliseMesh(mesh_norm, samples.normalisation);
  FillShapeMetrics(report.fitted_mesh, truth, options, &report);
  report.chamfer_placed_m = report.chamfer_m;
  report.chamfer_placed_percent = report.chamfer_percent;
  return report;
}

ShapeFitReport FitSingleView(const SdfDecoder& decoder, const TruthShape& truth,
                             const ShapeFitOptions& options) {
  options.Check();
  const double kPi = std::numbers::pi;
  ShapeFitReport report;
  report.shape = truth.name;
  report.view = "single";
  DeterministicRng rng(DeriveSeed(options.seed, 0x5f17));
  // Scene: the object on the ground in front of a level camera (y down, ground at +height).
  const Vec3 dims = truth.box.sizes();
  const Vec3 up(0.0, -1.0, 0.0), forward(0.0, 0.0, 1.0);
  const double diagonal = dims.norm();
  const double depth =
      diagonal * rng.Uniform(options.min_depth_diagonals, options.max_depth_diagonals);
  const double lateral = depth * rng.Uniform(-options.max_lateral_ratio, options.max_lateral_ratio);
  const double yaw = options.yaw_deg ? *options.yaw_deg * kPi / 180.0 : rng.Uniform(0.0, 2.0 * kPi);
  const Vec3 center(lateral, options.camera_height_m - 0.5 * dims.z(), depth);
  const SE3 T_cam_obj = BoxPoseFromYaw(center, yaw, up, forward);
  LidarViewOptions vo = options.view;
  vo.seed = DeriveSeed(options.seed, 0x11da7);
  const SimulatedView view = SimulateView(truth.distance, truth.box, T_cam_obj, vo);
  ShapeProblem problem;
  problem.observations.push_back(view.observation);
  problem.up_ref = up;
  report.points = static_cast<int>(view.observation.points.size());
  report.rays = static_cast<int>(view.observation.rays.size());

  // Perturbed box.
  const double theta = rng.Uniform(0.0, 2.0 * kPi);
  const Vec3 dt = options.perturb_m * Vec3(std::cos(theta), 0.0, std::sin(theta));
  const double dyaw = (rng.Uniform() < 0.5 ? -1.0 : 1.0) * options.perturb_yaw_deg * kPi / 180.0;
  const double dscale = (rng.Uniform() < 0.5 ? -1.0 : 1.0) * options.perturb_scale;
  ObjectBox box;
  box.T_ref_box = BoxPoseFromYaw(center + dt, yaw + dyaw, up, forward);
  box.dimensions = dims * (1.0 + dscale);

  const DecoderShapeModel model(decoder);
  const Eigen::VectorXf code0 =
      options.use_mean_code ? decoder.mean_code() : Eigen::VectorXf::Zero(decoder.code_size());
  const ShapeOptimizer optimizer(options.optimizer ? *options.optimizer
                                                   : DefaultShapeOptimizerOptions(decoder));
  const ShapeResult result = optimizer.OptimizeFromBox(model, problem, box, code0);
  report.fit_ms = result.time_ms;
  report.iterations = result.iterations;
  report.energy = result.energy;
  report.flipped = result.flipped;
  const PoseError e = ComputePoseError(result.T_ref_obj(), T_cam_obj, up);
  report.translation_error_m = e.translation_m;
  report.translation_error_obj = T_cam_obj.Inverse() * result.T_ref_obj().translation();
  report.yaw_error_deg = e.yaw_rad * 180.0 / kPi;
  report.scale_error = std::abs(result.scale / (0.5 * dims.norm()) - 1.0);

  const core::Timer mesh_timer;
  const Mesh mesh_norm = DecoderMesh(decoder, result.code, options.mesh_resolution);
  report.mesh_ms = mesh_timer.ElapsedMs();
  FillShapeMetrics(ScaleMesh(mesh_norm, result.scale), truth, options, &report);
  // Placed: the fitted mesh where the optimiser put it, seen from the truth's object frame.
  const Sim3 T_objtrue_objnorm = Sim3(T_cam_obj.Inverse()) * result.T_ref_objnorm();
  report.fitted_mesh = TransformMesh(mesh_norm, T_objtrue_objnorm);
  if (!report.fitted_mesh.empty()) {
    ShapeMetricsOptions mo;
    mo.num_samples = options.metric_samples;
    mo.seed = options.seed;
    const ShapeComparison c = CompareMeshes(report.fitted_mesh, truth.mesh, mo);
    report.chamfer_placed_m = c.chamfer.chamfer;
    report.chamfer_placed_percent = 100.0 * c.chamfer.chamfer / report.diagonal_m;
  }
  return report;
}

}  // namespace dspslam::shape
