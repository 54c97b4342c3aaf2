// Draws the objects of a `dspslam run --objects` output into one camera frame of its sequence
// (meshes projected through the camera model, shaded by class, with their ids), for the docs:
//   render_objects --sequence DIR --run OUT --frame N --out FILE.png
// The frame's pose comes from OUT/trajectory.tum (the frame must have been tracked).
#include <cstdio>
#include <fstream>
#include <map>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "camera/camera_model.h"
#include "core/files.h"
#include "io/sequence.h"
#include "io/trajectory_io.h"
#include "shape/mesh.h"

using namespace dspslam;

int main(int argc, char** argv) {
  std::map<std::string, std::string> a;
  for (int i = 1; i + 1 < argc; i += 2) a[argv[i]] = argv[i + 1];
  if (!a.count("--sequence") || !a.count("--run") || !a.count("--out")) {
    std::fprintf(stderr, "usage: render_objects --sequence DIR --run OUT --frame N --out FILE\n");
    return 2;
  }
  const int frame = a.count("--frame") ? std::stoi(a["--frame"]) : 0;
  std::unique_ptr<io::Sequence> seq = io::OpenSequence(a["--sequence"]);
  const std::filesystem::path run = a["--run"];
  const auto camera = camera::MakeCamera(seq->info().settings.camera);
  cv::Mat image = seq->ReadFrame(frame).image.clone();
  if (image.channels() == 1) cv::cvtColor(image, image, cv::COLOR_GRAY2BGR);
  const int64_t t = seq->info().frame_times_ns.at(frame);
  std::optional<geometry::SE3> T_world_cam;
  for (const io::StampedPose& p : io::ReadTrajectoryTum(run / "trajectory.tum")) {
    if (std::llabs(p.t_ns - t) < 1'000'000) T_world_cam = p.T_world_body;
  }
  if (!T_world_cam) {
    std::fprintf(stderr, "frame %d is not in %s/trajectory.tum\n", frame, run.c_str());
    return 2;
  }
  const geometry::SE3 T_cam_world = T_world_cam->Inverse();
  const std::map<std::string, cv::Scalar> colour = {{"car", {60, 180, 255}},
                                                    {"bus", {80, 80, 255}},
                                                    {"motorcycle", {255, 160, 60}},
                                                    {"pedestrian", {120, 255, 120}}};
  cv::Mat overlay = image.clone();
  const nlohmann::json doc = nlohmann::json::parse(core::ReadFileToString(run / "objects.json"));
  int drawn = 0;
  for (const nlohmann::json& o : doc["objects"]) {
    if (!o.contains("mesh")) continue;
    geometry::Mat4 M;
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) M(r, c) = o["T_world_obj"][r][c].get<double>();
    }
    const geometry::SE3 T_cam_obj = T_cam_world * geometry::SE3::FromMatrix(M);
    if (T_cam_obj.translation().z() < 1.0 || T_cam_obj.translation().norm() > 40) continue;
    const shape::Mesh mesh = shape::ReadPly(run / o["mesh"].get<std::string>());
    std::vector<std::optional<cv::Point>> px(mesh.vertices.size());
    for (size_t i = 0; i < mesh.vertices.size(); ++i) {
      const geometry::Vec3 p = T_cam_obj * mesh.vertices[i].cast<double>();
      if (auto uv = camera->Project(p)) px[i] = cv::Point(int(uv->x()), int(uv->y()));
    }
    const auto it = colour.find(o["class"].get<std::string>());
    const cv::Scalar col = it == colour.end() ? cv::Scalar(200, 200, 200) : it->second;
    for (const Eigen::Vector3i& f : mesh.triangles) {
      if (!px[f[0]] || !px[f[1]] || !px[f[2]]) continue;
      const cv::Point tri[3] = {*px[f[0]], *px[f[1]], *px[f[2]]};
      cv::fillConvexPoly(overlay, tri, 3, col, cv::LINE_AA);
    }
    const auto uv = camera->Project(T_cam_obj.translation());
    if (uv) {
      cv::putText(image, o["class"].get<std::string>() + " " + std::to_string(o["id"].get<int>()),
                  cv::Point(int(uv->x()) - 20, int(uv->y()) - 30), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                  cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
    }
    ++drawn;
  }
  cv::addWeighted(overlay, 0.55, image, 0.45, 0, image);
  cv::imwrite(a["--out"], image);
  std::printf("drew %d objects into frame %d: %s\n", drawn, frame, a["--out"].c_str());
  return 0;
}
