#include "objects/class_registry.h"

#include <stdexcept>
#include <system_error>
#include <utility>

#include <spdlog/spdlog.h>

#include "core/error.h"

namespace dspslam::objects {

ClassRegistry::ClassRegistry(ObjectsOptions options) : options_(std::move(options)) {
  options_.Check();
  slots_.reserve(options_.classes.size());
  for (std::size_t i = 0; i < options_.classes.size(); ++i) {
    slots_.push_back(std::make_unique<DecoderSlot>());
  }
}

ClassRegistry::ClassRegistry(ClassRegistry&&) noexcept = default;
ClassRegistry& ClassRegistry::operator=(ClassRegistry&&) noexcept = default;
ClassRegistry::~ClassRegistry() = default;

std::vector<std::string> ClassRegistry::Names() const {
  std::vector<std::string> names;
  names.reserve(options_.classes.size());
  for (const auto& c : options_.classes) names.push_back(c.name);
  return names;
}

int ClassRegistry::Index(std::string_view cls) const {
  for (std::size_t i = 0; i < options_.classes.size(); ++i) {
    if (options_.classes[i].name == cls) return static_cast<int>(i);
  }
  return -1;
}

int ClassRegistry::IndexOrThrow(std::string_view cls) const {
  const int i = Index(cls);
  if (i < 0) {
    std::string known;
    for (const auto& c : options_.classes) known += (known.empty() ? "" : ", ") + c.name;
    throw std::out_of_range("unknown object class '" + std::string(cls) + "' (known: " + known +
                            "; add a Class." + std::string(cls) +
                            ".* block and a decoder file to support it)");
  }
  return i;
}

const ClassOptions* ClassRegistry::Find(std::string_view cls) const {
  const int i = Index(cls);
  return i < 0 ? nullptr : &options_.classes[i];
}

const ClassOptions& ClassRegistry::Get(std::string_view cls) const {
  return options_.classes[IndexOrThrow(cls)];
}

double ClassRegistry::AssociationRadius(std::string_view cls) const {
  const ClassOptions& c = Get(cls);
  return options_.association == AssociationMode::kClassRadius ? c.AssociationRadius()
                                                               : options_.fixed_radius_m;
}

double ClassRegistry::PointRatio(std::string_view cls) const { return Get(cls).point_ratio; }

bool ClassRegistry::Passes(const detect::Detection2D& detection) const {
  const ClassOptions* c = Find(detection.cls);
  return c != nullptr && detection.score >= c->tau_2d;
}

bool ClassRegistry::Passes(const detect::Detection3D& detection) const {
  const ClassOptions* c = Find(detection.cls);
  return c != nullptr && detection.score >= c->tau_3d;
}

std::filesystem::path ClassRegistry::DecoderPath(std::string_view cls) const {
  const std::filesystem::path file = Get(cls).decoder;
  if (file.is_absolute() || options_.decoder_dir.empty()) return file;
  return std::filesystem::path(options_.decoder_dir) / file;
}

std::shared_ptr<const shape::SdfDecoder> ClassRegistry::Decoder(std::string_view cls) const {
  const int i = IndexOrThrow(cls);
  DecoderSlot& slot = *slots_[i];
  std::lock_guard<std::mutex> lock(slot.mutex);
  if (slot.decoder) return slot.decoder;

  const ClassOptions& c = options_.classes[i];
  const std::filesystem::path path = DecoderPath(cls);
  const std::string where = "class '" + c.name + "': decoder file '" + path.string() + "'";
  const std::string key = " (Class." + c.name + ".decoder" +
                          (path.is_absolute() || options_.decoder_dir.empty()
                               ? std::string(", relative to the working directory")
                               : ", relative to Objects.decoder_dir") +
                          ")";
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    core::ThrowInputError(where, "not found" + key);
  }
  try {
    slot.decoder = std::make_shared<const shape::SdfDecoder>(shape::SdfDecoder::Load(path));
  } catch (const core::InputError& e) {
    core::ThrowInputError(where + key, e.what());
  }
  if (slot.decoder->class_name() != c.name) {
    // Legitimate (a car decoder reused for vans), but usually a wrong path.
    spdlog::warn("{}: the file is a decoder of class '{}'", where, slot.decoder->class_name());
  }
  spdlog::debug("{}: loaded ({})", where, slot.decoder->architecture().Describe());
  return slot.decoder;
}

bool ClassRegistry::DecoderLoaded(std::string_view cls) const {
  DecoderSlot& slot = *slots_[IndexOrThrow(cls)];
  std::lock_guard<std::mutex> lock(slot.mutex);
  return slot.decoder != nullptr;
}

void ClassRegistry::SetDecoder(std::string_view cls, shape::SdfDecoder decoder) {
  DecoderSlot& slot = *slots_[IndexOrThrow(cls)];
  auto shared = std::make_shared<const shape::SdfDecoder>(std::move(decoder));
  std::lock_guard<std::mutex> lock(slot.mutex);
  slot.decoder = std::move(shared);
}

shape::ShapeOptimizerOptions ClassRegistry::OptimizerOptions(std::string_view cls) const {
  const ClassOptions& c = Get(cls);
  shape::ShapeOptimizerOptions o = shape::DefaultShapeOptimizerOptions(*Decoder(cls));
  if (c.k_render) o.k_render = *c.k_render;
  if (c.k_surface) o.k_surface = *c.k_surface;
  if (c.k_code) o.k_code = *c.k_code;
  return o;
}

}  // namespace dspslam::objects
