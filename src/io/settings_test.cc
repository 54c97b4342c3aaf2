#include "io/settings.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>

#include "core/error.h"
#include "testing/test_support.h"

namespace dspslam::io {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

// A 640x480 pinhole without LiDAR or objects.
Settings SmallPinhole() {
  Settings s;
  s.camera.width = 640;
  s.camera.height = 480;
  s.camera.fx = s.camera.fy = 500;
  s.camera.cx = 319.5;
  s.camera.cy = 239.5;
  return s;
}

// Collects what the default logger prints while it lives.
class LogCapture {
 public:
  LogCapture() : sink_(std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(128)) {
    spdlog::default_logger()->sinks().push_back(sink_);
  }
  ~LogCapture() {
    auto& sinks = spdlog::default_logger()->sinks();
    sinks.erase(std::remove(sinks.begin(), sinks.end(), sink_), sinks.end());
  }
  std::string Text() const {
    std::string all;
    for (const auto& line : sink_->last_formatted()) all += line;
    return all;
  }

 private:
  std::shared_ptr<spdlog::sinks::ringbuffer_sink_mt> sink_;
};

void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path) << text;
}

// An ORB-SLAM3 v1.0 file as users have them (TUM-VI style fisheye, with keys we do not use).
const char* const kOrbSlam3Fisheye = R"(%YAML:1.0
File.version: "1.0"
Camera.type: "KannalaBrandt8"
Camera1.fx: 190.978477
Camera1.fy: 190.973307
Camera1.cx: 254.931706
Camera1.cy: 256.897442
Camera1.k1: 0.003482389402
Camera1.k2: 0.000715034845
Camera1.k3: -0.002053236141
Camera1.k4: 0.000202936736
Camera.width: 512
Camera.height: 512
Camera.fps: 20
Camera.RGB: 1
IMU.T_b_c1: !!opencv-matrix
   rows: 4
   cols: 4
   dt: f
   data: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]
IMU.NoiseGyro: 0.004
ORBextractor.nFeatures: 1500
ORBextractor.scaleFactor: 1.2
ORBextractor.nLevels: 8
ORBextractor.iniThFAST: 20
ORBextractor.minThFAST: 7
Viewer.KeyFrameSize: 0.05
Viewer.ViewpointF: 500.0
System.thFarPoints: 20.0
)";

// A valid pinhole + LiDAR file; tests replace single lines to break it.
const char* const kPinholeLidar = R"(%YAML:1.0
File.version: "1.0"
Camera.type: "PinHole"
Camera1.fx: 721.5377
Camera1.fy: 721.5377
Camera1.cx: 609.5593
Camera1.cy: 172.854
Camera1.k1: 0.0
Camera1.k2: 0.0
Camera1.p1: 0.0
Camera1.p2: 0.0
Camera.width: 1242
Camera.height: 375
Camera.fps: 10
Camera.RGB: 0
LiDAR.T_cam_lidar: !!opencv-matrix
   rows: 4
   cols: 4
   dt: f
   data: [0, -1, 0, 0.1, 0, 0, -1, -0.07, 1, 0, 0, -0.27, 0, 0, 0, 1]
LiDAR.time_offset: 0.0
LiDAR.rate: 10.0
LiDAR.min_range: 2.0
LiDAR.max_range: 80.0
)";

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const auto pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  if (pos != std::string::npos) text.replace(pos, from.size(), to);
  return text;
}

std::string ErrorOf(const std::filesystem::path& path) {
  try {
    ReadSettings(path);
  } catch (const core::InputError& e) {
    return e.what();
  }
  return "(no error)";
}

