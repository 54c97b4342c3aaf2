// Car: a lower body (rounded prism with hood and rear deck sloping down from the beltline) with
// wheel arches cut into its sides, a greenhouse (rounded trapezoid prism, narrower than the
// body) standing on it, and four wheels in the arches. Build frame: ground at z = 0, x = 0
// halfway along the length, y = 0 on the centre line.
#include <algorithm>
#include <cmath>

#include "shape/shape_family.h"

namespace dspslam::shape {
namespace {

enum CarParam {
  kLength,
  kWidth,
  kHeight,
  kHoodFraction,
  kCabinFraction,
  kTrunkFraction,
  kCabinHeightFraction,
  kRoofTaper,
  kWheelRadius,
  kWheelWidth,
  kGroundClearance,
  kDeckDrop,
  kCabinWidthFraction,
  kFrontOverhang,
  kRearOverhang,
  kBodyRounding,
};

std::vector<ParameterSpec> CarSpecs() {
  return {
      {"length", 3.8, 5.2, 4.5, "m", "bumper to bumper (box length)"},
      {"width", 1.6, 2.0, 1.8, "m", "body width (box width)"},
      {"height", 1.35, 1.9, 1.5, "m", "ground to roof (box height)"},
      {"hood_fraction", 0.18, 0.32, 0.25, "",
       "share of the length ahead of the windscreen base (hood, cabin and trunk shares are "
       "normalised to sum to 1)"},
      {"cabin_fraction", 0.35, 0.55, 0.45, "", "share of the length of the greenhouse base"},
      {"trunk_fraction", 0.05, 0.30, 0.20, "",
       "share of the length behind the rear-window base (small: hatchback / SUV)"},
      {"cabin_height_fraction", 0.28, 0.40, 0.36, "",
       "greenhouse height (beltline to roof) / height"},
      {"roof_taper", 0.15, 0.45, 0.30, "",
       "share of the greenhouse base length lost at the roof (60 % windscreen, 40 % rear window)"},
      {"wheel_radius", 0.28, 0.34, 0.31, "m", "tyre outer radius"},
      {"wheel_width", 0.18, 0.26, 0.21, "m", "tyre width"},
      {"ground_clearance", 0.12, 0.22, 0.16, "m", "height of the body underside"},
      {"deck_drop", 0.02, 0.12, 0.07, "m",
       "how far the hood front is below the beltline (the rear deck drops half as much)"},
      {"cabin_width_fraction", 0.82, 0.94, 0.88, "", "greenhouse width / width"},
      {"front_overhang_fraction", 0.16, 0.22, 0.19, "", "front bumper to front axle / length"},
      {"rear_overhang_fraction", 0.18, 0.26, 0.22, "", "rear bumper to rear axle / length"},
      {"body_rounding", 0.04, 0.12, 0.08, "m", "edge radius of the lower body"},
  };
}

class CarShapeFamily final : public ShapeFamily {
 public:
  CarShapeFamily() : ShapeFamily("car", CarSpecs()) {}

