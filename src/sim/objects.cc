#include "sim/objects.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <numbers>
#include <thread>

#include "sim/footprint.h"
#include "sim/random.h"
#include "sim/traffic.h"

namespace dspslam::sim {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using geometry::SE3;

constexpr double kPi = std::numbers::pi;
constexpr double kRamp = ObjectMotion::kRamp;

double Param(const shape::ShapeFamily& f, const shape::ShapeParams& p, const char* name,
             double fallback) {
  const int i = f.ParameterIndex(name);
  return i >= 0 ? p(i) : fallback;
}

Rgb CarPaint(Rng& rng) {
  static const Rgb kColors[] = {{0.92f, 0.92f, 0.9f}, {0.06f, 0.06f, 0.07f}, {0.35f, 0.36f, 0.38f},
                                {0.68f, 0.69f, 0.7f}, {0.12f, 0.2f, 0.5f},   {0.65f, 0.08f, 0.07f},
                                {0.1f, 0.3f, 0.15f},  {0.55f, 0.45f, 0.32f}, {0.85f, 0.6f, 0.1f},
                                {0.2f, 0.45f, 0.7f}};
  static const double kWeights[] = {0.2, 0.16, 0.14, 0.14, 0.09, 0.09, 0.04, 0.05, 0.03, 0.06};
  double r = rng.Uniform();
  int k = 0;
  for (; k < 9; ++k) {
    if (r < kWeights[k]) break;
    r -= kWeights[k];
  }
  const float jitter = static_cast<float>(rng.Uniform(0.9, 1.1));
  return (kColors[k] * jitter).cwiseMin(1.f);
}

Rgb Vivid(Rng& rng, float sat_lo, float sat_hi, float v_lo, float v_hi) {
  const float h = static_cast<float>(rng.Uniform());
  const float s = static_cast<float>(rng.Uniform(sat_lo, sat_hi));
  const float v = static_cast<float>(rng.Uniform(v_lo, v_hi));
  const float i = std::floor(h * 6.f), f = h * 6.f - i;
  const float p = v * (1 - s), q = v * (1 - f * s), t = v * (1 - (1 - f) * s);
  switch (static_cast<int>(i) % 6) {
    case 0:
      return {v, t, p};
    case 1:
      return {q, v, p};
    case 2:
      return {p, v, t};
    case 3:
      return {p, q, v};
    case 4:
      return {t, p, v};
    default:
      return {v, p, q};
  }
}

ObjectAppearance MakeAppearance(ObjectClass cls, const shape::ShapeFamily& family,
                                const shape::ParametricShape& shape, Rng& rng) {
  ObjectAppearance a;
  a.cls = cls;
  const Vector3d d = shape.BoxDimensions();
  a.dims = d.cast<float>();
  a.seed = static_cast<uint32_t>(rng.Bits());
  const Vector3d o = shape.csg().origin();  // build-frame point that is the object origin
  const shape::ShapeParams& p = shape.params();
  const double L = d.x(), H = d.z();
  switch (cls) {
    case ObjectClass::kCar: {
      a.paint = CarPaint(rng);
      const double hcab = Param(family, p, "cabin_height_fraction", 0.36);
      a.belt_z = static_cast<float>(H - hcab * H - o.z());
      a.wheel_radius = static_cast<float>(Param(family, p, "wheel_radius", 0.31));
      const double lp = Param(family, p, "length", L);
      a.axle_front_x = static_cast<float>(
          0.5 * lp - Param(family, p, "front_overhang_fraction", 0.19) * lp - o.x());
      a.axle_rear_x = static_cast<float>(
          -0.5 * lp + Param(family, p, "rear_overhang_fraction", 0.22) * lp - o.x());
      a.wheel_z = static_cast<float>(a.wheel_radius - o.z());
      a.clearance_z = static_cast<float>(Param(family, p, "ground_clearance", 0.16) - o.z());
      break;
    }
    case ObjectClass::kBus: {
      static const Rgb kBus[] = {{0.85f, 0.1f, 0.08f},
                                 {0.95f, 0.85f, 0.2f},
                                 {0.1f, 0.35f, 0.7f},
                                 {0.9f, 0.9f, 0.88f},
                                 {0.1f, 0.5f, 0.25f}};
      a.paint = kBus[rng.UniformInt(0, 4)];
      a.paint2 = Vivid(rng, 0.5f, 0.9f, 0.4f, 0.9f);
      const double wb = Param(family, p, "window_bottom_fraction", 0.45) * H;
      a.window_z0 = static_cast<float>(wb - o.z());
      a.window_z1 =
          static_cast<float>(wb + Param(family, p, "window_band_fraction", 0.32) * H - o.z());
      a.wheel_radius = static_cast<float>(Param(family, p, "wheel_radius", 0.5));
      const double lp = Param(family, p, "length", L);
      a.axle_front_x = static_cast<float>(
          0.5 * lp - Param(family, p, "front_overhang_fraction", 0.21) * lp - o.x());
      a.axle_rear_x = static_cast<float>(
          -0.5 * lp + Param(family, p, "rear_overhang_fraction", 0.26) * lp - o.x());
      a.wheel_z = static_cast<float>(a.wheel_radius - o.z());
      a.clearance_z = static_cast<float>(Param(family, p, "ground_clearance", 0.32) - o.z());
      break;
    }
    case ObjectClass::kMotorcycle: {
      a.paint = Vivid(rng, 0.6f, 0.95f, 0.35f, 0.85f);
      a.paint2 = rng.Bernoulli(0.5) ? Rgb(0.9f, 0.9f, 0.9f) : Rgb(0.1f, 0.1f, 0.1f);
      a.wheel_radius = static_cast<float>(Param(family, p, "wheel_radius", 0.31));
      const double lp = Param(family, p, "length", L);
      a.axle_front_x = static_cast<float>(0.5 * lp - a.wheel_radius - o.x());
      a.axle_rear_x = static_cast<float>(-0.5 * lp + a.wheel_radius - o.x());
      a.wheel_z = static_cast<float>(a.wheel_radius - o.z());
      break;
    }
    case ObjectClass::kPedestrian: {
      a.paint = rng.Bernoulli(0.5) ? Vivid(rng, 0.3f, 0.8f, 0.25f, 0.85f)
                                   : Rgb::Constant(static_cast<float>(rng.Uniform(0.08, 0.8)));
      static const Rgb kTrousers[] = {{0.12f, 0.18f, 0.35f},
                                      {0.08f, 0.08f, 0.09f},
                                      {0.45f, 0.4f, 0.3f},
                                      {0.35f, 0.35f, 0.37f},
                                      {0.25f, 0.15f, 0.1f}};
      a.paint2 = kTrousers[rng.UniformInt(0, 4)];
      static const Rgb kSkin[] = {
          {0.93f, 0.76f, 0.65f}, {0.8f, 0.6f, 0.46f}, {0.6f, 0.42f, 0.3f}, {0.42f, 0.28f, 0.2f}};
      a.skin = kSkin[rng.UniformInt(0, 3)];
      static const Rgb kHair[] = {
          {0.08f, 0.06f, 0.05f}, {0.3f, 0.2f, 0.1f}, {0.7f, 0.6f, 0.35f}, {0.55f, 0.55f, 0.55f}};
      a.hair = kHair[rng.UniformInt(0, 3)];
      break;
    }
  }
  return a;
}

shape::ShapeFamily const& FamilyOf(ObjectClass cls) { return shape::FamilyByName(ToString(cls)); }

class Placer {
 public:
  Placer(const World& world, const ObjectOptions& options, uint64_t seed)
      : world_(world), options_(options), seed_(seed), rng_(Rng::Stream(seed, 0x0b1ec7)) {
    for (const Obstacle& o : world.obstacles()) {
      obstacles_.push_back({o.center, o.half, std::atan2(o.axis.y(), o.axis.x())});
      obstacle_crown_.push_back(o.crown_radius);
      obstacle_crown_bottom_.push_back(o.crown_bottom);
    }
  }