void ExpectSameSettings(const Settings& a, const Settings& b) {
  EXPECT_EQ(a.camera.type, b.camera.type);
  EXPECT_EQ(a.camera.width, b.camera.width);
  EXPECT_EQ(a.camera.height, b.camera.height);
  EXPECT_EQ(a.camera.fps, b.camera.fps);
  EXPECT_EQ(a.camera.fx, b.camera.fx);
  EXPECT_EQ(a.camera.fy, b.camera.fy);
  EXPECT_EQ(a.camera.cx, b.camera.cx);
  EXPECT_EQ(a.camera.cy, b.camera.cy);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(a.camera.distortion[i], b.camera.distortion[i]) << i;
  EXPECT_EQ(a.camera.rgb, b.camera.rgb);
  EXPECT_EQ(a.orb.num_features, b.orb.num_features);
  EXPECT_EQ(a.orb.scale_factor, b.orb.scale_factor);
  EXPECT_EQ(a.orb.num_levels, b.orb.num_levels);
  EXPECT_EQ(a.orb.ini_fast_threshold, b.orb.ini_fast_threshold);
  EXPECT_EQ(a.orb.min_fast_threshold, b.orb.min_fast_threshold);
  ASSERT_EQ(a.lidar.has_value(), b.lidar.has_value());
  if (a.lidar) {
    EXPECT_LE((a.lidar->T_cam_lidar.Matrix() - b.lidar->T_cam_lidar.Matrix()).cwiseAbs().maxCoeff(),
              1e-12);
    EXPECT_EQ(a.lidar->time_offset_s, b.lidar->time_offset_s);
    EXPECT_EQ(a.lidar->rate_hz, b.lidar->rate_hz);
    EXPECT_EQ(a.lidar->min_range, b.lidar->min_range);
    EXPECT_EQ(a.lidar->max_range, b.lidar->max_range);
  }
  EXPECT_EQ(a.objects.has_value(), b.objects.has_value());
  EXPECT_TRUE(a.objects == b.objects);
}

TEST(Settings, RoundTripPinholeWithLidar) {
  testing::TempDir dir;
  Settings s;
  s.camera.type = camera::CameraType::kPinhole;
  s.camera.width = 1241;
  s.camera.height = 376;
  s.camera.fps = 9.65;
  s.camera.fx = 718.856 + 1e-10;  // digits that a %g-style writer would lose
  s.camera.fy = 1.0 / 3.0 * 2000.0;
  s.camera.cx = 607.1928;
  s.camera.cy = 185.2157;
  s.camera.distortion = {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, -1e-300};
  s.camera.rgb = false;
  s.orb = {3000, 1.15, 9, 25, 5};
  lidar::LidarOptions l;
  geometry::Vec6 xi;
  xi << 0.27, -0.08, -0.06, 1.2, -1.1, 1.3;
  l.T_cam_lidar = geometry::SE3::Exp(xi);
  l.time_offset_s = -0.0123456789;
  l.rate_hz = 10.0;
  l.min_range = 0.5;
  l.max_range = 99.75;
  s.lidar = l;
  WriteSettings(s, dir / "settings.yaml");
  const Settings r = ReadSettings(dir / "settings.yaml");
  ExpectSameSettings(s, r);
  EXPECT_EQ(r.keys.front(), "File.version");
  EXPECT_NE(std::find(r.keys.begin(), r.keys.end(), "LiDAR.T_cam_lidar"), r.keys.end());
}

TEST(Settings, RoundTripKannalaBrandtWithoutLidar) {
  testing::TempDir dir;
  Settings s;
  s.camera.type = camera::CameraType::kKannalaBrandt8;
  s.camera.width = 848;
  s.camera.height = 800;
  s.camera.fps = 30;
  s.camera.fx = 286.1809997558594;
  s.camera.fy = 286.3251037597656;
  s.camera.cx = 421.8630065917969;
  s.camera.cy = 403.5240020751953;
  s.camera.distortion = {-0.011040000244975090, 0.04800919815897942, -0.04566030204296112,
                         0.008416120335459709, 0.0};
  WriteSettings(s, dir / "kb8.yaml");
  const Settings r = ReadSettings(dir / "kb8.yaml");
  ExpectSameSettings(s, r);
  EXPECT_FALSE(r.lidar.has_value());
}

TEST(Settings, ReadsOrbSlam3FileQuietly) {
  testing::TempDir dir;
  WriteText(dir / "TUM-VI.yaml", kOrbSlam3Fisheye);
  LogCapture log;
  const Settings s = ReadSettings(dir / "TUM-VI.yaml");
  EXPECT_EQ(s.camera.type, camera::CameraType::kKannalaBrandt8);
  EXPECT_EQ(s.camera.fx, 190.978477);
  EXPECT_EQ(s.camera.cy, 256.897442);
  EXPECT_EQ(s.camera.distortion[0], 0.003482389402);
  EXPECT_EQ(s.camera.distortion[3], 0.000202936736);
  EXPECT_EQ(s.camera.width, 512);
  EXPECT_EQ(s.camera.fps, 20.0);
  EXPECT_TRUE(s.camera.rgb);
  EXPECT_EQ(s.orb.num_features, 1500);
  EXPECT_FALSE(s.lidar.has_value());
  EXPECT_THAT(log.Text(), Not(HasSubstr("unknown")));
}

