#include "geometry/pnp.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "geometry/ransac.h"
#include "geometry/so3.h"
#include "geometry/umeyama.h"

namespace dspslam::geometry {

namespace {

void Require(bool ok, const char* field, const char* what) {
  if (ok) return;
  std::string message = "PnpOptions.";
  message += field;
  message += " ";
  message += what;
  throw std::invalid_argument(message);
}

// ---- minimal solver -------------------------------------------------------------------------

// Coefficients in ascending order: p(x) = c[0] + c[1] x + ... ; degree up to 4.
using Poly = std::array<double, 5>;

Poly Multiply(const Poly& a, const Poly& b) {
  Poly c{};
  for (int i = 0; i < 5; ++i) {
    for (int j = 0; i + j < 5; ++j) c[i + j] += a[i] * b[j];
  }
  return c;
}

Poly Add(const Poly& a, const Poly& b, double b_factor) {
  Poly c{};
  for (int i = 0; i < 5; ++i) c[i] = a[i] + b_factor * b[i];
  return c;
}

double Evaluate(const Poly& p, double x) {
  double y = 0;
  for (int i = 4; i >= 0; --i) y = y * x + p[i];
  return y;
}

double Derivative(const Poly& p, double x) {
  double y = 0;
  for (int i = 4; i >= 1; --i) y = y * x + i * p[i];
  return y;
}

// Real roots from the eigenvalues of the companion matrix (robust for every root pattern, unlike
// Ferrari's formulas near double roots), each polished by Newton steps on p itself.
std::vector<double> RealRoots(const Poly& p) {
  const double scale =
      std::max({std::abs(p[0]), std::abs(p[1]), std::abs(p[2]), std::abs(p[3]), std::abs(p[4])});
  std::vector<double> roots;
  if (!(scale > 0)) return roots;
  int degree = 4;
  while (degree > 0 && std::abs(p[degree]) <= 1e-14 * scale) --degree;
  if (degree == 0) return roots;
  Eigen::MatrixXd companion = Eigen::MatrixXd::Zero(degree, degree);
  for (int i = 1; i < degree; ++i) companion(i, i - 1) = 1.0;
  for (int i = 0; i < degree; ++i) companion(i, degree - 1) = -p[i] / p[degree];
  const Eigen::VectorXcd eigenvalues =
      Eigen::EigenSolver<Eigen::MatrixXd>(companion, false).eigenvalues();
  for (const std::complex<double>& z : eigenvalues) {
    // Near-double roots come out as a pair with a small imaginary part; keep their real part.
    if (std::abs(z.imag()) > 1e-6 * std::max(1.0, std::abs(z.real()))) continue;
    double x = z.real();
    for (int k = 0; k < 2; ++k) {
      const double d = Derivative(p, x);
      if (d == 0) break;
      x -= Evaluate(p, x) / d;
    }
    roots.push_back(x);
  }
  return roots;
}

// The law of cosines along the three rays: with d the distances to the points and
// c_ij = f_i · f_j,  d_i² + d_j² − 2 d_i d_j c_ij = |P_i − P_j|².
struct CosineLaw {
  double c12, c13, c23;  // bearing cosines
  double s12, s13, s23;  // squared world distances

