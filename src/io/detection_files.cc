#include "io/detection_files.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/files.h"
#include "io/coco_rle.h"
#include "io/text_lines.h"

namespace dspslam::io {
namespace {

using json = nlohmann::json;
using ordered_json = nlohmann::ordered_json;
namespace fs = std::filesystem;

[[noreturn]] void Fail(const fs::path& path, const std::string& field, const std::string& what) {
  core::ThrowInputError(path.string() + ": " + field, what);
}

json ParseJsonFile(const fs::path& path, const std::string& text) {
  try {
    return json::parse(text);
  } catch (const json::exception& e) {
    core::ThrowInputError(path.string(), std::string("not valid JSON: ") + e.what());
  }
}

/// The detection list: the "detections" array of an object, or a bare top-level array (some
/// exporters write just the list).
const json& DetectionList(const fs::path& path, const json& root) {
  if (root.is_array()) return root;
  if (!root.is_object()) {
    Fail(path, "top level", "expected an object {\"detections\": [...]} or an array");
  }
  const auto it = root.find("detections");
  if (it == root.end() || !it->is_array()) {
    Fail(path, "detections", "expected an array of detections");
  }
  return *it;
}

double FiniteNumber(const fs::path& path, const std::string& field, const json& v) {
  if (!v.is_number()) Fail(path, field, "expected a number, got " + v.dump());
  const double x = v.get<double>();
  if (!std::isfinite(x)) Fail(path, field, "expected a finite number");
  return x;
}

std::string NonEmptyString(const fs::path& path, const std::string& field, const json& d,
                           const char* key) {
  const auto it = d.find(key);
  if (it == d.end() || !it->is_string() || it->get<std::string>().empty()) {
    Fail(path, field + "." + key, "expected a non-empty string (the class name, e.g. \"car\")");
  }
  return it->get<std::string>();
}

double Score(const fs::path& path, const std::string& field, const json& d) {
  const auto it = d.find("score");
  if (it == d.end()) Fail(path, field + ".score", "missing: expected a number in [0, 1]");
  const double s = FiniteNumber(path, field + ".score", *it);
  if (s < 0.0 || s > 1.0) {
    Fail(path, field + ".score", "expected a number in [0, 1], got " + it->dump());
  }
  return s;
}

int SourceId(const fs::path& path, const std::string& field, const json& d) {
  const auto it = d.find("object_id");
  if (it == d.end()) return 0;
  if (!it->is_number_integer() || it->get<int64_t>() < 0 ||
      it->get<int64_t>() > std::numeric_limits<int>::max()) {
    Fail(path, field + ".object_id", "expected a non-negative integer, got " + it->dump());
  }
  return it->get<int>();
}

template <int N>
Eigen::Matrix<double, N, 1> NumberArray(const fs::path& path, const std::string& field,
                                        const json& d, const char* key, const char* meaning) {
  const auto it = d.find(key);
  if (it == d.end() || !it->is_array() || it->size() != N) {
    Fail(path, field + "." + key, "expected " + std::to_string(N) + " numbers " + meaning);
  }
  Eigen::Matrix<double, N, 1> v;
  for (int i = 0; i < N; ++i) {
    v(i) = FiniteNumber(path, field + "." + key + "[" + std::to_string(i) + "]", (*it)[i]);
  }
  return v;
}

/// A mask {"size": [h, w], "counts": "<compressed>" | [runs...]} as a CV_8U 0/255 image.
cv::Mat ReadMask(const fs::path& path, const std::string& field, const json& m, int width,
                 int height) {
  const std::string f = field + ".mask";
  if (!m.is_object()) Fail(path, f, "expected {\"size\": [h, w], \"counts\": ...} (COCO RLE)");
  const auto size = m.find("size");
  if (size == m.end() || !size->is_array() || size->size() != 2 ||
      !(*size)[0].is_number_integer() || !(*size)[1].is_number_integer()) {
    Fail(path, f + ".size", "expected [height, width] as two integers");
  }
  const int64_t h = (*size)[0].get<int64_t>(), w = (*size)[1].get<int64_t>();
  if (h != height || w != width) {
    Fail(path, f + ".size",
         "[" + std::to_string(h) + ", " + std::to_string(w) + "] differs from the image size [" +
             std::to_string(height) + ", " + std::to_string(width) + "] ([height, width])");
  }
  const auto counts = m.find("counts");
  if (counts == m.end()) Fail(path, f + ".counts", "missing: expected a COCO RLE string or array");
  std::optional<Rle> rle;
  if (counts->is_string()) {
    rle = RleFromString(counts->get<std::string>(), height, width);
    if (!rle) {
      Fail(path, f + ".counts",
           "malformed compressed COCO RLE, or its runs do not add up to height × width = " +
               std::to_string(h * w));
    }
  } else if (counts->is_array()) {
    // pycocotools' uncompressed form: the runs themselves.
    Rle r{height, width, {}};
    int64_t sum = 0;
    for (size_t i = 0; i < counts->size(); ++i) {
      const json& c = (*counts)[i];
      if (!c.is_number_integer() || c.get<int64_t>() < 0 || c.get<int64_t>() > h * w) {
        Fail(path, f + ".counts[" + std::to_string(i) + "]",
             "expected a run length in [0, height × width], got " + c.dump());
      }
      r.counts.push_back(static_cast<uint32_t>(c.get<int64_t>()));
      sum += c.get<int64_t>();
    }
    if (sum != h * w) {
      Fail(path, f + ".counts",
           "the runs add up to " + std::to_string(sum) +
               ", expected height × width = " + std::to_string(h * w));
    }
    rle = std::move(r);
  } else {
    Fail(path, f + ".counts", "expected a COCO RLE string or an array of run lengths");
  }
  cv::Mat mask = DecodeRle(*rle);
  mask *= 255;
  return mask;
}

void CheckImageSize(const fs::path& path, const json& root, const char* key, int expected) {
  if (!root.is_object()) return;
  const auto it = root.find(key);
  if (it == root.end()) return;
  if (!it->is_number_integer() || it->get<int64_t>() != expected) {
    Fail(path, key,
         it->dump() + " differs from the image " + key + " " + std::to_string(expected) +
             " the detections are read for");
  }
}

/// Rounds for compact files (1e-6 px / m / rad is far below any useful precision).
double R6(double x) { return std::round(x * 1e6) / 1e6; }

Rle EncodeMask(const cv::Mat& mask) {
  std::vector<cv::Point> nz;
  cv::findNonZero(mask, nz);
  if (nz.empty()) {
    return Rle{mask.rows, mask.cols, {static_cast<uint32_t>(mask.total())}};
  }
  // Encoding only the bounding box of the foreground is much faster for small instances.
  const cv::Rect roi = cv::boundingRect(nz);
  return EncodeRle(mask(roi).clone(), roi, mask.rows, mask.cols);
}

// Boxes beyond these are no object: a 3e38 m box once became one, and a 1e308 m one stopped
// the run in the GLB writer after the run (issue 21).
constexpr double kMaxBoxSide = 100.0;   // m
constexpr double kMaxBoxRange = 1.0e4;  // m from the sensor

std::vector<detect::Detection3D> ReadDetections3DJson(const fs::path& path,
                                                      const std::string& text) {
  const json root = ParseJsonFile(path, text);
  if (root.is_object()) {
    const auto frame = root.find("frame");
    if (frame != root.end() && (!frame->is_string() || frame->get<std::string>() != "lidar")) {
      Fail(path, "frame", "expected \"lidar\" (boxes in the LiDAR frame), got " + frame->dump());
    }
  }
  const json& list = DetectionList(path, root);
  std::vector<detect::Detection3D> out;
  out.reserve(list.size());
  for (size_t i = 0; i < list.size(); ++i) {
    const json& d = list[i];
    const std::string field = "detections[" + std::to_string(i) + "]";
    if (!d.is_object()) Fail(path, field, "expected an object");
    detect::Detection3D det;
    det.cls = NonEmptyString(path, field, d, "class");
    det.score = Score(path, field, d);
    det.centre = NumberArray<3>(path, field, d, "center", "[x, y, z] (box centre, LiDAR frame, m)");
    det.dimensions =
        NumberArray<3>(path, field, d, "dimensions", "[length, width, height] (m, positive)");
    if ((det.dimensions.array() <= 0.0).any() || (det.dimensions.array() > kMaxBoxSide).any()) {
      Fail(path, field + ".dimensions",
           "expected positive [length, width, height] of at most 100 m");
    }
    if (!(det.centre.norm() <= kMaxBoxRange)) {
      Fail(path, field + ".center", "expected a box centre within 10 km of the sensor");
    }
    if (d.contains("yaw")) {
      det.yaw = FiniteNumber(path, field + ".yaw", d["yaw"]);
    } else if (d.contains("T_lidar_obj")) {
      const Eigen::Matrix<double, 16, 1> T =
          NumberArray<16>(path, field, d, "T_lidar_obj", "(4×4 row-major box pose)");
      det.yaw = std::atan2(T(4), T(0));
    } else {
      Fail(path, field + ".yaw", "missing: expected the yaw (rad) or T_lidar_obj");
    }
    det.source_id = SourceId(path, field, d);
    out.push_back(std::move(det));
  }
  return out;
}

constexpr const char* kKittiFieldNames[] = {"type", "truncated", "occluded", "alpha", "x1", "y1",
                                            "x2",   "y2",        "h",        "w",     "l",  "x",
                                            "y",    "z",         "ry",       "score"};

std::vector<detect::Detection3D> ReadKittiLabels(const fs::path& path,
                                                 const geometry::SE3& T_cam_lidar) {
  std::vector<detect::Detection3D> out;
  for (const internal::TextLine& line : internal::ReadTextLines(path)) {
    const std::string where = internal::Where(path, line.number);
    if (line.fields.size() != 15 && line.fields.size() != 16) {
      core::ThrowInputError(where,
                            "expected 15 fields `type trunc occ alpha x1 y1 x2 y2 h w l x "
                            "y z ry` (and optionally a score), got " +
                                std::to_string(line.fields.size()));
    }
    const std::optional<std::string> cls = KittiTypeToClass(line.fields[0]);
    if (!cls) {
      core::ThrowInputError(where, "unknown type '" + line.fields[0] +
                                       "': expected Car, Van, Truck, Pedestrian, "
                                       "Person_sitting, Cyclist, Tram, Misc or DontCare (or "
                                       "car, bus, motorcycle, pedestrian)");
    }
    if (cls->empty()) continue;  // DontCare / Misc: regions without a usable box
    double v[16] = {};
    for (size_t k = 1; k < line.fields.size(); ++k) {
      const std::optional<double> x = internal::ParseFiniteDouble(line.fields[k]);
      if (!x) {
        core::ThrowInputError(where, std::string("field ") + std::to_string(k + 1) + " (" +
                                         kKittiFieldNames[k] + ") '" + line.fields[k] +
                                         "' is not a finite number");
      }
      v[k] = *x;
    }
    const double h = v[8], w = v[9], l = v[10];
    if (h <= 0 || w <= 0 || l <= 0 || h > kMaxBoxSide || w > kMaxBoxSide || l > kMaxBoxSide) {
      core::ThrowInputError(where, "dimensions h w l must be positive and at most 100 m, got " +
                                       line.fields[8] + " " + line.fields[9] + " " +
                                       line.fields[10]);
    }
    if (!(geometry::Vec3(v[11], v[12], v[13]).norm() <= kMaxBoxRange)) {
      core::ThrowInputError(where, "location x y z must be within 10 km of the camera");
    }
    detect::Detection3D det =
        KittiBoxToLidar(geometry::Vec3(v[11], v[12], v[13]), h, w, l, v[14], T_cam_lidar);
    det.cls = *cls;
    // Ground-truth labels carry no score; result files' scores are not always probabilities.
    det.score = line.fields.size() == 16 ? std::clamp(v[15], 0.0, 1.0) : 1.0;
    out.push_back(std::move(det));
  }
  return out;
}

}  // namespace

std::vector<detect::Detection2D> ReadDetections2D(const fs::path& path, int width, int height) {
  if (width <= 0 || height <= 0) {
    throw std::invalid_argument("ReadDetections2D: the image size must be positive");
  }
  const json root = ParseJsonFile(path, core::ReadFileToString(path));
  CheckImageSize(path, root, "width", width);
  CheckImageSize(path, root, "height", height);
  const json& list = DetectionList(path, root);
  std::vector<detect::Detection2D> out;
  out.reserve(list.size());
  for (size_t i = 0; i < list.size(); ++i) {
    const json& d = list[i];
    const std::string field = "detections[" + std::to_string(i) + "]";
    if (!d.is_object()) Fail(path, field, "expected an object");
    detect::Detection2D det;
    det.cls = NonEmptyString(path, field, d, "class");
    det.score = Score(path, field, d);
    if (const auto m = d.find("mask"); m != d.end() && !m->is_null()) {
      det.mask = ReadMask(path, field, *m, width, height);
    }
    if (d.contains("box")) {
      const geometry::Vec4 b =
          NumberArray<4>(path, field, d, "box", "[x1, y1, x2, y2] (pixel edges)");
      if (b(2) < b(0) || b(3) < b(1)) {
        Fail(path, field + ".box", "expected [x1, y1, x2, y2] with x1 <= x2 and y1 <= y2");
      }
      det.box = cv::Rect2d(b(0), b(1), b(2) - b(0), b(3) - b(1));
    } else {
      std::vector<cv::Point> nz;
      if (!det.mask.empty()) cv::findNonZero(det.mask, nz);
      if (nz.empty()) Fail(path, field + ".box", "missing: expected a box or a non-empty mask");
      const cv::Rect r = cv::boundingRect(nz);
      det.box = cv::Rect2d(r.x - 0.5, r.y - 0.5, r.width, r.height);
    }
    det.source_id = SourceId(path, field, d);
    out.push_back(std::move(det));
  }
  return out;
}

void WriteDetections2D(const fs::path& path, const std::vector<detect::Detection2D>& detections,
                       int width, int height, int frame, int64_t t_ns) {
  ordered_json j;
  if (frame >= 0) j["frame"] = frame;
  if (t_ns >= 0) j["t_ns"] = t_ns;
  j["width"] = width;
  j["height"] = height;
  ordered_json list = ordered_json::array();
  for (const detect::Detection2D& d : detections) {
    ordered_json e;
    e["class"] = d.cls;
    e["score"] = R6(d.score);
    e["box"] = {R6(d.box.x), R6(d.box.y), R6(d.box.x + d.box.width), R6(d.box.y + d.box.height)};
    if (!d.mask.empty()) {
      if (d.mask.type() != CV_8UC1 || d.mask.rows != height || d.mask.cols != width) {
        throw std::invalid_argument("WriteDetections2D: a mask must be CV_8UC1 of the image size");
      }
      const Rle rle = EncodeMask(d.mask);
      e["mask"] = {{"size", {height, width}}, {"counts", RleToString(rle)}};
    }
    e["object_id"] = d.source_id;
    list.push_back(std::move(e));
  }
  j["detections"] = std::move(list);
  core::WriteFileAtomically(path, [&](std::ostream& out) { out << j.dump() << "\n"; });
}

std::vector<detect::Detection3D> ReadDetections3D(const fs::path& path,
                                                  const geometry::SE3& T_cam_lidar) {
  const std::string text = core::ReadFileToString(path);
  const size_t first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && (text[first] == '{' || text[first] == '[')) {
    return ReadDetections3DJson(path, text);
  }
  return ReadKittiLabels(path, T_cam_lidar);
}

