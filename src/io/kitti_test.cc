#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "io/kitti_calib.h"
#include "io/sequence.h"
#include "testing/test_support.h"

namespace dspslam::io {
namespace {

namespace fs = std::filesystem;
using geometry::Mat3;
using geometry::Mat4;
using geometry::Vec3;
using geometry::Vec4;
using ::testing::HasSubstr;

std::string ErrorText(const std::function<void()>& f) {
  try {
    f();
  } catch (const core::InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

std::string Numbers(const Eigen::MatrixXd& m) {
  std::string out;
  char buf[40];
  for (int r = 0; r < m.rows(); ++r) {
    for (int c = 0; c < m.cols(); ++c) {
      std::snprintf(buf, sizeof(buf), " %.17g", m(r, c));
      out += buf;
    }
  }
  return out;
}

void WriteBin(const fs::path& path, const std::vector<float>& values) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(values.data()),
             static_cast<std::streamsize>(values.size() * 4));
}

void WriteImage(const fs::path& path, int type, int value) {
  fs::create_directories(path.parent_path());
  cv::imwrite(path.string(), cv::Mat(30, 40, type, cv::Scalar::all(value)));
}

// Pinhole projection with the intrinsics, as the camera module would do it.
Eigen::Vector2d Project(const camera::CameraOptions& c, const Vec3& p) {
  return {c.fx * p.x() / p.z() + c.cx, c.fy * p.y() / p.z() + c.cy};
}

Vec3 OffsetFromP(const Mat34& P) {
  // P = K [I | t]: solve K t = P[:, 3] by back substitution (K upper triangular, zero skew).
  const double tz = P(2, 3) / P(2, 2);
  const double ty = (P(1, 3) - P(1, 2) * tz) / P(1, 1);
  const double tx = (P(0, 3) - P(0, 2) * tz) / P(0, 0);
  return {tx, ty, tz};
}

// ---- KITTI odometry, synthetic ---------------------------------------------------------------

struct OdometryFixture {
  testing::TempDir dir;
  Mat34 P0, P2;
  Mat4 Tr;
  std::vector<Mat4> poses;
  fs::path root() const { return dir / "sequences" / "00"; }

