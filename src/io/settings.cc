#include "io/settings.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <set>
#include <sstream>
#include <stdexcept>

#include <spdlog/spdlog.h>

#include "core/error.h"
#include "core/files.h"
#include "io/settings_internal.h"

namespace dspslam::io {
namespace internal {
namespace {

// ORB-SLAM3 v1.0 keys users bring along that this system has no use for; not worth a warning.
// Sequence.* belongs to sequence.yaml (read by the generic sequence reader), so ReadSettings on a
// sequence.yaml stays quiet.
constexpr std::array<const char*, 9> kIgnoredPrefixes = {"Viewer.",      "Stereo.",   "IMU.",
                                                         "System.",      "Camera2.",  "RGBD.",
                                                         "LoopClosing.", "Camera.bf", "Sequence."};

std::string Got(double v) { return "got " + FormatDouble(v); }

void RequirePositive(const YamlFile& y, const std::string& key, double v) {
  if (!(v > 0)) y.Fail(key, Got(v) + ", expected a number > 0");
}

void RequirePositiveInt(const YamlFile& y, const std::string& key, int v) {
  if (v <= 0) y.Fail(key, "got " + std::to_string(v) + ", expected an integer > 0");
}

template <class Options>
void CheckOptions(const Options& options, const std::string& file) {
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    core::ThrowInputError(file, e.what());
  }
}

void ParseVersion(YamlFile& y) {
  const bool old_format = y.Has("Camera.fx");
  const cv::FileNode node = y.Node("File.version");
  const std::string expected =
      "expected \"1.0\" (ORB-SLAM3 v1.0 settings with Camera1.fx ...; the older format with "
      "Camera.fx ... is not supported)";
  if (node.empty()) {
    y.Fail("File.version", std::string("required key missing, ") + expected +
                               (old_format ? "; this file looks like the older format" : ""));
  }
  const bool ok =
      (node.isString() && node.string() == "1.0") || (node.isReal() && node.real() == 1.0);
  if (!ok) y.Fail("File.version", "got " + DescribeNode(node) + ", " + expected);
}

void ParseCamera(YamlFile& y, camera::CameraOptions& c) {
  const std::string type = y.RequireString("Camera.type", "\"PinHole\" or \"KannalaBrandt8\"");
  if (type == "PinHole") {
    c.type = camera::CameraType::kPinhole;
  } else if (type == "KannalaBrandt8") {
    c.type = camera::CameraType::kKannalaBrandt8;
  } else {
    y.Fail("Camera.type", "got \"" + type + "\", expected \"PinHole\" or \"KannalaBrandt8\"");
  }
  c.fx = y.RequireDouble("Camera1.fx", "focal length in pixels, a number > 0");
  RequirePositive(y, "Camera1.fx", c.fx);
  c.fy = y.RequireDouble("Camera1.fy", "focal length in pixels, a number > 0");
  RequirePositive(y, "Camera1.fy", c.fy);
  c.cx = y.RequireDouble("Camera1.cx", "principal point in pixels");
  c.cy = y.RequireDouble("Camera1.cy", "principal point in pixels");

  c.distortion = {0, 0, 0, 0, 0};
  if (c.type == camera::CameraType::kPinhole) {
    // As in ORB-SLAM3: no k1 means no distortion; k1 asks for k2 p1 p2 too; k3 is optional.
    const std::array<const char*, 4> keys = {"Camera1.k1", "Camera1.k2", "Camera1.p1",
                                             "Camera1.p2"};
    if (y.Has(keys[0]) || y.Has(keys[1]) || y.Has(keys[2]) || y.Has(keys[3])) {
      for (int i = 0; i < 4; ++i) {
        c.distortion[i] = y.RequireDouble(keys[i],
                                          "radial-tangential distortion: a PinHole "
                                          "camera with distortion needs k1 k2 p1 p2");
      }
    }
    c.distortion[4] = y.Double("Camera1.k3").value_or(0.0);
  } else {
    const std::array<const char*, 4> keys = {"Camera1.k1", "Camera1.k2", "Camera1.k3",
                                             "Camera1.k4"};
    for (int i = 0; i < 4; ++i) {
      c.distortion[i] = y.RequireDouble(keys[i], "KannalaBrandt8 needs k1 k2 k3 k4");
    }
  }

  c.width = y.RequireInt("Camera.width", "image width in pixels, an integer > 0");
  RequirePositiveInt(y, "Camera.width", c.width);
  c.height = y.RequireInt("Camera.height", "image height in pixels, an integer > 0");
  RequirePositiveInt(y, "Camera.height", c.height);
  if (auto fps = y.Double("Camera.fps")) {
    RequirePositive(y, "Camera.fps", *fps);
    c.fps = *fps;
  }
  if (auto rgb = y.Int("Camera.RGB")) {
    if (*rgb != 0 && *rgb != 1) {
      y.Fail("Camera.RGB", "got " + std::to_string(*rgb) + ", expected 0 (BGR) or 1 (RGB)");
    }
    c.rgb = *rgb == 1;
  }
  CheckOptions(c, y.file());
}

void ParseOrb(YamlFile& y, features::OrbOptions& o) {
  if (auto v = y.Int("ORBextractor.nFeatures")) {
    RequirePositiveInt(y, "ORBextractor.nFeatures", *v);
    o.num_features = *v;
  }
  if (auto v = y.Double("ORBextractor.scaleFactor")) {
    if (!(*v > 1.0)) y.Fail("ORBextractor.scaleFactor", Got(*v) + ", expected a number > 1");
    o.scale_factor = *v;
  }
  if (auto v = y.Int("ORBextractor.nLevels")) {
    RequirePositiveInt(y, "ORBextractor.nLevels", *v);
    o.num_levels = *v;
  }
  if (auto v = y.Int("ORBextractor.iniThFAST")) {
    RequirePositiveInt(y, "ORBextractor.iniThFAST", *v);
    o.ini_fast_threshold = *v;
  }
  if (auto v = y.Int("ORBextractor.minThFAST")) {
    RequirePositiveInt(y, "ORBextractor.minThFAST", *v);
    o.min_fast_threshold = *v;
  }
  CheckOptions(o, y.file());
}

std::optional<lidar::LidarOptions> ParseLidar(YamlFile& y) {
  if (!y.HasPrefix("LiDAR.")) return std::nullopt;
  lidar::LidarOptions l;
  const std::string key = "LiDAR.T_cam_lidar";
  const auto M = y.Matrix4(key);
  if (!M)
    y.FailMissing(key,
                  "a LiDAR.* section needs the 4x4 !!opencv-matrix mapping LiDAR points into the "
                  "camera frame");
  const geometry::Mat3 R = M->topLeftCorner<3, 3>();
  const double orthonormality =
      (R.transpose() * R - geometry::Mat3::Identity()).cwiseAbs().maxCoeff();
  const bool bottom_ok =
      (M->row(3) - geometry::Vec4(0, 0, 0, 1).transpose()).cwiseAbs().maxCoeff() < 1e-6;
  if (!bottom_ok || orthonormality > 1e-3 || R.determinant() <= 0) {
    std::ostringstream got;
    got << "got rotation part with |R^T R - I| = " << orthonormality << ", det " << R.determinant()
        << ", last row " << M->row(3);
    y.Fail(key, got.str() +
                    "; expected a rigid transform: orthonormal rotation (to 1e-3), det +1, "
                    "last row 0 0 0 1");
  }
  l.T_cam_lidar = geometry::SE3::FromMatrix(*M);
  if (auto v = y.Double("LiDAR.time_offset")) l.time_offset_s = *v;
  if (auto v = y.Double("LiDAR.rate")) {
    RequirePositive(y, "LiDAR.rate", *v);
    l.rate_hz = *v;
  }
  if (auto v = y.Double("LiDAR.min_range")) {
    if (!(*v >= 0)) y.Fail("LiDAR.min_range", Got(*v) + ", expected a number >= 0 (metres)");
    l.min_range = *v;
  }
  if (auto v = y.Double("LiDAR.max_range")) {
    if (!(*v > l.min_range)) {
      y.Fail("LiDAR.max_range",
             Got(*v) + ", expected a number > LiDAR.min_range (" + FormatDouble(l.min_range) + ")");
    }
    l.max_range = *v;
  }
  CheckOptions(l, y.file());
  return l;
}

// 0 or 1 (ORB-SLAM3 style flags, like Camera.RGB).
std::optional<bool> Flag(YamlFile& y, const std::string& key) {
  const auto v = y.Int(key);
  if (!v) return std::nullopt;
  if (*v != 0 && *v != 1) y.Fail(key, "got " + std::to_string(*v) + ", expected 0 or 1");
  return *v == 1;
}

// Class names of an Objects.classes value: separated by spaces or commas.
std::vector<std::string> SplitClassList(const std::string& text) {
  std::vector<std::string> names;
  std::string current;
  for (char ch : text + " ") {
    if (ch == ' ' || ch == ',' || ch == '\t') {
      if (!current.empty()) names.push_back(current);
      current.clear();
    } else {
      current += ch;
    }
  }
  return names;
}

void ParseClass(YamlFile& y, objects::ClassOptions& c, bool built_in) {
  const std::string p = "Class." + c.name + ".";
  const std::string custom =
      " (class '" + c.name + "' is not built in, so its block must give decoder, length, width)";
  if (auto v = y.String(p + "decoder")) {
    if (v->empty()) y.Fail(p + "decoder", "got \"\", expected a decoder file path");
    c.decoder = *v;
  } else if (!built_in) {
    y.FailMissing(p + "decoder", "the class's decoder file" + custom);
  }
  auto unit = [&](const char* field, double& out) {
    if (auto v = y.Double(p + field)) {
      if (!(*v >= 0.0 && *v <= 1.0)) y.Fail(p + field, Got(*v) + ", expected a score in [0, 1]");
      out = *v;
    }
  };
  unit("tau_2d", c.tau_2d);
  unit("tau_3d", c.tau_3d);
  if (auto v = y.Double(p + "point_ratio")) {
    if (!(*v > 0.0 && *v <= 1.0))
      y.Fail(p + "point_ratio", Got(*v) + ", expected a ratio in (0, 1]");
    c.point_ratio = *v;
  }
  auto length = [&](const char* field, double& out, const char* meaning) {
    const std::string key = p + field;
    if (auto v = y.Double(key)) {
      RequirePositive(y, key, *v);
      out = *v;
    } else if (!built_in) {
      y.FailMissing(key, std::string(meaning) + custom);
    }
  };
  length("length", c.length_m, "the class's mean footprint length (m)");
  length("width", c.width_m, "the class's mean footprint width (m)");
  if (auto v = y.Int(p + "min_points_associate")) {
    if (*v < 0)
      y.Fail(p + "min_points_associate",
             "got " + std::to_string(*v) + ", expected an integer >= 0");
    c.min_points_associate = *v;
  }
  if (auto v = y.Int(p + "min_points_create")) {
    if (*v < c.min_points_associate) {
      y.Fail(p + "min_points_create", "got " + std::to_string(*v) +
                                          ", expected an integer >= min_points_associate (" +
                                          std::to_string(c.min_points_associate) + ")");
    }
    c.min_points_create = *v;
  }
  auto weight = [&](const char* field, std::optional<double>& out) {
    if (auto v = y.Double(p + field)) {
      if (!(*v >= 0.0)) y.Fail(p + field, Got(*v) + ", expected a weight >= 0");
      out = *v;
    }
  };
  weight("k_render", c.k_render);
  weight("k_surface", c.k_surface);
  weight("k_code", c.k_code);
}

std::optional<objects::ObjectsOptions> ParseObjects(YamlFile& y) {
  if (!y.HasPrefix("Objects.") && !y.HasPrefix("Class.")) return std::nullopt;
  objects::ObjectsOptions o;
  if (auto v = Flag(y, "Objects.enabled")) o.enabled = *v;
  if (auto v = y.String("Objects.decoder_dir")) o.decoder_dir = *v;
  if (auto v = y.String("Objects.matching")) {
    const auto mode = objects::ParseMatchingMode(*v);
    if (!mode)
      y.Fail("Objects.matching",
             "got \"" + *v + "\", expected \"global_greedy\" or \"per_box_best\"");
    o.matching = *mode;
  }
  if (auto v = y.String("Objects.association")) {
    const auto mode = objects::ParseAssociationMode(*v);
    if (!mode)
      y.Fail("Objects.association",
             "got \"" + *v + "\", expected \"class_radius\" or \"fixed_radius\"");
    o.association = *mode;
  }
  if (auto v = y.Double("Objects.fixed_radius")) {
    RequirePositive(y, "Objects.fixed_radius", *v);
    o.fixed_radius_m = *v;
  }
  if (auto v = Flag(y, "Objects.second_pass")) o.second_pass = *v;
  if (auto v = y.String("Objects.traffic_side")) {
    const auto side = detect::ParseTrafficSide(*v);
    if (!side)
      y.Fail("Objects.traffic_side",
             "got \"" + *v + "\", expected \"right\", \"left\" or \"none\"");
    o.traffic_side = *side;
  }

  // The Class.<name>.* blocks, in file order.
  std::vector<std::string> blocks;
  for (const auto& key : y.keys()) {
    if (key.rfind("Class.", 0) != 0) continue;
    const auto dot = key.find('.', 6);
    const std::string name = key.substr(6, dot == std::string::npos ? std::string::npos : dot - 6);
    if (dot == std::string::npos || dot + 1 == key.size() || !objects::IsValidClassName(name)) {
      y.Fail(key, "expected Class.<name>.<field> with a class name of letters, digits or '_'");
    }
    if (std::find(blocks.begin(), blocks.end(), name) == blocks.end()) blocks.push_back(name);
  }

  // Which classes: Objects.classes when given, else the built-in ones plus every other block.
  std::vector<std::string> names;
  const std::string list_key = "Objects.classes";
  if (auto v = y.String(list_key)) {
    names = SplitClassList(*v);
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (!objects::IsValidClassName(names[i])) {
        y.Fail(list_key, "got class name \"" + names[i] + "\", expected letters, digits or '_'");
      }
      if (std::find(names.begin(), names.begin() + i, names[i]) != names.begin() + i) {
        y.Fail(list_key, "class \"" + names[i] + "\" is listed twice");
      }
    }
  } else {
    for (const auto& c : objects::ObjectsOptions::DefaultClasses()) names.push_back(c.name);
    for (const auto& b : blocks) {
      if (std::find(names.begin(), names.end(), b) == names.end()) names.push_back(b);
    }
  }
  if (o.enabled && names.empty()) {
    y.Fail(list_key, "got no class, expected at least one while Objects.enabled is 1");
  }
  for (const auto& b : blocks) {
    if (std::find(names.begin(), names.end(), b) == names.end()) {
      y.Fail("Class." + b, "class '" + b + "' has a block but is not listed in " + list_key);
    }
  }

