#pragma once
// Candidate search for the mapper's triangulation: the neighbour keyframe's rays by the angle
// of their epipolar plane about the baseline.

#include <algorithm>
#include <array>
#include <cmath>
#include <utility>
#include <vector>

#include "geometry/types.h"

namespace dspslam::mapping {

// The epipolar planes of a keyframe pair form a pencil about the baseline: a ray of one
// keyframe can only match rays of the other whose plane makes (nearly) the same angle about
// the baseline. With b̂ the baseline direction and (e1, e2) completing it, a ray r has plane
// angle φ = atan2(r·e2, r·e1) mod π and distance ρ = |r − (r·b̂) b̂| from the axis, and for the
// unit normal n_i of ray i's plane, n_i·r_j = ρ_j sin(φ_j − φ_i). So |n_i·r_j| < tol_j needs
// the angles within δ_j = asin(tol_j / ρ_j), which grows towards the epipole (small ρ) and with
// the keypoint's octave. The rays go into bands of δ (≤ 1°, 3°, 9°, 27°), each sorted by φ and
// searched within its bound; rays with a larger δ are candidates of every ray.
class EpipolarPencil {
 public:
  /// Indexes rays[j] (world frame) for j in `ids`, each with its plane-check tolerance
  /// tolerance[j] (on |n·r| for the unit plane normal n of a ray of the other keyframe).
  EpipolarPencil(const geometry::Vec3& baseline, const std::vector<int>& ids,
                 const std::vector<geometry::Vec3>& rays, const std::vector<double>& tolerance);

  /// Calls f(j) for the candidates of ray r (world frame), each once: a superset of the rays
  /// that pass the plane check.
  template <typename F>
  void ForEachCandidate(const geometry::Vec3& r, F&& f) const {
    for (int j : near_epipole_) f(j);
    const double phi = Angle(r.dot(e1_), r.dot(e2_));
    for (const Band& b : bands_) {
      auto visit = [&](double lo, double hi) {
        auto it = std::lower_bound(b.sorted.begin(), b.sorted.end(), std::pair{lo, -1});
        for (; it != b.sorted.end() && it->first <= hi; ++it) f(it->second);
      };
      const double w = b.half_width;
      visit(phi - w, phi + w);
      if (phi - w < 0) visit(phi - w + M_PI, M_PI);  // the angle wraps at π
      if (phi + w >= M_PI) visit(0, phi + w - M_PI);
    }
  }

 private:
  struct Band {
    double half_width;                           // radians, < π/2
    std::vector<std::pair<double, int>> sorted;  // (φ, ray index)
  };

  static double Angle(double x, double y);  // of the plane, in [0, π)

  geometry::Vec3 axis_, e1_, e2_;
  std::array<Band, 4> bands_{Band{1.0 * M_PI / 180, {}}, Band{3.0 * M_PI / 180, {}},
                             Band{9.0 * M_PI / 180, {}}, Band{27.0 * M_PI / 180, {}}};
  std::vector<int> near_epipole_;
};

}  // namespace dspslam::mapping