void WriteDetections3D(const fs::path& path, const std::vector<detect::Detection3D>& detections,
                       int scan, int64_t t_ns) {
  ordered_json j;
  if (scan >= 0) j["scan"] = scan;
  if (t_ns >= 0) j["t_ns"] = t_ns;
  j["frame"] = "lidar";
  ordered_json list = ordered_json::array();
  for (const detect::Detection3D& d : detections) {
    ordered_json e;
    e["class"] = d.cls;
    e["score"] = R6(d.score);
    e["center"] = {R6(d.centre.x()), R6(d.centre.y()), R6(d.centre.z())};
    e["dimensions"] = {R6(d.dimensions.x()), R6(d.dimensions.y()), R6(d.dimensions.z())};
    e["yaw"] = R6(d.yaw);
    const double c = std::cos(d.yaw), s = std::sin(d.yaw);
    const double T[16] = {c, -s, 0, d.centre.x(), s, c, 0, d.centre.y(),
                          0, 0,  1, d.centre.z(), 0, 0, 0, 1};
    ordered_json Tj = ordered_json::array();
    for (double x : T) Tj.push_back(R6(x));
    e["T_lidar_obj"] = std::move(Tj);
    e["object_id"] = d.source_id;
    list.push_back(std::move(e));
  }
  j["detections"] = std::move(list);
  core::WriteFileAtomically(path, [&](std::ostream& out) { out << j.dump() << "\n"; });
}

