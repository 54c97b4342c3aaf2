// Jacobians of the surface and render terms and of the whole energy against central numeric
// differences, on the analytic egg model; marching equals dense sampling.
#include "shape/render_term.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <random>

#include "shape/shape_optimizer.h"
#include "shape/shape_optimizer_test_util.h"

namespace dspslam::shape {
namespace {

using geometry::Sim3;
using geometry::Vec7;
using testing::EggScene;
using testing::MakeEggScene;

// Relative Frobenius error of an analytic against a numeric matrix.
double RelativeError(const Eigen::MatrixXd& a, const Eigen::MatrixXd& n) {
  return (a - n).norm() / std::max(n.norm(), 1e-12);
}

// The egg a little away from the truth, so that residuals and gradients are non-zero.
struct Perturbed {
  Sim3 T;
  Eigen::VectorXf code;
};
Perturbed Perturb(const EggScene& scene) {
  Vec7 d;
  d << 0.02, -0.03, 0.015, 0.01, -0.02, 0.03, 0.04;
  Perturbed p;
  p.T = Sim3::Exp(d) * scene.TruePose();
  p.code = (scene.code + Eigen::Vector4d(-0.03, 0.02, 0.01, -0.02)).cast<float>();
  return p;
}

TEST(EggShapeModel, GradientsMatchNumericDifferences) {
  const EggShapeModel model;
  const Eigen::Vector4d code(0.05, -0.1, 0.03, 0.02);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.2, 1.2);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    Eigen::Vector3d gp;
    Eigen::Vector4d gc;
    model.Sdf(p, code, &gp, &gc);
    const double h = 1e-6;
    for (int a = 0; a < 3; ++a) {
      const Eigen::Vector3d e = h * Eigen::Vector3d::Unit(a);
      const double num = (model.Sdf(p + e, code) - model.Sdf(p - e, code)) / (2 * h);
      EXPECT_NEAR(gp(a), num, 1e-5 * std::max(1.0, std::abs(num)));
    }
    for (int a = 0; a < 4; ++a) {
      const Eigen::Vector4d e = h * Eigen::Vector4d::Unit(a);
      const double num = (model.Sdf(p, code + e) - model.Sdf(p, code - e)) / (2 * h);
      EXPECT_NEAR(gc(a), num, 1e-5 * std::max(1.0, std::abs(num)));
    }
  }
  // The zero level is the egg: a point on the front half's x-axis tip.
  const Eigen::Vector4d r = model.base_radii() + code;
  const double x0 = 0.5 * (r(1) - r(0));
  EXPECT_NEAR(model.Sdf(Eigen::Vector3d(x0 + r(0), 0, 0), code), 0.0, 1e-12);
  EXPECT_NEAR(model.Sdf(Eigen::Vector3d(x0 - r(1), 0, 0), code), 0.0, 1e-12);
  EXPECT_NEAR(model.BoxDimensions(code)(0), r(0) + r(1), 1e-12);
}

TEST(SurfaceTerm, JacobianMatchesNumericDifferences) {
  const EggScene scene = MakeEggScene();
  ASSERT_GT(scene.view.observation.points.size(), 50u);
  const Perturbed p = Perturb(scene);
  SurfaceTerm term;
  term.AddPoints(scene.view.observation.points, geometry::SE3());
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  term.Evaluate(scene.model, p.T, p.code, &r, &J);
  ASSERT_EQ(J.rows(), term.size());
  ASSERT_EQ(J.cols(), 11);
  EXPECT_GT(r.cwiseAbs().maxCoeff(), 0.01);
  Eigen::MatrixXd Jn(J.rows(), J.cols());
  const double h = 1e-3;
  Eigen::VectorXd rp, rm;
  for (int k = 0; k < 7; ++k) {
    Vec7 d = Vec7::Zero();
    d(k) = h;
    term.Evaluate(scene.model, Sim3::Exp(d) * p.T, p.code, &rp, nullptr);
    term.Evaluate(scene.model, Sim3::Exp(-d) * p.T, p.code, &rm, nullptr);
    Jn.col(k) = (rp - rm) / (2 * h);
  }
  for (int k = 0; k < 4; ++k) {
    Eigen::VectorXf zp = p.code, zm = p.code;
    zp(k) += static_cast<float>(h);
    zm(k) -= static_cast<float>(h);
    term.Evaluate(scene.model, p.T, zp, &rp, nullptr);
    term.Evaluate(scene.model, p.T, zm, &rm, nullptr);
    Jn.col(7 + k) = (rp - rm) / (2 * h);
  }
  EXPECT_LT(RelativeError(J.leftCols(7), Jn.leftCols(7)), 1e-3);
  EXPECT_LT(RelativeError(J.rightCols(4), Jn.rightCols(4)), 1e-3);
}