  OdometryFixture() {
    P0 << 718.856, 0, 607.1928, 0, 0, 718.856, 185.2157, 0, 0, 0, 1, 0;
    P2 << 718.856, 0, 607.1928, 45.38225, 0, 718.856, 185.2157, -0.1130887, 0, 0, 1, 0.003779761;
    geometry::Vec6 xi;
    xi << -0.012, -0.054, -0.292, 1.2, -1.2, 1.2;  // roughly KITTI's velodyne-to-camera
    Tr = geometry::SE3::Exp(xi).Matrix();
    fs::create_directories(root());
    Mat34 P1 = P0;
    P1(0, 3) = -386.1448;
    std::ofstream(root() / "calib.txt")
        << "P0:" << Numbers(P0) << "\nP1:" << Numbers(P1) << "\nP2:" << Numbers(P2)
        << "\nP3:" << Numbers(P2) << "\nTr:" << Numbers(Tr.topRows<3>()) << "\n";
    std::ofstream(root() / "times.txt") << "0.000000e+00\n1.036000e-01\n2.073000e-01\n";
    std::ofstream poses_file(dir / "poses_00.txt");
    for (int i = 0; i < 3; ++i) {
      geometry::Vec6 motion = geometry::Vec6::Zero();
      motion(2) = 0.8 * i;
      motion(4) = 0.01 * i;
      poses.push_back(geometry::SE3::Exp(motion).Matrix());
      poses_file << Numbers(poses.back().topRows<3>()).substr(1) << "\n";
      char name[16];
      std::snprintf(name, sizeof(name), "%06d", i);
      WriteImage(root() / "image_0" / (std::string(name) + ".png"), CV_8UC1, 10 * i);
      WriteImage(root() / "image_2" / (std::string(name) + ".png"), CV_8UC3, 10 * i);
      WriteBin(root() / "velodyne" / (std::string(name) + ".bin"),
               {10.f + i, 1.f, -0.5f, 0.25f, 20.f, -3.f, 1.f, 0.75f});
    }
  }
};

TEST(KittiOdometry, GreyCameraZero) {
  OdometryFixture f;
  EXPECT_EQ(DetectSequenceFormat(f.root()), SequenceFormat::kKittiOdometry);
  const auto seq = OpenSequence(f.root());
  const SequenceInfo& info = seq->info();
  EXPECT_EQ(info.format, SequenceFormat::kKittiOdometry);
  EXPECT_EQ(info.name, "00");
  ASSERT_EQ(info.num_frames(), 3);
  ASSERT_EQ(info.num_scans(), 3);
  EXPECT_EQ(info.frame_times_ns, (std::vector<int64_t>{0, 103'600'000, 207'300'000}));
  EXPECT_EQ(info.scan_times_ns, info.frame_times_ns);
  EXPECT_EQ(OpenKittiOdometry(f.root() / "")->info().name, "00");
  const auto& cam = info.settings.camera;
  EXPECT_EQ(cam.type, camera::CameraType::kPinhole);
  EXPECT_EQ(cam.width, 40);
  EXPECT_EQ(cam.height, 30);
  EXPECT_EQ(cam.fx, 718.856);
  EXPECT_EQ(cam.fy, 718.856);
  EXPECT_EQ(cam.cx, 607.1928);
  EXPECT_EQ(cam.cy, 185.2157);
  ASSERT_TRUE(info.settings.lidar.has_value());
  EXPECT_LE((info.settings.lidar->T_cam_lidar.Matrix() - f.Tr).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_FALSE(info.groundtruth.has_value());

  std::string order;
  while (auto event = seq->Next()) {
    if (auto* frame = std::get_if<CameraFrame>(&*event)) {
      EXPECT_EQ(frame->image.type(), CV_8UC1);
      EXPECT_EQ(frame->image.at<uint8_t>(0, 0), 10 * frame->index);
      order += 'c';
    } else {
      const auto& scan = std::get<lidar::LidarScan>(*event);
      ASSERT_EQ(scan.points.size(), 2u);
      EXPECT_EQ(scan.points[0].x, 10.f + scan.index);
      EXPECT_EQ(scan.points[1].intensity, 0.75f);
      EXPECT_EQ(scan.points[1].time_offset, 0.f);
      order += 'L';
    }
  }
  EXPECT_EQ(order, "cLcLcL");
}

TEST(KittiOdometry, ColourCameraTwoIncludesBaseline) {
  OdometryFixture f;
  SequenceOptions options;
  options.kitti_camera = 2;
  options.poses_file = f.dir / "poses_00.txt";
  const auto seq = OpenSequence(f.root(), options);
  const SequenceInfo& info = seq->info();
  EXPECT_EQ(info.settings.camera.cx, 607.1928);
  const Vec3 t2 = OffsetFromP(f.P2);
  EXPECT_NEAR(t2.x(), 45.38225 / 718.856 - 607.1928 * 0.003779761 / 718.856, 1e-15);
  Mat4 expected = f.Tr;
  expected.topRightCorner<3, 1>() += t2;
  ASSERT_TRUE(info.settings.lidar.has_value());
  const geometry::SE3& T = info.settings.lidar->T_cam_lidar;
  EXPECT_LE((T.Matrix() - expected).cwiseAbs().maxCoeff(), 1e-12);
  // A LiDAR point lands where P2 · Tr puts it.
  const Vec4 X(12.0, -1.5, 0.4, 1.0);
  const Vec3 d = f.P2 * (f.Tr * X);
  const Eigen::Vector2d direct(d.x() / d.z(), d.y() / d.z());
  EXPECT_LE((Project(info.settings.camera, T * X.head<3>()) - direct).norm(), 1e-9);

  ASSERT_TRUE(info.groundtruth.has_value());
  ASSERT_EQ(info.groundtruth->size(), 3u);
  for (int i = 0; i < 3; ++i) {
    Mat4 T_cam0_cam2 = Mat4::Identity();
    T_cam0_cam2.topRightCorner<3, 1>() = -t2;
    EXPECT_EQ((*info.groundtruth)[i].t_ns, info.frame_times_ns[i]);
    EXPECT_LE(((*info.groundtruth)[i].T_world_body.Matrix() - f.poses[i] * T_cam0_cam2)
                  .cwiseAbs()
                  .maxCoeff(),
              1e-12);
  }
  const CameraFrame frame = seq->ReadFrame(1);
  EXPECT_EQ(frame.image.type(), CV_8UC3);
  EXPECT_EQ(frame.path, f.root() / "image_2" / "000001.png");
}

TEST(KittiOdometry, BadInputIsNamed) {
  OdometryFixture f;
  SequenceOptions options;
  options.kitti_camera = 3;
  EXPECT_THAT(ErrorText([&] { OpenSequence(f.root(), options); }),
              HasSubstr((f.root() / "image_3").string() + ": image folder for camera 3 not found"));

  std::ofstream(f.root() / "times.txt") << "0.0\n0.1\n0.2\n0.3\n";
  EXPECT_THAT(ErrorText([&] { OpenSequence(f.root()); }),
              HasSubstr((f.root() / "image_0" / "000003.png").string() + ": image file not found"));
  std::ofstream(f.root() / "times.txt") << "0.0\n0.1\n0.1\n";
  EXPECT_THAT(ErrorText([&] { OpenSequence(f.root()); }), HasSubstr("times.txt:3"));
  std::ofstream(f.root() / "times.txt") << "0.0\n0.1\n0.2\n";

  std::ofstream(f.dir / "short_poses.txt") << "1 0 0 0 0 1 0 0 0 0 1 0\n";
  options.kitti_camera = 0;
  options.poses_file = f.dir / "short_poses.txt";
  EXPECT_THAT(ErrorText([&] { OpenSequence(f.root(), options); }), HasSubstr("short_poses.txt"));

  fs::resize_file(f.root() / "velodyne" / "000001.bin", 17);
  const std::string error = ErrorText([&] { OpenSequence(f.root()); });
  EXPECT_THAT(error, HasSubstr("000001.bin"));
  EXPECT_THAT(error, HasSubstr("17 bytes"));

  std::ofstream(f.root() / "calib.txt") << "P0: 1 2 3\n";
  EXPECT_THAT(ErrorText([&] { OpenSequence(f.root()); }),
              HasSubstr("calib.txt:1: P0 has 3 numbers, expected 12"));
  std::ofstream(f.root() / "calib.txt") << "P0: 1 0 0 0 0 1 0 0 0 0 1 nan\n";
  EXPECT_THAT(ErrorText([&] { OpenSequence(f.root()); }), HasSubstr("calib.txt:1: P0 value 'nan'"));
  // A rectifying matrix that is no rotation is refused, not re-orthonormalised (issue 21).
  std::ofstream(f.root() / "calib.txt")
      << "P0: 700 0 600 0 0 700 180 0 0 0 1 0\nR0_rect: 1 0 0 0 2 0 0 0 1\n";
  EXPECT_THAT(ErrorText([&] { OpenSequence(f.root()); }), HasSubstr("R0_rect: is not a rotation"));
}

// ---- KITTI raw, synthetic (raw calibration pair, timestamps) ---------------------------------

TEST(KittiRaw, RawCalibrationPairAndTimestamps) {
  testing::TempDir dir;
  const fs::path date = dir / "2011_09_26";
  const fs::path drive = date / "2011_09_26_drive_0001_sync";
  Mat34 P2;
  P2 << 721.5377, 0, 609.5593, 44.85728, 0, 721.5377, 172.854, 0.2163791, 0, 0, 1, 0.002745884;
  geometry::Vec6 xi;
  xi << 0.01, -0.02, 0.005, 0.01, -0.02, 0.03;
  const Mat3 R_rect = geometry::SE3::Exp(xi).rotation();
  xi << -0.004, -0.076, -0.27, 1.2, -1.2, 1.2;
  const geometry::SE3 velo = geometry::SE3::Exp(xi);
  fs::create_directories(date);
  std::ofstream(date / "calib_cam_to_cam.txt")
      << "calib_time: 09-Jan-2012 13:57:47\ncorner_dist: 9.950000e-02\n"
      << "S_rect_00: 4.000000e+01 3.000000e+01\nR_rect_00:" << Numbers(R_rect) << "\n"
      << "P_rect_00: 7.215377e+02 0 6.095593e+02 0 0 7.215377e+02 1.72854e+02 0 0 0 1 0\n"
      << "S_rect_02: 4.000000e+01 3.000000e+01\nP_rect_02:" << Numbers(P2) << "\n";
  std::ofstream(date / "calib_velo_to_cam.txt")
      << "calib_time: 15-Mar-2012 11:37:16\nR:" << Numbers(velo.rotation())
      << "\nT:" << Numbers(velo.translation()) << "\ndelta_f: 0 0\ndelta_c: 0 0\n";
  for (int i = 0; i < 3; ++i) {
    char name[16];
    std::snprintf(name, sizeof(name), "%010d", i);
    WriteImage(drive / "image_02" / "data" / (std::string(name) + ".png"), CV_8UC3, i);
    WriteBin(drive / "velodyne_points" / "data" / (std::string(name) + ".bin"),
             {5.f, 0.f, 0.f, 1.f});
  }
  std::ofstream(drive / "image_02" / "timestamps.txt")
      << "2011-09-26 13:02:25.964389445\n2011-09-26 13:02:26.068000000\n2011-09-26 13:02:26.171\n";
  std::ofstream(drive / "velodyne_points" / "timestamps.txt")
      << "2011-09-26 13:02:25.951199337\n2011-09-26 13:02:26.054000000\n2011-09-26 "
         "13:02:26.158000000\n";

  EXPECT_EQ(DetectSequenceFormat(drive), SequenceFormat::kKittiRaw);
  const auto seq = OpenSequence(drive);
  const SequenceInfo& info = seq->info();
  EXPECT_EQ(info.frame_times_ns,
            (std::vector<int64_t>{1317042145964389445, 1317042146068000000, 1317042146171000000}));
  EXPECT_EQ(info.scan_times_ns[0], 1317042145951199337);
  EXPECT_EQ(info.settings.camera.width, 40);
  EXPECT_EQ(info.settings.camera.fx, 721.5377);
  Mat4 expected = Mat4::Identity();
  expected.topRightCorner<3, 1>() = OffsetFromP(P2);
  Mat4 R4 = Mat4::Identity();
  R4.topLeftCorner<3, 3>() = R_rect;
  expected = expected * R4 * velo.Matrix();
  ASSERT_TRUE(info.settings.lidar.has_value());
  EXPECT_LE((info.settings.lidar->T_cam_lidar.Matrix() - expected).cwiseAbs().maxCoeff(), 1e-12);
  std::string order;
  while (auto event = seq->Next()) order += std::holds_alternative<CameraFrame>(*event) ? 'c' : 'L';
  EXPECT_EQ(order, "LcLcLc");

  std::ofstream(drive / "velodyne_points" / "timestamps.txt") << "2011-09-26 13:02:25.951199337\n";
  EXPECT_THAT(ErrorText([&] { OpenSequence(drive); }), HasSubstr("1 timestamps for 3 scans"));
  std::ofstream(drive / "velodyne_points" / "timestamps.txt") << "2011-09-26 25:02:25.9\n";
  EXPECT_THAT(ErrorText([&] { OpenSequence(drive); }),
              HasSubstr("velodyne_points/timestamps.txt:1"));
}

// ---- KITTI raw, real data --------------------------------------------------------------------

// calib.txt read here independently of the reader under test.
std::map<std::string, std::vector<double>> ParseCalib(const fs::path& path) {
  std::map<std::string, std::vector<double>> out;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);) {
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::istringstream values(line.substr(colon + 1));
    auto& v = out[line.substr(0, colon)];
    for (double x; values >> x;) v.push_back(x);
  }
  return out;
}

TEST(KittiRaw, RealDataProjectsLidarIntoImage02) {
  DSPSLAM_SHARED_DATA_OR_SKIP(data, "kitti_raw_0052_78");
  EXPECT_EQ(DetectSequenceFormat(data), SequenceFormat::kKittiRaw);
  const auto seq = OpenSequence(data);
  const SequenceInfo& info = seq->info();
  EXPECT_EQ(info.format, SequenceFormat::kKittiRaw);
  ASSERT_EQ(info.num_frames(), 78);
  ASSERT_EQ(info.num_scans(), 78);
  EXPECT_EQ(info.frame_times_ns[0], 0);
  EXPECT_EQ(info.frame_times_ns[77], 77 * 100'000'000LL);
  EXPECT_EQ(info.scan_times_ns, info.frame_times_ns);
  const auto& cam = info.settings.camera;
  EXPECT_EQ(cam.width, 1242);
  EXPECT_EQ(cam.height, 375);
  EXPECT_EQ(cam.fx, 721.5377);
  EXPECT_EQ(cam.cy, 172.854);
  ASSERT_TRUE(info.settings.lidar.has_value());

  // Direct chain from the file: P2 · R0_rect · Tr_velo_to_cam.
  const auto calib = ParseCalib(data / "calib.txt");
  Mat34 P2;
  Mat4 R0 = Mat4::Identity(), Tr = Mat4::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) {
      P2(r, c) = calib.at("P2").at(4 * r + c);
      Tr(r, c) = calib.at("Tr_velo_to_cam").at(4 * r + c);
    }
    for (int c = 0; c < 3; ++c) R0(r, c) = calib.at("R0_rect").at(3 * r + c);
  }
  const Mat34 direct_chain = P2 * R0 * Tr;
  const Mat4 exact = KittiCamFromVelo(ReadKittiCalibTxt(data / "calib.txt"), 2);
  const geometry::SE3& T_cam_lidar = info.settings.lidar->T_cam_lidar;

  const lidar::LidarScan scan = seq->ReadScan(0);
  int inside = 0;
  double max_exact_px = 0, max_se3_px = 0;
  for (const auto& p : scan.points) {
    const Vec3 X(p.x, p.y, p.z);
    const Vec3 c = T_cam_lidar * X;
    if (!(c.z() > 0)) continue;
    const Eigen::Vector2d uv = Project(cam, c);
    if (uv.x() < 0 || uv.x() >= cam.width || uv.y() < 0 || uv.y() >= cam.height) continue;
    ++inside;
    const Vec3 d = direct_chain * X.homogeneous();
    ASSERT_GT(d.z(), 0.0);
    const Eigen::Vector2d direct(d.x() / d.z(), d.y() / d.z());
    const Vec3 ce = (exact * X.homogeneous()).head<3>();
    ASSERT_GT(ce.z(), 0.0);
    max_exact_px = std::max(max_exact_px, (Project(cam, ce) - direct).norm());
    max_se3_px = std::max(max_se3_px, (uv - direct).norm());
  }
  std::printf(
      "[ info ] frame 0: %zu LiDAR points, %d project into the 1242x375 image with depth > 0\n"
      "[ info ] |pinhole(K^-1 P2 chain) - P2 R0 Tr X| max %.3g px; with the re-orthonormalised "
      "SE3 T_cam_lidar max %.3g px\n",
      scan.points.size(), inside, max_exact_px, max_se3_px);
  EXPECT_GE(inside, 10000);
  EXPECT_LE(max_exact_px, 1e-6);
  // The file's rotations are rounded to 7 digits, so R0_rect · Tr is not exactly a rotation; SE3
  // keeps the nearest one, which moves the projections by ~2e-5 px.
  EXPECT_LE(max_se3_px, 1e-4);

  const CameraFrame frame = seq->ReadFrame(0);
  EXPECT_EQ(frame.image.cols, 1242);
  EXPECT_EQ(frame.image.rows, 375);
  EXPECT_EQ(frame.image.type(), CV_8UC3);
  std::string order;
  for (int i = 0; i < 4; ++i)
    order += std::holds_alternative<CameraFrame>(*seq->Next()) ? 'c' : 'L';
  EXPECT_EQ(order, "cLcL");
}

}  // namespace
}  // namespace dspslam::io
