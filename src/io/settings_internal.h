#pragma once
// Internal to io: the settings parser and formatter without the file handling, so that
// sequence.yaml (a settings file plus Sequence.* keys) reuses them.
#include <string>

#include "io/settings.h"
#include "io/yaml_file.h"

namespace dspslam::io::internal {

/// Parses every settings section from `yaml`, marking the keys it used.
Settings ParseSettings(YamlFile& yaml);

/// Warns (spdlog) about keys nobody used, except ORB-SLAM3 keys we deliberately ignore.
void ReportUnusedKeys(const YamlFile& yaml);

/// The file text: `%YAML:1.0` header, all settings, then `extra` (more `key: value` lines).
std::string FormatSettings(const Settings& settings, const std::string& extra = "");

}  // namespace dspslam::io::internal