  Rng& rng() { return rng_; }
  std::vector<SimObject>& objects() { return objects_; }
  bool full() const { return static_cast<int>(objects_.size()) >= options_.max_objects; }

  /// A fresh shape of the class (not yet placed).
  struct Candidate {
    ObjectClass cls;
    shape::ShapeParams params;
    std::shared_ptr<const shape::ParametricShape> shape;
    Vector3d dims;
  };
  Candidate Draw(ObjectClass cls) {
    const shape::ShapeFamily& f = FamilyOf(cls);
    Candidate c{cls, f.Sample(Hash(seed_, 0x5a3e, draws_++)), nullptr, Vector3d::Zero()};
    c.shape = std::make_shared<const shape::ParametricShape>(f.Build(c.params));
    c.dims = c.shape->BoxDimensions();
    return c;
  }

  /// Footprint of a candidate at (xy, yaw), with a margin.
  static Footprint FootprintOf(const Candidate& c, const Vector2d& xy, double yaw, double margin) {
    return {xy, Vector2d(0.5 * c.dims.x() + margin, 0.5 * c.dims.y() + margin), yaw};
  }

  bool Free(const Footprint& f, double height) const {
    for (size_t k = 0; k < obstacles_.size(); ++k) {
      if (Overlap(f, obstacles_[k])) return false;
      if (obstacle_crown_[k] > 0.0 && height > obstacle_crown_bottom_[k] - 0.2) {
        const Footprint crown{obstacles_[k].c, Vector2d::Constant(obstacle_crown_[k]), 0.0};
        if (Overlap(f, crown)) return false;
      }
    }
    for (const Footprint& o : occupied_)
      if (Overlap(f, o)) return false;
    return true;
  }

