#include "features/orb_extractor.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <stdexcept>
#include <string>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

namespace dspslam::features {
namespace {

constexpr int kPatchRadius = 15;  // intensity-centroid patch (a 31 px disc, as in ORB)
constexpr int kPatchSize = 31;    // rBRIEF patch; its tests reach 13 · sqrt(2) < 19 px
constexpr int kCellPx = 35;  // FAST cells: small enough that low-texture areas still get corners
static_assert(OrbExtractor::kBorderPx > kPatchRadius);
static_assert(OrbExtractor::kBorderPx >= 19);  // the rotated rBRIEF tests stay inside the level

/// A FAST corner in level pixel coordinates.
struct Corner {
  int x, y;
  float response;
};

/// Row extents of the orientation disc: (u, v) with u² + v² <= R² + R, a set symmetric under
/// u <-> v so the centroid angle turns exactly with the image.
std::vector<int> MakeDiscRows() {
  std::vector<int> rows(kPatchRadius + 1);
  for (int v = 0; v <= kPatchRadius; ++v) {
    rows[v] = static_cast<int>(std::floor(
        std::sqrt(static_cast<double>(kPatchRadius * kPatchRadius + kPatchRadius - v * v))));
  }
  return rows;
}

/// Orientation of the intensity centroid of the disc around (x, y), degrees in [0, 360).
float CentroidAngle(const cv::Mat& image, int x, int y, const std::vector<int>& disc_rows) {
  const uint8_t* centre = image.ptr<uint8_t>(y) + x;
  const int step = static_cast<int>(image.step1());
  int m10 = 0, m01 = 0;
  for (int u = -kPatchRadius; u <= kPatchRadius; ++u) m10 += u * centre[u];
  // Rows v and -v together: their sum weights m10, their difference weights m01.
  for (int v = 1; v <= kPatchRadius; ++v) {
    const uint8_t* below = centre + v * step;
    const uint8_t* above = centre - v * step;
    const int d = disc_rows[v];
    int row_diff = 0;
    for (int u = -d; u <= d; ++u) {
      const int b = below[u], a = above[u];
      row_diff += b - a;
      m10 += u * (b + a);
    }
    m01 += v * row_diff;
  }
  if (m10 == 0 && m01 == 0) return 0.0f;
  float deg = static_cast<float>(std::atan2(static_cast<double>(m01), static_cast<double>(m10)) *
                                 (180.0 / std::numbers::pi));
  if (deg < 0.0f) deg += 360.0f;
  if (deg >= 360.0f) deg -= 360.0f;
  return deg;
}

/// Quadtree over `corners` in the box [x0, x1) × [y0, y1): nodes are split in breadth-first
/// rounds (so the subdivision stays uniform over the image), the last round splitting the most
/// crowded nodes first, until there are `quota` nodes; each node keeps its strongest corner.
/// Returns the kept indices, strongest first, at most `quota`.
std::vector<int> Distribute(const std::vector<Corner>& corners, double x0, double y0, double x1,
                            double y1, int quota) {
  struct Node {
    double x0, y0, x1, y1;
    std::vector<int> members;
  };
  std::vector<int> kept;
  if (quota <= 0 || corners.empty()) return kept;
  auto strongest_first = [&corners](int a, int b) {
    if (corners[a].response != corners[b].response) {
      return corners[a].response > corners[b].response;
    }
    return a < b;
  };
  if (static_cast<int>(corners.size()) <= quota) {
    kept.resize(corners.size());
    for (size_t i = 0; i < corners.size(); ++i) kept[i] = static_cast<int>(i);
    std::sort(kept.begin(), kept.end(), strongest_first);
    return kept;
  }

  const double w = x1 - x0, h = y1 - y0;
  const int n_roots = std::max(1, static_cast<int>(std::lround(w / h)));
  std::vector<Node> nodes;
  for (int r = 0; r < n_roots; ++r) {
    nodes.push_back({x0 + w * r / n_roots, y0, x0 + w * (r + 1) / n_roots, y1, {}});
  }
  for (size_t i = 0; i < corners.size(); ++i) {
    const int r = std::clamp(static_cast<int>((corners[i].x - x0) * n_roots / w), 0, n_roots - 1);
    nodes[r].members.push_back(static_cast<int>(i));
  }
  std::erase_if(nodes, [](const Node& n) { return n.members.empty(); });

  auto splittable = [](const Node& n) {
    return n.members.size() > 1 && (n.x1 - n.x0 >= 1.0 || n.y1 - n.y0 >= 1.0);
  };
  // Appends the non-empty children of `n` to `out`.
  auto split = [&corners](Node&& n, std::vector<Node>* out) {
    const double xm = 0.5 * (n.x0 + n.x1), ym = 0.5 * (n.y0 + n.y1);
    Node child[4] = {{n.x0, n.y0, xm, ym, {}},
                     {xm, n.y0, n.x1, ym, {}},
                     {n.x0, ym, xm, n.y1, {}},
                     {xm, ym, n.x1, n.y1, {}}};
    for (const int i : n.members) {
      const int k = (corners[i].x < xm ? 0 : 1) + (corners[i].y < ym ? 0 : 2);
      child[k].members.push_back(i);
    }
    for (auto& c : child) {
      if (!c.members.empty()) out->push_back(std::move(c));
    }
  };

  while (static_cast<int>(nodes.size()) < quota) {
    std::vector<int> to_split;
    for (size_t i = 0; i < nodes.size(); ++i) {
      if (splittable(nodes[i])) to_split.push_back(static_cast<int>(i));
    }
    if (to_split.empty()) break;
    std::vector<Node> next;
    if (nodes.size() + 3 * to_split.size() <= static_cast<size_t>(quota)) {
      for (auto& n : nodes) {
        if (splittable(n)) {
          split(std::move(n), &next);
        } else {
          next.push_back(std::move(n));
        }
      }
    } else {
      // Last round: only as many splits as the quota needs, most crowded nodes first.
      std::stable_sort(to_split.begin(), to_split.end(), [&nodes](int a, int b) {
        return nodes[a].members.size() > nodes[b].members.size();
      });
      std::vector<bool> is_split(nodes.size(), false);
      size_t count = nodes.size();
      for (const int i : to_split) {
        if (count >= static_cast<size_t>(quota)) break;
        const size_t before = next.size();
        split(std::move(nodes[i]), &next);
        count += next.size() - before - 1;
        is_split[i] = true;
      }
      for (size_t i = 0; i < nodes.size(); ++i) {
        if (!is_split[i]) next.push_back(std::move(nodes[i]));
      }
    }
    nodes = std::move(next);
  }

  kept.reserve(nodes.size());
  for (const auto& n : nodes) {
    kept.push_back(*std::min_element(n.members.begin(), n.members.end(), strongest_first));
  }
  std::sort(kept.begin(), kept.end(), strongest_first);
  if (static_cast<int>(kept.size()) > quota) kept.resize(quota);
  return kept;
}

}  // namespace

OrbExtractor::OrbExtractor(const OrbOptions& options) : options_(options) {
  options_.Check();
  scales_.resize(options_.num_levels);
  for (int l = 0; l < options_.num_levels; ++l) scales_[l] = std::pow(options_.scale_factor, l);
  // Quota per level proportional to the level's area: a geometric series of ratio 1 / scale².
  const double f = 1.0 / (options_.scale_factor * options_.scale_factor);
  const double first = options_.num_features * (1.0 - f) / (1.0 - std::pow(f, options_.num_levels));
  quotas_.resize(options_.num_levels);
  int assigned = 0;
  for (int l = 0; l + 1 < options_.num_levels; ++l) {
    quotas_[l] = static_cast<int>(std::lround(first * std::pow(f, l)));
    assigned += quotas_[l];
  }
  quotas_.back() = std::max(0, options_.num_features - assigned);
  disc_rows_ = MakeDiscRows();
}

double OrbExtractor::ScaleOfLevel(int level) const {
  if (level < 0 || level >= options_.num_levels) {
    throw std::out_of_range("OrbExtractor::ScaleOfLevel: level " + std::to_string(level) +
                            " outside [0, " + std::to_string(options_.num_levels) + ")");
  }
  return scales_[level];
}

int OrbExtractor::PredictLevel(double distance, double ref_distance, int ref_level) const {
  if (!(distance > 0.0) || !(ref_distance > 0.0)) return std::clamp(ref_level, 0, num_levels() - 1);
  // The point was seen at ref_level from ref_distance, so at level 0 it would have been seen
  // from ref_distance × scale^ref_level; the level is the number of scale steps closer.
  const double steps = std::log(ref_distance / distance) / std::log(options_.scale_factor);
  // The epsilon keeps an unchanged distance on ref_level despite rounding in the logarithms.
  const int level = ref_level + static_cast<int>(std::ceil(steps - 1e-9));
  return std::clamp(level, 0, num_levels() - 1);
}

cv::Size OrbExtractor::LevelSize(cv::Size image, int level) const {
  const double s = ScaleOfLevel(level);
  return {static_cast<int>(std::lround(image.width / s)),
          static_cast<int>(std::lround(image.height / s))};
}

FeatureSet OrbExtractor::Extract(const cv::Mat& image, const cv::Mat& mask) const {
  FeatureSet out;
  out.descriptors.create(0, 32, CV_8U);
  if (image.empty()) return out;
  if (image.depth() != CV_8U ||
      (image.channels() != 1 && image.channels() != 3 && image.channels() != 4)) {
    throw std::invalid_argument("OrbExtractor::Extract: need an 8-bit grey, BGR or BGRA image");
  }
  if (!mask.empty() && (mask.type() != CV_8UC1 || mask.size() != image.size())) {
    throw std::invalid_argument("OrbExtractor::Extract: mask must be CV_8UC1 of the image size");
  }
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  } else {
    grey = image;
  }

