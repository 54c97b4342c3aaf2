#include "lidar/depth_association.h"

#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "core/error.h"

namespace dspslam::lidar {
namespace {

constexpr float kEmpty = std::numeric_limits<float>::infinity();
// Windows larger than this would no longer be "the keypoint's" depth and make the look-up slow.
constexpr int kMaxWindowRadius = 32;

// Pixel (i, j) covers [i - 0.5, i + 0.5) (camera_model.h); false for NaN and off-image pixels.
inline bool PixelIndex(double u, double v, int w, int h, int* index) {
  if (!(u >= -0.5 && u < w - 0.5 && v >= -0.5 && v < h - 0.5)) return false;
  *index = static_cast<int>(v + 0.5) * w + static_cast<int>(u + 0.5);
  return true;
}

}  // namespace

void DepthAssociationOptions::Check() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("depth association: " + what);
  };
  if (window_radius_px < 0 || window_radius_px > kMaxWindowRadius) {
    fail("window_radius_px must be in [0, " + std::to_string(kMaxWindowRadius) + "]");
  }
  if (window_radius_v_px < 0 || window_radius_v_px > kMaxWindowRadius) {
    fail("window_radius_v_px must be in [0, " + std::to_string(kMaxWindowRadius) + "]");
  }
  if (!(min_depth > 0) || !std::isfinite(min_depth)) fail("min_depth must be > 0");
  if (!(max_depth > min_depth) || !std::isfinite(max_depth)) {
    fail("max_depth must be finite and > min_depth");
  }
  if (!(min_edge_m >= 0) || !std::isfinite(min_edge_m)) fail("min_edge_m must be >= 0");
  if (!(rel_edge >= 0) || !std::isfinite(rel_edge)) fail("rel_edge must be >= 0");
  // σ_z weighs the depth residual: zero would give it infinite weight.
  if (!(sigma_base_m > 0) || !std::isfinite(sigma_base_m)) fail("sigma_base_m must be > 0");
  if (!(sigma_rel >= 0) || !std::isfinite(sigma_rel)) fail("sigma_rel must be >= 0");
}

DepthAssociator::DepthAssociator(std::shared_ptr<const camera::VirtualPinhole> camera,
                                 const DepthAssociationOptions& options)
    : camera_(std::move(camera)), options_(options) {
  core::Require(camera_ != nullptr, "DepthAssociator needs a camera");
  options_.Check();
  // The z-buffer covers the image the strategy looks up in: the virtual pinhole, or the raw one.
  const bool rectify = options_.strategy == DepthStrategy::kRectifyKeypoints;
  const int w = rectify ? camera_->width() : camera_->source().width();
  const int h = rectify ? camera_->height() : camera_->source().height();
  zbuffer_.assign(static_cast<size_t>(w) * h, kEmpty);
}

void DepthAssociator::ClearZBuffer() {
  // Only the written pixels: ~10-50k of the 0.5-1.2M, instead of refilling the whole image.
  for (int i : touched_) zbuffer_[i] = kEmpty;
  touched_.clear();
}

template <typename Project>
void DepthAssociator::FillZBuffer(const std::vector<geometry::Vec3>& points_cam, int w, int h,
                                  const Project& project) {
  ClearZBuffer();
  const double z_min = options_.min_depth, z_max = options_.max_depth;
  int used = 0;
  for (const geometry::Vec3& p : points_cam) {
    // The depth gate first: it is the cheapest test and drops everything behind the camera.
    const double z = p.z();
    if (!(z >= z_min && z <= z_max)) continue;
    geometry::Vec2 uv;
    if (!project(p, &uv)) continue;
    int index;
    if (!PixelIndex(uv.x(), uv.y(), w, h, &index)) continue;
    ++used;
    float& cell = zbuffer_[index];
    if (cell == kEmpty) {
      touched_.push_back(index);
      cell = static_cast<float>(z);
    } else if (z < cell) {
      cell = static_cast<float>(z);  // nearer point occludes: REFERENCE §3 "z-buffer"
    }
  }
  stats_.points_used = used;
}

