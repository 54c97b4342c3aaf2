#include "core/error.h"

namespace dspslam::core {

void ThrowInputError(const std::string& where, const std::string& what) {
  throw InputError(where + ": " + what);
}

void Require(bool condition, const char* what) {
  if (!condition) throw std::logic_error(std::string("invariant broken: ") + what);
}

}  // namespace dspslam::core
