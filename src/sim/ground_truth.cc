#include "sim/ground_truth.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <stdexcept>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "sim/random.h"

namespace dspslam::sim {
namespace {

using json = nlohmann::ordered_json;
using geometry::SE3;

void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  if (!out) core::ThrowInputError(path.string(), "cannot open for writing");
  out << text;
  out.close();
  if (!out) core::ThrowInputError(path.string(), "cannot write");
}

json Matrix16(const SE3& T) {
  const geometry::Mat4 M = T.Matrix();
  json a = json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a.push_back(M(r, c));
  return a;
}

/// Rounds for compact files (1e-6 is far below any useful precision of the boxes).
double R6(double x) { return std::round(x * 1e6) / 1e6; }

std::string Confuse(const std::string& cls) {
  if (cls == "car") return "bus";
  if (cls == "bus") return "car";
  if (cls == "motorcycle") return "pedestrian";
  return "motorcycle";
}

int Poisson(double mean, Rng& rng) {
  if (mean <= 0.0) return 0;
  const double L = std::exp(-mean);
  int k = 0;
  double p = rng.Uniform();
  while (p > L && k < 1000) {
    ++k;
    p *= rng.Uniform();
  }
  return k;
}

const char* kClasses[] = {"car", "bus", "motorcycle", "pedestrian"};

}  // namespace

// ---- detectors ----------------------------------------------------------------------------------

MaskStats ComputeMaskStats(const cv::Mat& mask, int max_id) {
  MaskStats s;
  s.area.assign(max_id + 1, 0);
  std::vector<int> x0(max_id + 1, mask.cols), y0(max_id + 1, mask.rows), x1(max_id + 1, -1),
      y1(max_id + 1, -1);
  for (int y = 0; y < mask.rows; ++y) {
    const uint16_t* row = mask.ptr<uint16_t>(y);
    for (int x = 0; x < mask.cols; ++x) {
      const int id = row[x];
      if (id == 0 || id > max_id) continue;
      ++s.area[id];
      x0[id] = std::min(x0[id], x);
      x1[id] = std::max(x1[id], x);
      y0[id] = std::min(y0[id], y);
      y1[id] = std::max(y1[id], y);
    }
  }
  s.box.resize(max_id + 1);
  for (int id = 0; id <= max_id; ++id) {
    if (s.area[id] > 0)
      s.box[id] = cv::Rect(x0[id], y0[id], x1[id] - x0[id] + 1, y1[id] - y0[id] + 1);
  }
  return s;
}

