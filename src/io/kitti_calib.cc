#include "io/kitti_calib.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>
#include <vector>

#include "core/error.h"
#include "io/text_lines.h"

namespace dspslam::io {
namespace fs = std::filesystem;
using geometry::Mat3;
using geometry::Mat4;
using geometry::Vec3;

namespace {

struct KeyValues {
  int line = 0;
  std::vector<std::string> values;
};

// "KEY: v1 v2 ..." lines. Values are kept as text: some keys (calib_time) are not numbers and
// we only parse the keys we use.
std::map<std::string, KeyValues> ReadKeyLines(const fs::path& path) {
  std::map<std::string, KeyValues> out;
  for (const auto& line : internal::ReadTextLines(path)) {
    const auto colon = line.text.find(':');
    if (colon == std::string::npos) {
      core::ThrowInputError(internal::Where(path, line.number),
                            "expected 'KEY: numbers', got '" + line.text.substr(0, 60) + "'");
    }
    std::string key = line.text.substr(0, colon);
    key.erase(0, key.find_first_not_of(" \t"));
    key.erase(key.find_last_not_of(" \t") + 1);
    KeyValues kv{line.number, {}};
    std::istringstream rest(line.text.substr(colon + 1));
    for (std::string v; rest >> v;) kv.values.push_back(std::move(v));
    out[key] = std::move(kv);
  }
  return out;
}

std::optional<std::vector<double>> Numbers(const std::map<std::string, KeyValues>& lines,
                                           const fs::path& path, const std::string& key,
                                           std::size_t count) {
  const auto it = lines.find(key);
  if (it == lines.end()) return std::nullopt;
  const KeyValues& kv = it->second;
  const std::string where = internal::Where(path, kv.line);
  if (kv.values.size() != count) {
    core::ThrowInputError(where, key + " has " + std::to_string(kv.values.size()) +
                                     " numbers, expected " + std::to_string(count));
  }
  std::vector<double> v;
  for (const auto& text : kv.values) {
    const auto d = internal::ParseFiniteDouble(text);
    if (!d) core::ThrowInputError(where, key + " value '" + text + "' is not a finite number");
    v.push_back(*d);
  }
  return v;
}

// "P" + std::to_string(c) trips GCC 12's false -Wrestrict (bug 105651); this does not.
std::string Name(const char* prefix, int index) {
  std::string s(prefix);
  s += static_cast<char>('0' + index);
  return s;
}

Mat34 ToMat34(const std::vector<double>& v) {
  Mat34 m;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) m(r, c) = v[static_cast<std::size_t>(4 * r + c)];
  }
  return m;
}

Mat3 ToMat3(const std::vector<double>& v) {
  Mat3 m;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m(r, c) = v[static_cast<std::size_t>(3 * r + c)];
  }
  return m;
}

Mat4 FromRt(const Mat3& R, const Vec3& t) {
  Mat4 T = Mat4::Identity();
  T.topLeftCorner<3, 3>() = R;
  T.topRightCorner<3, 1>() = t;
  return T;
}

// A rectifying rotation as printed by the KITTI devkit (6 decimals) is orthonormal to ~1e-6; a
// matrix far from that is a wrong or garbled file, not something to re-orthonormalise.
Mat3 RequireRotation(const fs::path& path, const std::string& key, const Mat3& R) {
  const double error = (R.transpose() * R - Mat3::Identity()).norm();
  if (!(error <= 1e-3) || !(R.determinant() > 0)) {
    core::ThrowInputError(path.string() + ": " + key,
                          "is not a rotation (|RᵀR − I| = " + std::to_string(error) +
                              ", det = " + std::to_string(R.determinant()) + ")");
  }
  return R;
}

const Mat34& RequireP(const KittiCalib& calib, int camera) {
  if (camera < 0 || camera > 3) {
    throw std::invalid_argument("KITTI camera must be 0..3, got " + std::to_string(camera));
  }
  if (!calib.P[camera]) {
    core::ThrowInputError(calib.source, "no projection matrix P" + std::to_string(camera) +
                                            " (P_rect_0" + std::to_string(camera) +
                                            "), needed for camera " + std::to_string(camera));
  }
  return *calib.P[camera];
}

}  // namespace

