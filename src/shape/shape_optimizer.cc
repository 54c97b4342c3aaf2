#include "shape/shape_optimizer.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include <spdlog/spdlog.h>

#include <Eigen/LU>

#include "core/timing.h"
#include "geometry/so3.h"

namespace dspslam::shape {

using geometry::Mat3;
using geometry::Sim3;
using geometry::Vec7;

void ShapeOptimizerOptions::Check() const {
  auto fail = [](const std::string& field, const std::string& what) {
    throw std::invalid_argument("ShapeOptimizerOptions." + field + ": " + what);
  };
  if (!(k_render >= 0.0)) fail("k_render", "must be >= 0");
  if (!(k_surface >= 0.0)) fail("k_surface", "must be >= 0");
  if (!(k_code >= 0.0)) fail("k_code", "must be >= 0");
  if (code_precision.size() > 0 && code_precision.rows() != code_precision.cols()) {
    fail("code_precision", "must be square");
  }
  if (!(k_gravity >= 0.0)) fail("k_gravity", "must be >= 0");
  if (!(huber_render_m > 0.0)) fail("huber_render_m", "must be > 0");
  if (!(huber_surface_m > 0.0)) fail("huber_surface_m", "must be > 0");
  render.Check();
  if (iterations < 0) fail("iterations", "must be >= 0");
  if (!(damping_pose >= 0.0)) fail("damping_pose", "must be >= 0");
  if (!(damping_scale >= 0.0)) fail("damping_scale", "must be >= 0");
  if (!(damping_code >= 0.0)) fail("damping_code", "must be >= 0");
  if (!(min_scale_m > 0.0)) fail("min_scale_m", "must be > 0");
  if (!(box_scale_factor > 0.0)) fail("box_scale_factor", "must be > 0");
  if (flip_check_iterations < 0) fail("flip_check_iterations", "must be >= 0");
  if (!(flip_margin >= 0.0 && flip_margin < 1.0)) fail("flip_margin", "must be in [0, 1)");
  if (!(k_scale >= 0.0)) fail("k_scale", "must be >= 0");
  if (!(scale_tolerance >= 0.0)) fail("scale_tolerance", "must be >= 0");
  if (!(k_yaw >= 0.0)) fail("k_yaw", "must be >= 0");
  if (!(yaw_tolerance_deg >= 0.0)) fail("yaw_tolerance_deg", "must be >= 0");
  if (refine_iterations < 0) fail("refine_iterations", "must be >= 0");
  if (!(refine_outlier_m > 0.0)) fail("refine_outlier_m", "must be > 0");
}

void CodeFitOptions::Check() const {
  if (iterations < 0) throw std::invalid_argument("CodeFitOptions.iterations: must be >= 0");
  if (!(clamp > 0.0)) throw std::invalid_argument("CodeFitOptions.clamp: must be > 0");
  if (!(code_prior >= 0.0)) throw std::invalid_argument("CodeFitOptions.code_prior: must be >= 0");
}

ShapeOptimizerOptions DefaultShapeOptimizerOptions(std::string_view class_name) {
  ShapeOptimizerOptions o;
  if (class_name == "car" || class_name == "bus") o.render.residual_clamp_m = 1.0;
  if (class_name == "bus") o.k_code = 0.1;
  if (class_name == "pedestrian") {
    o.flip_check = false;
    o.huber_surface_m = 0.1;
  }
  return o;
}

ShapeOptimizerOptions DefaultShapeOptimizerOptions(const SdfDecoder& decoder) {
  ShapeOptimizerOptions o = DefaultShapeOptimizerOptions(decoder.class_name());
  const Eigen::Vector3d mean_box = decoder.info().mean_box.cast<double>();
  if ((mean_box.array() > 0.0).all()) o.render.bound_half_extents = 0.8 * mean_box;
  // Code prior from the training codes: centred at their mean, whitened by their covariance
  // (scaled to keep its average variance), with a weaker weight.
  const Eigen::MatrixXf& codes = decoder.info().training_codes;
  const Eigen::Index C = decoder.code_size();
  if (codes.rows() == C && codes.cols() > C) {
    const Eigen::VectorXd mean = codes.cast<double>().rowwise().mean();
    const Eigen::MatrixXd Z = codes.cast<double>().colwise() - mean;
    Eigen::MatrixXd cov = Z * Z.transpose() / static_cast<double>(codes.cols() - 1);
    const double mean_var = cov.trace() / static_cast<double>(C);
    if (mean_var > 0.0) {
      cov.diagonal().array() += 0.01 * mean_var;  // regularised: few codes per direction
      o.code_mean = mean.cast<float>();
      o.code_precision = mean_var * cov.inverse();
      o.k_code = 0.1;
    }
  }
  return o;
}

namespace {

double Huber(double r, double h) {
  const double a = std::abs(r);
  return a <= h ? 0.5 * r * r : h * (a - 0.5 * h);
}
double HuberWeight(double r, double h) {
  const double a = std::abs(r);
  return a <= h ? 1.0 : h / a;
}

// Adds the weighted data term k / N Σ ρ_h(r_i) to costs, H and g.
double AccumulateTerm(const Eigen::VectorXd& r, const Eigen::MatrixXd* J, double k, double h,
                      Eigen::MatrixXd* H, Eigen::VectorXd* g, Eigen::MatrixXd* scratch) {
  const Eigen::Index n = r.size();
  if (n == 0 || k == 0.0) return 0.0;
  const double scale = k / static_cast<double>(n);
  double cost = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) cost += Huber(r(i), h);
  if (J) {
    // H += Σ w_i J_iᵀ J_i (rank update with √w_i J_i), g += Σ w_i J_iᵀ r_i.
    scratch->resize(J->cols(), n);
    for (Eigen::Index i = 0; i < n; ++i) {
      const double w = scale * HuberWeight(r(i), h);
      scratch->col(i) = std::sqrt(w) * J->row(i).transpose();
      g->noalias() += (w * r(i)) * J->row(i).transpose();
    }
    H->selfadjointView<Eigen::Lower>().rankUpdate(*scratch);
  }
  return scale * cost;
}

// The optimisation state of one call: terms built from the problem, the unknowns that move,
// and evaluation of E with its normal equations.
class Solver {
 public:
  struct Eval {
    ShapeCosts costs;
    double energy = 0.0;
    Eigen::MatrixXd H;  // full (7 + C)², lower triangle valid until Symmetrize
    Eigen::VectorXd g;
  };