std::vector<Detection2D> Detect2D(const cv::Mat& mask, const MaskStats& stats,
                                  const std::vector<SimObject>& objects, const DetectorOptions& o,
                                  uint64_t key) {
  std::vector<Detection2D> out;
  const int W = mask.cols, H = mask.rows;
  for (const SimObject& obj : objects) {
    const int id = obj.id;
    if (id >= static_cast<int>(stats.area.size()) || stats.area[id] < o.min_mask_pixels) continue;
    Rng rng = Rng::Stream(key, 0x2d, static_cast<uint64_t>(id));
    if (rng.Uniform() < o.miss_rate) continue;
    Detection2D d;
    d.object_id = id;
    d.cls = ToString(obj.cls);
    if (rng.Uniform() < o.class_confusion) d.cls = Confuse(d.cls);
    int r = o.mask_morph_px;
    if (o.mask_morph_jitter_px > 0)
      r += rng.UniformInt(-o.mask_morph_jitter_px, o.mask_morph_jitter_px);
    const int pad = std::abs(r) + 2;
    const cv::Rect roi =
        (stats.box[id] + cv::Point(-pad, -pad) + cv::Size(2 * pad, 2 * pad)) & cv::Rect(0, 0, W, H);
    cv::Mat m;
    cv::compare(mask(roi), cv::Scalar(id), m, cv::CMP_EQ);
    if (r != 0) {
      const int k = 2 * std::abs(r) + 1;
      const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(k, k));
      if (r > 0)
        cv::dilate(m, m, kernel);
      else
        cv::erode(m, m, kernel);
    }
    std::vector<cv::Point> nz;
    cv::findNonZero(m, nz);
    if (nz.empty()) continue;
    const cv::Rect bb = cv::boundingRect(nz) + roi.tl();
    double x0 = bb.x - 0.5, y0 = bb.y - 0.5, x1 = bb.x + bb.width - 0.5,
           y1 = bb.y + bb.height - 0.5;
    if (o.box_noise > 0.0) {
      const double sw = o.box_noise * bb.width, sh = o.box_noise * bb.height;
      x0 += rng.Normal(0, sw);
      x1 += rng.Normal(0, sw);
      y0 += rng.Normal(0, sh);
      y1 += rng.Normal(0, sh);
      if (x1 < x0) std::swap(x0, x1);
      if (y1 < y0) std::swap(y0, y1);
      x0 = std::clamp(x0, -0.5, W - 0.5);
      x1 = std::clamp(x1, -0.5, W - 0.5);
      y0 = std::clamp(y0, -0.5, H - 0.5);
      y1 = std::clamp(y1, -0.5, H - 0.5);
    }
    d.box = cv::Rect2d(x0, y0, x1 - x0, y1 - y0);
    const double area = static_cast<double>(nz.size());
    d.score = std::clamp(
        0.55 + 0.42 * (1.0 - std::exp(-area / 1500.0)) + rng.Normal(0, o.score_noise), 0.05, 0.999);
    m /= 255;
    d.mask = EncodeRle(m, roi, H, W);
    out.push_back(std::move(d));
  }
  // False positives: blobs with a random class and a low score.
  Rng rng = Rng::Stream(key, 0xf9);
  const int n_fp = Poisson(o.false_positives, rng);
  for (int k = 0; k < n_fp; ++k) {
    const int c = rng.UniformInt(0, 3);
    static const double kAspect[] = {0.6, 0.5, 0.8, 2.4};
    const double bw = rng.Uniform(16.0, std::max(20.0, 0.15 * W));
    const double bh = std::min(bw * kAspect[c], 0.6 * H);
    const int x = static_cast<int>(rng.Uniform(0.0, std::max(1.0, W - bw)));
    const int y = static_cast<int>(rng.Uniform(0.0, std::max(1.0, H - bh)));
    const cv::Rect roi =
        cv::Rect(x, y, std::max(2, static_cast<int>(bw)), std::max(2, static_cast<int>(bh))) &
        cv::Rect(0, 0, W, H);
    if (roi.width < 2 || roi.height < 2) continue;
    cv::Mat m(roi.size(), CV_8UC1, cv::Scalar(0));
    cv::ellipse(m, cv::Point(roi.width / 2, roi.height / 2),
                cv::Size(std::max(1, roi.width / 2 - 1), std::max(1, roi.height / 2 - 1)), 0, 0,
                360, cv::Scalar(1), cv::FILLED);
    Detection2D d;
    d.cls = kClasses[c];
    d.score = rng.Uniform(0.3, 0.7);
    d.box = cv::Rect2d(roi.x - 0.5, roi.y - 0.5, roi.width, roi.height);
    d.mask = EncodeRle(m, roi, H, W);
    d.object_id = 0;
    out.push_back(std::move(d));
  }
  return out;
}

