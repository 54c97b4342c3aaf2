#pragma once
// Range checks for command-line values with a message a user reads ("must be > 0, got -5"),
// in place of CLI11's PositiveNumber / NonNegativeNumber, whose message prints the largest
// double in full.
#include <CLI/CLI.hpp>

#include <string>

namespace dspslam::cli {

/// A number > 0.
inline CLI::Validator Positive() {
  return CLI::Validator(
      [](std::string& value) -> std::string {
        double v = 0;
        if (!CLI::detail::lexical_cast(value, v)) return "expected a number, got " + value;
        return v > 0 ? std::string() : "must be > 0, got " + value;
      },
      "> 0");
}

/// A number >= 0.
inline CLI::Validator NonNegative() {
  return CLI::Validator(
      [](std::string& value) -> std::string {
        double v = 0;
        if (!CLI::detail::lexical_cast(value, v)) return "expected a number, got " + value;
        return v >= 0 ? std::string() : "must be >= 0, got " + value;
      },
      ">= 0");
}

}  // namespace dspslam::cli
