#include "camera/mask_rectification.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace dspslam::camera {
namespace {

// Polygons are drawn with sub-pixel vertices: cv::fillPoly's `shift` = 8 fractional bits.
constexpr int kShift = 8;
constexpr double kFixedScale = 1 << kShift;
// Rectified points are kept within ±kMaxCoord px so the fixed-point values fit in an int.
constexpr double kMaxCoord = 1 << 20;
// Tangents are taken between contour points ±kTangentSpan apart (smooths the pixel staircase).
constexpr int kTangentSpan = 2;

// Pixel conventions (why the half-pixel compensation exists). A contour from findContours
// runs through the *centres* of the boundary pixels, while the region they stand for is the
// union of the pixel squares, which reaches o(n) = 0.5·max(|n_x|, |n_y|)·n beyond that polygon
// along the normal n pointing away from the foreground (0.5 px for an axis-aligned edge,
// 0.35 px at 45°: the mean offset of a staircase of unit squares). cv::fillPoly with LINE_8
// fills the centres inside a polygon *and* the pixels its edges pass through, i.e. it grows the
// polygon by the same o(n') in the output image. Without a lens the two cancel and
// fillPoly(findContours(m)) == m. Under the fisheye → pinhole magnification M the true boundary
// lies M·o(n) beyond the rectified polygon but the rasteriser only adds o(n'), so the mask
// shrinks by about (M − 1)·o along its whole perimeter (IoU 0.93 instead of 0.99 for a
// pedestrian-sized mask at 160° field of view). Fix: move each point onto the true boundary
// before rectifying (+o(n) in the raw image), and take the rasteriser's growth back off after
// (−o(n') in the virtual image). The same holds for hole borders, with n pointing into the hole.
Vec2 HalfPixelOffset(const Vec2& n) { return 0.5 * std::max(std::abs(n.x()), std::abs(n.y())) * n; }

// Unit normal at point i of a closed chain, pointing away from the foreground. findContours
// traces outer borders and hole borders with the foreground on the same side, so one formula
// serves both (for a hole it points into the hole). Zero where the chain folds back on itself
// (tips of one-pixel-wide lines, single pixels).
template <typename PointAt>
Vec2 AwayNormal(PointAt point_at, int i, int n) {
  const int k = std::min(kTangentSpan, (n - 1) / 2);
  if (k < 1) return Vec2::Zero();
  const Vec2 t = point_at((i + k) % n) - point_at((i - k + n) % n);
  const double len = t.norm();
  if (len == 0) return Vec2::Zero();
  return Vec2(-t.y(), t.x()) / len;
}

class ContourRectifier {
 public:
  ContourRectifier(const VirtualPinhole& virtual_camera, const MaskRectificationOptions& options)
      : vc_(virtual_camera), options_(options) {}

  // Rectified polygon (fixed point, kShift bits) of one contour; empty when no point survives.
  std::vector<cv::Point> Rectify(const std::vector<cv::Point>& contour) {
    const int n = static_cast<int>(contour.size());
    const auto raw_at = [&](int i) { return Vec2(contour[i].x, contour[i].y); };
    rectified_.clear();
    for (int i = 0; i < n; ++i) {
      Vec2 p = raw_at(i);
      if (options_.half_pixel_compensation) p += HalfPixelOffset(AwayNormal(raw_at, i, n));
      if (const auto q = RectifyOne(p)) rectified_.push_back(*q);
    }
    const int m = static_cast<int>(rectified_.size());
    const auto rect_at = [&](int i) { return rectified_[i]; };
    std::vector<cv::Point> polygon(m);
    for (int i = 0; i < m; ++i) {
      Vec2 q = rectified_[i];
      if (options_.half_pixel_compensation) q -= HalfPixelOffset(AwayNormal(rect_at, i, m));
      q = q.cwiseMax(-kMaxCoord).cwiseMin(kMaxCoord);
      polygon[i] = cv::Point(static_cast<int>(std::lround(q.x() * kFixedScale)),
                             static_cast<int>(std::lround(q.y() * kFixedScale)));
    }
    return polygon;
  }

