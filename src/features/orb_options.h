#pragma once
// ORB extraction settings, from the `ORBextractor.*` keys of an ORB-SLAM3 settings file.
namespace dspslam::features {

struct OrbOptions {
  int num_features = 2000;      ///< features per image (ORBextractor.nFeatures)
  double scale_factor = 1.2;    ///< scale between pyramid levels (ORBextractor.scaleFactor)
  int num_levels = 8;           ///< pyramid levels (ORBextractor.nLevels)
  int ini_fast_threshold = 20;  ///< FAST threshold tried first (ORBextractor.iniThFAST)
  int min_fast_threshold =
      7;  ///< FAST threshold in cells with too few corners (ORBextractor.minThFAST)

  /// Throws std::invalid_argument naming the field when a value is out of range.
  void Check() const;
};

}  // namespace dspslam::features
