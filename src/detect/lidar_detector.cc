#include "detect/lidar_detector.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

#include <spdlog/spdlog.h>
#include <opencv2/core.hpp>

namespace dspslam::detect {
namespace {

using geometry::Vec2;
using geometry::Vec3;
using Clock = std::chrono::steady_clock;

constexpr double kPi = std::numbers::pi;

double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// A dense bird's-eye grid over [−extent, extent]²: the scans are bounded by max_range, so a flat
/// array (a few MB at most) beats hashing the occupied cells.
struct Grid {
  double extent = 0, cell = 1;
  int n = 0;
  Grid(double extent_m, double cell_m)
      : extent(extent_m), cell(cell_m), n(static_cast<int>(std::ceil(2 * extent_m / cell_m))) {}
  int Index(double x, double y) const {
    const int ix = static_cast<int>(std::floor((x + extent) / cell));
    const int iy = static_cast<int>(std::floor((y + extent) / cell));
    if (ix < 0 || iy < 0 || ix >= n || iy >= n) return -1;
    return iy * n + ix;
  }
  size_t size() const { return static_cast<size_t>(n) * n; }
};

/// Into (−π/2, π/2]: a box's heading is only known up to a half turn (front and back look the
/// same to a LiDAR).
double HalfTurn(double a) {
  a = std::remainder(a, kPi);
  return a <= -kPi / 2 ? a + kPi : a;
}

double Gauss(double excess, double sigma) { return std::exp(-0.5 * std::pow(excess / sigma, 2)); }

struct Rect {
  double theta = 0;                           ///< direction of axis 1; axis 2 is theta + 90°
  double lo1 = 0, hi1 = 0, lo2 = 0, hi2 = 0;  ///< extents along the axes (projected coordinates)
};

/// Step 3: the heading in [0°, 90°) whose aligned rectangle maximises the closeness criterion.
Rect FitLShape(const std::vector<Vec2>& pts, double step_rad, double d0) {
  const int steps = std::max(1, static_cast<int>(std::round(0.5 * kPi / step_rad)));
  std::vector<double> c1(pts.size()), c2(pts.size());
  auto project = [&](double theta, Rect* r) {
    const double c = std::cos(theta), s = std::sin(theta);
    r->theta = theta;
    r->lo1 = r->lo2 = 1e18;
    r->hi1 = r->hi2 = -1e18;
    for (size_t i = 0; i < pts.size(); ++i) {
      c1[i] = c * pts[i].x() + s * pts[i].y();
      c2[i] = -s * pts[i].x() + c * pts[i].y();
      r->lo1 = std::min(r->lo1, c1[i]);
      r->hi1 = std::max(r->hi1, c1[i]);
      r->lo2 = std::min(r->lo2, c2[i]);
      r->hi2 = std::max(r->hi2, c2[i]);
    }
  };
  Rect best;
  double best_score = -1;
  for (int k = 0; k < steps; ++k) {
    Rect r;
    project(k * 0.5 * kPi / steps, &r);
    // Each axis keeps the edge its points lie closer to (the face the sensor saw).
    double sl1 = 0, sh1 = 0, sl2 = 0, sh2 = 0;
    for (size_t i = 0; i < pts.size(); ++i) {
      sl1 += std::pow(c1[i] - r.lo1, 2);
      sh1 += std::pow(r.hi1 - c1[i], 2);
      sl2 += std::pow(c2[i] - r.lo2, 2);
      sh2 += std::pow(r.hi2 - c2[i], 2);
    }
    double score = 0;
    for (size_t i = 0; i < pts.size(); ++i) {
      const double d1 = sl1 <= sh1 ? c1[i] - r.lo1 : r.hi1 - c1[i];
      const double d2 = sl2 <= sh2 ? c2[i] - r.lo2 : r.hi2 - c2[i];
      score += 1.0 / std::max(std::min(d1, d2), d0);
    }
    if (score > best_score) {
      best_score = score;
      best = r;
    }
  }
  project(best.theta, &best);
  return best;
}

/// Moves the far edge of [lo, hi] so the extent becomes `target`: the sensor (at projected
/// coordinate 0) saw the near side, so the box grows away from it; symmetric when the sensor
/// lies between the edges.
void Extend(double* lo, double* hi, double target) {
  if (*hi - *lo >= target) return;
  if (*lo >= 0) {
    *hi = *lo + target;
  } else if (*hi <= 0) {
    *lo = *hi - target;
  } else {
    const double mid = 0.5 * (*lo + *hi);
    *lo = mid - 0.5 * target;
    *hi = mid + 0.5 * target;
  }
}

/// Returns per square degree over the part of the field of view the scan covers: the occupied
/// 1° azimuth bins times the elevation span (0.1 % and 99.9 % quantiles, robust to stray
/// points). Rays without a return (sky, beyond max_range) lower it, which only errs towards the
/// sparser sensor. An even sample of every 8th point: the angles cost more than the rest.
double PointDensity(const std::vector<Vec3>& pts) {
  constexpr size_t kStride = 8;
  if (pts.size() < 100 * kStride) return 0;
  std::vector<double> el;
  el.reserve(pts.size() / kStride + 1);
  std::vector<uint8_t> az_bins(360, 0);
  for (size_t i = 0; i < pts.size(); i += kStride) {
    el.push_back(std::atan2(pts[i].z(), pts[i].head<2>().norm()) * 180.0 / kPi);
    const int b = static_cast<int>(std::floor(std::atan2(pts[i].y(), pts[i].x()) * 180.0 / kPi));
    az_bins[((b % 360) + 360) % 360] = 1;
  }
  const size_t lo = el.size() / 1000, hi = el.size() - 1 - el.size() / 1000;
  std::nth_element(el.begin(), el.begin() + lo, el.end());
  const double el_lo = el[lo];
  std::nth_element(el.begin(), el.begin() + hi, el.end());
  const double el_span = el[hi] - el_lo;
  int az_span = 0;
  for (uint8_t b : az_bins) az_span += b;
  if (el_span <= 0 || az_span == 0) return 0;
  return static_cast<double>(el.size() * kStride) / (el_span * az_span);
}

}  // namespace

std::vector<ClassSizePrior> DefaultClassSizePriors() {
  // docs/shape_families.md: car 3.8–5.2 × 1.6–2.0 × 1.35–1.9, bus 9–13 × 2.4–2.6 × 2.9–3.4,
  // motorcycle 1.8–2.3 × 0.6–0.9 × 1.0–1.3, pedestrian 1.5–1.95 high, 0.36–0.5 across the
  // shoulders (arms add a little), 0.2–1.0 fore-aft depending on the stride.
  return {
      {"car", {3.6, 1.5, 1.3}, {5.4, 2.1, 2.0}, {4.5, 1.8, 1.55}},
      {"bus", {8.5, 2.3, 2.8}, {13.5, 2.7, 3.5}, {11.0, 2.5, 3.1}},
      {"motorcycle", {1.7, 0.55, 0.95}, {2.4, 1.0, 1.35}, {2.05, 0.75, 1.15}, true},
      // Typical length and width: walking strides and hanging arms (the simulator's walkers
      // measure 0.8 × 0.45 m), wider than the torso a LiDAR mostly sees.
      {"pedestrian", {0.2, 0.3, 1.45}, {1.1, 0.75, 2.0}, {0.7, 0.5, 1.72}, true},
      // Trucks as "bus": rigid box trucks from 5 m (a 7.5 t truck) to semi-trailers and road
      // trains (EU limits: 18.75 m long, 2.55 m wide plus mirrors, 4 m high).
      {"bus", {5.0, 2.1, 2.4}, {18.75, 2.7, 4.1}, {8.0, 2.5, 3.4}},
  };
}

std::string_view ToString(TrafficSide side) {
  switch (side) {
    case TrafficSide::kRight:
      return "right";
    case TrafficSide::kLeft:
      return "left";
    case TrafficSide::kNone:
      return "none";
  }
  return "?";
}

std::optional<TrafficSide> ParseTrafficSide(std::string_view name) {
  for (TrafficSide s : {TrafficSide::kRight, TrafficSide::kLeft, TrafficSide::kNone}) {
    if (name == ToString(s)) return s;
  }
  return std::nullopt;
}

void LidarDetectorOptions::Check() const {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("LidarDetectorOptions: " + what);
  };
  require(min_range >= 0 && min_range < max_range, "need 0 <= min_range < max_range");
  require(max_range <= 500, "max_range must be at most 500 m (the grid is dense)");
  require(ground_seed_cell > 0, "ground_seed_cell must be > 0");
  require(ransac_iterations >= 1, "ransac_iterations must be >= 1");
  require(ransac_threshold > 0, "ransac_threshold must be > 0");
  require(oncoming_offset_m >= 0, "oncoming_offset_m must be >= 0");
  require(max_ground_slope_deg > 0 && max_ground_slope_deg < 90,
          "max_ground_slope_deg must be in (0, 90)");
  require(ground_threshold > 0, "ground_threshold must be > 0");
  require(ground_height_cell > 0, "ground_height_cell must be > 0");
  require(cluster_cell >= 0.02 && 2 * max_range / cluster_cell <= 20000,
          "cluster_cell must be >= 0.02 m and give at most 20000 cells across");
  require(cluster_max_height > ground_threshold, "cluster_max_height must be > ground_threshold");
  require(max_height >= cluster_max_height, "max_height must be >= cluster_max_height");
  require(max_vertical_gap >= 0, "max_vertical_gap must be >= 0");
  require(structure_check_band >= 0, "structure_check_band must be >= 0");
  require(min_footprint >= 0, "min_footprint must be >= 0");
  require(fov_range_bin > 0, "fov_range_bin must be > 0");
  require(fov_touch > 0, "fov_touch must be > 0");
  require(fov_min_touching_bins >= 2, "fov_min_touching_bins must be >= 2");
  require(fov_margin >= 0, "fov_margin must be >= 0");
  require(min_points >= 1, "min_points must be >= 1");
  require(max_cluster_extent > 0, "max_cluster_extent must be > 0");
  require(lshape_angle_step_deg > 0 && lshape_angle_step_deg <= 45,
          "lshape_angle_step_deg must be in (0, 45]");
  require(lshape_min_distance > 0, "lshape_min_distance must be > 0");
  require(!classes.empty(), "classes must not be empty");
  for (const ClassSizePrior& c : classes) {
    require(!c.cls.empty(), "classes: a class without a name");
    require((c.min_lwh.array() > 0).all() && (c.min_lwh.array() <= c.typical_lwh.array()).all() &&
                (c.typical_lwh.array() <= c.max_lwh.array()).all(),
            "classes." + c.cls + ": need 0 < min_lwh <= typical_lwh <= max_lwh");
  }
  require(vertical_resolution_deg >= 0 && vertical_resolution_deg < 30,
          "vertical_resolution_deg must be in [0, 30)");
  require(too_long_sigma > 0 && too_short_sigma > 0 && height_sigma > 0,
          "too_long_sigma, too_short_sigma and height_sigma must be > 0");
  require(cluster_gap > 0 && cluster_gap_per_m >= 0,
          "cluster_gap must be > 0 and cluster_gap_per_m >= 0");
  require(min_face_extent >= 0, "min_face_extent must be >= 0");
  require(too_short_sigma_seen > 0, "too_short_sigma_seen must be > 0");
  require(occlusion_bin_deg > 0 && occlusion_bin_deg <= 10, "occlusion_bin_deg must be in (0, 10]");
  require(points_for_full_score > 0, "points_for_full_score must be > 0");
  require(reference_point_density > 0, "reference_point_density must be > 0");
  require(min_visible_fraction >= 0, "min_visible_fraction must be >= 0");
  require(min_score >= 0 && min_score <= 1, "min_score must be in [0, 1]");
  require(mask_vote_weight >= 0 && mask_vote_weight <= 1, "mask_vote_weight must be in [0, 1]");
  require(mask_vote_min_points >= 1, "mask_vote_min_points must be >= 1");
}

