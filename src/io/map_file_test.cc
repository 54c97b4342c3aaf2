#include "io/map_file.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include <fstream>
#include <random>
#include <string>

#include "core/error.h"
#include "core/files.h"
#include "testing/test_support.h"

namespace dspslam::io {
namespace {

using geometry::SE3;
using geometry::Vec3;

// A keyframe of n keypoints with random (full-precision) values, so a lost bit shows.
map::Keyframe RandomKeyframe(std::mt19937& rng, int n, int segment) {
  std::uniform_real_distribution<double> u(-50, 50);
  map::Keyframe kf;
  kf.frame_index = static_cast<int>(rng() % 1000);
  kf.t_ns = static_cast<int64_t>(rng()) * 1000;
  kf.segment = segment;
  kf.T_world_cam = SE3::Exp(
      (geometry::Vec6() << u(rng), u(rng), u(rng), 0.01 * u(rng), 0.01 * u(rng), 0.01 * u(rng))
          .finished());
  kf.features.descriptors = cv::Mat(n, 32, CV_8U);
  for (int i = 0; i < n; ++i) {
    features::Keypoint k;
    k.uv = {u(rng) + 100, u(rng) + 100};
    k.angle_deg = static_cast<float>(u(rng) + 50);
    k.response = static_cast<float>(u(rng) + 60);
    k.octave = i % 8;
    kf.features.keypoints.push_back(k);
    for (int b = 0; b < 32; ++b) kf.features.descriptors.at<uint8_t>(i, b) = uint8_t(rng());
    kf.depth.push_back(i % 3 ? 0.0 : u(rng) + 60);
    kf.depth_sigma.push_back(0.01 * (u(rng) + 60));
    kf.bearing.push_back(Vec3(u(rng), u(rng), u(rng)).normalized());
    kf.movable.push_back(i % 5 == 0);
  }
  kf.points.assign(n, map::kNoId);
  return kf;
}

map::MapObject RandomObject(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-10, 10);
  map::MapObject o;
  o.cls = rng() % 2 ? "car" : "pedestrian";
  o.T_world_obj =
      SE3::Exp((geometry::Vec6() << u(rng), u(rng), u(rng), 0, 0, 0.1 * u(rng)).finished());
  o.scale = 2 + 0.1 * u(rng);
  o.dimensions = Vec3(4 + 0.1 * u(rng), 1.8, 1.5);
  o.code = Eigen::VectorXf::Random(16);
  for (int i = 0; i < 3; ++i) {
    map::ObjectObservation ob;
    ob.keyframe = static_cast<map::KeyframeId>(i + 1);
    ob.frame_index = 10 * i;
    ob.num_points = 100 + i;
    ob.has_mask = i != 1;
    ob.has_pose = i == 2;
    ob.T_cam_obj = SE3(geometry::Mat3::Identity(), Vec3(u(rng), 0, 8));
    ob.pose_views = i;
    o.observations.push_back(ob);
  }
  o.reconstructed = true;
  o.version = 3;
  for (int i = 0; i < 30; ++i) o.mesh_vertices.push_back(Eigen::Vector3f::Random());
  for (int i = 0; i < 20; ++i) o.mesh_faces.emplace_back(i, i + 1, i + 2);
  return o;
}

// A map built through its own API: two segments, triangulated and LiDAR points, an erased
// keyframe (its pose kept through the parent) and objects with meshes.
void FillRandomMap(uint32_t seed, map::Map& m) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-30, 30);
  std::vector<map::KeyframeId> kfs;
  for (int k = 0; k < 6; ++k) {
    map::Keyframe kf = RandomKeyframe(rng, 40 + k, k < 4 ? 0 : 1);
    if (!kfs.empty()) {  // re-observe some points of the previous keyframe
      const std::vector<map::PointId> prev = m.KeyframePoints(kfs.back());
      for (int i = 0; i < 10; ++i) kf.points[i + 1] = prev[i];
    }
    std::vector<map::NewPoint> fresh;
    for (int i = 20; i < 40; ++i) fresh.push_back({i, Vec3(u(rng), u(rng), u(rng))});
    kfs.push_back(m.InsertKeyframe(std::move(kf), fresh));
  }
  m.AddPoint(Vec3(1, 2, 3), {{kfs[1], 0}, {kfs[2], 0}});
  m.EraseKeyframe(kfs[2], kfs[1]);
  m.IncreaseVisible(m.KeyframePoints(kfs[3]));
  for (int i = 0; i < 3; ++i) m.AddObject(RandomObject(rng));
  m.EraseObject(2);
}