  Solver(const ShapeOptimizerOptions& options, const ShapeModel& model, const ShapeProblem& problem,
         bool use_render)
      : options_(options), model_(model), render_(options.render), use_render_(use_render) {
    for (const ShapeObservation& obs : problem.observations) {
      surface_.AddPoints(obs.points, obs.T_ref_cam);
      if (use_render_) render_.AddRays(obs.rays, obs.T_ref_cam);
    }
    const double n = problem.up_ref.norm();
    if (!(n > 0.0)) throw std::invalid_argument("ShapeProblem.up_ref must be non-zero");
    up_ = problem.up_ref / n;
    P_ = 7 + model.code_size();
    const Eigen::Index C = model.code_size();
    if (options.code_mean.size() != 0 && options.code_mean.size() != C) {
      throw std::invalid_argument("ShapeOptimizerOptions.code_mean: size differs from the code's");
    }
    if (options.code_precision.size() != 0 &&
        (options.code_precision.rows() != C || options.code_precision.cols() != C)) {
      throw std::invalid_argument("ShapeOptimizerOptions.code_precision: not code size squared");
    }
  }

  /// Centre of the box prior (scale and yaw): the initial box's pose T.
  void SetBoxPrior(const Sim3& T) {
    log_scale_prior_ = std::log(T.scale());
    R_prior_ = T.rotation();
  }

