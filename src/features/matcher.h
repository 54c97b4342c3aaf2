#pragma once
// Descriptor matching (REFERENCE §4): Hamming thresholds 100 (loose) / 50 (tight), nearest-to-
// second ratio, and an orientation-histogram consistency check for frame-to-frame matches.
#include <cstdint>
#include <vector>

#include "features/orb_extractor.h"
#include "geometry/types.h"

namespace dspslam::features {

struct MatcherOptions {
  int max_distance = 100;         ///< Hamming distance accepted at all (TH_HIGH)
  int tight_distance = 50;        ///< Hamming distance for strict matching (TH_LOW)
  double ratio = 0.8;             ///< best / second-best distance must be below this
  bool check_orientation = true;  ///< keep only the 3 dominant rotation-histogram bins
  int orientation_bins = 30;      ///< histogram bins over 360°

  /// Throws std::invalid_argument naming the field when a value is out of range.
  void Check() const;
};

/// Number of differing bits of two 32-byte descriptors.
int HammingDistance(const uint8_t* a, const uint8_t* b);

/// Keypoints bucketed in square cells so the ones near a pixel are found without a full scan.
class FeatureGrid {
 public:
  /// Cells of `cell_px` pixels over a width × height image; keypoints outside are clamped.
  /// Keeps a pointer to `keypoints`, which must outlive the grid (hence no temporaries).
  FeatureGrid(const std::vector<Keypoint>& keypoints, int width, int height, int cell_px = 32);
  FeatureGrid(std::vector<Keypoint>&&, int, int, int = 32) = delete;
  /// Indices of keypoints within `radius` px of uv (Euclidean) whose octave lies in
  /// [min_level, max_level] (-1: no bound), in increasing index order.
  std::vector<int> Near(const geometry::Vec2& uv, double radius, int min_level = -1,
                        int max_level = -1) const;

 private:
  int ColOf(double u) const;
  int RowOf(double v) const;
  int CellIndex(int col, int row) const { return row * cols_ + col; }

  const std::vector<Keypoint>* keypoints_;
  int cell_px_, cols_, rows_;
  std::vector<std::vector<int>> cells_;
};

/// A map point as the projection search sees it: where it should appear and how it looks.
struct ProjectedPoint {
  geometry::Vec2 uv;                    ///< predicted pixel in the frame's raw image
  int predicted_level = 0;              ///< level it should be detected at (-1: any)
  const uint8_t* descriptor = nullptr;  ///< 32 bytes
  double radius_scale = 1.0;  ///< search radius multiplier (e.g. larger when seen obliquely)
};

/// For each projected point, the index of its matched keypoint in `frame` or -1. Searches
/// within radius × radius_scale × ScaleOfLevel(predicted_level) px, levels predicted ± 1,
/// accepts distance ≤ max_distance and passes the ratio test; one-to-one (a keypoint already
/// taken by a better point is given to it). `taken` (optional, size frame.size()) marks
/// keypoints that must not be used; it is updated with the new matches.
std::vector<int> MatchByProjection(const FeatureSet& frame, const FeatureGrid& grid,
                                   const OrbExtractor& extractor,
                                   const std::vector<ProjectedPoint>& points, double radius,
                                   const MatcherOptions& options,
                                   std::vector<bool>* taken = nullptr);

/// Frame-to-frame matching with known predicted positions of `prev` keypoints in `cur`
/// (pred_uv[i], or NaN to skip i): like MatchByProjection, plus the orientation-histogram
/// check on angle(cur) − angle(prev). Returns, per prev keypoint, the cur index or -1.
std::vector<int> MatchFrames(const FeatureSet& prev, const FeatureSet& cur,
                             const FeatureGrid& cur_grid, const OrbExtractor& extractor,
                             const std::vector<geometry::Vec2>& pred_uv, double radius,
                             const MatcherOptions& options);

/// Removes matches outside the three largest bins of the rotation histogram of
/// angle_b − angle_a (sets them to -1). matches[i] indexes `b` for keypoint i of `a`. As in
/// ORB-SLAM, the second and third bins count only when they hold ≥ 10 % of the largest one's.
void FilterByOrientation(const std::vector<Keypoint>& a, const std::vector<Keypoint>& b, int bins,
                         std::vector<int>* matches);

}  // namespace dspslam::features

namespace dspslam::features {

/// Brute-force matching of keypoints a_indices of `a` against b_indices of `b` for pairs that
/// pass `allowed(i, j)` (e.g. an epipolar check before triangulation): best distance
/// ≤ tight_distance, ratio test, mutual one-to-one, orientation check when enabled. Returns
/// (i, j) pairs of keypoint indices.
template <typename Allowed>
std::vector<std::pair<int, int>> MatchConstrained(const FeatureSet& a,
                                                  const std::vector<int>& a_indices,
                                                  const FeatureSet& b,
                                                  const std::vector<int>& b_indices,
                                                  Allowed&& allowed, const MatcherOptions& options);

/// The same matching where each a keypoint i is compared only with candidates(i): an iterable
/// of b indices, each in range (throws std::out_of_range otherwise), consumed before the next
/// call. For searches that narrow the candidates faster than a predicate over every pair (the
/// mapper's pencil of epipolar planes). MatchConstrained is this with b_indices filtered by
/// `allowed`; the result does not depend on the candidates' order.
template <typename Candidates>
std::vector<std::pair<int, int>> MatchCandidates(const FeatureSet& a,
                                                 const std::vector<int>& a_indices,
                                                 const FeatureSet& b, Candidates&& candidates,
                                                 const MatcherOptions& options);

}  // namespace dspslam::features

#include "features/matcher_inl.h"
