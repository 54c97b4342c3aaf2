#include "sim/renderer.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <functional>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "sim/random.h"

namespace dspslam::sim {
namespace {

/// Read noise plus shot noise (grey levels) of a pixel of brightness v in [0, 1]: the shot
/// noise's variance grows with the signal (photon counting); hashed per seed, frame and pixel.
float PixelNoise(float sigma, float shot, float v, uint64_t key, int x, int y) {
  return (shot > 0.f ? std::sqrt(sigma * sigma + shot * v) : sigma) *
         HashNormalFast(Mix64(key ^ (static_cast<uint64_t>(y) << 32 | static_cast<uint64_t>(x))));
}

/// Shot noise variance per unit brightness, grey levels² (0: none).
float ShotNoiseScale(const RenderOptions& o) {
  return o.full_well > 0 ? static_cast<float>(255.0 * 255.0 / o.full_well) : 0.f;
}

using Eigen::Vector3f;

constexpr int kTile = 4;  // 4×4 pixels = one 16-ray packet

inline float Clamp01(float x) { return x < 0.f ? 0.f : (x > 1.f ? 1.f : x); }

}  // namespace

SurfacePoint EvaluateHit(const World& world, const std::vector<SimObject>& objects,
                         const std::vector<geometry::SE3>& T_world_obj, const RayHit& hit,
                         const Vector3f& org, const Vector3f& dir, float footprint_per_m) {
  SurfacePoint sp;
  sp.p = org + hit.t * dir;
  sp.object = hit.object;
  const float w0 = 1.f - hit.u - hit.v;
  if (hit.object < 0) {
    const TriangleShading& ts = world.mesh().shading[hit.prim];
    Vector3f n = w0 * ts.n0 + hit.u * ts.n1 + hit.v * ts.n2;
    n.normalize();
    if (n.dot(dir) > 0.f) n = -n;
    sp.n = n;
    const float cosi = std::max(std::abs(n.dot(dir)), 0.05f);
    const float fp = std::max(hit.t * footprint_per_m / std::sqrt(cosi), 1e-4f);
    sp.albedo = world.Albedo(ts.surface, sp.p, fp);
    return sp;
  }
  const SimObject& o = objects[hit.object];
  const TriangleShading& ts = o.shading[hit.prim];
  Vector3f n_obj = w0 * ts.n0 + hit.u * ts.n1 + hit.v * ts.n2;
  n_obj.normalize();
  const geometry::SE3& T = T_world_obj[hit.object];
  const Eigen::Matrix3f R = T.rotation().cast<float>();
  const Vector3f p_obj = R.transpose() * (sp.p - T.translation().cast<float>());
  Vector3f n = R * n_obj;
  if (n.dot(dir) > 0.f) {
    n = -n;
    n_obj = -n_obj;
  }
  sp.n = n;
  const float cosi = std::max(std::abs(n.dot(dir)), 0.05f);
  const float fp = std::max(hit.t * footprint_per_m / std::sqrt(cosi), 1e-4f);
  sp.albedo = ObjectAlbedo(o.appearance, p_obj, n_obj, fp);
  return sp;
}

Renderer::Renderer(std::shared_ptr<const camera::CameraModel> camera, const RenderOptions& options,
                   const World& world, const std::vector<SimObject>& objects, const RayScene& scene)
    : camera_(std::move(camera)),
      options_(options),
      world_(world),
      objects_(objects),
      scene_(scene) {
  CheckRenderOptions(options_);
  const int w = camera_->width(), h = camera_->height();
  bearings_.assign(static_cast<size_t>(w) * h, Vector3f::Zero());
  pixel_angle_.assign(static_cast<size_t>(w) * h, 0.f);
  edge_fade_.assign(static_cast<size_t>(w) * h, 1.f);
  double max_angle = camera_->max_angle_rad();
  const bool lens_circle = options_.field_of_view_deg > 0;
  if (lens_circle)
    max_angle =
        std::min(max_angle, 0.5 * options_.field_of_view_deg * 3.14159265358979323846 / 180.0);
  const double fade = 2.0 * 3.14159265358979323846 / 180.0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const auto b = camera_->Unproject(geometry::Vec2(x, y));
      if (!b) continue;
      const double angle_from_axis = std::acos(std::clamp(b->z() / b->norm(), -1.0, 1.0));
      if (angle_from_axis > max_angle) continue;
      if (lens_circle) {
        edge_fade_[static_cast<size_t>(y) * w + x] =
            static_cast<float>(std::clamp((max_angle - angle_from_axis) / fade, 0.0, 1.0));
      }
      if (options_.vignetting > 0) {
        // r² falloff from the principal point to the farthest image corner.
        const double cx = camera_->options().cx, cy = camera_->options().cy;
        const double rx = std::max(cx, w - 1 - cx), ry = std::max(cy, h - 1 - cy);
        const double r2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / (rx * rx + ry * ry);
        edge_fade_[static_cast<size_t>(y) * w + x] *=
            static_cast<float>(1.0 - options_.vignetting * std::min(1.0, r2));
      }
      const auto bx = camera_->Unproject(geometry::Vec2(x + 0.5, y));
      const auto by = camera_->Unproject(geometry::Vec2(x, y + 0.5));
      double angle = 0.0;
      if (bx && by) {
        const double ax = std::acos(std::clamp(b->normalized().dot(bx->normalized()), -1.0, 1.0));
        const double ay = std::acos(std::clamp(b->normalized().dot(by->normalized()), -1.0, 1.0));
        angle = 2.0 * std::sqrt(ax * ay);
      }
      const size_t i = static_cast<size_t>(y) * w + x;
      bearings_[i] = b->normalized().cast<float>();
      pixel_angle_[i] = static_cast<float>(angle > 0 ? angle : 1.0 / camera_->options().fx);
    }
  }
}