std::optional<std::string> KittiTypeToClass(std::string_view type) {
  if (type == "Car" || type == "Van") return "car";
  // KITTI has no bus class; trucks and trams are the large road vehicles closest to our bus
  // prior (long, ~2.5 m wide, ~3 m high).
  if (type == "Truck" || type == "Tram") return "bus";
  if (type == "Pedestrian" || type == "Person_sitting") return "pedestrian";
  // A bicycle with its rider: a two-wheeler, closest to the motorcycle prior (the box is taller
  // because it includes the rider).
  if (type == "Cyclist") return "motorcycle";
  if (type == "DontCare" || type == "Misc") return "";
  if (type == "car" || type == "bus" || type == "motorcycle" || type == "pedestrian") {
    return std::string(type);
  }
  return std::nullopt;
}

std::string KittiTypeName(std::string_view cls) {
  if (cls == "car") return "Car";
  if (cls == "pedestrian") return "Pedestrian";
  if (cls == "motorcycle") return "Cyclist";
  if (cls == "bus") return "Truck";
  return std::string(cls);
}

void WriteKittiLabels(const fs::path& path, const std::vector<detect::Detection3D>& boxes,
                      const geometry::SE3& T_cam_lidar, const camera::CameraModel& camera) {
  std::string text;
  for (const detect::Detection3D& d : boxes) {
    const geometry::Vec3 centre_cam = T_cam_lidar * d.centre;
    if (centre_cam.z() <= 0) continue;
    // The inverse of KittiBoxToLidar: forward axis → ry, centre → bottom centre.
    const geometry::Vec3 forward_cam =
        T_cam_lidar.rotation() * geometry::Vec3(std::cos(d.yaw), std::sin(d.yaw), 0.0);
    const double ry = std::atan2(-forward_cam.z(), forward_cam.x());
    const double l = d.dimensions.x(), w = d.dimensions.y(), h = d.dimensions.z();
    const geometry::Vec3 location = centre_cam + geometry::Vec3(0.0, 0.5 * h, 0.0);
    double x1 = std::numeric_limits<double>::infinity(), y1 = x1, x2 = -x1, y2 = -x1;
    bool seen = false;
    for (const geometry::Vec2& c : d.FootprintCorners()) {
      for (double dz : {-0.5 * h, 0.5 * h}) {
        const geometry::Vec3 p_lidar(c.x(), c.y(), d.centre.z() + dz);
        const std::optional<geometry::Vec2> uv = camera.Project(T_cam_lidar * p_lidar);
        if (!uv) continue;
        seen = seen || camera.InImage(*uv);
        x1 = std::min(x1, uv->x()), y1 = std::min(y1, uv->y());
        x2 = std::max(x2, uv->x()), y2 = std::max(y2, uv->y());
      }
    }
    if (!seen) continue;
    const double w_img = camera.width() - 1.0, h_img = camera.height() - 1.0;
    double alpha = ry - std::atan2(location.x(), location.z());
    alpha = std::remainder(alpha, 2 * std::numbers::pi);
    text += fmt::format(
        "{} 0.00 0 {:.2f} {:.2f} {:.2f} {:.2f} {:.2f} {:.2f} {:.2f} {:.2f} {:.2f} {:.2f} {:.2f} "
        "{:.2f} {:.4f}\n",
        KittiTypeName(d.cls), alpha, std::clamp(x1, 0.0, w_img), std::clamp(y1, 0.0, h_img),
        std::clamp(x2, 0.0, w_img), std::clamp(y2, 0.0, h_img), h, w, l, location.x(), location.y(),
        location.z(), std::remainder(ry, 2 * std::numbers::pi), d.score);
  }
  core::WriteFileAtomically(path, [&](std::ostream& out) { out << text; });
}

