#include "sim/sim_options.h"

#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "core/error.h"

namespace dspslam::sim {
namespace {

#define DSP_NUM(NAME, FIELD, LO, HI, HELP)                                                     \
  SimOptionInfo {                                                                              \
    NAME, 'd', LO, HI, HELP, [](const SimOptions& o) { return static_cast<double>(o.FIELD); }, \
        [](SimOptions& o, double v) { o.FIELD = v; }                                           \
  }
#define DSP_INT(NAME, FIELD, LO, HI, HELP)                                                     \
  SimOptionInfo {                                                                              \
    NAME, 'i', LO, HI, HELP, [](const SimOptions& o) { return static_cast<double>(o.FIELD); }, \
        [](SimOptions& o, double v) { o.FIELD = static_cast<int>(v); }                         \
  }
#define DSP_BOOL(NAME, FIELD, HELP)                                                 \
  SimOptionInfo {                                                                   \
    NAME, 'b', 0, 1, HELP, [](const SimOptions& o) { return o.FIELD ? 1.0 : 0.0; }, \
        [](SimOptions& o, double v) { o.FIELD = v != 0.0; }                         \
  }

std::vector<SimOptionInfo> BuildTable() {
  return {
      DSP_NUM("duration_s", duration_s, 0, 3600, "length of the recording, s (0: the whole route)"),
      DSP_INT("threads", threads, 0, 256, "worker threads (0 = all cores)"),
      // city
      DSP_INT("city.streets_x", city.streets_x, 2, 16, "north-south streets"),
      DSP_INT("city.streets_y", city.streets_y, 2, 16, "east-west streets"),
      DSP_NUM("city.block_min", city.block_min, 40, 400, "shortest street spacing, m"),
      DSP_NUM("city.block_max", city.block_max, 40, 400, "longest street spacing, m"),
      DSP_NUM("city.road_half_width", city.road_half_width, 4, 15, "centreline to kerb, m"),
      DSP_NUM("city.lane_offset", city.lane_offset, 0.5, 6, "centreline to lane middle, m"),
      DSP_NUM("city.lane_half_width", city.lane_half_width, 0.5, 6, "half lane width, m"),
      DSP_NUM("city.sidewalk_width", city.sidewalk_width, 2, 12, "kerb to facade, m"),
      DSP_NUM("city.kerb_height", city.kerb_height, 0, 0.4, "m"),
      DSP_NUM("city.building_height_min", city.building_height_min, 3, 150, "m"),
      DSP_NUM("city.building_height_max", city.building_height_max, 3, 150, "m"),
      DSP_NUM("city.building_width_min", city.building_width_min, 3, 100, "facade length, m"),
      DSP_NUM("city.building_width_max", city.building_width_max, 3, 100, "facade length, m"),
      DSP_NUM("city.tree_spacing", city.tree_spacing, 0, 500, "mean tree distance, m (0: none)"),
      DSP_NUM("city.lamp_spacing", city.lamp_spacing, 0, 500, "mean lamp distance, m (0: none)"),
      DSP_NUM("city.clutter_spacing", city.clutter_spacing, 0, 500,
              "mean clutter distance, m (0: none)"),
      DSP_NUM("city.outer_margin", city.outer_margin, 20, 500,
              "blocks beyond the outer streets, m"),
      DSP_NUM("city.no_parking_zone", city.no_parking_zone, 6, 60,
              "no parking near intersections, m"),
      // route
      DSP_NUM("route.start_fraction", route.start_fraction, 0, 0.9, "start along the first street"),
      DSP_NUM("route.speed_min", route.speed_min, 0.5, 40, "m/s"),
      DSP_NUM("route.speed_max", route.speed_max, 0.5, 40, "m/s"),
      DSP_NUM("route.cruise_speed", route.cruise_speed, 0.5, 40, "m/s"),
      DSP_NUM("route.speed_variation", route.speed_variation, 0, 10, "m/s"),
      DSP_NUM("route.speed_wavelength", route.speed_wavelength, 5, 2000, "m"),
      DSP_NUM("route.lateral_accel", route.lateral_accel, 0.5, 10, "m/s^2"),
      DSP_NUM("route.accel", route.accel, 0.1, 10, "m/s^2"),
      DSP_NUM("route.decel", route.decel, 0.1, 10, "m/s^2"),
      DSP_NUM("route.right_turn_radius", route.right_turn_radius, 3, 200, "m"),
      DSP_NUM("route.left_turn_radius", route.left_turn_radius, 3, 200, "m"),
      DSP_NUM("route.bump_amplitude", route.bump_amplitude, 0, 0.1, "m"),
      DSP_NUM("route.pitch_per_accel", route.pitch_per_accel, 0, 0.05, "rad per m/s^2"),
      DSP_NUM("route.roll_per_accel", route.roll_per_accel, 0, 0.05, "rad per m/s^2"),
      DSP_NUM("route.stop_share", route.stop_share, 0, 1, "share of intersections with a stop"),
      DSP_NUM("route.stop_dwell_s", route.stop_dwell_s, 0, 120, "mean time at a stop, s"),
      // rig
      DSP_NUM("rig.camera_x", rig.camera_x, -5, 5, "m, body frame"),
      DSP_NUM("rig.camera_y", rig.camera_y, -3, 3, "m"),
      DSP_NUM("rig.camera_z", rig.camera_z, 0.3, 5, "m"),
      DSP_NUM("rig.camera_pitch_deg", rig.camera_pitch_deg, -45, 45, "positive looks down"),
      DSP_NUM("rig.camera_yaw_deg", rig.camera_yaw_deg, -180, 180, "positive looks left"),
      DSP_NUM("rig.camera_roll_deg", rig.camera_roll_deg, -45, 45, "deg"),
      DSP_NUM("rig.lidar_x", rig.lidar_x, -5, 5, "m, body frame"),
      DSP_NUM("rig.lidar_y", rig.lidar_y, -3, 3, "m"),
      DSP_NUM("rig.lidar_z", rig.lidar_z, 0.3, 5, "m"),
      DSP_NUM("rig.lidar_yaw_deg", rig.lidar_yaw_deg, -180, 180, "deg"),
      DSP_NUM("rig.lidar_pitch_deg", rig.lidar_pitch_deg, -45, 45, "deg"),
      DSP_NUM("rig.lidar_roll_deg", rig.lidar_roll_deg, -45, 45, "deg"),
      // objects
      DSP_NUM("objects.parking_density", objects.parking_density, 0, 1,
              "chance a kerb slot is used"),
      DSP_NUM("objects.bus_share", objects.bus_share, 0, 1,
              "share of buses (+ a car next to each)"),
      DSP_NUM("objects.motorcycle_share", objects.motorcycle_share, 0, 1,
              "share of motorcycle groups"),
      DSP_NUM("objects.pedestrian_density", objects.pedestrian_density, 0, 2,
              "per metre of sidewalk"),
      DSP_NUM("objects.group_share", objects.group_share, 0, 1, "pedestrians in groups"),
      DSP_INT("objects.moving_cars", objects.moving_cars, 0, 10, "oncoming cars per leg"),
      DSP_INT("objects.moving_pedestrians", objects.moving_pedestrians, 0, 20, "walkers per leg"),
      DSP_INT("objects.queue_ahead", objects.queue_ahead, 0, 40, "vehicles ahead in the ego lane"),
      DSP_INT("objects.queue_behind", objects.queue_behind, 0, 40, "vehicles behind the ego"),
      DSP_INT("objects.queue_left", objects.queue_left, 0, 40,
              "vehicles in a second lane on the left, same direction"),
      DSP_NUM("objects.queue_gap_m", objects.queue_gap_m, 0.5, 30, "bumper gap in the queues, m"),
      DSP_NUM("objects.queue_lead_s", objects.queue_lead_s, 0, 5,
              "time lead of each queued vehicle on the one behind, s"),
      DSP_INT("objects.oncoming", objects.oncoming, 0, 10,
              "oncoming vehicles per leg that stop, turn or go on"),
      DSP_INT("objects.cross_traffic", objects.cross_traffic, 0, 6,
              "vehicles per intersection waiting for the ego"),
      DSP_INT("objects.crossing_pedestrians", objects.crossing_pedestrians, 0, 6,
              "pedestrians per leg crossing on the zebra"),
      DSP_NUM("objects.traffic_speed", objects.traffic_speed, 2, 15,
              "cruise speed of oncoming and cross traffic, m/s"),
      DSP_INT("objects.max_objects", objects.max_objects, 0, 65535, "upper limit"),
      DSP_BOOL("objects.all_classes", objects.all_classes, "every class at least once"),
      DSP_NUM("objects.mesh_cell", objects.mesh_cell, 0.005, 0.3, "mesh cell size, m"),
      DSP_INT("objects.mesh_resolution_min", objects.mesh_resolution_min, 16, 512, "cells"),
      DSP_INT("objects.mesh_resolution_max", objects.mesh_resolution_max, 16, 512, "cells"),
      // camera
      DSP_INT("camera.width", camera.width, 16, 8192, "pixels"),
      DSP_INT("camera.height", camera.height, 16, 8192, "pixels"),
      DSP_NUM("camera.fx", camera.fx, 1, 1e5, "pixels"),
      DSP_NUM("camera.fy", camera.fy, 1, 1e5, "pixels"),
      DSP_NUM("camera.cx", camera.cx, -1e5, 1e5, "pixels"),
      DSP_NUM("camera.cy", camera.cy, -1e5, 1e5, "pixels"),
      DSP_NUM("camera.distortion0", camera.distortion[0], -10, 10, "k1 (both models)"),
      DSP_NUM("camera.distortion1", camera.distortion[1], -10, 10, "k2 (both models)"),
      DSP_NUM("camera.distortion2", camera.distortion[2], -10, 10, "PinHole p1, KB k3"),
      DSP_NUM("camera.distortion3", camera.distortion[3], -10, 10, "PinHole p2, KB k4"),
      DSP_NUM("camera.distortion4", camera.distortion[4], -10, 10, "PinHole k3"),
      DSP_NUM("camera.fps", camera.fps, 1, 1000, "frames per second"),
      // render
      DSP_BOOL("render.color", render.color, "BGR images (0: grey)"),
      DSP_NUM("render.noise_sigma", render.noise_sigma, 0, 50, "pixel noise, grey levels"),
      DSP_NUM("render.blur_sigma", render.blur_sigma, 0, 10, "Gaussian blur, pixels"),
      DSP_BOOL("render.shadows", render.shadows, "sun shadows"),
      DSP_NUM("render.ambient", render.ambient, 0, 3, "sky light"),
      DSP_NUM("render.sun", render.sun, 0, 3, "sunlight"),
      DSP_NUM("render.fog_distance", render.fog_distance, 0, 1e6, "m (0: off)"),
      DSP_NUM("render.exposure", render.exposure, 0.05, 20, "colour scale"),
      DSP_NUM("render.max_distance", render.max_distance, 10, 1e6, "m"),
      DSP_NUM("render.field_of_view_deg", render.field_of_view_deg, 0, 360,
              "lens FOV, deg (0: the model's)"),
      DSP_NUM("render.full_well", render.full_well, 0, 1e7,
              "electrons at white, shot noise (0: off)"),
      DSP_NUM("render.vignetting", render.vignetting, 0, 0.95, "brightness lost in the corners"),
      DSP_NUM("render.rolling_shutter_s", render.rolling_shutter_s, 0, 0.2,
              "row readout, first to last, s (0: global)"),
      DSP_NUM("render.exposure_time_s", render.exposure_time_s, 0, 0.1,
              "shutter open time: motion blur, s (0: none)"),
      DSP_NUM("render.auto_exposure_step", render.auto_exposure_step, 0, 1,
              "gain change per step (0: off)"),
      DSP_NUM("render.auto_exposure_period_s", render.auto_exposure_period_s, 0.1, 1000,
              "mean time between steps, s"),
      // lidar
      DSP_BOOL("lidar.enabled", lidar.enabled, "write LiDAR scans"),
      DSP_INT("lidar.beams", lidar.beams, 1, 256, "lasers"),
      DSP_NUM("lidar.vertical_min_deg", lidar.vertical_min_deg, -90, 90, "lowest beam"),
      DSP_NUM("lidar.vertical_max_deg", lidar.vertical_max_deg, -90, 90, "highest beam"),
      DSP_NUM("lidar.azimuth_step_deg", lidar.azimuth_step_deg, 0.02, 10, "deg"),
      DSP_NUM("lidar.rate_hz", lidar.rate_hz, 1, 50, "sweeps per second"),
      DSP_NUM("lidar.range_noise", lidar.range_noise, 0, 1, "sigma, m"),
      DSP_NUM("lidar.range_noise_per_100m", lidar.range_noise_per_100m, 0, 1,
              "sigma added per 100 m, m"),
      DSP_NUM("lidar.incidence_noise", lidar.incidence_noise, 0, 1,
              "sigma x (1/cos - 1) at incidence, m"),
      DSP_NUM("lidar.beam_elevation_error_deg", lidar.beam_elevation_error_deg, 0, 5,
              "per-laser offset sigma, deg"),
      DSP_NUM("lidar.beam_azimuth_error_deg", lidar.beam_azimuth_error_deg, 0, 5,
              "per-laser offset sigma, deg"),
      DSP_NUM("lidar.dark_range_m", lidar.dark_range_m, 0, 1000,
              "10 % albedo returns half the time here (0: off)"),
      DSP_NUM("lidar.dropout", lidar.dropout, 0, 0.99, "lost returns"),
      DSP_NUM("lidar.mixed_returns", lidar.mixed_returns, 0, 1,
              "at depth edges: range between both surfaces"),
      DSP_NUM("lidar.mixed_return_min_gap_m", lidar.mixed_return_min_gap_m, 0.05, 100,
              "range jump that makes an edge, m"),
      DSP_NUM("lidar.min_range", lidar.min_range, 0, 50, "m"),
      DSP_NUM("lidar.max_range", lidar.max_range, 1, 2000, "m"),
      DSP_NUM("lidar.start_delay_s", lidar.start_delay_s, -1, 1,
              "first scan after the first frame, s"),
      // errors: the written calibration and time stamps against the true ones
      DSP_NUM("errors.intrinsics_error", errors.intrinsics_error, 0, 0.2, "fx, fy fraction"),
      DSP_NUM("errors.principal_point_error_px", errors.principal_point_error_px, 0, 100,
              "cx, cy, px"),
      DSP_NUM("errors.distortion_error", errors.distortion_error, 0, 1, "k1"),
      DSP_NUM("errors.extrinsic_rotation_deg", errors.extrinsic_rotation_deg, 0, 20,
              "T_cam_lidar, deg"),
      DSP_NUM("errors.extrinsic_translation_m", errors.extrinsic_translation_m, 0, 2,
              "T_cam_lidar, m"),
      DSP_NUM("errors.lidar_time_offset_s", errors.lidar_time_offset_s, -1, 1,
              "LiDAR stamps minus true time, s"),
      DSP_NUM("errors.timestamp_jitter_s", errors.timestamp_jitter_s, 0, 0.1,
              "camera stamp sigma, s"),
      DSP_NUM("errors.frame_drop", errors.frame_drop, 0, 0.5, "missing camera frames"),
      // detector
      DSP_NUM("detector.miss_rate", detector.miss_rate, 0, 1, "missed detections"),
      DSP_NUM("detector.false_positives", detector.false_positives, 0, 50, "per image (mean)"),
      DSP_NUM("detector.false_positives_3d", detector.false_positives_3d, 0, 50, "per scan (mean)"),
      DSP_INT("detector.mask_morph_px", detector.mask_morph_px, -20, 20,
              "dilate (>0) / erode (<0)"),
      DSP_INT("detector.mask_morph_jitter_px", detector.mask_morph_jitter_px, 0, 20,
              "random extra, px"),
      DSP_NUM("detector.box_noise", detector.box_noise, 0, 0.5, "box edge sigma / size"),
      DSP_NUM("detector.class_confusion", detector.class_confusion, 0, 1,
              "wrong class probability"),
      DSP_NUM("detector.score_noise", detector.score_noise, 0, 0.5, "score sigma"),
      DSP_INT("detector.min_mask_pixels", detector.min_mask_pixels, 1, 10000000,
              "2D detection minimum"),
      DSP_INT("detector.min_points_3d", detector.min_points_3d, 1, 10000000,
              "3D detection minimum"),
      DSP_NUM("detector.center_noise", detector.center_noise, 0, 10, "3D centre sigma, m"),
      DSP_NUM("detector.size_noise", detector.size_noise, 0, 0.5, "3D size sigma, fraction"),
      DSP_NUM("detector.yaw_noise_deg", detector.yaw_noise_deg, 0, 180, "3D yaw sigma, deg"),
      // output
      DSP_BOOL("output.masks", output.masks, "instance masks"),
      DSP_BOOL("output.detections", output.detections, "2D / 3D detections"),
      DSP_BOOL("output.meshes", output.meshes, "object meshes"),
      DSP_BOOL("output.lidar_labels", output.lidar_labels, "per-point object ids"),
      DSP_BOOL("output.overwrite", output.overwrite, "replace an existing folder"),
      DSP_INT("output.jpeg_quality", output.jpeg_quality, 0, 100,
              "0: PNG images; 1-100: JPEG at that quality"),
      DSP_BOOL("output.compact_scans", output.compact_scans,
               "scans as .pcz (1 mm steps, zstd; about 4x smaller)"),
  };
}

#undef DSP_NUM
#undef DSP_INT
#undef DSP_BOOL

std::string Num(double v) { return fmt::format("{:g}", v); }

std::string Range(const SimOptionInfo& o) {
  if (o.kind == 'b') return "0 or 1";
  return std::string(o.kind == 'i' ? "an integer" : "a number") + " in [" + Num(o.min) + ", " +
         Num(o.max) + "]";
}

[[noreturn]] void Bad(const std::string& name, double value, const std::string& expected) {
  throw std::invalid_argument("sim option " + name + " = " + Num(value) + ": expected " + expected);
}

void CheckPrefix(const SimOptions& o, const std::string& prefix) {
  for (const SimOptionInfo& info : SimOptionTable()) {
    if (info.name.compare(0, prefix.size(), prefix) != 0) continue;
    const double v = info.get(o);
    if (!std::isfinite(v) || v < info.min || v > info.max ||
        (info.kind == 'i' && v != std::floor(v))) {
      Bad(info.name, v, Range(info));
    }
  }
}

void Less(const char* a, double va, const char* b, double vb, bool strict = true) {
  if (strict ? !(va < vb) : !(va <= vb)) {
    throw std::invalid_argument(std::string("sim option ") + a + " = " + Num(va) + ": expected " +
                                (strict ? "less than " : "at most ") + b + " = " + Num(vb));
  }
}

bool ParseBool(const std::string& s, double* v) {
  if (s == "1" || s == "true" || s == "on" || s == "yes") return *v = 1.0, true;
  if (s == "0" || s == "false" || s == "off" || s == "no") return *v = 0.0, true;
  return false;
}

bool ParseDouble(const std::string& s, double* v) {
  if (s.empty()) return false;
  const char* b = s.data();
  const char* e = s.data() + s.size();
  if (*b == '+') ++b;
  const auto r = std::from_chars(b, e, *v);
  return r.ec == std::errc() && r.ptr == e && std::isfinite(*v);
}

}  // namespace

camera::CameraOptions SimOptions::DefaultCamera() {
  camera::CameraOptions c;
  c.type = camera::CameraType::kPinhole;
  c.width = 1242;
  c.height = 375;
  c.fx = c.fy = 721.5377;
  c.cx = 609.5593;
  c.cy = 172.854;
  c.fps = 25.0;
  c.rgb = false;  // images are written BGR (OpenCV order)
  return c;
}

const std::vector<SimOptionInfo>& SimOptionTable() {
  static const std::vector<SimOptionInfo> table = BuildTable();
  return table;
}

void CheckCityOptions(const CityOptions& c) {
  SimOptions o;
  o.city = c;
  CheckPrefix(o, "city.");
  Less("city.block_min", c.block_min, "city.block_max", c.block_max, false);
  Less("city.building_height_min", c.building_height_min, "city.building_height_max",
       c.building_height_max, false);
  Less("city.building_width_min", c.building_width_min, "city.building_width_max",
       c.building_width_max, false);
  Less("city.lane_offset", c.lane_offset, "city.road_half_width", c.road_half_width);
  Less("city.lane_offset + city.lane_half_width", c.lane_offset + c.lane_half_width,
       "city.road_half_width", c.road_half_width, false);
  // Blocks must hold the sidewalks and buildings at least.
  Less("2 * (city.road_half_width + city.sidewalk_width) + 20",
       2 * (c.road_half_width + c.sidewalk_width) + 20, "city.block_min", c.block_min, false);
  for (const auto& [name, v] : {std::pair{"city.tree_spacing", c.tree_spacing},
                                std::pair{"city.lamp_spacing", c.lamp_spacing},
                                std::pair{"city.clutter_spacing", c.clutter_spacing}}) {
    if (v > 0 && v < 3) Bad(name, v, "0 (none) or at least 3");
  }
}

void CheckRouteOptions(const RouteOptions& r) {
  SimOptions o;
  o.route = r;
  CheckPrefix(o, "route.");
  Less("route.speed_min", r.speed_min, "route.speed_max", r.speed_max);
  if (r.cruise_speed < r.speed_min || r.cruise_speed > r.speed_max) {
    Bad("route.cruise_speed", r.cruise_speed,
        "a value in [route.speed_min, route.speed_max] = [" + Num(r.speed_min) + ", " +
            Num(r.speed_max) + "]");
  }
  if (r.nodes.size() < 2) {
    throw std::invalid_argument("sim option route.nodes = \"" + FormatNodes(r.nodes) +
                                "\": expected at least two intersections \"i,j;i,j;...\"");
  }
}

void CheckObjectOptions(const ObjectOptions& x) {
  SimOptions o;
  o.objects = x;
  CheckPrefix(o, "objects.");
  Less("objects.mesh_resolution_min", x.mesh_resolution_min, "objects.mesh_resolution_max",
       x.mesh_resolution_max, false);
  Less("objects.bus_share + objects.motorcycle_share", x.bus_share + x.motorcycle_share, "1", 1.0,
       false);
}

void CheckRenderOptions(const RenderOptions& r) {
  SimOptions o;
  o.render = r;
  CheckPrefix(o, "render.");
}

void CheckLidarSimOptions(const LidarSimOptions& l) {
  SimOptions o;
  o.lidar = l;
  CheckPrefix(o, "lidar.");
  Less("lidar.vertical_min_deg", l.vertical_min_deg, "lidar.vertical_max_deg", l.vertical_max_deg,
       l.beams > 1);
  Less("lidar.min_range", l.min_range, "lidar.max_range", l.max_range);
  const double cols = 360.0 / l.azimuth_step_deg;
  if (std::abs(cols - std::round(cols)) > 1e-6) {
    Bad("lidar.azimuth_step_deg", l.azimuth_step_deg,
        "a divisor of 360 (e.g. 0.1, 0.2, 0.25, 0.4)");
  }
}

void CheckDetectorOptions(const DetectorOptions& d) {
  SimOptions o;
  o.detector = d;
  CheckPrefix(o, "detector.");
}

void SimOptions::Check() const {
  CheckPrefix(*this, "duration_s");
  CheckPrefix(*this, "threads");
  CheckCityOptions(city);
  CheckRouteOptions(route);
  CheckPrefix(*this, "rig.");
  CheckObjectOptions(objects);
  CheckPrefix(*this, "camera.");
  try {
    camera.Check();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("sim option camera: ") + e.what());
  }
  if (duration_s != 0.0 && duration_s * camera.fps < 1.0) {
    Bad("duration_s", duration_s,
        "at least one frame period (1 / camera.fps = " + Num(1.0 / camera.fps) + " s)");
  }
  CheckRenderOptions(render);
  CheckLidarSimOptions(lidar);
  CheckDetectorOptions(detector);
  CheckPrefix(*this, "output.");
}

