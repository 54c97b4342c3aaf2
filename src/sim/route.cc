#include "sim/route.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "sim/random.h"

namespace dspslam::sim {
namespace {

using Eigen::Vector2d;
using geometry::Mat3;
using geometry::SE3;
using geometry::Vec3;

constexpr double kPi = std::numbers::pi;

Mat3 Rz(double a) { return Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix(); }
Mat3 Ry(double a) { return Eigen::AngleAxisd(a, Vec3::UnitY()).toRotationMatrix(); }
Mat3 Rx(double a) { return Eigen::AngleAxisd(a, Vec3::UnitX()).toRotationMatrix(); }
double Deg(double d) { return d * kPi / 180.0; }

Vector2d Right(const Vector2d& d) { return {d.y(), -d.x()}; }
double Cross(const Vector2d& a, const Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

/// Heading change along a turn curve of length L after arc length u (κ = k sin²(πu/L)).
double CurveHeading(double u, double L, double k) {
  return k * (0.5 * u - L / (4.0 * kPi) * std::sin(2.0 * kPi * u / L));
}

/// Smooth 1-D noise in [-1, 1] (value noise on a unit lattice).
double Noise1(double x, uint32_t seed) {
  return 2.0 * static_cast<double>(ValueNoise(static_cast<float>(x), 0.37f, seed)) - 1.0;
}

struct Piece {
  bool curve = false;
  Vector2d start = Vector2d::Zero();
  double heading = 0.0;  ///< at the start
  double length = 0.0;
  double k = 0.0;  ///< signed κmax (curves)
  int leg = -1;    ///< lines: the leg they belong to
};

[[noreturn]] void Fail(const std::string& what) { throw std::invalid_argument("route." + what); }

}  // namespace

SE3 BodyFromCamera(const RigOptions& r) {
  Mat3 base;
  base.col(0) = Vec3(0, -1, 0);  // camera x (right) = -body y
  base.col(1) = Vec3(0, 0, -1);  // camera y (down) = -body z
  base.col(2) = Vec3(1, 0, 0);   // camera z (forward) = body x
  const Mat3 R =
      Rz(Deg(r.camera_yaw_deg)) * Ry(Deg(r.camera_pitch_deg)) * Rx(Deg(r.camera_roll_deg)) * base;
  return SE3(R, Vec3(r.camera_x, r.camera_y, r.camera_z));
}

SE3 BodyFromLidar(const RigOptions& r) {
  const Mat3 R = Rz(Deg(r.lidar_yaw_deg)) * Ry(Deg(r.lidar_pitch_deg)) * Rx(Deg(r.lidar_roll_deg));
  return SE3(R, Vec3(r.lidar_x, r.lidar_y, r.lidar_z));
}

Route::Route(const World& world, const RouteOptions& options, uint64_t seed) : options_(options) {
  CheckRouteOptions(options_);
  seed_ = static_cast<uint32_t>(Hash(seed, 0x20e7));
  const auto& nodes = options_.nodes;
  const int nx = static_cast<int>(world.street_x().size());
  const int ny = static_cast<int>(world.street_y().size());
  for (size_t k = 0; k < nodes.size(); ++k) {
    if (nodes[k][0] < 0 || nodes[k][0] >= nx || nodes[k][1] < 0 || nodes[k][1] >= ny) {
      Fail("nodes[" + std::to_string(k) + "] = (" + std::to_string(nodes[k][0]) + ", " +
           std::to_string(nodes[k][1]) + "): expected an intersection (i, j) with 0 <= i < " +
           std::to_string(nx) + " and 0 <= j < " + std::to_string(ny));
    }
  }
  const double lane = world.options().lane_offset;
  std::vector<Vector2d> N;
  for (const auto& n : nodes) N.push_back(world.Intersection(n[0], n[1]));
  std::vector<Vector2d> dirs;
  for (size_t k = 0; k + 1 < N.size(); ++k) {
    const Vector2d d = N[k + 1] - N[k];
    const bool same_i = nodes[k][0] == nodes[k + 1][0], same_j = nodes[k][1] == nodes[k + 1][1];
    if (same_i == same_j) {
      Fail("nodes[" + std::to_string(k) + "] and nodes[" + std::to_string(k + 1) +
           "]: consecutive intersections must be different and share a street");
    }
    dirs.push_back(d.normalized());
    // One leg per block between the two intersections (a line may go straight through some).
    const int di = (nodes[k + 1][0] > nodes[k][0]) - (nodes[k + 1][0] < nodes[k][0]);
    const int dj = (nodes[k + 1][1] > nodes[k][1]) - (nodes[k + 1][1] < nodes[k][1]);
    for (std::array<int, 2> a = nodes[k]; a != nodes[k + 1]; a = {a[0] + di, a[1] + dj}) {
      const Vector2d pa = world.Intersection(a[0], a[1]);
      const Vector2d pb = world.Intersection(a[0] + di, a[1] + dj);
      RouteLeg leg;
      leg.axis = same_j ? 0 : 1;
      leg.street = same_j ? nodes[k][1] : nodes[k][0];
      const double a0 = leg.axis == 0 ? pa.x() : pa.y();
      const double a1 = leg.axis == 0 ? pb.x() : pb.y();
      leg.direction = a1 > a0 ? 1 : -1;
      leg.segment_min = std::min(a0, a1);
      leg.segment_max = std::max(a0, a1);
      legs_.push_back(leg);
    }
  }
  for (size_t k = 0; k + 1 < dirs.size(); ++k) {
    if (dirs[k].dot(dirs[k + 1]) < -0.5)
      Fail("nodes[" + std::to_string(k + 2) + "]: U-turns are not supported");
  }

  // Pieces: line, curve, line, ..., line.
  std::vector<Piece> pieces;
  Vector2d cursor = N[0] + options_.start_fraction * (N[1] - N[0]) + lane * Right(dirs[0]);
  for (size_t k = 0; k < dirs.size(); ++k) {
    const Vector2d d = dirs[k];
    Vector2d line_end;
    Piece curve;
    bool has_curve = false;
    if (k + 1 < dirs.size() && std::abs(Cross(d, dirs[k + 1])) > 0.5) {
      const Vector2d d2 = dirs[k + 1];
      const double sign = Cross(d, d2) > 0 ? 1.0 : -1.0;  // +1 left turn
      const double radius = sign > 0 ? options_.left_turn_radius : options_.right_turn_radius;
      const double kmax = 1.0 / radius;
      const double angle = std::abs(std::atan2(Cross(d, d2), d.dot(d2)));
      const double L = 2.0 * angle / kmax;
      // Lane lines: p = N[k] + lane*Right(d) + t d and p = N[k+1] + lane*Right(d2) + t d2.
      const Vector2d p1 = N[k] + lane * Right(d), p2 = N[k + 1] + lane * Right(d2);
      const double t = Cross(p2 - p1, d2) / Cross(d, d2);
      const Vector2d C = p1 + t * d;
      // Displacement of the curve from its start, integrated finely.
      const double h0 = std::atan2(d.y(), d.x());
      Vector2d D = Vector2d::Zero();
      const int steps = 4000;
      for (int i = 0; i < steps; ++i) {
        const double u = (i + 0.5) * L / steps;
        const double h = h0 + sign * CurveHeading(u, L, kmax);
        D += Vector2d(std::cos(h), std::sin(h)) * (L / steps);
      }
      // a d + b d2 = D.
      const double a = Cross(D, d2) / Cross(d, d2);
      line_end = C - a * d;
      curve.curve = true;
      curve.start = line_end;
      curve.heading = h0;
      curve.length = L;
      curve.k = sign * kmax;
      has_curve = true;
    } else if (k + 1 < dirs.size()) {
      continue;  // straight through the intersection: the line goes on
    } else {
      line_end = N[k + 1] + lane * Right(d);
    }
    const double len = (line_end - cursor).dot(d);
    if (len < 0.5) {
      Fail("nodes: the turn at nodes[" + std::to_string(k + 1) +
           "] does not fit after the previous one (straight of " + std::to_string(len) +
           " m); use other nodes, a larger start_fraction or smaller turn radii");
    }
    Piece line;
    line.start = cursor;
    line.heading = std::atan2(d.y(), d.x());
    line.length = len;
    line.leg = static_cast<int>(k);
    pieces.push_back(line);
    if (has_curve) {
      pieces.push_back(curve);
      // Where the curve ends (same integration as the samples use below).
      Vector2d p = curve.start;
      const int steps = 4000;
      for (int i = 0; i < steps; ++i) {
        const double u = (i + 0.5) * curve.length / steps;
        const double h = curve.heading + (curve.k > 0 ? 1.0 : -1.0) *
                                             CurveHeading(u, curve.length, std::abs(curve.k));
        p += Vector2d(std::cos(h), std::sin(h)) * (curve.length / steps);
      }
      cursor = p;
    } else {
      cursor = line_end;
    }
  }
  // Straight-through legs share one line piece: give them all the piece's s range below.

  // Sample the path every ds_.
  length_ = 0.0;
  for (const Piece& p : pieces) length_ += p.length;
  const int n = static_cast<int>(std::floor(length_ / ds_)) + 1;
  samples_.resize(n);
  {
    size_t pi = 0;
    double piece_s0 = 0.0;
    Vector2d curve_pos = pieces[0].start;
    double curve_u = 0.0;
    for (int i = 0; i < n; ++i) {
      const double s = i * ds_;
      while (pi + 1 < pieces.size() && s > piece_s0 + pieces[pi].length) {
        piece_s0 += pieces[pi].length;
        ++pi;
        curve_pos = pieces[pi].start;
        curve_u = 0.0;
      }
      const Piece& p = pieces[pi];
      const double u = std::min(s - piece_s0, p.length);
      Sample& smp = samples_[i];
      if (!p.curve) {
        const Vector2d q = p.start + u * Vector2d(std::cos(p.heading), std::sin(p.heading));
        smp.x = q.x();
        smp.y = q.y();
        smp.heading = p.heading;
        smp.curvature = 0.0;
      } else {
        const double sign = p.k > 0 ? 1.0 : -1.0, k = std::abs(p.k);
        // Advance the integration from curve_u to u with fine midpoint steps.
        const int sub = 20;
        const double h = (u - curve_u) / sub;
        for (int j = 0; j < sub && h > 0; ++j) {
          const double um = curve_u + (j + 0.5) * h;
          const double hd = p.heading + sign * CurveHeading(um, p.length, k);
          curve_pos += Vector2d(std::cos(hd), std::sin(hd)) * h;
        }
        curve_u = u;
        smp.x = curve_pos.x();
        smp.y = curve_pos.y();
        smp.heading = p.heading + sign * CurveHeading(u, p.length, k);
        const double sn = std::sin(kPi * u / p.length);
        smp.curvature = p.k * sn * sn;
      }
    }
    // Continuous heading (no jumps of 2π between pieces).
    for (int i = 1; i < n; ++i) {
      while (samples_[i].heading - samples_[i - 1].heading > kPi) samples_[i].heading -= 2.0 * kPi;
      while (samples_[i].heading - samples_[i - 1].heading < -kPi) samples_[i].heading += 2.0 * kPi;
    }
    // Leg arc-length ranges.
    double s0 = 0.0;
    leg_s_.assign(legs_.size(), {1e18, -1e18});
    for (const Piece& p : pieces) {
      if (!p.curve) {
        // A line may cover several legs (straight through an intersection): split by position.
        for (size_t k = 0; k < legs_.size(); ++k) {
          const RouteLeg& leg = legs_[k];
          const Vector2d d(std::cos(p.heading), std::sin(p.heading));
          const bool along_x = leg.axis == 0;
          if ((along_x && std::abs(d.x()) < 0.5) || (!along_x && std::abs(d.y()) < 0.5)) continue;
          // Same street?
          const double lat = along_x ? p.start.y() : p.start.x();
          const double street =
              along_x ? world.street_y()[leg.street] : world.street_x()[leg.street];
          if (std::abs(lat - street) > world.options().road_half_width) continue;
          // Arc range of the line inside the leg's segment.
          const double a_start = along_x ? p.start.x() : p.start.y();
          const double dir = along_x ? d.x() : d.y();
          double u0 = (leg.segment_min - a_start) / dir, u1 = (leg.segment_max - a_start) / dir;
          if (u0 > u1) std::swap(u0, u1);
          u0 = std::max(u0, 0.0);
          u1 = std::min(u1, p.length);
          if (u1 <= u0) continue;
          leg_s_[k][0] = std::min(leg_s_[k][0], s0 + u0);
          leg_s_[k][1] = std::max(leg_s_[k][1], s0 + u1);
        }
      }
      s0 += p.length;
    }
  }

  // Where the path comes closest to each intersection on the way from the previous one (a loop
  // passes some twice).
  for (size_t k = 0; k < N.size(); ++k) {
    const Vector2d& c = N[k];
    const int from = k == 0 ? 0 : static_cast<int>(node_s_.back() / ds_);
    const double reach = k == 0 ? 0.0 : (N[k] - N[k - 1]).norm() + 30.0;
    const int to = std::min(n - 1, from + static_cast<int>(std::ceil(reach / ds_)));
    int best = from;
    double best_d = 1e18;
    for (int i = from; i <= to; ++i) {
      const double d = std::hypot(samples_[i].x - c.x(), samples_[i].y - c.y());
      if (d < best_d) {
        best_d = d;
        best = i;
      }
    }
    node_s_.push_back(best * ds_);
  }

  // Stops: the body origin this far before the intersection centre puts the front of a car at
  // the stop line (world.cc paints it road_half_width + 3.4 m out).
  std::vector<RouteStop> stops = options_.stops;
  {
    Rng rng = Rng::Stream(seed_, 0x5709);
    for (size_t k = 1; k < nodes.size(); ++k) {
      if (rng.Bernoulli(options_.stop_share))
        stops.push_back({static_cast<int>(k), options_.stop_dwell_s * rng.Uniform(0.5, 1.5)});
    }
  }
  std::vector<std::pair<int, double>> stop_samples;  // sample index, dwell
  for (const RouteStop& st : stops) {
    if (st.node < 1 || st.node >= static_cast<int>(nodes.size()))
      Fail("stops: node " + std::to_string(st.node) + " is not one of nodes[1..]");
    const Vector2d& c = N[st.node];
    const Vector2d& d = dirs[st.node - 1];
    const double back = world.options().road_half_width + 3.4 + 2.3;
    const int i0 = static_cast<int>(node_s_[st.node - 1] / ds_);
    const int i1 = static_cast<int>(node_s_[st.node] / ds_);
    int at = -1;
    for (int i = std::max(i0, 1); i <= i1 && at < 0; ++i) {
      if ((Vector2d(samples_[i].x, samples_[i].y) - c).dot(d) >= -back) at = i;
    }
    if (at < 0) Fail("stops: no room to stop before nodes[" + std::to_string(st.node) + "]");
    stop_samples.push_back({at, std::max(0.0, st.dwell_s)});
  }
  std::sort(stop_samples.begin(), stop_samples.end());

  // Speed profile.
  const RouteOptions& o = options_;
  std::vector<double> v(n);
  for (int i = 0; i < n; ++i) {
    const double s = i * ds_;
    double target = o.cruise_speed + o.speed_variation * Noise1(s / o.speed_wavelength, seed_);
    target = std::clamp(target, o.speed_min, o.speed_max);
    const double kappa = std::abs(samples_[i].curvature);
    if (kappa > 1e-9) target = std::min(target, std::sqrt(o.lateral_accel / kappa));
    v[i] = std::max(target, o.speed_min);
  }
  const auto limit_accel = [&] {
    for (const auto& [i, dwell] : stop_samples) v[i] = 0.0;
    for (int i = 1; i < n; ++i)
      v[i] = std::min(v[i], std::sqrt(v[i - 1] * v[i - 1] + 2.0 * o.accel * ds_));
    for (int i = n - 2; i >= 0; --i)
      v[i] = std::min(v[i], std::sqrt(v[i + 1] * v[i + 1] + 2.0 * o.decel * ds_));
  };
  for (int pass = 0; pass < 2; ++pass) {
    limit_accel();
    // Moving average over ±4 m (makes the acceleration continuous).
    const int w = static_cast<int>(4.0 / ds_);
    std::vector<double> prefix(n + 1, 0.0);
    for (int i = 0; i < n; ++i) prefix[i + 1] = prefix[i] + v[i];
    std::vector<double> sm(n);
    for (int i = 0; i < n; ++i) {
      const int a = std::max(0, i - w), b = std::min(n - 1, i + w);
      sm[i] = (prefix[b + 1] - prefix[a]) / (b - a + 1);
    }
    v = sm;
  }
  // The smoothing lifts the stops off zero: brake and start again with the plain limits (speed
  // below speed_min only there).
  if (!stop_samples.empty()) limit_accel();
  for (int i = 0; i < n; ++i) {
    samples_[i].speed = stop_samples.empty() ? std::clamp(v[i], o.speed_min, o.speed_max)
                                             : std::min(v[i], o.speed_max);
  }
  t_.assign(n, 0.0);
  size_t next_stop = 0;
  for (int i = 1; i < n; ++i) {
    t_[i] = t_[i - 1] + 2.0 * ds_ / (samples_[i - 1].speed + samples_[i].speed);
    if (next_stop < stop_samples.size() && stop_samples[next_stop].first == i - 1) {
      if (depart_.empty()) depart_ = t_;
      depart_[i - 1] = t_[i - 1] + stop_samples[next_stop].second;
      stops_.push_back({(i - 1) * ds_, t_[i - 1], depart_[i - 1]});
      t_[i] += stop_samples[next_stop++].second;
    }
    if (!depart_.empty()) depart_[i] = t_[i];
  }
  for (int i = 0; i < n; ++i) {
    const int a = std::max(0, i - 1), b = std::min(n - 1, i + 1);
    const double dv = samples_[b].speed - samples_[a].speed;
    samples_[i].accel = samples_[i].speed * dv / ((b - a) * ds_);
  }
}

Route::Sample Route::At(double s) const {
  const int n = static_cast<int>(samples_.size());
  const double f = std::clamp(s / ds_, 0.0, static_cast<double>(n - 1));
  const int i = std::min(static_cast<int>(f), n - 2);
  const double a = f - i;
  const Sample& p = samples_[i];
  const Sample& q = samples_[i + 1];
  // Cubic Hermite on the position with the heading as tangent.
  const double h00 = 2 * a * a * a - 3 * a * a + 1, h10 = a * a * a - 2 * a * a + a;
  const double h01 = -2 * a * a * a + 3 * a * a, h11 = a * a * a - a * a;
  Sample r;
  r.x = h00 * p.x + h10 * ds_ * std::cos(p.heading) + h01 * q.x + h11 * ds_ * std::cos(q.heading);
  r.y = h00 * p.y + h10 * ds_ * std::sin(p.heading) + h01 * q.y + h11 * ds_ * std::sin(q.heading);
  r.heading = p.heading + a * (q.heading - p.heading);
  r.curvature = p.curvature + a * (q.curvature - p.curvature);
  r.speed = p.speed + a * (q.speed - p.speed);
  r.accel = p.accel + a * (q.accel - p.accel);
  return r;
}

double Route::DistanceAt(double t) const {
  if (t <= 0.0) return t * samples_.front().speed;
  if (t >= t_.back()) return length_ + (t - t_.back()) * samples_.back().speed;
  const auto it = std::upper_bound(t_.begin(), t_.end(), t);
  const int i = static_cast<int>(it - t_.begin()) - 1;
  // Constant acceleration within the cell: solve s from t exactly for linear speed in s would
  // need a root; linear interpolation of s(t) is accurate to well below a millimetre here.
  const double leave = DepartAt(i);
  if (t <= leave) return i * ds_;  // at rest at a stop
  const double a = (t - leave) / (t_[i + 1] - leave);
  return (i + a) * ds_;
}

double Route::TimeAt(double s) const {
  const int n = static_cast<int>(samples_.size());
  if (s <= 0.0) return s / samples_.front().speed;
  if (s >= (n - 1) * ds_) return t_.back() + (s - (n - 1) * ds_) / samples_.back().speed;
  const int i = static_cast<int>(s / ds_);
  const double leave = DepartAt(i);
  return leave + (s / ds_ - i) * (t_[i + 1] - leave);
}

Eigen::Vector3d Route::Planar(double s) const {
  const double end = (samples_.size() - 1) * ds_;
  if (s >= 0.0 && s <= end) {
    const Sample p = At(s);
    return {p.x, p.y, p.heading};
  }
  const Sample& e = s < 0.0 ? samples_.front() : samples_.back();
  const double extra = s < 0.0 ? s : s - end;
  return {e.x + extra * std::cos(e.heading), e.y + extra * std::sin(e.heading), e.heading};
}

double Route::Speed(double t) const {
  const double s = DistanceAt(t);
  if (s <= 0.0) return samples_.front().speed;
  if (s >= length_) return samples_.back().speed;
  return At(s).speed;
}

SE3 Route::BodyPose(double t) const {
  const double s = DistanceAt(t);
  Sample smp;
  if (s < 0.0 || s > (samples_.size() - 1) * ds_) {
    smp = s < 0.0 ? samples_.front() : samples_.back();
    const Eigen::Vector3d p = Planar(s);
    smp.x = p.x();
    smp.y = p.y();
    smp.curvature = 0.0;
    smp.accel = 0.0;
  } else {
    smp = At(s);
  }
  const RouteOptions& o = options_;
  const double z = o.bump_amplitude * Noise1(s / 2.3, seed_ + 1);
  const double a_lat = smp.speed * smp.speed * smp.curvature;
  const double pitch =
      -o.pitch_per_accel * smp.accel + 0.15 * o.bump_amplitude * Noise1(s / 1.7, seed_ + 2);
  const double roll =
      o.roll_per_accel * a_lat + 0.15 * o.bump_amplitude * Noise1(s / 1.9, seed_ + 3);
  const Mat3 R = Rz(smp.heading) * Ry(pitch) * Rx(roll);
  return SE3(R, Vec3(smp.x, smp.y, z));
}

Eigen::Vector3d Route::BodyVelocity(double t) const {
  const double h = 1e-3;
  return (BodyPose(t + h).translation() - BodyPose(t - h).translation()) / (2 * h);
}

std::vector<RouteLeg> Route::Legs(double t_end) const {
  const double s_end = std::min(DistanceAt(t_end), length_);
  std::vector<RouteLeg> out;
  for (size_t k = 0; k < legs_.size(); ++k) {
    const double s0 = leg_s_[k][0], s1 = std::min(leg_s_[k][1], s_end);
    if (s1 <= s0) continue;
    RouteLeg leg = legs_[k];
    const Sample a = At(s0), b = At(s1);
    const double a0 = leg.axis == 0 ? a.x : a.y, a1 = leg.axis == 0 ? b.x : b.y;
    leg.along_min = std::min(a0, a1);
    leg.along_max = std::max(a0, a1);
    out.push_back(leg);
  }
  return out;
}

double Route::DistanceToPath(const Eigen::Vector2d& p, double t_end) const {
  const double s_end = std::clamp(DistanceAt(t_end), 0.0, length_);
  double best = 1e18;
  const int step = std::max(1, static_cast<int>(0.25 / ds_));
  const int last = std::min(static_cast<int>(s_end / ds_), static_cast<int>(samples_.size()) - 1);
  for (int i = 0; i <= last; i += step) {
    best = std::min(best, std::hypot(samples_[i].x - p.x(), samples_[i].y - p.y()));
  }
  return best;
}

}  // namespace dspslam::sim