TEST(Settings, ReadsLidarSectionWithFloatMatrix) {
  testing::TempDir dir;
  WriteText(dir / "kitti.yaml", kPinholeLidar);
  const Settings s = ReadSettings(dir / "kitti.yaml");
  ASSERT_TRUE(s.lidar.has_value());
  EXPECT_NEAR(s.lidar->T_cam_lidar.translation().x(), 0.1, 1e-7);
  EXPECT_NEAR(s.lidar->T_cam_lidar.translation().z(), -0.27, 1e-7);
  EXPECT_EQ(s.lidar->T_cam_lidar.rotation()(0, 1), -1.0);
  EXPECT_EQ(s.lidar->min_range, 2.0);
  EXPECT_EQ(s.lidar->max_range, 80.0);
  EXPECT_FALSE(s.camera.rgb);
  // Pinhole without k3: zero.
  EXPECT_EQ(s.camera.distortion[4], 0.0);
}

TEST(Settings, MissingKeyNamesKeyAndFile) {
  testing::TempDir dir;
  WriteText(dir / "no_fy.yaml", Replace(kPinholeLidar, "Camera1.fy: 721.5377\n", ""));
  const std::string error = ErrorOf(dir / "no_fy.yaml");
  EXPECT_THAT(error, HasSubstr("no_fy.yaml"));
  EXPECT_THAT(error, HasSubstr("Camera1.fy"));
  EXPECT_THAT(error, HasSubstr("missing"));

  WriteText(dir / "no_matrix.yaml",
            Replace(kPinholeLidar, "LiDAR.T_cam_lidar:", "LiDAR.T_cam_velo:"));
  EXPECT_THAT(ErrorOf(dir / "no_matrix.yaml"),
              HasSubstr("no_matrix.yaml:LiDAR.T_cam_lidar: required key missing"));

  WriteText(dir / "no_k4.yaml", Replace(kOrbSlam3Fisheye, "Camera1.k4: 0.000202936736\n", ""));
  EXPECT_THAT(ErrorOf(dir / "no_k4.yaml"),
              HasSubstr("no_k4.yaml:Camera1.k4: required key missing"));

  WriteText(dir / "old.yaml", "%YAML:1.0\nCamera.fx: 500.0\n");
  const std::string old_error = ErrorOf(dir / "old.yaml");
  EXPECT_THAT(old_error, HasSubstr("old.yaml:File.version"));
  EXPECT_THAT(old_error, HasSubstr("older format"));
}

TEST(Settings, UnknownKeyWarnsWithName) {
  testing::TempDir dir;
  WriteText(dir / "typo.yaml",
            std::string(kPinholeLidar) + "Camera1.fxx: 5.0\nLiDAR.maxrange: 3.0\n");
  LogCapture log;
  const Settings s = ReadSettings(dir / "typo.yaml");
  EXPECT_EQ(s.camera.fx, 721.5377);
  const std::string text = log.Text();
  EXPECT_THAT(text, HasSubstr("typo.yaml"));
  EXPECT_THAT(text, HasSubstr("Camera1.fxx"));
  EXPECT_THAT(text, HasSubstr("LiDAR.maxrange"));
  EXPECT_THAT(text, Not(HasSubstr("Camera1.fx,")));
}

TEST(Settings, ResizeKeysWarnOfTheirOwn) {
  testing::TempDir dir;
  WriteText(dir / "resize.yaml",
            std::string(kOrbSlam3Fisheye) + "Camera.newWidth: 256\nCamera.newHeight: 256\n");
  LogCapture log;
  ReadSettings(dir / "resize.yaml");
  EXPECT_THAT(log.Text(), HasSubstr("Camera.newWidth ignored: images are not resized"));
  EXPECT_THAT(log.Text(), HasSubstr("Camera.newHeight ignored"));
  EXPECT_THAT(log.Text(), Not(HasSubstr("unknown")));
}

