#include "features/matcher.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

namespace dspslam::features {

void MatcherOptions::Check() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("MatcherOptions: " + what);
  };
  if (max_distance < 0 || max_distance > 256) fail("max_distance must be in [0, 256]");
  if (tight_distance < 0 || tight_distance > 256) fail("tight_distance must be in [0, 256]");
  if (!(ratio > 0.0 && ratio <= 1.0)) fail("ratio must be in (0, 1]");
  if (orientation_bins < 1 || orientation_bins > 360) fail("orientation_bins must be in [1, 360]");
}

int HammingDistance(const uint8_t* a, const uint8_t* b) {
  int bits = 0;
  for (int k = 0; k < 4; ++k) {
    uint64_t x, y;  // memcpy: descriptor rows need not be 8-byte aligned
    std::memcpy(&x, a + 8 * k, 8);
    std::memcpy(&y, b + 8 * k, 8);
    bits += __builtin_popcountll(x ^ y);
  }
  return bits;
}

FeatureGrid::FeatureGrid(const std::vector<Keypoint>& keypoints, int width, int height, int cell_px)
    : keypoints_(&keypoints), cell_px_(cell_px) {
  if (cell_px <= 0 || width <= 0 || height <= 0) {
    throw std::invalid_argument("FeatureGrid: width, height and cell_px must be > 0");
  }
  cols_ = (width + cell_px - 1) / cell_px;
  rows_ = (height + cell_px - 1) / cell_px;
  cells_.resize(static_cast<size_t>(cols_) * rows_);
  for (size_t i = 0; i < keypoints.size(); ++i) {
    const auto& uv = keypoints[i].uv;
    if (!std::isfinite(uv.x()) || !std::isfinite(uv.y())) continue;
    cells_[CellIndex(ColOf(uv.x()), RowOf(uv.y()))].push_back(static_cast<int>(i));
  }
}

int FeatureGrid::ColOf(double u) const {
  return static_cast<int>(std::clamp(std::floor(u / cell_px_), 0.0, cols_ - 1.0));
}

int FeatureGrid::RowOf(double v) const {
  return static_cast<int>(std::clamp(std::floor(v / cell_px_), 0.0, rows_ - 1.0));
}

std::vector<int> FeatureGrid::Near(const geometry::Vec2& uv, double radius, int min_level,
                                   int max_level) const {
  std::vector<int> found;
  if (!std::isfinite(uv.x()) || !std::isfinite(uv.y()) || !(radius >= 0.0)) return found;
  // Keypoints outside the image sit in the border cells, and a clamped cell range still
  // includes those cells whenever the disc reaches past the border, so the scan is exact.
  const int c0 = ColOf(uv.x() - radius), c1 = ColOf(uv.x() + radius);
  const int r0 = RowOf(uv.y() - radius), r1 = RowOf(uv.y() + radius);
  const double r2 = radius * radius;
  const auto& kps = *keypoints_;
  for (int r = r0; r <= r1; ++r) {
    for (int c = c0; c <= c1; ++c) {
      for (const int i : cells_[CellIndex(c, r)]) {
        const Keypoint& kp = kps[i];
        if (min_level >= 0 && kp.octave < min_level) continue;
        if (max_level >= 0 && kp.octave > max_level) continue;
        if ((kp.uv - uv).squaredNorm() <= r2) found.push_back(i);
      }
    }
  }
  std::sort(found.begin(), found.end());
  return found;
}

