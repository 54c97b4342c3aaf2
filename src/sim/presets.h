#pragma once
// Named simulator set-ups (docs/simulator.md describes each):
//   tiny     small pinhole images + LiDAR, 2 s, every class: unit tests (a few seconds)
//   demo     pinhole 1242×375 (KITTI-like) + LiDAR, 20 s through two turns, all classes
//   fisheye  Kannala-Brandt 1024×768 with a 190° field of view + LiDAR, 15 s
//   loop     pinhole 1242×375 grey at 10 Hz + LiDAR, once around a block and past the start
//   stress   pinhole 1242×375 + LiDAR, 24 s of crowded streets (≥ 60 objects seen)
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "sim/sim_options.h"

namespace dspslam::sim {

std::vector<std::string> PresetNames();
/// One line about the preset.
std::string PresetDescription(std::string_view name);
/// The options of a preset with the given seed. Throws core::InputError("sim preset '<name>'",
/// ...) listing the known names for an unknown one.
SimOptions MakePreset(std::string_view name, uint64_t seed = 1);

}  // namespace dspslam::sim