  SurfaceTerm& surface() { return surface_; }
  RenderTerm& render() { return render_; }
  int num_params() const { return P_; }
  long sdf_evaluations() const { return sdf_evaluations_; }

  void PlaceSamples(const Sim3& T) {
    if (use_render_) render_.PlaceSamples(T);
    placed_center_ = T.Inverse().translation();
  }
  // True when the object centre moved by more than a quarter of its scale since placement.
  bool NeedsNewSamples(const Sim3& T) const {
    return use_render_ && render_.size() > 0 &&
           (T.Inverse().translation() - placed_center_).norm() > 0.25 / T.scale();
  }

  void Evaluate(const Sim3& T, const Eigen::VectorXf& z, bool jacobians, Eval* e) {
    Eigen::MatrixXd* Js = jacobians ? &Js_ : nullptr;
    Eigen::MatrixXd* Jr = jacobians ? &Jr_ : nullptr;
    surface_.Evaluate(model_, T, z, &rs_, Js);
    sdf_evaluations_ += surface_.size();
    if (use_render_ && render_.size() > 0) {
      RenderStats st;
      render_.Evaluate(model_, T, z, &rr_, Jr, &st);
      sdf_evaluations_ += st.sdf_evaluations + st.gradient_evaluations;
    } else {
      rr_.resize(0);
      Jr_.resize(0, P_);
    }
    if (jacobians) {
      e->H.setZero(P_, P_);
      e->g.setZero(P_);
    }
    Eigen::MatrixXd* H = jacobians ? &e->H : nullptr;
    Eigen::VectorXd* g = jacobians ? &e->g : nullptr;
    e->costs.surface =
        AccumulateTerm(rs_, Js, options_.k_surface, options_.huber_surface_m, H, g, &scratch_);
    e->costs.render = use_render_ ? AccumulateTerm(rr_, Jr, options_.k_render,
                                                   options_.huber_render_m, H, g, &scratch_)
                                  : 0.0;
    // Code prior (k3 / 2) |z|².
    // Code prior (k3 / 2) (z − μ)ᵀ P (z − μ) (μ = 0, P = I unless given).
    Eigen::VectorXd zd = z.cast<double>();
    if (options_.code_mean.size() == zd.size()) zd -= options_.code_mean.cast<double>();
    const bool precision = options_.code_precision.rows() == zd.size();
    if (precision) {
      const Eigen::VectorXd Pz = options_.code_precision * zd;
      e->costs.code = 0.5 * options_.k_code * zd.dot(Pz);
      if (jacobians) {
        e->H.bottomRightCorner(P_ - 7, P_ - 7) += options_.k_code * options_.code_precision;
        e->g.tail(P_ - 7) += options_.k_code * Pz;
      }
    } else {
      e->costs.code = 0.5 * options_.k_code * zd.squaredNorm();
      if (jacobians) {
        e->H.diagonal().tail(P_ - 7).array() += options_.k_code;
        e->g.tail(P_ - 7) += options_.k_code * zd;
      }
    }
    // Gravity prior (k4 / 2) |Rᵀ e_z − up|²; d(Rᵀ e_z)/dφ = Rᵀ [e_z]×.
    e->costs.gravity = 0.0;
    if (options_.k_gravity > 0.0) {
      const Mat3& R = T.rotation();
      const Vec3 r = R.transpose().col(2) - up_;
      e->costs.gravity = 0.5 * options_.k_gravity * r.squaredNorm();
      if (jacobians) {
        const Mat3 Jg = R.transpose() * geometry::Hat(Vec3::UnitZ());
        e->H.block<3, 3>(3, 3) += options_.k_gravity * (Jg.transpose() * Jg);
        e->g.segment<3>(3) += options_.k_gravity * (Jg.transpose() * r);
      }
    }
    // Scale prior (k_s / 2) r², r = |log s − log s_box| beyond log(1 + tolerance) (0 within);
    // σ = log T.scale() = −log s moves with δσ.
    e->costs.scale = 0.0;
    const double d = std::log(T.scale()) - log_scale_prior_;
    const double dead = std::log1p(options_.scale_tolerance);
    if (options_.k_scale > 0.0 && std::abs(d) > dead) {
      const double r = d > 0.0 ? d - dead : d + dead;
      e->costs.scale = 0.5 * options_.k_scale * r * r;
      if (jacobians) {
        e->H(6, 6) += options_.k_scale;
        e->g(6) += options_.k_scale * r;
      }
    }
    // Yaw prior (k_yaw / 2) r², r = |ψ| beyond yaw_tolerance (0 within), ψ the rotation of the
    // object about its up axis relative to the box (R_obj_ref R_box_refᵀ = Rz(ψ) when upright;
    // dψ/dφ_z = 1 for the left update).
    e->costs.yaw = 0.0;
    if (options_.k_yaw > 0.0) {
      const Mat3 R_rel = T.rotation() * R_prior_.transpose();
      const double psi = std::atan2(R_rel(1, 0), R_rel(0, 0));
      const double tol = options_.yaw_tolerance_deg * std::numbers::pi / 180.0;
      if (std::abs(psi) > tol) {
        const double r = psi > 0.0 ? psi - tol : psi + tol;
        e->costs.yaw = 0.5 * options_.k_yaw * r * r;
        if (jacobians) {
          e->H(5, 5) += options_.k_yaw;
          e->g(5) += options_.k_yaw * r;
        }
      }
    }
    e->energy = e->costs.total();
    if (jacobians) {
      // rankUpdate filled the lower triangle; the priors added symmetric blocks.
      e->H.triangularView<Eigen::StrictlyUpper>() = e->H.transpose();
    }
  }

