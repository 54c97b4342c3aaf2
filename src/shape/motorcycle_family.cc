// Motorcycle without rider: two tyres, a raked twin-leg fork up to the steering head, handlebar
// with risers, headlight, fuel tank, seat, tail, engine block, frame tubes, swingarm and
// exhaust. Build frame: ground at z = 0, x = 0 halfway between the tyre extremes.
#include <algorithm>
#include <cmath>

#include "shape/shape_family.h"

namespace dspslam::shape {
namespace {

enum MotorcycleParam {
  kLength,
  kHeight,
  kWidth,
  kWheelRadius,
  kTyreWidth,
  kSeatHeight,
  kTankLength,
  kHandlebarReach,
  kForkRake,
  kEngineSize,
};

std::vector<ParameterSpec> MotorcycleSpecs() {
  return {
      {"length", 1.8, 2.3, 2.05, "m", "front tyre to rear tyre (box length)"},
      {"height", 1.0, 1.3, 1.15, "m", "ground to the top of the handlebar (box height)"},
      {"width", 0.6, 0.9, 0.75, "m", "handlebar span (box width)"},
      {"wheel_radius", 0.28, 0.34, 0.31, "m", "tyre outer radius"},
      {"tyre_width", 0.10, 0.18, 0.13, "m", "tyre width"},
      {"seat_height", 0.75, 0.90, 0.80, "m", "ground to the top of the seat"},
      {"tank_length_fraction", 0.18, 0.26, 0.22, "",
       "fuel tank length / length (the seat fills the rest up to the rear axle)"},
      {"handlebar_reach", 0.05, 0.25, 0.15, "m", "handlebar behind the steering head"},
      {"fork_rake", 0.35, 0.50, 0.44, "rad", "fork angle from the vertical"},
      {"engine_size", 0.8, 1.0, 0.9, "", "engine block scale"},
  };
}

class MotorcycleShapeFamily final : public ShapeFamily {
 public:
  MotorcycleShapeFamily() : ShapeFamily("motorcycle", MotorcycleSpecs()) {}

 protected:
  CsgShape BuildCsg(const ShapeParams& p) const override {
    const double L = p(kLength), H = p(kHeight), W = p(kWidth);
    const double R = p(kWheelRadius);
    const double tw = p(kTyreWidth);
    const double seat_h = p(kSeatHeight);
    const double xf = 0.5 * L - R;   // front axle
    const double xr = -0.5 * L + R;  // rear axle
    const double z_head = H - 0.16;  // steering head
    const double x_head = xf - (z_head - R) * std::tan(p(kForkRake));

    // Fork legs and swingarm arms pass the tyres with a 3 cm gap (no thin slivers of air that a
    // sampled mesh would turn into spurious tunnels).
    const double r_fork = 0.032, r_swing = 0.035;
    const double y_fork = 0.5 * tw + r_fork + 0.03;
    const double y_swing = 0.5 * tw + r_swing + 0.03;

    CsgShape csg;
    // Tyres and axles.
    for (const double xa : {xf, xr}) {
      const double y_axle = (xa == xf ? y_fork : y_swing) + 0.01;
      csg.Union(Cylinder{Vec3(xa, 0.0, R), 1, R, 0.5 * tw, 0.45 * tw});
      csg.Union(Capsule{Vec3(xa, -y_axle, R), Vec3(xa, y_axle, R), 0.03});
    }
    // Fork legs and the clamp joining them under the steering head.
    for (const double side : {1.0, -1.0}) {
      csg.Union(Capsule{Vec3(xf, side * y_fork, R), Vec3(x_head, side * y_fork, z_head), r_fork});
    }
    csg.Union(Capsule{Vec3(x_head, -y_fork, z_head), Vec3(x_head, y_fork, z_head), 0.04});
    // Handlebar (its top is the box top, its ends the box width) and riser.
    const double r_bar = 0.028;
    const double x_bar = x_head - p(kHandlebarReach);
    const double z_bar = H - r_bar;
    csg.Union(Capsule{Vec3(x_bar, -(0.5 * W - r_bar), z_bar), Vec3(x_bar, 0.5 * W - r_bar, z_bar),
                      r_bar});
    csg.Union(Capsule{Vec3(x_head, 0.0, z_head), Vec3(x_bar, 0.0, z_bar), r_bar});
    // Headlight: a lamp across the fork, just in front of the legs.
    const double z_light = z_head - 0.1;
    const double x_light = xf - (z_light - R) * std::tan(p(kForkRake)) + 0.04;
    csg.Union(Capsule{Vec3(x_light, -(y_fork - 0.01), z_light),
                      Vec3(x_light, y_fork - 0.01, z_light), 0.07});

    // Seat from just behind the rear axle to the tank; tank from the steering head back.
    const double x_seat_rear = xr - 0.1;
    const double max_tank = x_head - 0.03 - (x_seat_rear + 0.25);
    const double tank = std::clamp(p(kTankLength) * L, std::min(0.2, max_tank), max_tank);
    const double x_tank_front = x_head - 0.03;
    const double x_tank_c = x_tank_front - 0.5 * tank;
    const double z_tank = std::min(seat_h + 0.05, H - 0.3);
    csg.Union(RoundBox{Vec3(x_tank_c, 0.0, z_tank), Vec3(0.5 * tank, 0.15, 0.12), 0.1});
    const double x_seat_front = x_tank_front - tank + 0.05;
    csg.Union(RoundBox{Vec3(0.5 * (x_seat_front + x_seat_rear), 0.0, seat_h - 0.05),
                       Vec3(0.5 * (x_seat_front - x_seat_rear), 0.14, 0.05), 0.04});
    // Tail under the rear of the seat.
    csg.Union(RoundBox{Vec3(x_seat_rear + 0.2, 0.0, seat_h - 0.15), Vec3(0.2, 0.1, 0.07), 0.04});

    // Engine block between the wheels, frame tubes, swingarm, exhaust.
    const double es = p(kEngineSize);
    const double x_eng = 0.5 * (xf + xr) - 0.02;
    const Vec3 eng_half(0.2 * es, 0.15 * es, 0.17 * es);
    const Vec3 eng_c(x_eng, 0.0, 0.2 + eng_half.z());
    csg.Union(RoundBox{eng_c, eng_half, 0.05});
    csg.Union(Capsule{Vec3(x_head, 0.0, z_head - 0.05), Vec3(x_seat_rear + 0.2, 0.0, seat_h - 0.12),
                      0.04});
    csg.Union(Capsule{Vec3(x_head, 0.0, z_head - 0.05),
                      Vec3(x_eng + 0.8 * eng_half.x(), 0.0, eng_c.z()), 0.04});
    for (const double side : {1.0, -1.0}) {
      csg.Union(Capsule{Vec3(xr, side * y_swing, R),
                        Vec3(x_eng - 0.8 * eng_half.x(), side * y_swing, eng_c.z() - 0.05),
                        r_swing});
    }
    // Exhaust on the right, below the swingarm, ending beside the rear tyre.
    csg.Union(
        Capsule{eng_c + Vec3(0.0, -0.06, -0.05), Vec3(xr + 0.25, -(0.5 * tw + 0.08), 0.2), 0.045});
    return csg;
  }
};

}  // namespace

const ShapeFamily& MotorcycleFamily() {
  static const MotorcycleShapeFamily family;
  return family;
}

}  // namespace dspslam::shape
