// The compact scan format (.pcz): round trip within half a quantisation step, the size against
// the 20-byte records, damaged files rejected with the file's name, and a generic sequence
// written with compact scans and JPEG images read back.
#include "io/lidar_pcz.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>

#include <opencv2/core.hpp>

#include "core/error.h"
#include "io/lidar_bin.h"
#include "io/sequence.h"
#include "io/sequence_writer.h"
#include "testing/test_support.h"

namespace dspslam::io {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// A spinning 32-beam LiDAR in a street: walls 4-9 m to the sides, the road below, open ahead,
// with 2 cm range noise and some missing returns (column-major, as the simulator writes).
std::vector<lidar::LidarPoint> StreetScan(uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.02);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<lidar::LidarPoint> points;
  const int columns = 1800, beams = 32;
  for (int c = 0; c < columns; ++c) {
    const double az = 2.0 * M_PI * c / columns;
    for (int b = 0; b < beams; ++b) {
      const double el = (-25.0 + 40.0 * b / (beams - 1)) * M_PI / 180.0;
      const double dx = std::cos(el) * std::cos(az), dy = std::cos(el) * std::sin(az);
      const double dz = std::sin(el);
      double r = 1e9;
      if (dz < 0) r = std::min(r, -1.9 / dz);
      if (dy > 0) r = std::min(r, 9.0 / dy);
      if (dy < 0) r = std::min(r, -4.0 / dy);
      if (r > 100.0 || u(rng) < 0.05) continue;
      r += noise(rng);
      lidar::LidarPoint p;
      p.x = static_cast<float>(r * dx);
      p.y = static_cast<float>(r * dy);
      p.z = static_cast<float>(r * dz);
      p.intensity = static_cast<float>(u(rng));
      p.time_offset = static_cast<float>(-0.05 + 0.1 * (c + 0.5) / columns);
      points.push_back(p);
    }
  }
  return points;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const core::InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

TEST(LidarPcz, RoundTripWithinHalfAStepAndFourTimesSmaller) {
  testing::TempDir dir;
  const std::vector<lidar::LidarPoint> points = StreetScan(1);
  ASSERT_GT(points.size(), 30000u);
  WriteLidarPcz(dir / "a.pcz", points);
  WriteLidarBin(dir / "a.bin", points);
  const std::vector<lidar::LidarPoint> back = ReadLidarScanFile(dir / "a.pcz", 5);
  ASSERT_EQ(back.size(), points.size());
  const PczOptions o;
  for (size_t i = 0; i < points.size(); ++i) {
    const lidar::LidarPoint &p = points[i], &q = back[i];
    const double tol = 0.5 * o.xyz_step_m + 1e-5;  // float rounding at up to 100 m
    ASSERT_NEAR(p.x, q.x, tol) << i;
    ASSERT_NEAR(p.y, q.y, tol) << i;
    ASSERT_NEAR(p.z, q.z, tol) << i;
    ASSERT_NEAR(p.intensity, q.intensity, 0.5 * o.intensity_step + 1e-7) << i;
    ASSERT_NEAR(p.time_offset, q.time_offset, 0.5 * o.time_step_s + 1e-8) << i;
  }
  const double ratio = static_cast<double>(fs::file_size(dir / "a.bin")) /
                       static_cast<double>(fs::file_size(dir / "a.pcz"));
  RecordProperty("size_ratio", std::to_string(ratio));
  EXPECT_GT(ratio, 3.5);
  // Empty scans too.
  WriteLidarPcz(dir / "empty.pcz", {});
  EXPECT_TRUE(ReadLidarPcz(dir / "empty.pcz").empty());
}

TEST(LidarPcz, DamagedFilesAreRejectedWithTheirName) {
  testing::TempDir dir;
  WriteLidarPcz(dir / "a.pcz", StreetScan(2));
  const std::string bytes = [&] {
    std::ifstream in(dir / "a.pcz", std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }();
  const auto write = [&](const std::string& name, const std::string& data) {
    std::ofstream(dir / name, std::ios::binary) << data;
    return dir / name;
  };
  const fs::path cut = write("cut.pcz", bytes.substr(0, bytes.size() - 100));
  EXPECT_THAT(ErrorOf([&] { ReadLidarPcz(cut); }), HasSubstr("truncated"));
  EXPECT_THAT(ErrorOf([&] { CheckLidarScanFile(cut, 5); }), HasSubstr("cut.pcz"));
  std::string flipped = bytes;
  flipped[flipped.size() / 2] = static_cast<char>(flipped[flipped.size() / 2] ^ 0x5a);
  EXPECT_THAT(ErrorOf([&] { ReadLidarPcz(write("flip.pcz", flipped)); }), HasSubstr("flip.pcz"));
  EXPECT_THAT(ErrorOf([&] { ReadLidarPcz(write("bin.pcz", std::string(200, '\1'))); }),
              HasSubstr("not a .pcz"));
  EXPECT_THAT(ErrorOf([&] { ReadLidarPcz(dir / "missing.pcz"); }), HasSubstr("not found"));
  lidar::LidarPoint far;
  far.x = 3e6f;  // 3000 km: beyond the int32 range at 1 mm
  EXPECT_THROW(WriteLidarPcz(dir / "far.pcz", {far}), std::invalid_argument);
}

TEST(LidarPcz, GenericSequenceWithCompactScansAndJpegImagesReadsBack) {
  testing::TempDir dir;
  Settings s;
  s.camera.width = 64;
  s.camera.height = 48;
  s.camera.fx = s.camera.fy = 50;
  s.camera.cx = 31.5;
  s.camera.cy = 23.5;
  s.lidar = lidar::LidarOptions{};
  SequenceWriterOptions wo;
  wo.jpeg_quality = 90;
  wo.compact_scans = true;
  std::vector<lidar::LidarPoint> points = StreetScan(3);
  {
    SequenceWriter w(dir / "seq", s, wo);
    cv::Mat image(48, 64, CV_8UC3);
    for (int v = 0; v < 48; ++v)
      for (int u = 0; u < 64; ++u) image.at<cv::Vec3b>(v, u) = cv::Vec3b(u * 4, v * 5, 128);
    w.AddFrame(1000, image);
    lidar::LidarScan scan;
    scan.t_ns = 2000;
    scan.points = points;
    w.AddScan(scan);
    w.Finish();
  }
  EXPECT_TRUE(fs::exists(dir / "seq" / "camera0" / "images" / "000000.jpg"));
  EXPECT_TRUE(fs::exists(dir / "seq" / "lidar" / "scans" / "000000.pcz"));
  const auto seq = OpenSequence(dir / "seq");
  ASSERT_EQ(seq->info().num_scans(), 1);
  const lidar::LidarScan scan = seq->ReadScan(0);
  ASSERT_EQ(scan.points.size(), points.size());
  for (size_t i = 0; i < points.size(); i += 97) EXPECT_NEAR(scan.points[i].x, points[i].x, 6e-4);
  const cv::Mat back = seq->ReadFrame(0).image;
  ASSERT_EQ(back.cols, 64);
  EXPECT_NEAR(back.at<cv::Vec3b>(20, 30)[0], 120, 6);  // a smooth ramp survives JPEG
}

}  // namespace
}  // namespace dspslam::io