  /// Places c at xy / yaw on the ground (z = ground height) when the spot is free.
  bool Place(const Candidate& c, const Vector2d& xy, double yaw, double ground,
             const char* placement, double margin = 0.15, const ObjectMotion* motion = nullptr,
             const Footprint* swept = nullptr) {
    if (full()) return false;
    const Footprint f = swept ? *swept : FootprintOf(c, xy, yaw, margin);
    if (!Free(f, c.dims.z())) return false;
    occupied_.push_back(f);
    reserved_.push_back(false);
    SimObject o = Make(c,
                       SE3(Eigen::AngleAxisd(yaw, Vector3d::UnitZ()).toRotationMatrix(),
                           Vector3d(xy.x(), xy.y(), ground + 0.5 * c.dims.z())),
                       placement);
    if (motion) {
      o.motion = *motion;
      o.motion.start = o.T_world_obj.translation();
    }
    objects_.push_back(std::move(o));
    return true;
  }

  /// Places street traffic (traffic.h keeps it clear of other moving things) and keeps the
  /// ground it covers during [0, duration] free of the objects placed later.
  bool PlaceMoving(const Candidate& c, const SE3& T_world_obj, const ObjectMotion& motion,
                   const char* placement, double duration) {
    if (full()) return false;
    SimObject o = Make(c, T_world_obj, placement);
    o.motion = motion;
    const Vector2d half(0.5 * c.dims.x() + 0.3, 0.5 * c.dims.y() + 0.3);
    Footprint last{Vector2d::Constant(1e18), half, 0.0};
    for (double t = -0.5; t <= duration + 0.5; t += 0.25) {
      const Footprint f = FootprintAt(o.PoseAt(t), half);
      if ((f.c - last.c).norm() < 1.0 && std::abs(f.yaw - last.yaw) < 0.2) continue;
      Reserve(f);
      last = f;
    }
    objects_.push_back(std::move(o));
    return true;
  }

  SimObject Make(const Candidate& c, const SE3& T_world_obj, const char* placement) const {
    SimObject o;
    o.id = static_cast<int>(objects_.size()) + 1;
    o.cls = c.cls;
    o.placement = placement;
    o.params = c.params;
    o.shape = c.shape;
    Rng arng = Rng::Stream(seed_, 0xa99e, static_cast<uint64_t>(o.id));
    o.appearance = MakeAppearance(c.cls, FamilyOf(c.cls), *c.shape, arng);
    o.T_world_obj = T_world_obj;
    return o;
  }

  /// Keeps vehicles out of a region (the sight line between a pedestrian and the road).
  void Reserve(const Footprint& f) {
    occupied_.push_back(f);
    reserved_.push_back(true);
  }
  /// True when no street furniture overlaps f.
  bool NoObstacleIn(const Footprint& f) const {
    for (const Footprint& o : obstacles_)
      if (Overlap(f, o)) return false;
    return true;
  }
  /// True when no placed object (reserved regions do not count) overlaps f.
  bool NoObjectIn(const Footprint& f) const {
    for (size_t k = 0; k < occupied_.size(); ++k)
      if (!reserved_[k] && Overlap(f, occupied_[k])) return false;
    return true;
  }

