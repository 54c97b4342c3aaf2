// `dspslam sim --preset NAME [--seed N] --out DIR [options]`: writes a synthetic sequence with
// full ground truth (docs/simulator.md).
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <iostream>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
#include "core/error.h"
#include "progress.h"
#include "sim/presets.h"
#include "sim/simulator.h"

namespace dspslam::cli {
namespace {

struct SimArgs {
  std::string preset = "demo";
  uint64_t seed = 1;
  std::string out;
  double duration_s = -1.0;
  int threads = -1;
  bool overwrite = false;
  bool no_lidar = false;
  bool quiet = false;
  bool list_options = false;
  bool list_presets = false;
  int realism = -1;
  std::vector<std::string> set;
};

std::string ProgressText(const sim::SimProgress& p) {
  const int done = p.frames_done + p.scans_done, total = p.frames_total + p.scans_total;
  const int width = 30;
  const int fill = static_cast<int>(static_cast<double>(done) / total * width);
  const double fps = p.elapsed_s > 0 ? p.frames_done / p.elapsed_s : 0.0;
  const double eta = done > 0 ? p.elapsed_s * (total - done) / done : 0.0;
  return fmt::format("[{}{}] {:5.1f}%  frames {}/{}  scans {}/{}  {:.1f} frames/s  eta {:.0f} s",
                     std::string(fill, '#'), std::string(width - fill, '.'), 100.0 * done / total,
                     p.frames_done, p.frames_total, p.scans_done, p.scans_total, fps, eta);
}

void RunSim(const SimArgs& args) {
  if (args.list_presets) {
    for (const std::string& n : sim::PresetNames()) {
      std::cout << n << std::string(10 - n.size(), ' ') << sim::PresetDescription(n) << "\n";
    }
    return;
  }
  sim::SimOptions options = sim::MakePreset(args.preset, args.seed);
  if (args.realism >= 0) sim::ApplyRealism(&options, args.realism);
  if (args.duration_s >= 0)
    sim::SetSimOption(&options, "duration_s", std::to_string(args.duration_s));
  if (args.threads >= 0) options.threads = args.threads;
  if (args.overwrite) options.output.overwrite = true;
  if (args.no_lidar) options.lidar.enabled = false;
  for (const std::string& kv : args.set) {
    const auto eq = kv.find('=');
    if (eq == std::string::npos || eq == 0) {
      core::ThrowInputError("--set " + kv, "expected NAME=VALUE (see --list-options)");
    }
    sim::SetSimOption(&options, kv.substr(0, eq), kv.substr(eq + 1));
  }
  if (args.list_options) {
    std::cout << sim::FormatSimOptions(options);
    return;
  }
  if (args.out.empty())
    core::ThrowInputError("--out", "required: the folder to write the sequence to");
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    throw core::InputError(e.what());
  }
  std::unique_ptr<sim::Simulator> simulator;
  try {
    simulator = std::make_unique<sim::Simulator>(options);
  } catch (const std::invalid_argument& e) {
    throw core::InputError(e.what());
  }
  ProgressLine line;
  sim::ProgressCallback progress;
  if (!args.quiet) {
    progress = [&line](const sim::SimProgress& p) {
      const int done = p.frames_done + p.scans_done, total = p.frames_total + p.scans_total;
      if (total > 0) line.Update(ProgressText(p), done == total);
    };
  }
  const sim::SimSummary s = simulator->Run(args.out, progress);
  std::printf("wrote %s\n", s.path.string().c_str());
  std::printf("  frames %d, scans %d, objects %d (seen %d, within 30 m %d), route %.0f m\n",
              s.frames, s.scans, s.objects, s.objects_seen, s.objects_near, s.route_length_m);
  std::printf("  min LiDAR points on an object within 30 m (best scan): %d\n", s.min_points_near);
  std::printf("  set-up %.2f s, generation %.2f s: %.2f camera frames/s (LiDAR included)\n",
              s.setup_s, s.run_s, s.frames_per_s);
}

}  // namespace

void AddSimCommand(CLI::App& app) {
  auto args = std::make_shared<SimArgs>();
  CLI::App* cmd = app.add_subcommand(
      "sim", "Write a synthetic sequence (camera, LiDAR, ground truth, detections) from a preset");
  std::string presets;
  for (const std::string& n : sim::PresetNames()) presets += (presets.empty() ? "" : ", ") + n;
  cmd->add_option("--preset", args->preset, "preset: " + presets)->capture_default_str();
  cmd->add_option("--seed", args->seed, "random seed (same seed, same bytes)")
      ->capture_default_str();
  cmd->add_option("--out", args->out, "output folder (the generic sequence format)");
  cmd->add_option("--duration", args->duration_s, "seconds of driving (0: the whole route)")
      ->check(CLI::Range(0.0, 3600.0));
  cmd->add_option("--threads", args->threads, "worker threads (0: all cores)")
      ->check(CLI::Range(0, 1024));
  cmd->add_flag("--overwrite", args->overwrite, "replace an existing output folder");
  cmd->add_flag("--no-lidar", args->no_lidar, "camera only");
  cmd->add_flag("--quiet", args->quiet, "no progress bar");
  cmd->add_option("--realism", args->realism,
                  "sensor imperfections: 0 the ideal world, 1 a typical automotive rig, 2 a poor "
                  "one (before --set, which can change single ones; docs/simulator.md)")
      ->check(CLI::Range(0, 2));
  cmd->add_option("--set", args->set, "NAME=VALUE, any option of --list-options (repeatable)");
  cmd->add_flag("--list-options", args->list_options,
                "print every option with its value and range");
  cmd->add_flag("--list-presets", args->list_presets, "print the presets");
  cmd->callback([args] { RunSim(*args); });
}

}  // namespace dspslam::cli