detect::Detection3D KittiBoxToLidar(const geometry::Vec3& location_cam, double h, double w,
                                    double l, double ry, const geometry::SE3& T_cam_lidar) {
  // KITTI's box frame in the camera: rotation R_y(ry) applied to a box whose length runs along
  // camera x, height along camera −y (up) from the bottom face at `location`, width along z.
  // So the object's forward (length) axis is R_y(ry)·x = (cos ry, 0, −sin ry) and its centre is
  // the location moved up (−y) by h/2.
  const geometry::Vec3 forward_cam(std::cos(ry), 0.0, -std::sin(ry));
  const geometry::Vec3 centre_cam = location_cam - geometry::Vec3(0.0, 0.5 * h, 0.0);
  const geometry::SE3 T_lidar_cam = T_cam_lidar.Inverse();
  const geometry::Vec3 forward_lidar = T_lidar_cam.rotation() * forward_cam;
  detect::Detection3D d;
  d.centre = T_lidar_cam * centre_cam;
  d.dimensions = geometry::Vec3(l, w, h);
  // Our boxes turn about the LiDAR z axis only: the yaw of the forward axis seen from above.
  d.yaw = std::atan2(forward_lidar.y(), forward_lidar.x());
  d.score = 1.0;
  return d;
}

}  // namespace dspslam::io