PointMaskClass MakePointMaskClass(std::shared_ptr<const camera::CameraModel> camera,
                                  const geometry::SE3& T_cam_lidar,
                                  const std::vector<Detection2D>& detections) {
  if (!camera) throw std::invalid_argument("MakePointMaskClass: no camera");
  auto label = std::make_shared<cv::Mat>(camera->height(), camera->width(), CV_16U, cv::Scalar(0));
  auto classes = std::make_shared<std::vector<std::string>>();
  std::vector<size_t> order(detections.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  // Painted in rising score order, so the most confident instance owns overlapping pixels.
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return detections[a].score < detections[b].score; });
  const cv::Rect image(0, 0, camera->width(), camera->height());
  for (size_t i : order) {
    const Detection2D& d = detections[i];
    if (classes->size() >= 65535) break;
    classes->push_back(d.cls);
    const cv::Scalar id(static_cast<double>(classes->size()));
    if (!d.mask.empty() && d.mask.size() == label->size()) {
      label->setTo(id, d.mask);
    } else {
      const cv::Rect r(static_cast<int>(std::ceil(d.box.x)), static_cast<int>(std::ceil(d.box.y)),
                       static_cast<int>(std::floor(d.box.width)),
                       static_cast<int>(std::floor(d.box.height)));
      (*label)(r & image).setTo(id);
    }
  }
  return [camera, T_cam_lidar, label,
          classes](const Vec3& p_lidar) -> std::optional<std::string_view> {
    const std::optional<Vec2> uv = camera->Project(T_cam_lidar * p_lidar);
    if (!uv || !camera->InImage(*uv)) return std::nullopt;
    const uint16_t l = label->at<uint16_t>(static_cast<int>(std::lround(uv->y())),
                                           static_cast<int>(std::lround(uv->x())));
    if (l == 0) return std::string_view();
    return std::string_view((*classes)[l - 1]);
  };
}

