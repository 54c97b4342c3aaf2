#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <random>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "io/file_sequence.h"
#include "io/lidar_bin.h"
#include "io/sequence.h"
#include "io/sequence_writer.h"
#include "testing/test_support.h"

namespace dspslam::io {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr int kWidth = 64;
constexpr int kHeight = 48;

Settings SmallSettings(bool with_lidar) {
  Settings s;
  s.camera.width = kWidth;
  s.camera.height = kHeight;
  s.camera.fx = s.camera.fy = 50.0;
  s.camera.cx = 32.0;
  s.camera.cy = 24.0;
  s.camera.fps = 25;
  if (with_lidar) {
    lidar::LidarOptions l;
    geometry::Vec6 xi;
    xi << 0.1, -0.2, 0.3, 1.2, -1.2, 1.2;
    l.T_cam_lidar = geometry::SE3::Exp(xi);
    s.lidar = l;
  }
  return s;
}

lidar::LidarScan RandomScan(int64_t t_ns, std::mt19937& rng, int n) {
  std::uniform_real_distribution<float> u(-50.f, 50.f);
  lidar::LidarScan scan;
  scan.t_ns = t_ns;
  for (int i = 0; i < n; ++i) {
    scan.points.push_back({u(rng), u(rng), u(rng), u(rng) * 0.01f + 0.5f, u(rng) * 0.001f});
  }
  return scan;
}

cv::Mat RandomImage(int type, std::mt19937& rng) {
  cv::Mat image(kHeight, kWidth, type);
  cv::theRNG().state = rng();
  cv::randu(image, 0, 256);
  return image;
}

std::string ErrorText(const std::function<void()>& f) {
  try {
    f();
  } catch (const core::InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

// Camera at 25 Hz starting 0.003 s late, LiDAR at 10 Hz: asynchronous streams with some exact
// ties (every 0.2 s + 0.003 never ties; the second camera stream below does).
struct Recording {
  std::vector<int64_t> frame_times, scan_times;
  std::vector<cv::Mat> images;
  std::vector<lidar::LidarScan> scans;
  Trajectory groundtruth;
};

Recording MakeRecording(int64_t frame_start_ns, int image_type) {
  std::mt19937 rng(42);
  Recording r;
  const int64_t t0 = 1'700'000'000'000'000'000;  // absolute times, as real recordings have
  for (int i = 0; i < 25; ++i) {
    r.frame_times.push_back(t0 + frame_start_ns + i * 40'000'000);
    r.images.push_back(RandomImage(image_type, rng));
    geometry::Vec6 xi = geometry::Vec6::Constant(0.01 * i);
    r.groundtruth.push_back({r.frame_times.back(), geometry::SE3::Exp(xi)});
  }
  for (int i = 0; i < 10; ++i) {
    r.scan_times.push_back(t0 + i * 100'000'000);
    r.scans.push_back(RandomScan(r.scan_times.back(), rng, 100 + i));
  }
  return r;
}

void WriteRecording(const fs::path& root, const Recording& r, bool with_lidar = true) {
  SequenceWriter writer(root, SmallSettings(with_lidar), {"unit test", false});
  // Interleave as a simulator would, in time order.
  std::size_t f = 0, s = 0;
  while (f < r.images.size() || (with_lidar && s < r.scans.size())) {
    if (f < r.images.size() &&
        (!with_lidar || s >= r.scans.size() || r.frame_times[f] <= r.scan_times[s])) {
      writer.AddFrame(r.frame_times[f], r.images[f]);
      ++f;
    } else {
      writer.AddScan(r.scans[s]);
      ++s;
    }
  }
  writer.SetGroundTruth(r.groundtruth);
  EXPECT_TRUE(fs::exists(writer.partial_path()));
  EXPECT_FALSE(fs::exists(root));
  writer.Finish();
  EXPECT_FALSE(fs::exists(writer.partial_path()));
}

TEST(GenericSequence, WriteReadRoundTripIsExactAndTimeOrdered) {
  testing::TempDir dir;
  const Recording rec = MakeRecording(3'000'000, CV_8UC3);
  WriteRecording(dir / "seq", rec);

  const auto seq = OpenSequence(dir / "seq");
  const SequenceInfo& info = seq->info();
  EXPECT_EQ(info.format, SequenceFormat::kGeneric);
  EXPECT_EQ(info.name, "unit test");
  EXPECT_EQ(info.num_frames(), 25);
  EXPECT_EQ(info.num_scans(), 10);
  EXPECT_EQ(info.frame_times_ns, rec.frame_times);
  EXPECT_EQ(info.scan_times_ns, rec.scan_times);
  EXPECT_EQ(info.settings.camera.fx, 50.0);
  ASSERT_TRUE(info.settings.lidar.has_value());
  EXPECT_LE(
      (info.settings.lidar->T_cam_lidar.Matrix() - SmallSettings(true).lidar->T_cam_lidar.Matrix())
          .cwiseAbs()
          .maxCoeff(),
      1e-12);
  ASSERT_TRUE(info.groundtruth.has_value());
  ASSERT_EQ(info.groundtruth->size(), 25u);
  for (std::size_t i = 0; i < 25; ++i) {
    EXPECT_EQ((*info.groundtruth)[i].t_ns, rec.frame_times[i]);
    EXPECT_LE(
        ((*info.groundtruth)[i].T_world_body.Matrix() - rec.groundtruth[i].T_world_body.Matrix())
            .cwiseAbs()
            .maxCoeff(),
        1e-12);
  }

  // sequence.yaml doubles as a settings file.
  EXPECT_EQ(ReadSettings(dir / "seq" / "sequence.yaml").camera.fx, 50.0);

  int frames = 0, scans = 0;
  int64_t last_t = INT64_MIN;
  std::string order;
  while (auto event = seq->Next()) {
    if (auto* frame = std::get_if<CameraFrame>(&*event)) {
      EXPECT_EQ(frame->index, frames);
      EXPECT_EQ(frame->t_ns, rec.frame_times[frames]);
      EXPECT_GE(frame->t_ns, last_t);
      last_t = frame->t_ns;
      ASSERT_EQ(frame->image.type(), CV_8UC3);
      EXPECT_EQ(cv::norm(frame->image, rec.images[frames], cv::NORM_INF), 0.0) << frame->path;
      ++frames;
      order += 'c';
    } else {
      const auto& scan = std::get<lidar::LidarScan>(*event);
      EXPECT_EQ(scan.index, scans);
      EXPECT_EQ(scan.t_ns, rec.scan_times[scans]);
      EXPECT_GE(scan.t_ns, last_t);
      last_t = scan.t_ns;
      const auto& want = rec.scans[scans].points;
      ASSERT_EQ(scan.points.size(), want.size());
      EXPECT_EQ(
          std::memcmp(scan.points.data(), want.data(), want.size() * sizeof(lidar::LidarPoint)), 0);
      ++scans;
      order += 'L';
    }
  }
  EXPECT_EQ(frames, 25);
  EXPECT_EQ(scans, 10);
  // Scans at 0, 100, ... ms; frames at 3, 43, 83, ... ms.
  EXPECT_EQ(order.substr(0, 12), "LcccLccLcccL");

  seq->Rewind();
  auto first = seq->Next();
  ASSERT_TRUE(first.has_value());
  EXPECT_TRUE(std::holds_alternative<lidar::LidarScan>(*first));
}

TEST(GenericSequence, TiesGoCameraFirstAndGreyImagesStayGrey) {
  testing::TempDir dir;
  const Recording rec = MakeRecording(0, CV_8UC1);  // frames at 0, 40, ..., scans at 0, 100, ...
  WriteRecording(dir / "seq", rec);
  const auto seq = OpenGenericSequence(dir / "seq");
  std::string order;
  while (auto event = seq->Next()) {
    if (auto* frame = std::get_if<CameraFrame>(&*event)) {
      EXPECT_EQ(frame->image.type(), CV_8UC1);
      EXPECT_EQ(cv::norm(frame->image, rec.images[frame->index], cv::NORM_INF), 0.0);
      order += 'c';
    } else {
      order += 'L';
    }
  }
  // Ties at 0 and 200 ms: camera first.
  EXPECT_EQ(order.substr(0, 10), "cLccLcccLc");
  EXPECT_EQ(seq->ReadFrame(5).t_ns, rec.frame_times[5]);
  EXPECT_EQ(seq->ReadScan(9).points.size(), 109u);
  EXPECT_THROW(seq->ReadFrame(25), std::out_of_range);
}

TEST(GenericSequence, CameraOnlySequence) {
  testing::TempDir dir;
  WriteRecording(dir / "cam", MakeRecording(0, CV_8UC1), /*with_lidar=*/false);
  EXPECT_FALSE(fs::exists(dir / "cam" / "lidar"));
  const auto seq = OpenSequence(dir / "cam");
  EXPECT_EQ(seq->info().num_scans(), 0);
  EXPECT_FALSE(seq->info().settings.lidar.has_value());
  int n = 0;
  while (seq->Next()) ++n;
  EXPECT_EQ(n, 25);
}

TEST(GenericSequence, AbandonedWriterLeavesNothing) {
  testing::TempDir dir;
  {
    SequenceWriter writer(dir / "seq", SmallSettings(true));
    std::mt19937 rng(1);
    writer.AddFrame(0, RandomImage(CV_8UC3, rng));
    EXPECT_THROW(writer.AddFrame(0, RandomImage(CV_8UC3, rng)), std::invalid_argument);
    EXPECT_THROW(writer.AddFrame(1, cv::Mat(10, 10, CV_8UC3)), std::invalid_argument);
  }
  EXPECT_TRUE(fs::is_empty(dir.path()));
  WriteRecording(dir / "seq", MakeRecording(0, CV_8UC1));
  EXPECT_THROW({ SequenceWriter w(dir / "seq", SmallSettings(true)); }, core::InputError);
  SequenceWriter again(dir / "seq", SmallSettings(false), {"", /*overwrite=*/true});
  again.Finish();
  EXPECT_EQ(OpenSequence(dir / "seq")->info().num_frames(), 0);
}

TEST(GenericSequence, MissingFolderIsNamed) {
  testing::TempDir dir;
  EXPECT_THAT(ErrorText([&] { OpenSequence(dir / "nowhere"); }), HasSubstr("nowhere"));
  EXPECT_THAT(ErrorText([&] { OpenGenericSequence(dir / "nowhere"); }),
              HasSubstr((dir / "nowhere").string() + ": sequence folder not found"));
  fs::create_directories(dir / "empty");
  EXPECT_THAT(ErrorText([&] { OpenSequence(dir / "empty"); }),
              HasSubstr("not a known sequence folder"));

  WriteRecording(dir / "seq", MakeRecording(0, CV_8UC1));
  fs::remove_all(dir / "seq" / "lidar");
  EXPECT_THAT(ErrorText([&] { OpenSequence(dir / "seq"); }),
              HasSubstr((dir / "seq" / "lidar").string() + ": LiDAR folder"));
}

TEST(GenericSequence, TruncatedScanIsNamedWithItsSize) {
  testing::TempDir dir;
  WriteRecording(dir / "seq", MakeRecording(0, CV_8UC1));
  const fs::path bin = dir / "seq" / "lidar" / "scans" / "000003.bin";
  fs::resize_file(bin, 17);
  const std::string error = ErrorText([&] { OpenSequence(dir / "seq"); });
  EXPECT_THAT(error, HasSubstr(bin.string()));
  EXPECT_THAT(error, HasSubstr("17 bytes"));
  EXPECT_THAT(error, HasSubstr("20-byte"));
  EXPECT_THAT(ErrorText([&] { ReadLidarBin(bin, kKittiFloatsPerPoint); }), HasSubstr("16-byte"));
}

TEST(GenericSequence, WrongImageSizeIsNamedWithBothSizes) {
  testing::TempDir dir;
  WriteRecording(dir / "seq", MakeRecording(0, CV_8UC1));
  const fs::path png = dir / "seq" / "camera0" / "images" / "000002.png";
  cv::imwrite(png.string(), cv::Mat(30, 40, CV_8UC1, cv::Scalar(7)));
  const auto seq = OpenSequence(dir / "seq");
  EXPECT_NO_THROW(seq->ReadFrame(1));
  const std::string error = ErrorText([&] { seq->ReadFrame(2); });
  EXPECT_THAT(error, HasSubstr(png.string()));
  EXPECT_THAT(error, HasSubstr("40x30"));
  EXPECT_THAT(error, HasSubstr("expected 64x48"));
  EXPECT_THAT(error, HasSubstr("sequence.yaml"));
}

// A 20000x20000 image is refused from its header, before 400 MB of pixels are decoded (issue
// 21): the file below is only the header, so decoding it would fail with another message.
TEST(GenericSequence, HugeImageIsRefusedFromItsHeader) {
  testing::TempDir dir;
  WriteRecording(dir / "seq", MakeRecording(0, CV_8UC1));
  const fs::path png = dir / "seq" / "camera0" / "images" / "000002.png";
  const unsigned char header[33] = {0x89, 'P',  'N', 'G', '\r', '\n', 0x1a, '\n', 0,    0, 0,
                                    13,   'I',  'H', 'D', 'R',  0,    0,    0x4e, 0x20, 0, 0,
                                    0x4e, 0x20, 8,   0,   0,    0,    0,    0,    0,    0, 0};
  std::ofstream(png, std::ios::binary).write(reinterpret_cast<const char*>(header), 33);
  EXPECT_EQ(internal::ReadImageSize(png), cv::Size(20000, 20000));
  const auto seq = OpenSequence(dir / "seq");
  EXPECT_THAT(ErrorText([&] { seq->ReadFrame(2); }), HasSubstr("image is 20000x20000"));
  // Real files: the size from the header is the decoded size, PNG and JPEG.
  const cv::Mat image(30, 40, CV_8UC3, cv::Scalar(1, 2, 3));
  cv::imwrite((dir / "a.png").string(), image);
  cv::imwrite((dir / "a.jpg").string(), image);
  EXPECT_EQ(internal::ReadImageSize(dir / "a.png"), cv::Size(40, 30));
  EXPECT_EQ(internal::ReadImageSize(dir / "a.jpg"), cv::Size(40, 30));
  std::ofstream(dir / "a.txt") << "not an image";
  EXPECT_EQ(internal::ReadImageSize(dir / "a.txt"), std::nullopt);
}

TEST(GenericSequence, NanPoseIsNamedWithFileAndLine) {
  testing::TempDir dir;
  WriteRecording(dir / "seq", MakeRecording(0, CV_8UC1));
  const fs::path gt = dir / "seq" / "groundtruth" / "poses_tum.txt";
  std::ofstream(gt) << "# t tx ty tz qx qy qz qw\n"
                    << "1.0 0 0 0 0 0 0 1\n"
                    << "1.1 0 nan 0 0 0 0 1\n";
  const std::string error = ErrorText([&] { OpenSequence(dir / "seq"); });
  EXPECT_THAT(error, HasSubstr(gt.string() + ":3"));
}

TEST(GenericSequence, BadTimestampListsAreNamedWithLine) {
  testing::TempDir dir;
  WriteRecording(dir / "seq", MakeRecording(0, CV_8UC1));
  const fs::path stamps = dir / "seq" / "camera0" / "timestamps.txt";
  std::ofstream(stamps) << "# t_ns filename\n100 000000.png\n100 000001.png\n";
  EXPECT_THAT(ErrorText([&] { OpenSequence(dir / "seq"); }),
              HasSubstr(stamps.string() + ":3: time 100"));
  std::ofstream(stamps) << "0.5 000000.png\n";
  EXPECT_THAT(ErrorText([&] { OpenSequence(dir / "seq"); }),
              HasSubstr(stamps.string() + ":1: expected 't_ns filename'"));
  std::ofstream(stamps) << "5 missing.png\n";
  EXPECT_THAT(ErrorText([&] { OpenSequence(dir / "seq"); }), HasSubstr("missing.png not found"));
  std::ofstream(stamps) << "5 ../../etc/passwd\n";
  EXPECT_THAT(ErrorText([&] { OpenSequence(dir / "seq"); }), HasSubstr("stay inside"));
}

TEST(LidarBin, KittiRecordsHaveZeroTimeOffset) {
  testing::TempDir dir;
  const float raw[8] = {1.5f, -2.f, 3.25f, 0.5f, 4.f, 5.f, 6.f, 0.25f};
  std::ofstream(dir / "k.bin", std::ios::binary)
      .write(reinterpret_cast<const char*>(raw), sizeof(raw));
  const auto points = ReadLidarBin(dir / "k.bin", kKittiFloatsPerPoint);
  ASSERT_EQ(points.size(), 2u);
  EXPECT_EQ(points[1].x, 4.f);
  EXPECT_EQ(points[1].intensity, 0.25f);
  EXPECT_EQ(points[1].time_offset, 0.f);
  // As 5-float records the same 32 bytes are not a whole number of points.
  EXPECT_THAT(ErrorText([&] { ReadLidarBin(dir / "k.bin", kGenericFloatsPerPoint); }),
              HasSubstr("32 bytes"));
  const float bad[4] = {1.f, std::nanf(""), 0.f, 0.f};
  std::ofstream(dir / "nan.bin", std::ios::binary)
      .write(reinterpret_cast<const char*>(bad), sizeof(bad));
  EXPECT_THAT(ErrorText([&] { ReadLidarBin(dir / "nan.bin", kKittiFloatsPerPoint); }),
              HasSubstr("point 0"));
  // A time offset no sweep has (issue 21: 1e10 s overflowed the nanosecond arithmetic).
  const float late[10] = {1.f, 2.f, 3.f, 0.f, 0.05f, 1.f, 2.f, 3.f, 0.f, 1e10f};
  std::ofstream(dir / "late.bin", std::ios::binary)
      .write(reinterpret_cast<const char*>(late), sizeof(late));
  EXPECT_THAT(ErrorText([&] { ReadLidarBin(dir / "late.bin", kGenericFloatsPerPoint); }),
              HasSubstr("point 1 has a time offset of"));
}

}  // namespace
}  // namespace dspslam::io