  bool HasClass(ObjectClass cls) const {
    for (const SimObject& o : objects_)
      if (o.cls == cls) return true;
    return false;
  }

 private:
  const World& world_;
  const ObjectOptions& options_;
  uint64_t seed_;
  Rng rng_;
  uint64_t draws_ = 0;
  std::vector<Footprint> obstacles_;
  std::vector<double> obstacle_crown_, obstacle_crown_bottom_;
  std::vector<Footprint> occupied_;
  std::vector<bool> reserved_;  ///< per occupied_ entry: a reserved region, not an object
  std::vector<SimObject> objects_;
};

/// Geometry of one side of one leg: maps (along, lateral distance from the centreline) to xy.
struct Side {
  int axis = 0;
  double centre = 0.0;  ///< street centreline coordinate (y for axis 0, x for axis 1)
  int side = 1;         ///< +1: towards increasing y (axis 0) / x (axis 1)
  Vector2d At(double along, double lateral) const {
    return axis == 0 ? Vector2d(along, centre + side * lateral)
                     : Vector2d(centre + side * lateral, along);
  }
  /// Yaw of the traffic direction on this side (right-hand traffic).
  double TrafficYaw() const {
    if (axis == 0) return side < 0 ? 0.0 : kPi;
    return side > 0 ? 0.5 * kPi : -0.5 * kPi;
  }
  double AlongYaw() const { return axis == 0 ? 0.0 : 0.5 * kPi; }
  /// Yaw pointing from the sidewalk to the road.
  double ToRoadYaw() const {
    if (axis == 0) return side > 0 ? -0.5 * kPi : 0.5 * kPi;
    return side > 0 ? kPi : 0.0;
  }
};

}  // namespace

double ObjectMotion::DistanceAt(double t) const {
  if (!moving || t <= t0) return 0.0;
  if (t >= t1) return distance;
  const double x = (t - t0) / (t1 - t0);
  const double f = kRamp;
  const double norm = 1.0 - f;  // area under the unit-peak trapezoid
  double s;
  if (x < f)
    s = 0.5 * x * x / f;
  else if (x <= 1.0 - f)
    s = 0.5 * f + (x - f);
  else
    s = norm - 0.5 * (1.0 - x) * (1.0 - x) / f;
  return distance * s / norm;
}

double ObjectMotion::SpeedAt(double t) const {
  if (!moving || t <= t0 || t >= t1) return 0.0;
  const double x = (t - t0) / (t1 - t0);
  const double f = kRamp;
  const double v = x < f ? x / f : (x > 1.0 - f ? (1.0 - x) / f : 1.0);
  return distance / ((1.0 - f) * (t1 - t0)) * v;
}

SE3 SimObject::PoseAt(double t) const {
  if (!motion.moving) return T_world_obj;
  if (motion.path) {
    const double s = motion.path->DistanceAt(t + motion.time_shift) + motion.distance_shift;
    const Vector3d p = motion.path->Planar(s);
    const Vector2d left(-std::sin(p.z()), std::cos(p.z()));
    const Vector2d xy = p.head<2>() + motion.lateral_shift * left;
    return SE3(Eigen::AngleAxisd(p.z(), Vector3d::UnitZ()).toRotationMatrix(),
               Vector3d(xy.x(), xy.y(), T_world_obj.translation().z()));
  }
  return SE3(T_world_obj.rotation(), motion.start + motion.direction * motion.DistanceAt(t));
}

Eigen::Vector3d SimObject::VelocityAt(double t) const {
  if (!motion.moving) return Vector3d::Zero();
  if (motion.path) {
    const double h = 1e-3;
    return (PoseAt(t + h).translation() - PoseAt(t - h).translation()) / (2.0 * h);
  }
  return motion.direction * motion.SpeedAt(t);
}