  Vec3 Residual(const Vec3& d) const {
    return Vec3(d[0] * d[0] + d[1] * d[1] - 2 * d[0] * d[1] * c12 - s12,
                d[0] * d[0] + d[2] * d[2] - 2 * d[0] * d[2] * c13 - s13,
                d[1] * d[1] + d[2] * d[2] - 2 * d[1] * d[2] * c23 - s23);
  }
  Mat3 Jacobian(const Vec3& d) const {
    Mat3 J;
    J << 2 * (d[0] - d[1] * c12), 2 * (d[1] - d[0] * c12), 0,  //
        2 * (d[0] - d[2] * c13), 0, 2 * (d[2] - d[0] * c13),   //
        0, 2 * (d[1] - d[2] * c23), 2 * (d[2] - d[1] * c23);
    return J;
  }
};

// Newton steps on the three equations: the quartic's roots lose digits when its coefficients
// nearly cancel, and the equations themselves recover them.
Vec3 PolishDistances(const CosineLaw& law, Vec3 d) {
  double error = law.Residual(d).norm();
  for (int k = 0; k < 3 && error > 0; ++k) {
    const Eigen::FullPivLU<Mat3> lu(law.Jacobian(d));
    if (!lu.isInvertible()) break;
    const Vec3 next = d - lu.solve(law.Residual(d));
    const double next_error = law.Residual(next).norm();
    if (!(next_error < error)) break;
    d = next;
    error = next_error;
  }
  return d;
}

// Grunert's substitution d2 = u d1, d3 = v d1. Dividing the equations pairwise removes d1:
//   E1: s13 (u² − 2 c12 u + 1) = s12 (v² − 2 c13 v + 1)
//   E2: s13 (u² − 2 c23 u v + v²) = s23 (v² − 2 c13 v + 1)
// Both are quadratics A u² + B u + C = 0 with the same A = s13; their difference is linear in u,
// u = D(v) / L(v), and substituting back gives a quartic in v. Squared distances are divided by
// s13 (A = 1) for conditioning.
std::vector<Vec3> SolveDistances(const CosineLaw& law) {
  const double r12 = law.s12 / law.s13, r23 = law.s23 / law.s13;
  const Poly C1 = {1 - r12, 2 * r12 * law.c13, -r12, 0, 0};
  const Poly C2 = {-r23, 2 * r23 * law.c13, 1 - r23, 0, 0};
  const double B = -2 * law.c12;
  const Poly D = Add(C2, C1, -1.0);
  const Poly L = {B, 2 * law.c23, 0, 0, 0};  // B − B2(v) with B2(v) = −2 c23 v
  const Poly Bp = {B, 0, 0, 0, 0};
  const Poly quartic = Add(Add(Multiply(D, D), Multiply(Bp, Multiply(D, L)), 1.0),
                           Multiply(C1, Multiply(L, L)), 1.0);

  std::vector<Vec3> solutions;
  for (const double v : RealRoots(quartic)) {
    if (!(v > 0)) continue;
    const double l = Evaluate(L, v);
    // L(v) = 0 happens only on a measure-zero set of configurations (c12 = c23 v); the sample is
    // skipped there rather than solving E1 for u, RANSAC draws another.
    if (std::abs(l) < 1e-10) continue;
    const double u = Evaluate(D, v) / l;
    const double q = v * v - 2 * law.c13 * v + 1;  // > 0 for non-parallel bearings
    if (!(u > 0) || !(q > 0)) continue;
    const double d1 = std::sqrt(law.s13 / q);
    const Vec3 d = PolishDistances(law, Vec3(d1, u * d1, v * d1));
    if (d.minCoeff() > 0) solutions.push_back(d);
  }
  return solutions;
}

bool NearlyCollinear(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a;
  const double size2 = std::max(ab.squaredNorm(), ac.squaredNorm());
  return !(ab.cross(ac).norm() > 1e-9 * size2);
}

// ---- scoring and refinement -----------------------------------------------------------------

// 2 orthonormal vectors perpendicular to the unit bearing f (any pair: the residual's norm does
// not depend on the choice).
Eigen::Matrix<double, 3, 2> TangentBasis(const Vec3& f) {
  Eigen::Index axis = 0;
  f.cwiseAbs().minCoeff(&axis);
  const Vec3 b1 = f.cross(Vec3::Unit(axis)).normalized();
  Eigen::Matrix<double, 3, 2> B;
  B << b1, f.cross(b1);
  return B;
}

struct Score {
  int inliers = 0;
  double cost = 0;  // truncated (MSAC) cost, breaks ties between equal counts
  bool BetterThan(const Score& o) const {
    return inliers > o.inliers || (inliers == o.inliers && cost < o.cost);
  }
};

// Inlier test on cosines (no trigonometry per point): angle <= threshold ⇔ cos >= cos(threshold).
bool IsInlier(const Vec3& f, const Vec3& p_cam, double cos_threshold, double* one_minus_cos) {
  const double norm = p_cam.norm();
  if (!(norm > 0)) return false;
  const double c = f.dot(p_cam) / norm;
  *one_minus_cos = 1 - c;
  return c >= cos_threshold;
}

Score ScorePose(const std::vector<Vec3>& f, const std::vector<Vec3>& p, const SE3& T,
                double cos_threshold) {
  Score s;
  const double cap = 1 - cos_threshold;
  for (size_t i = 0; i < f.size(); ++i) {
    double e = 0;
    if (IsInlier(f[i], T * p[i], cos_threshold, &e)) {
      ++s.inliers;
      s.cost += e;
    } else {
      s.cost += cap;
    }
  }
  return s;
}

std::vector<int> Classify(const std::vector<Vec3>& f, const std::vector<Vec3>& p, const SE3& T,
                          double cos_threshold) {
  std::vector<int> inliers;
  for (size_t i = 0; i < f.size(); ++i) {
    double e = 0;
    if (IsInlier(f[i], T * p[i], cos_threshold, &e)) inliers.push_back(static_cast<int>(i));
  }
  return inliers;
}

// Collinear world points leave the rotation about their line free.
bool CollinearPoints(const std::vector<Vec3>& p, const std::vector<int>& indices) {
  if (indices.size() < 3) return true;
  Vec3 mean = Vec3::Zero();
  for (const int i : indices) mean += p[i];
  mean /= static_cast<double>(indices.size());
  Mat3 scatter = Mat3::Zero();
  for (const int i : indices) scatter += (p[i] - mean) * (p[i] - mean).transpose();
  const Vec3 eig = Eigen::SelfAdjointEigenSolver<Mat3>(scatter, Eigen::EigenvaluesOnly)
                       .eigenvalues();  // ascending
  return !(eig[1] > 1e-12 * eig[2]);
}

double SquaredTangentCost(const std::vector<Vec3>& f, const std::vector<Vec3>& p,
                          const std::vector<int>& indices, const SE3& T) {
  double cost = 0;
  for (const int i : indices) {
    const Vec3 u = (T * p[i]).normalized();
    cost += (u - f[i] * f[i].dot(u)).squaredNorm();  // |B^T u|², without forming B
  }
  return cost;
}

}  // namespace

void PnpOptions::Check() const {
  Require(max_angle_rad > 0 && max_angle_rad < std::numbers::pi, "max_angle_rad",
          "must be in (0, pi)");
  Require(confidence > 0 && confidence < 1, "confidence", "must be in (0, 1)");
  Require(max_iterations >= 1, "max_iterations", "must be >= 1");
  Require(min_inliers >= 4, "min_inliers", "must be >= 4 (3 fit any P3P sample)");
  Require(refine_rounds >= 1, "refine_rounds", "must be >= 1");
  Require(refine_iterations >= 1, "refine_iterations", "must be >= 1");
}

double BearingAngle(const Vec3& bearing_cam, const Vec3& p_cam) {
  if (p_cam.squaredNorm() == 0) return std::numbers::pi;
  return std::atan2(bearing_cam.cross(p_cam).norm(), bearing_cam.dot(p_cam));
}

std::vector<SE3> SolveP3P(const std::array<Vec3, 3>& f, const std::array<Vec3, 3>& P) {
  std::vector<SE3> poses;
  if (NearlyCollinear(P[0], P[1], P[2])) return poses;
  for (int i = 0; i < 3; ++i) {
    if (!(f[i].cross(f[(i + 1) % 3]).norm() > 1e-12)) return poses;
  }
  const CosineLaw law{f[0].dot(f[1]),
                      f[0].dot(f[2]),
                      f[1].dot(f[2]),
                      (P[0] - P[1]).squaredNorm(),
                      (P[0] - P[2]).squaredNorm(),
                      (P[1] - P[2]).squaredNorm()};
  Eigen::Matrix3Xd world(3, 3), cam(3, 3);
  for (int i = 0; i < 3; ++i) world.col(i) = P[i];
  for (const Vec3& d : SolveDistances(law)) {
    for (int i = 0; i < 3; ++i) cam.col(i) = d[i] * f[i];
    // The three camera-frame points are congruent to the world triangle, so the rigid fit is
    // exact; Umeyama also handles the reflection case cleanly.
    if (const std::optional<Sim3> S = Umeyama(world, cam, false)) poses.push_back(S->ToSE3());
  }
  return poses;
}

std::optional<SE3> RefinePose(const std::vector<Vec3>& f, const std::vector<Vec3>& p,
                              const std::vector<int>& indices, const SE3& T_cam_world,
                              int max_iterations) {
  if (indices.size() < 3) return std::nullopt;
  std::vector<Eigen::Matrix<double, 3, 2>> basis;
  basis.reserve(indices.size());
  for (const int i : indices) basis.push_back(TangentBasis(f[i]));

  SE3 T = T_cam_world;
  double cost = SquaredTangentCost(f, p, indices, T);
  double lambda = 1e-4;
  for (int iteration = 0; iteration < max_iterations; ++iteration) {
    Mat6 H = Mat6::Zero();
    Vec6 g = Vec6::Zero();
    for (size_t k = 0; k < indices.size(); ++k) {
      const Vec3 pc = T * p[indices[k]];
      const double n = pc.norm();
      const Vec3 u = pc / n;
      const Vec2 r = basis[k].transpose() * u;
      // d u / d p_cam = (I − u uᵀ) / |p_cam|; left perturbation: d p_cam = [I | −Hat(p_cam)] ξ.
      Mat36 dp;
      dp << Mat3::Identity(), -Hat(pc);
      const Eigen::Matrix<double, 2, 6> J =
          basis[k].transpose() * ((Mat3::Identity() - u * u.transpose()) / n) * dp;
      H += J.transpose() * J;
      g += J.transpose() * r;
    }
    if (iteration == 0) {
      const Vec6 eig = Eigen::SelfAdjointEigenSolver<Mat6>(H, Eigen::EigenvaluesOnly).eigenvalues();
      if (!(eig[0] > 1e-12 * eig[5])) return std::nullopt;
    }
    bool accepted = false;
    while (!accepted && lambda < 1e12) {
      Mat6 damped = H;
      damped.diagonal() *= 1 + lambda;  // Marquardt's scaling: invariant to units of ρ vs φ
      const Vec6 step = -damped.ldlt().solve(g);
      const SE3 candidate = SE3::Exp(step) * T;
      const double candidate_cost = SquaredTangentCost(f, p, indices, candidate);
      if (candidate_cost < cost) {
        T = candidate;
        cost = candidate_cost;
        lambda = std::max(lambda / 10, 1e-12);
        accepted = true;
        if (step.norm() < 1e-14 * (1 + T.translation().norm())) return T;
      } else {
        lambda *= 10;
      }
    }
    if (!accepted) break;  // no step lowers the cost: at the minimum to machine precision
  }
  return T;
}

std::optional<PnpResult> SolvePnpRansac(const std::vector<Vec3>& f, const std::vector<Vec3>& p,
                                        const PnpOptions& options) {
  options.Check();
  if (f.size() != p.size()) {
    throw std::invalid_argument("SolvePnpRansac: bearings and points differ in number");
  }
  const int n = static_cast<int>(f.size());
  std::vector<int> all(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) all[static_cast<size_t>(i)] = i;
  if (n < 4 || CollinearPoints(p, all)) return std::nullopt;

  const double cos_threshold = std::cos(options.max_angle_rad);
  IndexSampler sampler(options.seed);
  std::array<int, 3> sample{};
  std::optional<SE3> best;
  Score best_score;
  int needed = options.max_iterations;
  int iterations = 0;
  for (; iterations < needed; ++iterations) {
    sampler.Sample(n, sample);
    const std::vector<SE3> poses = SolveP3P({f[sample[0]], f[sample[1]], f[sample[2]]},
                                            {p[sample[0]], p[sample[1]], p[sample[2]]});
    for (const SE3& T : poses) {
      const Score s = ScorePose(f, p, T, cos_threshold);
      if (best && !s.BetterThan(best_score)) continue;
      best = T;
      best_score = s;
      needed = RansacIterations(options.confidence, static_cast<double>(s.inliers) / n, 3,
                                options.max_iterations);
    }
  }
  if (!best || best_score.inliers < 4) return std::nullopt;

  SE3 T = *best;
  std::vector<int> inliers = Classify(f, p, T, cos_threshold);
  for (int round = 0; round < options.refine_rounds; ++round) {
    if (static_cast<int>(inliers.size()) < 4 || CollinearPoints(p, inliers)) return std::nullopt;
    const std::optional<SE3> refined = RefinePose(f, p, inliers, T, options.refine_iterations);
    if (!refined) return std::nullopt;
    T = *refined;
    std::vector<int> next = Classify(f, p, T, cos_threshold);
    const bool stable = next == inliers;
    inliers = std::move(next);
    if (stable) break;
  }
  if (static_cast<int>(inliers.size()) < options.min_inliers || CollinearPoints(p, inliers)) {
    return std::nullopt;
  }

  PnpResult result;
  result.T_cam_world = T;
  result.inlier.assign(static_cast<size_t>(n), false);
  double sum2 = 0;
  for (const int i : inliers) {
    result.inlier[static_cast<size_t>(i)] = true;
    const double a = BearingAngle(f[i], T * p[i]);
    sum2 += a * a;
  }
  result.rms_angle_rad = std::sqrt(sum2 / static_cast<double>(inliers.size()));
  result.inliers = std::move(inliers);
  result.iterations = iterations;
  return result;
}

}  // namespace dspslam::geometry
