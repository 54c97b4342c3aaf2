#pragma once
// Logging goes through spdlog's default logger; the library never prints by itself.
#include <string>

namespace dspslam::core {

/// Sets the level of the default logger: "trace", "debug", "info", "warn", "error", "off".
/// Messages go to stderr so that stdout stays free for results (tables, JSON).
/// Throws InputError for an unknown level name.
void SetupLogging(const std::string& level = "info");

}  // namespace dspslam::core