LidarDetector::LidarDetector(LidarDetectorOptions options) : options_(std::move(options)) {
  options_.Check();
}

std::optional<GroundPlane> LidarDetector::FitGround(const std::vector<Vec3>& points) const {
  const LidarDetectorOptions& o = options_;
  // Seeds: the lowest point of every column. Walls, cars and poles rise from the ground, so a
  // column's lowest return is the ground wherever the ground is seen at all.
  const Grid grid(o.max_range, o.ground_seed_cell);
  std::vector<int> lowest(grid.size(), -1);
  for (size_t i = 0; i < points.size(); ++i) {
    const int c = grid.Index(points[i].x(), points[i].y());
    if (c < 0) continue;
    if (lowest[c] < 0 || points[i].z() < points[lowest[c]].z()) lowest[c] = static_cast<int>(i);
  }
  std::vector<Vec3> seeds;
  for (int i : lowest)
    if (i >= 0) seeds.push_back(points[i]);
  if (seeds.size() < 3) return std::nullopt;

  std::mt19937_64 rng(o.seed);
  std::uniform_int_distribution<size_t> pick(0, seeds.size() - 1);
  const double min_nz = std::cos(o.max_ground_slope_deg * kPi / 180.0);
  int best_count = 0;
  Vec3 best_n = Vec3::UnitZ();
  double best_d = 0;
  for (int it = 0; it < o.ransac_iterations; ++it) {
    const Vec3& p0 = seeds[pick(rng)];
    const Vec3& p1 = seeds[pick(rng)];
    const Vec3& p2 = seeds[pick(rng)];
    Vec3 n = (p1 - p0).cross(p2 - p0);
    if (n.norm() < 1e-6) continue;
    n.normalize();
    if (n.z() < 0) n = -n;
    if (n.z() < min_nz) continue;
    const double d = -n.dot(p0);
    int count = 0;
    for (const Vec3& s : seeds) count += std::abs(n.dot(s) + d) < o.ransac_threshold;
    // Ties go to the lower plane: a plane through car bottoms or sidewalks lies above the road.
    if (count > best_count || (count == best_count && count > 0 && d > best_d)) {
      best_count = count;
      best_n = n;
      best_d = d;
    }
  }
  if (best_count < 3) return std::nullopt;
  // Least squares z = a x + b y + c on the inlier seeds.
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Vec3 rhs = Vec3::Zero();
  int inliers = 0;
  for (const Vec3& s : seeds) {
    if (std::abs(best_n.dot(s) + best_d) >= o.ransac_threshold) continue;
    const Vec3 row(s.x(), s.y(), 1.0);
    A += row * row.transpose();
    rhs += row * s.z();
    ++inliers;
  }
  GroundPlane plane;
  const Vec3 abc = A.ldlt().solve(rhs);
  if (inliers >= 3 && abc.allFinite()) {
    plane.a = abc(0);
    plane.b = abc(1);
    plane.c = abc(2);
  } else {  // collinear inliers: keep the RANSAC plane
    plane.a = -best_n.x() / best_n.z();
    plane.b = -best_n.y() / best_n.z();
    plane.c = -best_d / best_n.z();
  }
  plane.inlier_seeds = inliers;
  return plane;
}

