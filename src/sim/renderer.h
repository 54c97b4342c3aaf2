#pragma once
// Camera images by ray casting (Embree) for any camera model: every pixel's ray is the model's
// unit bearing (CameraModel::Unproject), so pinhole and Kannala-Brandt fisheye images (also
// beyond 180°) come out of the same code. Shading: procedural albedo (textures.h) × (ambient
// sky light + sun with cast shadows), distance fog, then optional pixel noise and blur. Every
// pixel also gets the id of the object it sees (16-bit instance mask, 0 = no object) and,
// optionally, its depth.
//
// Rendering runs on several threads over row blocks; the output does not depend on the
// thread count (pixel noise is a hash of the seed, frame and pixel).
#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "camera/camera_model.h"
#include "geometry/se3.h"
#include "sim/objects.h"
#include "sim/scene.h"
#include "sim/world.h"

namespace dspslam::sim {

struct RenderOptions {
  bool color = true;             ///< BGR images; false: 8-bit grey
  double noise_sigma = 1.5;      ///< Gaussian pixel noise, grey levels of 255 (0: off)
  double blur_sigma = 0.0;       ///< Gaussian blur after rendering, pixels (0: off)
  bool shadows = true;           ///< cast sun shadows
  double ambient = 0.55;         ///< sky light
  double sun = 0.65;             ///< direct sunlight
  double fog_distance = 350.0;   ///< distance at which fog covers 63 % of the colour, m (0: off)
  double exposure = 1.0;         ///< colour scale before clamping
  double max_distance = 3000.0;  ///< rays end here (sky beyond), m
  double field_of_view_deg =
      0;  ///< full field of view of the lens; pixels beyond are black (0: the model's)
  double full_well = 0;   ///< electrons at white: shot noise σ = 255 √(v / full_well) (0: off)
  double vignetting = 0;  ///< brightness lost in the image corners, falling off as r² (0: none)
  double rolling_shutter_s = 0;   ///< readout time from the first to the last row, s (0: global)
  double auto_exposure_step = 0;  ///< relative gain change of one auto-exposure step (0: off)
  double auto_exposure_period_s = 2;  ///< mean time between auto-exposure steps, s
  double exposure_time_s = 0;         ///< shutter open time: motion blur over it (0: instantaneous)
};

/// How one frame is exposed. A global shutter has one camera pose; a rolling shutter reads the
/// rows one after the other, so row y sees the camera at the pose interpolated between the first
/// and the last row's, and the objects at the same fraction of the scene's motion interval
/// (RayScene::SetPoses(first-row poses, last-row poses)). `gain` is the auto-exposure's.
struct Exposure {
  geometry::SE3 T_world_cam_first_row;
  geometry::SE3 T_world_cam_last_row;
  bool rolling = false;  ///< false: every row at the first row's pose, objects at time 0
  float gain = 1.f;
  /// Motion blur (with RenderOptions::exposure_time_s): the camera's motion from the middle of
  /// the exposure to the shutter opening and closing (T_mid_open = T_world_cam(mid)⁻¹
  /// T_world_cam(open), the same for every row), and the objects' poses then.
  geometry::SE3 T_mid_open, T_mid_close;
  std::vector<geometry::SE3> T_world_obj_open, T_world_obj_close;
};

/// A hit turned into what shading needs.
struct SurfacePoint {
  Eigen::Vector3f p = Eigen::Vector3f::Zero();   ///< world position
  Eigen::Vector3f n = Eigen::Vector3f::UnitZ();  ///< world unit normal, facing the ray origin
  Rgb albedo = Rgb::Zero();
  int object = -1;  ///< object index, -1: static world
};

/// Position, normal and albedo of a hit. T_world_obj: the poses of all objects at the ray's
/// time; footprint_per_m: pixel size per metre of distance (radians), 0 for no filtering.
SurfacePoint EvaluateHit(const World& world, const std::vector<SimObject>& objects,
                         const std::vector<geometry::SE3>& T_world_obj, const RayHit& hit,
                         const Eigen::Vector3f& org, const Eigen::Vector3f& dir,
                         float footprint_per_m);

struct RenderedFrame {
  cv::Mat image;  ///< CV_8UC3 (BGR) or CV_8UC1
  cv::Mat mask;   ///< CV_16UC1, object id per pixel, 0 = none
  cv::Mat depth;  ///< CV_32FC1 distance along the optical axis (z), 0 for sky; empty unless asked
};

class Renderer {
 public:
  Renderer(std::shared_ptr<const camera::CameraModel> camera, const RenderOptions& options,
           const World& world, const std::vector<SimObject>& objects, const RayScene& scene);

  /// Renders with the scene's objects already set to `T_world_obj` (RayScene::SetPoses).
  /// noise_key distinguishes frames for the pixel noise.
  RenderedFrame Render(const geometry::SE3& T_world_cam,
                       const std::vector<geometry::SE3>& T_world_obj, uint64_t noise_key,
                       int threads, bool want_depth = false) const;
  /// Same into `out`, reusing its buffers when they have the right size.
  void Render(const geometry::SE3& T_world_cam, const std::vector<geometry::SE3>& T_world_obj,
              uint64_t noise_key, int threads, bool want_depth, RenderedFrame* out) const;
  /// Same with a rolling shutter and an exposure gain (T_world_obj: the objects' texture frames).
  void Render(const Exposure& exposure, const std::vector<geometry::SE3>& T_world_obj,
              uint64_t noise_key, int threads, bool want_depth, RenderedFrame* out) const;

  const camera::CameraModel& camera() const { return *camera_; }

 private:
  // Camera rotation and centre of each row (one entry for a global shutter).
  struct RowPose {
    Eigen::Matrix3f R;
    Eigen::Vector3f c;
  };
  void RenderRows(int y0, int y1, const std::vector<RowPose>& rows, bool rolling, float gain,
                  const std::vector<geometry::SE3>& T_world_obj, uint64_t noise_key, bool add_noise,
                  RenderedFrame* out) const;
  /// Smears each pixel along the path its scene point takes across the image while the shutter
  /// is open (from the depth and the mask: static world, objects with their own motion, the
  /// sky at infinity), rows y0..y1 of `in` into `out`.
  void BlurRows(int y0, int y1, const std::vector<RowPose>& rows, bool rolling,
                const Exposure& exposure, const std::vector<geometry::SE3>& T_world_obj,
                const RenderedFrame& in, cv::Mat* out) const;
  /// Read and shot noise on a rendered 8-bit image (after the motion blur), rows y0..y1.
  void NoiseRows(int y0, int y1, uint64_t noise_key, cv::Mat* image) const;

  std::shared_ptr<const camera::CameraModel> camera_;
  RenderOptions options_;
  const World& world_;
  const std::vector<SimObject>& objects_;
  const RayScene& scene_;
  std::vector<Eigen::Vector3f> bearings_;  ///< per pixel, camera frame; zero when invalid
  std::vector<float> pixel_angle_;         ///< angular size of each pixel, radians
  std::vector<float> edge_fade_;  ///< 1, falling to 0 over the last 2° of the lens circle, times
                                  ///< the vignetting
};

/// Checks render options; throws std::invalid_argument("render.<name> = ...: expected ...").
void CheckRenderOptions(const RenderOptions& options);

}  // namespace dspslam::sim