  const cv::Size size0 = grey.size();
  // Each level must leave room for at least a few corners inside the border.
  constexpr int kMinInner = 8;
  std::vector<cv::Mat> levels;
  for (int l = 0; l < options_.num_levels; ++l) {
    const cv::Size s = LevelSize(size0, l);
    if (s.width < 2 * kBorderPx + kMinInner || s.height < 2 * kBorderPx + kMinInner) break;
    if (l == 0) {
      levels.push_back(grey);
    } else {
      // Chained like ORB-SLAM: each level from the previous one, bilinear.
      cv::Mat level;
      cv::resize(levels.back(), level, s, 0, 0, cv::INTER_LINEAR);
      levels.push_back(std::move(level));
    }
  }

  std::vector<std::vector<uint8_t>> level_descriptors(levels.size());
  // One level per call, no detection: only the descriptor of given keypoints is used. Its own
  // border filter must not be stricter than ours. Made per call: cv::ORB promises no thread
  // safety of a shared instance.
  const cv::Ptr<cv::ORB> describer =
      cv::ORB::create(options_.num_features, 1.2f, 1, kBorderPx, 0, 2, cv::ORB::HARRIS_SCORE,
                      kPatchSize, options_.ini_fast_threshold);
  int carry = 0;  // quota a level could not fill, offered to the next one
  std::vector<Corner> kept_corners;
  std::vector<cv::KeyPoint> fast;
  for (size_t l = 0; l < levels.size(); ++l) {
    const cv::Mat& img = levels[l];
    const int w = img.cols, h = img.rows;
    // Level pixel (x, y) has its centre at ((x + 0.5) sx - 0.5, (y + 0.5) sy - 0.5) at level 0:
    // cv::resize aligns pixel areas, and chained resizes compose to the overall ratio.
    const double sx = static_cast<double>(size0.width) / w;
    const double sy = static_cast<double>(size0.height) / h;
    auto to_level0 = [sx, sy](int x, int y) {
      return geometry::Vec2((x + 0.5) * sx - 0.5, (y + 0.5) * sy - 0.5);
    };

    // ORB-SLAM's two FAST passes: the high threshold over the level, then the low one in the
    // cells where the first found nothing (each cell's search area grown by 4 px so FAST's
    // 3 px ring and the non-max suppression see the pixels around the cell).
    const int x0 = kBorderPx, y0 = kBorderPx, x1 = w - kBorderPx, y1 = h - kBorderPx;
    const int cols = std::max(1, static_cast<int>(std::lround((x1 - x0) / double{kCellPx})));
    const int rows = std::max(1, static_cast<int>(std::lround((y1 - y0) / double{kCellPx})));
    // First pixel of a cell: the smallest x with cell_of(x) == c.
    auto col_start = [&](int c) { return x0 + (c * (x1 - x0) + cols - 1) / cols; };
    auto row_start = [&](int r) { return y0 + (r * (y1 - y0) + rows - 1) / rows; };
    auto cell_of = [&](int x, int y) {
      const int cx = std::min(cols - 1, (x - x0) * cols / (x1 - x0));
      const int cy = std::min(rows - 1, (y - y0) * rows / (y1 - y0));
      return cy * cols + cx;
    };
    auto masked = [&](int x, int y) {
      if (mask.empty()) return false;
      const geometry::Vec2 uv = to_level0(x, y);
      const int mu = std::clamp(static_cast<int>(std::lround(uv.x())), 0, size0.width - 1);
      const int mv = std::clamp(static_cast<int>(std::lround(uv.y())), 0, size0.height - 1);
      return mask.at<uint8_t>(mv, mu) == 0;
    };
    constexpr int kMargin = 4;
    kept_corners.clear();
    std::vector<uint8_t> cell_found(static_cast<size_t>(cols) * rows, 0);
    {
      const cv::Rect roi(x0 - kMargin, y0 - kMargin, x1 - x0 + 2 * kMargin, y1 - y0 + 2 * kMargin);
      fast.clear();
      cv::FAST(img(roi), fast, options_.ini_fast_threshold, /*nonmaxSuppression=*/true);
      for (const auto& kp : fast) {
        const int x = cvRound(kp.pt.x) + roi.x, y = cvRound(kp.pt.y) + roi.y;
        if (x < x0 || x >= x1 || y < y0 || y >= y1 || masked(x, y)) continue;
        kept_corners.push_back({x, y, kp.response});
        cell_found[cell_of(x, y)] = 1;
      }
    }
    for (int r = 0; r < rows; ++r) {
      for (int c = 0; c < cols; ++c) {
        if (cell_found[r * cols + c]) continue;
        const int cx0 = col_start(c), cx1 = col_start(c + 1);
        const int cy0 = row_start(r), cy1 = row_start(r + 1);
        const cv::Rect roi(cx0 - kMargin, cy0 - kMargin, cx1 - cx0 + 2 * kMargin,
                           cy1 - cy0 + 2 * kMargin);
        fast.clear();
        cv::FAST(img(roi), fast, options_.min_fast_threshold, /*nonmaxSuppression=*/true);
        for (const auto& kp : fast) {
          const int x = cvRound(kp.pt.x) + roi.x, y = cvRound(kp.pt.y) + roi.y;
          if (x < cx0 || x >= cx1 || y < cy0 || y >= cy1 || masked(x, y)) continue;
          kept_corners.push_back({x, y, kp.response});
        }
      }
    }

    const int quota = quotas_[l] + carry;
    const std::vector<int> selected = Distribute(kept_corners, x0, y0, x1, y1, quota);
    carry = quota - static_cast<int>(selected.size());
    if (selected.empty()) continue;

    // rBRIEF descriptors (OpenCV's learned 256-test pattern, on the level blurred 7 × 7,
    // σ = 2, as ORB and ORB-SLAM do; the same bits as ORB vocabularies were trained on), for
    // our keypoints with our angles. class_id carries each keypoint's index through
    // cv::ORB::compute, which may drop (border) or reorder keypoints: rows are placed by it.
    std::vector<cv::KeyPoint> cv_kps;
    cv_kps.reserve(selected.size());
    for (size_t k = 0; k < selected.size(); ++k) {
      const Corner& c = kept_corners[selected[k]];
      const float angle = CentroidAngle(img, c.x, c.y, disc_rows_);
      cv_kps.emplace_back(cv::Point2f(static_cast<float>(c.x), static_cast<float>(c.y)),
                          static_cast<float>(kPatchSize), angle, c.response, 0,
                          static_cast<int>(k));
    }
    const std::vector<cv::KeyPoint> wanted = cv_kps;
    cv::Mat desc;
    describer->compute(img, cv_kps, desc);
    if (desc.rows != static_cast<int>(cv_kps.size()) || (desc.rows > 0 && desc.cols != 32)) {
      throw std::logic_error("OrbExtractor: cv::ORB::compute returned unexpected descriptors");
    }
    std::vector<int> row_of(wanted.size(), -1);
    for (int r = 0; r < desc.rows; ++r) {
      const cv::KeyPoint& got = cv_kps[r];
      const cv::KeyPoint& asked = wanted.at(got.class_id);
      // A changed position or angle would mean the descriptor is not the one we asked for.
      if (got.pt != asked.pt || got.angle != asked.angle) {
        throw std::logic_error("OrbExtractor: cv::ORB::compute changed a keypoint");
      }
      row_of[got.class_id] = r;
    }
    auto& rows_out = level_descriptors[l];
    rows_out.reserve(32 * wanted.size());
    for (size_t k = 0; k < wanted.size(); ++k) {
      if (row_of[k] < 0) continue;  // dropped by OpenCV: not returned without a descriptor
      Keypoint kp;
      kp.uv = to_level0(cvRound(wanted[k].pt.x), cvRound(wanted[k].pt.y));
      kp.angle_deg = wanted[k].angle;
      kp.response = wanted[k].response;
      kp.octave = static_cast<int>(l);
      const uint8_t* row = desc.ptr<uint8_t>(row_of[k]);
      rows_out.insert(rows_out.end(), row, row + 32);
      out.keypoints.push_back(kp);
    }
  }

  out.descriptors.create(out.size(), 32, CV_8U);
  int row = 0;
  for (const auto& desc : level_descriptors) {
    if (desc.empty()) continue;
    std::memcpy(out.descriptors.ptr<uint8_t>(row), desc.data(), desc.size());
    row += static_cast<int>(desc.size() / 32);
  }
  return out;
}

}  // namespace dspslam::features