TEST(Settings, DocumentationExampleReads) {
  std::ifstream doc(testing::SourceDir() / "docs" / "sequence_format.md");
  ASSERT_TRUE(doc.good()) << "docs/sequence_format.md not found from " << testing::SourceDir();
  const std::string text((std::istreambuf_iterator<char>(doc)), {});
  const std::string begin = "Example:\n\n```yaml\n";
  const auto start = text.find(begin);
  ASSERT_NE(start, std::string::npos);
  const auto end = text.find("```", start + begin.size());
  testing::TempDir dir;
  WriteText(dir / "example.yaml", text.substr(start + begin.size(), end - start - begin.size()));
  LogCapture log;
  const Settings s = ReadSettings(dir / "example.yaml");
  EXPECT_EQ(s.camera.width, 1242);
  ASSERT_TRUE(s.lidar.has_value());
  EXPECT_NEAR(s.lidar->T_cam_lidar.translation().z(), -0.2721, 1e-3);
  EXPECT_THAT(log.Text(), Not(HasSubstr("warn")));
}

struct BadValue {
  const char* name;
  const char* from;
  const char* to;
  const char* expect_key;
  const char* expect_value;  // the offending value as the message shows it
};

void PrintTo(const BadValue& value, std::ostream* os) { *os << value.name; }

class SettingsBadValue : public ::testing::TestWithParam<BadValue> {};

TEST_P(SettingsBadValue, RejectedNamingKeyFileAndValue) {
  const BadValue& p = GetParam();
  testing::TempDir dir;
  const auto path = dir / (std::string(p.name) + ".yaml");
  WriteText(path, Replace(kPinholeLidar, p.from, p.to));
  const std::string error = ErrorOf(path);
  EXPECT_THAT(error, HasSubstr(path.string() + ":" + p.expect_key)) << error;
  EXPECT_THAT(error, HasSubstr(p.expect_value)) << error;
  EXPECT_THAT(error, HasSubstr("expected")) << error;
}

INSTANTIATE_TEST_SUITE_P(
    All, SettingsBadValue,
    ::testing::Values(
        BadValue{"negative_fx", "Camera1.fx: 721.5377", "Camera1.fx: -721.5", "Camera1.fx",
                 "-721.5"},
        BadValue{"nan_fx", "Camera1.fx: 721.5377", "Camera1.fx: .nan", "Camera1.fx", "nan"},
        BadValue{"text_fx", "Camera1.fx: 721.5377", "Camera1.fx: \"abc\"", "Camera1.fx", "\"abc\""},
        BadValue{"unknown_type", "\"PinHole\"", "\"Fisheye\"", "Camera.type", "\"Fisheye\""},
        BadValue{"fractional_width", "Camera.width: 1242", "Camera.width: 1242.5", "Camera.width",
                 "1242.5"},
        BadValue{"zero_height", "Camera.height: 375", "Camera.height: 0", "Camera.height", "got 0"},
        BadValue{"rgb_two", "Camera.RGB: 0", "Camera.RGB: 2", "Camera.RGB", "got 2"},
        BadValue{"version", "File.version: \"1.0\"", "File.version: \"0.9\"", "File.version",
                 "\"0.9\""},
        BadValue{"matrix_3x4", "rows: 4", "rows: 3", "LiDAR.T_cam_lidar", "3x4"},
        BadValue{"matrix_nan", "0.1, 0, 0, -1", ".nan, 0, 0, -1", "LiDAR.T_cam_lidar", "NaN"},
        BadValue{"matrix_not_rigid", "0, -1, 0, 0.1", "0, -2, 0, 0.1", "LiDAR.T_cam_lidar",
                 "R^T R - I"},
        BadValue{"matrix_scalar",
                 "!!opencv-matrix\n   rows: 4\n   cols: 4\n   dt: f\n   data: [0, -1, 0, 0.1, 0, "
                 "0, -1, -0.07, 1, 0, 0, -0.27, 0, 0, 0, 1]",
                 "5.0", "LiDAR.T_cam_lidar", "5.0"},
        BadValue{"max_below_min", "LiDAR.max_range: 80.0", "LiDAR.max_range: 1.5",
                 "LiDAR.max_range", "1.5"},
        BadValue{"rate_negative", "LiDAR.rate: 10.0", "LiDAR.rate: -10.0", "LiDAR.rate", "-10.0"}),
    [](const ::testing::TestParamInfo<BadValue>& info) { return std::string(info.param.name); });

TEST(Settings, OrbRelationsCheckedThroughOptions) {
  testing::TempDir dir;
  WriteText(dir / "orb.yaml",
            std::string(kPinholeLidar) + "ORBextractor.iniThFAST: 5\nORBextractor.minThFAST: 7\n");
  const std::string error = ErrorOf(dir / "orb.yaml");
  EXPECT_THAT(error, HasSubstr("orb.yaml"));
  EXPECT_THAT(error, HasSubstr("minThFAST"));
}

