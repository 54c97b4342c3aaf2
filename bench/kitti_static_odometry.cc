// The independent check against reality for the KITTI clip (issue 17): the ego motion from the
// LiDAR alone, point-to-plane ICP (eval/lidar_odometry.h), once on the whole scans and once on
// the static structure only: the points of the vehicles removed, found two ways that share no
// code with the SLAM system's tracking:
//   boxes    the classical LiDAR detector's vehicle boxes, grown by 0.5 m;
//   corridor everything above the road (0.3 m over the ground plane fitted to the scan) within
//            ±corridor m of the sensor's x axis: the lanes of the queue, whatever is in them.
// With --trajectory (a run's trajectory.tum) it also prints the run's end point against each.
// With --write-masks DIR it writes, per camera frame, the detector's vehicle boxes of the
// nearest scan projected into the image (the hull of the corners) as 2D detections, for
// `dspslam run --movable-masks DIR`: what keeping the vehicles out of tracking does.
// With --write-reference REF.tum it writes the road-corridor-removed estimate (camera frame of
// scan 0, scan times), for `dspslam eval traj --est T.tum --gt REF.tum`.
// --sequence DIR runs it on a generic sequence (e.g. a simulated one) instead.
//   kitti_static_odometry --kitti-raw ../shared/data/kitti_raw_0052_78 [--trajectory T.tum]
//                         [--corridor 7.5] [--write-masks DIR] [--write-reference REF.tum]
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "camera/camera_model.h"
#include "detect/lidar_detector.h"
#include "eval/lidar_odometry.h"
#include "eval/trajectory_metrics.h"
#include "io/detection_files.h"
#include "io/file_names.h"
#include "io/sequence.h"
#include "io/trajectory_io.h"

namespace {

using dspslam::geometry::SE3;
using dspslam::geometry::Vec3;
namespace fs = std::filesystem;

bool IsVehicle(const std::string& cls) {
  return cls == "car" || cls == "bus" || cls == "truck" || cls == "motorcycle";
}

// Median height of the points within 4–20 m ahead and ±4 m to the side and below the sensor:
// the road surface (the ground of a slow queue is mostly flat over 20 m).
double GroundHeight(const std::vector<Vec3>& points) {
  std::vector<double> z;
  for (const Vec3& p : points) {
    if (p.x() > 4 && p.x() < 20 && std::abs(p.y()) < 4 && p.z() < -1.0) z.push_back(p.z());
  }
  if (z.empty()) return -1.73;  // KITTI's Velodyne height
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  return z[z.size() / 2];
}

struct Estimate {
  std::string name;
  std::vector<SE3> T_c0_ck;  // camera frame of scan 0 → of scan k
  double removed_share = 0;  // of the points, mean over scans
};

void Print(const Estimate& e) {
  const Vec3 t = e.T_c0_ck.back().translation();
  std::printf("  %-28s path %.3f m, end (%.3f %.3f %.3f) m, %4.1f %% of the points removed\n",
              e.name.c_str(), dspslam::eval::PathLength(e.T_c0_ck), t.x(), t.y(), t.z(),
              100 * e.removed_share);
}

}  // namespace

