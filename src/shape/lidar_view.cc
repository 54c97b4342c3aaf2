#include "shape/lidar_view.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>

#include "core/timing.h"

namespace dspslam::shape {

using geometry::Mat3;
using geometry::SE3;

bool PinholeCamera::Project(const Vec3& p, Eigen::Vector2d* uv) const {
  if (!(p.z() > 0.0)) return false;
  const double u = fx * p.x() / p.z() + cx;
  const double v = fy * p.y() / p.z() + cy;
  if (!(u >= 0.0 && v >= 0.0 && u < width && v < height)) return false;
  *uv = Eigen::Vector2d(u, v);
  return true;
}

void PinholeCamera::Check() const {
  if (!(fx > 0.0 && fy > 0.0)) throw std::invalid_argument("PinholeCamera: fx, fy must be > 0");
  if (width <= 0 || height <= 0) throw std::invalid_argument("PinholeCamera: size must be > 0");
}

Mat3 LidarToCameraRotation() {
  Mat3 R;
  R << 0, -1, 0,  //
      0, 0, -1,   //
      1, 0, 0;
  return R;
}

void LidarViewOptions::Check() const {
  auto fail = [](const std::string& field, const std::string& what) {
    throw std::invalid_argument("LidarViewOptions." + field + ": " + what);
  };
  if (beams < 1) fail("beams", "must be >= 1");
  if (!(elevation_max_deg >= elevation_min_deg)) fail("elevation_max_deg", "must be >= min");
  if (!(azimuth_step_deg > 0.0)) fail("azimuth_step_deg", "must be > 0");
  if (!(max_range_m > 0.0)) fail("max_range_m", "must be > 0");
  if (!(range_noise_m >= 0.0)) fail("range_noise_m", "must be >= 0");
  camera.Check();
  if (mask_stride < 1) fail("mask_stride", "must be >= 1");
  if (max_points < 0) fail("max_points", "must be >= 0");
  if (foreground_rays < 0) fail("foreground_rays", "must be >= 0");
  if (background_rays < 0) fail("background_rays", "must be >= 0");
  if (!(box_margin >= 0.0)) fail("box_margin", "must be >= 0");
  if (!(hit_epsilon_m > 0.0)) fail("hit_epsilon_m", "must be > 0");
  if (max_steps < 1) fail("max_steps", "must be >= 1");
}

double SphereTrace(const PointDistance& distance, const Eigen::AlignedBox3d& bounds,
                   const Vec3& origin, const Vec3& direction, double max_t, double epsilon,
                   int max_steps) {
  // Slab test against the bounds.
  double t0 = 0.0, t1 = max_t;
  for (int a = 0; a < 3; ++a) {
    const double d = direction(a);
    if (std::abs(d) < 1e-15) {
      if (origin(a) < bounds.min()(a) || origin(a) > bounds.max()(a)) return -1.0;
      continue;
    }
    double ta = (bounds.min()(a) - origin(a)) / d;
    double tb = (bounds.max()(a) - origin(a)) / d;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return -1.0;
  }
  double t = t0;
  for (int step = 0; step < max_steps && t <= t1; ++step) {
    const double f = distance(origin + t * direction);
    if (f < epsilon) return t;
    t += f;
  }
  return -1.0;
}

namespace {

// Standard normal from two uniform draws (Box-Muller), identical on every platform.
double Gaussian(std::mt19937_64* rng) {
  const double u1 = std::max(UnitUniform((*rng)()), 1e-300);
  const double u2 = UnitUniform((*rng)());
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

// Evenly spaced subset of [0, n) of size m (all when m == 0 or m ≥ n).
std::vector<int> EvenSubset(int n, int m) {
  std::vector<int> idx;
  if (m == 0 || m >= n) {
    for (int i = 0; i < n; ++i) idx.push_back(i);
    return idx;
  }
  for (int i = 0; i < m; ++i) {
    idx.push_back(static_cast<int>((static_cast<long>(i) * n) / m));
  }
  return idx;
}

}  // namespace

SimulatedView SimulateView(const PointDistance& distance, const Eigen::AlignedBox3d& bounds_in,
                           const SE3& T_cam_obj, const LidarViewOptions& options) {
  options.Check();
  const core::Timer timer;
  const double kPi = std::numbers::pi;
  const Eigen::AlignedBox3d bounds(bounds_in.min() - Vec3::Constant(0.02),
                                   bounds_in.max() + Vec3::Constant(0.02));
  const SE3 T_obj_cam = T_cam_obj.Inverse();
  const Vec3 center_obj = bounds.center();
  const double radius = 0.5 * bounds.diagonal().norm();
  std::mt19937_64 rng(options.seed);
  SimulatedView view;

  // LiDAR returns.
  {
    const SE3 T_obj_lidar = T_obj_cam * options.T_cam_lidar;
    const Vec3 origin = T_obj_lidar.translation();
    const Vec3 c = T_obj_lidar.Inverse() * center_obj;  // centre in the LiDAR frame
    const double dist = c.norm();
    double az_lo = -kPi, az_hi = kPi, el_lo = -kPi / 2, el_hi = kPi / 2;
    if (dist > radius) {
      const double alpha = std::asin(radius / dist);
      const double az_c = std::atan2(c.y(), c.x());
      const double el_c = std::asin(c.z() / dist);
      el_lo = el_c - alpha;
      el_hi = el_c + alpha;
      const double cos_el = std::cos(std::min(kPi / 2, std::abs(el_c) + alpha));
      const double alpha_az = cos_el > 1e-2 ? std::min(kPi, alpha / cos_el) : kPi;
      az_lo = az_c - alpha_az;
      az_hi = az_c + alpha_az;
    }
    const double step = options.azimuth_step_deg * kPi / 180.0;
    const long k_lo = static_cast<long>(std::ceil(az_lo / step));
    const long k_hi = static_cast<long>(std::floor(az_hi / step));
    for (int b = 0; b < options.beams; ++b) {
      const double el_deg = options.beams == 1
                                ? options.elevation_min_deg
                                : options.elevation_min_deg +
                                      (options.elevation_max_deg - options.elevation_min_deg) * b /
                                          (options.beams - 1);
      const double el = el_deg * kPi / 180.0;
      if (el < el_lo || el > el_hi) continue;
      for (long k = k_lo; k <= k_hi; ++k) {
        const double az = k * step;
        const Vec3 dir_l(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
        const Vec3 dir_o = T_obj_lidar.rotation() * dir_l;
        const double t = SphereTrace(distance, bounds, origin, dir_o, options.max_range_m,
                                     options.hit_epsilon_m, options.max_steps);
        if (t < 0.0) continue;
        double r = t;
        if (options.range_noise_m > 0.0) r += options.range_noise_m * Gaussian(&rng);
        if (r <= 0.0) continue;
        view.lidar_points_cam.push_back(options.T_cam_lidar * (r * dir_l));
      }
    }
  }

  // Instance mask by casting camera rays over the projection of the bounds.
  const PinholeCamera& cam = options.camera;
  view.width = cam.width;
  view.height = cam.height;
  view.mask.assign(static_cast<std::size_t>(cam.width) * cam.height, 0);
  {
    int u0 = 0, v0 = 0, u1 = cam.width - 1, v1 = cam.height - 1;
    bool all_in_front = true;
    double umin = 1e300, umax = -1e300, vmin = 1e300, vmax = -1e300;
    for (int corner = 0; corner < 8; ++corner) {
      const Vec3 p =
          T_cam_obj * bounds.corner(static_cast<Eigen::AlignedBox3d::CornerType>(corner));
      if (p.z() <= 1e-6) {
        all_in_front = false;
        break;
      }
      const double u = cam.fx * p.x() / p.z() + cam.cx, v = cam.fy * p.y() / p.z() + cam.cy;
      umin = std::min(umin, u);
      umax = std::max(umax, u);
      vmin = std::min(vmin, v);
      vmax = std::max(vmax, v);
    }
    if (all_in_front) {
      u0 = static_cast<int>(std::clamp(std::floor(umin), 0.0, cam.width - 1.0));
      u1 = static_cast<int>(std::clamp(std::floor(umax), 0.0, cam.width - 1.0));
      v0 = static_cast<int>(std::clamp(std::floor(vmin), 0.0, cam.height - 1.0));
      v1 = static_cast<int>(std::clamp(std::floor(vmax), 0.0, cam.height - 1.0));
      if (umax < 0 || vmax < 0 || umin >= cam.width || vmin >= cam.height) u1 = u0 - 1;
    }
    const Vec3 origin = T_obj_cam.translation();
    const int st = options.mask_stride;
    const double max_t = options.max_range_m * 2.0;
    for (int v = v0; v <= v1; v += st) {
      for (int u = u0; u <= u1; u += st) {
        const double uc = std::min(u + 0.5 * st, static_cast<double>(cam.width));
        const double vc = std::min(v + 0.5 * st, static_cast<double>(cam.height));
        const Vec3 dir = (T_obj_cam.rotation() * cam.Unproject(uc, vc)).normalized();
        if (SphereTrace(distance, bounds, origin, dir, max_t, options.hit_epsilon_m,
                        options.max_steps) < 0.0) {
          continue;
        }
        for (int dv = 0; dv < st && v + dv <= v1; ++dv) {
          for (int du = 0; du < st && u + du <= u1; ++du) {
            view.mask[static_cast<std::size_t>(v + dv) * cam.width + (u + du)] = 1;
            view.mask_box.extend(Eigen::Vector2i(u + du, v + dv));
            ++view.mask_pixels;
          }
        }
      }
    }
  }
  auto in_mask = [&](const Eigen::Vector2d& uv) {
    const int u = static_cast<int>(uv.x()), v = static_cast<int>(uv.y());
    return view.mask[static_cast<std::size_t>(v) * cam.width + u] != 0;
  };

  // Observation: surface points and foreground rays through them.
  std::vector<int> kept;
  for (int i = 0; i < static_cast<int>(view.lidar_points_cam.size()); ++i) {
    const Vec3& p = view.lidar_points_cam[static_cast<std::size_t>(i)];
    Eigen::Vector2d uv;
    const bool visible = cam.Project(p, &uv) && in_mask(uv);
    if (visible || !options.points_in_mask_only) kept.push_back(i);
  }
  for (int j : EvenSubset(static_cast<int>(kept.size()), options.max_points)) {
    view.observation.points.push_back(view.lidar_points_cam[static_cast<std::size_t>(kept[j])]);
  }
  std::vector<int> visible;
  for (int i : kept) {
    Eigen::Vector2d uv;
    const Vec3& p = view.lidar_points_cam[static_cast<std::size_t>(i)];
    if (cam.Project(p, &uv) && in_mask(uv)) visible.push_back(i);
  }
  for (int j : EvenSubset(static_cast<int>(visible.size()), options.foreground_rays)) {
    const Vec3& p = view.lidar_points_cam[static_cast<std::size_t>(visible[j])];
    DepthRay ray;
    ray.direction = p / p.z();
    ray.depth = p.z();
    view.observation.rays.push_back(ray);
  }

  // Background rays: random pixels of the grown 2D box outside the mask.
  if (view.mask_pixels > 0 && options.background_rays > 0) {
    const Eigen::Vector2d size =
        (view.mask_box.max() - view.mask_box.min()).cast<double>() + Eigen::Vector2d::Ones();
    const Eigen::Vector2d lo =
        (view.mask_box.min().cast<double>() - options.box_margin * size).cwiseMax(0.0);
    const Eigen::Vector2d hi =
        (view.mask_box.max().cast<double>() + Eigen::Vector2d::Ones() + options.box_margin * size)
            .cwiseMin(Eigen::Vector2d(cam.width, cam.height));
    int found = 0;
    for (int attempt = 0; attempt < 50 * options.background_rays && found < options.background_rays;
         ++attempt) {
      const double u = lo.x() + (hi.x() - lo.x()) * UnitUniform(rng());
      const double v = lo.y() + (hi.y() - lo.y()) * UnitUniform(rng());
      const int iu = std::min(static_cast<int>(u), cam.width - 1);
      const int iv = std::min(static_cast<int>(v), cam.height - 1);
      if (view.mask[static_cast<std::size_t>(iv) * cam.width + iu]) continue;
      DepthRay ray;
      ray.direction = cam.Unproject(iu + 0.5, iv + 0.5);
      // With a mask stride > 1 the pixel's own ray may still touch the object.
      if (options.mask_stride > 1 &&
          SphereTrace(distance, bounds, T_obj_cam.translation(),
                      (T_obj_cam.rotation() * ray.direction).normalized(),
                      2.0 * options.max_range_m, options.hit_epsilon_m, options.max_steps) >= 0.0) {
        continue;
      }
      ray.background = true;
      view.observation.rays.push_back(ray);
      ++found;
    }
  }
  view.time_ms = timer.ElapsedMs();
  return view;
}

SimulatedView SimulateView(const ParametricShape& shape, const SE3& T_cam_obj,
                           const LidarViewOptions& options) {
  return SimulateView([&shape](const Vec3& p) { return shape.Sdf(p); }, shape.Box(), T_cam_obj,
                      options);
}

}  // namespace dspslam::shape
