#include "shape/shape_family.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <string>

#include "core/error.h"
#include "core/timing.h"
#include "shape/marching_cubes.h"
#include "shape/mesh.h"

namespace dspslam::shape {
namespace {

TEST(ShapeFamilyRegistry, NamesAndLookup) {
  const auto families = AllFamilies();
  ASSERT_EQ(families.size(), 4u);
  EXPECT_EQ(families[0]->name(), "car");
  EXPECT_EQ(families[1]->name(), "bus");
  EXPECT_EQ(families[2]->name(), "motorcycle");
  EXPECT_EQ(families[3]->name(), "pedestrian");
  EXPECT_EQ(&FamilyByName("bus"), &BusFamily());
  EXPECT_EQ(FindFamily("truck"), nullptr);
  try {
    FamilyByName("truck");
    FAIL() << "expected InputError";
  } catch (const core::InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("truck"), std::string::npos) << msg;
    EXPECT_NE(msg.find("pedestrian"), std::string::npos) << msg;
  }
}

TEST(ShapeFamilyRegistry, SpecsAreConsistent) {
  for (const ShapeFamily* f : AllFamilies()) {
    std::set<std::string> names;
    for (const ParameterSpec& s : f->parameter_specs()) {
      EXPECT_LT(s.min, s.max) << f->name() << "." << s.name;
      EXPECT_GE(s.default_value, s.min);
      EXPECT_LE(s.default_value, s.max);
      EXPECT_FALSE(s.meaning.empty());
      EXPECT_TRUE(names.insert(s.name).second) << "duplicate " << s.name;
      EXPECT_EQ(f->parameter_specs()[f->ParameterIndex(s.name)].name, s.name);
    }
    EXPECT_EQ(f->ParameterIndex("no_such_parameter"), -1);
    EXPECT_TRUE(f->ParamsValid(f->DefaultParams()));
  }
  // Parameters the issue asks for.
  for (const char* n :
       {"length", "width", "height", "hood_fraction", "cabin_fraction", "trunk_fraction",
        "cabin_height_fraction", "roof_taper", "wheel_radius", "wheel_width", "ground_clearance"}) {
    EXPECT_GE(CarFamily().ParameterIndex(n), 0) << n;
  }
  for (const char* n :
       {"length", "width", "height", "front_slant", "window_band_fraction", "wheel_radius"}) {
    EXPECT_GE(BusFamily().ParameterIndex(n), 0) << n;
  }
  for (const char* n :
       {"length", "width", "height", "wheel_radius", "seat_height", "handlebar_reach"}) {
    EXPECT_GE(MotorcycleFamily().ParameterIndex(n), 0) << n;
  }
  for (const char* n : {"height", "shoulder_width", "torso_depth", "stride", "leg_spacing",
                        "arm_swing", "head_radius"}) {
    EXPECT_GE(PedestrianFamily().ParameterIndex(n), 0) << n;
  }
}

TEST(ShapeFamilySample, DeterministicAndInRange) {
  // The generator is specified by the standard: the 10000th output of a default-constructed
  // mt19937_64 is fixed ([rand.predef]); the mapping to [0, 1) is ours.
  std::mt19937_64 reference;
  reference.discard(9999);
  EXPECT_EQ(reference(), 9981545732273789042ull);
  EXPECT_EQ(UnitUniform(0), 0.0);
  EXPECT_EQ(UnitUniform(~0ull), 1.0 - 0x1.0p-53);

  for (const ShapeFamily* f : AllFamilies()) {
    for (std::uint64_t seed = 0; seed < 500; ++seed) {
      const ShapeParams a = f->Sample(seed);
      const ShapeParams b = f->Sample(seed);
      ASSERT_EQ(a.size(), f->num_parameters());
      EXPECT_EQ(a, b);
      EXPECT_TRUE(f->ParamsValid(a)) << f->name() << " seed " << seed;
    }
    EXPECT_NE(f->Sample(1), f->Sample(2));
  }
  // Golden value: first draw of mt19937_64(7) mapped to the car length range.
  std::mt19937_64 rng(7);
  const double u = UnitUniform(rng());
  EXPECT_DOUBLE_EQ(CarFamily().Sample(7)(0), 3.8 + u * (5.2 - 3.8));
}

TEST(ShapeFamilyParams, CheckParamsNamesTheProblem) {
  const ShapeFamily& car = CarFamily();
  ShapeParams p = car.DefaultParams();
  EXPECT_NO_THROW(car.CheckParams(p, "objects.json"));
  p(car.ParameterIndex("width")) = 3.0;
  EXPECT_FALSE(car.ParamsValid(p));
  try {
    car.CheckParams(p, "objects.json");
    FAIL();
  } catch (const core::InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("objects.json"), std::string::npos);
    EXPECT_NE(msg.find("width"), std::string::npos) << msg;
  }
  EXPECT_THROW(car.CheckParams(ShapeParams::Zero(3), "x"), core::InputError);
  EXPECT_THROW(car.Build(p), std::invalid_argument);
  p = car.DefaultParams();
  p(0) = std::nan("");
  EXPECT_FALSE(car.ParamsValid(p));
}