RenderedFrame Renderer::Render(const geometry::SE3& T_world_cam,
                               const std::vector<geometry::SE3>& T_world_obj, uint64_t noise_key,
                               int threads, bool want_depth) const {
  RenderedFrame out;
  Render(T_world_cam, T_world_obj, noise_key, threads, want_depth, &out);
  return out;
}

void Renderer::Render(const geometry::SE3& T_world_cam,
                      const std::vector<geometry::SE3>& T_world_obj, uint64_t noise_key,
                      int threads, bool want_depth, RenderedFrame* frame) const {
  Exposure exposure;
  exposure.T_world_cam_first_row = exposure.T_world_cam_last_row = T_world_cam;
  Render(exposure, T_world_obj, noise_key, threads, want_depth, frame);
}

void Renderer::Render(const Exposure& exposure, const std::vector<geometry::SE3>& T_world_obj,
                      uint64_t noise_key, int threads, bool want_depth,
                      RenderedFrame* frame) const {
  const int w = camera_->width(), h = camera_->height();
  std::vector<RowPose> rows(exposure.rolling ? static_cast<size_t>(h) : 1);
  const geometry::Vec6 xi =
      (exposure.T_world_cam_first_row.Inverse() * exposure.T_world_cam_last_row).Log();
  for (size_t y = 0; y < rows.size(); ++y) {
    const double a = rows.size() > 1 ? static_cast<double>(y) / (rows.size() - 1) : 0.0;
    const geometry::SE3 T = exposure.T_world_cam_first_row * geometry::SE3::Exp(a * xi);
    rows[y] = {T.rotation().cast<float>(), T.translation().cast<float>()};
  }
  RenderedFrame& out = *frame;
  out.image.create(h, w, options_.color ? CV_8UC3 : CV_8UC1);
  out.mask.create(h, w, CV_16UC1);
  // Motion blur smears the noise-free image (the sensor integrates light, then adds its noise).
  const bool blur = options_.exposure_time_s > 0;
  if (want_depth || blur)
    out.depth.create(h, w, CV_32FC1);
  else
    out.depth.release();
  const int strips = (h + kTile - 1) / kTile;
  const auto parallel = [&](const std::function<void(int, int)>& rows_job) {
    std::atomic<int> next{0};
    auto work = [&] {
      for (int s = next++; s < strips; s = next++)
        rows_job(s * kTile, std::min(h, (s + 1) * kTile));
    };
    std::vector<std::thread> pool;
    for (int i = 1; i < std::max(1, threads); ++i) pool.emplace_back(work);
    work();
    for (std::thread& t : pool) t.join();
  };
  parallel([&](int y0, int y1) {
    RenderRows(y0, y1, rows, exposure.rolling, exposure.gain, T_world_obj, noise_key, !blur, &out);
  });
  if (blur) {
    const RenderedFrame sharp{out.image.clone(), out.mask, out.depth};
    std::vector<geometry::SE3> T_obj_world;
    for (const geometry::SE3& T : T_world_obj) T_obj_world.push_back(T.Inverse());
    parallel([&](int y0, int y1) {
      BlurRows(y0, y1, rows, exposure.rolling, exposure, T_obj_world, sharp, &out.image);
      NoiseRows(y0, y1, noise_key, &out.image);
    });
    if (!want_depth) out.depth.release();
  }
  if (options_.blur_sigma > 0.0) {
    cv::GaussianBlur(out.image, out.image, cv::Size(0, 0), options_.blur_sigma, options_.blur_sigma,
                     cv::BORDER_REFLECT);
  }
}