KittiCalib ReadKittiCalibTxt(const fs::path& path) {
  const auto lines = ReadKeyLines(path);
  KittiCalib calib;
  calib.source = path.string();
  for (int c = 0; c < 4; ++c) {
    if (auto v = Numbers(lines, path, Name("P", c), 12)) calib.P[c] = ToMat34(*v);
  }
  if (auto v = Numbers(lines, path, "R0_rect", 9)) {
    calib.R0_rect = RequireRotation(path, "R0_rect", ToMat3(*v));
  }
  for (const char* key : {"Tr", "Tr_velo_to_cam"}) {
    if (auto v = Numbers(lines, path, key, 12)) {
      Mat4 T = Mat4::Identity();
      T.topRows<3>() = ToMat34(*v);
      calib.T_cam0_velo = T;
    }
  }
  if (!calib.P[0] && !calib.P[1] && !calib.P[2] && !calib.P[3]) {
    core::ThrowInputError(path.string(),
                          "no projection matrix (lines 'P0:' ... 'P3:' with 12 "
                          "numbers each); not a KITTI calib.txt?");
  }
  return calib;
}

KittiCalib ReadKittiRawCalib(const fs::path& cam_to_cam, const fs::path& velo_to_cam) {
  const auto cam = ReadKeyLines(cam_to_cam);
  const auto velo = ReadKeyLines(velo_to_cam);
  KittiCalib calib;
  calib.source = cam_to_cam.string() + " + " + velo_to_cam.string();
  for (int c = 0; c < 4; ++c) {
    const std::string n = Name("0", c);
    if (auto v = Numbers(cam, cam_to_cam, "P_rect_" + n, 12)) calib.P[c] = ToMat34(*v);
    if (auto v = Numbers(cam, cam_to_cam, "S_rect_" + n, 2)) {
      calib.image_size[c] = std::array<int, 2>{static_cast<int>(std::lround((*v)[0])),
                                               static_cast<int>(std::lround((*v)[1]))};
    }
  }
  const auto R0 = Numbers(cam, cam_to_cam, "R_rect_00", 9);
  if (!R0) core::ThrowInputError(cam_to_cam.string(), "R_rect_00 missing (9 numbers)");
  calib.R0_rect = RequireRotation(cam_to_cam, "R_rect_00", ToMat3(*R0));
  if (!calib.P[0] && !calib.P[1] && !calib.P[2] && !calib.P[3]) {
    core::ThrowInputError(cam_to_cam.string(), "no P_rect_00 ... P_rect_03 (12 numbers each)");
  }
  const auto R = Numbers(velo, velo_to_cam, "R", 9);
  const auto T = Numbers(velo, velo_to_cam, "T", 3);
  if (!R || !T)
    core::ThrowInputError(velo_to_cam.string(), "needs R (9 numbers) and T (3 numbers)");
  calib.T_cam0_velo = FromRt(ToMat3(*R), Vec3((*T)[0], (*T)[1], (*T)[2]));
  return calib;
}

camera::CameraOptions KittiPinhole(const KittiCalib& calib, int camera, int width, int height) {
  const Mat34& P = RequireP(calib, camera);
  const double scale = std::max(1.0, P.leftCols<3>().cwiseAbs().maxCoeff());
  const bool rectified = std::abs(P(0, 1)) <= 1e-9 * scale && std::abs(P(1, 0)) <= 1e-9 * scale &&
                         std::abs(P(2, 0)) <= 1e-9 && std::abs(P(2, 1)) <= 1e-9 &&
                         std::abs(P(2, 2) - 1.0) <= 1e-9 && P(0, 0) > 0 && P(1, 1) > 0;
  if (!rectified) {
    core::ThrowInputError(calib.source, Name("P", camera) +
                                            " is not a rectified projection K [I | t] with "
                                            "K = [fx 0 cx; 0 fy cy; 0 0 1], fx, fy > 0");
  }
  camera::CameraOptions c;
  c.type = camera::CameraType::kPinhole;
  c.width = width;
  c.height = height;
  c.fps = 10.0;
  c.fx = P(0, 0);
  c.fy = P(1, 1);
  c.cx = P(0, 2);
  c.cy = P(1, 2);
  c.distortion = {0, 0, 0, 0, 0};
  c.rgb = false;  // frames are delivered as OpenCV reads them: BGR
  return c;
}

Vec3 KittiCameraOffset(const KittiCalib& calib, int camera) {
  const Mat34& P = RequireP(calib, camera);
  const Mat3 K = P.leftCols<3>();
  return K.triangularView<Eigen::Upper>().solve(Vec3(P.col(3)));
}

Mat4 KittiCamFromVelo(const KittiCalib& calib, int camera) {
  if (!calib.T_cam0_velo) {
    core::ThrowInputError(calib.source,
                          "no LiDAR extrinsic (Tr / Tr_velo_to_cam, or R and T of "
                          "calib_velo_to_cam.txt)");
  }
  const Mat4 offset = FromRt(Mat3::Identity(), KittiCameraOffset(calib, camera));
  return offset * FromRt(calib.R0_rect, Vec3::Zero()) * *calib.T_cam0_velo;
}

}  // namespace dspslam::io