  o.classes.clear();
  for (const auto& name : names) {
    auto built_in = objects::ObjectsOptions::DefaultClass(name);
    objects::ClassOptions c = built_in.value_or(objects::ClassOptions{});
    c.name = name;
    ParseClass(y, c, built_in.has_value());
    o.classes.push_back(std::move(c));
  }
  CheckOptions(o, y.file());
  return o;
}

}  // namespace

Settings ParseSettings(YamlFile& yaml) {
  Settings s;
  s.keys = yaml.keys();
  ParseVersion(yaml);
  ParseCamera(yaml, s.camera);
  ParseOrb(yaml, s.orb);
  s.lidar = ParseLidar(yaml);
  s.objects = ParseObjects(yaml);
  return s;
}

void ReportUnusedKeys(const YamlFile& yaml) {
  std::string unknown, ignored;
  for (const auto& key : yaml.UnusedKeys()) {
    if (key == "Camera.newWidth" || key == "Camera.newHeight") {
      // ORB-SLAM3 resizes to these; we do not, which changes results, so say so.
      spdlog::warn(
          "{}: {} ignored: images are not resized, they are used at Camera.width x "
          "Camera.height",
          yaml.file(), key);
      continue;
    }
    bool quiet = false;
    for (const char* prefix : kIgnoredPrefixes) quiet = quiet || key.rfind(prefix, 0) == 0;
    std::string& list = quiet ? ignored : unknown;
    list += (list.empty() ? "" : ", ") + key;
  }
  if (!ignored.empty())
    spdlog::debug("{}: ORB-SLAM3 keys not used by this system: {}", yaml.file(), ignored);
  if (!unknown.empty()) {
    spdlog::warn(
        "{}: ignoring unknown settings keys: {} (misspelt? the known keys are listed in "
        "docs/sequence_format.md)",
        yaml.file(), unknown);
  }
}

