// LiDAR depth association figures (bench/README.md): the paper's strategy (rectify the
// ~2000 keypoints into the virtual pinhole, project the points with a plain pinhole) against
// distorting every LiDAR point through the real lens model, per frame, median over --runs runs:
//   bench_lidar [--data DIR] [--runs N]
// 1. the real KITTI raw frame 0 of DIR/kitti_raw_0052_78 (1242×375, HDL-64E forward half,
//    2000 cv::ORB keypoints): times, their ratio, coverage; coverage for several window shapes;
// 2. a synthetic fisheye frame (KB8 1280×960, fx 380) with a 102k-point simulated 64-beam scan of
//    a street, 2000 random keypoints (seed 1): the same figures;
// 3. DeskewToImage on that scan with per-firing point times.
// DIR defaults to $DSPSLAM_SHARED_DATA, else ../shared/data; section 1 is skipped without it.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core/utility.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "camera/camera_model.h"
#include "camera/virtual_pinhole.h"
#include "io/sequence.h"
#include "lidar/depth_association.h"
#include "lidar/deskew.h"
#include "lidar/lidar_test_scene.h"

namespace {

using dspslam::geometry::Vec2;
using dspslam::geometry::Vec3;
namespace lidar = dspslam::lidar;
namespace camera = dspslam::camera;

/// Median wall time of `f` in milliseconds over `runs` runs (after one warm-up run).
double MedianMs(int runs, const std::function<void()>& f) {
  f();
  std::vector<double> ms;
  for (int k = 0; k < runs; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::nth_element(ms.begin(), ms.begin() + runs / 2, ms.end());
  return ms[runs / 2];
}

struct Coverage {
  int keypoints = 0, valid = 0;
  double fraction() const { return keypoints ? double(valid) / keypoints : 0.0; }
};

Coverage Count(const std::vector<lidar::KeypointDepth>& d, const std::vector<Vec2>& uv,
               double min_v) {
  Coverage c;
  for (size_t k = 0; k < d.size(); ++k) {
    if (uv[k].y() < min_v) continue;
    ++c.keypoints;
    c.valid += d[k].valid();
  }
  return c;
}

/// Times both strategies on one frame and prints them.
void Compare(const char* name, const std::shared_ptr<const camera::VirtualPinhole>& cam,
             const std::vector<Vec2>& uv, const std::vector<Vec3>& points, int runs,
             double lower_v) {
  lidar::DepthAssociationOptions options;
  lidar::DepthAssociator rectify(cam, options);
  options.strategy = lidar::DepthStrategy::kDistortPoints;
  lidar::DepthAssociator distort(cam, options);
  std::vector<std::optional<Vec2>> rectified;
  std::vector<lidar::KeypointDepth> a, b;

  const double t_rectify_kp = MedianMs(runs, [&] { rectified = cam->RectifyPoints(uv); });
  const double t_assoc = MedianMs(runs, [&] { a = rectify.Associate(uv, rectified, points); });
  const double t_total = MedianMs(runs, [&] {
    rectified = cam->RectifyPoints(uv);
    a = rectify.Associate(uv, rectified, points);
  });
  const double t_distort = MedianMs(runs, [&] { b = distort.Associate(uv, {}, points); });

  const auto& sa = rectify.last_stats();
  const auto& sb = distort.last_stats();
  int both = 0, agree = 0;
  for (size_t k = 0; k < uv.size(); ++k) {
    if (!a[k].valid() || !b[k].valid()) continue;
    ++both;
    agree += std::abs(a[k].depth - b[k].depth) <= a[k].sigma + b[k].sigma;
  }
  std::printf("\n== %s: %zu points, %zu keypoints, %d runs (median ms)\n", name, points.size(),
              uv.size(), runs);
  std::printf("  rectify keypoints only (RectifyPoints)        %8.3f ms\n", t_rectify_kp);
  std::printf("  kRectifyKeypoints, rectified given            %8.3f ms\n", t_assoc);
  std::printf("  kRectifyKeypoints incl. rectification (total) %8.3f ms\n", t_total);
  std::printf("  kDistortPoints                                %8.3f ms\n", t_distort);
  std::printf("  ratio distort / rectify (total)               %8.2f x\n", t_distort / t_total);
  std::printf("  points in range and in image: rectify %d, distort %d\n", sa.points_used,
              sb.points_used);
  const Coverage ca = Count(a, uv, 0), cb = Count(b, uv, 0);
  const Coverage la = Count(a, uv, lower_v), lb = Count(b, uv, lower_v);
  std::printf("  coverage all keypoints:   rectify %.3f (%d/%d), distort %.3f (%d/%d)\n",
              ca.fraction(), ca.valid, ca.keypoints, cb.fraction(), cb.valid, cb.keypoints);
  std::printf("  coverage v >= %.0f:        rectify %.3f (%d/%d), distort %.3f (%d/%d)\n", lower_v,
              la.fraction(), la.valid, la.keypoints, lb.fraction(), lb.valid, lb.keypoints);
  std::printf(
      "  rectify: no pixel %d, no points %d, edge %d | distort: no pixel %d, no points "
      "%d, edge %d\n",
      sa.no_pixel, sa.no_points, sa.edge, sb.no_pixel, sb.no_points, sb.edge);
  std::printf("  depth agreement where both valid (|dz| <= sum of sigmas): %d of %d\n", agree,
              both);
}

/// Coverage of the paper's strategy for several window shapes (the sparsity question), over the
/// keypoints with v >= lower_v: share with depth, without any point in the window, rejected as
/// a depth edge.
void WindowSweep(const std::shared_ptr<const camera::VirtualPinhole>& cam,
                 const std::vector<Vec2>& all_uv, const std::vector<Vec3>& points, double lower_v) {
  std::vector<Vec2> uv;
  for (const Vec2& p : all_uv) {
    if (p.y() >= lower_v) uv.push_back(p);
  }
  std::printf(
      "  window (cols x rows), %zu keypoints with v >= %.0f: with depth | no point | "
      "edge | median sigma\n",
      uv.size(), lower_v);
  const int shapes[][2] = {{2, 2}, {2, 3}, {2, 4}, {2, 5}, {1, 3}, {1, 4}, {3, 3}, {3, 5}};
  const auto rectified = cam->RectifyPoints(uv);
  for (const auto& s : shapes) {
    lidar::DepthAssociationOptions o;
    o.window_radius_px = s[0];
    o.window_radius_v_px = s[1];
    lidar::DepthAssociator assoc(cam, o);
    const auto d = assoc.Associate(uv, rectified, points);
    std::vector<double> sigma;
    for (const auto& k : d) {
      if (k.valid()) sigma.push_back(k.sigma);
    }
    std::nth_element(sigma.begin(), sigma.begin() + sigma.size() / 2, sigma.end());
    const auto& st = assoc.last_stats();
    const double n = std::max<double>(1, st.keypoints);
    std::printf("    %d x %2d: %.3f | %.3f | %.3f | %.3f m\n", 2 * s[0] + 1, 2 * s[1] + 1,
                st.valid / n, st.no_points / n, st.edge / n,
                sigma.empty() ? 0 : sigma[sigma.size() / 2]);
  }
}

void Kitti(const std::filesystem::path& root, int runs) {
  const auto sequence = dspslam::io::OpenKittiRaw(root);
  const auto& info = sequence->info();
  const auto frame = sequence->ReadFrame(0);
  const auto scan = sequence->ReadScan(0);
  const auto& lo = *info.settings.lidar;
  std::vector<Vec3> points;
  lidar::DeskewToImage(scan, 0, lo.T_cam_lidar, lidar::CameraMotion{}, scan.t_ns, lo.min_range,
                       lo.max_range, &points);
  cv::Mat grey;
  cv::cvtColor(frame.image, grey, cv::COLOR_BGR2GRAY);
  std::vector<cv::KeyPoint> kps;
  cv::ORB::create(2000)->detect(grey, kps);
  std::vector<Vec2> uv;
  for (const auto& k : kps) uv.emplace_back(k.pt.x, k.pt.y);
  const auto cam = std::make_shared<const camera::VirtualPinhole>(
      std::shared_ptr<const camera::CameraModel>(camera::MakeCamera(info.settings.camera)));
  std::printf("\nKITTI raw %s frame 0: scan %zu points (%zu within LiDAR range)\n",
              root.string().c_str(), scan.points.size(), points.size());
  Compare("KITTI 1242x375 pinhole (rectified camera: both strategies see the same pixels)", cam, uv,
          points, runs, 0.5 * grey.rows);
  WindowSweep(cam, uv, points, 0.5 * grey.rows);
}

void Fisheye(int runs) {
  camera::CameraOptions o;  // the camera tests' fisheye (camera_test_util.h)
  o.type = camera::CameraType::kKannalaBrandt8;
  o.width = 1280;
  o.height = 960;
  o.fx = 380.0;
  o.fy = 379.2;
  o.cx = 642.3;
  o.cy = 478.9;
  o.distortion = {0.05, -0.01, 0.002, -0.0003, 0};
  const std::shared_ptr<const camera::CameraModel> model = camera::MakeCamera(o);
  const auto cam = std::make_shared<const camera::VirtualPinhole>(model);

  // A street: ground, two facades, a far end and behind, parked cars on both sides.
  lidar::test::Scene scene;
  scene.planes = {{Vec3(0, -1, 0), -1.65},
                  {Vec3(1, 0, 0), 7.0},
                  {Vec3(-1, 0, 0), 7.0},
                  {Vec3(0, 0, 1), 70.0},
                  {Vec3(0, 0, -1), 70.0}};
  for (int k = 0; k < 6; ++k) {
    const double z = 6.0 + 9.0 * k;
    scene.boxes.push_back({Vec3(-4.5, 0.15, z), Vec3(-2.7, 1.65, z + 4.3)});
    scene.boxes.push_back({Vec3(2.7, 0.15, z + 4), Vec3(4.5, 1.65, z + 8.3)});
  }
  lidar::test::SpinningLidar sensor;
  sensor.azimuth_steps = 1600;  // 64 × 1600 = 102,400 rays, all hit (closed street)
  sensor.range_noise_m = 0.01;
  const auto T_cam_lidar = lidar::test::KittiLikeTCamLidar();
  const auto scan = sensor.Sweep(scene, lidar::test::Static(T_cam_lidar), 0, 1);
  std::vector<Vec3> points;
  lidar::DeskewToImage(scan, 0, T_cam_lidar, lidar::CameraMotion{}, 0, 1.0, 120.0, &points);

  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(0, o.width - 1), v(0, o.height - 1);
  std::vector<Vec2> uv;
  while (uv.size() < 2000) {
    const Vec2 p(u(rng), v(rng));
    if (cam->source().Unproject(p)) uv.push_back(p);  // inside the lens' valid region
  }
  Compare("synthetic fisheye KB8 1280x960, 64-beam scan", cam, uv, points, runs, 0.5 * o.height);
  // The default virtual pinhole keeps the fisheye's focal length and crops its periphery; a
  // 120° one keeps more of the keypoints (and of the points) in view.
  const auto wide = std::make_shared<const camera::VirtualPinhole>(
      camera::VirtualPinhole::ForFieldOfView(model, 120.0, 1280, 960));
  Compare("same, virtual pinhole 120 deg 1280x960", wide, uv, points, runs, 0.5 * o.height);
  WindowSweep(cam, uv, points, 0.5 * o.height);
  {
    lidar::test::SpinningLidar sparse = sensor;  // a 32-beam unit, +10° to -30° (1.3° apart)
    sparse.beams = 32;
    sparse.elevation_top = 10 * lidar::test::kDeg;
    sparse.elevation_bottom = -30 * lidar::test::kDeg;
    const auto points32 = lidar::test::ToCamera(
        sparse.Sweep(scene, lidar::test::Static(T_cam_lidar), 0, 1), T_cam_lidar);
    std::printf("  same frame, 32-beam scan (%zu points):\n", points32.size());
    WindowSweep(cam, uv, points32, 0.5 * o.height);
  }

  // Section 3: the same sweep taken while moving (per-firing times), moved to the image time.
  lidar::CameraMotion motion;
  motion.twist_per_s << 0.0, 0.0, 10.0, 0.0, 0.3, 0.0;
  std::vector<Vec3> out;
  const double t_moving = MedianMs(runs, [&] {
    out.clear();
    lidar::DeskewToImage(scan, 0, T_cam_lidar, motion, 50'000'000, 1.0, 120.0, &out);
  });
  const double t_static = MedianMs(runs, [&] {
    out.clear();
    lidar::DeskewToImage(scan, 0, T_cam_lidar, lidar::CameraMotion{}, 50'000'000, 1.0, 120.0, &out);
  });
  std::printf(
      "\n== DeskewToImage, %zu points: with motion (1600 firing times) %.3f ms, "
      "without %.3f ms\n",
      scan.points.size(), t_moving, t_static);
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 100;
  std::filesystem::path data;
  if (const char* env = std::getenv("DSPSLAM_SHARED_DATA")) data = env;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--runs") && i + 1 < argc) {
      runs = std::max(1, std::atoi(argv[++i]));
    } else if (!std::strcmp(argv[i], "--data") && i + 1 < argc) {
      data = argv[++i];
    } else {
      std::fprintf(stderr, "usage: %s [--data DIR] [--runs N]\n", argv[0]);
      return 2;
    }
  }
  if (data.empty()) data = "../shared/data";
  cv::setNumThreads(1);
  const auto kitti = data / "kitti_raw_0052_78";
  if (std::filesystem::is_directory(kitti)) {
    Kitti(kitti, runs);
  } else {
    std::printf("KITTI frame not found at %s: skipping section 1 (use --data DIR)\n",
                kitti.string().c_str());
  }
  Fisheye(runs);
  return 0;
}