/// Default parameters plus a few samples of every family.
std::vector<ShapeParams> TestParams(const ShapeFamily& f, int samples) {
  std::vector<ShapeParams> out = {f.DefaultParams()};
  for (int i = 0; i < samples; ++i) out.push_back(f.Sample(1000 + static_cast<std::uint64_t>(i)));
  // The corners of the parameter box stress the construction most.
  ShapeParams lo(f.num_parameters()), hi(f.num_parameters());
  for (int i = 0; i < f.num_parameters(); ++i) {
    lo(i) = f.parameter_specs()[i].min;
    hi(i) = f.parameter_specs()[i].max;
  }
  out.push_back(lo);
  out.push_back(hi);
  return out;
}

TEST(ShapeFamilyBox, DimensionsFollowTheParameters) {
  for (const ShapeFamily* f : AllFamilies()) {
    for (const ShapeParams& p : TestParams(*f, 200)) {
      const ParametricShape s = f->Build(p);
      const Vec3 d = s.BoxDimensions();
      EXPECT_LT(s.Box().center().norm(), 1e-12);
      auto param = [&](const char* name) { return p(f->ParameterIndex(name)); };
      if (f->name() == "pedestrian") {
        EXPECT_NEAR(d.z(), param("height"), 1e-12);
        EXPECT_GE(d.y(), param("shoulder_width") - 1e-12);
      } else {
        EXPECT_NEAR(d.x(), param("length"), 1e-12) << f->name();
        EXPECT_NEAR(d.y(), param("width"), 1e-12) << f->name();
        EXPECT_NEAR(d.z(), param("height"), 1e-12) << f->name();
      }
    }
  }
}

TEST(ShapeFamilySdf, SignInsideAndFarOutside) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (const ShapeFamily* f : AllFamilies()) {
    for (const ShapeParams& p : TestParams(*f, 20)) {
      const ParametricShape s = f->Build(p);
      const Vec3 half = 0.5 * s.BoxDimensions();
      if (f->name() == "car" || f->name() == "bus") {
        // The body fills the central region of the box.
        EXPECT_LT(s.Sdf(Vec3::Zero()), -0.1) << f->name();
        EXPECT_LT(s.Sdf(Vec3(0.3 * half.x(), 0.3 * half.y(), -0.2 * half.z())), 0.0);
      } else {
        // Thin shapes: some point of the central region is inside.
        double best = 1e9;
        for (int i = -5; i <= 5; ++i) {
          for (int k = -5; k <= 5; ++k) {
            best = std::min(best, s.Sdf(Vec3(0.04 * i * half.x(), 0.0, 0.04 * k * half.z())));
          }
        }
        EXPECT_LT(best, 0.0) << f->name();
      }
      // Far away the SDF is positive and at least the distance to the box (the shape is inside
      // the box), at most that plus the box diagonal.
      for (int i = 0; i < 50; ++i) {
        const Vec3 dir = Vec3(unit(rng), unit(rng), unit(rng)).normalized();
        const Vec3 q = dir * (3.0 + 2.0 * s.BoxDimensions().norm());
        const double to_box = s.Box().exteriorDistance(q);
        const double v = s.Sdf(q);
        EXPECT_GT(v, 0.0);
        EXPECT_GE(v, to_box - 1e-9);
        EXPECT_LE(v, to_box + s.BoxDimensions().norm());
      }
    }
  }
}

struct FamilyMeshStats {
  double max_face_gap = 0.0;  // max over faces of |mesh extent − box face|
  double max_outside = 0.0;   // how far any vertex lies outside the box
};

TEST(ShapeFamilySdf, ZeroLevelFillsTheTightBox) {
  for (const ShapeFamily* f : AllFamilies()) {
    FamilyMeshStats stats;
    for (const ShapeParams& p : TestParams(*f, 6)) {
      const ParametricShape s = f->Build(p);
      const Mesh mesh = s.ToMesh(128);
      ASSERT_FALSE(mesh.empty());
      const Eigen::AlignedBox3d mb = MeshBounds(mesh);
      const Eigen::AlignedBox3d& box = s.Box();
      for (int k = 0; k < 3; ++k) {
        stats.max_face_gap = std::max({stats.max_face_gap, std::abs(mb.min()[k] - box.min()[k]),
                                       std::abs(mb.max()[k] - box.max()[k])});
        stats.max_outside =
            std::max({stats.max_outside, box.min()[k] - mb.min()[k], mb.max()[k] - box.max()[k]});
      }
      // Nothing of the shape beyond the box: the SDF is positive 1 cm outside every face.
      std::mt19937_64 rng(11);
      std::uniform_real_distribution<double> u(0.0, 1.0);
      for (int axis = 0; axis < 3; ++axis) {
        for (int side = 0; side < 2; ++side) {
          for (int i = 0; i < 400; ++i) {
            Vec3 q = box.min() + Vec3(u(rng), u(rng), u(rng)).cwiseProduct(box.sizes());
            q[axis] = side ? box.max()[axis] + 0.01 : box.min()[axis] - 0.01;
            EXPECT_GT(s.Sdf(q), 0.0) << f->name() << " axis " << axis << " side " << side;
          }
        }
      }
    }
    std::printf("[ %s ] mesh extents vs tight box: max |gap| %.4f m, max outside %.4f m\n",
                f->name().c_str(), stats.max_face_gap, stats.max_outside);
    EXPECT_LT(stats.max_face_gap, 0.01) << f->name();
    EXPECT_LT(stats.max_outside, 0.01) << f->name();
  }
}