std::vector<int> MatchByProjection(const FeatureSet& frame, const FeatureGrid& grid,
                                   const OrbExtractor& extractor,
                                   const std::vector<ProjectedPoint>& points, double radius,
                                   const MatcherOptions& options, std::vector<bool>* taken) {
  if (taken != nullptr && static_cast<int>(taken->size()) != frame.size()) {
    throw std::invalid_argument("MatchByProjection: taken must have one entry per keypoint");
  }
  std::vector<int> result(points.size(), -1);
  // Per keypoint: the point holding it and that point's distance, so a better point later in
  // the list takes it over.
  std::vector<int> owner(frame.size(), -1);
  std::vector<int> owner_distance(frame.size(), std::numeric_limits<int>::max());
  const int top_level = extractor.num_levels() - 1;
  for (size_t p = 0; p < points.size(); ++p) {
    const ProjectedPoint& point = points[p];
    if (point.descriptor == nullptr || !std::isfinite(point.uv.x()) ||
        !std::isfinite(point.uv.y())) {
      continue;
    }
    int min_level = -1, max_level = -1;
    double scale = 1.0;
    if (point.predicted_level >= 0) {
      const int level = std::min(point.predicted_level, top_level);
      scale = extractor.ScaleOfLevel(level);
      min_level = std::max(0, level - 1);
      max_level = level + 1;
    }
    const double r = radius * point.radius_scale * scale;
    int best = std::numeric_limits<int>::max(), second = std::numeric_limits<int>::max();
    int best_index = -1;
    for (const int i : grid.Near(point.uv, r, min_level, max_level)) {
      if (taken != nullptr && (*taken)[i]) continue;
      const int d = HammingDistance(point.descriptor, frame.descriptor(i));
      if (d < best) {
        second = best;
        best = d;
        best_index = i;
      } else if (d < second) {
        second = d;
      }
    }
    if (best_index < 0 || best > options.max_distance) continue;
    if (second != std::numeric_limits<int>::max() &&
        !(best < options.ratio * static_cast<double>(second))) {
      continue;
    }
    if (best >= owner_distance[best_index]) continue;  // ties: the earlier point keeps it
    if (owner[best_index] >= 0) result[owner[best_index]] = -1;
    owner[best_index] = static_cast<int>(p);
    owner_distance[best_index] = best;
    result[p] = best_index;
  }
  if (taken != nullptr) {
    for (const int i : result) {
      if (i >= 0) (*taken)[i] = true;
    }
  }
  return result;
}

std::vector<int> MatchFrames(const FeatureSet& prev, const FeatureSet& cur,
                             const FeatureGrid& cur_grid, const OrbExtractor& extractor,
                             const std::vector<geometry::Vec2>& pred_uv, double radius,
                             const MatcherOptions& options) {
  if (static_cast<int>(pred_uv.size()) != prev.size()) {
    throw std::invalid_argument("MatchFrames: pred_uv must have one entry per prev keypoint");
  }
  std::vector<ProjectedPoint> points(prev.size());
  for (int i = 0; i < prev.size(); ++i) {
    points[i].uv = pred_uv[i];
    points[i].predicted_level = prev.keypoints[i].octave;
    points[i].descriptor = prev.descriptor(i);
  }
  std::vector<int> matches =
      MatchByProjection(cur, cur_grid, extractor, points, radius, options, nullptr);
  if (options.check_orientation) {
    FilterByOrientation(prev.keypoints, cur.keypoints, options.orientation_bins, &matches);
  }
  return matches;
}

void FilterByOrientation(const std::vector<Keypoint>& a, const std::vector<Keypoint>& b, int bins,
                         std::vector<int>* matches) {
  if (bins < 1) throw std::invalid_argument("FilterByOrientation: bins must be >= 1");
  if (matches->size() != a.size()) {
    throw std::invalid_argument("FilterByOrientation: matches must have one entry per keypoint");
  }
  std::vector<int> bin_of(a.size(), -1);
  std::vector<int> count(bins, 0);
  for (size_t i = 0; i < a.size(); ++i) {
    const int j = (*matches)[i];
    if (j < 0) continue;
    if (j >= static_cast<int>(b.size())) {
      throw std::out_of_range("FilterByOrientation: match index beyond b");
    }
    double diff = std::fmod(static_cast<double>(b[j].angle_deg) - a[i].angle_deg, 360.0);
    if (diff < 0.0) diff += 360.0;
    bin_of[i] = std::min(bins - 1, static_cast<int>(diff * bins / 360.0));
    ++count[bin_of[i]];
  }
  // The three fullest bins (ties: lower bin).
  int top[3] = {-1, -1, -1};
  for (int k = 0; k < bins; ++k) {
    if (count[k] == 0) continue;
    for (int t = 0; t < 3; ++t) {
      if (top[t] < 0 || count[k] > count[top[t]]) {
        for (int u = 2; u > t; --u) top[u] = top[u - 1];
        top[t] = k;
        break;
      }
    }
  }
  std::vector<bool> keep(bins, false);
  for (int t = 0; t < 3; ++t) {
    // As in ORB-SLAM, a runner-up bin far smaller than the fullest one is noise, not a second
    // mode (e.g. a rotation straddling a bin edge), and is dropped too.
    if (top[t] >= 0 && (t == 0 || count[top[t]] >= 0.1 * count[top[0]])) keep[top[t]] = true;
  }
  for (size_t i = 0; i < a.size(); ++i) {
    if (bin_of[i] >= 0 && !keep[bin_of[i]]) (*matches)[i] = -1;
  }
}

}  // namespace dspslam::features