KeypointDepth DepthAssociator::LookUp(const geometry::Vec2& uv, int w, int h) {
  if (!(std::isfinite(uv.x()) && std::isfinite(uv.y()))) {
    ++stats_.no_pixel;
    return {};
  }
  const int rx = options_.window_radius_px, ry = options_.window_radius_v_px;
  const int ci = static_cast<int>(std::floor(uv.x() + 0.5));
  const int cj = static_cast<int>(std::floor(uv.y() + 0.5));
  const int i0 = std::max(ci - rx, 0), i1 = std::min(ci + rx, w - 1);
  const int j0 = std::max(cj - ry, 0), j1 = std::min(cj + ry, h - 1);
  if (i0 > i1 || j0 > j1) {
    ++stats_.no_pixel;
    return {};
  }
  // One pass gathers the spread and the sums of a least-squares plane in inverse depth: for a
  // planar surface 1/z is exactly linear in the pixel coordinates, so the plane's value at the
  // keypoint is unbiased even on the road seen at a grazing angle, where the window minimum
  // would be tens of centimetres short.
  float lo = kEmpty, hi = -kEmpty;
  Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  double nearest_d2 = std::numeric_limits<double>::infinity();
  float nearest_z = kEmpty;
  for (int j = j0; j <= j1; ++j) {
    const float* row = zbuffer_.data() + static_cast<size_t>(j) * w;
    for (int i = i0; i <= i1; ++i) {
      const float z = row[i];
      if (z == kEmpty) continue;
      lo = std::min(lo, z);
      hi = std::max(hi, z);
      const Eigen::Vector3d a(1.0, i - uv.x(), j - uv.y());
      normal += a * a.transpose();
      rhs += a / z;
      const double d2 = a.tail<2>().squaredNorm();
      if (d2 < nearest_d2) {
        nearest_d2 = d2;
        nearest_z = z;
      }
    }
  }
  if (lo == kEmpty) {
    ++stats_.no_points;
    return {};
  }
  const double spread = hi - lo;
  // A window across a silhouette mixes foreground and background: the keypoint may belong to
  // either, so it gets no depth (REFERENCE §3: spread > max(0.3 m, 3 % z)).
  if (spread > std::max(options_.min_edge_m, options_.rel_edge * lo)) {
    ++stats_.edge;
    return {};
  }
  ++stats_.valid;
  double depth = nearest_z;
  // The plane needs points on at least two rows and columns (a well-conditioned 3×3 normal
  // system: determinant not tiny against the scale of its diagonal); otherwise the nearest point
  // stands in. The result stays within the window's range.
  const double scale = normal.trace() / 3.0;
  const double det = normal.determinant();
  if (det > 1e-6 * scale * scale * scale) {
    const double inv_z = (normal.inverse() * rhs)(0);
    if (inv_z > 0) depth = std::clamp(1.0 / inv_z, double(lo), double(hi));
  }
  return {depth, options_.sigma_base_m + options_.sigma_rel * depth + 0.25 * spread};
}

std::vector<KeypointDepth> DepthAssociator::Associate(
    const std::vector<geometry::Vec2>& raw_uv,
    const std::vector<std::optional<geometry::Vec2>>& rectified,
    const std::vector<geometry::Vec3>& points_cam) {
  if (!rectified.empty() && rectified.size() != raw_uv.size()) {
    throw std::invalid_argument(
        "DepthAssociator::Associate: rectified must be empty or as long as raw_uv");
  }
  stats_ = {};
  stats_.keypoints = static_cast<int>(raw_uv.size());
  std::vector<KeypointDepth> out(raw_uv.size());

  if (options_.strategy == DepthStrategy::kRectifyKeypoints) {
    // The virtual pinhole is ideal: project inline (one division per point) instead of through
    // the virtual CameraModel call; this is the whole point of the paper's strategy.
    const camera::CameraOptions& k = camera_->pinhole().options();
    const double fx = k.fx, fy = k.fy, cx = k.cx, cy = k.cy;
    const int w = camera_->width(), h = camera_->height();
    FillZBuffer(points_cam, w, h, [&](const geometry::Vec3& p, geometry::Vec2* uv) {
      const double inv_z = 1.0 / p.z();  // z >= min_depth > 0 here
      *uv = {fx * p.x() * inv_z + cx, fy * p.y() * inv_z + cy};
      return true;
    });
    for (size_t n = 0; n < raw_uv.size(); ++n) {
      const std::optional<geometry::Vec2> uv =
          rectified.empty() ? camera_->RectifyPoint(raw_uv[n]) : rectified[n];
      if (!uv) {
        ++stats_.no_pixel;
        continue;
      }
      out[n] = LookUp(*uv, w, h);
    }
  } else {
    // Every point through the real lens model into the raw image (paper Fig. "projection
    // strategy" (a)); the keypoints are looked up where they were detected.
    const camera::CameraModel& source = camera_->source();
    const int w = source.width(), h = source.height();
    FillZBuffer(points_cam, w, h, [&](const geometry::Vec3& p, geometry::Vec2* uv) {
      const std::optional<geometry::Vec2> projected = source.Project(p);
      if (!projected) return false;
      *uv = *projected;
      return true;
    });
    for (size_t n = 0; n < raw_uv.size(); ++n) out[n] = LookUp(raw_uv[n], w, h);
  }
  return out;
}

}  // namespace dspslam::lidar
