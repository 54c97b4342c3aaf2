#include "objects/class_registry.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <stdexcept>
#include <thread>
#include <vector>

#include "core/error.h"
#include "objects/objects_options.h"
#include "testing/test_support.h"

namespace dspslam::objects {
namespace {

using ::testing::HasSubstr;

ObjectsOptions ShippedOptions() {
  ObjectsOptions o;
  o.decoder_dir = testing::SourceDir().string();
  return o;
}

TEST(ObjectsOptions, DefaultsAreTheFourClassesWithFamilyFootprints) {
  const ObjectsOptions o;
  EXPECT_NO_THROW(o.Check());
  ASSERT_EQ(o.classes.size(), 4u);
  EXPECT_EQ(o.classes[0].name, "car");
  EXPECT_EQ(o.classes[1].name, "bus");
  EXPECT_EQ(o.classes[2].name, "motorcycle");
  EXPECT_EQ(o.classes[3].name, "pedestrian");
  for (const auto& c : o.classes) EXPECT_EQ(c.decoder, "models/" + c.name + ".dsdf");
  // r_c = sqrt(l² + w²) of the family mean boxes (models/README.md).
  EXPECT_NEAR(o.FindClass("car")->AssociationRadius(), 4.913, 1e-3);
  EXPECT_NEAR(o.FindClass("bus")->AssociationRadius(), 11.451, 1e-3);
  EXPECT_NEAR(o.FindClass("motorcycle")->AssociationRadius(), 2.195, 1e-3);
  EXPECT_NEAR(o.FindClass("pedestrian")->AssociationRadius(), 0.768, 1e-3);
  EXPECT_EQ(o.FindClass("car")->min_points_associate, 25);
  EXPECT_EQ(o.FindClass("car")->min_points_create, 50);
  EXPECT_EQ(o.fixed_radius_m, 5.0);
  EXPECT_EQ(o.association, AssociationMode::kClassRadius);
  EXPECT_EQ(o.matching, MatchingMode::kGlobalGreedy);
  EXPECT_TRUE(o.second_pass);
  EXPECT_EQ(o.FindClass("truck"), nullptr);
}

std::string CheckError(const ObjectsOptions& o) {
  try {
    o.Check();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(ObjectsOptions, CheckNamesTheField) {
  auto with = [](auto edit) {
    ObjectsOptions o;
    edit(o.classes[1]);  // bus
    return CheckError(o);
  };
  EXPECT_THAT(with([](ClassOptions& c) { c.tau_2d = 1.5; }), HasSubstr("Class.bus.tau_2d"));
  EXPECT_THAT(with([](ClassOptions& c) { c.tau_3d = -0.1; }), HasSubstr("Class.bus.tau_3d"));
  EXPECT_THAT(with([](ClassOptions& c) { c.point_ratio = 0; }), HasSubstr("Class.bus.point_ratio"));
  EXPECT_THAT(with([](ClassOptions& c) { c.length_m = 0; }), HasSubstr("Class.bus.length"));
  EXPECT_THAT(with([](ClassOptions& c) { c.width_m = NAN; }), HasSubstr("Class.bus.width"));
  EXPECT_THAT(with([](ClassOptions& c) { c.decoder.clear(); }), HasSubstr("Class.bus.decoder"));
  EXPECT_THAT(with([](ClassOptions& c) { c.min_points_create = 10; }),
              HasSubstr("Class.bus.min_points_create"));
  EXPECT_THAT(with([](ClassOptions& c) { c.min_points_associate = -1; }),
              HasSubstr("Class.bus.min_points_associate"));
  EXPECT_THAT(with([](ClassOptions& c) { c.k_surface = -1.0; }), HasSubstr("Class.bus.k_surface"));
  EXPECT_THAT(with([](ClassOptions& c) { c.name = "bus.x"; }), HasSubstr("bus.x"));

  ObjectsOptions o;
  o.fixed_radius_m = 0;
  EXPECT_THAT(CheckError(o), HasSubstr("Objects.fixed_radius"));
  o = ObjectsOptions{};
  o.classes.push_back(o.classes[0]);
  EXPECT_THAT(CheckError(o), HasSubstr("'car' is listed twice"));
  o = ObjectsOptions{};
  o.classes.clear();
  EXPECT_THAT(CheckError(o), HasSubstr("Objects.classes"));
  o.enabled = false;
  EXPECT_EQ(CheckError(o), "(no error)");
}

TEST(ObjectsOptions, ModeNamesRoundTrip) {
  for (auto m : {MatchingMode::kGlobalGreedy, MatchingMode::kPerBoxBest}) {
    EXPECT_EQ(ParseMatchingMode(ToString(m)), m);
  }
  for (auto m : {AssociationMode::kClassRadius, AssociationMode::kFixedRadius}) {
    EXPECT_EQ(ParseAssociationMode(ToString(m)), m);
  }
  EXPECT_FALSE(ParseMatchingMode("greedy"));
  EXPECT_FALSE(ParseAssociationMode("5m"));
  EXPECT_TRUE(IsValidClassName("traffic_cone2"));
  EXPECT_FALSE(IsValidClassName(""));
  EXPECT_FALSE(IsValidClassName("a.b"));
  EXPECT_FALSE(IsValidClassName("a b"));
}

TEST(ClassRegistry, LooksUpThresholdsAndRadii) {
  const ClassRegistry registry(ShippedOptions());
  EXPECT_EQ(registry.Names(), (std::vector<std::string>{"car", "bus", "motorcycle", "pedestrian"}));
  EXPECT_TRUE(registry.Has("bus"));
  EXPECT_FALSE(registry.Has("truck"));
  EXPECT_EQ(registry.Find("truck"), nullptr);
  EXPECT_NEAR(registry.AssociationRadius("bus"), std::hypot(11.17, 2.52), 1e-12);
  EXPECT_EQ(registry.PointRatio("pedestrian"), 0.3);
  EXPECT_THROW(registry.Get("truck"), std::out_of_range);
  try {
    registry.AssociationRadius("truck");
    FAIL();
  } catch (const std::out_of_range& e) {
    EXPECT_THAT(e.what(), HasSubstr("'truck'"));
    EXPECT_THAT(e.what(), HasSubstr("car, bus, motorcycle, pedestrian"));
  }

  ObjectsOptions fixed = ShippedOptions();
  fixed.association = AssociationMode::kFixedRadius;
  const ClassRegistry ablation(fixed);
  EXPECT_EQ(ablation.AssociationRadius("bus"), 5.0);
  EXPECT_EQ(ablation.AssociationRadius("pedestrian"), 5.0);
}

TEST(ClassRegistry, FiltersDetectionsByClassThresholds) {
  ObjectsOptions o = ShippedOptions();
  o.classes[0].tau_2d = 0.7;  // car
  o.classes[0].tau_3d = 0.6;
  const ClassRegistry registry(o);
  detect::Detection2D d2;
  d2.cls = "car";
  d2.score = 0.69;
  EXPECT_FALSE(registry.Passes(d2));
  d2.score = 0.7;
  EXPECT_TRUE(registry.Passes(d2));
  d2.cls = "pedestrian";
  d2.score = 0.5;
  EXPECT_TRUE(registry.Passes(d2));
  d2.cls = "truck";
  d2.score = 1.0;
  EXPECT_FALSE(registry.Passes(d2));  // no decoder, no candidate
  detect::Detection3D d3;
  d3.cls = "car";
  d3.score = 0.59;
  EXPECT_FALSE(registry.Passes(d3));
  d3.score = 0.6;
  EXPECT_TRUE(registry.Passes(d3));
}

TEST(ClassRegistry, LoadsEachShippedDecoderOnceOnFirstUse) {
  const ClassRegistry registry(ShippedOptions());
  EXPECT_FALSE(registry.DecoderLoaded("car"));
  const auto car = registry.Decoder("car");
  ASSERT_NE(car, nullptr);
  EXPECT_EQ(car->class_name(), "car");
  EXPECT_TRUE(registry.DecoderLoaded("car"));
  EXPECT_FALSE(registry.DecoderLoaded("bus"));
  EXPECT_EQ(registry.Decoder("car").get(), car.get());  // the same object, not reloaded
  for (const auto& name : registry.Names()) EXPECT_EQ(registry.Decoder(name)->class_name(), name);
}

TEST(ClassRegistry, ConcurrentFirstUseLoadsOnce) {
  const ClassRegistry registry(ShippedOptions());
  std::vector<const shape::SdfDecoder*> seen(8, nullptr);
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&, t] {
      const char* cls = t % 2 == 0 ? "pedestrian" : "motorcycle";
      seen[t] = registry.Decoder(cls).get();
    });
  }
  for (auto& th : threads) th.join();
  for (int t = 2; t < 8; ++t) EXPECT_EQ(seen[t], seen[t % 2]) << t;
  EXPECT_NE(seen[0], seen[1]);
}

TEST(ClassRegistry, MissingDecoderNamesClassAndPath) {
  testing::TempDir dir;
  ObjectsOptions o;
  o.decoder_dir = dir.path().string();
  ClassOptions truck;
  truck.name = "truck";
  truck.decoder = "trucks/truck.dsdf";
  truck.length_m = 8.0;
  truck.width_m = 2.5;
  o.classes.push_back(truck);
  const ClassRegistry registry(o);
  EXPECT_EQ(registry.DecoderPath("truck"), dir.path() / "trucks/truck.dsdf");
  try {
    registry.Decoder("truck");
    FAIL();
  } catch (const core::InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("class 'truck'"));
    EXPECT_THAT(e.what(), HasSubstr((dir.path() / "trucks/truck.dsdf").string()));
    EXPECT_THAT(e.what(), HasSubstr("Class.truck.decoder"));
    EXPECT_THAT(e.what(), HasSubstr("not found"));
  }
  EXPECT_FALSE(registry.DecoderLoaded("truck"));

