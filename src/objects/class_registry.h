#pragma once
// The object classes the system knows (paper, "Class-Specific Shape Reconstruction": one decoder
// G_c per class, picked by the class label; a new class = a Class.<name> block in the settings
// and a decoder file, nothing retrained). Built once from ObjectsOptions; answers, per class
// label, the thresholds of candidate generation (τ_c,2D, τ_c,3D, point ratio), the association
// radius (r_c or the fixed ablation radius), the decoder and the shape optimiser's options.
//
// Decoders are loaded lazily, once, on the first Decoder() call for their class, so classes that
// never appear cost nothing. Thread-safety: every const method may be called concurrently (the
// reconstruction workers ask for decoders while the front end asks for thresholds); a class's
// first load runs under that class's own lock, so loading a big decoder does not hold up the
// other classes.
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "detect/detection.h"
#include "objects/objects_options.h"
#include "shape/sdf_decoder.h"
#include "shape/shape_optimizer.h"

namespace dspslam::objects {

class ClassRegistry {
 public:
  /// Throws std::invalid_argument (options.Check()) for invalid options.
  explicit ClassRegistry(ObjectsOptions options);
  ClassRegistry(ClassRegistry&&) noexcept;
  ClassRegistry& operator=(ClassRegistry&&) noexcept;
  ~ClassRegistry();

  const ObjectsOptions& options() const { return options_; }
  /// Class names in the options' order.
  std::vector<std::string> Names() const;
  bool Has(std::string_view cls) const { return Index(cls) >= 0; }
  /// The class's options, or nullptr for an unknown label.
  const ClassOptions* Find(std::string_view cls) const;
  /// The class's options; throws std::out_of_range naming the label and the known classes.
  const ClassOptions& Get(std::string_view cls) const;

  /// The radius of the map association for this class: r_c = sqrt(l_c² + w_c²) in
  /// kClassRadius mode, options().fixed_radius_m in kFixedRadius mode. Throws as Get().
  double AssociationRadius(std::string_view cls) const;
  /// The class's point-ratio threshold of the 2D–3D matching (Eq. 2). Throws as Get().
  double PointRatio(std::string_view cls) const;
  /// Candidate filtering (paper, "Object Candidate Generation"): a known class and a score of at
  /// least τ_c,2D / τ_c,3D. Unknown labels (no decoder) never pass.
  bool Passes(const detect::Detection2D& detection) const;
  bool Passes(const detect::Detection3D& detection) const;

  /// Where the class's decoder file is: ClassOptions::decoder, relative paths joined to
  /// ObjectsOptions::decoder_dir. Throws as Get().
  std::filesystem::path DecoderPath(std::string_view cls) const;
  /// The class's decoder G_c, loaded on the first call (then shared). Throws core::InputError
  /// "class '<cls>': decoder file '<path>' ..." naming the class, the path and the settings key
  /// when the file is missing or broken (a later call tries again); std::out_of_range for an
  /// unknown class.
  std::shared_ptr<const shape::SdfDecoder> Decoder(std::string_view cls) const;
  /// True once the class's decoder is in memory (loaded or given with SetDecoder).
  bool DecoderLoaded(std::string_view cls) const;
  /// Gives the class a decoder without a file (tests, embedded models); replaces a loaded one.
  void SetDecoder(std::string_view cls, shape::SdfDecoder decoder);
  /// The shape optimiser's options for the class: shape::DefaultShapeOptimizerOptions(decoder)
  /// with the weights set in the class's options (k_render, k_surface, k_code) on top. Loads the
  /// decoder if needed (throws as Decoder()).
  shape::ShapeOptimizerOptions OptimizerOptions(std::string_view cls) const;

 private:
  struct DecoderSlot {
    std::mutex mutex;
    std::shared_ptr<const shape::SdfDecoder> decoder;
  };
  int Index(std::string_view cls) const;
  int IndexOrThrow(std::string_view cls) const;

  ObjectsOptions options_;
  std::vector<std::unique_ptr<DecoderSlot>> slots_;  ///< one per class, options_ order
};

}  // namespace dspslam::objects