std::string FormatNodes(const std::vector<std::array<int, 2>>& nodes) {
  std::string s;
  for (size_t k = 0; k < nodes.size(); ++k) {
    if (k) s += ';';
    s += std::to_string(nodes[k][0]) + "," + std::to_string(nodes[k][1]);
  }
  return s;
}

void ApplyRealism(SimOptions* o, int level) {
  if (level < 0 || level > 2) {
    core::ThrowInputError("sim option realism", "expected 0, 1 or 2, got " + std::to_string(level));
  }
  // Level 0: the presets' ideal world. The figures of levels 1 and 2 and their sources are in
  // docs/simulator.md ("Realism").
  struct Level {
    double range_noise, per_100m, incidence, beam_deg, dark_range, dropout, mixed;
    double read_noise, full_well, vignetting, rolling, ae_step, ae_period, shutter;
    double fxy, pp, k1, rot_deg, trans_m, time_offset, jitter, drop;
  };
  // One level per row, grouped as the comment below says.
  // clang-format off
  static constexpr Level kLevels[3] = {
      // range σ, +/100 m, incidence, beam offset °, 10 % range, dropout, mixed returns,
      // read σ, full well, vignetting, readout s, AE step, AE period, exposure s,
      // fx fy, cx cy px, k1, extrinsic °, m, LiDAR offset s, jitter s, frame drop
      {0.02, 0.0, 0.0, 0.0, 0.0, 0.02, 0.0,
       1.5, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0,
       0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
      {0.02, 0.03, 0.01, 0.03, 40.0, 0.01, 0.25,
       1.0, 32700.0, 0.3, 0.015, 0.05, 3.0, 0.002,
       0.0005, 0.5, 0.003, 0.2, 0.015, 0.0105, 0.0002, 0.0002},
      {0.03, 0.05, 0.03, 0.15, 25.0, 0.03, 0.5,
       2.4, 6000.0, 0.5, 0.033, 0.15, 1.0, 0.010,
       0.015, 7.0, 0.02, 0.8, 0.06, 0.02, 0.005, 0.01}};
  // clang-format on
  const Level& v = kLevels[level];
  o->realism = level;
  LidarSimOptions& l = o->lidar;
  l.range_noise = v.range_noise;
  l.range_noise_per_100m = v.per_100m;
  l.incidence_noise = v.incidence;
  l.beam_elevation_error_deg = l.beam_azimuth_error_deg = v.beam_deg;
  l.dark_range_m = v.dark_range;
  l.dropout = v.dropout;
  l.mixed_returns = v.mixed;
  RenderOptions& r = o->render;
  r.noise_sigma = v.read_noise;
  r.full_well = v.full_well;
  r.vignetting = v.vignetting;
  r.rolling_shutter_s = v.rolling;
  r.auto_exposure_step = v.ae_step;
  r.auto_exposure_period_s = v.ae_period;
  r.exposure_time_s = v.shutter;
  RigErrorOptions& e = o->errors;
  e.intrinsics_error = v.fxy;
  e.principal_point_error_px = v.pp;
  e.distortion_error = v.k1;
  e.extrinsic_rotation_deg = v.rot_deg;
  e.extrinsic_translation_m = v.trans_m;
  e.lidar_time_offset_s = v.time_offset;
  e.timestamp_jitter_s = v.jitter;
  e.frame_drop = v.drop;
}

void SetSimOption(SimOptions* o, const std::string& name, const std::string& value) {
  const std::string where = "sim option " + name;
  if (name == "realism") {
    if (value != "0" && value != "1" && value != "2") {
      core::ThrowInputError(where, "expected 0, 1 or 2, got '" + value + "'");
    }
    ApplyRealism(o, value[0] - '0');
    return;
  }
  if (name == "seed") {
    uint64_t v = 0;
    const auto r = std::from_chars(value.data(), value.data() + value.size(), v);
    if (r.ec != std::errc() || r.ptr != value.data() + value.size()) {
      core::ThrowInputError(where, "expected a non-negative integer, got '" + value + "'");
    }
    o->seed = v;
    return;
  }
  if (name == "start_time_ns") {
    int64_t v = 0;
    const auto r = std::from_chars(value.data(), value.data() + value.size(), v);
    if (r.ec != std::errc() || r.ptr != value.data() + value.size() || v < 0) {
      core::ThrowInputError(where,
                            "expected a non-negative integer (nanoseconds), got '" + value + "'");
    }
    o->start_time_ns = v;
    return;
  }
  if (name == "camera.type") {
    if (value == "PinHole" || value == "pinhole")
      o->camera.type = camera::CameraType::kPinhole;
    else if (value == "KannalaBrandt8" || value == "fisheye")
      o->camera.type = camera::CameraType::kKannalaBrandt8;
    else
      core::ThrowInputError(where, "expected PinHole or KannalaBrandt8, got '" + value + "'");
    return;
  }
  if (name == "route.nodes") {
    std::vector<std::array<int, 2>> nodes;
    std::stringstream ss(value);
    std::string item;
    while (std::getline(ss, item, ';')) {
      int i = 0, j = 0;
      char comma = 0, extra = 0;
      std::stringstream is(item);
      if (!(is >> i >> comma >> j) || comma != ',' || (is >> extra)) {
        core::ThrowInputError(where,
                              "expected \"i,j;i,j;...\" (intersections), got '" + value + "'");
      }
      nodes.push_back({i, j});
    }
    if (nodes.size() < 2)
      core::ThrowInputError(where, "expected at least two intersections, got '" + value + "'");
    o->route.nodes = nodes;
    return;
  }
  for (const SimOptionInfo& info : SimOptionTable()) {
    if (info.name != name) continue;
    double v = 0.0;
    const bool ok = info.kind == 'b' ? ParseBool(value, &v) : ParseDouble(value, &v);
    if (!ok) core::ThrowInputError(where, "expected " + Range(info) + ", got '" + value + "'");
    if (v < info.min || v > info.max || (info.kind == 'i' && v != std::floor(v))) {
      core::ThrowInputError(where, "expected " + Range(info) + ", got '" + value + "'");
    }
    info.set(*o, v);
    return;
  }
  core::ThrowInputError(where, "unknown option; `dspslam sim --list-options` lists them all");
}

std::string FormatSimOptions(const SimOptions& o) {
  std::ostringstream out;
  auto row = [&](const std::string& n, const std::string& v, const std::string& r,
                 const std::string& h) {
    out << fmt::format("{:<32} {:<14} {:<28} {}\n", n, v, r, h);
  };
  row("option", "value", "accepted", "meaning");
  row("seed", std::to_string(o.seed), "an integer >= 0", "random seed");
  row("start_time_ns", std::to_string(o.start_time_ns), "an integer >= 0",
      "time stamp of the start");
  row("realism", std::to_string(o.realism), "0, 1 or 2",
      "sets the sensor imperfections below (0 ideal, 1 typical rig, 2 poor rig)");
  row("camera.type", camera::ToString(o.camera.type), "PinHole or KannalaBrandt8", "camera model");
  row("route.nodes", FormatNodes(o.route.nodes), "\"i,j;i,j;...\"", "intersections visited");
  for (const SimOptionInfo& info : SimOptionTable()) {
    const double v = info.get(o);
    std::string r = "0 or 1";
    if (info.kind != 'b') {
      r = "[";
      r += Num(info.min);
      r += ", ";
      r += Num(info.max);
      r += "]";
    }
    if (info.kind == 'i') r += " int";
    row(info.name, Num(v), r, info.help);
  }
  return out.str();
}

}  // namespace dspslam::sim