  // A broken file: the parser's reason, still naming the class.
  std::filesystem::create_directories(dir / "trucks");
  std::ofstream(dir / "trucks/truck.dsdf") << "not a decoder";
  try {
    registry.Decoder("truck");
    FAIL();
  } catch (const core::InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("class 'truck'"));
  }

  // Adding a class = a block + a decoder file: once the file is there, it loads.
  shape::DecoderArchitecture arch;
  arch.code_size = 4;
  arch.hidden_layers = 2;
  arch.width = 16;
  arch.reinject_layers = {};
  shape::SdfDecoder::Random(arch, 7).Save(dir / "trucks/truck.dsdf");
  EXPECT_EQ(registry.Decoder("truck")->code_size(), 4);
}

TEST(ClassRegistry, OptimizerOptionsApplyTheClassWeights) {
  ObjectsOptions o = ShippedOptions();
  o.classes[1].k_surface = 42.0;  // bus
  o.classes[1].k_code = 0.5;
  const ClassRegistry registry(o);
  const auto bus_default = shape::DefaultShapeOptimizerOptions(*registry.Decoder("bus"));
  const auto bus = registry.OptimizerOptions("bus");
  EXPECT_EQ(bus.k_surface, 42.0);
  EXPECT_EQ(bus.k_code, 0.5);
  EXPECT_EQ(bus.k_render, bus_default.k_render);  // not overridden
  EXPECT_EQ(bus.render.residual_clamp_m, bus_default.render.residual_clamp_m);
  const auto car = registry.OptimizerOptions("car");
  const auto car_default = shape::DefaultShapeOptimizerOptions(*registry.Decoder("car"));
  EXPECT_EQ(car.k_surface, car_default.k_surface);
  EXPECT_EQ(car.k_code, car_default.k_code);
}

TEST(ClassRegistry, SetDecoderNeedsNoFile) {
  ObjectsOptions o;
  o.decoder_dir = "/nonexistent";
  ClassRegistry registry(o);
  shape::DecoderArchitecture arch;
  arch.code_size = 3;
  arch.hidden_layers = 1;
  arch.width = 8;
  arch.reinject_layers = {};
  registry.SetDecoder("car", shape::SdfDecoder::Random(arch, 1));
  EXPECT_TRUE(registry.DecoderLoaded("car"));
  EXPECT_EQ(registry.Decoder("car")->code_size(), 3);
  EXPECT_THROW(registry.Decoder("bus"), core::InputError);
}

}  // namespace
}  // namespace dspslam::objects
