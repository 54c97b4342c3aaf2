#include "sim/presets.h"

#include "core/error.h"

namespace dspslam::sim {
namespace {

void Realistic(DetectorOptions* d, double scale) {
  d->miss_rate = 0.05 * scale;
  d->false_positives = 0.3 * scale;
  d->false_positives_3d = 0.2 * scale;
  d->mask_morph_jitter_px = 1;
  d->box_noise = 0.02 * scale;
  d->class_confusion = 0.02 * scale;
  d->center_noise = 0.08 * scale;
  d->size_noise = 0.04 * scale;
  d->yaw_noise_deg = 3.0 * scale;
}

camera::CameraOptions Pinhole(int w, int h, double f, double fps) {
  camera::CameraOptions c = SimOptions::DefaultCamera();
  c.width = w;
  c.height = h;
  c.fx = c.fy = f;
  c.cx = 0.5 * (w - 1);
  c.cy = 0.5 * (h - 1);
  c.fps = fps;
  return c;
}

}  // namespace

std::vector<std::string> PresetNames() {
  return {"tiny", "demo", "fisheye", "loop", "stress", "queue", "city"};
}

std::string PresetDescription(std::string_view name) {
  if (name == "tiny") return "416x128 pinhole + 32-beam LiDAR, 2 s, every class (unit tests)";
  if (name == "demo")
    return "1242x375 pinhole (KITTI-like) + LiDAR, 20 s through two turns, all classes";
  if (name == "fisheye") return "1024x768 Kannala-Brandt fisheye (190 deg) + LiDAR, 15 s";
  if (name == "loop")
    return "1242x375 grey pinhole at 10 Hz + LiDAR, around a block and past the start";
  if (name == "stress") return "1242x375 pinhole + LiDAR, 24 s of crowded streets (>= 60 objects)";
  if (name == "queue")
    return "1242x375 pinhole at 10 Hz + LiDAR, 15 s creeping in two lanes of slow traffic "
           "(the real KITTI clip's situation)";
  if (name == "city")
    return "1242x375 pinhole at 10 Hz + LiDAR, a 2.1-2.7 km drive with two loops, revisits in both "
           "directions, stops and traffic (JPEG images, compact scans)";
  return "";
}

SimOptions MakePreset(std::string_view name, uint64_t seed) {
  SimOptions o;
  o.preset = std::string(name);
  o.seed = seed;
  if (name == "tiny") {
    o.duration_s = 2.0;
    o.city.streets_x = 3;
    o.city.streets_y = 3;
    o.route.nodes = {{0, 1}, {1, 1}, {1, 2}};
    o.route.start_fraction = 0.45;
    o.camera = Pinhole(416, 128, 150.0, 25.0);
    o.objects.parking_density = 0.9;
    o.objects.pedestrian_density = 0.3;
    o.objects.mesh_cell = 0.05;
    o.objects.mesh_resolution_max = 96;
    o.lidar.start_delay_s = 0.031;
    return o;
  }
  if (name == "demo") {
    o.duration_s = 20.0;
    o.route.nodes = {{0, 1}, {1, 1}, {1, 2}, {2, 2}, {3, 2}};
    o.route.start_fraction = 0.3;
    o.objects.bus_share = 0.15;
    o.objects.motorcycle_share = 0.2;
    Realistic(&o.detector, 1.0);
    return o;
  }
  if (name == "fisheye") {
    o.duration_s = 15.0;
    o.route.nodes = {{0, 2}, {1, 2}, {1, 1}, {2, 1}, {3, 1}};
    o.route.start_fraction = 0.35;
    camera::CameraOptions c = SimOptions::DefaultCamera();
    c.type = camera::CameraType::kKannalaBrandt8;
    c.width = 1024;
    c.height = 768;
    c.fx = c.fy = 305.0;
    c.cx = 511.5;
    c.cy = 383.5;
    c.distortion = {0.02, -0.005, 0.001, 0.0, 0.0};
    c.fps = 25.0;
    o.camera = c;
    o.render.field_of_view_deg = 190.0;
    o.rig.camera_pitch_deg = 5.0;
    Realistic(&o.detector, 1.0);
    return o;
  }
  if (name == "loop") {
    o.duration_s = 0.0;  // the whole route
    o.route.nodes = {{1, 1}, {2, 1}, {2, 2}, {1, 2}, {1, 1}, {2, 1}};
    o.route.start_fraction = 0.3;
    o.camera.fps = 10.0;
    o.render.color = false;
    o.objects.moving_cars = 0;
    Realistic(&o.detector, 1.0);
    return o;
  }
  if (name == "stress") {
    o.duration_s = 24.0;
    o.route.nodes = {{0, 1}, {1, 1}, {1, 2}, {2, 2}, {3, 2}};
    o.route.start_fraction = 0.3;
    o.route.cruise_speed = 8.0;
    o.objects.parking_density = 0.97;
    o.objects.pedestrian_density = 0.3;
    o.objects.group_share = 0.8;
    o.objects.bus_share = 0.15;
    o.objects.motorcycle_share = 0.3;
    o.objects.moving_cars = 1;
    o.objects.moving_pedestrians = 4;
    Realistic(&o.detector, 1.5);
    return o;
  }
  if (name == "queue") {
    // Like ../shared/data/kitti_raw_0052_78: the ego creeps forward at about 1 m/s in a queue,
    // with a second queue on its left (the street's other lane, as on a one-way street), most of
    // the vehicles in view moving slowly with it; a few cars parked on the right.
    o.duration_s = 15.0;
    o.route.nodes = {{0, 1}, {1, 1}, {2, 1}};
    o.route.start_fraction = 0.35;
    o.route.speed_min = 0.5;
    o.route.speed_max = 3.0;
    o.route.cruise_speed = 1.2;
    o.route.speed_variation = 0.7;
    o.route.speed_wavelength = 6.0;
    o.route.accel = 0.8;
    o.camera.fps = 10.0;
    o.objects.moving_cars = 0;
    o.objects.parking_density = 0.5;
    o.objects.bus_share = 0.25;
    o.objects.queue_ahead = 4;
    o.objects.queue_behind = 2;
    o.objects.queue_left = 6;
    o.objects.queue_gap_m = 2.5;
    o.objects.queue_lead_s = 0.8;
    Realistic(&o.detector, 1.0);
    return o;
  }
  if (name == "city") {
    // Two loops around neighbouring blocks, the first counter-clockwise and the second clockwise,
    // so the streets they share are driven in both directions; then back past the start and
    // round once more. 25 blocks of 85-110 m.
    o.duration_s = 0.0;
    o.city.streets_x = 5;
    o.city.streets_y = 5;
    o.city.block_min = 85.0;
    o.city.block_max = 110.0;
    o.route.nodes = {{0, 1}, {1, 1}, {3, 1}, {3, 3}, {1, 3}, {1, 1}, {2, 1}, {2, 3},
                     {4, 3}, {4, 1}, {2, 1}, {0, 1}, {0, 3}, {2, 3}, {2, 2}};
    o.route.start_fraction = 0.3;
    o.route.stop_share = 0.4;
    o.route.stop_dwell_s = 4.0;
    o.camera.fps = 10.0;
    // Fewer objects per metre and coarser meshes than demo: they are built in memory at the start
    // and written as ground truth (9 cm cells: 0.4 MB per car).
    o.objects.parking_density = 0.4;
    o.objects.pedestrian_density = 0.03;
    o.objects.max_objects = 1500;
    o.objects.mesh_cell = 0.09;
    o.objects.oncoming = 1;
    o.objects.cross_traffic = 1;
    o.objects.crossing_pedestrians = 1;
    o.output.jpeg_quality = 90;
    o.output.compact_scans = true;
    Realistic(&o.detector, 1.0);
    return o;
  }
  std::string known;
  for (const std::string& n : PresetNames()) known += (known.empty() ? "" : ", ") + n;
  core::ThrowInputError("sim preset '" + std::string(name) + "'",
                        "unknown; expected one of " + known);
}

}  // namespace dspslam::sim