 protected:
  CsgShape BuildCsg(const ShapeParams& p) const override {
    const double L = p(kLength), W = p(kWidth), H = p(kHeight);
    const double shares = p(kHoodFraction) + p(kCabinFraction) + p(kTrunkFraction);
    const double hood = L * p(kHoodFraction) / shares;
    const double cabin = L * p(kCabinFraction) / shares;
    const double trunk = L - hood - cabin;
    const double gc = p(kGroundClearance);
    const double z_belt = H - p(kCabinHeightFraction) * H;
    const double drop = p(kDeckDrop);
    const double z_nose = z_belt - drop;
    const double z_tail = z_belt - 0.5 * drop;
    const double x_ws = 0.5 * L - hood;    // windscreen base
    const double x_bl = -0.5 * L + trunk;  // rear-window base
    const double R = p(kWheelRadius);
    const double ww = p(kWheelWidth);

    CsgShape csg;
    // Lower body.
    // Outline with chamfered bumpers (lower front / rear) and nose / tail (upper corners).
    csg.Union(MakeRoundedPrism({{-0.5 * L + 0.1, gc},
                                {0.5 * L - 0.14, gc},
                                {0.5 * L, gc + 0.14},
                                {0.5 * L, z_nose - 0.07},
                                {0.5 * L - 0.16, z_nose},
                                {x_ws, z_belt},
                                {x_bl, z_belt},
                                {-0.5 * L + 0.12, z_tail},
                                {-0.5 * L, z_tail - 0.07},
                                {-0.5 * L, gc + 0.12}},
                               0.0, 0.5 * W, p(kBodyRounding)));

    // Height of the body top at x (the outline's upper chain).
    auto body_top = [&](double x) {  // a lower bound of the top of the outline at x
      if (x >= x_ws) return z_belt - drop * (x - x_ws) / (hood - 0.16);
      if (x <= x_bl) return z_belt - 0.5 * drop * (x_bl - x) / (trunk - 0.12);
      return z_belt;
    };
    const double x_front_axle = 0.5 * L - p(kFrontOverhang) * L;
    const double x_rear_axle = -0.5 * L + p(kRearOverhang) * L;
    const double y_outer = 0.5 * W - 0.03;      // outer tyre face
    const double y_wheel = y_outer - 0.5 * ww;  // tyre centre plane
    const double y_cut = y_outer - ww + 0.04;   // arches cut outside this; the inner 4 cm of
                                                // the tyre stays embedded in the body
    const double cut_half = 0.5 * (0.5 * W + 0.2 - y_cut);
    for (const double xa : {x_front_axle, x_rear_axle}) {
      const double arch = std::clamp(R + 0.035, R + 0.01, body_top(xa) - R - 0.05);
      for (const double side : {1.0, -1.0}) {
        csg.Subtract(Cylinder{Vec3(xa, side * (y_cut + cut_half), R), 1, arch, cut_half, 0.02});
      }
    }

    // Greenhouse: windscreen and rear window pass through the beltline at x_ws and x_bl and are
    // extended 3 cm below it so that the cabin overlaps the body.
    const double taper = p(kRoofTaper) * cabin;
    const double x_roof_front = x_ws - 0.6 * taper;
    const double x_roof_rear = x_bl + 0.4 * taper;
    const double cabin_h = H - z_belt;
    const double z0 = z_belt - 0.03;
    const double front_slope = (x_ws - x_roof_front) / cabin_h;  // dx per dz
    const double rear_slope = (x_roof_rear - x_bl) / cabin_h;
    const double cabin_rounding = std::min(0.08, 0.25 * cabin_h);
    const double cabin_half_w = 0.5 * p(kCabinWidthFraction) * W;
    csg.Union(MakeRoundedPrism({{x_bl - rear_slope * (z_belt - z0), z0},
                                {x_ws + front_slope * (z_belt - z0), z0},
                                {x_roof_front, H},
                                {x_roof_rear, H}},
                               0.0, cabin_half_w, cabin_rounding));
    // Side windows: 1.5 cm recesses in the greenhouse sides, inside the pillars and the roof
    // line (7 cm frames), above the beltline.
    {
      const double frame = 0.07, depth = 0.015;
      const double zw0 = z_belt + 0.05, zw1 = H - frame;
      const std::vector<Vec2> window = {{x_bl + rear_slope * (zw0 - z_belt) + frame, zw0},
                                        {x_ws - front_slope * (zw0 - z_belt) - frame, zw0},
                                        {x_ws - front_slope * (zw1 - z_belt) - frame, zw1},
                                        {x_bl + rear_slope * (zw1 - z_belt) + frame, zw1}};
      const double half = 0.5 * (depth + 0.1);
      for (const double side : {1.0, -1.0}) {
        csg.Subtract(MakeRoundedPrism(window, side * (cabin_half_w - depth + half), half, 0.01));
      }
    }

    // Wheels (tyres as rounded discs).
    for (const double xa : {x_front_axle, x_rear_axle}) {
      for (const double side : {1.0, -1.0}) {
        csg.Union(Cylinder{Vec3(xa, side * y_wheel, R), 1, R, 0.5 * ww, 0.04});
      }
    }
    return csg;
  }
};

}  // namespace

const ShapeFamily& CarFamily() {
  static const CarShapeFamily family;
  return family;
}

}  // namespace dspslam::shape