// Render Jacobian with a band wider than the sample spacing (every ray crossing the surface
// has band samples) and no clamping, so the residual is smooth almost everywhere.
TEST(RenderTerm, JacobianMatchesNumericDifferences) {
  const EggScene scene = MakeEggScene();
  ASSERT_GT(scene.view.observation.rays.size(), 100u);
  const Perturbed p = Perturb(scene);
  for (const bool march : {false, true}) {
    RenderTermOptions options;
    options.band = 0.06;
    options.residual_clamp_m = 100.0;
    options.march = march;
    options.bound_radius = 1.5;
    RenderTerm term(options);
    term.AddRays(scene.view.observation.rays, geometry::SE3());
    term.PlaceSamples(p.T);
    Eigen::VectorXd r;
    Eigen::MatrixXd J;
    RenderStats stats;
    term.Evaluate(scene.model, p.T, p.code, &r, &J, &stats);
    ASSERT_EQ(J.rows(), term.size());
    EXPECT_GT(stats.hits, 50);
    EXPECT_GT(stats.gradient_evaluations, 100);
    const double h = 2e-4;
    Eigen::MatrixXd Jn(J.rows(), J.cols());
    Eigen::VectorXd rp, rm;
    for (int k = 0; k < 7; ++k) {
      Vec7 d = Vec7::Zero();
      d(k) = h;
      term.Evaluate(scene.model, Sim3::Exp(d) * p.T, p.code, &rp, nullptr);
      term.Evaluate(scene.model, Sim3::Exp(-d) * p.T, p.code, &rm, nullptr);
      Jn.col(k) = (rp - rm) / (2 * h);
    }
    for (int k = 0; k < 4; ++k) {
      Eigen::VectorXf zp = p.code, zm = p.code;
      zp(k) += static_cast<float>(h);
      zm(k) -= static_cast<float>(h);
      term.Evaluate(scene.model, p.T, zp, &rp, nullptr);
      term.Evaluate(scene.model, p.T, zm, &rm, nullptr);
      Jn.col(7 + k) = (rp - rm) / (2 * h);
    }
    EXPECT_GT(Jn.norm(), 1.0);
    // Rows agree except the few whose numeric difference straddles a kink of the occupancy
    // clamp (a sample entering or leaving the band).
    int agree = 0;
    for (Eigen::Index i = 0; i < J.rows(); ++i) {
      agree += (J.row(i) - Jn.row(i)).norm() <= 1e-3 * std::max(1.0, Jn.row(i).norm());
    }
    EXPECT_GE(agree, 0.97 * J.rows()) << "march " << march;
    EXPECT_LT(RelativeError(J, Jn), 0.05) << "march " << march;
  }
}