 private:
  std::optional<Vec2> RectifyOne(const Vec2& raw_uv) const {
    if (auto q = vc_.RectifyPoint(raw_uv)) return q;
    if (options_.failed_points == FailedPointPolicy::kDrop) return std::nullopt;
    // Clamp: keep the point's direction around the axis, put it just in front of the virtual
    // image plane, so the polygon still runs off the image on the correct side.
    Vec3 bearing;
    if (const auto b = vc_.source().Unproject(raw_uv)) {
      bearing = *b;
    } else {
      const CameraOptions& o = vc_.source().options();
      bearing = Vec3((raw_uv.x() - o.cx) / o.fx, (raw_uv.y() - o.cy) / o.fy, 0.0);
    }
    const Vec2 dir = (vc_.R_virtual_source() * bearing).head<2>();
    if (!(dir.norm() > 0)) return std::nullopt;
    const double z = options_.clamp_bearing_z;
    const Vec2 xy = dir.normalized() * std::sqrt(1 - z * z);
    return vc_.pinhole().Project(Vec3(xy.x(), xy.y(), z));
  }

  const VirtualPinhole& vc_;
  const MaskRectificationOptions& options_;
  std::vector<Vec2> rectified_;  // scratch, reused across contours
};

void CheckRawMask(const cv::Mat& raw_mask, const CameraModel& source) {
  core::Require(raw_mask.type() == CV_8UC1, "mask rectification needs a CV_8UC1 mask");
  core::Require(raw_mask.cols == source.width() && raw_mask.rows == source.height(),
                "mask rectification: mask size differs from the source camera's");
}

}  // namespace

void MaskRectificationOptions::Check() const {
  if (!(clamp_bearing_z > 0 && clamp_bearing_z < 1)) {
    throw std::invalid_argument("camera: mask rectification clamp_bearing_z must be in (0, 1)");
  }
}

cv::Mat RectifyMaskByContour(const cv::Mat& raw_mask, const VirtualPinhole& virtual_camera,
                             const MaskRectificationOptions& options) {
  CheckRawMask(raw_mask, virtual_camera.source());
  // findContours copies the whole image it is given; the bounding box keeps that copy (and the
  // page faults of a fresh megabyte-sized buffer) to the object's size.
  cv::Mat out;
  RectifyMaskByContour(raw_mask, cv::boundingRect(raw_mask), virtual_camera, &out, options);
  return out;
}

void RectifyMaskByContour(const cv::Mat& raw_mask, const cv::Rect& roi,
                          const VirtualPinhole& virtual_camera, cv::Mat* rectified,
                          const MaskRectificationOptions& options) {
  core::Require(rectified != nullptr, "RectifyMaskByContour needs an output mask");
  options.Check();
  CheckRawMask(raw_mask, virtual_camera.source());
  cv::Mat& out = *rectified;
  out.create(virtual_camera.height(), virtual_camera.width(), CV_8UC1);
  out.setTo(cv::Scalar(0));
  const cv::Rect box = roi & cv::Rect(0, 0, raw_mask.cols, raw_mask.rows);
  if (box.empty()) return;

  std::vector<std::vector<cv::Point>> contours;
  std::vector<cv::Vec4i> hierarchy;  // next, previous, first child, parent
  cv::findContours(raw_mask(box), contours, hierarchy, cv::RETR_CCOMP, cv::CHAIN_APPROX_NONE,
                   box.tl());

  // RETR_CCOMP has two levels: outer borders (no parent) and their holes; an island inside a
  // hole is again an outer border. Each outer border is drawn together with its holes in one
  // even-odd fillPoly: the holes stay 0 while the pixels on their borders stay 255 (filling a
  // hole with 0 in a second call would also erase its border pixels, since fillPoly's edges are
  // inclusive, and grow every hole by a pixel). Drawing components by decreasing area paints a
  // container before anything inside its holes, so islands survive.
  std::vector<int> outers;
  std::vector<double> areas(contours.size(), 0);
  for (int i = 0; i < static_cast<int>(contours.size()); ++i) {
    if (hierarchy[i][3] >= 0) continue;
    outers.push_back(i);
    areas[i] = cv::contourArea(contours[i]);
  }
  std::stable_sort(outers.begin(), outers.end(), [&](int a, int b) { return areas[a] > areas[b]; });

  ContourRectifier rectifier(virtual_camera, options);
  std::vector<std::vector<cv::Point>> component;
  for (int outer : outers) {
    component.clear();
    component.push_back(rectifier.Rectify(contours[outer]));
    if (component[0].empty()) continue;
    for (int hole = hierarchy[outer][2]; hole >= 0; hole = hierarchy[hole][0]) {
      component.push_back(rectifier.Rectify(contours[hole]));
      if (component.back().empty()) component.pop_back();
    }
    cv::fillPoly(out, component, cv::Scalar(255), cv::LINE_8, kShift);
  }
}

