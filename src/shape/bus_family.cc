// Bus: a rounded box body whose front leans back above the bumper, recessed side window bands
// and windscreen, wheel arches cut into the sides and four wheels. Build frame: ground at
// z = 0, x = 0 halfway along the length, y = 0 on the centre line.
#include <algorithm>
#include <cmath>

#include "shape/shape_family.h"

namespace dspslam::shape {
namespace {

enum BusParam {
  kLength,
  kWidth,
  kHeight,
  kFrontSlant,
  kWindowBottom,
  kWindowBand,
  kWheelRadius,
  kWheelWidth,
  kGroundClearance,
  kEdgeRounding,
  kFrontOverhang,
  kRearOverhang,
};

std::vector<ParameterSpec> BusSpecs() {
  return {
      {"length", 9.0, 13.0, 11.0, "m", "front to rear (box length)"},
      {"width", 2.4, 2.6, 2.5, "m", "body width (box width)"},
      {"height", 2.9, 3.4, 3.1, "m", "ground to roof (box height)"},
      {"front_slant", 0.05, 0.35, 0.15, "m",
       "how far the top of the front face is set back from the bumper"},
      {"window_bottom_fraction", 0.40, 0.50, 0.45, "", "lower edge of the side windows / height"},
      {"window_band_fraction", 0.25, 0.38, 0.32, "", "height of the side window band / height"},
      {"wheel_radius", 0.45, 0.55, 0.50, "m", "tyre outer radius"},
      {"wheel_width", 0.25, 0.35, 0.30, "m", "tyre width"},
      {"ground_clearance", 0.25, 0.40, 0.32, "m", "height of the body underside"},
      {"edge_rounding", 0.08, 0.20, 0.14, "m", "edge radius of the body"},
      {"front_overhang_fraction", 0.18, 0.24, 0.21, "", "front to front axle / length"},
      {"rear_overhang_fraction", 0.22, 0.30, 0.26, "", "rear to rear axle / length"},
  };
}

class BusShapeFamily final : public ShapeFamily {
 public:
  BusShapeFamily() : ShapeFamily("bus", BusSpecs()) {}

 protected:
  CsgShape BuildCsg(const ShapeParams& p) const override {
    const double L = p(kLength), W = p(kWidth), H = p(kHeight);
    const double gc = p(kGroundClearance);
    const double slant = p(kFrontSlant);
    const double z_low = gc + 0.3 * (H - gc);  // where the front starts leaning back
    const double R = p(kWheelRadius);
    const double ww = p(kWheelWidth);
    const double rounding = p(kEdgeRounding);

    CsgShape csg;
    csg.Union(MakeRoundedPrism(
        {{-0.5 * L, gc}, {0.5 * L, gc}, {0.5 * L, z_low}, {0.5 * L - slant, H}, {-0.5 * L, H}}, 0.0,
        0.5 * W, rounding));

    // Side window bands, 3 cm deep.
    const double depth = 0.03;
    const double z_w0 = p(kWindowBottom) * H;
    const double z_w1 = z_w0 + p(kWindowBand) * H;
    const double x_w0 = -0.5 * L + 0.4;
    const double x_w1 = 0.5 * L - slant - 0.5;
    for (const double side : {1.0, -1.0}) {
      csg.Subtract(
          RoundBox{Vec3(0.5 * (x_w0 + x_w1), side * (0.5 * W - depth + 0.15), 0.5 * (z_w0 + z_w1)),
                   Vec3(0.5 * (x_w1 - x_w0), 0.15, 0.5 * (z_w1 - z_w0)), 0.02});
    }
    // Windscreen: a 3 cm deep parallelogram along the leaning front face.
    {
      const Vec2 a(0.5 * L, z_low);
      const Vec2 b(0.5 * L - slant, H);
      const Vec2 dir = (b - a).normalized();
      const Vec2 out(dir.y(), -dir.x());  // outward normal of the front face
      const double s0 = 0.15, s1 = (b - a).norm() - 0.2;
      const Vec2 p0 = a + s0 * dir, p1 = a + s1 * dir;
      csg.Subtract(
          MakeRoundedPrism({p0 - depth * out, p0 + 0.2 * out, p1 + 0.2 * out, p1 - depth * out},
                           0.0, 0.5 * W - 0.15, 0.01));
    }

    // Wheel arches and wheels.
    const double x_front_axle = 0.5 * L - p(kFrontOverhang) * L;
    const double x_rear_axle = -0.5 * L + p(kRearOverhang) * L;
    const double y_outer = 0.5 * W - 0.05;
    const double y_wheel = y_outer - 0.5 * ww;
    const double y_cut = y_outer - ww + 0.05;
    const double cut_half = 0.5 * (0.5 * W + 0.2 - y_cut);
    for (const double xa : {x_front_axle, x_rear_axle}) {
      for (const double side : {1.0, -1.0}) {
        csg.Subtract(Cylinder{Vec3(xa, side * (y_cut + cut_half), R), 1, R + 0.06, cut_half, 0.03});
      }
    }
    for (const double xa : {x_front_axle, x_rear_axle}) {
      for (const double side : {1.0, -1.0}) {
        csg.Union(Cylinder{Vec3(xa, side * y_wheel, R), 1, R, 0.5 * ww, 0.05});
      }
    }
    return csg;
  }
};

}  // namespace

const ShapeFamily& BusFamily() {
  static const BusShapeFamily family;
  return family;
}

}  // namespace dspslam::shape