void Renderer::RenderRows(int y0, int y1, const std::vector<RowPose>& rows, bool rolling,
                          float gain, const std::vector<geometry::SE3>& T_world_obj,
                          uint64_t noise_key, bool add_noise, RenderedFrame* out) const {
  const int w = camera_->width();
  const int h = camera_->height();
  auto row_pose = [&](int y) -> const RowPose& { return rows[rolling ? y : 0]; };
  const Vector3f sun = world_.sun_direction();
  const Rgb sun_color = Rgb(1.f, 0.96f, 0.88f) * static_cast<float>(options_.sun);
  const Rgb sky_color = Rgb(0.88f, 0.93f, 1.f) * static_cast<float>(options_.ambient);
  const Rgb fog_color = world_.Sky(Vector3f(1.f, 0.f, 0.02f).normalized());
  const float fog_k =
      options_.fog_distance > 0 ? static_cast<float>(1.0 / options_.fog_distance) : 0.f;
  const float exposure = static_cast<float>(options_.exposure) * gain;
  const float tfar = static_cast<float>(options_.max_distance);
  const bool color = options_.color;
  const float sigma = static_cast<float>(options_.noise_sigma);
  const float shot = ShotNoiseScale(options_);

  alignas(64) float ox[16], oy[16], oz[16], dx[16], dy[16], dz[16], tn[16];
  alignas(64) int valid[16], shadow_valid[16];
  RayHit hits[16];
  bool occluded[16];
  SurfacePoint sp[16];
  // A 4-row tile is read out in 1 % of a KITTI-size frame's readout: one object time for it.
  const float tile_time =
      rolling && h > 1 ? std::min(1.f, (y0 + 0.5f * (y1 - y0 - 1)) / static_cast<float>(h - 1))
                       : 0.f;
  for (int tx = 0; tx < w; tx += kTile) {
    for (int k = 0; k < 16; ++k) {
      const int x = tx + (k & 3), y = y0 + (k >> 2);
      valid[k] = 0;
      const RowPose& pose = row_pose(std::min(y, y1 - 1));
      ox[k] = pose.c.x();
      oy[k] = pose.c.y();
      oz[k] = pose.c.z();
      dx[k] = dy[k] = dz[k] = 0.f;
      if (x >= w || y >= y1) continue;
      const Vector3f& b = bearings_[static_cast<size_t>(y) * w + x];
      if (b.z() == 0.f && b.x() == 0.f && b.y() == 0.f) continue;
      const Vector3f d = pose.R * b;
      dx[k] = d.x();
      dy[k] = d.y();
      dz[k] = d.z();
      valid[k] = 1;
    }
    scene_.Intersect16(ox, oy, oz, dx, dy, dz, valid, 0.05f, tfar, tile_time, hits);
    for (int k = 0; k < 16; ++k) {
      shadow_valid[k] = 0;
      if (!valid[k] || hits[k].t < 0.f) continue;
      const int x = tx + (k & 3), y = y0 + (k >> 2);
      const Vector3f d(dx[k], dy[k], dz[k]);
      sp[k] = EvaluateHit(world_, objects_, T_world_obj, hits[k], row_pose(y).c, d,
                          pixel_angle_[static_cast<size_t>(y) * w + x]);
      if (options_.shadows && sp[k].n.dot(sun) > 0.f) {
        const Vector3f o = sp[k].p + sp[k].n * (0.01f + 2e-4f * hits[k].t);
        ox[k] = o.x();
        oy[k] = o.y();
        oz[k] = o.z();
        tn[k] = 0.f;
        shadow_valid[k] = 1;
      }
    }
    if (options_.shadows) {
      float sx[16], sy[16], sz[16];
      for (int k = 0; k < 16; ++k) {
        sx[k] = sun.x();
        sy[k] = sun.y();
        sz[k] = sun.z();
        if (!shadow_valid[k]) tn[k] = 0.f;
      }
      scene_.Occluded16(ox, oy, oz, sx, sy, sz, shadow_valid, tn, 2000.f, tile_time, occluded);
    }
    for (int k = 0; k < 16; ++k) {
      const int x = tx + (k & 3), y = y0 + (k >> 2);
      if (x >= w || y >= y1) continue;
      Rgb col = Rgb::Zero();
      uint16_t id = 0;
      float depth = 0.f;
      if (valid[k]) {
        const Vector3f d(dx[k], dy[k], dz[k]);
        if (hits[k].t < 0.f) {
          col = world_.Sky(d);
        } else {
          const SurfacePoint& s = sp[k];
          const float ndl = std::max(0.f, s.n.dot(sun));
          const bool lit = !options_.shadows || (shadow_valid[k] && !occluded[k]);
          const float sky = 0.6f + 0.4f * s.n.z();
          const Rgb light = sky_color * sky + sun_color * (lit ? ndl : 0.f);
          col = s.albedo.cwiseProduct(light);
          if (fog_k > 0.f) {
            const float f = 1.f - std::exp(-hits[k].t * fog_k);
            col = col * (1.f - f) + fog_color * f;
          }
          if (s.object >= 0) id = static_cast<uint16_t>(objects_[s.object].id);
          depth = hits[k].t * bearings_[static_cast<size_t>(y) * w + x].z();
        }
        col *= exposure * edge_fade_[static_cast<size_t>(y) * w + x];
      }
      float noise = 0.f;
      if (add_noise && (sigma > 0.f || shot > 0.f) && valid[k]) {
        const float v = Clamp01(0.299f * col.x() + 0.587f * col.y() + 0.114f * col.z());
        noise = PixelNoise(sigma, shot, v, noise_key, x, y);
      }
      auto to8 = [&](float v) {
        const float q = Clamp01(v) * 255.f + noise + 0.5f;
        return static_cast<uint8_t>(q < 0.f ? 0.f : (q > 255.f ? 255.f : q));
      };
      if (color) {
        auto* px = out->image.ptr<uint8_t>(y) + 3 * x;
        px[0] = to8(col.z());
        px[1] = to8(col.y());
        px[2] = to8(col.x());
      } else {
        out->image.ptr<uint8_t>(y)[x] = to8(0.299f * col.x() + 0.587f * col.y() + 0.114f * col.z());
      }
      out->mask.ptr<uint16_t>(y)[x] = id;
      if (!out->depth.empty()) out->depth.ptr<float>(y)[x] = depth;
    }
  }
}

