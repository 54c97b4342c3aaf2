#include "sim/traffic.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <optional>
#include <stdexcept>

#include "sim/footprint.h"
#include "sim/random.h"

namespace dspslam::sim {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using geometry::SE3;
using Node = std::array<int, 2>;

constexpr double kStep = 0.1;  // s between the moments at which traffic is kept apart
// The ego vehicle's box in its body frame (x forward): centre and half extents, m.
constexpr double kEgoCentreX = 0.9, kEgoHalfLength = 2.4, kEgoHalfWidth = 1.0;

/// Footprints of every moving thing at the moments t = t0 + i kStep covering the recording.
class Clearance {
 public:
  Clearance(const Route& ego, double duration)
      : t0_(-0.5), n_(static_cast<int>(std::ceil((duration + 1.0) / kStep)) + 1) {
    ego_.reserve(n_);
    for (int i = 0; i < n_; ++i) {
      const SE3 T = ego.BodyPose(Time(i));
      const double yaw = YawOf(T);
      const Vector2d c =
          T.translation().head<2>() + kEgoCentreX * Vector2d(std::cos(yaw), std::sin(yaw));
      ego_.push_back({c, Vector2d(kEgoHalfLength, kEgoHalfWidth), yaw});
    }
  }

  double Time(int i) const { return t0_ + i * kStep; }
  int size() const { return n_; }
  const Footprint& ego(int i) const { return ego_[i]; }

  /// The footprints of `o` (box dimensions dims, grown by a safety margin).
  std::vector<Footprint> Track(const SimObject& o, const Vector3d& dims) const {
    std::vector<Footprint> track(n_);
    const Vector2d half(0.5 * dims.x() + 0.4, 0.5 * dims.y() + 0.3);
    for (int i = 0; i < n_; ++i) {
      track[i] = FootprintAt(o.PoseAt(Time(i)), half);
    }
    return track;
  }

  /// True when the track never overlaps the ego or a track added before.
  bool Clear(const std::vector<Footprint>& track) const {
    for (int i = 0; i < n_; ++i) {
      if (Near(track[i], ego_[i]) && Overlap(track[i], ego_[i])) return false;
      for (const std::vector<Footprint>& other : tracks_) {
        if (Near(track[i], other[i]) && Overlap(track[i], other[i])) return false;
      }
    }
    return true;
  }
  void Add(std::vector<Footprint> track) { tracks_.push_back(std::move(track)); }

 private:
  static bool Near(const Footprint& a, const Footprint& b) {
    return (a.c - b.c).squaredNorm() <
           (a.half.norm() + b.half.norm()) * (a.half.norm() + b.half.norm());
  }

  double t0_;
  int n_;
  std::vector<Footprint> ego_;
  std::vector<std::vector<Footprint>> tracks_;
};

/// Everything PlaceTraffic's parts share.
class Traffic {
 public:
  Traffic(const World& world, const Route& ego, double duration, const ObjectOptions& options,
          uint64_t seed, TrafficSink* sink)
      : world_(world),
        ego_(ego),
        ego_path_(std::make_shared<const Route>(ego)),
        duration_(duration),
        options_(options),
        seed_(seed),
        rng_(Rng::Stream(seed, 0x7aff1c)),
        sink_(sink),
        clearance_(ego, duration) {}

  Clearance& clearance() { return clearance_; }