  const Eigen::VectorXd& surface_residuals() const { return rs_; }
  const Eigen::VectorXd& render_residuals() const { return rr_; }
  const Eigen::MatrixXd& surface_jacobian() const { return Js_; }
  const Eigen::MatrixXd& render_jacobian() const { return Jr_; }

 private:
  const ShapeOptimizerOptions& options_;
  const ShapeModel& model_;
  SurfaceTerm surface_;
  RenderTerm render_;
  bool use_render_;
  Vec3 up_;
  int P_ = 7;
  Vec3 placed_center_ = Vec3::Zero();
  double log_scale_prior_ = 0.0;
  Mat3 R_prior_ = Mat3::Identity();
  long sdf_evaluations_ = 0;
  Eigen::VectorXd rs_, rr_;
  Eigen::MatrixXd Js_, Jr_, scratch_;
};

struct RunSettings {
  int iterations = 10;
  bool estimate_code = true;
  bool estimate_scale = true;
};

// Levenberg-Marquardt from (T, z); updates `result`.
void RunLm(const ShapeOptimizerOptions& options, Solver* solver, const RunSettings& run, Sim3 T,
           Eigen::VectorXf z, ShapeResult* result) {
  const int P = solver->num_params();
  const int C = P - 7;
  // Active unknowns: pose (6), scale, code.
  std::vector<int> active;
  for (int i = 0; i < 6; ++i) active.push_back(i);
  if (run.estimate_scale) active.push_back(6);
  if (run.estimate_code) {
    for (int i = 0; i < C; ++i) active.push_back(7 + i);
  }
  const int A = static_cast<int>(active.size());
  Eigen::VectorXd damping(P);
  damping.head<6>().setConstant(options.damping_pose);
  damping(6) = options.damping_scale;
  damping.tail(C).setConstant(options.damping_code);

  solver->PlaceSamples(T);
  Solver::Eval cur, trial;
  solver->Evaluate(T, z, true, &cur);
  if (result->iterations == 0) result->initial_energy = cur.energy;
  double mu = 0.0;
  Eigen::MatrixXd Ha(A, A);
  Eigen::VectorXd ga(A);
  Eigen::LDLT<Eigen::MatrixXd> ldlt;
  int iterations = 0, accepted = 0;
  while (iterations < run.iterations) {
    if (solver->NeedsNewSamples(T)) {
      solver->PlaceSamples(T);
      solver->Evaluate(T, z, true, &cur);
    }
    for (int a = 0; a < A; ++a) {
      ga(a) = cur.g(active[a]);
      for (int b = 0; b < A; ++b) Ha(a, b) = cur.H(active[a], active[b]);
      Ha(a, a) += damping(active[a]) + mu * cur.H(active[a], active[a]) + 1e-9;
    }
    ldlt.compute(Ha);
    const Eigen::VectorXd step = ldlt.solve(-ga);
    ++iterations;
    if (!step.allFinite()) {
      mu = mu == 0.0 ? 0.1 : 10.0 * mu;
      continue;
    }
    Vec7 dpose = Vec7::Zero();
    Eigen::VectorXf znew = z;
    for (int a = 0; a < A; ++a) {
      if (active[a] < 7) {
        dpose(active[a]) = step(a);
      } else {
        znew(active[a] - 7) += static_cast<float>(step(a));
      }
    }
    const Sim3 Tnew = Sim3::Exp(dpose) * T;
    if (!(1.0 / Tnew.scale() >= options.min_scale_m)) {
      mu = mu == 0.0 ? 0.1 : 10.0 * mu;
      continue;
    }
    solver->Evaluate(Tnew, znew, true, &trial);
    spdlog::trace(
        "shape LM {}: E {:.6g} -> {:.6g} (render {:.4g} surface {:.4g} code {:.4g} "
        "gravity {:.4g}) mu {:.3g} |step| {:.3g}",
        iterations, cur.energy, trial.energy, trial.costs.render, trial.costs.surface,
        trial.costs.code, trial.costs.gravity, mu, step.norm());
    if (!options.adaptive_damping || trial.energy < cur.energy) {
      T = Tnew;
      z = znew;
      std::swap(cur, trial);
      ++accepted;
      mu = mu < 0.05 ? 0.0 : 0.1 * mu;
    } else {
      mu = mu == 0.0 ? 0.1 : 10.0 * mu;
    }
  }
  result->T_obj_ref = T;
  result->code = z;
  result->scale = 1.0 / T.scale();
  result->energy = cur.energy;
  result->costs = cur.costs;
  result->iterations += iterations;
  result->accepted_steps += accepted;
  result->num_points = solver->surface().size();
  result->num_rays = solver->render().size();
}

void RunJoint(const ShapeOptimizerOptions& options, Solver* solver, int iterations, const Sim3& T,
              const Eigen::VectorXf& z, ShapeResult* result) {
  RunLm(options, solver, {iterations, true, true}, T, z, result);
}

}  // namespace

