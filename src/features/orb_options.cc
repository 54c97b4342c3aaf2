#include "features/orb_options.h"

#include <stdexcept>
#include <string>

namespace dspslam::features {

void OrbOptions::Check() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("ORBextractor: " + what); };
  if (num_features <= 0) fail("nFeatures must be > 0");
  if (!(scale_factor > 1.0)) fail("scaleFactor must be > 1");
  if (num_levels < 1) fail("nLevels must be >= 1");
  if (min_fast_threshold <= 0 || ini_fast_threshold < min_fast_threshold) {
    fail("need 0 < minThFAST <= iniThFAST");
  }
}

}  // namespace dspslam::features
