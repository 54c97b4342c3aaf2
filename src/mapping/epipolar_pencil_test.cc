#include "mapping/epipolar_pencil.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>
#include <vector>

namespace dspslam::mapping {
namespace {

using geometry::Vec3;

// Rays of a forward-looking camera (a 90° cone about +z), tolerances of 3 px at octaves 0–7
// of a 700 px focal length, as the mapper's triangulation has them.
struct Rays {
  std::vector<Vec3> rays;
  std::vector<double> tolerance;
  std::vector<int> ids;
};

Rays MakeRays(int n, std::mt19937* rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_int_distribution<int> octave(0, 7);
  Rays r;
  for (int j = 0; j < n; ++j) {
    r.rays.push_back(Vec3(u(*rng), 0.4 * u(*rng), 1.0).normalized());
    r.tolerance.push_back(3.0 * std::pow(1.2, octave(*rng)) / 700.0);
    r.ids.push_back(j);
  }
  return r;
}

// The pencil must never lose a pair that the plane check |n_i·r_j| < tol_j passes, for a
// forward baseline (epipole inside the image, where the tolerance bands widen), a sideways one
// (plane angles wrap at 0 / π across the image) and an oblique one; and it must leave out most
// of the pairs, or it is no faster than checking them all.
TEST(EpipolarPencil, CandidatesHoldEveryPairThePlaneCheckPasses) {
  std::mt19937 rng(11);
  for (const Vec3& baseline : {Vec3(0, 0, 1.2), Vec3(-0.9, 0, 0), Vec3(0.5, 0.1, 0.8)}) {
    const Rays theirs = MakeRays(1500, &rng);
    const Rays mine = MakeRays(300, &rng);
    const EpipolarPencil pencil(baseline, theirs.ids, theirs.rays, theirs.tolerance);
    long passing = 0, candidates = 0, lost = 0;
    for (const Vec3& r : mine.rays) {
      const Vec3 n = baseline.cross(r).normalized();
      std::set<int> got;
      pencil.ForEachCandidate(r, [&](int j) { EXPECT_TRUE(got.insert(j).second) << "twice"; });
      candidates += static_cast<long>(got.size());
      for (int j : theirs.ids) {
        if (std::abs(n.dot(theirs.rays[j])) >= theirs.tolerance[j]) continue;
        ++passing;
        lost += got.count(j) ? 0 : 1;
      }
    }
    EXPECT_EQ(lost, 0) << "baseline " << baseline.transpose();
    EXPECT_GT(passing, 0);
    EXPECT_LT(candidates, 0.35 * 300 * 1500) << "baseline " << baseline.transpose();
  }
}

// A ray on the baseline has no plane: it is a candidate of every ray.
TEST(EpipolarPencil, RayOnTheBaselineIsEveryonesCandidate) {
  const std::vector<Vec3> rays = {Vec3(0, 0, 1), Vec3(0.6, 0, 0.8)};
  const EpipolarPencil pencil(Vec3(0, 0, 2), {0, 1}, rays, {0.01, 0.01});
  for (const Vec3& r : {Vec3(0, 0.6, 0.8), Vec3(-0.6, 0, 0.8)}) {
    std::set<int> got;
    pencil.ForEachCandidate(r, [&](int j) { got.insert(j); });
    EXPECT_TRUE(got.count(0));
  }
  std::set<int> got;
  pencil.ForEachCandidate(Vec3(-0.6, 0, 0.8), [&](int j) { got.insert(j); });
  EXPECT_TRUE(got.count(1));  // the same plane (y = 0), seen from the other side: φ mod π
}

}  // namespace
}  // namespace dspslam::mapping
