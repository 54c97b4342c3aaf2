#include "shape/render_term.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace dspslam::shape {

using geometry::Mat3;
using geometry::SE3;
using geometry::Sim3;

namespace {

// Row d SDF / d δ for a point x (normalised object frame) with SDF gradient g: gᵀ [I | −[x]× | x].
inline void PoseRow(const Eigen::Vector3d& x, const Eigen::Vector3d& g, double* row) {
  const Eigen::Vector3d xg = x.cross(g);
  row[0] = g.x();
  row[1] = g.y();
  row[2] = g.z();
  row[3] = xg.x();
  row[4] = xg.y();
  row[5] = xg.z();
  row[6] = g.dot(x);
}

}  // namespace

// ------------------------------------------------------------------------------------------
// SurfaceTerm

void SurfaceTerm::Clear() { points_ref_.resize(3, 0); }

void SurfaceTerm::AddPoints(const std::vector<Vec3>& points_cam, const SE3& T_ref_cam) {
  const Eigen::Index n0 = points_ref_.cols();
  points_ref_.conservativeResize(3, n0 + static_cast<Eigen::Index>(points_cam.size()));
  for (std::size_t i = 0; i < points_cam.size(); ++i) {
    points_ref_.col(n0 + static_cast<Eigen::Index>(i)) = T_ref_cam * points_cam[i];
  }
}

void SurfaceTerm::Select(const std::vector<bool>& keep) {
  if (static_cast<int>(keep.size()) != size()) {
    throw std::invalid_argument("SurfaceTerm::Select: one flag per point expected");
  }
  Eigen::Index n = 0;
  for (Eigen::Index i = 0; i < points_ref_.cols(); ++i) {
    if (keep[static_cast<std::size_t>(i)]) points_ref_.col(n++) = points_ref_.col(i);
  }
  points_ref_.conservativeResize(3, n);
}

void SurfaceTerm::Evaluate(const ShapeModel& model, const Sim3& T_obj_ref,
                           const Eigen::VectorXf& code, Eigen::VectorXd* residuals,
                           Eigen::MatrixXd* jacobian) {
  const Eigen::Index n = points_ref_.cols();
  const int c = model.code_size();
  const double s = 1.0 / T_obj_ref.scale();
  const Mat3 M = T_obj_ref.scale() * T_obj_ref.rotation();
  const Vec3 t = T_obj_ref.translation();
  batch_.resize(3, n);
  for (Eigen::Index i = 0; i < n; ++i) batch_.col(i) = (M * points_ref_.col(i) + t).cast<float>();
  residuals->resize(n);
  if (n == 0) {
    if (jacobian) jacobian->resize(0, 7 + c);
    return;
  }
  if (jacobian) {
    model.EvaluateWithGradients(batch_, code, &sdf_, &grad_point_, &grad_code_);
    jacobian->resize(n, 7 + c);
  } else {
    model.Evaluate(batch_, code, &sdf_);
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    const double r = s * static_cast<double>(sdf_(i));
    (*residuals)(i) = r;
    if (!jacobian) continue;
    double row[7];
    const Eigen::Vector3d x = batch_.col(i).cast<double>();
    PoseRow(x, grad_point_.col(i).cast<double>(), row);
    for (int j = 0; j < 6; ++j) (*jacobian)(i, j) = s * row[j];
    // s(δ) = s e^{−σ}: d r / dσ = s gᵀx − r.
    (*jacobian)(i, 6) = s * row[6] - r;
    jacobian->row(i).tail(c) = s * grad_code_.col(i).cast<double>().transpose();
  }
}

// ------------------------------------------------------------------------------------------
// RenderTerm

void RenderTermOptions::Check() const {
  auto fail = [](const std::string& field, const std::string& what) {
    throw std::invalid_argument("RenderTermOptions." + field + ": " + what);
  };
  if (samples < 2) fail("samples", "must be >= 2");
  if (!(range > 0.0)) fail("range", "must be > 0");
  if (!(band > 0.0)) fail("band", "must be > 0");
  if (!(residual_clamp_m > 0.0)) fail("residual_clamp_m", "must be > 0");
  if (!(background_factor >= 1.0)) fail("background_factor", "must be >= 1");
  if (!(bound_radius > 0.0)) fail("bound_radius", "must be > 0");
  if (!(bound_half_extents.array() >= 0.0).all()) fail("bound_half_extents", "must be >= 0");
  if (!(march_safety > 0.0 && march_safety <= 1.0)) fail("march_safety", "must be in (0, 1]");
  if (!(min_depth_m > 0.0)) fail("min_depth_m", "must be > 0");
}

RenderTerm::RenderTerm(RenderTermOptions options) : options_(options) { options_.Check(); }

void RenderTerm::Clear() {
  cameras_.clear();
  rays_.clear();
  samples_.clear();
}