TEST(ShapeFamilySdf, GradientNormNearTheSurfaceIsOne) {
  for (const ShapeFamily* f : AllFamilies()) {
    std::vector<double> norms;
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> offset(-0.05, 0.05);
    std::normal_distribution<double> gauss(0.0, 1.0);
    for (const ShapeParams& p : TestParams(*f, 4)) {
      const ParametricShape s = f->Build(p);
      const Mesh mesh = s.ToMesh(96);
      std::uniform_int_distribution<int> pick(0, mesh.num_vertices() - 1);
      for (int i = 0; i < 2000; ++i) {
        const Vec3 v = mesh.vertices[pick(rng)].cast<double>();
        const Vec3 dir = Vec3(gauss(rng), gauss(rng), gauss(rng)).normalized();
        const Vec3 q = v + offset(rng) * dir;
        norms.push_back(s.Gradient(q, 1e-5).norm());
      }
    }
    std::sort(norms.begin(), norms.end());
    const double inside =
        static_cast<double>(std::count_if(norms.begin(), norms.end(),
                                          [](double n) { return n >= 0.9 && n <= 1.1; })) /
        static_cast<double>(norms.size());
    double mean = 0.0;
    for (double n : norms) mean += n;
    mean /= static_cast<double>(norms.size());
    std::printf(
        "[ %s ] |grad sdf| within 5 cm of the surface: n %zu, mean %.4f, p1 %.4f, median "
        "%.4f, p99 %.4f, min %.4f, max %.4f, in [0.9, 1.1] %.2f %%\n",
        f->name().c_str(), norms.size(), mean, norms[norms.size() / 100], norms[norms.size() / 2],
        norms[norms.size() * 99 / 100], norms.front(), norms.back(), 100.0 * inside);
    EXPECT_GE(inside, 0.99) << f->name();
    EXPECT_NEAR(norms[norms.size() / 2], 1.0, 0.01) << f->name();
  }
}

TEST(ShapeFamilyMesh, WatertightSingleComponent) {
  for (const ShapeFamily* f : AllFamilies()) {
    std::set<int> eulers;
    for (const ShapeParams& p : TestParams(*f, 8)) {
      const Mesh mesh = f->Build(p).ToMesh(80);
      const MeshTopology topo = AnalyzeTopology(mesh);
      EXPECT_TRUE(topo.watertight()) << f->name() << ": boundary " << topo.boundary_edges
                                     << " non-manifold " << topo.non_manifold_edges;
      EXPECT_EQ(topo.components, 1) << f->name();
      EXPECT_GT(MeshVolume(mesh), 0.0);
      eulers.insert(topo.euler_characteristic);
    }
    std::string list;
    for (int e : eulers) list.append(" ").append(std::to_string(e));
    std::printf("[ %s ] Euler characteristics seen:%s\n", f->name().c_str(), list.c_str());
  }
}

TEST(ShapeFamilySdf, BatchMatchesSingle) {
  const ParametricShape s = CarFamily().Build(CarFamily().Sample(3));
  Eigen::Matrix3Xd pts = Eigen::Matrix3Xd::Random(3, 100) * 3.0;
  Eigen::VectorXd d;
  s.SdfBatch(pts, &d);
  Eigen::VectorXf df;
  s.SdfBatch(pts.cast<float>(), &df);
  Eigen::VectorXf dm;
  s.AsBatchSdf()(pts.cast<float>(), &dm);
  ASSERT_EQ(d.size(), 100);
  for (int i = 0; i < 100; ++i) {
    EXPECT_EQ(d(i), s.Sdf(pts.col(i)));
    EXPECT_EQ(d(i), CarFamily().Sdf(CarFamily().Sample(3), pts.col(i)));
    EXPECT_NEAR(df(i), d(i), 1e-5);
    EXPECT_EQ(dm(i), df(i));
  }
  EXPECT_EQ(CarFamily().BoxDimensions(CarFamily().Sample(3)), s.BoxDimensions());
}

TEST(ShapeFamilySdf, EvaluationSpeed) {
  for (const ShapeFamily* f : AllFamilies()) {
    const ParametricShape s = f->Build(f->DefaultParams());
    const Eigen::Matrix3Xd pts =
        Eigen::Matrix3Xd::Random(3, 200000).array().colwise() * (0.6 * s.BoxDimensions()).array();
    Eigen::VectorXd d;
    const core::Timer timer;
    s.SdfBatch(pts, &d);
    std::printf("[ %s ] %zu CSG parts, %.1f ns per SDF evaluation\n", f->name().c_str(),
                s.csg().parts().size(), timer.ElapsedMs() * 1e6 / 200000.0);
  }
}

}  // namespace
}  // namespace dspslam::shape
