#include "geometry/robust_alignment.h"

#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include "geometry/ransac.h"
#include "geometry/umeyama.h"

namespace dspslam::geometry {

namespace {

void Require(bool ok, const char* field, const char* what) {
  if (ok) return;
  std::string message = "RobustAlignmentOptions.";
  message += field;
  message += " ";
  message += what;
  throw std::invalid_argument(message);
}

// Squared inlier radius of each match.
std::vector<double> SquaredThresholds(Eigen::Index n, const RobustAlignmentOptions& options,
                                      std::span<const double> sigmas) {
  std::vector<double> t2(static_cast<size_t>(n));
  for (size_t i = 0; i < t2.size(); ++i) {
    const double t = sigmas.empty() ? options.max_error_m : options.max_error_sigmas * sigmas[i];
    t2[i] = t * t;
  }
  return t2;
}

struct Score {
  int inliers = 0;
  double cost = 0;  // truncated (MSAC) cost in units of each threshold, breaks ties
  bool BetterThan(const Score& o) const {
    return inliers > o.inliers || (inliers == o.inliers && cost < o.cost);
  }
};

Score ScoreTransform(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst, const Sim3& S,
                     const std::vector<double>& t2) {
  Score s;
  for (Eigen::Index i = 0; i < src.cols(); ++i) {
    const double e2 = (dst.col(i) - S * Vec3(src.col(i))).squaredNorm();
    const double t = t2[static_cast<size_t>(i)];
    if (e2 <= t) {
      ++s.inliers;
      s.cost += e2 / t;
    } else {
      s.cost += 1;
    }
  }
  return s;
}

std::vector<int> Classify(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst, const Sim3& S,
                          const std::vector<double>& t2) {
  std::vector<int> inliers;
  for (Eigen::Index i = 0; i < src.cols(); ++i) {
    if ((dst.col(i) - S * Vec3(src.col(i))).squaredNorm() <= t2[static_cast<size_t>(i)]) {
      inliers.push_back(static_cast<int>(i));
    }
  }
  return inliers;
}

std::optional<Sim3> Fit(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst,
                        std::span<const int> indices, bool with_scale) {
  Eigen::Matrix3Xd s(3, static_cast<Eigen::Index>(indices.size()));
  Eigen::Matrix3Xd d(3, s.cols());
  for (Eigen::Index k = 0; k < s.cols(); ++k) {
    s.col(k) = src.col(indices[static_cast<size_t>(k)]);
    d.col(k) = dst.col(indices[static_cast<size_t>(k)]);
  }
  return Umeyama(s, d, with_scale);
}

}  // namespace

void RobustAlignmentOptions::Check() const {
  Require(max_error_m > 0 && std::isfinite(max_error_m), "max_error_m", "must be finite and > 0");
  Require(max_error_sigmas > 0 && std::isfinite(max_error_sigmas), "max_error_sigmas",
          "must be finite and > 0");
  Require(confidence > 0 && confidence < 1, "confidence", "must be in (0, 1)");
  Require(max_iterations >= 1, "max_iterations", "must be >= 1");
  Require(min_inliers >= 3, "min_inliers", "must be >= 3 (a sample fits 3 exactly)");
  Require(refit_rounds >= 1, "refit_rounds", "must be >= 1");
}

std::optional<RobustAlignmentResult> RobustAlign(const Eigen::Matrix3Xd& src,
                                                 const Eigen::Matrix3Xd& dst,
                                                 const RobustAlignmentOptions& options,
                                                 std::span<const double> sigmas) {
  options.Check();
  const Eigen::Index n = src.cols();
  if (dst.cols() != n || (!sigmas.empty() && static_cast<Eigen::Index>(sigmas.size()) != n)) {
    throw std::invalid_argument("RobustAlign: src, dst and sigmas differ in number");
  }
  for (const double s : sigmas) {
    if (!(s > 0) || !std::isfinite(s)) {
      throw std::invalid_argument("RobustAlign: sigmas must be finite and > 0");
    }
  }
  if (n < 3) return std::nullopt;
  const std::vector<double> t2 = SquaredThresholds(n, options, sigmas);

  IndexSampler sampler(options.seed);
  std::array<int, 3> sample{};
  std::optional<Sim3> best;
  Score best_score;
  int needed = options.max_iterations;
  int iterations = 0;
  for (; iterations < needed; ++iterations) {
    sampler.Sample(static_cast<int>(n), sample);
    const std::optional<Sim3> S = Fit(src, dst, sample, options.with_scale);
    if (!S) continue;  // collinear or coincident sample
    const Score s = ScoreTransform(src, dst, *S, t2);
    if (best && !s.BetterThan(best_score)) continue;
    best = S;
    best_score = s;
    needed = RansacIterations(options.confidence, static_cast<double>(s.inliers) / n, 3,
                              options.max_iterations);
  }
  if (!best) return std::nullopt;

  // A 3-point fit carries the noise of its sample; the least-squares refit averages it over all
  // inliers, which can in turn admit or drop borderline matches, hence the rounds.
  Sim3 S = *best;
  std::vector<int> inliers = Classify(src, dst, S, t2);
  for (int round = 0; round < options.refit_rounds; ++round) {
    if (static_cast<int>(inliers.size()) < options.min_inliers) return std::nullopt;
    const std::optional<Sim3> refit = Fit(src, dst, inliers, options.with_scale);
    if (!refit) return std::nullopt;  // inliers on one line: rotation about it is free
    S = *refit;
    std::vector<int> next = Classify(src, dst, S, t2);
    const bool stable = next == inliers;
    inliers = std::move(next);
    if (stable) break;
  }
  if (static_cast<int>(inliers.size()) < options.min_inliers) return std::nullopt;

  RobustAlignmentResult result;
  result.T_dst_src = S;
  result.inlier.assign(static_cast<size_t>(n), false);
  double sum2 = 0;
  for (const int i : inliers) {
    result.inlier[static_cast<size_t>(i)] = true;
    sum2 += (dst.col(i) - S * Vec3(src.col(i))).squaredNorm();
  }
  result.rms_error_m = std::sqrt(sum2 / static_cast<double>(inliers.size()));
  result.inliers = std::move(inliers);
  result.iterations = iterations;
  return result;
}

}  // namespace dspslam::geometry
