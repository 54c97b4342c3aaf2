// `dspslam train-decoder`: trains a class decoder (DeepSDF auto-decoder, decoder_training.h) on
// a parametric shape family or on a folder of meshes and writes a decoder file
// (docs/decoder_format.md). Same arguments and seed → byte-identical file.
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "cli_checks.h"
#include "commands.h"
#include "core/error.h"
#include "core/timing.h"
#include "progress.h"
#include "shape/decoder_training.h"
#include "shape/shape_family.h"

namespace dspslam::cli {
namespace {

struct TrainDecoderArgs {
  std::string family;
  std::string meshes;
  std::string out;
  std::string class_name;
  int shapes = 96;
  std::uint64_t seed = 0;
  std::uint64_t first_seed = 0;
  int epochs = 30;
  int layers = 0;
  int width = 0;
  int code_size = 0;
  std::vector<int> reinject;
  bool reinject_set = false;
  int samples = 12000;
  int batch_shapes = 8;
  int batch_points = 1024;
  double lr_decoder = 0.0;
  double lr_code = 0.0;
  int threads = 2;
  int heldout = 0;
  std::string command_line;
};

std::string ProgressText(const shape::TrainingProgress& p) {
  const int width = 30;
  const int filled = p.epochs > 0 ? width * p.epoch / p.epochs : width;
  std::string bar(filled, '=');
  bar.resize(width, ' ');
  return fmt::format("[{}] epoch {}/{}  loss {:.5f}  {:.0f} s", bar, p.epoch, p.epochs, p.loss,
                     p.elapsed_s);
}

void RunTrainDecoder(const TrainDecoderArgs& args) {
  if (args.family.empty() == args.meshes.empty()) {
    core::ThrowInputError("--family/--meshes", "give exactly one of --family NAME or --meshes DIR");
  }
  shape::DecoderTrainingOptions options;
  shape::DecoderArchitecture& a = options.architecture;
  if (args.layers > 0) a.hidden_layers = args.layers;
  if (args.width > 0) a.width = args.width;
  if (args.code_size > 0) a.code_size = args.code_size;
  if (args.reinject_set) {
    a.reinject_layers = args.reinject;
    a.reinject_layers.erase(std::remove(a.reinject_layers.begin(), a.reinject_layers.end(), 0),
                            a.reinject_layers.end());  // `--reinject 0` = none
  } else if (args.layers > 0) {
    a.reinject_layers = {args.layers / 2};
    if (args.layers < 2) a.reinject_layers.clear();
  }
  try {
    a.Check();
  } catch (const std::invalid_argument& e) {
    core::ThrowInputError("--layers/--width/--code-size/--reinject", e.what());
  }
  options.epochs = args.epochs;
  options.seed = args.seed;
  options.threads = args.threads;
  options.shapes_per_batch = args.batch_shapes;
  options.points_per_shape = args.batch_points;
  if (args.lr_decoder > 0.0) options.decoder_learning_rate = args.lr_decoder;
  if (args.lr_code > 0.0) options.code_learning_rate = args.lr_code;
  ProgressLine progress;
  options.on_epoch = [&progress](const shape::TrainingProgress& p) {
    progress.Update(ProgressText(p), p.epoch == p.epochs);
  };
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    core::ThrowInputError("train-decoder options", e.what());
  }
  shape::SdfSampleOptions sample_options;
  sample_options.num_samples = args.samples;