TEST(Settings, FileProblems) {
  testing::TempDir dir;
  EXPECT_THAT(ErrorOf(dir / "absent.yaml"), HasSubstr("absent.yaml: file not found"));
  WriteText(dir / "plain.yaml", "Camera.type: \"PinHole\"\n");
  EXPECT_THAT(ErrorOf(dir / "plain.yaml"), HasSubstr("%YAML:1.0"));
  WriteText(dir / "broken.yaml", "%YAML:1.0\nCamera.type: [1, 2\n");
  EXPECT_THAT(ErrorOf(dir / "broken.yaml"), HasSubstr("broken.yaml: invalid YAML"));
  WriteText(dir / "twice.yaml", std::string(kPinholeLidar) + "Camera1.fx: 700.0\n");
  EXPECT_THAT(ErrorOf(dir / "twice.yaml"),
              HasSubstr("twice.yaml:Camera1.fx: key appears more than once"));
}

TEST(Settings, WriteRejectsInvalidOptions) {
  testing::TempDir dir;
  Settings s;  // width 0, fx 0
  EXPECT_THROW(WriteSettings(s, dir / "bad.yaml"), std::invalid_argument);
  EXPECT_FALSE(std::filesystem::exists(dir / "bad.yaml"));
}

// ---- Objects.* and Class.<name>.* (docs/objects.md) -------------------------------------------