  /// Vehicles that follow the ego's route: in its lane ahead (side = +1) or behind (−1), or in
  /// the lane on its left (side = 0).
  void Queue(int count, int side) {
    // Offsets of the next vehicle's near bumper from the ego's body origin, and its time lead.
    double bumper = side > 0 ? kEgoCentreX + kEgoHalfLength : kEgoCentreX - kEgoHalfLength;
    double lead = 0.0;
    if (side == 0) {
      bumper = rng_.Uniform(-14.0, -4.0);
      lead = rng_.Uniform(-1.0, 1.0);
    }
    const double sign = side < 0 ? -1.0 : 1.0;
    for (int k = 0; k < count; ++k) {
      const Vector3d dims =
          sink_->Draw(rng_.Bernoulli(options_.bus_share) ? ObjectClass::kBus : ObjectClass::kCar);
      const double gap = options_.queue_gap_m * rng_.Uniform(0.6, 1.4);
      if (side != 0 || k > 0) bumper += sign * gap;
      ObjectMotion m;
      m.moving = true;
      m.path = ego_path_;
      m.distance_shift = bumper + sign * 0.5 * dims.x();
      m.time_shift = lead;
      m.lateral_shift = side == 0 ? 2.0 * world_.options().lane_offset : 0.0;
      if (Try(m, dims, "queue")) {
        bumper += sign * dims.x();
        lead += sign * options_.queue_lead_s * rng_.Uniform(0.7, 1.3);
      }
    }
  }

  /// Vehicles coming the other way along each leg the ego drives.
  void Oncoming() {
    const std::vector<Node>& nodes = ego_.options().nodes;
    const double s_end = ego_.DistanceAt(duration_);
    for (size_t k = 0; k + 1 < nodes.size(); ++k) {
      if (ego_.NodeDistance(static_cast<int>(k)) >= s_end) break;
      const Node p = nodes[k], q = nodes[k + 1];
      const Node h = Step(q, p);  // their heading, from q to p
      for (int n = 0; n < options_.oncoming; ++n) {
        const Vector3d dims = sink_->Draw(ObjectClass::kCar);
        std::vector<Node> exits;
        for (const Node& e : {Node{p[0] + h[0], p[1] + h[1]}, Node{p[0] + h[1], p[1] - h[0]}}) {
          if (InGrid(e)) exits.push_back(e);
        }
        if (exits.empty()) continue;
        for (int attempt = 0; attempt < 8; ++attempt) {
          const Node exit = exits[rng_.UniformInt(0, static_cast<int>(exits.size()) - 1)];
          std::vector<RouteStop> stops;
          if (rng_.Bernoulli(0.5)) stops.push_back({1, rng_.Uniform(1.0, 4.0)});
          const auto path = MakePath({q, p, exit}, rng_.Uniform(0.0, 0.5), stops, draws_++);
          if (!path) break;
          ObjectMotion m;
          m.moving = true;
          m.path = path;
          m.time_shift = rng_.Uniform(-0.5 * path->duration(), 0.5 * path->duration());
          if (Seen(m, dims) && Try(m, dims, "oncoming")) break;
        }
      }
    }
  }

  /// Vehicles on the side streets of each intersection the ego drives through, waiting at the
  /// stop line until it has passed.
  void Cross() {
    const std::vector<Node>& nodes = ego_.options().nodes;
    const double s_end = ego_.DistanceAt(duration_);
    const double rhw = world_.options().road_half_width;
    for (size_t k = 1; k + 1 < nodes.size(); ++k) {
      const double s_node = ego_.NodeDistance(static_cast<int>(k));
      if (s_node < 5.0 || s_node > s_end + 30.0) continue;
      const Node x = nodes[k];
      const Node in = Step(nodes[k - 1], x), out = Step(x, nodes[k + 1]);
      std::vector<Node> approaches;  // their headings
      for (const Node& a : {Node{1, 0}, Node{-1, 0}, Node{0, 1}, Node{0, -1}}) {
        const bool behind_ego = a == in, oncoming = a[0] == -out[0] && a[1] == -out[1];
        if (!behind_ego && !oncoming && InGrid({x[0] - a[0], x[1] - a[1]})) approaches.push_back(a);
      }
      if (approaches.empty()) continue;
      const double t_enter = ego_.TimeAt(s_node - rhw - 6.0);
      const double t_exit = ego_.TimeAt(s_node + rhw + 6.0);
      for (int n = 0; n < options_.cross_traffic; ++n) {
        const Vector3d dims =
            sink_->Draw(rng_.Bernoulli(options_.bus_share) ? ObjectClass::kBus : ObjectClass::kCar);
        for (int attempt = 0; attempt < 6; ++attempt) {
          const Node a = approaches[rng_.UniformInt(0, static_cast<int>(approaches.size()) - 1)];
          Node exit{x[0] + a[0], x[1] + a[1]};
          if (rng_.Bernoulli(0.5) || !InGrid(exit)) exit = {x[0] + a[1], x[1] - a[0]};
          if (!InGrid(exit)) continue;
          const std::vector<Node> route{{x[0] - a[0], x[1] - a[1]}, x, exit};
          const double start = rng_.Uniform(0.1, 0.5);
          const uint64_t key = draws_++;
          const auto probe = MakePath(route, start, {{1, 0.0}}, key);
          if (!probe || probe->stops().empty()) break;
          // Arrive a few seconds before the ego enters the intersection, leave after it is out.
          const double t_arrive = t_enter - rng_.Uniform(1.0, 8.0);
          const double t_depart = t_exit + rng_.Uniform(0.5, 2.5) + 2.0 * attempt;
          const auto path = MakePath(route, start, {{1, t_depart - t_arrive}}, key);
          ObjectMotion m;
          m.moving = true;
          m.path = path;
          m.time_shift = probe->stops()[0].t_arrive - t_arrive;
          if (Try(m, dims, "cross")) break;
        }
      }
    }
  }

