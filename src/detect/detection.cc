#include "detect/detection.h"

#include <cmath>

namespace dspslam::detect {
namespace {

using Polygon = std::vector<geometry::Vec2>;

double Cross(const geometry::Vec2& a, const geometry::Vec2& b) {
  return a.x() * b.y() - a.y() * b.x();
}

double Area(const Polygon& p) {
  double a = 0;
  for (size_t i = 0; i < p.size(); ++i) a += Cross(p[i], p[(i + 1) % p.size()]);
  return 0.5 * a;
}

/// Clips convex `subject` by convex counter-clockwise `clip` (Sutherland–Hodgman): both
/// footprints are rectangles, so this is exact and needs no general polygon library.
Polygon ClipConvex(Polygon subject, const Polygon& clip) {
  for (size_t e = 0; e < clip.size() && !subject.empty(); ++e) {
    const geometry::Vec2& a = clip[e];
    const geometry::Vec2 edge = clip[(e + 1) % clip.size()] - a;
    Polygon out;
    for (size_t i = 0; i < subject.size(); ++i) {
      const geometry::Vec2& p = subject[i];
      const geometry::Vec2& q = subject[(i + 1) % subject.size()];
      const double sp = Cross(edge, p - a), sq = Cross(edge, q - a);
      if (sp >= 0) out.push_back(p);
      if ((sp >= 0) != (sq >= 0)) out.push_back(p + (q - p) * (sp / (sp - sq)));
    }
    subject = std::move(out);
  }
  return subject;
}

}  // namespace

bool Detection3D::Contains(const geometry::Vec3& p_lidar, double margin) const {
  const geometry::Vec3 d = p_lidar - centre;
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double x = c * d.x() + s * d.y();  // into the box frame (rotate by -yaw)
  const double y = -s * d.x() + c * d.y();
  return std::abs(x) <= 0.5 * dimensions.x() + margin &&
         std::abs(y) <= 0.5 * dimensions.y() + margin &&
         std::abs(d.z()) <= 0.5 * dimensions.z() + margin;
}

std::vector<geometry::Vec2> Detection3D::FootprintCorners() const {
  const geometry::Vec2 ex = 0.5 * dimensions.x() * geometry::Vec2(std::cos(yaw), std::sin(yaw));
  const geometry::Vec2 ey = 0.5 * dimensions.y() * geometry::Vec2(-std::sin(yaw), std::cos(yaw));
  const geometry::Vec2 c = centre.head<2>();
  return {c + ex + ey, c - ex + ey, c - ex - ey, c + ex - ey};
}

// The footprints' intersection area; 0 when either footprint is empty.
static double FootprintIntersection(const Detection3D& a, const Detection3D& b) {
  const Polygon pa = a.FootprintCorners(), pb = b.FootprintCorners();
  if (std::abs(Area(pa)) <= 0 || std::abs(Area(pb)) <= 0) return 0.0;
  return std::abs(Area(ClipConvex(pa, pb)));
}

double BevIoU(const Detection3D& a, const Detection3D& b) {
  const double area_a = a.dimensions.x() * a.dimensions.y();
  const double area_b = b.dimensions.x() * b.dimensions.y();
  if (area_a <= 0 || area_b <= 0) return 0.0;
  const double inter = FootprintIntersection(a, b);
  return inter / (area_a + area_b - inter);
}

double Iou3D(const Detection3D& a, const Detection3D& b) {
  const double vol_a = a.dimensions.prod(), vol_b = b.dimensions.prod();
  if (vol_a <= 0 || vol_b <= 0) return 0.0;
  const double top =
      std::min(a.centre.z() + 0.5 * a.dimensions.z(), b.centre.z() + 0.5 * b.dimensions.z());
  const double bottom =
      std::max(a.centre.z() - 0.5 * a.dimensions.z(), b.centre.z() - 0.5 * b.dimensions.z());
  if (top <= bottom) return 0.0;
  const double inter = FootprintIntersection(a, b) * (top - bottom);
  return inter / (vol_a + vol_b - inter);
}

}  // namespace dspslam::detect