std::optional<FovCeiling> LidarDetector::FitCeiling(const std::vector<Vec3>& points) const {
  const LidarDetectorOptions& o = options_;
  // The highest point of every range bin. Where the top beam hits something the bin's highest
  // point lies on the top of the field of view; elsewhere below it. So the top is the upper
  // envelope line that the most bins touch.
  const int n_bins = static_cast<int>(std::ceil(o.max_range / o.fov_range_bin));
  std::vector<double> top(n_bins, -1e18);
  for (const Vec3& p : points) {
    const int b = static_cast<int>(p.head<2>().norm() / o.fov_range_bin);
    if (b >= 0 && b < n_bins) top[b] = std::max(top[b], p.z());
  }
  std::vector<std::pair<double, double>> bins;  // (range of the highest point's bin, its z)
  for (int b = 0; b < n_bins; ++b) {
    if (top[b] > -1e17) bins.emplace_back((b + 0.5) * o.fov_range_bin, top[b]);
  }
  if (static_cast<int>(bins.size()) < o.fov_min_touching_bins) return std::nullopt;
  FovCeiling best;
  // Slopes of −30° … +30° in 0.05° steps: beyond, a sensor's top beam sees no objects anyway.
  for (int k = -600; k <= 600; ++k) {
    const double slope = std::tan(k * 0.05 * kPi / 180.0);
    double z0 = -1e18;
    for (const auto& [r, z] : bins) z0 = std::max(z0, z - slope * r);
    int touching = 0;
    for (const auto& [r, z] : bins) touching += z0 + slope * r - z < o.fov_touch;
    if (touching > best.touching_bins) best = {z0, slope, touching};
  }
  if (best.touching_bins < o.fov_min_touching_bins) return std::nullopt;
  return best;
}