  /// Pedestrians crossing the ego's street on the zebra before each intersection it drives to.
  void Crossing() {
    const std::vector<Node>& nodes = ego_.options().nodes;
    const double rhw = world_.options().road_half_width;
    for (size_t k = 0; k + 1 < nodes.size(); ++k) {
      const Vector2d a = world_.Intersection(nodes[k][0], nodes[k][1]);
      const Vector2d b = world_.Intersection(nodes[k + 1][0], nodes[k + 1][1]);
      const Vector2d d = (b - a).normalized();
      const double s_zebra = ego_.NodeDistance(static_cast<int>(k + 1)) - (rhw + 1.75);
      if (s_zebra < 15.0) continue;
      const double t_zebra = ego_.TimeAt(s_zebra - 3.0);
      const Vector2d centre = b - (rhw + 1.75) * d;
      for (int n = 0; n < options_.crossing_pedestrians; ++n) {
        const Vector3d dims = sink_->Draw(ObjectClass::kPedestrian);
        for (int attempt = 0; attempt < 8; ++attempt) {
          const Vector2d across = (rng_.Bernoulli(0.5) ? 1.0 : -1.0) * Vector2d(-d.y(), d.x());
          const double width = 2.0 * (rhw - 0.5);
          const double speed = rng_.Uniform(1.1, 1.6);
          const double T = width / (speed * (1.0 - ObjectMotion::kRamp));
          ObjectMotion m;
          m.moving = true;
          const Vector2d start = centre - (rhw - 0.5) * across + rng_.Uniform(-0.7, 0.7) * d;
          m.start = Vector3d(start.x(), start.y(), 0.5 * dims.z());
          m.direction = Vector3d(across.x(), across.y(), 0.0);
          m.distance = width;
          m.t0 = t_zebra - T - rng_.Uniform(1.5, 15.0);
          m.t1 = m.t0 + T;
          if (m.t0 > duration_ - 1.0 || m.t1 < 0.0) continue;
          const SE3 rest(Eigen::AngleAxisd(std::atan2(across.y(), across.x()), Vector3d::UnitZ())
                             .toRotationMatrix(),
                         m.start);
          if (TryAt(rest, m, dims, "crossing")) break;
        }
      }
    }
  }

 private:
  static Node Step(const Node& from, const Node& to) {
    const auto sgn = [](int v) { return (v > 0) - (v < 0); };
    return {sgn(to[0] - from[0]), sgn(to[1] - from[1])};
  }
  bool InGrid(const Node& n) const {
    return n[0] >= 0 && n[1] >= 0 && n[0] < static_cast<int>(world_.street_x().size()) &&
           n[1] < static_cast<int>(world_.street_y().size());
  }

