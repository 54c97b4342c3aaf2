// The classical LiDAR detector (src/detect/lidar_detector.h) measured on simulated sequences:
// the tiny preset with several seeds, every scan, against groundtruth/objects.json (object poses
// at the scan time, taken into the LiDAR frame with groundtruth/lidar_poses_tum.txt). A
// detection is a true positive when its class is right and its bird's-eye-view IoU with an
// unmatched object is at least 0.5 (greedy, best score first). Objects count when the scan has
// at least 10 points on them (the simulated 3D detector's threshold) and they lie within the
// detector's range; detections on objects with fewer points are ignored, not false positives.
// The detector lives in `detect`, which may not use `sim`, hence this test sits in the app.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/files.h"
#include "detect/lidar_detector.h"
#include "io/lidar_bin.h"
#include "io/trajectory_io.h"
#include "sim/presets.h"
#include "sim/simulator.h"
#include "testing/test_support.h"

namespace dspslam {
namespace {

using geometry::SE3;
using geometry::Vec3;

const std::vector<std::string> kClasses = {"car", "bus", "motorcycle", "pedestrian"};

SE3 FromRowMajor(const nlohmann::json& a) {
  geometry::Mat4 M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = a.at(4 * r + c).get<double>();
  return SE3::FromMatrix(M);
}

struct GtObject {
  int id = 0;
  std::string cls;
  Vec3 dimensions;
  SE3 T_world_obj;                    ///< at rest
  std::map<int64_t, SE3> trajectory;  ///< moving objects: pose at every frame and scan time
  SE3 PoseAt(int64_t t_ns) const {
    if (trajectory.empty()) return T_world_obj;
    auto it = trajectory.lower_bound(t_ns);
    if (it == trajectory.end()) --it;
    return it->second;
  }
};

std::vector<GtObject> ReadObjects(const std::filesystem::path& file) {
  const nlohmann::json j = nlohmann::json::parse(core::ReadFileToString(file));
  std::vector<GtObject> out;
  for (const nlohmann::json& o : j.at("objects")) {
    GtObject g;
    g.id = o.at("id").get<int>();
    g.cls = o.at("class").get<std::string>();
    const auto& d = o.at("dimensions");
    g.dimensions = Vec3(d[0].get<double>(), d[1].get<double>(), d[2].get<double>());
    g.T_world_obj = FromRowMajor(o.at("T_world_obj"));
    if (o.contains("trajectory")) {
      for (const nlohmann::json& s : o["trajectory"]) {
        g.trajectory[s.at("t_ns").get<int64_t>()] = FromRowMajor(s.at("T_world_obj"));
      }
    }
    out.push_back(std::move(g));
  }
  return out;
}

std::vector<uint16_t> ReadLabels(const std::filesystem::path& file) {
  const std::string bytes = core::ReadFileToString(file);
  std::vector<uint16_t> labels(bytes.size() / 2);
  for (size_t i = 0; i < labels.size(); ++i) {
    labels[i] = static_cast<uint16_t>(static_cast<uint8_t>(bytes[2 * i]) |
                                      (static_cast<uint8_t>(bytes[2 * i + 1]) << 8));
  }
  return labels;
}

struct ClassTally {
  int objects = 0, tp = 0, fp = 0, confused = 0;
  double centre_err = 0, yaw_err_deg = 0, length_err = 0, width_err = 0, height_err = 0;
};

struct Tally {
  std::map<std::string, ClassTally> per_class;
  int scans = 0;
  double ms_total = 0, ms_max = 0;
  double points_total = 0;
};

/// Runs the detector on every scan of a simulated sequence and scores it.
void Evaluate(sim::Simulator& simulator, const std::filesystem::path& root, bool deskew,
              const detect::LidarDetector& detector, Tally* tally) {
  const std::vector<GtObject> objects = ReadObjects(root / "groundtruth" / "objects.json");
  const io::Trajectory lidar_poses =
      io::ReadTrajectoryTum(root / "groundtruth" / "lidar_poses_tum.txt");
  std::ifstream list(root / "lidar" / "timestamps.txt");
  std::string line;
  int scan = 0;
  while (std::getline(list, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    int64_t t_ns = 0;
    std::string name;
    fields >> t_ns >> name;
    const std::vector<lidar::LidarPoint> points =
        io::ReadLidarBin(root / "lidar" / "scans" / name, io::kGenericFloatsPerPoint);
    char label_name[32];
    std::snprintf(label_name, sizeof(label_name), "%06d.bin", scan);
    const std::vector<uint16_t> labels =
        ReadLabels(root / "groundtruth" / "lidar_labels" / label_name);
    EXPECT_EQ(labels.size(), points.size());
    // Points are measured in the LiDAR frame of their own firing time; deskewing moves them to
    // the frame at the scan time with the true ego motion (the system uses its motion model).
    const double t_route = simulator.scan_times()[scan];
    const SE3 T_ref_world = simulator.LidarPose(t_route).Inverse();
    std::vector<Vec3> xyz;
    xyz.reserve(points.size());
    for (const lidar::LidarPoint& p : points) {
      const Vec3 v(p.x, p.y, p.z);
      xyz.push_back(deskew ? T_ref_world * (simulator.LidarPose(t_route + p.time_offset) * v) : v);
    }
    detect::LidarDetectorStats stats;
    const std::vector<detect::Detection3D> dets = detector.Detect(xyz, {}, &stats);
    const double ms = stats.ground_ms + stats.cluster_ms + stats.fit_ms;
    tally->ms_total += ms;
    tally->ms_max = std::max(tally->ms_max, ms);
    tally->points_total += static_cast<double>(points.size());
    ++tally->scans;

    // Ground truth in the LiDAR frame at the scan time.
    const io::StampedPose* pose = &lidar_poses.front();
    for (const io::StampedPose& p : lidar_poses) {
      if (std::llabs(p.t_ns - t_ns) < std::llabs(pose->t_ns - t_ns)) pose = &p;
    }
    const SE3 T_lidar_world = pose->T_world_body.Inverse();
    std::map<int, int> count;
    for (uint16_t l : labels) ++count[l];
    std::vector<detect::Detection3D> truth;
    std::vector<bool> evaluable;
    for (const GtObject& o : objects) {
      const SE3 T = T_lidar_world * o.PoseAt(t_ns);
      detect::Detection3D d;
      d.cls = o.cls;
      d.centre = T.translation();
      d.dimensions = o.dimensions;
      d.yaw = std::atan2(T.rotation()(1, 0), T.rotation()(0, 0));
      d.source_id = o.id;
      const bool ok = count[o.id] >= 10 && d.centre.head<2>().norm() < detector.options().max_range;
      truth.push_back(d);
      evaluable.push_back(ok);
      if (ok) ++tally->per_class[o.cls].objects;
    }
    std::vector<bool> matched(truth.size(), false);
    for (const detect::Detection3D& d : dets) {  // best score first
      int best = -1;
      double best_iou = 0.5;
      bool ignore = false, other_class = false;
      for (size_t k = 0; k < truth.size(); ++k) {
        const double iou = detect::BevIoU(d, truth[k]);
        if (iou < 0.5) continue;
        if (truth[k].cls != d.cls) {
          other_class = true;
        } else if (!evaluable[k]) {
          ignore = true;
        } else if (!matched[k] && iou >= best_iou) {
          best_iou = iou;
          best = static_cast<int>(k);
        }
      }
      ClassTally& c = tally->per_class[d.cls];
      if (best >= 0) {
        matched[best] = true;
        const detect::Detection3D& t = truth[best];
        ++c.tp;
        c.centre_err += (d.centre.head<2>() - t.centre.head<2>()).norm();
        c.yaw_err_deg +=
            std::abs(std::remainder(d.yaw - t.yaw, std::numbers::pi)) * 180 / std::numbers::pi;
        c.length_err += std::abs(d.dimensions.x() - t.dimensions.x());
        c.width_err += std::abs(d.dimensions.y() - t.dimensions.y());
        c.height_err += std::abs(d.dimensions.z() - t.dimensions.z());
      } else if (!ignore) {
        if (std::getenv("DSPSLAM_DETECT_EVAL_VERBOSE") && deskew) {
          double near = 1e9;
          int near_id = 0;
          for (const auto& t : truth) {
            const double dist = (t.centre - d.centre).head<2>().norm();
            if (dist < near) {
              near = dist;
              near_id = t.source_id;
            }
          }
          std::printf("fp %s %.2f at %.1f %.1f size %.2f %.2f %.2f nearest object %d at %.1f m\n",
                      d.cls.c_str(), d.score, d.centre.x(), d.centre.y(), d.dimensions.x(),
                      d.dimensions.y(), d.dimensions.z(), near_id, near);
        }
        ++c.fp;
        c.confused += other_class;
      }
    }
    if (std::getenv("DSPSLAM_DETECT_EVAL_VERBOSE") && deskew) {
      for (size_t k = 0; k < truth.size(); ++k) {
        if (!evaluable[k] || matched[k]) continue;
        double best = 0;
        const detect::Detection3D* near = nullptr;
        for (const auto& d : dets) {
          if ((d.centre - truth[k].centre).head<2>().norm() < 3 &&
              (!near ||
               (d.centre - truth[k].centre).norm() < (near->centre - truth[k].centre).norm())) {
            near = &d;
            best = detect::BevIoU(d, truth[k]);
          }
        }
        std::printf("miss %s id %d pts %d at %.1f %.1f size %.2f %.2f %.2f", truth[k].cls.c_str(),
                    truth[k].source_id, count[truth[k].source_id], truth[k].centre.x(),
                    truth[k].centre.y(), truth[k].dimensions.x(), truth[k].dimensions.y(),
                    truth[k].dimensions.z());
        if (near) {
          std::printf(" | near %s %.2f iou %.2f size %.2f %.2f %.2f\n", near->cls.c_str(),
                      near->score, best, near->dimensions.x(), near->dimensions.y(),
                      near->dimensions.z());
        } else {
          std::printf(" | none\n");
        }
      }
    }
    ++scan;
  }
  EXPECT_EQ(scan, static_cast<int>(simulator.scan_times().size()));
}

void Print(const char* title, const Tally& t) {
  std::printf("\n%s: %d scans, %.0f points per scan, detector %.2f ms mean, %.2f ms max\n", title,
              t.scans, t.points_total / std::max(1, t.scans), t.ms_total / std::max(1, t.scans),
              t.ms_max);
  std::printf("%-11s %7s %4s %4s %7s %9s %9s %8s %7s %7s %7s %7s\n", "class", "objects", "TP", "FP",
              "(class)", "recall", "precision", "centre", "yaw", "dl", "dw", "dh");
  for (const std::string& cls : kClasses) {
    const auto it = t.per_class.find(cls);
    if (it == t.per_class.end()) continue;
    const ClassTally& c = it->second;
    const double n = std::max(1, c.tp);
    std::printf("%-11s %7d %4d %4d %7d %9.3f %9.3f %7.2fm %6.1f° %6.2fm %6.2fm %6.2fm\n",
                cls.c_str(), c.objects, c.tp, c.fp, c.confused,
                c.objects ? double(c.tp) / c.objects : 0.0,
                c.tp + c.fp ? double(c.tp) / (c.tp + c.fp) : 0.0, c.centre_err / n,
                c.yaw_err_deg / n, c.length_err / n, c.width_err / n, c.height_err / n);
  }
}

double Recall(const Tally& t, const std::string& cls) {
  const ClassTally& c = t.per_class.at(cls);
  return c.objects ? double(c.tp) / c.objects : 0.0;
}
double Precision(const Tally& t, const std::string& cls) {
  const ClassTally& c = t.per_class.at(cls);
  return c.tp + c.fp ? double(c.tp) / (c.tp + c.fp) : 1.0;
}

TEST(DetectEval, TinyPresetSeeds) {
  testing::TempDir dir;
  const detect::LidarDetector detector;
  Tally raw, deskewed;
  for (uint64_t seed : {1, 2, 3, 7}) {
    sim::SimOptions o = sim::MakePreset("tiny", seed);
    o.threads = 2;
    sim::Simulator simulator(o);
    const std::filesystem::path root = dir.path() / ("tiny_" + std::to_string(seed));
    simulator.Run(root);
    Evaluate(simulator, root, false, detector, &raw);
    Evaluate(simulator, root, true, detector, &deskewed);
  }
  Print("tiny preset, seeds 1 2 3 7, raw (motion-distorted) scans", raw);
  Print("tiny preset, seeds 1 2 3 7, deskewed with the true ego motion", deskewed);

  // Measured (deskewed / raw): car recall 0.950 / 0.958, precision 0.487 / 0.489; bus 0.938 /
  // 0.938, 0.405 / 0.424; motorcycle 0.589 / 0.384, 0.192 / 0.128; pedestrian 0.347 / 0.175,
  // 0.247 / 0.125. Simulator and detector are deterministic, so the bounds only leave room for
  // later tuning: 0.05 below each figure, about 6 of the 120 car and 4 of the 80 bus
  // object-scans. The low precisions are mostly boxes on pedestrians and motorcycles that miss
  // IoU 0.5 (set DSPSLAM_DETECT_EVAL_VERBOSE=1 to list misses and false positives) and façade
  // fragments far off the road taken for cars.
  EXPECT_GE(Recall(deskewed, "car"), 0.90);
  EXPECT_GE(Precision(deskewed, "car"), 0.43);
  EXPECT_GE(Recall(deskewed, "bus"), 0.88);
  EXPECT_GE(Precision(deskewed, "bus"), 0.35);
  EXPECT_GE(Recall(deskewed, "motorcycle"), 0.53);
  EXPECT_GE(Recall(deskewed, "pedestrian"), 0.29);
  EXPECT_GE(Recall(raw, "car"), 0.90);
  EXPECT_GE(Recall(raw, "bus"), 0.88);
}

}  // namespace
}  // namespace dspslam