std::string FormatSettings(const Settings& s, const std::string& extra) {
  std::ostringstream o;
  const auto& c = s.camera;
  o << "%YAML:1.0\n"
    << "# DSP-SLAM++ settings in the ORB-SLAM3 v1.0 format (docs/sequence_format.md)\n"
    << "File.version: \"1.0\"\n\n"
    << "Camera.type: \"" << camera::ToString(c.type) << "\"\n"
    << "Camera1.fx: " << FormatDouble(c.fx) << "\n"
    << "Camera1.fy: " << FormatDouble(c.fy) << "\n"
    << "Camera1.cx: " << FormatDouble(c.cx) << "\n"
    << "Camera1.cy: " << FormatDouble(c.cy) << "\n";
  const auto& d = c.distortion;
  if (c.type == camera::CameraType::kPinhole) {
    o << "Camera1.k1: " << FormatDouble(d[0]) << "\n"
      << "Camera1.k2: " << FormatDouble(d[1]) << "\n"
      << "Camera1.p1: " << FormatDouble(d[2]) << "\n"
      << "Camera1.p2: " << FormatDouble(d[3]) << "\n"
      << "Camera1.k3: " << FormatDouble(d[4]) << "\n";
  } else {
    for (int i = 0; i < 4; ++i) o << "Camera1.k" << i + 1 << ": " << FormatDouble(d[i]) << "\n";
  }
  o << "Camera.width: " << c.width << "\n"
    << "Camera.height: " << c.height << "\n";
  // ORB-SLAM3 insists on an integer fps; keep that when we can.
  if (c.fps == std::floor(c.fps) && c.fps < 1e9) {
    o << "Camera.fps: " << static_cast<long long>(c.fps) << "\n";
  } else {
    o << "Camera.fps: " << FormatDouble(c.fps) << "\n";
  }
  o << "Camera.RGB: " << (c.rgb ? 1 : 0) << "\n\n"
    << "ORBextractor.nFeatures: " << s.orb.num_features << "\n"
    << "ORBextractor.scaleFactor: " << FormatDouble(s.orb.scale_factor) << "\n"
    << "ORBextractor.nLevels: " << s.orb.num_levels << "\n"
    << "ORBextractor.iniThFAST: " << s.orb.ini_fast_threshold << "\n"
    << "ORBextractor.minThFAST: " << s.orb.min_fast_threshold << "\n";
  if (s.lidar) {
    const auto& l = *s.lidar;
    const geometry::Mat4 M = l.T_cam_lidar.Matrix();
    o << "\nLiDAR.T_cam_lidar: !!opencv-matrix\n"
      << "   rows: 4\n   cols: 4\n   dt: d\n   data: [";
    for (int r = 0; r < 4; ++r) {
      for (int k = 0; k < 4; ++k) {
        o << " " << FormatDouble(M(r, k)) << (r == 3 && k == 3 ? "" : ",");
      }
      if (r < 3) o << "\n          ";
    }
    o << " ]\n"
      << "LiDAR.time_offset: " << FormatDouble(l.time_offset_s) << "\n"
      << "LiDAR.rate: " << FormatDouble(l.rate_hz) << "\n"
      << "LiDAR.min_range: " << FormatDouble(l.min_range) << "\n"
      << "LiDAR.max_range: " << FormatDouble(l.max_range) << "\n";
  }
  if (s.objects) {
    const auto& ob = *s.objects;
    std::string names;
    for (const auto& c : ob.classes) names += (names.empty() ? "" : " ") + c.name;
    o << "\nObjects.enabled: " << (ob.enabled ? 1 : 0) << "\n";
    // "" may not read back as a string, and absent means the same.
    if (!ob.decoder_dir.empty()) o << "Objects.decoder_dir: \"" << ob.decoder_dir << "\"\n";
    o << "Objects.classes: \"" << names << "\"\n"
      << "Objects.matching: \"" << objects::ToString(ob.matching) << "\"\n"
      << "Objects.association: \"" << objects::ToString(ob.association) << "\"\n"
      << "Objects.fixed_radius: " << FormatDouble(ob.fixed_radius_m) << "\n"
      << "Objects.second_pass: " << (ob.second_pass ? 1 : 0) << "\n"
      << "Objects.traffic_side: \"" << detect::ToString(ob.traffic_side) << "\"\n";
    for (const auto& c : ob.classes) {
      const std::string p = "Class." + c.name + ".";
      o << "\n"
        << p << "decoder: \"" << c.decoder << "\"\n"
        << p << "tau_2d: " << FormatDouble(c.tau_2d) << "\n"
        << p << "tau_3d: " << FormatDouble(c.tau_3d) << "\n"
        << p << "point_ratio: " << FormatDouble(c.point_ratio) << "\n"
        << p << "length: " << FormatDouble(c.length_m) << "\n"
        << p << "width: " << FormatDouble(c.width_m) << "\n"
        << p << "min_points_associate: " << c.min_points_associate << "\n"
        << p << "min_points_create: " << c.min_points_create << "\n";
      if (c.k_render) o << p << "k_render: " << FormatDouble(*c.k_render) << "\n";
      if (c.k_surface) o << p << "k_surface: " << FormatDouble(*c.k_surface) << "\n";
      if (c.k_code) o << p << "k_code: " << FormatDouble(*c.k_code) << "\n";
    }
  }
  if (!extra.empty()) o << "\n" << extra;
  return o.str();
}

}  // namespace internal