  /// A route of its own for a traffic vehicle; null when the turns do not fit the city.
  /// Its speed and the seed of its speed changes come from `key`, so the same key gives the
  /// same drive up to the stops' dwell times.
  std::shared_ptr<const Route> MakePath(const std::vector<Node>& nodes, double start_fraction,
                                        const std::vector<RouteStop>& stops, uint64_t key) const {
    RouteOptions r;
    r.nodes = nodes;
    r.start_fraction = start_fraction;
    r.speed_min = 2.0;
    r.speed_max = 16.0;
    Rng rng = Rng::Stream(seed_, 0x9a7, key);
    r.cruise_speed = std::clamp(options_.traffic_speed * rng.Uniform(0.8, 1.2), 2.0, 16.0);
    r.speed_variation = 1.0;
    r.bump_amplitude = 0.0;
    r.stops = stops;
    try {
      return std::make_shared<const Route>(world_, r, Hash(seed_, 0x9a8, key));
    } catch (const std::invalid_argument&) {
      return nullptr;
    }
  }

  /// True when the vehicle comes within 45 m in front of the ego during the recording.
  bool Seen(const ObjectMotion& m, const Vector3d& dims) const {
    const std::vector<Footprint> track = clearance_.Track(Object(m, dims), dims);
    for (int i = 0; i < clearance_.size(); ++i) {
      const double t = clearance_.Time(i);
      if (t < 0.0 || t > duration_) continue;
      const Footprint& e = clearance_.ego(i);
      const Vector2d rel = track[i].c - e.c;
      if (rel.norm() < 45.0 && rel.dot(Vector2d(std::cos(e.yaw), std::sin(e.yaw))) > 0.0)
        return true;
    }
    return false;
  }

  static SimObject Object(const ObjectMotion& m, const Vector3d& dims) {
    SimObject o;
    o.motion = m;
    o.T_world_obj = SE3(geometry::Mat3::Identity(), Vector3d(0.0, 0.0, 0.5 * dims.z()));
    return o;
  }

  /// Places a path-following vehicle when it keeps clear of everything moving.
  bool Try(const ObjectMotion& m, const Vector3d& dims, const char* placement) {
    return TryAt(Object(m, dims).PoseAt(0.0), m, dims, placement);
  }
  bool TryAt(const SE3& rest, const ObjectMotion& m, const Vector3d& dims, const char* placement) {
    SimObject o = Object(m, dims);
    o.T_world_obj = rest;
    std::vector<Footprint> track = clearance_.Track(o, dims);
    if (!clearance_.Clear(track) || !sink_->Place(rest, m, placement)) return false;
    clearance_.Add(std::move(track));
    return true;
  }

  const World& world_;
  const Route& ego_;
  std::shared_ptr<const Route> ego_path_;
  double duration_;
  const ObjectOptions& options_;
  uint64_t seed_;
  Rng rng_;
  uint64_t draws_ = 0;
  TrafficSink* sink_;
  Clearance clearance_;
};

}  // namespace

bool ClearOfEgo(const Route& route, double duration, const SimObject& o,
                const Eigen::Vector3d& dims) {
  const Clearance clearance(route, duration);
  return clearance.Clear(clearance.Track(o, dims));
}

void PlaceTraffic(const World& world, const Route& route, double duration,
                  const ObjectOptions& options, uint64_t seed, const std::vector<SimObject>& moving,
                  TrafficSink* sink) {
  if (options.queue_ahead + options.queue_behind + options.queue_left + options.oncoming +
          options.cross_traffic + options.crossing_pedestrians ==
      0)
    return;
  Traffic traffic(world, route, duration, options, seed, sink);
  for (const SimObject& o : moving) {
    if (o.motion.moving) traffic.clearance().Add(traffic.clearance().Track(o, o.dimensions()));
  }
  traffic.Queue(options.queue_ahead, +1);
  traffic.Queue(options.queue_behind, -1);
  traffic.Queue(options.queue_left, 0);
  traffic.Cross();
  traffic.Oncoming();
  traffic.Crossing();
}

}  // namespace dspslam::sim
