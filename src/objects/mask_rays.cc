#include "objects/mask_rays.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace dspslam::objects {

namespace {

using geometry::Vec2;
using geometry::Vec3;

// m indices spread evenly over [0, n) (all of them when m ≥ n), so the choice is deterministic
// and covers the whole mask rather than its first rows.
std::vector<int> Even(int n, int m) {
  std::vector<int> idx;
  const int k = std::min(n, m);
  for (int i = 0; i < k; ++i) idx.push_back(static_cast<int>((static_cast<long>(i) * n) / k));
  return idx;
}

bool On(const cv::Mat& m, double u, double v) {
  const int x = static_cast<int>(std::lround(u)), y = static_cast<int>(std::lround(v));
  return x >= 0 && y >= 0 && x < m.cols && y < m.rows && m.at<uint8_t>(y, x) != 0;
}

}  // namespace

std::vector<shape::DepthRay> MaskRays(const std::vector<Vec3>& points_cam, const cv::Mat& mask,
                                      const cv::Mat& any_mask,
                                      const camera::CameraModel& projection,
                                      const MaskRayOptions& options) {
  std::vector<shape::DepthRay> rays;
  if (mask.empty() || cv::countNonZero(mask) == 0) return rays;
  std::vector<shape::DepthRay> fg;
  for (const Vec3& p : points_cam) {
    if (p.z() <= 0) continue;
    const std::optional<Vec2> uv = projection.Project(p);
    if (!uv || !On(mask, uv->x(), uv->y())) continue;
    fg.push_back({p / p.z(), p.z(), false});
  }
  for (int i : Even(static_cast<int>(fg.size()), options.foreground)) rays.push_back(fg[i]);

  if (options.background <= 0) return rays;
  const cv::Rect box = cv::boundingRect(mask);
  const double mx = options.box_margin * box.width, my = options.box_margin * box.height;
  const double x0 = std::max(0.0, box.x - mx), y0 = std::max(0.0, box.y - my);
  const double x1 = std::min<double>(mask.cols - 1, box.x + box.width - 1 + mx);
  const double y1 = std::min<double>(mask.rows - 1, box.y + box.height - 1 + my);
  // A grid of about 4× the rays wanted over the grown box; the ones off every mask are kept.
  const double cell =
      std::max(1.0, std::sqrt((x1 - x0 + 1) * (y1 - y0 + 1) / (4.0 * options.background)));
  std::vector<shape::DepthRay> bg;
  for (double v = y0 + 0.5 * cell; v <= y1; v += cell) {
    for (double u = x0 + 0.5 * cell; u <= x1; u += cell) {
      if (On(any_mask, u, v)) continue;
      const std::optional<Vec3> b = projection.Unproject(Vec2(std::round(u), std::round(v)));
      if (!b || b->z() <= 0) continue;
      shape::DepthRay ray;
      ray.direction = *b / b->z();
      ray.background = true;
      bg.push_back(ray);
    }
  }
  for (int i : Even(static_cast<int>(bg.size()), options.background)) rays.push_back(bg[i]);
  return rays;
}

std::vector<shape::DepthRay> MaskRays(const std::vector<Vec3>& points_cam, const cv::Mat& mask,
                                      const cv::Mat& any_mask,
                                      const camera::VirtualPinhole& mask_camera,
                                      const MaskRayOptions& options) {
  const geometry::Mat3& R = mask_camera.R_virtual_source();
  std::vector<shape::DepthRay> rays;
  for (shape::DepthRay ray : MaskRays(mask_camera.InVirtualFrame(points_cam), mask, any_mask,
                                      mask_camera.pinhole(), options)) {
    // The virtual camera's ray (z = 1 there) in the camera's frame, scaled back to z = 1; the
    // foreground point direction × depth stays the same point.
    const Vec3 d = R.transpose() * ray.direction;
    if (!(d.z() > 1e-6)) continue;
    ray.depth *= d.z();
    ray.direction = d / d.z();
    rays.push_back(ray);
  }
  return rays;
}

}  // namespace dspslam::objects
