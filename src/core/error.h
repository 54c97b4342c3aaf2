#pragma once
// Errors of the whole project (DESIGN §5): bad input at the edge (files, settings, CLI) throws
// InputError with a message naming the file and field; expected failures inside the library
// return std::optional; broken invariants throw std::logic_error.
#include <stdexcept>
#include <string>

namespace dspslam::core {

/// Bad input from outside the program: a file, a settings key, a command-line value.
/// The message names where the problem is (file, line or key) and what was expected.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Throws InputError("<where>: <what>") — the one format every reader uses.
[[noreturn]] void ThrowInputError(const std::string& where, const std::string& what);

/// Throws std::logic_error when an invariant is broken (a bug, not bad input).
void Require(bool condition, const char* what);

}  // namespace dspslam::core
