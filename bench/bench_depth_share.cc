// Side-by-side figures of a real and a simulated sequence, measured the same way on both
// (bench/README.md "Sweep: realism levels"): per frame, 2000 cv::ORB keypoints, the share that
// gets LiDAR depth (lidar::DepthAssociator, the tracker's strategy and window, on the scan
// nearest in time, not deskewed), and the share of those depth keypoints whose 3D point lies in
// a vehicle box (car, bus, motorcycle) of the classical LiDAR detector on that scan; for a
// simulated sequence also the same share from the ground-truth instance masks. Medians over the
// frames:
//   bench_depth_share (--sequence DIR | --kitti-raw DIR) [--every K]
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "camera/camera_model.h"
#include "camera/virtual_pinhole.h"
#include "detect/lidar_detector.h"
#include "io/file_names.h"
#include "io/sequence.h"
#include "lidar/depth_association.h"
#include "lidar/deskew.h"

namespace {

namespace fs = std::filesystem;
using dspslam::geometry::Vec2;
using dspslam::geometry::Vec3;
namespace camera = dspslam::camera;
namespace lidar = dspslam::lidar;

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

bool IsVehicle(const std::string& cls) {
  return cls == "car" || cls == "bus" || cls == "motorcycle" || cls == "truck";
}

/// Object id → vehicle or not, from a simulated sequence's groundtruth/objects.json.
std::map<int, bool> VehicleIds(const fs::path& seq) {
  std::map<int, bool> ids;
  std::ifstream in(seq / "groundtruth" / "objects.json");
  if (!in) return ids;
  const nlohmann::json j = nlohmann::json::parse(in);
  const nlohmann::json& list = j.is_object() ? j.at("objects") : j;
  for (const auto& o : list) ids[o.at("id").get<int>()] = IsVehicle(o.at("class"));
  return ids;
}

}  // namespace

int main(int argc, char** argv) {
  fs::path root;
  bool kitti = false;
  int every = 1;
  for (int i = 1; i < argc; ++i) {
    if ((!std::strcmp(argv[i], "--sequence") || !std::strcmp(argv[i], "--kitti-raw")) &&
        i + 1 < argc) {
      kitti = !std::strcmp(argv[i], "--kitti-raw");
      root = argv[++i];
    } else if (!std::strcmp(argv[i], "--every") && i + 1 < argc) {
      every = std::max(1, std::atoi(argv[++i]));
    } else {
      std::fprintf(stderr, "usage: %s (--sequence DIR | --kitti-raw DIR) [--every K]\n", argv[0]);
      return 2;
    }
  }
  if (root.empty()) {
    std::fprintf(stderr, "error: give --sequence DIR or --kitti-raw DIR\n");
    return 2;
  }
  cv::setNumThreads(1);
  const auto sequence = kitti ? dspslam::io::OpenKittiRaw(root) : dspslam::io::OpenSequence(root);
  const auto& info = sequence->info();
  if (!info.settings.lidar || info.num_scans() == 0) {
    std::fprintf(stderr, "error: %s has no LiDAR scans\n", root.string().c_str());
    return 1;
  }
  const auto& lo = *info.settings.lidar;
  const auto cam = std::make_shared<const camera::VirtualPinhole>(
      std::shared_ptr<const camera::CameraModel>(camera::MakeCamera(info.settings.camera)));
  lidar::DepthAssociator associator(cam, lidar::DepthAssociationOptions{});
  const dspslam::detect::LidarDetector detector;
  const std::map<int, bool> vehicle_ids = kitti ? std::map<int, bool>{} : VehicleIds(root);
  const fs::path masks = root / "groundtruth" / "masks";
  const dspslam::geometry::SE3 T_lidar_cam = lo.T_cam_lidar.Inverse();
  const int64_t offset_ns = static_cast<int64_t>(std::llround(lo.time_offset_s * 1e9));

  std::vector<double> keypoints, depth_share, vehicle_share, vehicle_share_gt;
  for (int f = 0; f < info.num_frames(); f += every) {
    const int64_t t = info.frame_times_ns[f];
    // The scan nearest in time (camera clock).
    int s = 0;
    for (int k = 1; k < info.num_scans(); ++k) {
      if (std::llabs(info.scan_times_ns[k] + offset_ns - t) <
          std::llabs(info.scan_times_ns[s] + offset_ns - t))
        s = k;
    }
    const auto frame = sequence->ReadFrame(f);
    const auto scan = sequence->ReadScan(s);
    std::vector<Vec3> points;
    lidar::DeskewToImage(scan, offset_ns, lo.T_cam_lidar, lidar::CameraMotion{}, t, lo.min_range,
                         lo.max_range, &points);
    cv::Mat grey = frame.image;
    if (grey.channels() == 3) cv::cvtColor(frame.image, grey, cv::COLOR_BGR2GRAY);
    std::vector<cv::KeyPoint> kps;
    cv::ORB::create(2000)->detect(grey, kps);
    std::vector<Vec2> uv;
    for (const auto& k : kps) uv.emplace_back(k.pt.x, k.pt.y);
    const auto rectified = cam->RectifyPoints(uv);
    const auto depth = associator.Associate(uv, rectified, points);
    const auto boxes = detector.Detect(scan);
    cv::Mat mask;
    if (!vehicle_ids.empty()) {
      mask = cv::imread((masks / dspslam::io::NumberedFileName(f, ".png")).string(),
                        cv::IMREAD_UNCHANGED);
    }
    int with_depth = 0, on_vehicle = 0, on_vehicle_gt = 0;
    for (size_t k = 0; k < uv.size(); ++k) {
      if (!depth[k].valid() || !rectified[k]) continue;
      ++with_depth;
      const auto bearing = cam->pinhole().Unproject(*rectified[k]);
      if (!bearing) continue;
      const Vec3 p_virtual = *bearing / bearing->z() * depth[k].depth;
      const Vec3 p_lidar = T_lidar_cam * (cam->R_virtual_source().transpose() * p_virtual);
      for (const auto& b : boxes) {
        if (IsVehicle(b.cls) && b.Contains(p_lidar, 0.2)) {
          ++on_vehicle;
          break;
        }
      }
      if (!mask.empty()) {
        const int u = std::clamp(static_cast<int>(std::lround(uv[k].x())), 0, mask.cols - 1);
        const int v = std::clamp(static_cast<int>(std::lround(uv[k].y())), 0, mask.rows - 1);
        const auto it = vehicle_ids.find(mask.at<uint16_t>(v, u));
        on_vehicle_gt += it != vehicle_ids.end() && it->second;
      }
    }
    keypoints.push_back(static_cast<double>(uv.size()));
    depth_share.push_back(uv.empty() ? 0.0 : static_cast<double>(with_depth) / uv.size());
    vehicle_share.push_back(with_depth ? static_cast<double>(on_vehicle) / with_depth : 0.0);
    if (!mask.empty())
      vehicle_share_gt.push_back(with_depth ? static_cast<double>(on_vehicle_gt) / with_depth
                                            : 0.0);
  }
  std::printf("%s: %zu frames (every %d)\n", root.string().c_str(), keypoints.size(), every);
  std::printf("  keypoints per frame (median)                      %.0f\n", Median(keypoints));
  std::printf("  share with LiDAR depth (median)                   %.3f\n", Median(depth_share));
  std::printf("  share of depth keypoints on vehicles, LiDAR boxes %.3f\n", Median(vehicle_share));
  if (!vehicle_share_gt.empty()) {
    std::printf("  share of depth keypoints on vehicles, true masks  %.3f\n",
                Median(vehicle_share_gt));
  }
  return 0;
}