std::string TextOf(const std::filesystem::path& path) {
  std::ifstream in(path);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

TEST(SettingsObjects, AbsentSectionIsNullopt) {
  testing::TempDir dir;
  WriteText(dir / "s.yaml", kPinholeLidar);
  EXPECT_FALSE(ReadSettings(dir / "s.yaml").objects.has_value());
}

TEST(SettingsObjects, RoundTripBitExact) {
  testing::TempDir dir;
  Settings s = SmallPinhole();
  objects::ObjectsOptions o;
  o.decoder_dir = "/opt/dspslam/models dir";
  o.matching = objects::MatchingMode::kPerBoxBest;
  o.association = objects::AssociationMode::kFixedRadius;
  o.fixed_radius_m = 5.0 + 1e-12;
  o.second_pass = false;
  o.traffic_side = detect::TrafficSide::kLeft;
  o.classes[0].tau_2d = 1.0 / 3.0;  // digits a %g-style writer would lose
  o.classes[0].point_ratio = 0.1 + 0.2;
  o.classes[1].length_m = 12.000000000000002;
  o.classes[1].k_surface = 42.5;
  o.classes[3].k_render = 0.0;
  o.classes[3].k_code = 1e-7;
  o.classes[3].min_points_associate = 0;
  o.classes[3].min_points_create = 0;
  objects::ClassOptions truck;
  truck.name = "truck";
  truck.decoder = "trucks/truck_v2.dsdf";
  truck.length_m = 7.3;
  truck.width_m = 2.45;
  truck.tau_3d = 0.0;
  o.classes.insert(o.classes.begin() + 1, truck);  // order is kept
  s.objects = o;
  WriteSettings(s, dir / "a.yaml");
  const Settings r = ReadSettings(dir / "a.yaml");
  ExpectSameSettings(s, r);
  ASSERT_TRUE(r.objects.has_value());
  EXPECT_EQ(r.objects->classes.size(), 5u);
  EXPECT_EQ(r.objects->classes[1].name, "truck");
  EXPECT_FALSE(r.objects->classes[0].k_surface.has_value());
  // Written again, the file is the same byte for byte.
  WriteSettings(r, dir / "b.yaml");
  EXPECT_EQ(TextOf(dir / "a.yaml"), TextOf(dir / "b.yaml"));

  // The defaults round-trip too (and a disabled layer with no classes).
  s.objects = objects::ObjectsOptions{};
  WriteSettings(s, dir / "c.yaml");
  ExpectSameSettings(s, ReadSettings(dir / "c.yaml"));
  s.objects->enabled = false;
  s.objects->classes.clear();
  WriteSettings(s, dir / "d.yaml");
  ExpectSameSettings(s, ReadSettings(dir / "d.yaml"));
}

TEST(SettingsObjects, ClassBlockOverridesTheBuiltInDefaults) {
  testing::TempDir dir;
  WriteText(dir / "s.yaml", std::string(kPinholeLidar) +
                                "Class.car.point_ratio: 0.6\n"
                                "Class.car.k_surface: 50\n"
                                "Class.pedestrian.tau_2d: 0.35\n");
  LogCapture log;
  const Settings s = ReadSettings(dir / "s.yaml");
  ASSERT_TRUE(s.objects.has_value());
  objects::ObjectsOptions expected;
  expected.classes[0].point_ratio = 0.6;
  expected.classes[0].k_surface = 50.0;
  expected.classes[3].tau_2d = 0.35;
  EXPECT_TRUE(*s.objects == expected);
  EXPECT_THAT(log.Text(), Not(HasSubstr("unknown")));
}

TEST(SettingsObjects, NewClassIsABlockAndADecoderFile) {
  testing::TempDir dir;
  WriteText(dir / "s.yaml", std::string(kPinholeLidar) +
                                "Objects.decoder_dir: \"/data/models\"\n"
                                "Class.truck.decoder: \"truck.dsdf\"\n"
                                "Class.truck.length: 7.5\n"
                                "Class.truck.width: 2.5\n");
  const Settings s = ReadSettings(dir / "s.yaml");
  ASSERT_TRUE(s.objects.has_value());
  ASSERT_EQ(s.objects->classes.size(), 5u);  // the built-in four, then the new one
  const auto* truck = s.objects->FindClass("truck");
  ASSERT_NE(truck, nullptr);
  EXPECT_EQ(truck->decoder, "truck.dsdf");
  EXPECT_EQ(truck->AssociationRadius(), std::hypot(7.5, 2.5));
  EXPECT_EQ(truck->point_ratio, 0.5);  // plain defaults for what the block leaves out
  EXPECT_EQ(truck->min_points_create, 50);
  EXPECT_EQ(s.objects->decoder_dir, "/data/models");
}

TEST(SettingsObjects, ClassListSelectsAndOrders) {
  testing::TempDir dir;
  WriteText(dir / "s.yaml", std::string(kPinholeLidar) +
                                "Objects.classes: \"pedestrian, car\"\n"
                                "Objects.association: \"fixed_radius\"\n"
                                "Objects.fixed_radius: 4.0\n"
                                "Objects.second_pass: 0\n"
                                "Objects.traffic_side: \"left\"\n"
                                "Objects.enabled: 1\n");
  const Settings s = ReadSettings(dir / "s.yaml");
  ASSERT_TRUE(s.objects.has_value());
  ASSERT_EQ(s.objects->classes.size(), 2u);
  EXPECT_EQ(s.objects->classes[0].name, "pedestrian");
  EXPECT_EQ(s.objects->classes[1].name, "car");
  EXPECT_EQ(s.objects->association, objects::AssociationMode::kFixedRadius);
  EXPECT_EQ(s.objects->fixed_radius_m, 4.0);
  EXPECT_FALSE(s.objects->second_pass);
  EXPECT_EQ(s.objects->traffic_side, detect::TrafficSide::kLeft);
  EXPECT_TRUE(s.objects->enabled);
}

// A valid objects section; tests replace single lines to break it.
const char* const kObjectsSection = R"(Objects.enabled: 1
Objects.classes: "car bus truck"
Objects.matching: "global_greedy"
Objects.association: "class_radius"
Objects.fixed_radius: 5.0
Objects.second_pass: 1
Objects.traffic_side: "right"
Class.car.tau_2d: 0.5
Class.car.min_points_associate: 25
Class.car.min_points_create: 50
Class.bus.length: 11.0
Class.truck.decoder: "truck.dsdf"
Class.truck.length: 7.5
Class.truck.width: 2.5
Class.truck.k_code: 0.25
)";

struct BadObjectsValue {
  const char* name;
  const char* from;
  const char* to;
  const char* expect_key;
  const char* expect_text;
};

void PrintTo(const BadObjectsValue& value, std::ostream* os) { *os << value.name; }

class SettingsObjectsBadValue : public ::testing::TestWithParam<BadObjectsValue> {};

TEST(SettingsObjects, ValidSectionOfTheBadValueTestsReads) {
  testing::TempDir dir;
  WriteText(dir / "s.yaml", std::string(kPinholeLidar) + kObjectsSection);
  const Settings s = ReadSettings(dir / "s.yaml");
  ASSERT_TRUE(s.objects.has_value());
  EXPECT_EQ(s.objects->classes.size(), 3u);
}

