#include "shape/sdf_primitives.h"

#include <stdexcept>
#include <string>

namespace dspslam::shape {
namespace {

double Cross2(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

double SignedArea(const std::vector<Vec2>& poly) {
  double area = 0.0;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    area += Cross2(poly[i], poly[(i + 1) % poly.size()]);
  }
  return 0.5 * area;
}

}  // namespace

double RoundBox::Sdf(const Vec3& p) const {
  const double r = std::clamp(radius, 0.0, half_extents.minCoeff());
  const Vec3 q = (p - center).cwiseAbs() - (half_extents - Vec3::Constant(r));
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0) - r;
}

Box3 RoundBox::Bounds() const { return Box3(center - half_extents, center + half_extents); }

double Capsule::Sdf(const Vec3& p) const {
  const Vec3 pa = p - a;
  const Vec3 ba = b - a;
  const double len2 = ba.squaredNorm();
  const double h = len2 > 0.0 ? std::clamp(pa.dot(ba) / len2, 0.0, 1.0) : 0.0;
  return (pa - h * ba).norm() - radius;
}

Box3 Capsule::Bounds() const {
  const Vec3 r = Vec3::Constant(radius);
  return Box3(a.cwiseMin(b) - r, a.cwiseMax(b) + r);
}

double Cylinder::Sdf(const Vec3& p) const {
  const Vec3 q = p - center;
  const int u = (axis + 1) % 3;
  const int v = (axis + 2) % 3;
  const double rr = std::clamp(rounding, 0.0, std::min(radius, half_length));
  const double radial = std::hypot(q[u], q[v]) - (radius - rr);
  const double axial = std::abs(q[axis]) - (half_length - rr);
  return std::min(std::max(radial, axial), 0.0) +
         std::hypot(std::max(radial, 0.0), std::max(axial, 0.0)) - rr;
}

Box3 Cylinder::Bounds() const {
  Vec3 half = Vec3::Constant(radius);
  half[axis] = half_length;
  return Box3(center - half, center + half);
}

double Ellipsoid::Sdf(const Vec3& p) const {
  const Vec3 q = p - center;
  const double k0 = q.cwiseQuotient(radii).norm();
  const double k1 = q.cwiseQuotient(radii.cwiseProduct(radii)).norm();
  if (k1 < 1e-12) return -radii.minCoeff();
  return k0 * (k0 - 1.0) / k1;
}

Box3 Ellipsoid::Bounds() const { return Box3(center - radii, center + radii); }

double PolygonSdf(const std::vector<Vec2>& v, const Vec2& p) {
  const std::size_t n = v.size();
  double d = (p - v[0]).squaredNorm();
  double s = 1.0;
  for (std::size_t i = 0, j = n - 1; i < n; j = i, ++i) {
    const Vec2 e = v[j] - v[i];
    const Vec2 w = p - v[i];
    const double t = std::clamp(w.dot(e) / e.squaredNorm(), 0.0, 1.0);
    d = std::min(d, (w - e * t).squaredNorm());
    const bool c0 = p.y() >= v[i].y();
    const bool c1 = p.y() < v[j].y();
    const bool c2 = e.x() * w.y() > e.y() * w.x();
    if ((c0 && c1 && c2) || (!c0 && !c1 && !c2)) s = -s;
  }
  return s * std::sqrt(d);
}

double RoundedPrism::Sdf(const Vec3& p) const {
  const double d2 = PolygonSdf(core, Vec2(p.x(), p.z()));
  const double dy = std::abs(p.y() - center_y) - core_half_width;
  return std::min(std::max(d2, dy), 0.0) + std::hypot(std::max(d2, 0.0), std::max(dy, 0.0)) -
         rounding;
}

Box3 RoundedPrism::Bounds() const {
  double x0 = core[0].x(), x1 = core[0].x(), z0 = core[0].y(), z1 = core[0].y();
  for (const Vec2& c : core) {
    x0 = std::min(x0, c.x());
    x1 = std::max(x1, c.x());
    z0 = std::min(z0, c.y());
    z1 = std::max(z1, c.y());
  }
  const double hw = core_half_width + rounding;
  return Box3(Vec3(x0 - rounding, center_y - hw, z0 - rounding),
              Vec3(x1 + rounding, center_y + hw, z1 + rounding));
}