MaskRemapper::MaskRemapper(const VirtualPinhole& virtual_camera)
    : raw_width_(virtual_camera.source().width()),
      raw_height_(virtual_camera.source().height()),
      map_(virtual_camera.height(), virtual_camera.width(), CV_16SC2) {
  core::Require(raw_width_ <= std::numeric_limits<int16_t>::max() &&
                    raw_height_ <= std::numeric_limits<int16_t>::max(),
                "MaskRemapper: raw image too large for a 16-bit map");
  for (int v = 0; v < map_.rows; ++v) {
    auto* row = map_.ptr<cv::Vec2s>(v);
    for (int u = 0; u < map_.cols; ++u) {
      row[u] = cv::Vec2s(-1, -1);  // outside: remap's constant border gives 0
      const auto raw = virtual_camera.DistortPoint(Vec2(u, v));
      if (!raw) continue;
      // Nearest raw pixel: centres are at integers, so rounding picks the pixel containing it.
      const long x = std::lround(raw->x()), y = std::lround(raw->y());
      if (x < 0 || y < 0 || x >= raw_width_ || y >= raw_height_) continue;
      row[u] = cv::Vec2s(static_cast<int16_t>(x), static_cast<int16_t>(y));
    }
  }
}

cv::Mat MaskRemapper::Rectify(const cv::Mat& raw_mask) const {
  cv::Mat out;
  Rectify(raw_mask, &out);
  return out;
}

void MaskRemapper::Rectify(const cv::Mat& raw_mask, cv::Mat* rectified) const {
  core::Require(raw_mask.type() == CV_8UC1, "MaskRemapper needs a CV_8UC1 mask");
  core::Require(raw_mask.cols == raw_width_ && raw_mask.rows == raw_height_,
                "MaskRemapper: mask size differs from the source camera's");
  cv::remap(raw_mask, *rectified, map_, cv::noArray(), cv::INTER_NEAREST, cv::BORDER_CONSTANT,
            cv::Scalar(0));
  cv::compare(*rectified, 0, *rectified, cv::CMP_GT);  // any non-zero label -> 255
}

cv::Mat RectifyMaskByRemap(const cv::Mat& raw_mask, const VirtualPinhole& virtual_camera) {
  return MaskRemapper(virtual_camera).Rectify(raw_mask);
}

double MaskIoU(const cv::Mat& a, const cv::Mat& b) {
  core::Require(a.size() == b.size() && a.type() == CV_8UC1 && b.type() == CV_8UC1,
                "MaskIoU needs two CV_8UC1 masks of one size");
  cv::Mat a_in = a != 0, b_in = b != 0;
  const int inter = cv::countNonZero(a_in & b_in);
  const int uni = cv::countNonZero(a_in | b_in);
  return uni == 0 ? 1.0 : static_cast<double>(inter) / uni;
}

}  // namespace dspslam::camera