TEST_P(SettingsObjectsBadValue, RejectedNamingKeyAndFile) {
  const BadObjectsValue& p = GetParam();
  testing::TempDir dir;
  const auto path = dir / (std::string(p.name) + ".yaml");
  WriteText(path, std::string(kPinholeLidar) + Replace(kObjectsSection, p.from, p.to));
  const std::string error = ErrorOf(path);
  EXPECT_THAT(error, HasSubstr(path.string() + ":" + p.expect_key)) << error;
  EXPECT_THAT(error, HasSubstr(p.expect_text)) << error;
}

INSTANTIATE_TEST_SUITE_P(
    All, SettingsObjectsBadValue,
    ::testing::Values(
        BadObjectsValue{"enabled_two", "Objects.enabled: 1", "Objects.enabled: 2",
                        "Objects.enabled", "got 2, expected 0 or 1"},
        BadObjectsValue{"matching", "\"global_greedy\"", "\"best\"", "Objects.matching",
                        "\"best\""},
        BadObjectsValue{"association", "\"class_radius\"", "\"5m\"", "Objects.association",
                        "\"5m\""},
        BadObjectsValue{"radius_zero", "Objects.fixed_radius: 5.0", "Objects.fixed_radius: 0",
                        "Objects.fixed_radius", "expected a number > 0"},
        BadObjectsValue{"second_pass_text", "Objects.second_pass: 1",
                        "Objects.second_pass: \"yes\"", "Objects.second_pass", "\"yes\""},
        BadObjectsValue{"traffic_side_word", "Objects.traffic_side: \"right\"",
                        "Objects.traffic_side: \"up\"", "Objects.traffic_side", "\"up\""},
        BadObjectsValue{"tau_above_one", "Class.car.tau_2d: 0.5", "Class.car.tau_2d: 1.5",
                        "Class.car.tau_2d", "got 1.5"},
        BadObjectsValue{"tau_3d_negative", "Class.car.tau_2d: 0.5", "Class.car.tau_3d: -0.5",
                        "Class.car.tau_3d", "got -0.5"},
        BadObjectsValue{"ratio_zero", "Class.car.tau_2d: 0.5", "Class.car.point_ratio: 0.0",
                        "Class.car.point_ratio", "(0, 1]"},
        BadObjectsValue{"length_negative", "Class.bus.length: 11.0", "Class.bus.length: -11.0",
                        "Class.bus.length", "got -11.0"},
        BadObjectsValue{"width_text", "Class.bus.length: 11.0", "Class.bus.width: \"wide\"",
                        "Class.bus.width", "\"wide\""},
        BadObjectsValue{"points_fraction", "Class.car.min_points_associate: 25",
                        "Class.car.min_points_associate: 25.5", "Class.car.min_points_associate",
                        "integer"},
        BadObjectsValue{"create_below_associate", "Class.car.min_points_create: 50",
                        "Class.car.min_points_create: 10", "Class.car.min_points_create",
                        "min_points_associate (25)"},
        BadObjectsValue{"weight_negative", "Class.truck.k_code: 0.25", "Class.truck.k_code: -1.0",
                        "Class.truck.k_code", "weight >= 0"},
        BadObjectsValue{"custom_without_decoder", "Class.truck.decoder: \"truck.dsdf\"\n", "",
                        "Class.truck.decoder", "not built in"},
        BadObjectsValue{"custom_without_width", "Class.truck.width: 2.5\n", "", "Class.truck.width",
                        "footprint width"},
        BadObjectsValue{"empty_decoder", "\"truck.dsdf\"", "\"\"", "Class.truck.decoder",
                        "decoder file"},
        BadObjectsValue{"block_not_listed", "Class.bus.length: 11.0", "Class.van.length: 5.0",
                        "Class.van", "not listed in Objects.classes"},
        BadObjectsValue{"listed_twice", "\"car bus truck\"", "\"car bus car\"", "Objects.classes",
                        "listed twice"},
        BadObjectsValue{"bad_list_name", "\"car bus truck\"", "\"car bus.x\"", "Objects.classes",
                        "\"bus.x\""},
        BadObjectsValue{"no_field", "Class.bus.length: 11.0", "Class.bus: 11.0", "Class.bus",
                        "Class.<name>.<field>"},
        BadObjectsValue{"no_classes", "\"car bus truck\"", "\" \"", "Objects.classes",
                        "at least one"}),
    [](const ::testing::TestParamInfo<BadObjectsValue>& info) {
      return std::string(info.param.name);
    });