std::vector<SimObject> PlaceObjects(const World& world, const Route& route, double duration,
                                    const ObjectOptions& options, uint64_t seed) {
  CheckObjectOptions(options);
  Placer placer(world, options, seed);
  Rng& rng = placer.rng();
  const CityOptions& city = world.options();
  const double rhw = city.road_half_width;
  const double kh = city.kerb_height;
  const std::vector<RouteLeg> legs = route.Legs(duration);

  struct Range {
    Side side;
    double a0, a1;
  };
  std::vector<Range> kerbs;
  for (const RouteLeg& leg : legs) {
    const double centre =
        leg.axis == 0 ? world.street_y()[leg.street] : world.street_x()[leg.street];
    const double lo = std::max(leg.along_min, leg.segment_min + city.no_parking_zone);
    const double hi = std::min(leg.along_max, leg.segment_max - city.no_parking_zone);
    if (hi - lo < 2.0) continue;
    for (int s : {-1, 1}) kerbs.push_back({Side{leg.axis, centre, s}, lo, hi});
  }

  // 1. Moving objects first (they claim their whole path).
  for (const RouteLeg& leg : legs) {
    const double centre =
        leg.axis == 0 ? world.street_y()[leg.street] : world.street_x()[leg.street];
    const double lo = leg.segment_min + city.no_parking_zone - 2.0;
    const double hi = leg.segment_max - city.no_parking_zone + 2.0;
    if (hi - lo < 10.0) continue;
    for (int k = 0; k < options.moving_cars; ++k) {
      // Opposite lane: traffic against the ego direction.
      const int lane_side = leg.axis == 0 ? leg.direction : -leg.direction;
      const Side side{leg.axis, centre, lane_side};
      const double yaw = side.TrafficYaw();
      const Vector2d dir(std::cos(yaw), std::sin(yaw));
      const double along_dir = leg.axis == 0 ? dir.x() : dir.y();
      auto c = placer.Draw(ObjectClass::kCar);
      const double half_l = 0.5 * c.dims.x();
      const double a_start = along_dir > 0 ? lo + half_l : hi - half_l;
      const double dist = (hi - lo) - 2.0 * half_l;
      const double speed = rng.Uniform(5.0, 9.0);
      ObjectMotion m;
      m.moving = true;
      m.direction = Vector3d(dir.x(), dir.y(), 0.0);
      m.distance = dist;
      const double T = dist / (speed * (1.0 - kRamp));
      m.t0 = rng.Uniform(-0.3 * T, std::max(0.0, duration - 0.5 * T));
      m.t1 = m.t0 + T;
      const Vector2d start = side.At(a_start, city.lane_offset);
      const Vector2d mid = start + dir * 0.5 * dist;
      const Footprint swept{mid, Vector2d(0.5 * dist + half_l + 0.3, 0.5 * c.dims.y() + 0.3), yaw};
      // A route that comes back along this street the other way drives in this lane: the car
      // (at rest in the lane before and after its drive) must keep clear of the ego then too.
      SimObject probe;
      probe.motion = m;
      probe.motion.start = Vector3d(start.x(), start.y(), 0.5 * c.dims.z());
      probe.T_world_obj =
          SE3(Eigen::AngleAxisd(yaw, Vector3d::UnitZ()).toRotationMatrix(), probe.motion.start);
      if (!ClearOfEgo(route, duration, probe, c.dims)) continue;
      placer.Place(c, start, yaw, 0.0, "driving", 0.15, &m, &swept);
    }
    for (int k = 0; k < options.moving_pedestrians; ++k) {
      // On the sidewalk to the right of the route (right-hand traffic: the nearer one).
      const Side side{leg.axis, centre, leg.axis == 0 ? -leg.direction : leg.direction};
      const double along_sign = rng.Bernoulli(0.5) ? 1.0 : -1.0;
      const double yaw = side.AlongYaw() + (along_sign > 0 ? 0.0 : kPi);
      const Vector2d dir(std::cos(yaw), std::sin(yaw));
      auto c = placer.Draw(ObjectClass::kPedestrian);
      const double a0 = std::max(leg.along_min, lo), a1 = std::min(leg.along_max, hi);
      if (a1 - a0 < 6.0) continue;
      const double speed = rng.Uniform(1.1, 1.6);
      const double walk = std::min(a1 - a0 - 2.0, speed * (1.0 - kRamp) * std::max(duration, 1.0));
      const double a_start = along_sign > 0 ? a0 + 1.0 + rng.Uniform(0.0, a1 - a0 - 2.0 - walk)
                                            : a1 - 1.0 - rng.Uniform(0.0, a1 - a0 - 2.0 - walk);
      ObjectMotion m;
      m.moving = true;
      m.direction = Vector3d(dir.x(), dir.y(), 0.0);
      m.distance = walk;
      m.t0 = 0.0;
      m.t1 = walk / (speed * (1.0 - kRamp));
      const double lateral = rhw + 2.5;
      const Vector2d start = side.At(a_start, lateral);
      const Vector2d mid = start + dir * 0.5 * walk;
      const Footprint swept{
          mid, Vector2d(0.5 * walk + 0.5 * c.dims.x() + 0.2, 0.5 * c.dims.y() + 0.2), yaw};
      if (placer.Place(c, start, yaw, kh, "walking", 0.15, &m, &swept)) {
        // Keep the parking strip and the sidewalk between the road and the walker free where the
        // walker is when the ego vehicle passes closest (line of sight from the road).
        double best_t = 0.0, best_d = 1e18;
        for (double t = 0.0; t <= duration; t += 0.1) {
          const Vector2d w = start + dir * m.DistanceAt(t);
          const double d = (route.BodyPose(t).translation().head<2>() - w).norm();
          if (d < best_d) {
            best_d = d;
            best_t = t;
          }
        }
        const double a_pass = a_start + along_sign * m.DistanceAt(best_t);
        const double lat_lo = city.lane_offset + city.lane_half_width;
        const double lat_hi = lateral - 0.45;
        placer.Reserve({side.At(a_pass, 0.5 * (lat_lo + lat_hi)),
                        Vector2d(3.0, 0.5 * (lat_hi - lat_lo)), side.AlongYaw()});
      }
    }
  }

  // 1b. Street traffic (queues, oncoming, cross traffic, crossing pedestrians).
  {
    class Sink : public TrafficSink {
     public:
      Sink(Placer* placer, double duration) : placer_(placer), duration_(duration) {}
      Vector3d Draw(ObjectClass cls) override {
        last_ = placer_->Draw(cls);
        return last_.dims;
      }
      bool Place(const SE3& T_world_obj, const ObjectMotion& motion,
                 const char* placement) override {
        return placer_->PlaceMoving(last_, T_world_obj, motion, placement, duration_);
      }

     private:
      Placer* placer_;
      double duration_;
      Placer::Candidate last_;
    } sink(&placer, duration);
    PlaceTraffic(world, route, duration, options, seed, placer.objects(), &sink);
  }

  // Every class at least once, before the streets fill up (short routes, sparse settings).
  if (options.all_classes && !kerbs.empty()) {
    for (ObjectClass cls : {ObjectClass::kBus, ObjectClass::kMotorcycle, ObjectClass::kPedestrian,
                            ObjectClass::kCar}) {
      for (int attempt = 0; attempt < 300 && !placer.HasClass(cls) && !placer.full(); ++attempt) {
        const Range& r = kerbs[rng.UniformInt(0, static_cast<int>(kerbs.size()) - 1)];
        auto c = placer.Draw(cls);
        const double u = rng.Uniform(r.a0 - 4.0, r.a1 + 4.0);
        if (cls == ObjectClass::kPedestrian) {
          const double lat_lo0 = city.lane_offset + city.lane_half_width;
          if (!placer.NoObjectIn({r.side.At(u, 0.5 * (lat_lo0 + rhw)),
                                  Vector2d(0.9, 0.5 * (rhw - lat_lo0)), r.side.AlongYaw()}))
            continue;
          if (placer.Place(c, r.side.At(u, rhw + rng.Uniform(1.0, 1.6)),
                           r.side.ToRoadYaw() + rng.Uniform(-0.5, 0.5), kh, "sidewalk", 0.08)) {
            const double lat_lo = city.lane_offset + city.lane_half_width;
            placer.Reserve({r.side.At(u, 0.5 * (lat_lo + rhw)), Vector2d(0.8, 0.5 * (rhw - lat_lo)),
                            r.side.AlongYaw()});
          }
        } else {
          const double yaw = r.side.TrafficYaw() +
                             (cls == ObjectClass::kMotorcycle ? rng.Uniform(-0.2, 0.2) : 0.0);
          const double lateral = rhw - 0.2 - 0.5 * c.dims.y();
          if (u - 0.5 * c.dims.x() < r.a0 - 6.0 || u + 0.5 * c.dims.x() > r.a1 + 6.0) continue;
          placer.Place(c, r.side.At(u, lateral), yaw, 0.0, "parked");
        }
      }
    }
  }
  // 2. Pedestrians on the sidewalks, alone and in groups standing in a row along the kerb, each
  // with a clear line of sight to the road: the parking strip in front of them stays empty.
  for (const Range& r : kerbs) {
    const double a0 = r.a0, a1 = r.a1;
    if (options.pedestrian_density <= 0.0) continue;
    double u = a0 + rng.Uniform(0.0, 2.0 / options.pedestrian_density);
    while (u < a1 && !placer.full()) {
      const bool group = rng.Bernoulli(options.group_share);
      const int n = group ? rng.UniformInt(2, 5) : 1;
      const double spacing = rng.Uniform(0.62, 0.85);
      const double lateral_c = rhw + rng.Uniform(0.95, 1.5);
      const double face_road = r.side.ToRoadYaw();
      const double face_mode = rng.Uniform();
      int placed = 0;
      double lo = 1e18, hi = -1e18;
      {
        // The road in front of the group must be free of vehicles already there.
        const double half_along = 0.5 * (n - 1) * spacing + 0.9;
        const double lat_lo = city.lane_offset + city.lane_half_width;
        const Footprint corridor{r.side.At(u, 0.5 * (lat_lo + rhw)),
                                 Vector2d(half_along, 0.5 * (rhw - lat_lo)), r.side.AlongYaw()};
        // Nor may street furniture stand between the kerb and the group.
        const double lat_in = lateral_c - 0.35;
        const Footprint walk{r.side.At(u, 0.5 * (rhw + lat_in)),
                             Vector2d(half_along - 0.3, 0.5 * (lat_in - rhw)), r.side.AlongYaw()};
        if (!placer.NoObjectIn(corridor) || !placer.NoObstacleIn(walk)) {
          u += rng.Uniform(1.0, 3.0);
          continue;
        }
      }
      for (int k = 0; k < n; ++k) {
        auto c = placer.Draw(ObjectClass::kPedestrian);
        const double da = (k - 0.5 * (n - 1)) * spacing;
        for (int attempt = 0; attempt < 6; ++attempt) {
          const double jitter_a = attempt == 0 ? 0.0 : rng.Uniform(-0.25, 0.25);
          const Vector2d xy = r.side.At(u + da + jitter_a, lateral_c + rng.Uniform(-0.15, 0.15));
          double yaw;
          if (!group) {
            yaw = face_mode < 0.4 ? face_road
                                  : (face_mode < 0.7 ? r.side.AlongYaw() : r.side.AlongYaw() + kPi);
          } else if (face_mode < 0.5) {
            // Chatting: half turned towards the middle of the row.
            const Vector2d centre = r.side.At(u, lateral_c - 1.2);
            yaw = std::atan2(centre.y() - xy.y(), centre.x() - xy.x());
          } else {
            yaw = face_road;  // waiting to cross
          }
          yaw += rng.Uniform(-0.35, 0.35);
          if (placer.Place(c, xy, yaw, kh, group ? "group" : "sidewalk", 0.05)) {
            ++placed;
            lo = std::min(lo, u + da + jitter_a);
            hi = std::max(hi, u + da + jitter_a);
            break;
          }
        }
      }
      if (placed > 0) {
        const double half_along = 0.5 * (hi - lo) + 0.6;
        const double lat_lo = city.lane_offset + city.lane_half_width, lat_hi = rhw;
        const Vector2d centre = r.side.At(0.5 * (lo + hi), 0.5 * (lat_lo + lat_hi));
        placer.Reserve({centre, Vector2d(half_along, 0.5 * (lat_hi - lat_lo)), r.side.AlongYaw()});
      }
      u += (placed > 0 ? static_cast<double>(n) : 1.0) / options.pedestrian_density *
           rng.Uniform(0.5, 1.5);
    }
  }

  // 3. Parked vehicles along the kerbs.
  for (const Range& r : kerbs) {
    double u = r.a0 + rng.Uniform(0.0, 3.0);
    while (u < r.a1 && !placer.full()) {
      const double roll = rng.Uniform();
      if (roll > options.parking_density) {
        u += rng.Uniform(2.0, 8.0);
        continue;
      }
      const double kind = rng.Uniform();
      const double yaw0 = r.side.TrafficYaw();
      if (kind < options.motorcycle_share) {
        // A group of motorcycles parked at an angle.
        const int n = rng.UniformInt(2, 4);
        const double angle = rng.Uniform(0.9, 1.25);  // to the street direction
        double v = u;
        bool any = false;
        for (int k = 0; k < n; ++k) {
          auto c = placer.Draw(ObjectClass::kMotorcycle);
          const double across = c.dims.x() * std::sin(angle) + c.dims.y() * std::cos(angle);
          const double along_ext = c.dims.x() * std::cos(angle) + c.dims.y() * std::sin(angle);
          const double lateral = rhw - 0.2 - 0.5 * across;
          const double centre = v + 0.5 * along_ext;
          if (centre + 0.5 * along_ext > r.a1) break;
          const double yaw = yaw0 + angle;  // either sign gives the same footprint
          if (placer.Place(c, r.side.At(centre, lateral), yaw, 0.0, "parked", 0.05)) any = true;
          v += rng.Uniform(0.85, 1.15);
        }
        u = v + (any ? 0.5 * 2.2 : 1.0) + rng.Uniform(0.5, 1.5);
        continue;
      }
      const bool bus = kind < options.motorcycle_share + options.bus_share;
      auto c = placer.Draw(bus ? ObjectClass::kBus : ObjectClass::kCar);
      const double len = c.dims.x();
      if (u + len > r.a1) break;
      const double lateral = rhw - 0.2 - 0.5 * c.dims.y() + rng.Uniform(-0.08, 0.05);
      const double yaw = yaw0 + rng.Uniform(-0.03, 0.03);
      // Slide forward to the next spot where it fits (buses look further: tree-free stretches).
      const double reach = bus ? 25.0 : 8.0;
      bool ok = false;
      double v = u;
      for (; v <= u + reach && v + len <= r.a1; v += 0.5) {
        if (placer.Place(c, r.side.At(v + 0.5 * len, lateral), yaw, 0.0, "parked")) {
          ok = true;
          break;
        }
      }
      if (!ok) {
        u += 1.0;
        continue;
      }
      u = v;
      u += len + rng.Uniform(0.6, 1.6);
      if (bus) {
        // A car right next to the bus.
        auto car = placer.Draw(ObjectClass::kCar);
        const double cl = car.dims.x();
        if (u + cl <= r.a1) {
          const double lat = rhw - 0.2 - 0.5 * car.dims.y();
          if (placer.Place(car, r.side.At(u + 0.5 * cl, lat), yaw0 + rng.Uniform(-0.03, 0.03), 0.0,
                           "parked"))
            u += cl + rng.Uniform(0.6, 1.4);
        }
      }
    }
  }

  return std::move(placer.objects());
}