RoundedPrism MakeRoundedPrism(const std::vector<Vec2>& outline, double center_y, double half_width,
                              double rounding) {
  if (outline.size() < 3) throw std::logic_error("MakeRoundedPrism: fewer than 3 vertices");
  if (rounding < 0.0 || half_width <= rounding) {
    throw std::logic_error("MakeRoundedPrism: half width must exceed the rounding");
  }
  std::vector<Vec2> poly = outline;
  if (SignedArea(poly) < 0.0) std::reverse(poly.begin(), poly.end());
  double scale = 0.0;
  for (const Vec2& v : poly) scale = std::max(scale, v.cwiseAbs().maxCoeff());
  const double eps = 1e-12 * std::max(scale, 1.0) * std::max(scale, 1.0);
  // Drop duplicate and collinear vertices.
  bool changed = true;
  while (changed && poly.size() >= 3) {
    changed = false;
    for (std::size_t i = 0; i < poly.size(); ++i) {
      const Vec2& prev = poly[(i + poly.size() - 1) % poly.size()];
      const Vec2& next = poly[(i + 1) % poly.size()];
      if (std::abs(Cross2(poly[i] - prev, next - poly[i])) <= eps) {
        poly.erase(poly.begin() + static_cast<std::ptrdiff_t>(i));
        changed = true;
        break;
      }
    }
  }
  const std::size_t n = poly.size();
  if (n < 3) throw std::logic_error("MakeRoundedPrism: degenerate polygon");
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2 e0 = poly[i] - poly[(i + n - 1) % n];
    const Vec2 e1 = poly[(i + 1) % n] - poly[i];
    if (Cross2(e0, e1) <= 0.0) throw std::logic_error("MakeRoundedPrism: polygon not convex");
  }
  // Offset every edge line inwards (to the left of a counter-clockwise edge) by `rounding` and
  // intersect consecutive lines.
  std::vector<Vec2> core(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2& a0 = poly[(i + n - 1) % n];
    const Vec2& a1 = poly[i];
    const Vec2& b1 = poly[(i + 1) % n];
    const Vec2 da = (a1 - a0).normalized();
    const Vec2 db = (b1 - a1).normalized();
    const Vec2 na(-da.y(), da.x());
    const Vec2 nb(-db.y(), db.x());
    // Solve na·x = na·a1 + r, nb·x = nb·a1 + r.
    Eigen::Matrix2d m;
    m << na.x(), na.y(), nb.x(), nb.y();
    const Vec2 rhs(na.dot(a1) + rounding, nb.dot(a1) + rounding);
    core[i] = m.partialPivLu().solve(rhs);
  }
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2 orig = poly[(i + 1) % n] - poly[i];
    const Vec2 inset = core[(i + 1) % n] - core[i];
    if (inset.dot(orig) <= 0.0) {
      throw std::logic_error("MakeRoundedPrism: rounding " + std::to_string(rounding) +
                             " too large for the polygon");
    }
  }
  RoundedPrism prism;
  prism.core = std::move(core);
  prism.center_y = center_y;
  prism.core_half_width = half_width - rounding;
  prism.rounding = rounding;
  return prism;
}

double PrimitiveSdf(const Primitive& primitive, const Vec3& p) {
  return std::visit([&p](const auto& s) { return s.Sdf(p); }, primitive);
}

Box3 PrimitiveBounds(const Primitive& primitive) {
  return std::visit([](const auto& s) { return s.Bounds(); }, primitive);
}

void CsgShape::Union(Primitive primitive) {
  const Box3 bounds = PrimitiveBounds(primitive);
  parts_.push_back(Part{std::move(primitive), CsgOp::kUnion, 0.0, bounds});
}

void CsgShape::RoundUnion(Primitive primitive, double radius) {
  const Box3 bounds = PrimitiveBounds(primitive);
  parts_.push_back(Part{std::move(primitive), CsgOp::kRoundUnion, radius, bounds});
}

void CsgShape::Subtract(Primitive primitive) {
  const Box3 bounds = PrimitiveBounds(primitive);
  parts_.push_back(Part{std::move(primitive), CsgOp::kSubtract, 0.0, bounds});
}

double CsgShape::Sdf(const Vec3& p_out) const {
  const Vec3 p = p_out + origin_;
  double d = std::numeric_limits<double>::infinity();
  for (const Part& part : parts_) {
    // s >= distance to the part's box, so the part cannot change d when that distance is at
    // least: d (union), max(d, r) (round union), -d (subtract).
    const double box_distance =
        (part.bounds.min() - p).cwiseMax(p - part.bounds.max()).cwiseMax(0.0).norm();
    if (box_distance > 0.0) {
      switch (part.op) {
        case CsgOp::kUnion:
          if (box_distance >= d) continue;
          break;
        case CsgOp::kRoundUnion:
          if (box_distance >= std::max(d, part.blend_radius)) continue;
          break;
        case CsgOp::kSubtract:
          if (box_distance >= -d) continue;
          break;
      }
    }
    const double s = PrimitiveSdf(part.primitive, p);
    switch (part.op) {
      case CsgOp::kUnion:
        d = std::min(d, s);
        break;
      case CsgOp::kRoundUnion:
        d = shape::RoundUnion(d, s, part.blend_radius);
        break;
      case CsgOp::kSubtract:
        d = std::max(d, -s);
        break;
    }
  }
  return d;
}

Box3 CsgShape::Bounds() const {
  Box3 box;  // empty
  for (const Part& part : parts_) {
    if (part.op != CsgOp::kSubtract) box.extend(PrimitiveBounds(part.primitive));
  }
  if (box.isEmpty()) return box;
  return Box3(box.min() - origin_, box.max() - origin_);
}

}  // namespace dspslam::shape
