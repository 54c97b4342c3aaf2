#include "shape/shape_family.h"

#include <array>
#include <cmath>
#include <random>
#include <sstream>
#include <stdexcept>

#include "core/error.h"

namespace dspslam::shape {

ParametricShape::ParametricShape(std::string family, ShapeParams params, CsgShape csg)
    : family_(std::move(family)), params_(std::move(params)), csg_(std::move(csg)) {
  const Box3 raw = csg_.Bounds();
  csg_.SetOrigin(csg_.origin() + raw.center());
  box_ = csg_.Bounds();
}

void ParametricShape::SdfBatch(const Eigen::Matrix3Xd& points, Eigen::VectorXd* sdf) const {
  sdf->resize(points.cols());
  for (Eigen::Index i = 0; i < points.cols(); ++i) (*sdf)(i) = csg_.Sdf(points.col(i));
}

void ParametricShape::SdfBatch(const Eigen::Matrix3Xf& points, Eigen::VectorXf* sdf) const {
  sdf->resize(points.cols());
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    (*sdf)(i) = static_cast<float>(csg_.Sdf(points.col(i).cast<double>()));
  }
}

Vec3 ParametricShape::Gradient(const Vec3& p, double step) const {
  Vec3 g;
  for (int k = 0; k < 3; ++k) {
    Vec3 a = p, b = p;
    a[k] += step;
    b[k] -= step;
    g[k] = (csg_.Sdf(a) - csg_.Sdf(b)) / (2.0 * step);
  }
  return g;
}

BatchSdf ParametricShape::AsBatchSdf() const {
  return [csg = csg_](const Eigen::Matrix3Xf& points, Eigen::VectorXf* sdf) {
    sdf->resize(points.cols());
    for (Eigen::Index i = 0; i < points.cols(); ++i) {
      (*sdf)(i) = static_cast<float>(csg.Sdf(points.col(i).cast<double>()));
    }
  };
}

Mesh ParametricShape::ToMesh(int resolution) const {
  MarchingCubesOptions options;
  options.resolution = resolution;
  options.isotropic = true;
  const double cell = box_.sizes().maxCoeff() / std::max(resolution - 6, 1);
  const Vec3 pad = Vec3::Constant(3.0 * cell);
  return MarchingCubes(AsBatchSdf(), Box3(box_.min() - pad, box_.max() + pad), options);
}

ShapeFamily::ShapeFamily(std::string name, std::vector<ParameterSpec> specs)
    : name_(std::move(name)), specs_(std::move(specs)) {
  for (const ParameterSpec& s : specs_) {
    core::Require(s.min <= s.default_value && s.default_value <= s.max,
                  "ParameterSpec default within [min, max]");
  }
}

int ShapeFamily::ParameterIndex(std::string_view name) const {
  for (std::size_t i = 0; i < specs_.size(); ++i) {
    if (specs_[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

ShapeParams ShapeFamily::DefaultParams() const {
  ShapeParams p(num_parameters());
  for (int i = 0; i < num_parameters(); ++i) p(i) = specs_[i].default_value;
  return p;
}

ShapeParams ShapeFamily::Sample(std::uint64_t seed) const {
  std::mt19937_64 rng(seed);
  ShapeParams p(num_parameters());
  for (int i = 0; i < num_parameters(); ++i) {
    const double u = UnitUniform(rng());
    p(i) = specs_[i].min + u * (specs_[i].max - specs_[i].min);
  }
  return p;
}

bool ShapeFamily::ParamsValid(const ShapeParams& params) const {
  if (params.size() != num_parameters()) return false;
  for (int i = 0; i < num_parameters(); ++i) {
    if (!std::isfinite(params(i)) || params(i) < specs_[i].min || params(i) > specs_[i].max) {
      return false;
    }
  }
  return true;
}

void ShapeFamily::CheckParams(const ShapeParams& params, const std::string& where) const {
  if (params.size() != num_parameters()) {
    core::ThrowInputError(where, name_ + " shape needs " + std::to_string(num_parameters()) +
                                     " parameters, got " + std::to_string(params.size()));
  }
  for (int i = 0; i < num_parameters(); ++i) {
    const ParameterSpec& s = specs_[i];
    if (!std::isfinite(params(i)) || params(i) < s.min || params(i) > s.max) {
      std::ostringstream msg;
      msg << name_ << " parameter '" << s.name << "' = " << params(i) << " outside [" << s.min
          << ", " << s.max << "]";
      core::ThrowInputError(where, msg.str());
    }
  }
}

ParametricShape ShapeFamily::Build(const ShapeParams& params) const {
  if (!ParamsValid(params)) {
    throw std::invalid_argument("ShapeFamily::Build: invalid " + name_ + " parameters");
  }
  return ParametricShape(name_, params, BuildCsg(params));
}

double ShapeFamily::Sdf(const ShapeParams& params, const Vec3& p_obj) const {
  return Build(params).Sdf(p_obj);
}

void ShapeFamily::SdfBatch(const ShapeParams& params, const Eigen::Matrix3Xd& points,
                           Eigen::VectorXd* sdf) const {
  Build(params).SdfBatch(points, sdf);
}

Vec3 ShapeFamily::Gradient(const ShapeParams& params, const Vec3& p_obj, double step) const {
  return Build(params).Gradient(p_obj, step);
}

Vec3 ShapeFamily::BoxDimensions(const ShapeParams& params) const {
  return Build(params).BoxDimensions();
}

std::span<const ShapeFamily* const> AllFamilies() {
  static const std::array<const ShapeFamily*, 4> families = {
      &CarFamily(), &BusFamily(), &MotorcycleFamily(), &PedestrianFamily()};
  return families;
}

const ShapeFamily* FindFamily(std::string_view name) {
  for (const ShapeFamily* f : AllFamilies()) {
    if (f->name() == name) return f;
  }
  return nullptr;
}

const ShapeFamily& FamilyByName(std::string_view name) {
  if (const ShapeFamily* f = FindFamily(name)) return *f;
  std::string known;
  for (const ShapeFamily* f : AllFamilies()) known += (known.empty() ? "" : ", ") + f->name();
  core::ThrowInputError("shape family '" + std::string(name) + "'", "unknown; known: " + known);
}

}  // namespace dspslam::shape