void BuildObjectMeshes(std::vector<SimObject>* objects, const ObjectOptions& options, int threads) {
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t k = next++; k < objects->size(); k = next++) {
      SimObject& o = (*objects)[k];
      const double longest = o.dimensions().maxCoeff();
      int res = static_cast<int>(std::ceil(longest / options.mesh_cell));
      int lo = options.mesh_resolution_min;
      if (o.cls == ObjectClass::kMotorcycle) lo = std::max(lo, 100);
      if (o.cls == ObjectClass::kPedestrian) lo = std::max(lo, 64);
      res = std::clamp(res, lo, std::max(lo, options.mesh_resolution_max));
      o.mesh = o.shape->ToMesh(res);
      if (o.mesh.normals.size() != o.mesh.vertices.size()) shape::ComputeVertexNormals(&o.mesh);
      o.shading.resize(o.mesh.triangles.size());
      for (size_t t = 0; t < o.mesh.triangles.size(); ++t) {
        const Eigen::Vector3i& tri = o.mesh.triangles[t];
        o.shading[t] = {o.mesh.normals[tri.x()], o.mesh.normals[tri.y()], o.mesh.normals[tri.z()],
                        0u};
      }
    }
  };
  const int n = std::max(1, threads);
  std::vector<std::thread> pool;
  for (int i = 1; i < n; ++i) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
}

}  // namespace dspslam::sim