std::vector<Detection3D> Detect3D(const std::vector<uint16_t>& labels,
                                  const std::vector<SimObject>& objects,
                                  const std::vector<SE3>& T_lidar_obj, const DetectorOptions& o,
                                  uint64_t key) {
  std::vector<int> count(objects.size() + 1, 0);
  for (uint16_t l : labels)
    if (l > 0 && l <= objects.size()) ++count[l];
  std::vector<Detection3D> out;
  for (size_t k = 0; k < objects.size(); ++k) {
    const SimObject& obj = objects[k];
    const int n = count[obj.id];
    if (n < o.min_points_3d) continue;
    Rng rng = Rng::Stream(key, 0x3d, static_cast<uint64_t>(obj.id));
    if (rng.Uniform() < o.miss_rate) continue;
    Detection3D d;
    d.object_id = obj.id;
    d.num_points = n;
    d.cls = ToString(obj.cls);
    if (rng.Uniform() < o.class_confusion) d.cls = Confuse(d.cls);
    d.dimensions = obj.dimensions();
    SE3 T = T_lidar_obj[k];
    if (o.size_noise > 0.0) {
      for (int a = 0; a < 3; ++a)
        d.dimensions(a) *= std::max(0.2, 1.0 + rng.Normal(0, o.size_noise));
    }
    if (o.center_noise > 0.0 || o.yaw_noise_deg > 0.0) {
      const Eigen::Vector3d dt(rng.Normal(0, o.center_noise), rng.Normal(0, o.center_noise),
                               rng.Normal(0, 0.3 * o.center_noise));
      const double dyaw = rng.Normal(0, o.yaw_noise_deg * std::numbers::pi / 180.0);
      const geometry::Mat3 Rz =
          Eigen::AngleAxisd(dyaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      T = SE3(Rz * T.rotation(), T.translation() + dt);
    }
    d.T_lidar_obj = T;
    d.score = std::clamp(0.5 + 0.45 * (1.0 - std::exp(-n / 150.0)) + rng.Normal(0, o.score_noise),
                         0.05, 0.999);
    out.push_back(std::move(d));
  }
  Rng rng = Rng::Stream(key, 0xf3);
  const int n_fp = Poisson(o.false_positives_3d, rng);
  for (int k = 0; k < n_fp; ++k) {
    const int c = rng.UniformInt(0, 3);
    static const double kDims[4][3] = {
        {4.4, 1.8, 1.5}, {11.0, 2.5, 3.1}, {2.1, 0.8, 1.2}, {0.6, 0.5, 1.7}};
    Detection3D d;
    d.cls = kClasses[c];
    d.dimensions = Eigen::Vector3d(kDims[c][0], kDims[c][1], kDims[c][2]) * rng.Uniform(0.8, 1.2);
    const double r = rng.Uniform(5.0, 35.0), phi = rng.Uniform(-std::numbers::pi, std::numbers::pi);
    const double yaw = rng.Uniform(-std::numbers::pi, std::numbers::pi);
    d.T_lidar_obj =
        SE3(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix(),
            Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), -1.9 + 0.5 * d.dimensions.z()));
    d.score = rng.Uniform(0.25, 0.6);
    d.num_points = rng.UniformInt(5, 60);
    out.push_back(std::move(d));
  }
  return out;
}

// ---- files --------------------------------------------------------------------------------------

void WriteDetections2D(const std::filesystem::path& path, int frame, int64_t t_ns, int width,
                       int height, const std::vector<Detection2D>& detections) {
  json j;
  j["frame"] = frame;
  j["t_ns"] = t_ns;
  j["width"] = width;
  j["height"] = height;
  json list = json::array();
  for (const Detection2D& d : detections) {
    json e;
    e["class"] = d.cls;
    e["score"] = R6(d.score);
    e["box"] = {R6(d.box.x), R6(d.box.y), R6(d.box.x + d.box.width), R6(d.box.y + d.box.height)};
    e["mask"] = {{"size", {d.mask.height, d.mask.width}}, {"counts", RleToString(d.mask)}};
    e["object_id"] = d.object_id;
    list.push_back(std::move(e));
  }
  j["detections"] = std::move(list);
  WriteText(path, j.dump() + "\n");
}

void WriteDetections3D(const std::filesystem::path& path, int scan, int64_t t_ns,
                       const std::vector<Detection3D>& detections) {
  json j;
  j["scan"] = scan;
  j["t_ns"] = t_ns;
  j["frame"] = "lidar";
  json list = json::array();
  for (const Detection3D& d : detections) {
    json e;
    e["class"] = d.cls;
    e["score"] = R6(d.score);
    const auto& t = d.T_lidar_obj.translation();
    e["center"] = {R6(t.x()), R6(t.y()), R6(t.z())};
    e["dimensions"] = {R6(d.dimensions.x()), R6(d.dimensions.y()), R6(d.dimensions.z())};
    const auto& R = d.T_lidar_obj.rotation();
    e["yaw"] = R6(std::atan2(R(1, 0), R(0, 0)));
    json T = json::array();
    const geometry::Mat4 M = d.T_lidar_obj.Matrix();
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) T.push_back(R6(M(r, c)));
    e["T_lidar_obj"] = std::move(T);
    e["num_points"] = d.num_points;
    e["object_id"] = d.object_id;
    list.push_back(std::move(e));
  }
  j["detections"] = std::move(list);
  WriteText(path, j.dump() + "\n");
}

