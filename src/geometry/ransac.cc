#include "geometry/ransac.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace dspslam::geometry {

int RansacIterations(double confidence, double inlier_ratio, int sample_size, int max_iterations) {
  if (inlier_ratio >= 1.0) return 0;
  const double all_inliers = std::pow(std::max(inlier_ratio, 0.0), sample_size);
  // log1p keeps precision when a sample is rarely all inliers (w^s tiny).
  const double log_miss = std::log1p(-all_inliers);
  if (!(log_miss < 0)) return max_iterations;
  const double needed = std::ceil(std::log1p(-confidence) / log_miss);
  return needed >= max_iterations ? max_iterations : std::max(0, static_cast<int>(needed));
}

void IndexSampler::Sample(int n, std::span<int> out) {
  if (static_cast<int>(out.size()) > n) {
    throw std::logic_error("IndexSampler::Sample: more indices asked than available");
  }
  std::uniform_int_distribution<int> pick(0, n - 1);
  for (size_t k = 0; k < out.size(); ++k) {
    int i = 0;
    do {
      i = pick(rng_);
    } while (std::find(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(k), i) !=
             out.begin() + static_cast<std::ptrdiff_t>(k));
    out[k] = i;
  }
}

}  // namespace dspslam::geometry