ShapeOptimizer::ShapeOptimizer(ShapeOptimizerOptions options) : options_(std::move(options)) {
  options_.Check();
}

ShapeResult ShapeOptimizer::Optimize(const ShapeModel& model, const ShapeProblem& problem,
                                     const Sim3& T_obj_ref, const Eigen::VectorXf& code) const {
  if (code.size() != model.code_size()) {
    throw std::invalid_argument("ShapeOptimizer::Optimize: code size differs from the model's");
  }
  const core::Timer timer;
  Solver solver(options_, model, problem, options_.k_render > 0.0);
  solver.SetBoxPrior(T_obj_ref);
  ShapeResult result;
  RunJoint(options_, &solver, options_.iterations, T_obj_ref, code, &result);
  result.sdf_evaluations = solver.sdf_evaluations();
  result.time_ms = timer.ElapsedMs();
  return result;
}

ShapeResult ShapeOptimizer::OptimizeFromBox(const ShapeModel& model, const ShapeProblem& problem,
                                            const ObjectBox& box,
                                            const std::optional<Eigen::VectorXf>& code) const {
  const core::Timer timer;
  const Eigen::VectorXf z0 = code ? *code : Eigen::VectorXf::Zero(model.code_size());
  if (z0.size() != model.code_size()) {
    throw std::invalid_argument(
        "ShapeOptimizer::OptimizeFromBox: code size differs from the model's");
  }
  const Sim3 T0 = InitialPoseFromBox(box, options_.box_scale_factor);
  const bool use_render = options_.k_render > 0.0;
  if (!options_.flip_check) {
    ShapeResult r = Optimize(model, problem, T0, z0);
    r.time_ms = timer.ElapsedMs();
    return r;
  }
  const int first = std::min(options_.flip_check_iterations, options_.iterations);
  ShapeResult a, b;
  Solver sa(options_, model, problem, use_render);
  sa.SetBoxPrior(T0);
  RunJoint(options_, &sa, first, T0, z0, &a);
  Solver sb(options_, model, problem, use_render);
  sb.SetBoxPrior(FlipAboutUp(T0));
  RunJoint(options_, &sb, first, FlipAboutUp(T0), z0, &b);
  b.flipped = true;
  // The flipped box must win clearly: near-symmetric shapes fit both ways about equally well.
  const bool flip = b.energy < (1.0 - options_.flip_margin) * a.energy;
  ShapeResult& best = flip ? b : a;
  Solver& solver = flip ? sb : sa;
  ShapeResult result = best;
  if (options_.iterations > first) {
    RunJoint(options_, &solver, options_.iterations - first, best.T_obj_ref, best.code, &result);
  }
  result.initial_energy = a.initial_energy;
  result.iterations += (&best == &a ? b.iterations : a.iterations);
  result.sdf_evaluations = sa.sdf_evaluations() + sb.sdf_evaluations();
  result.time_ms = timer.ElapsedMs();
  return result;
}

