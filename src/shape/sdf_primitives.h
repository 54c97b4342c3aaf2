#pragma once
// Signed-distance primitives and a small constructive-solid-geometry (CSG) program built from
// them. The parametric shape families (shape_family.h) are CSG programs of these primitives.
//
// Every primitive returns a signed distance in metres, negative inside. All but the ellipsoid
// are exact Euclidean distances; the ellipsoid uses the bound k0 (k0 - 1) / k1, whose gradient
// has norm exactly 1 on the surface. Every primitive knows its tight axis-aligned box.
//
// A CsgShape folds its parts in order: d = +inf; for each part d = op(d, part). Ops:
//   union        min(d, s)                 (exact outside when the parts are exact)
//   round union  fillet of radius r where both d and s are below r (outside: |grad| = 1 where
//                the two gradients are perpendicular, up to sqrt(1 + cos angle) otherwise;
//                inside, where both parts overlap, the value is no distance: |grad| can drop
//                far below 1, so the built-in families use plain unions only)
//   subtract     max(d, -s)                (a bound; |grad| = 1 almost everywhere)
#include <algorithm>
#include <cmath>
#include <limits>
#include <variant>
#include <vector>

#include <Eigen/Geometry>

#include "geometry/types.h"

namespace dspslam::shape {

using geometry::Vec2;
using geometry::Vec3;
using Box3 = Eigen::AlignedBox3d;

/// Box with rounded edges: centre, half extents of the whole rounded box (rounding included),
/// edge radius (clamped to the smallest half extent).
struct RoundBox {
  Vec3 center = Vec3::Zero();
  Vec3 half_extents = Vec3::Constant(0.5);
  double radius = 0.0;

  double Sdf(const Vec3& p) const;
  Box3 Bounds() const;
};

/// Segment a–b swept by a ball of `radius`.
struct Capsule {
  Vec3 a = Vec3::Zero();
  Vec3 b = Vec3::UnitZ();
  double radius = 0.1;

  double Sdf(const Vec3& p) const;
  Box3 Bounds() const;
};

/// Capped cylinder along coordinate axis `axis` (0 = x, 1 = y, 2 = z), with its rim rounded by
/// `rounding` (≤ min(radius, half_length)); radius and half length include the rounding.
struct Cylinder {
  Vec3 center = Vec3::Zero();
  int axis = 2;
  double radius = 0.5;
  double half_length = 0.5;
  double rounding = 0.0;

  double Sdf(const Vec3& p) const;
  Box3 Bounds() const;
};

/// Axis-aligned ellipsoid (conservative-style bound, see the file comment).
struct Ellipsoid {
  Vec3 center = Vec3::Zero();
  Vec3 radii = Vec3::Constant(0.5);

  double Sdf(const Vec3& p) const;
  Box3 Bounds() const;
};

/// A convex polygon in the (x, z) plane extruded along y over [center_y ± half_width], with
/// every edge rounded by `rounding`. Build it with MakeRoundedPrism, which takes the outer
/// outline and insets it so that the rounded solid stays inside the outline.
struct RoundedPrism {
  std::vector<Vec2> core;  ///< the inset polygon (x, z), counter-clockwise
  double center_y = 0.0;
  double core_half_width = 0.5;  ///< half width of the inset solid (outer half width − rounding)
  double rounding = 0.0;

  double Sdf(const Vec3& p) const;
  Box3 Bounds() const;
};

/// `outline`: convex polygon (x, z), either orientation, ≥ 3 vertices (collinear vertices are
/// allowed and dropped). The result's outer faces lie on the outline's edges and on
/// y = center_y ± half_width; its corners are rounded by `rounding`. Throws std::logic_error
/// when the polygon is not convex or too small for the rounding.
RoundedPrism MakeRoundedPrism(const std::vector<Vec2>& outline, double center_y, double half_width,
                              double rounding);

/// Exact signed distance to a simple polygon in 2-D (negative inside).
double PolygonSdf(const std::vector<Vec2>& polygon, const Vec2& p);

using Primitive = std::variant<RoundBox, Capsule, Cylinder, Ellipsoid, RoundedPrism>;

double PrimitiveSdf(const Primitive& primitive, const Vec3& p);
Box3 PrimitiveBounds(const Primitive& primitive);

/// Fillet union of two signed distances with radius r (hg_sdf's fOpUnionRound).
inline double RoundUnion(double a, double b, double r) {
  const double ua = std::max(r - a, 0.0);
  const double ub = std::max(r - b, 0.0);
  return std::max(r, std::min(a, b)) - std::sqrt(ua * ua + ub * ub);
}

enum class CsgOp { kUnion, kRoundUnion, kSubtract };

/// An ordered CSG program (see the file comment). Value type, cheap to copy.
class CsgShape {
 public:
  struct Part {
    Primitive primitive;
    CsgOp op = CsgOp::kUnion;
    double blend_radius = 0.0;  ///< for kRoundUnion
    Box3 bounds;                ///< of the primitive, build frame (for skipping far parts)
  };

  void Union(Primitive primitive);
  void RoundUnion(Primitive primitive, double radius);
  void Subtract(Primitive primitive);

  /// Signed distance at p given in the shape's output frame (the build frame shifted so that
  /// `origin()` becomes (0, 0, 0)). Parts whose box is too far away to change the result are
  /// skipped (exact, since a primitive's distance is never below the distance to its box).
  double Sdf(const Vec3& p) const;
  /// Tight box of the union of the added parts (subtracted parts do not count; the families
  /// only subtract where the cut does not reach the box faces), in the output frame.
  Box3 Bounds() const;
  /// Makes the build-frame point `origin` the output frame's origin.
  void SetOrigin(const Vec3& origin) { origin_ = origin; }
  const Vec3& origin() const { return origin_; }
  const std::vector<Part>& parts() const { return parts_; }

 private:
  std::vector<Part> parts_;
  Vec3 origin_ = Vec3::Zero();
};

}  // namespace dspslam::shape