TEST(RenderTerm, MarchingEqualsDenseSampling) {
  const EggScene scene = MakeEggScene();
  const Perturbed p = Perturb(scene);
  RenderTermOptions dense_options;
  dense_options.march = false;
  RenderTerm dense(dense_options), march;
  dense.AddRays(scene.view.observation.rays, geometry::SE3());
  march.AddRays(scene.view.observation.rays, geometry::SE3());
  dense.PlaceSamples(p.T);
  march.PlaceSamples(p.T);
  Eigen::VectorXd rd, rm;
  Eigen::MatrixXd Jd, Jm;
  RenderStats sd, sm;
  dense.Evaluate(scene.model, p.T, p.code, &rd, &Jd, &sd);
  march.Evaluate(scene.model, p.T, p.code, &rm, &Jm, &sm);
  EXPECT_LT((rd - rm).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((Jd - Jm).cwiseAbs().maxCoeff(), 1e-6 * std::max(1.0, Jd.cwiseAbs().maxCoeff()));
  EXPECT_EQ(sd.hits, sm.hits);
  EXPECT_EQ(sd.sdf_evaluations, 50L * dense.size());
  // Marching evaluates a small fraction of the samples.
  EXPECT_LT(sm.sdf_evaluations, sd.sdf_evaluations / 4);
  // A bounding box around the egg (normalised frame) gives the same result with less work.
  RenderTermOptions boxed_options;
  boxed_options.bound_half_extents =
      0.6 * scene.model.BoxDimensions(p.code.cast<double>()) + Eigen::Vector3d::Constant(0.02);
  RenderTerm boxed(boxed_options);
  boxed.AddRays(scene.view.observation.rays, geometry::SE3());
  boxed.PlaceSamples(p.T);
  Eigen::VectorXd rb;
  Eigen::MatrixXd Jb;
  RenderStats sb;
  boxed.Evaluate(scene.model, p.T, p.code, &rb, &Jb, &sb);
  EXPECT_LT((rb - rm).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((Jb - Jm).cwiseAbs().maxCoeff(), 1e-6 * std::max(1.0, Jm.cwiseAbs().maxCoeff()));
  EXPECT_LT(sb.sdf_evaluations, sm.sdf_evaluations);
}

TEST(RenderTerm, RendersTheObservedDepthAtTheTruth) {
  const EggScene scene = MakeEggScene();
  RenderTerm term;  // defaults: 50 samples, band 0.01, centred bins
  term.AddRays(scene.view.observation.rays, geometry::SE3());
  const Sim3 T = scene.TruePose();
  term.PlaceSamples(T);
  Eigen::VectorXd r;
  term.Evaluate(scene.model, T, scene.code.cast<float>(), &r, nullptr);
  const double spacing = 2.0 * scene.scale / 49;
  std::vector<double> fg;
  int bg = 0, bg_zero = 0;
  for (int i = 0; i < term.size(); ++i) {
    if (scene.view.observation.rays[i].background) {
      ++bg;
      bg_zero += std::abs(r(i)) < 1e-9;  // a miss renders the terminal depth = background depth
    } else {
      fg.push_back(std::abs(r(i)));
    }
  }
  ASSERT_GT(fg.size(), 50u);
  ASSERT_GT(bg, 50);
  std::sort(fg.begin(), fg.end());
  // Unbiased to well under the sample spacing (9 cm); rays grazing the silhouette pass through
  // the band of partial occupancy and render too near.
  EXPECT_LT(fg[fg.size() / 2], 0.01);
  EXPECT_LT(fg[fg.size() * 9 / 10], 0.5 * spacing);
  EXPECT_GE(bg_zero, 0.9 * bg);
  // DSP-SLAM's bins (a termination at d_k) render Δ/2 too far: r ≈ −Δ/2.
  RenderTermOptions dsp;
  dsp.centred_bins = false;
  RenderTerm biased(dsp);
  biased.AddRays(scene.view.observation.rays, geometry::SE3());
  biased.PlaceSamples(T);
  biased.Evaluate(scene.model, T, scene.code.cast<float>(), &r, nullptr);
  std::vector<double> fg_biased;
  for (int i = 0; i < biased.size(); ++i) {
    if (!scene.view.observation.rays[i].background) fg_biased.push_back(r(i));
  }
  std::sort(fg_biased.begin(), fg_biased.end());
  EXPECT_NEAR(fg_biased[fg_biased.size() / 2], -0.5 * spacing, 0.25 * spacing);
}

// The gradient g of the assembled energy (Huber, means, priors) against numeric differences of
// E, and H ≈ JᵀWJ positive semi-definite.
TEST(ShapeOptimizer, EnergyGradientMatchesNumericDifferences) {
  const EggScene scene = MakeEggScene();
  const Perturbed p = Perturb(scene);
  ShapeOptimizerOptions options;
  options.render.band = 0.06;
  options.render.residual_clamp_m = 100.0;
  options.k_gravity = 10.0;  // keep the gravity term comparable to the others
  options.code_mean = Eigen::Vector4f(0.01f, -0.02f, 0.03f, 0.0f);
  Eigen::Matrix4d A = Eigen::Matrix4d::Random();
  options.code_precision = A * A.transpose() + Eigen::Matrix4d::Identity();  // SPD
  const ShapeOptimizer optimizer(options);
  const ShapeProblem problem = scene.Problem();
  // Tilt the pose a little so that the gravity prior contributes.
  const Sim3 T = Sim3::Exp((Vec7() << 0, 0, 0, 0.02, -0.01, 0, 0).finished()) * p.T;
  const ShapeLinearization lin = optimizer.Linearize(scene.model, problem, T, p.code, T);
  EXPECT_GT(lin.costs.surface, 0.0);
  EXPECT_GT(lin.costs.render, 0.0);
  EXPECT_GT(lin.costs.code, 0.0);
  EXPECT_GT(lin.costs.gravity, 0.0);
  const double h = 2e-4;
  Eigen::VectorXd gn(11);
  for (int k = 0; k < 11; ++k) {
    Sim3 Tp = T, Tm = T;
    Eigen::VectorXf zp = p.code, zm = p.code;
    if (k < 7) {
      Vec7 d = Vec7::Zero();
      d(k) = h;
      Tp = Sim3::Exp(d) * T;
      Tm = Sim3::Exp(-d) * T;
    } else {
      zp(k - 7) += static_cast<float>(h);
      zm(k - 7) -= static_cast<float>(h);
    }
    const double ep = optimizer.Linearize(scene.model, problem, Tp, zp, T).costs.total();
    const double em = optimizer.Linearize(scene.model, problem, Tm, zm, T).costs.total();
    gn(k) = (ep - em) / (2 * h);
  }
  EXPECT_LT(RelativeError(lin.g, gn), 2e-2)
      << "analytic " << lin.g.transpose() << "\nnumeric " << gn.transpose();
  EXPECT_LT((lin.H - lin.H.transpose()).norm(), 1e-9 * lin.H.norm());
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(lin.H).eigenvalues().minCoeff(),
            -1e-9 * lin.H.norm());
}

// The box priors (scale and yaw dead zones) are active when the pose has left them: their
// gradient and curvature enter g and H.
TEST(ShapeOptimizer, BoxPriorGradientMatchesNumericDifferences) {
  const EggScene scene = MakeEggScene();
  ShapeOptimizerOptions options;
  options.k_render = 0.0;
  options.k_surface = 0.0;  // only the priors
  options.k_gravity = 0.0;
  options.k_code = 0.0;
  const ShapeOptimizer optimizer(options);
  const ShapeProblem problem = scene.Problem();
  const Sim3 T_box = scene.TruePose();
  // 25° of yaw (about the object's up axis) and 40 % larger than the box.
  const Sim3 T =
      Sim3::Exp((Vec7() << 0, 0, 0, 0, 0, testing::Deg(25), -std::log(1.4)).finished()) * T_box;
  const Eigen::VectorXf z = scene.code.cast<float>();
  const ShapeLinearization lin = optimizer.Linearize(scene.model, problem, T, z, T_box);
  const double dead_s = std::log(1.2), r_s = std::log(1.4) - dead_s;
  EXPECT_NEAR(lin.costs.scale, 0.5 * options.k_scale * r_s * r_s, 1e-9);
  const double r_y = testing::Deg(25 - 15);
  EXPECT_NEAR(lin.costs.yaw, 0.5 * options.k_yaw * r_y * r_y, 1e-9);
  const double h = 1e-5;
  for (int k = 0; k < 7; ++k) {
    Vec7 d = Vec7::Zero();
    d(k) = h;
    const double ep =
        optimizer.Linearize(scene.model, problem, Sim3::Exp(d) * T, z, T_box).costs.total();
    const double em =
        optimizer.Linearize(scene.model, problem, Sim3::Exp(-d) * T, z, T_box).costs.total();
    EXPECT_NEAR(lin.g(k), (ep - em) / (2 * h), 1e-5) << k;
  }
  // Inside the dead zones the priors cost nothing.
  const ShapeLinearization inside = optimizer.Linearize(scene.model, problem, T_box, z, T_box);
  EXPECT_EQ(inside.costs.scale, 0.0);
  EXPECT_EQ(inside.costs.yaw, 0.0);
}

}  // namespace
}  // namespace dspslam::shape