ShapeResult ShapeOptimizer::RefinePose(const ShapeModel& model, const ShapeProblem& problem,
                                       const Sim3& T_obj_ref, const Eigen::VectorXf& code) const {
  if (code.size() != model.code_size()) {
    throw std::invalid_argument("ShapeOptimizer::RefinePose: code size differs from the model's");
  }
  const core::Timer timer;
  Solver solver(options_, model, problem, /*use_render=*/false);
  Eigen::VectorXd r;
  solver.surface().Evaluate(model, T_obj_ref, code, &r, nullptr);
  std::vector<bool> keep(static_cast<std::size_t>(r.size()));
  for (Eigen::Index i = 0; i < r.size(); ++i) {
    keep[static_cast<std::size_t>(i)] = std::abs(r(i)) <= options_.refine_outlier_m;
  }
  solver.surface().Select(keep);
  solver.SetBoxPrior(T_obj_ref);
  ShapeResult result;
  RunLm(options_, &solver, {options_.refine_iterations, false, options_.refine_scale}, T_obj_ref,
        code, &result);
  result.sdf_evaluations = solver.sdf_evaluations() + r.size();
  result.time_ms = timer.ElapsedMs();
  return result;
}

ShapeLinearization ShapeOptimizer::Linearize(const ShapeModel& model, const ShapeProblem& problem,
                                             const Sim3& T_obj_ref, const Eigen::VectorXf& code,
                                             const Sim3& T_samples) const {
  Solver solver(options_, model, problem, options_.k_render > 0.0);
  solver.SetBoxPrior(T_samples);
  solver.PlaceSamples(T_samples);
  Solver::Eval e;
  solver.Evaluate(T_obj_ref, code, true, &e);
  ShapeLinearization lin;
  lin.costs = e.costs;
  lin.surface_residuals = solver.surface_residuals();
  lin.render_residuals = solver.render_residuals();
  lin.surface_jacobian = solver.surface_jacobian();
  lin.render_jacobian = solver.render_jacobian();
  lin.H = e.H;
  lin.g = e.g;
  return lin;
}

