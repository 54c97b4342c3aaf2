// Runs the classical LiDAR detector (detect::LidarDetector) on KITTI velodyne scans and draws its
// boxes, to look at what it does on real data: the camera image (image_02) with the boxes
// projected through P2 · R0_rect · Tr_velo_to_cam, above a bird's-eye view of the scan (points
// shaded by height above the fitted ground, boxes with their class and score).
//   render_detections --sequence DIR --frame N --out FILE.png [--scale PX_PER_M]
// DIR holds calib.txt, image_02/data/*.png and velodyne_points/data/*.bin (a KITTI raw drive).
// The boxes are also listed on stdout (class, score, centre, size, yaw).
#include <array>
#include <cstdio>
#include <map>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "detect/lidar_detector.h"
#include "io/kitti_calib.h"
#include "io/lidar_bin.h"

#include <spdlog/spdlog.h>

using namespace dspslam;

namespace {

const std::map<std::string, cv::Scalar> kColour = {{"car", {60, 180, 255}},
                                                   {"bus", {80, 80, 255}},
                                                   {"motorcycle", {255, 160, 60}},
                                                   {"pedestrian", {120, 255, 120}}};

cv::Scalar ColourOf(const std::string& cls) {
  const auto it = kColour.find(cls);
  return it == kColour.end() ? cv::Scalar(255, 255, 255) : it->second;
}

/// The 8 corners of a box (LiDAR frame): bottom four counter-clockwise, then the top four.
std::array<geometry::Vec3, 8> Corners(const detect::Detection3D& d) {
  const std::vector<geometry::Vec2> f = d.FootprintCorners();
  std::array<geometry::Vec3, 8> c;
  for (int i = 0; i < 4; ++i) {
    c[i] = geometry::Vec3(f[i].x(), f[i].y(), d.centre.z() - 0.5 * d.dimensions.z());
    c[i + 4] = geometry::Vec3(f[i].x(), f[i].y(), d.centre.z() + 0.5 * d.dimensions.z());
  }
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> a;
  for (int i = 1; i + 1 < argc; i += 2) a[argv[i]] = argv[i + 1];
  if (!a.count("--sequence") || !a.count("--out")) {
    std::fprintf(
        stderr,
        "usage: render_detections --sequence DIR --frame N --out FILE.png [--scale PX_PER_M]\n");
    return 2;
  }
  const std::filesystem::path dir = a["--sequence"];
  if (a.count("--log-level")) spdlog::set_level(spdlog::level::from_str(a["--log-level"]));
  const int frame = a.count("--frame") ? std::stoi(a["--frame"]) : 0;
  char name[32];
  std::snprintf(name, sizeof(name), "%010d", frame);

  const io::KittiCalib calib = io::ReadKittiCalibTxt(dir / "calib.txt");
  const io::Mat34 P2 = *calib.P[2];
  geometry::Mat4 R0 = geometry::Mat4::Identity();
  R0.topLeftCorner<3, 3>() = calib.R0_rect;
  const io::Mat34 P_velo = P2 * R0 * *calib.T_cam0_velo;

  std::vector<geometry::Vec3> points;
  for (const lidar::LidarPoint& p : io::ReadLidarBin(
           dir / "velodyne_points/data" / (std::string(name) + ".bin"), io::kKittiFloatsPerPoint)) {
    points.emplace_back(p.x, p.y, p.z);
  }
  const detect::LidarDetector detector;
  detect::LidarDetectorStats stats;
  const std::vector<detect::Detection3D> boxes = detector.Detect(points, {}, &stats);
  std::printf("frame %d: %d points, %d ground, %d clusters, %d boxes", frame, stats.input_points,
              stats.ground_points, stats.clusters, stats.boxes);
  if (stats.plane) {
    std::printf(", ground z = %.3f x + %.3f y + %.3f", stats.plane->a, stats.plane->b,
                stats.plane->c);
  }
  if (stats.ceiling) {
    std::printf(", top of view z = %.3f + %.4f r (%d bins)", stats.ceiling->z0,
                stats.ceiling->slope, stats.ceiling->touching_bins);
  }
  std::printf(", %.1f points per square degree\n", stats.point_density);
  for (const detect::Detection3D& d : boxes) {
    std::printf("  %-10s %.2f  centre %6.2f %6.2f %5.2f  lwh %5.2f %4.2f %4.2f  yaw %6.1f\n",
                d.cls.c_str(), d.score, d.centre.x(), d.centre.y(), d.centre.z(), d.dimensions.x(),
                d.dimensions.y(), d.dimensions.z(), d.yaw * 180.0 / 3.14159265);
  }

  // Camera view.
  cv::Mat image =
      cv::imread((dir / "image_02/data" / (std::string(name) + ".png")).string(), cv::IMREAD_COLOR);
  if (image.empty()) {
    std::fprintf(stderr, "no image for frame %d in %s\n", frame, dir.c_str());
    return 2;
  }
  auto project = [&](const geometry::Vec3& p) -> std::optional<cv::Point2d> {
    const geometry::Vec3 h = P_velo * p.homogeneous();
    if (h.z() < 0.5) return std::nullopt;
    return cv::Point2d(h.x() / h.z(), h.y() / h.z());
  };
  static const int kEdges[12][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {5, 6},
                                    {6, 7}, {7, 4}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  for (const detect::Detection3D& d : boxes) {
    const auto c = Corners(d);
    for (const auto& e : kEdges) {
      const auto p = project(c[e[0]]), q = project(c[e[1]]);
      if (p && q) cv::line(image, *p, *q, ColourOf(d.cls), 2, cv::LINE_AA);
    }
    if (const auto p = project(c[4])) {
      char label[64];
      std::snprintf(label, sizeof(label), "%s %.2f", d.cls.c_str(), d.score);
      cv::putText(image, label, *p + cv::Point2d(0, -4), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                  ColourOf(d.cls), 1, cv::LINE_AA);
    }
  }

  // Bird's-eye view: x forward up the image, y left to the left; 800 px tall (50 m ahead at the
  // default --scale of 16 px per metre).
  const double scale = a.count("--scale") ? std::stod(a["--scale"]) : 16.0;
  const int bw = image.cols, bh = 800;
  cv::Mat bev(bh, bw, CV_8UC3, cv::Scalar(0, 0, 0));
  auto to_bev = [&](double x, double y) {
    return cv::Point2d(0.5 * bw - y * scale, bh - x * scale);
  };
  for (int r = 5; r <= 50; r += 5) {
    cv::circle(bev, to_bev(0, 0), static_cast<int>(r * scale), cv::Scalar(50, 50, 50), 1);
  }
  const detect::GroundPlane plane = stats.plane.value_or(detect::GroundPlane{});
  for (const geometry::Vec3& p : points) {
    const double h = plane.HeightAbove(p);
    const cv::Point2d q = to_bev(p.x(), p.y());
    if (q.x < 0 || q.y < 0 || q.x >= bw || q.y >= bh) continue;
    // Ground dark grey; objects from blue (low) to red (4 m); above 4 m magenta.
    cv::Vec3b c(70, 70, 70);
    if (h > 4.0) {
      c = cv::Vec3b(200, 0, 200);
    } else if (h > detector.options().ground_threshold) {
      const double t = std::clamp(h / 4.0, 0.0, 1.0);
      c = cv::Vec3b(static_cast<uchar>(255 * (1 - t)), 200, static_cast<uchar>(255 * t));
    }
    bev.at<cv::Vec3b>(static_cast<int>(q.y), static_cast<int>(q.x)) = c;
  }
  for (const detect::Detection3D& d : boxes) {
    const std::vector<geometry::Vec2> f = d.FootprintCorners();
    for (int i = 0; i < 4; ++i) {
      cv::line(bev, to_bev(f[i].x(), f[i].y()), to_bev(f[(i + 1) % 4].x(), f[(i + 1) % 4].y()),
               ColourOf(d.cls), 2, cv::LINE_AA);
    }
    char label[64];
    std::snprintf(label, sizeof(label), "%s %.2f h%.1f", d.cls.c_str(), d.score, d.dimensions.z());
    cv::putText(bev, label, to_bev(d.centre.x(), d.centre.y()) + cv::Point2d(8, 0),
                cv::FONT_HERSHEY_SIMPLEX, 0.4, ColourOf(d.cls), 1, cv::LINE_AA);
  }
  cv::Mat out;
  cv::vconcat(image, bev, out);
  if (!cv::imwrite(a["--out"], out)) {
    std::fprintf(stderr, "cannot write %s\n", a["--out"].c_str());
    return 2;
  }
  return 0;
}
