#pragma once
// Pieces shared by the RANSAC estimators of this module (pnp.h, robust_alignment.h): the
// iteration count of Fischler & Bolles (1981) and a seeded sampler of distinct indices, so every
// estimator is deterministic for a given seed.
#include <cstdint>
#include <random>
#include <span>

namespace dspslam::geometry {

/// Iterations that draw, with probability `confidence`, at least one sample of `sample_size`
/// inliers when a fraction `inlier_ratio` of the data are inliers:
///   N = log(1 - confidence) / log(1 - inlier_ratio^sample_size),
/// rounded up and capped at max_iterations (also when the ratio is 0). 0 when the ratio is 1.
int RansacIterations(double confidence, double inlier_ratio, int sample_size, int max_iterations);

/// Uniform samples of distinct indices in [0, n), reproducible from the seed.
class IndexSampler {
 public:
  explicit IndexSampler(uint64_t seed) : rng_(seed) {}
  /// Fills `out` with out.size() distinct indices in [0, n); requires out.size() <= n.
  /// Rejection sampling: the estimators draw 3 of tens to thousands, where repeats are rare.
  void Sample(int n, std::span<int> out);

 private:
  std::mt19937_64 rng_;
};

}  // namespace dspslam::geometry