void WriteMask(const std::filesystem::path& path, const cv::Mat& mask) {
  bool ok = false;
  try {
    ok = cv::imwrite(path.string(), mask);
  } catch (const cv::Exception& e) {
    core::ThrowInputError(path.string(), "cannot write the mask: " + e.err);
  }
  if (!ok) core::ThrowInputError(path.string(), "cannot write the mask");
}

void WriteLabels(const std::filesystem::path& path, const std::vector<uint16_t>& labels) {
  std::string bytes(labels.size() * 2, '\0');
  for (size_t i = 0; i < labels.size(); ++i) {
    bytes[2 * i] = static_cast<char>(labels[i] & 0xff);
    bytes[2 * i + 1] = static_cast<char>(labels[i] >> 8);
  }
  WriteText(path, bytes);
}

void WriteObjectsJson(const std::filesystem::path& path, const std::vector<SimObject>& objects,
                      const std::vector<ObjectStats>& stats, const std::vector<int64_t>& times_ns,
                      const std::vector<double>& route_times, int64_t time_origin_ns) {
  json j;
  j["format_version"] = 1;
  j["frame"] = "world (x east, y north, z up, metres); object frames: DESIGN §5";
  j["time_origin_ns"] = time_origin_ns;
  json list = json::array();
  for (size_t k = 0; k < objects.size(); ++k) {
    const SimObject& o = objects[k];
    const shape::ShapeFamily& family = shape::FamilyByName(ToString(o.cls));
    json e;
    e["id"] = o.id;
    e["class"] = ToString(o.cls);
    e["family"] = family.name();
    json params;
    json vec = json::array();
    for (int i = 0; i < family.num_parameters(); ++i) {
      params[family.parameter_specs()[i].name] = o.params(i);
      vec.push_back(o.params(i));
    }
    e["params"] = std::move(params);
    e["param_vector"] = std::move(vec);
    const Eigen::Vector3d dims = o.dimensions();
    e["dimensions"] = {dims.x(), dims.y(), dims.z()};
    e["mesh"] = "meshes/" + std::to_string(o.id) + ".ply";
    e["placement"] = o.placement;
    e["moving"] = o.motion.moving;
    e["T_world_obj"] = Matrix16(o.T_world_obj);
    if (o.motion.moving) {
      const auto ns = [&](double t) {
        return time_origin_ns + static_cast<int64_t>(std::llround(t * 1e9));
      };
      if (o.motion.path) {
        e["motion"] = {{"type", "along the streets (see trajectory)"}};
      } else {
        e["motion"] = {
            {"type", "straight, trapezoidal speed (15 % ramps)"},
            {"start", {o.motion.start.x(), o.motion.start.y(), o.motion.start.z()}},
            {"direction", {o.motion.direction.x(), o.motion.direction.y(), o.motion.direction.z()}},
            {"distance", o.motion.distance},
            {"t0_ns", ns(o.motion.t0)},
            {"t1_ns", ns(o.motion.t1)}};
      }
      json traj = json::array();
      for (size_t i = 0; i < times_ns.size(); ++i) {
        traj.push_back(
            {{"t_ns", times_ns[i]}, {"T_world_obj", Matrix16(o.PoseAt(route_times[i]))}});
      }
      e["trajectory"] = std::move(traj);
    }
    const ObjectStats& s = stats[k];
    e["stats"] = {{"frames_visible", s.frames_visible},
                  {"max_pixels", s.max_pixels},
                  {"scans_with_points", s.scans_with_points},
                  {"max_points", s.max_points},
                  {"min_distance_to_route", R6(s.min_distance)}};
    list.push_back(std::move(e));
  }
  j["objects"] = std::move(list);
  WriteText(path, j.dump(1) + "\n");
}

}  // namespace dspslam::sim