std::vector<Detection3D> LidarDetector::Detect(const lidar::LidarScan& scan,
                                               const PointMaskClass& mask_class,
                                               LidarDetectorStats* stats) const {
  std::vector<Vec3> points;
  points.reserve(scan.points.size());
  for (const lidar::LidarPoint& p : scan.points) points.emplace_back(p.x, p.y, p.z);
  return Detect(points, mask_class, stats);
}

std::vector<Detection3D> LidarDetector::Detect(const std::vector<Vec3>& input,
                                               const PointMaskClass& mask_class,
                                               LidarDetectorStats* stats) const {
  const LidarDetectorOptions& o = options_;
  LidarDetectorStats local;
  LidarDetectorStats& st = stats ? *stats : local;
  st = LidarDetectorStats();
  st.input_points = static_cast<int>(input.size());
  auto t0 = Clock::now();

  std::vector<Vec3> pts;
  pts.reserve(input.size());
  const double r2_min = o.min_range * o.min_range, r2_max = o.max_range * o.max_range;
  for (const Vec3& p : input) {
    const double r2 = p.head<2>().squaredNorm();
    if (p.allFinite() && r2 >= r2_min && r2 < r2_max) pts.push_back(p);
  }

  // ---- 1. ground
  st.plane = FitGround(pts);
  if (!st.plane) {
    st.ground_ms = MsSince(t0);
    return {};
  }
  const GroundPlane& plane = *st.plane;
  std::vector<float> height(pts.size());
  const Grid ground_grid(o.max_range, o.ground_height_cell);
  std::vector<float> ground_min(ground_grid.size(), 1e9f);
  for (size_t i = 0; i < pts.size(); ++i) {
    height[i] = static_cast<float>(plane.HeightAbove(pts[i]));
    if (height[i] < o.ground_threshold) {
      ++st.ground_points;
      if (height[i] > -o.ground_threshold) {
        const int c = ground_grid.Index(pts[i].x(), pts[i].y());
        ground_min[c] = std::min(ground_min[c], height[i]);
      }
    }
  }
  // Local ground height (relative to the plane) near xy: the lower quartile of the 3 × 3 cells'
  // lowest ground returns. Lowest, because the band below ground_threshold also holds the
  // bottoms of objects; over 9 cells, because the cells under an object see little ground; the
  // lower quartile, because those that do are biased up by the object's bottom.
  auto local_ground = [&](const Vec2& xy) {
    const int c = ground_grid.Index(xy.x(), xy.y());
    if (c < 0) return 0.0;
    const int cx = c % ground_grid.n, cy = c / ground_grid.n;
    double v[9];
    int k = 0;
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const int x = cx + dx, y = cy + dy;
        if (x < 0 || y < 0 || x >= ground_grid.n || y >= ground_grid.n) continue;
        const int j = y * ground_grid.n + x;
        if (ground_min[j] < 1e8f) v[k++] = ground_min[j];
      }
    }
    if (k == 0) return 0.0;
    std::nth_element(v, v + k / 4, v + k);
    return v[k / 4];
  };
  st.ceiling = FitCeiling(pts);
  st.point_density = PointDensity(pts);
  st.ground_ms = MsSince(t0);

  // ---- 2. clustering on a bird's-eye grid
  t0 = Clock::now();
  const Grid grid(o.max_range, o.cluster_cell);
  std::vector<int> start(grid.size() + 1, 0);
  std::vector<uint8_t> active(grid.size(), 0);  // holds a point below cluster_max_height
  std::vector<int> cell_of(pts.size(), -1);
  std::vector<int> occupied;
  // Nearest non-ground return per azimuth bin, for the occlusion test of step 4.
  const double bin_rad = o.occlusion_bin_deg * kPi / 180.0;
  const int n_bins = static_cast<int>(std::ceil(2 * kPi / bin_rad));
  auto bin_of = [&](double azimuth) {
    const int b = static_cast<int>(std::floor((azimuth + kPi) / bin_rad));
    return ((b % n_bins) + n_bins) % n_bins;
  };
  std::vector<float> nearest(n_bins, 1e9f);
  const double max_kept = o.max_height + o.structure_check_band;
  for (size_t i = 0; i < pts.size(); ++i) {
    if (height[i] < o.ground_threshold || height[i] > max_kept) continue;
    if (height[i] <= o.max_height) {
      float& r = nearest[bin_of(std::atan2(pts[i].y(), pts[i].x()))];
      r = std::min(r, static_cast<float>(pts[i].head<2>().norm()));
    }
    const int c = grid.Index(pts[i].x(), pts[i].y());
    cell_of[i] = c;
    ++start[c + 1];
    if (height[i] <= o.cluster_max_height && !active[c]) {
      active[c] = 1;
      occupied.push_back(c);
    }
  }
  for (size_t c = 0; c < grid.size(); ++c) start[c + 1] += start[c];
  std::vector<int> order(start.back());
  {
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (size_t i = 0; i < pts.size(); ++i) {
      if (cell_of[i] >= 0) order[fill[cell_of[i]]++] = static_cast<int>(i);
    }
  }
  std::vector<int> label(grid.size(), -1);
  std::vector<int> cluster_cells, cluster_start{0};
  std::vector<int> stack;
  for (int seed : occupied) {
    if (label[seed] >= 0) continue;
    const int id = static_cast<int>(cluster_start.size()) - 1;
    label[seed] = id;
    stack.push_back(seed);
    while (!stack.empty()) {
      const int c = stack.back();
      stack.pop_back();
      cluster_cells.push_back(c);
      const int cx = c % grid.n, cy = c / grid.n;
      const double range =
          std::hypot((cx + 0.5) * grid.cell - grid.extent, (cy + 0.5) * grid.cell - grid.extent);
      const int rad =
          std::max(1, static_cast<int>((o.cluster_gap + o.cluster_gap_per_m * range) / grid.cell));
      for (int dy = -rad; dy <= rad; ++dy) {
        for (int dx = -rad; dx <= rad; ++dx) {
          const int x = cx + dx, y = cy + dy;
          if (x < 0 || y < 0 || x >= grid.n || y >= grid.n) continue;
          const int j = y * grid.n + x;
          if (active[j] && label[j] < 0) {
            label[j] = id;
            stack.push_back(j);
          }
        }
      }
    }
    cluster_start.push_back(static_cast<int>(cluster_cells.size()));
  }
  st.cluster_ms = MsSince(t0);

  // ---- 3.–5. per cluster: L-shape, class, box
  t0 = Clock::now();
  std::vector<Detection3D> out;
  const double tan_vres = std::tan(o.vertical_resolution_deg * kPi / 180.0);
  std::vector<Vec2> means;
  std::vector<int> high;
  std::vector<int> low_points;
  for (size_t k = 0; k + 1 < cluster_start.size(); ++k) {
    means.clear();
    high.clear();
    low_points.clear();
    int ix0 = grid.n, ix1 = -1, iy0 = grid.n, iy1 = -1;
    float top = 0;
    for (int m = cluster_start[k]; m < cluster_start[k + 1]; ++m) {
      const int c = cluster_cells[m];
      ix0 = std::min(ix0, c % grid.n);
      ix1 = std::max(ix1, c % grid.n);
      iy0 = std::min(iy0, c / grid.n);
      iy1 = std::max(iy1, c / grid.n);
      Vec2 sum = Vec2::Zero();
      int n = 0;
      for (int q = start[c]; q < start[c + 1]; ++q) {
        const int i = order[q];
        if (height[i] <= o.cluster_max_height) {
          sum += pts[i].head<2>();
          ++n;
          top = std::max(top, height[i]);
          low_points.push_back(i);
        } else {
          high.push_back(i);
        }
      }
      if (n > 0) means.push_back(sum / n);
    }
    const int n_low = static_cast<int>(low_points.size());
    if (n_low < o.min_points) continue;
    ++st.clusters;
    if (o.cluster_cell * std::hypot(ix1 - ix0 + 1, iy1 - iy0 + 1) > o.max_cluster_extent) continue;
    // Points above the connecting band continue the cluster's top only without a gap.
    std::sort(high.begin(), high.end(), [&](int i, int j) { return height[i] < height[j]; });
    std::vector<int> top_points = low_points;  // the points up to the top, for the FOV test
    for (int i : high) {
      if (height[i] - top > o.max_vertical_gap) break;
      top = std::max(top, height[i]);
      top_points.push_back(i);
    }
    if (top > o.max_height) {
      // It rises above any vehicle without a gap: a wall, pillar, tree or pole.
      spdlog::trace("lidar detector: cluster {} at cell {} rises above {:.1f} m: a structure", k,
                    cluster_cells[cluster_start[k]], o.max_height);
      continue;
    }
    // Cut off by the top of the field of view: the object may be taller than seen.
    bool cut_off = false;
    if (st.ceiling) {
      for (int i : top_points) {
        if (pts[i].z() > st.ceiling->ZAt(pts[i].head<2>().norm()) - o.fov_margin) {
          cut_off = true;
          break;
        }
      }
    }
    Vec2 centroid = Vec2::Zero();
    for (const Vec2& m : means) centroid += m;
    centroid /= static_cast<double>(means.size());
    const double range = centroid.norm();
    const double ground_offset = local_ground(centroid);
    const double h_obs = top - ground_offset;
    // Occluded when something nearer lies just beyond either azimuth end of the cluster.
    const double az_c = std::atan2(centroid.y(), centroid.x());
    double az_lo = 1e9, az_hi = -1e9, r_lo = 0, r_hi = 0;
    for (int i : low_points) {
      const double az = std::remainder(std::atan2(pts[i].y(), pts[i].x()) - az_c, 2 * kPi);
      if (az < az_lo) {
        az_lo = az;
        r_lo = pts[i].head<2>().norm();
      }
      if (az > az_hi) {
        az_hi = az;
        r_hi = pts[i].head<2>().norm();
      }
    }
    bool occluded = false;
    for (int b = 1; b <= 2; ++b) {
      occluded |= nearest[bin_of(az_c + az_lo - b * bin_rad)] < r_lo - 0.5;
      occluded |= nearest[bin_of(az_c + az_hi + b * bin_rad)] < r_hi - 0.5;
    }

    Rect r = FitLShape(means, o.lshape_angle_step_deg * kPi / 180.0, o.lshape_min_distance);
    const double ext1 = r.hi1 - r.lo1, ext2 = r.hi2 - r.lo2;
    double footprint = 0;  // the longer side of the points' footprint
    {
      // Thin: the footprint of the points themselves (the cell means shrink it by up to a cell).
      const Vec2 e1(std::cos(r.theta), std::sin(r.theta)), e2(-e1.y(), e1.x());
      double lo1 = 1e18, hi1 = -1e18, lo2 = 1e18, hi2 = -1e18;
      for (int i : low_points) {
        const Vec2 q = pts[i].head<2>();
        lo1 = std::min(lo1, e1.dot(q));
        hi1 = std::max(hi1, e1.dot(q));
        lo2 = std::min(lo2, e2.dot(q));
        hi2 = std::max(hi2, e2.dot(q));
      }
      footprint = std::max(hi1 - lo1, hi2 - lo2);
      if (footprint < o.min_footprint) {
        spdlog::trace("lidar detector: cluster at ({:.2f}, {:.2f}) is thin ({:.2f} x {:.2f} m)",
                      centroid.x(), centroid.y(), hi1 - lo1, hi2 - lo2);
        continue;
      }
    }

    // 2D mask vote: shares of an even sample of the cluster's points.
    std::vector<double> share(o.classes.size(), 0.0);
    bool vote = false;
    if (mask_class && o.mask_vote_weight > 0) {
      const int step = std::max(1, n_low / 64);
      int in_view = 0;
      std::vector<int> count(o.classes.size(), 0);
      for (int q = 0; q < n_low; q += step) {
        const std::optional<std::string_view> cls = mask_class(pts[low_points[q]]);
        if (!cls) continue;
        ++in_view;
        for (size_t c = 0; c < o.classes.size(); ++c) count[c] += o.classes[c].cls == *cls;
      }
      if (in_view >= o.mask_vote_min_points) {
        vote = true;
        for (size_t c = 0; c < o.classes.size(); ++c) share[c] = count[c] / double(in_view);
      }
    }

    const double allowance = range * tan_vres;
    const double n0 =
        o.points_for_full_score * std::max(1.0, st.point_density / o.reference_point_density);
    const double point_factor = 1.0 - std::exp(-n_low / n0);
    // The extent along an axis is measured by the faces parallel to it, which the sensor sees
    // only from outside their slab: a car straight ahead shows its rear and roof, and its depth
    // ends where the roof drops to the hood, not at its front. Within side_slab_margin of the
    // slab the faces are seen too grazing to count.
    constexpr double kSideSlabMargin = 0.3;
    const bool faces_seen1 = r.lo2 > kSideSlabMargin || r.hi2 < -kSideSlabMargin;
    const bool faces_seen2 = r.lo1 > kSideSlabMargin || r.hi1 < -kSideSlabMargin;
    auto lw_factor = [&](double v, double lo, double hi, bool faces_seen) {
      if (v > hi) return Gauss(v - hi, o.too_long_sigma + 0.05 * hi);
      const bool seen = v >= o.min_face_extent && !occluded && faces_seen;
      if (v < lo) return Gauss(lo - v, (seen ? o.too_short_sigma_seen : o.too_short_sigma) * lo);
      return 1.0;
    };
    auto h_factor = [&](double v, double lo, double hi) {
      if (v > hi) return Gauss(v - hi, o.height_sigma);
      if (cut_off) return 1.0;  // the observed height is a lower bound
      if (v < lo - allowance) return Gauss(lo - allowance - v, o.height_sigma);
      return 1.0;
    };
    double best = -1;
    size_t best_class = 0;
    bool length_on_axis1 = true;
    for (size_t c = 0; c < o.classes.size(); ++c) {
      const ClassSizePrior& p = o.classes[c];
      if (footprint < o.min_visible_fraction * p.min_lwh.y()) continue;
      const double fh = h_factor(h_obs, p.min_lwh.z(), p.max_lwh.z());
      for (int a = 0; a < 2; ++a) {
        const double ol = a == 0 ? ext1 : ext2, ow = a == 0 ? ext2 : ext1;
        const bool seen_l = a == 0 ? faces_seen1 : faces_seen2;
        const bool seen_w = a == 0 ? faces_seen2 : faces_seen1;
        double s = lw_factor(ol, p.min_lwh.x(), p.max_lwh.x(), seen_l) *
                   lw_factor(ow, p.min_lwh.y(), p.max_lwh.y(), seen_w) * fh * point_factor;
        if (ol < ow) s *= 0.98;  // when both fit, the longer observed side is the length
        if (vote) s = (1 - o.mask_vote_weight) * s + o.mask_vote_weight * share[c];
        if (s > best) {
          best = s;
          best_class = c;
          length_on_axis1 = a == 0;
        }
      }
    }
    spdlog::trace(
        "lidar detector: cluster at ({:.2f}, {:.2f}) {} points, extents {:.2f} x {:.2f}, height "
        "{:.2f}{}{}, heading {:.0f}°, sides seen {}{}: {} {:.2f}",
        centroid.x(), centroid.y(), n_low, ext1, ext2, h_obs, occluded ? " occluded" : "",
        cut_off ? " cut off" : "", r.theta * 180 / kPi, int(faces_seen1), int(faces_seen2),
        o.classes[best_class].cls, best);
    if (best < o.min_score) continue;

    // Complete a box seen too short to the class's typical size, away from the sensor.
    const ClassSizePrior& p = o.classes[best_class];
    const double len_target = p.typical_lwh.x(), wid_target = p.typical_lwh.y();
    const double len_below = p.complete_to_typical ? len_target : p.min_lwh.x();
    const double wid_below = p.complete_to_typical ? wid_target : p.min_lwh.y();
    if (length_on_axis1) {
      if (ext1 < len_below) Extend(&r.lo1, &r.hi1, len_target);
      if (ext2 < wid_below) Extend(&r.lo2, &r.hi2, wid_target);
    } else {
      if (ext2 < len_below) Extend(&r.lo2, &r.hi2, len_target);
      if (ext1 < wid_below) Extend(&r.lo1, &r.hi1, wid_target);
    }
    const Vec2 e1(std::cos(r.theta), std::sin(r.theta)), e2(-e1.y(), e1.x());
    const Vec2 centre_xy = e1 * 0.5 * (r.lo1 + r.hi1) + e2 * 0.5 * (r.lo2 + r.hi2);
    const double l = length_on_axis1 ? r.hi1 - r.lo1 : r.hi2 - r.lo2;
    const double w = length_on_axis1 ? r.hi2 - r.lo2 : r.hi1 - r.lo1;
    // The top may lie between two beams: grow a short box by up to one beam gap.
    // Cut off by the field of view: the class's typical height (the top was not seen).
    const double h = cut_off ? std::max(h_obs, p.typical_lwh.z())
                     : h_obs >= p.min_lwh.z()
                         ? h_obs
                         : std::max(h_obs, std::min(p.typical_lwh.z(), h_obs + allowance));
    Detection3D d;
    d.cls = p.cls;
    d.score = std::clamp(best, 0.0, 1.0);
    const double z_bottom =
        plane.a * centre_xy.x() + plane.b * centre_xy.y() + plane.c + ground_offset;
    d.centre = Vec3(centre_xy.x(), centre_xy.y(), z_bottom + 0.5 * h);
    d.dimensions = Vec3(l, w, h);
    d.yaw = HalfTurn(length_on_axis1 ? r.theta : r.theta + 0.5 * kPi);  // faces away
    // LidarDetectorOptions::traffic_side: a vehicle along the heading on the far side of the
    // road's centre line is oncoming (or parked facing that way).
    const double side = options_.traffic_side == TrafficSide::kRight  ? 1.0
                        : options_.traffic_side == TrafficSide::kLeft ? -1.0
                                                                      : 0.0;
    if (side != 0 && p.cls != "pedestrian" && std::abs(d.yaw) < 0.25 * kPi &&
        side * centre_xy.y() > options_.oncoming_offset_m) {
      d.yaw = std::remainder(d.yaw + kPi, 2 * kPi);
    }
    out.push_back(std::move(d));
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const Detection3D& a, const Detection3D& b) { return a.score > b.score; });
  st.boxes = static_cast<int>(out.size());
  st.fit_ms = MsSince(t0);
  return out;
}

}  // namespace dspslam::detect