CodeFitResult FitCodeToSamples(const ShapeModel& model, const Eigen::Matrix3Xf& points,
                               const Eigen::VectorXf& sdf, const Eigen::VectorXf& code,
                               const CodeFitOptions& options) {
  options.Check();
  if (sdf.size() != points.cols() || points.cols() == 0) {
    throw std::invalid_argument("FitCodeToSamples: need one target per point (and > 0 points)");
  }
  if (code.size() != model.code_size()) {
    throw std::invalid_argument("FitCodeToSamples: code size differs from the model's");
  }
  const core::Timer timer;
  const Eigen::Index n = points.cols();
  const int C = model.code_size();
  const double delta = options.clamp;
  const Eigen::VectorXd target = sdf.cast<double>().cwiseMax(-delta).cwiseMin(delta);
  Eigen::VectorXf pred;
  Eigen::MatrixXf grad_code;
  Eigen::MatrixXd H(C, C);
  Eigen::VectorXd g(C);
  // Energy and (optionally) normal equations at z.
  auto evaluate = [&](const Eigen::VectorXf& z, bool jac, double* rms) {
    if (jac) {
      model.EvaluateWithGradients(points, z, &pred, nullptr, &grad_code);
    } else {
      model.Evaluate(points, z, &pred);
    }
    Eigen::VectorXd r(n);
    for (Eigen::Index i = 0; i < n; ++i) {
      r(i) = std::clamp(static_cast<double>(pred(i)), -delta, delta) - target(i);
    }
    const Eigen::VectorXd zd = z.cast<double>();
    const double energy = 0.5 * r.squaredNorm() / static_cast<double>(n) +
                          0.5 * options.code_prior * zd.squaredNorm();
    if (rms) *rms = std::sqrt(r.squaredNorm() / static_cast<double>(n));
    if (jac) {
      Eigen::MatrixXd J = grad_code.cast<double>();  // C × n
      for (Eigen::Index i = 0; i < n; ++i) {
        if (std::abs(pred(i)) > delta) J.col(i).setZero();
      }
      const double w = 1.0 / static_cast<double>(n);
      H.setZero();
      H.selfadjointView<Eigen::Lower>().rankUpdate(J, w);
      H.triangularView<Eigen::StrictlyUpper>() = H.transpose();
      H.diagonal().array() += options.code_prior;
      g = w * (J * r) + options.code_prior * zd;
    }
    return energy;
  };
  CodeFitResult result;
  Eigen::VectorXf z = code;
  double rms = 0.0;
  double energy = evaluate(z, true, &rms);
  result.initial_energy = energy;
  double mu = 1e-4;
  Eigen::MatrixXd Hd;
  for (int it = 0; it < options.iterations; ++it) {
    Hd = H;
    Hd.diagonal() += mu * H.diagonal() + Eigen::VectorXd::Constant(C, 1e-12);
    const Eigen::VectorXd step = Hd.ldlt().solve(-g);
    ++result.iterations;
    if (!step.allFinite()) {
      mu *= 10.0;
      continue;
    }
    const Eigen::VectorXf znew = z + step.cast<float>();
    double rms_new = 0.0;
    const double e_new = evaluate(znew, false, &rms_new);
    if (e_new < energy) {
      z = znew;
      mu = std::max(1e-6, 0.3 * mu);
      energy = evaluate(z, true, &rms);
    } else {
      mu *= 10.0;
      if (mu > 1e8) break;
    }
  }
  result.code = z;
  result.energy = energy;
  result.rms = rms;
  result.time_ms = timer.ElapsedMs();
  return result;
}

}  // namespace dspslam::shape
