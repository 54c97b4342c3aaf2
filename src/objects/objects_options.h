#pragma once
// Options of the object layer (DESIGN §6: `Objects.*` and one `Class.<name>.*` block per class;
// docs/objects.md lists the keys and the default class table).
//
// Per class: the decoder G_c, the confidence thresholds τ_c,2D and τ_c,3D (paper, "Object
// Candidate Generation"), the point-ratio threshold of the 2D–3D matching (Alg. 1 line 3,
// Eq. 2), the mean ground-plane footprint l_c × w_c that gives the association radius
// r_c = sqrt(l_c² + w_c²) (paper, "Class-Aware Map Association"), DSP-SLAM's point counts to
// associate / create (REFERENCE §5) and optional overrides of the shape optimiser's weights.
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "detect/lidar_detector.h"

namespace dspslam::objects {

/// One object class.
struct ClassOptions {
  std::string name;          ///< class label as the detectors emit it ("car"); [A-Za-z0-9_]+
  std::string decoder;       ///< decoder file (docs/decoder_format.md); relative: to decoder_dir
  double tau_2d = 0.5;       ///< τ_c,2D: 2D detections with a lower score are dropped
  double tau_3d = 0.5;       ///< τ_c,3D: 3D detections with a lower score are dropped
  double point_ratio = 0.5;  ///< 2D–3D match accepted if ≥ this share of points is in the mask
  double length_m = 0.0;     ///< l_c, mean footprint length (m), > 0
  double width_m = 0.0;      ///< w_c, mean footprint width (m), > 0
  int min_points_associate = 25;  ///< fewer LiDAR points: the candidate is dropped (REFERENCE §5)
  int min_points_create = 50;     ///< fewer: may update an object but not create one
  // Shape optimiser weight overrides (shape_optimizer.h); unset = the class's default from
  // shape::DefaultShapeOptimizerOptions(decoder).
  std::optional<double> k_render;   ///< k1, render term weight, ≥ 0
  std::optional<double> k_surface;  ///< k2, surface term weight, ≥ 0
  std::optional<double> k_code;     ///< k3, code prior weight, ≥ 0

  /// r_c = sqrt(l_c² + w_c²): the footprint diagonal, the class's association radius.
  double AssociationRadius() const;
  /// Throws std::invalid_argument("Class.<name>.<field>: ...") naming the field.
  void Check() const;

  bool operator==(const ClassOptions&) const = default;
};

/// How the 2D–3D matching pairs 3D boxes with masks.
enum class MatchingMode {
  kGlobalGreedy,  ///< the paper's class-consistent one-to-one global greedy (Alg. 1 line 3)
  kPerBoxBest,    ///< DSP-SLAM baseline for the ablation: each box its best mask, any class
};

/// Which radius the map association uses.
enum class AssociationMode {
  kClassRadius,  ///< r_c per class (the paper)
  kFixedRadius,  ///< one radius for every class (DSP-SLAM baseline, 5 m; for the ablation)
};

struct ObjectsOptions {
  bool enabled = true;      ///< false: no object layer, SLAM only
  std::string decoder_dir;  ///< folder relative decoder paths resolve against; "" = working dir
  std::vector<ClassOptions> classes = DefaultClasses();         ///< the known classes, in order
  MatchingMode matching = MatchingMode::kGlobalGreedy;          ///< 2D–3D matching method
  AssociationMode association = AssociationMode::kClassRadius;  ///< map association radius
  double fixed_radius_m = 5.0;  ///< the radius of kFixedRadius (DSP-SLAM: 5 m), > 0
  bool second_pass = true;      ///< second association pass over the whole map before creating
  /// Which side traffic keeps to: the classical detector's front / back of the vehicles it
  /// finds (detect::LidarDetectorOptions::traffic_side). Objects.traffic_side: "right", "left"
  /// or "none".
  detect::TrafficSide traffic_side = detect::TrafficSide::kRight;

  /// The class called `name`, or nullptr.
  const ClassOptions* FindClass(std::string_view name) const;
  /// Throws std::invalid_argument naming the field (Objects.<field> or Class.<name>.<field>):
  /// every class valid, names unique.
  void Check() const;

  /// car, bus, motorcycle, pedestrian with the shipped decoders models/<class>.dsdf and the
  /// footprints of the shape families' mean boxes (docs/objects.md has the table).
  static std::vector<ClassOptions> DefaultClasses();
  /// The built-in class called `name` (one of DefaultClasses()), or nullopt.
  static std::optional<ClassOptions> DefaultClass(std::string_view name);

  bool operator==(const ObjectsOptions&) const = default;
};

/// "global_greedy" / "per_box_best" and "class_radius" / "fixed_radius" (the settings values).
std::string_view ToString(MatchingMode mode);
std::string_view ToString(AssociationMode mode);
/// The inverse; nullopt for an unknown name.
std::optional<MatchingMode> ParseMatchingMode(std::string_view name);
std::optional<AssociationMode> ParseAssociationMode(std::string_view name);
/// True for a valid class name: non-empty, only ASCII letters, digits and '_' (it is part of the
/// settings keys Class.<name>.*).
bool IsValidClassName(std::string_view name);

}  // namespace dspslam::objects
