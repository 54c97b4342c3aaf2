#include "objects/objects_options.h"

#include <cmath>
#include <set>
#include <sstream>
#include <stdexcept>

namespace dspslam::objects {
namespace {

std::string Num(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

// The built-in classes. Footprints: the mean boxes of the shape families over seeds 0 … 31
// (models/README.md, "family mean box"), i.e. the shapes the shipped decoders were trained on.
// Point ratios: 0.5 for the box-like classes; 0.3 for the thin ones, whose 3D boxes hold many
// LiDAR points that project beside the mask (between the legs, around the handlebar, the
// ground under the box). Confidence thresholds: 0.5, the usual cut; tune them per detector.
ClassOptions MakeClass(const char* name, double length, double width, double point_ratio) {
  ClassOptions c;
  c.name = name;
  c.decoder = std::string("models/") + name + ".dsdf";
  c.length_m = length;
  c.width_m = width;
  c.point_ratio = point_ratio;
  return c;
}

}  // namespace

double ClassOptions::AssociationRadius() const { return std::hypot(length_m, width_m); }

void ClassOptions::Check() const {
  const std::string where = "Class." + name + ".";
  auto fail = [&](const std::string& field, const std::string& what) {
    throw std::invalid_argument(where + field + ": " + what);
  };
  if (!IsValidClassName(name)) {
    throw std::invalid_argument("Class name '" + name +
                                "': expected letters, digits or '_' (non-empty)");
  }
  if (decoder.empty()) fail("decoder", "a decoder file is required");
  auto unit = [&](const char* field, double v) {
    if (!(v >= 0.0 && v <= 1.0)) fail(field, "got " + Num(v) + ", expected a value in [0, 1]");
  };
  unit("tau_2d", tau_2d);
  unit("tau_3d", tau_3d);
  // Eq. 3 stops at scores > 0, so a ratio of 0 would accept nothing more than one of 1e-300.
  if (!(point_ratio > 0.0 && point_ratio <= 1.0)) {
    fail("point_ratio", "got " + Num(point_ratio) + ", expected a value in (0, 1]");
  }
  if (!(length_m > 0.0 && std::isfinite(length_m))) {
    fail("length", "got " + Num(length_m) + ", expected a footprint length > 0 (m)");
  }
  if (!(width_m > 0.0 && std::isfinite(width_m))) {
    fail("width", "got " + Num(width_m) + ", expected a footprint width > 0 (m)");
  }
  if (min_points_associate < 0) {
    fail("min_points_associate",
         "got " + std::to_string(min_points_associate) + ", expected an integer >= 0");
  }
  if (min_points_create < min_points_associate) {
    fail("min_points_create", "got " + std::to_string(min_points_create) +
                                  ", expected an integer >= min_points_associate (" +
                                  std::to_string(min_points_associate) + ")");
  }
  auto weight = [&](const char* field, const std::optional<double>& v) {
    if (v && !(*v >= 0.0 && std::isfinite(*v))) {
      fail(field, "got " + Num(*v) + ", expected a weight >= 0");
    }
  };
  weight("k_render", k_render);
  weight("k_surface", k_surface);
  weight("k_code", k_code);
}

const ClassOptions* ObjectsOptions::FindClass(std::string_view name) const {
  for (const auto& c : classes) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

void ObjectsOptions::Check() const {
  if (!(fixed_radius_m > 0.0 && std::isfinite(fixed_radius_m))) {
    throw std::invalid_argument("Objects.fixed_radius: got " + Num(fixed_radius_m) +
                                ", expected a radius > 0 (m)");
  }
  if (enabled && classes.empty()) {
    throw std::invalid_argument("Objects.classes: the object layer is enabled but has no class");
  }
  std::set<std::string> names;
  for (const auto& c : classes) {
    c.Check();
    if (!names.insert(c.name).second) {
      throw std::invalid_argument("Objects.classes: class '" + c.name + "' is listed twice");
    }
  }
}

std::vector<ClassOptions> ObjectsOptions::DefaultClasses() {
  // DSP-SLAM's 25 / 50 points to associate / create were set for cars; a pedestrian's LiDAR
  // footprint is a tenth of a car's (simulated demo: median 43 points per 3D detection, most
  // below 50), so the thin classes get thresholds in proportion.
  ClassOptions motorcycle = MakeClass("motorcycle", 2.07, 0.73, 0.3);
  motorcycle.min_points_associate = 15;
  motorcycle.min_points_create = 30;
  ClassOptions pedestrian = MakeClass("pedestrian", 0.63, 0.44, 0.3);
  pedestrian.min_points_associate = 10;
  pedestrian.min_points_create = 20;
  return {MakeClass("car", 4.56, 1.83, 0.5), MakeClass("bus", 11.17, 2.52, 0.5), motorcycle,
          pedestrian};
}

std::optional<ClassOptions> ObjectsOptions::DefaultClass(std::string_view name) {
  for (auto& c : DefaultClasses()) {
    if (c.name == name) return c;
  }
  return std::nullopt;
}

std::string_view ToString(MatchingMode mode) {
  return mode == MatchingMode::kGlobalGreedy ? "global_greedy" : "per_box_best";
}

std::string_view ToString(AssociationMode mode) {
  return mode == AssociationMode::kClassRadius ? "class_radius" : "fixed_radius";
}

std::optional<MatchingMode> ParseMatchingMode(std::string_view name) {
  if (name == "global_greedy") return MatchingMode::kGlobalGreedy;
  if (name == "per_box_best") return MatchingMode::kPerBoxBest;
  return std::nullopt;
}

std::optional<AssociationMode> ParseAssociationMode(std::string_view name) {
  if (name == "class_radius") return AssociationMode::kClassRadius;
  if (name == "fixed_radius") return AssociationMode::kFixedRadius;
  return std::nullopt;
}

bool IsValidClassName(std::string_view name) {
  if (name.empty()) return false;
  for (char ch : name) {
    const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') ||
                    (ch >= '0' && ch <= '9') || ch == '_';
    if (!ok) return false;
  }
  return true;
}

}  // namespace dspslam::objects