void Renderer::BlurRows(int y0, int y1, const std::vector<RowPose>& rows, bool rolling,
                        const Exposure& exposure, const std::vector<geometry::SE3>& T_obj_world,
                        const RenderedFrame& in, cv::Mat* out) const {
  using geometry::SE3;
  using geometry::Vec3;
  const int w = camera_->width(), h = camera_->height();
  const int channels = in.image.channels();
  for (int y = y0; y < y1; ++y) {
    const RowPose& rp = rows[rolling ? y : 0];
    const SE3 T_world_row(rp.R.cast<double>(), rp.c.cast<double>());
    const SE3 T_open_world = (T_world_row * exposure.T_mid_open).Inverse();
    const SE3 T_close_world = (T_world_row * exposure.T_mid_close).Inverse();
    for (int x = 0; x < w; ++x) {
      const size_t i = static_cast<size_t>(y) * w + x;
      const Vector3f& bf = bearings_[i];
      if (bf.isZero()) continue;  // outside the lens: stays black
      const Vec3 b = bf.cast<double>();
      const float depth = in.depth.ptr<float>(y)[x];
      Vec3 x_open, x_close;
      if (depth == 0.f) {  // sky: only the rotation moves it
        const Vec3 d = T_world_row.rotation() * b * 1e4;
        x_open = T_open_world.rotation() * d;
        x_close = T_close_world.rotation() * d;
      } else if (std::abs(b.z()) > 1e-3) {
        const Vec3 p = T_world_row * (b * (depth / b.z()));
        Vec3 p_open = p, p_close = p;
        const uint16_t id = in.mask.ptr<uint16_t>(y)[x];
        if (id > 0) {  // ids are 1..N in object order
          const Vec3 p_obj = T_obj_world[id - 1] * p;
          p_open = exposure.T_world_obj_open[id - 1] * p_obj;
          p_close = exposure.T_world_obj_close[id - 1] * p_obj;
        }
        x_open = T_open_world * p_open;
        x_close = T_close_world * p_close;
      } else {
        continue;
      }
      const auto u_open = camera_->Project(x_open), u_close = camera_->Project(x_close);
      if (!u_open || !u_close) continue;
      const Eigen::Vector2d flow = *u_close - *u_open;
      const double len = flow.norm();
      if (len < 0.25) continue;
      const int n = std::min(16, static_cast<int>(std::ceil(1.5 * len)) + 1);
      float acc[3] = {0.f, 0.f, 0.f};
      for (int k = 0; k < n; ++k) {
        const Eigen::Vector2d q = Eigen::Vector2d(x, y) + (k / (n - 1.0) - 0.5) * flow;
        const double qx = std::clamp(q.x(), 0.0, w - 1.0), qy = std::clamp(q.y(), 0.0, h - 1.0);
        const int ix = std::min(static_cast<int>(qx), w - 2),
                  iy = std::min(static_cast<int>(qy), h - 2);
        const float fx = static_cast<float>(qx - ix), fy = static_cast<float>(qy - iy);
        const uint8_t* r0 = in.image.ptr<uint8_t>(iy) + channels * ix;
        const uint8_t* r1 = in.image.ptr<uint8_t>(iy + 1) + channels * ix;
        for (int c = 0; c < channels; ++c) {
          acc[c] += (1 - fy) * ((1 - fx) * r0[c] + fx * r0[channels + c]) +
                    fy * ((1 - fx) * r1[c] + fx * r1[channels + c]);
        }
      }
      uint8_t* px = out->ptr<uint8_t>(y) + channels * x;
      for (int c = 0; c < channels; ++c) px[c] = static_cast<uint8_t>(acc[c] / n + 0.5f);
    }
  }
}

void Renderer::NoiseRows(int y0, int y1, uint64_t noise_key, cv::Mat* image) const {
  const int w = camera_->width();
  const float sigma = static_cast<float>(options_.noise_sigma);
  const float shot = ShotNoiseScale(options_);
  if (sigma <= 0.f && shot <= 0.f) return;
  const int channels = image->channels();
  for (int y = y0; y < y1; ++y) {
    for (int x = 0; x < w; ++x) {
      if (bearings_[static_cast<size_t>(y) * w + x].isZero()) continue;
      uint8_t* px = image->ptr<uint8_t>(y) + channels * x;
      // The noise RenderRows adds without motion blur, from the blurred pixel's luminance.
      const float v = channels == 3 ? (0.299f * px[2] + 0.587f * px[1] + 0.114f * px[0]) / 255.f
                                    : px[0] / 255.f;
      const float noise = PixelNoise(sigma, shot, v, noise_key, x, y);
      for (int c = 0; c < channels; ++c) {
        const float q = px[c] + noise + 0.5f;
        px[c] = static_cast<uint8_t>(q < 0.f ? 0.f : (q > 255.f ? 255.f : q));
      }
    }
  }
}

}  // namespace dspslam::sim