TEST(SettingsObjects, DocumentationExampleReads) {
  std::ifstream doc(testing::SourceDir() / "docs" / "objects.md");
  ASSERT_TRUE(doc.good()) << "docs/objects.md not found from " << testing::SourceDir();
  const std::string text((std::istreambuf_iterator<char>(doc)), {});
  const std::string begin = "```yaml\n";
  const auto start = text.find(begin);
  ASSERT_NE(start, std::string::npos);
  const auto end = text.find("```", start + begin.size());
  testing::TempDir dir;
  WriteText(
      dir / "example.yaml",
      std::string(kPinholeLidar) + text.substr(start + begin.size(), end - start - begin.size()));
  LogCapture log;
  const Settings s = ReadSettings(dir / "example.yaml");
  ASSERT_TRUE(s.objects.has_value());
  ASSERT_EQ(s.objects->classes.size(), 5u);
  EXPECT_EQ(s.objects->association, objects::AssociationMode::kFixedRadius);
  EXPECT_EQ(s.objects->FindClass("pedestrian")->tau_2d, 0.6);
  EXPECT_EQ(s.objects->FindClass("truck")->k_code, 0.1);
  EXPECT_THAT(log.Text(), Not(HasSubstr("warn")));
}

TEST(SettingsObjects, WriteRejectsInvalidObjects) {
  testing::TempDir dir;
  Settings s;
  s.camera.width = 640;
  s.camera.height = 480;
  s.camera.fx = s.camera.fy = 500;
  s.objects = objects::ObjectsOptions{};
  s.objects->classes[2].width_m = -1;
  EXPECT_THROW(WriteSettings(s, dir / "bad.yaml"), std::invalid_argument);
  s.objects = objects::ObjectsOptions{};
  s.objects->classes[0].decoder = "my \"car\".dsdf";
  EXPECT_THROW(WriteSettings(s, dir / "bad.yaml"), std::invalid_argument);
  EXPECT_FALSE(std::filesystem::exists(dir / "bad.yaml"));
}

TEST(OverrideSettings, SetsTheKeysAndKeepsTheRest) {
  const Settings base = SmallPinhole();
  const Settings s =
      OverrideSettings(base, {{"ORBextractor.nFeatures", "1500"}, {"Camera1.fx", "512.25"}});
  EXPECT_EQ(s.orb.num_features, 1500);
  EXPECT_EQ(s.camera.fx, 512.25);
  EXPECT_EQ(s.camera.fy, base.camera.fy);
  EXPECT_EQ(s.orb.num_levels, base.orb.num_levels);
  EXPECT_FALSE(s.objects.has_value());
  // No overrides: the same settings back.
  EXPECT_EQ(OverrideSettings(base, {}).orb.num_features, base.orb.num_features);
}

TEST(OverrideSettings, AClassKeyTurnsTheObjectSectionOn) {
  const Settings s = OverrideSettings(SmallPinhole(), {{"Class.car.tau_2d", "0.55"}});
  ASSERT_TRUE(s.objects.has_value());
  const auto& classes = s.objects->classes;
  const auto car = std::find_if(classes.begin(), classes.end(),
                                [](const objects::ClassOptions& c) { return c.name == "car"; });
  ASSERT_NE(car, classes.end());
  EXPECT_EQ(car->tau_2d, 0.55);
}

TEST(OverrideSettings, BadKeysAndValuesNameTheKey) {
  const Settings base = SmallPinhole();
  auto message = [&](const std::string& key, const std::string& value) {
    try {
      OverrideSettings(base, {{key, value}});
    } catch (const core::InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_THAT(message("ORBextractor.nFeaturez", "10"),
              ::testing::HasSubstr("--set ORBextractor.nFeaturez: not a settings key"));
  EXPECT_THAT(message("ORBextractor.nFeatures", "\"many\""),
              ::testing::HasSubstr("--set ORBextractor.nFeatures"));
  EXPECT_THAT(message("ORBextractor.nFeatures", "-5"), ::testing::StartsWith("--set "));
  EXPECT_THAT(message("LiDAR.T_cam_lidar", "1"), ::testing::HasSubstr("matrix"));
  EXPECT_THAT(message("bad key", "1"), ::testing::HasSubstr("expected a settings key"));
}

}  // namespace
}  // namespace dspslam::io