  const core::Timer timer;
  std::vector<shape::SdfSamples> data;
  std::string class_name = args.class_name;
  std::ostringstream provenance;
  provenance << "command: " << args.command_line << "\n";
  const shape::ShapeFamily* family = nullptr;
  if (!args.family.empty()) {
    family = &shape::FamilyByName(args.family);
    if (class_name.empty()) class_name = family->name();
    spdlog::info("train-decoder: sampling {} {} shapes (seeds {}…{}), {} samples each", args.shapes,
                 family->name(), args.first_seed, args.first_seed + args.shapes - 1, args.samples);
    data = shape::SampleFamilyShapes(*family, args.shapes, args.first_seed, sample_options,
                                     args.seed, args.threads);
    provenance << "data: family " << family->name() << ", parameter seeds " << args.first_seed
               << ".." << args.first_seed + args.shapes - 1 << ", " << args.samples
               << " SDF samples per shape (fine 0.003 / coarse 0.01 / wide 0.05 / uniform)";
  } else {
    if (class_name.empty()) {
      core::ThrowInputError("--class", "needed with --meshes (the class name stored in the file)");
    }
    spdlog::info("train-decoder: sampling the meshes in {}", args.meshes);
    data =
        shape::SampleMeshFolder(args.meshes, sample_options, args.seed, args.shapes, args.threads);
    provenance << "data: " << data.size() << " meshes from " << args.meshes << ", " << args.samples
               << " SDF samples per shape (ray-parity sign, 9 rays)";
  }
  spdlog::info("train-decoder: {} shapes sampled in {:.1f} s; training {} for {} epochs",
               data.size(), timer.ElapsedMs() / 1000.0, a.Describe(), options.epochs);
  const shape::DecoderTrainingResult result =
      shape::TrainDecoder(data, options, class_name, provenance.str());
  result.decoder.Save(args.out);
  std::cout << "wrote " << args.out << ": class " << class_name << ", " << a.Describe() << ", "
            << a.NumParameters() << " parameters, final loss " << result.final_loss << ", "
            << "training " << result.time_s << " s, total " << timer.ElapsedMs() / 1000.0 << " s\n";
  if (args.heldout > 0) {
    if (family == nullptr) {
      core::ThrowInputError("--heldout", "needs --family (held-out shapes come from it)");
    }
    shape::HeldOutOptions held;
    held.shapes = args.heldout;
    held.samples = sample_options;
    held.threads = args.threads;
    const shape::HeldOutReport report = shape::EvaluateHeldOut(result.decoder, *family, held);
    for (const shape::HeldOutShape& s : report.shapes) {
      std::cout << "  held-out seed " << s.seed << ": chamfer " << s.chamfer_m * 100.0
                << " cm = " << s.chamfer_percent << " % of the diagonal, F-score " << s.fscore
                << ", fit loss " << s.fit_loss << "\n";
    }
    std::cout << "held-out full-view fit: median chamfer " << report.median_chamfer_percent
              << " % of the box diagonal (max " << report.max_chamfer_percent
              << " %), median F-score " << report.median_fscore << "\n";
  }
}

}  // namespace

void AddTrainDecoderCommand(CLI::App& app) {
  auto args = std::make_shared<TrainDecoderArgs>();
  CLI::App* cmd = app.add_subcommand(
      "train-decoder",
      "Train a class decoder (DeepSDF auto-decoder) on a shape family or a folder of meshes");
  cmd->add_option("--family", args->family, "shape family: car, bus, motorcycle, pedestrian");
  cmd->add_option("--meshes", args->meshes,
                  "folder of .ply/.obj meshes in the object frame (x forward, y left, z up)");
  cmd->add_option("--out", args->out, "decoder file to write (.dsdf)")->required();
  cmd->add_option("--class", args->class_name, "class name stored in the file (default: family)");
  cmd->add_option("--shapes", args->shapes, "training shapes (family) / max meshes (0 = all)")
      ->capture_default_str()
      ->check(NonNegative());
  cmd->add_option("--seed", args->seed, "seed of samples, weights, codes and batches")
      ->capture_default_str();
  cmd->add_option("--first-seed", args->first_seed, "parameter seed of the first family shape")
      ->capture_default_str();
  cmd->add_option("--epochs", args->epochs, "passes over all samples")
      ->capture_default_str()
      ->check(Positive());
  cmd->add_option("--layers", args->layers, "hidden layers (default: shipped architecture)")
      ->check(Positive());
  cmd->add_option("--width", args->width, "units per hidden layer")->check(Positive());
  cmd->add_option("--code-size", args->code_size, "shape code length")->check(Positive());
  cmd->add_option("--reinject", args->reinject,
                  "hidden layers re-fed with [z, x] (default: layers / 2; 0 = none)")
      ->each([args](const std::string&) { args->reinject_set = true; });
  cmd->add_option("--samples-per-shape", args->samples, "SDF samples per shape")
      ->capture_default_str()
      ->check(Positive());
  cmd->add_option("--batch-shapes", args->batch_shapes, "shapes per mini-batch")
      ->capture_default_str()
      ->check(Positive());
  cmd->add_option("--batch-points", args->batch_points, "samples per shape per mini-batch")
      ->capture_default_str()
      ->check(Positive());
  cmd->add_option("--lr-decoder", args->lr_decoder, "Adam step of the weights (default 1e-3)")
      ->check(Positive());
  cmd->add_option("--lr-code", args->lr_code, "Adam step of the codes (default 3e-3)")
      ->check(Positive());
  cmd->add_option("--threads", args->threads, "worker threads (the result does not depend on it)")
      ->capture_default_str()
      ->check(Positive());
  cmd->add_option("--heldout", args->heldout,
                  "then fit N held-out family shapes (seeds 1000000…) and print the Chamfer")
      ->capture_default_str();
  cmd->callback([args, cmd] {
    std::ostringstream line;
    line << "dspslam train-decoder";
    for (const auto* option : cmd->get_options()) {
      const std::string name = option->get_name();
      // Options that do not change the file stay out of its provenance.
      if (option->count() == 0 || name == "--help" || name == "--out" || name == "--threads" ||
          name == "--heldout") {
        continue;
      }
      line << " " << option->get_name();
      for (const std::string& value : option->results()) line << " " << value;
    }
    args->command_line = line.str();
    RunTrainDecoder(*args);
  });
}

}  // namespace dspslam::cli