Settings ReadSettings(const std::filesystem::path& path) {
  internal::YamlFile yaml(path);
  Settings s = internal::ParseSettings(yaml);
  internal::ReportUnusedKeys(yaml);
  return s;
}

void WriteSettings(const Settings& settings, const std::filesystem::path& path) {
  settings.camera.Check();
  settings.orb.Check();
  if (settings.lidar) settings.lidar->Check();
  if (settings.objects) {
    settings.objects->Check();
    // Written as double-quoted YAML strings without escapes.
    auto plain = [](const std::string& text, const std::string& key) {
      if (text.find_first_of("\"\\\n") != std::string::npos) {
        throw std::invalid_argument(key +
                                    ": a path with '\"', '\\' or a newline cannot be written");
      }
    };
    plain(settings.objects->decoder_dir, "Objects.decoder_dir");
    for (const auto& c : settings.objects->classes)
      plain(c.decoder, "Class." + c.name + ".decoder");
  }
  const std::string text = internal::FormatSettings(settings);
  core::WriteFileAtomically(path, [&](std::ostream& out) { out << text; });
}

Settings OverrideSettings(const Settings& settings,
                          const std::vector<std::pair<std::string, std::string>>& overrides) {
  if (overrides.empty()) return settings;
  std::set<std::string> keys;
  for (const auto& [key, value] : overrides) {
    if (key.empty() || key.find_first_of(" :\t\n#") != std::string::npos) {
      core::ThrowInputError("--set " + key,
                            "expected a settings key such as ORBextractor.nFeatures");
    }
    if (value.find('\n') != std::string::npos) {
      core::ThrowInputError("--set " + key, "the value may not span lines");
    }
    if (key == "LiDAR.T_cam_lidar") {
      core::ThrowInputError("--set " + key, "a matrix cannot be set this way; use --settings FILE");
    }
    keys.insert(key);
  }
  // The settings as their file text, without the overridden keys' lines, then the overrides:
  // the one parser checks them as it checks a file. Matrices are the only multi-line values,
  // and they cannot be overridden, so dropping single lines is enough.
  std::istringstream in(internal::FormatSettings(settings));
  std::string text, line;
  while (std::getline(in, line)) {
    const auto colon = line.find(':');
    if (colon != std::string::npos && keys.count(line.substr(0, colon))) continue;
    text += line + "\n";
  }
  for (const auto& [key, value] : overrides) text += key + ": " + value + "\n";
  // Messages name the command-line option, not a file: "--set KEY: ...".
  constexpr const char* kName = "--set";
  try {
    internal::YamlFile yaml = internal::YamlFile::FromText(text, kName);
    Settings out = internal::ParseSettings(yaml);
    for (const std::string& key : yaml.UnusedKeys()) {
      if (keys.count(key)) {
        core::ThrowInputError(std::string(kName) + " " + key,
                              "not a settings key this system uses (the keys are listed in "
                              "docs/sequence_format.md)");
      }
    }
    return out;
  } catch (const core::InputError& e) {
    // The parser writes "<file>:<key>: ..." and "<file>: ..."; make both "--set ...".
    const std::string m = e.what(), prefix = std::string(kName) + ":";
    if (m.rfind(prefix, 0) != 0) throw;
    const auto start = m.find_first_not_of(' ', prefix.size());
    throw core::InputError(std::string(kName) + " " +
                           (start == std::string::npos ? std::string() : m.substr(start)));
  }
}

}  // namespace dspslam::io