map::MapContents RandomContents(uint32_t seed) {
  map::Map m;
  FillRandomMap(seed, m);
  return m.Contents();
}

std::string FileBytes(const std::filesystem::path& path) { return core::ReadFileToString(path); }

std::string ReadError(const std::filesystem::path& path) {
  try {
    ReadMapFile(path);
  } catch (const core::InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

TEST(MapFile, RoundTripIsBitForBit) {
  testing::TempDir dir;
  map::Map original;
  FillRandomMap(1, original);
  const map::MapContents before = original.Contents();
  WriteMapFile(dir / "a.dspmap", before);
  const map::Map loaded(ReadMapFile(dir / "a.dspmap"));
  WriteMapFile(dir / "b.dspmap", loaded.Contents());
  EXPECT_EQ(FileBytes(dir / "a.dspmap"), FileBytes(dir / "b.dspmap"));

  // And the loaded map is the same map: entities, poses to the bit, derived covisibility.
  const map::MapContents after = loaded.Contents();
  ASSERT_EQ(after.keyframes.size(), before.keyframes.size());
  ASSERT_EQ(after.points.size(), before.points.size());
  EXPECT_EQ(after.erased.size(), 1u);
  EXPECT_EQ(after.objects.size(), 2u);
  for (const auto& [id, kf] : before.keyframes) {
    const map::Keyframe& k = after.keyframes.at(id);
    EXPECT_EQ(k.T_world_cam.Matrix(), kf.T_world_cam.Matrix());
    EXPECT_EQ(k.points, kf.points);
    EXPECT_EQ(k.depth, kf.depth);
    EXPECT_EQ(cv::norm(k.features.descriptors, kf.features.descriptors, cv::NORM_HAMMING), 0);
    EXPECT_EQ(original.Covisible(id, 10), loaded.Covisible(id, 10));
  }
  for (const auto& [id, p] : before.points) {
    EXPECT_EQ(after.points.at(id).p_world, p.p_world);
    EXPECT_EQ(after.points.at(id).observations, p.observations);
    EXPECT_EQ(after.points.at(id).visible, p.visible);
  }
  const map::MapObject& o = after.objects.at(3);
  EXPECT_EQ(o.code, before.objects.at(3).code);
  EXPECT_EQ(o.mesh_vertices, before.objects.at(3).mesh_vertices);
  EXPECT_EQ(o.observations.size(), 3u);
  // The erased keyframe's pose still resolves, and ids number on where the saved map stopped.
  EXPECT_EQ(loaded.ResolvePose(3)->Matrix(), original.ResolvePose(3)->Matrix());
  EXPECT_EQ(after.next_keyframe, before.next_keyframe);
  EXPECT_EQ(after.next_object, 4u);
}

TEST(MapFile, DamagedFilesAreRefusedWithTheReason) {
  testing::TempDir dir;
  WriteMapFile(dir / "good.dspmap", RandomContents(2));
  const std::string good = FileBytes(dir / "good.dspmap");
  auto write = [&](const std::string& name, const std::string& bytes) {
    std::ofstream(dir / name, std::ios::binary) << bytes;
    return dir / name;
  };
  EXPECT_NE(ReadError(dir / "missing.dspmap").find("missing.dspmap"), std::string::npos);
  EXPECT_NE(ReadError(write("text.dspmap", "hello")).find("not a DSP-SLAM++ map file"),
            std::string::npos);
  std::string version = good;
  version[8] = 7;
  EXPECT_NE(ReadError(write("v7.dspmap", version)).find("version 7; this build reads version 1"),
            std::string::npos);
  EXPECT_NE(ReadError(write("cut.dspmap", good.substr(0, good.size() - 10))).find("truncated"),
            std::string::npos);
  std::string flipped = good;
  flipped[good.size() / 2] ^= 0x10;
  EXPECT_NE(ReadError(write("flip.dspmap", flipped)).find("corrupt"), std::string::npos);
}

TEST(MapFile, InconsistentContentsAreRefused) {
  testing::TempDir dir;
  map::MapContents c = RandomContents(3);
  c.keyframes.begin()->second.points[25] = 999999;  // a point that does not exist
  WriteMapFile(dir / "bad.dspmap", c);
  const std::string error = ReadError(dir / "bad.dspmap");
  EXPECT_NE(error.find("bad.dspmap"), std::string::npos) << error;
  EXPECT_NE(error.find("refers to missing point 999999"), std::string::npos) << error;
  EXPECT_THROW(map::Map{c}, std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::io