int main(int argc, char** argv) {
  fs::path root, trajectory, masks, reference;
  bool generic = false;
  double corridor = 7.5;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--kitti-raw" || a == "--sequence") {
      root = argv[i + 1];
      generic = a == "--sequence";
    } else if (a == "--trajectory") {
      trajectory = argv[i + 1];
    } else if (a == "--corridor") {
      corridor = std::atof(argv[i + 1]);
    } else if (a == "--write-masks") {
      masks = argv[i + 1];
    } else if (a == "--write-reference") {
      reference = argv[i + 1];
    } else {
      std::fprintf(stderr, "error: unknown option %s\n", a.c_str());
      return 2;
    }
  }
  if (root.empty()) {
    std::fprintf(
        stderr,
        "usage: kitti_static_odometry --kitti-raw DIR | --sequence DIR [--trajectory T.tum] "
        "[--corridor M] [--write-masks DIR] [--write-reference REF.tum]\n");
    return 2;
  }
  const auto sequence =
      generic ? dspslam::io::OpenSequence(root, {}) : dspslam::io::OpenKittiRaw(root);
  const auto& info = sequence->info();
  const SE3 T_cam_lidar = info.settings.lidar->T_cam_lidar;
  const dspslam::detect::LidarDetector detector;

  std::vector<std::vector<dspslam::detect::Detection3D>> scan_boxes;
  std::vector<std::vector<Vec3>> all, no_boxes, no_corridor;
  double share_boxes = 0, share_corridor = 0;
  for (int s = 0; s < info.num_scans(); ++s) {
    const auto scan = sequence->ReadScan(s);
    std::vector<Vec3> points;
    for (const auto& p : scan.points) points.emplace_back(p.x, p.y, p.z);
    const auto boxes = detector.Detect(scan);
    const double ground = GroundHeight(points);
    std::vector<Vec3> a, b;
    for (const Vec3& p : points) {
      bool in_box = false;
      for (const auto& box : boxes) in_box = in_box || (IsVehicle(box.cls) && box.Contains(p, 0.5));
      if (!in_box) a.push_back(p);
      if (!(std::abs(p.y()) < corridor && p.z() > ground + 0.3)) b.push_back(p);
    }
    scan_boxes.push_back(boxes);
    share_boxes += 1.0 - static_cast<double>(a.size()) / points.size();
    share_corridor += 1.0 - static_cast<double>(b.size()) / points.size();
    all.push_back(std::move(points));
    no_boxes.push_back(std::move(a));
    no_corridor.push_back(std::move(b));
  }
  if (!masks.empty()) {
    fs::create_directories(masks);
    const auto camera = dspslam::camera::MakeCamera(info.settings.camera);
    const int w = camera->width(), h = camera->height();
    for (int f = 0; f < info.num_frames(); ++f) {
      int s = 0;  // the nearest scan in time
      for (int k = 1; k < info.num_scans(); ++k) {
        if (std::llabs(info.scan_times_ns[k] - info.frame_times_ns[f]) <
            std::llabs(info.scan_times_ns[s] - info.frame_times_ns[f]))
          s = k;
      }
      std::vector<dspslam::detect::Detection2D> out;
      for (const auto& box : scan_boxes[s]) {
        if (!IsVehicle(box.cls)) continue;
        std::vector<cv::Point> corners;
        const Vec3 half = 0.5 * box.dimensions;
        const Eigen::Matrix3d R = Eigen::AngleAxisd(box.yaw, Vec3::UnitZ()).toRotationMatrix();
        for (int c = 0; c < 8; ++c) {
          const Vec3 local((c & 1 ? 1 : -1) * half.x(), (c & 2 ? 1 : -1) * half.y(),
                           (c & 4 ? 1 : -1) * half.z());
          const Vec3 p_cam = T_cam_lidar * (box.centre + R * local);
          if (p_cam.z() < 0.5) continue;
          if (auto uv = camera->Project(p_cam)) {
            corners.emplace_back(static_cast<int>(std::lround(uv->x())),
                                 static_cast<int>(std::lround(uv->y())));
          }
        }
        if (corners.size() < 3) continue;
        std::vector<cv::Point> hull;
        cv::convexHull(corners, hull);
        dspslam::detect::Detection2D d;
        d.cls = box.cls;
        d.score = 1.0;
        d.mask = cv::Mat::zeros(h, w, CV_8U);
        cv::fillConvexPoly(d.mask, hull, cv::Scalar(255));
        const cv::Rect r = cv::boundingRect(d.mask);
        if (r.area() == 0) continue;
        d.box = cv::Rect2d(r.x, r.y, r.width, r.height);
        out.push_back(std::move(d));
      }
      dspslam::io::WriteDetections2D(masks / dspslam::io::NumberedFileName(f, ".json"), out, w, h,
                                     f, info.frame_times_ns[f]);
    }
    std::printf("wrote %d mask files to %s\n", info.num_frames(), masks.string().c_str());
  }
  const auto to_camera = [&](const std::vector<SE3>& T_l0_lk) {
    std::vector<SE3> out;
    for (const SE3& T : T_l0_lk) out.push_back(T_cam_lidar * T * T_cam_lidar.Inverse());
    return out;
  };
  const double n = info.num_scans();
  const std::vector<Estimate> estimates = {
      {"all points", to_camera(dspslam::eval::LidarOdometry(all, {})), 0},
      {"vehicle boxes removed", to_camera(dspslam::eval::LidarOdometry(no_boxes, {})),
       share_boxes / n},
      {"road corridor removed", to_camera(dspslam::eval::LidarOdometry(no_corridor, {})),
       share_corridor / n}};
  std::printf("%s: %d scans, LiDAR-only ICP in the camera frame of scan 0 (x right, z ahead)\n",
              root.string().c_str(), info.num_scans());
  for (const Estimate& e : estimates) Print(e);
  if (!reference.empty()) {
    // The static-structure estimate (road corridor removed) at the scan times, for eval traj.
    dspslam::io::Trajectory ref;
    for (int k = 0; k < info.num_scans(); ++k) {
      ref.push_back({info.scan_times_ns[k], estimates.back().T_c0_ck[k]});
    }
    dspslam::io::WriteTrajectoryTum(ref, reference);
    std::printf("wrote the road-corridor-removed estimate to %s\n", reference.string().c_str());
  }
  if (!trajectory.empty()) {
    const auto t = dspslam::io::ReadTrajectoryTum(trajectory);
    std::vector<SE3> run;
    for (const auto& p : t) run.push_back(t.front().T_world_body.Inverse() * p.T_world_body);
    const Vec3 end = run.back().translation();
    std::printf("  %-28s path %.3f m, end (%.3f %.3f %.3f) m\n", trajectory.string().c_str(),
                dspslam::eval::PathLength(run), end.x(), end.y(), end.z());
    for (const Estimate& e : estimates) {
      std::printf("    end-point difference to %-22s %.3f m\n", e.name.c_str(),
                  (end - e.T_c0_ck.back().translation()).norm());
    }
  }
  return 0;
}