void RenderTerm::AddRays(const std::vector<DepthRay>& rays, const SE3& T_ref_cam) {
  const int camera = static_cast<int>(cameras_.size());
  cameras_.push_back(T_ref_cam.Inverse());
  for (const DepthRay& r : rays) {
    Ray ray;
    ray.origin_ref = T_ref_cam.translation();
    ray.direction_ref = T_ref_cam.rotation() * r.direction;
    ray.camera = camera;
    ray.depth = r.depth;
    ray.background = r.background;
    rays_.push_back(ray);
  }
  samples_.resize(rays_.size());
}

void RenderTerm::PlaceSamples(const Sim3& T_obj_ref) {
  const double s = 1.0 / T_obj_ref.scale();
  const Vec3 center_ref = T_obj_ref.Inverse().translation();
  std::vector<double> tz(cameras_.size());
  for (std::size_t c = 0; c < cameras_.size(); ++c) tz[c] = (cameras_[c] * center_ref).z();
  const int K = options_.samples;
  for (Ray& ray : rays_) {
    const double z = tz[static_cast<std::size_t>(ray.camera)];
    const double d_max = std::max(z + options_.range * s, 2.0 * options_.min_depth_m);
    ray.d_min = std::clamp(z - options_.range * s, options_.min_depth_m, 0.5 * d_max);
    ray.d_step = (d_max - ray.d_min) / (K - 1);
    ray.d_terminal = options_.background_factor * d_max;
    ray.observed = ray.background ? ray.d_terminal : ray.depth;
  }
}

Eigen::VectorXd RenderTerm::ObservedDepths() const {
  Eigen::VectorXd d(size());
  for (int i = 0; i < size(); ++i) d(i) = rays_[static_cast<std::size_t>(i)].observed;
  return d;
}

