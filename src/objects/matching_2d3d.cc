#include "objects/matching_2d3d.h"

#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "objects/class_registry.h"

namespace dspslam::objects {
namespace {

// A point ratio no score reaches: classes the registry does not know are never matched.
constexpr double kNeverMatches = 2.0;

PointRatioFn RegistryPointRatio(const ClassRegistry& registry) {
  return [&registry](std::string_view cls) {
    const ClassOptions* c = registry.Find(cls);
    return c != nullptr ? c->point_ratio : kNeverMatches;
  };
}

// Indices in [0, n) not flagged.
std::vector<int> Unflagged(const std::vector<bool>& flagged) {
  std::vector<int> out;
  for (std::size_t k = 0; k < flagged.size(); ++k) {
    if (!flagged[k]) out.push_back(static_cast<int>(k));
  }
  return out;
}

}  // namespace

std::vector<cv::Point> ProjectToPixels(const std::vector<geometry::Vec3>& points_cam,
                                       const camera::CameraModel& camera) {
  std::vector<cv::Point> pixels;
  pixels.reserve(points_cam.size());
  for (const auto& p : points_cam) {
    const auto uv = camera.Project(p);
    if (!uv || !camera.InImage(*uv)) continue;
    // Pixel centres at integers (camera_model.h): rounding gives the pixel the point falls in.
    pixels.emplace_back(static_cast<int>(std::lround(uv->x())),
                        static_cast<int>(std::lround(uv->y())));
  }
  return pixels;
}

std::vector<MaskView> ToMaskViews(const std::vector<detect::Detection2D>& detections) {
  std::vector<MaskView> views;
  views.reserve(detections.size());
  for (const auto& d : detections) views.push_back({d.cls, d.mask, d.box});
  return views;
}

double ShareInside(const std::vector<cv::Point>& pixels, const MaskView& region) {
  if (pixels.empty()) return 0.0;
  std::size_t inside = 0;
  if (region.mask.empty()) {
    // Box only: a pixel is inside when its centre is (box edges are pixel edges).
    const cv::Rect2d& b = region.box;
    for (const auto& p : pixels) {
      inside += p.x >= b.x && p.x < b.x + b.width && p.y >= b.y && p.y < b.y + b.height;
    }
  } else {
    if (region.mask.type() != CV_8UC1) {
      throw std::invalid_argument("ShareInside: mask of class '" + region.cls +
                                  "' is not CV_8U with one channel");
    }
    const cv::Mat& m = region.mask;
    for (const auto& p : pixels) {
      if (p.x < 0 || p.y < 0 || p.x >= m.cols || p.y >= m.rows) continue;
      inside += m.at<std::uint8_t>(p.y, p.x) != 0;
    }
  }
  return static_cast<double>(inside) / static_cast<double>(pixels.size());
}

Eigen::MatrixXd ScoreMatrix(const std::vector<ProjectedDetection3D>& dets3d,
                            const std::vector<MaskView>& masks, bool class_agnostic) {
  const auto n3 = static_cast<Eigen::Index>(dets3d.size());
  const auto n2 = static_cast<Eigen::Index>(masks.size());
  // Eq. 1: −1 for pairs of different classes, so they are never even counted.
  Eigen::MatrixXd S = Eigen::MatrixXd::Constant(n3, n2, -1.0);
  for (Eigen::Index i = 0; i < n3; ++i) {
    for (Eigen::Index j = 0; j < n2; ++j) {
      if (!class_agnostic && dets3d[i].cls != masks[j].cls) continue;
      if (masks[j].views.empty()) {
        S(i, j) = ShareInside(dets3d[i].pixels, masks[j]);
      } else {
        const auto v = static_cast<size_t>(dets3d[i].view);
        const bool seen = v < masks[j].views.size() && !masks[j].views[v].empty();
        S(i, j) =
            seen ? ShareInside(dets3d[i].pixels, {masks[j].cls, masks[j].views[v], {}, {}}) : 0.0;
      }
    }
  }
  return S;
}

MatchingResult GlobalGreedyAssignment(const std::vector<ProjectedDetection3D>& dets3d,
                                      const std::vector<MaskView>& masks,
                                      const PointRatioFn& point_ratio) {
  Eigen::MatrixXd S = ScoreMatrix(dets3d, masks);
  std::vector<bool> taken3(dets3d.size(), false), taken2(masks.size(), false);
  MatchingResult result;
  while (S.size() > 0) {
    // Eq. 2: the global maximum; row-major scan with a strict '>' breaks ties towards the
    // smaller i, then the smaller j, so the result does not depend on Eigen's visiting order.
    Eigen::Index bi = 0, bj = 0;
    double best = -1.0;
    for (Eigen::Index i = 0; i < S.rows(); ++i) {
      for (Eigen::Index j = 0; j < S.cols(); ++j) {
        if (S(i, j) > best) {
          best = S(i, j);
          bi = i;
          bj = j;
        }
      }
    }
    if (!(best > 0.0)) break;  // Alg. 1: stop when no valid score S_ij > 0 is left
    if (best >= point_ratio(dets3d[bi].cls)) {
      result.matches.push_back({static_cast<int>(bi), static_cast<int>(bj), best});
      taken3[bi] = true;
      taken2[bj] = true;
      // Eq. 3: the pair is exclusive, so neither may take part in another.
      S.row(bi).setConstant(-1.0);
      S.col(bj).setConstant(-1.0);
    } else {
      // Below the class's point ratio: only this pair is ruled out (another class's lower
      // ratio may still accept a smaller score elsewhere).
      S(bi, bj) = -1.0;
    }
  }
  result.unmatched_3d = Unflagged(taken3);
  result.unmatched_2d = Unflagged(taken2);
  return result;
}

MatchingResult GlobalGreedyAssignment(const std::vector<ProjectedDetection3D>& dets3d,
                                      const std::vector<MaskView>& masks,
                                      const ClassRegistry& registry) {
  return GlobalGreedyAssignment(dets3d, masks, RegistryPointRatio(registry));
}

MatchingResult PerBoxBestAssignment(const std::vector<ProjectedDetection3D>& dets3d,
                                    const std::vector<MaskView>& masks,
                                    const PointRatioFn& point_ratio) {
  const Eigen::MatrixXd S = ScoreMatrix(dets3d, masks, /*class_agnostic=*/true);
  std::vector<bool> taken3(dets3d.size(), false), taken2(masks.size(), false);
  MatchingResult result;
  for (Eigen::Index i = 0; i < S.rows(); ++i) {
    Eigen::Index bj = -1;
    double best = 0.0;  // only scores > 0 count, as in the global version
    for (Eigen::Index j = 0; j < S.cols(); ++j) {
      if (S(i, j) > best) {
        best = S(i, j);
        bj = j;
      }
    }
    if (bj < 0 || best < point_ratio(dets3d[i].cls)) continue;
    result.matches.push_back({static_cast<int>(i), static_cast<int>(bj), best});
    taken3[i] = true;
    taken2[bj] = true;
  }
  result.unmatched_3d = Unflagged(taken3);
  result.unmatched_2d = Unflagged(taken2);
  return result;
}

MatchingResult MatchDetections(const std::vector<ProjectedDetection3D>& dets3d,
                               const std::vector<MaskView>& masks, const ClassRegistry& registry) {
  if (registry.options().matching == MatchingMode::kPerBoxBest) {
    return PerBoxBestAssignment(dets3d, masks, RegistryPointRatio(registry));
  }
  return GlobalGreedyAssignment(dets3d, masks, RegistryPointRatio(registry));
}

}  // namespace dspslam::objects
