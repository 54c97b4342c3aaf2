#pragma once
// Parametric shape families: car, bus, motorcycle, pedestrian. They are the single source of
// truth for the objects of the synthetic world (the simulator renders them by ray casting on
// their SDF or their mesh), for decoder training data and for shape metrics against ground
// truth. docs/shape_families.md lists every parameter.
//
// Object frame (DESIGN §5): origin at the centre of the tight axis-aligned bounding box of the
// shape, x forward (length), y left (width), z up (height), metres. The shape touches all six
// faces of the box [-d/2, d/2] with d = BoxDimensions(params).
//
// Typical use:
//   const ShapeFamily& car = FamilyByName("car");
//   const ShapeParams params = car.Sample(seed);
//   const ParametricShape shape = car.Build(params);   // compile once, evaluate many times
//   double d = shape.Sdf(p_obj);
//   Mesh mesh = shape.ToMesh(128);
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "shape/marching_cubes.h"
#include "shape/mesh.h"
#include "shape/sdf_primitives.h"

namespace dspslam::shape {

/// One continuous parameter of a family.
struct ParameterSpec {
  std::string name;
  double min = 0.0;
  double max = 0.0;
  double default_value = 0.0;
  std::string unit;     ///< "m", "rad" or "" (a fraction / ratio)
  std::string meaning;  ///< one line for docs and error messages
};

/// Parameter vector of a family, in the order of parameter_specs().
using ShapeParams = Eigen::VectorXd;

/// A family's shape for one parameter vector, compiled into a CSG program in the object frame.
/// A value type; cheap to copy; thread-safe for concurrent const use.
class ParametricShape {
 public:
  ParametricShape(std::string family, ShapeParams params, CsgShape csg);

  const std::string& family() const { return family_; }
  const ShapeParams& params() const { return params_; }

  /// Signed distance (metres, negative inside) at a point in the object frame.
  double Sdf(const Vec3& p_obj) const { return csg_.Sdf(p_obj); }
  /// Batched versions; resize *sdf to points.cols().
  void SdfBatch(const Eigen::Matrix3Xd& points, Eigen::VectorXd* sdf) const;
  void SdfBatch(const Eigen::Matrix3Xf& points, Eigen::VectorXf* sdf) const;
  /// Central-difference gradient with the given step (metres).
  Vec3 Gradient(const Vec3& p_obj, double step = 1e-4) const;

  /// (length, width, height) of the tight axis-aligned box, centred at the origin.
  Vec3 BoxDimensions() const { return box_.sizes(); }
  /// The tight box itself: [-BoxDimensions()/2, +BoxDimensions()/2].
  const Box3& Box() const { return box_; }

  /// Copy of this shape as a BatchSdf (for marching cubes).
  BatchSdf AsBatchSdf() const;
  /// Watertight mesh of the zero level (marching_cubes.h): `resolution` cells along the longest
  /// box axis, isotropic cells, over the box enlarged by 3 cells on every side.
  Mesh ToMesh(int resolution = 128) const;

  const CsgShape& csg() const { return csg_; }

 private:
  std::string family_;
  ShapeParams params_;
  CsgShape csg_;
  Box3 box_;
};

/// A class of parametric shapes. Instances are immutable and live for the whole program
/// (FamilyByName / AllFamilies); all methods are const and thread-safe.
class ShapeFamily {
 public:
  virtual ~ShapeFamily() = default;
  ShapeFamily(const ShapeFamily&) = delete;
  ShapeFamily& operator=(const ShapeFamily&) = delete;

  /// "car", "bus", "motorcycle" or "pedestrian".
  const std::string& name() const { return name_; }
  const std::vector<ParameterSpec>& parameter_specs() const { return specs_; }
  int num_parameters() const { return static_cast<int>(specs_.size()); }
  /// Index of the parameter called `name`, or -1.
  int ParameterIndex(std::string_view name) const;

  ShapeParams DefaultParams() const;
  /// Uniform sample of every parameter in its range; a pure function of the seed, identical on
  /// every platform and standard library (std::mt19937_64 with an explicit mapping to [0, 1)).
  ShapeParams Sample(std::uint64_t seed) const;
  /// True when the size matches and every value is finite and within its range.
  bool ParamsValid(const ShapeParams& params) const;
  /// Throws core::InputError("<where>: ...") naming the first bad parameter (for values read
  /// from files).
  void CheckParams(const ShapeParams& params, const std::string& where) const;

  /// Compiles the shape. Throws std::invalid_argument when !ParamsValid(params).
  ParametricShape Build(const ShapeParams& params) const;

  // One-off conveniences (each compiles the shape; use Build() for many queries).
  double Sdf(const ShapeParams& params, const Vec3& p_obj) const;
  void SdfBatch(const ShapeParams& params, const Eigen::Matrix3Xd& points,
                Eigen::VectorXd* sdf) const;
  Vec3 Gradient(const ShapeParams& params, const Vec3& p_obj, double step = 1e-4) const;
  /// (length, width, height) of the tight box.
  Vec3 BoxDimensions(const ShapeParams& params) const;

 protected:
  ShapeFamily(std::string name, std::vector<ParameterSpec> specs);
  /// The CSG program in any convenient build frame (x forward, y left, z up, metres); Build()
  /// moves the origin to the centre of the program's tight box. `params` is valid.
  virtual CsgShape BuildCsg(const ShapeParams& params) const = 0;

 private:
  std::string name_;
  std::vector<ParameterSpec> specs_;
};

/// The built-in families by name; throws core::InputError("shape family '<name>'", ...) listing
/// the known names when there is none of that name.
const ShapeFamily& FamilyByName(std::string_view name);
/// nullptr when unknown.
const ShapeFamily* FindFamily(std::string_view name);
/// car, bus, motorcycle, pedestrian (in this order). Static lifetime.
std::span<const ShapeFamily* const> AllFamilies();

// The individual families (static instances, same as FamilyByName).
const ShapeFamily& CarFamily();
const ShapeFamily& BusFamily();
const ShapeFamily& MotorcycleFamily();
const ShapeFamily& PedestrianFamily();

/// Uniform double in [0, 1) from one 64-bit draw (the top 53 bits); the mapping Sample() uses.
inline double UnitUniform(std::uint64_t bits) {
  return static_cast<double>(bits >> 11) * 0x1.0p-53;
}

}  // namespace dspslam::shape