void RenderTerm::Evaluate(const ShapeModel& model, const Sim3& T_obj_ref,
                          const Eigen::VectorXf& code, Eigen::VectorXd* residuals,
                          Eigen::MatrixXd* jacobian, RenderStats* stats) {
  const int n = size();
  const int c = model.code_size();
  const int K = options_.samples;
  const double band = options_.band;
  const double s = 1.0 / T_obj_ref.scale();
  const Mat3 M = T_obj_ref.scale() * T_obj_ref.rotation();
  const Vec3 t = T_obj_ref.translation();
  const Vec3 center_ref = T_obj_ref.Inverse().translation();
  RenderStats st;
  auto occupancy = [band](double sdf) { return std::clamp(0.5 - sdf / (2.0 * band), 0.0, 1.0); };
  auto point = [&](const Ray& ray, int k) -> Vec3 {
    return M * (ray.origin_ref + (ray.d_min + k * ray.d_step) * ray.direction_ref) + t;
  };
  for (auto& list : samples_) list.clear();

  // 1. Occupancies: every sample (dense) or front-to-back marching.
  cursor_.assign(static_cast<std::size_t>(n), 0);
  last_.assign(static_cast<std::size_t>(n), K - 1);
  active_.clear();
  if (!options_.march) {
    for (int i = 0; i < n; ++i) active_.push_back(i);
    batch_.resize(3, static_cast<Eigen::Index>(n) * K);
    for (int i = 0; i < n; ++i) {
      for (int k = 0; k < K; ++k) batch_.col(i * K + k) = point(rays_[i], k).cast<float>();
    }
    if (n > 0) model.Evaluate(batch_, code, &sdf_);
    st.sdf_evaluations += batch_.cols();
    st.rounds = 1;
    for (int i = 0; i < n; ++i) {
      for (int k = 0; k < K; ++k) {
        const double o = occupancy(sdf_(i * K + k));
        if (o <= 0.0) continue;
        samples_[i].push_back({k, o, -1});
        if (o >= 1.0) {
          ++st.hits;
          break;
        }
      }
    }
  } else {
    const double radius = options_.bound_radius * s;
    const bool use_box = (options_.bound_half_extents.array() > 0.0).all();
    for (int i = 0; i < n; ++i) {
      const Ray& ray = rays_[i];
      // Samples within `radius` of the centre: |o + d dir − c|² ≤ radius².
      const Vec3 oc = ray.origin_ref + ray.d_min * ray.direction_ref - center_ref;
      const Vec3 dir = ray.d_step * ray.direction_ref;  // per sample index
      const double a = dir.squaredNorm(), b = 2.0 * dir.dot(oc),
                   cc = oc.squaredNorm() - radius * radius;
      const double disc = b * b - 4.0 * a * cc;
      if (disc < 0.0 || a <= 0.0) continue;
      const double sq = std::sqrt(disc);
      const double k1 = (-b - sq) / (2.0 * a), k2 = (-b + sq) / (2.0 * a);
      double klo = k1, khi = k2;
      if (use_box) {
        // Slabs of the box in the normalised frame: x(k) = a + k b.
        const Vec3 a = M * (ray.origin_ref + ray.d_min * ray.direction_ref) + t;
        const Vec3 b = ray.d_step * (M * ray.direction_ref);
        for (int ax = 0; ax < 3 && klo <= khi; ++ax) {
          const double h = options_.bound_half_extents(ax);
          if (std::abs(b(ax)) < 1e-15) {
            if (std::abs(a(ax)) > h) khi = klo - 1.0;
            continue;
          }
          double ka = (-h - a(ax)) / b(ax), kb = (h - a(ax)) / b(ax);
          if (ka > kb) std::swap(ka, kb);
          klo = std::max(klo, ka);
          khi = std::min(khi, kb);
        }
      }
      if (!(klo <= khi)) continue;
      const int lo = std::max(0, static_cast<int>(std::ceil(klo)));
      const int hi = std::min(K - 1, static_cast<int>(std::floor(khi)));
      if (lo > hi) continue;
      cursor_[i] = lo;
      last_[i] = hi;
      active_.push_back(i);
    }
    while (!active_.empty()) {
      ++st.rounds;
      batch_.resize(3, static_cast<Eigen::Index>(active_.size()));
      for (std::size_t a = 0; a < active_.size(); ++a) {
        const int i = active_[a];
        batch_.col(static_cast<Eigen::Index>(a)) = point(rays_[i], cursor_[i]).cast<float>();
      }
      model.Evaluate(batch_, code, &sdf_);
      st.sdf_evaluations += batch_.cols();
      next_active_.clear();
      for (std::size_t a = 0; a < active_.size(); ++a) {
        const int i = active_[a];
        const Ray& ray = rays_[i];
        const double sdf = sdf_(static_cast<Eigen::Index>(a));
        const double o = occupancy(sdf);
        int k = cursor_[i];
        if (o >= 1.0) {
          samples_[i].push_back({k, o, -1});
          ++st.hits;
          continue;
        }
        if (o > 0.0) {
          samples_[i].push_back({k, o, -1});
          ++k;
        } else {
          // Samples k + 1 .. k + m lie within safety · (sdf − band) of sample k: empty.
          const double free_m = options_.march_safety * (sdf - band) * s;
          const double step_m = ray.d_step * ray.direction_ref.norm();
          const double m = std::floor(free_m / step_m);
          k += 1 + static_cast<int>(std::min(m, static_cast<double>(K)));
        }
        if (k <= last_[i]) {
          cursor_[i] = k;
          next_active_.push_back(i);
        }
      }
      active_.swap(next_active_);
    }
  }

  // 2. Point and code gradients of the band samples (0 < o < 1).
  int num_grad = 0;
  if (jacobian) {
    for (auto& list : samples_) {
      for (Sample& smp : list) {
        if (smp.occ < 1.0) smp.grad = num_grad++;
      }
    }
    batch_.resize(3, num_grad);
    for (int i = 0; i < n; ++i) {
      for (const Sample& smp : samples_[i]) {
        if (smp.grad >= 0) batch_.col(smp.grad) = point(rays_[i], smp.k).cast<float>();
      }
    }
    if (num_grad > 0) {
      model.EvaluateWithGradients(batch_, code, &sdf_, &grad_point_, &grad_code_);
    }
    st.gradient_evaluations = num_grad;
    jacobian->setZero(n, 7 + c);
  }

  // 3. Rendered depth, residual and Jacobian row of every ray.
  residuals->resize(n);
  rendered_.resize(n);
  std::vector<double> trans;
  const double inv_2band = 1.0 / (2.0 * band);
  for (int i = 0; i < n; ++i) {
    const Ray& ray = rays_[i];
    const auto& list = samples_[i];
    trans.resize(list.size());
    const double d0 = ray.d_min - (options_.centred_bins ? 0.5 * ray.d_step : 0.0);
    double T = 1.0, d_hat = 0.0;
    for (std::size_t j = 0; j < list.size(); ++j) {
      trans[j] = T;
      d_hat += T * list[j].occ * (d0 + list[j].k * ray.d_step);
      T *= 1.0 - list[j].occ;
    }
    d_hat += T * ray.d_terminal;
    rendered_(i) = d_hat;
    const double raw = ray.observed - d_hat;
    const double clamp = options_.residual_clamp_m;
    (*residuals)(i) = std::clamp(raw, -clamp, clamp);
    if (!jacobian) continue;
    if (std::abs(raw) > clamp && !options_.jacobian_when_clamped) continue;
    double R = ray.d_terminal;
    for (std::size_t j = list.size(); j-- > 0;) {
      const Sample& smp = list[j];
      const double d = d0 + smp.k * ray.d_step;
      if (smp.grad >= 0) {
        // d r / d SDF_m = −(∂d̂/∂o_m)(∂o_m/∂SDF_m) = T_m (d_m − R_m) / (2 band).
        const double coef = trans[j] * (d - R) * inv_2band;
        if (coef != 0.0) {
          double row[7];
          const Eigen::Vector3d x = batch_.col(smp.grad).cast<double>();
          PoseRow(x, grad_point_.col(smp.grad).cast<double>(), row);
          for (int q = 0; q < 7; ++q) (*jacobian)(i, q) += coef * row[q];
          jacobian->row(i).tail(c) += coef * grad_code_.col(smp.grad).cast<double>().transpose();
        }
      }
      R = smp.occ * d + (1.0 - smp.occ) * R;
    }
  }
  if (stats) *stats = st;
}

}  // namespace dspslam::shape
