// `dspslam shape ...`: evaluate a class decoder on shapes with known geometry.
//   shape fit   one shape (a mesh file or a family shape), full or single view;
//   shape eval  many held-out family shapes, with medians (the "must show" numbers).
// The fitting itself lives in src/shape/shape_fit.h; this file parses, prints and writes JSON.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "cli_checks.h"
#include "commands.h"
#include "core/error.h"
#include "core/files.h"
#include "core/timing.h"
#include "shape/mesh.h"
#include "shape/sdf_decoder.h"
#include "shape/shape_family.h"
#include "shape/shape_fit.h"

namespace dspslam::cli {
namespace {

struct ShapeArgs {
  std::string decoder;
  std::string mesh;
  std::string family;
  std::uint64_t seed = 1'000'000;
  std::string view = "full";
  std::string json;
  std::string mesh_out;
  double perturb_m = 0.3;
  double perturb_yaw_deg = 10.0;
  double perturb_scale = 0.1;
  std::optional<double> yaw_deg;
  std::optional<std::uint64_t> scene_seed;
  double noise_m = 0.0;
  int beams = 32;
  int iterations = 10;
  bool no_flip = false;
  int resolution = 64;
  // eval
  int shapes = 20;
};

shape::SdfDecoder LoadDecoder(const std::string& path) {
  if (path.empty()) core::ThrowInputError("--decoder", "a decoder file is required");
  return shape::SdfDecoder::Load(path);
}

shape::ShapeFitOptions MakeOptions(const ShapeArgs& a, const shape::SdfDecoder& decoder,
                                   std::uint64_t scene_seed) {
  shape::ShapeFitOptions o;
  o.perturb_m = a.perturb_m;
  o.perturb_yaw_deg = a.perturb_yaw_deg;
  o.perturb_scale = a.perturb_scale;
  o.yaw_deg = a.yaw_deg;
  o.seed = scene_seed;
  o.view.range_noise_m = a.noise_m;
  o.view.beams = a.beams;
  o.view.mask_stride = 2;
  o.optimizer = shape::DefaultShapeOptimizerOptions(decoder);
  o.optimizer->iterations = a.iterations;
  if (a.no_flip) o.optimizer->flip_check = false;
  o.mesh_resolution = a.resolution;
  try {
    o.Check();
  } catch (const std::invalid_argument& e) {
    core::ThrowInputError("--perturb-*/--beams/--iterations/--resolution", e.what());
  }
  return o;
}

shape::ShapeFitReport RunOne(const shape::SdfDecoder& decoder, const shape::TruthShape& truth,
                             const std::string& view, const shape::ShapeFitOptions& options) {
  return view == "single" ? shape::FitSingleView(decoder, truth, options)
                          : shape::FitFullView(decoder, truth, options);
}

nlohmann::json ToJson(const shape::ShapeFitReport& r) {
  nlohmann::json j;
  j["shape"] = r.shape;
  j["view"] = r.view;
  j["diagonal_m"] = r.diagonal_m;
  j["chamfer_m"] = r.chamfer_m;
  j["chamfer_percent_of_diagonal"] = r.chamfer_percent;
  j["chamfer_placed_m"] = r.chamfer_placed_m;
  j["chamfer_placed_percent_of_diagonal"] = r.chamfer_placed_percent;
  j["fscore"] = r.fscore;
  j["fscore_threshold_m"] = r.fscore_threshold_m;
  if (r.view == "single") {
    j["translation_error_m"] = r.translation_error_m;
    j["yaw_error_deg"] = r.yaw_error_deg;
    j["scale_error"] = r.scale_error;
    j["flipped"] = r.flipped;
    j["rays"] = r.rays;
  }
  j["points"] = r.points;
  j["iterations"] = r.iterations;
  j["energy"] = r.energy;
  j["fit_ms"] = r.fit_ms;
  j["mesh_ms"] = r.mesh_ms;
  return j;
}

void WriteJson(const std::string& path, const nlohmann::json& j) {
  core::WriteFileAtomically(path, [&](std::ostream& out) { out << j.dump(2) << "\n"; });
  spdlog::info("wrote {}", path);
}

void PrintReport(const shape::ShapeFitReport& r) {
  std::ostringstream s;
  s << std::fixed;
  s << "shape            " << r.shape << " (" << r.view << " view)\n";
  s << std::setprecision(4);
  s << "box diagonal     " << r.diagonal_m << " m\n";
  s << "Chamfer          " << r.chamfer_m << " m  (" << std::setprecision(2) << r.chamfer_percent
    << " % of the diagonal; two-sided mean distance, shape in its own frame)\n";
  if (r.view == "single") {
    s << std::setprecision(4) << "Chamfer placed   " << r.chamfer_placed_m << " m  ("
      << std::setprecision(2) << r.chamfer_placed_percent
      << " % of the diagonal; at the estimated pose)\n";
  }
  s << std::setprecision(3) << "F-score          " << r.fscore << " at " << std::setprecision(4)
    << r.fscore_threshold_m << " m (1 % of the largest box side)\n";
  if (r.view == "single") {
    s << std::setprecision(3) << "pose error       " << r.translation_error_m << " m, "
      << std::setprecision(2) << r.yaw_error_deg << " deg yaw" << (r.flipped ? " (flipped)" : "")
      << ", scale " << std::setprecision(1) << 100.0 * r.scale_error << " %\n";
    s << "observations     " << r.points << " LiDAR points, " << r.rays << " rays\n";
  } else {
    s << "observations     " << r.points << " SDF samples\n";
  }
  s << std::setprecision(1) << "time             fit " << r.fit_ms << " ms (" << r.iterations
    << " iterations), mesh " << r.mesh_ms << " ms\n";
  std::cout << s.str() << std::flush;
}

void RunShapeFit(const ShapeArgs& a) {
  if (a.mesh.empty() == a.family.empty()) {
    core::ThrowInputError("--mesh/--family", "give exactly one of --mesh FILE or --family NAME");
  }
  const shape::SdfDecoder decoder = LoadDecoder(a.decoder);
  shape::TruthShape truth;
  if (!a.mesh.empty()) {
    const shape::Mesh mesh = shape::ReadMesh(a.mesh);
    if (mesh.empty()) core::ThrowInputError(a.mesh, "the mesh has no triangles (--mesh)");
    truth = shape::TruthFromMesh(mesh, a.mesh);
  } else {
    truth = shape::TruthFromFamily(shape::FamilyByName(a.family), a.seed);
  }
  if (!decoder.class_name().empty() && !a.family.empty() && decoder.class_name() != a.family) {
    spdlog::warn("decoder class '{}' fitted to a '{}' shape", decoder.class_name(), a.family);
  }
  const shape::ShapeFitOptions options = MakeOptions(a, decoder, a.scene_seed.value_or(a.seed));
  const shape::ShapeFitReport report = RunOne(decoder, truth, a.view, options);
  PrintReport(report);
  if (!a.mesh_out.empty()) {
    shape::WriteMesh(report.fitted_mesh, a.mesh_out);
    spdlog::info("wrote {}", a.mesh_out);
  }
  if (!a.json.empty()) {
    nlohmann::json j = ToJson(report);
    j["decoder"] = a.decoder;
    WriteJson(a.json, j);
  }
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void RunShapeEval(const ShapeArgs& a) {
  const shape::SdfDecoder decoder = LoadDecoder(a.decoder);
  const std::string family_name = a.family.empty() ? decoder.class_name() : a.family;
  const shape::ShapeFamily* family = shape::FindFamily(family_name);
  if (!family) {
    core::ThrowInputError(
        "--family", "no shape family '" + family_name + "' (car, bus, motorcycle, pedestrian)");
  }
  if (a.shapes < 1) core::ThrowInputError("--shapes", "must be >= 1");
  std::vector<shape::ShapeFitReport> reports;
  const core::Timer timer;
  std::printf("%-22s %9s %9s %7s %8s %8s %8s\n", "shape", "CD %diag", "CDpl %", "F", "t m",
              "yaw deg", "fit ms");
  for (int i = 0; i < a.shapes; ++i) {
    const std::uint64_t seed = a.seed + static_cast<std::uint64_t>(i);
    const shape::TruthShape truth = shape::TruthFromFamily(*family, seed);
    const shape::ShapeFitReport r =
        RunOne(decoder, truth, a.view, MakeOptions(a, decoder, a.scene_seed.value_or(seed)));
    std::printf("%-22s %9.2f %9.2f %7.3f %8.3f %8.2f %8.1f\n", r.shape.c_str(), r.chamfer_percent,
                r.chamfer_placed_percent, r.fscore, r.translation_error_m, r.yaw_error_deg,
                r.fit_ms);
    std::fflush(stdout);
    reports.push_back(r);
  }
  auto med = [&](auto field) {
    std::vector<double> v;
    for (const auto& r : reports) v.push_back(field(r));
    return Median(v);
  };
  const double cd = med([](const auto& r) { return r.chamfer_percent; });
  const double cdp = med([](const auto& r) { return r.chamfer_placed_percent; });
  const double f = med([](const auto& r) { return r.fscore; });
  const double t = med([](const auto& r) { return r.translation_error_m; });
  const double yaw = med([](const auto& r) { return r.yaw_error_deg; });
  const double ms = med([](const auto& r) { return r.fit_ms; });
  std::printf("%-22s %9.2f %9.2f %7.3f %8.3f %8.2f %8.1f\n", "median", cd, cdp, f, t, yaw, ms);
  std::printf("%s, %s view, %d shapes from seed %llu, %.1f s\n", family_name.c_str(),
              a.view.c_str(), a.shapes, static_cast<unsigned long long>(a.seed),
              timer.ElapsedMs() / 1000.0);
  if (!a.json.empty()) {
    nlohmann::json j;
    j["decoder"] = a.decoder;
    j["family"] = family_name;
    j["view"] = a.view;
    j["first_seed"] = a.seed;
    j["median"] = {{"chamfer_percent_of_diagonal", cd},
                   {"chamfer_placed_percent_of_diagonal", cdp},
                   {"fscore", f},
                   {"translation_error_m", t},
                   {"yaw_error_deg", yaw},
                   {"fit_ms", ms}};
    for (const auto& r : reports) j["shapes"].push_back(ToJson(r));
    WriteJson(a.json, j);
  }
}

void AddCommonOptions(CLI::App* cmd, ShapeArgs* a) {
  cmd->add_option("--decoder", a->decoder, "class decoder file (.dsdf)")
      ->required()
      ->type_name("FILE");
  cmd->add_option("--view", a->view,
                  "full: dense SDF samples at the known pose; single: one simulated LiDAR view "
                  "with its mask, from a perturbed 3D box")
      ->check(CLI::IsMember({"full", "single"}))
      ->capture_default_str();
  cmd->add_option("--json", a->json, "also write the numbers as JSON to this file")
      ->type_name("FILE");
  cmd->add_option("--perturb-m", a->perturb_m, "single view: box centre offset (m)")
      ->check(NonNegative())
      ->capture_default_str();
  cmd->add_option("--perturb-yaw-deg", a->perturb_yaw_deg, "single view: box yaw offset (deg)")
      ->capture_default_str();
  cmd->add_option("--perturb-scale", a->perturb_scale,
                  "single view: relative box size error (0.1 = 10 %)")
      ->check(CLI::Range(0.0, 0.89))
      ->capture_default_str();
  cmd->add_option("--yaw-deg", a->yaw_deg, "single view: object heading (default: random)");
  cmd->add_option("--scene-seed", a->scene_seed,
                  "single view: seed of placement, perturbation and noise (default: --seed)");
  cmd->add_option("--noise-m", a->noise_m, "single view: LiDAR range noise std (m)")
      ->check(NonNegative())
      ->capture_default_str();
  cmd->add_option("--beams", a->beams, "single view: LiDAR beams")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  cmd->add_option("--iterations", a->iterations, "single view: optimiser iterations")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  cmd->add_flag("--no-flip-check", a->no_flip,
                "single view: skip the 180 deg flip check (pedestrians skip it by default)");
  cmd->add_option("--resolution", a->resolution, "decoder mesh: marching-cubes cells per axis")
      ->check(CLI::Range(8, 512))
      ->capture_default_str();
}

}  // namespace

void AddShapeCommands(CLI::App& app) {
  CLI::App* shape_cmd =
      app.add_subcommand("shape", "Evaluate class decoders on shapes of known geometry");
  shape_cmd->require_subcommand(1);

  auto fit_args = std::make_shared<ShapeArgs>();
  CLI::App* fit = shape_cmd->add_subcommand(
      "fit",
      "Fit a decoder to one shape (mesh file or family shape); print Chamfer, F-score, "
      "pose error and time");
  AddCommonOptions(fit, fit_args.get());
  fit->add_option("--mesh", fit_args->mesh,
                  "shape to fit: .ply/.obj in the object frame's axes (x forward, y left, z up; "
                  "recentred at its box centre)")
      ->type_name("FILE");
  fit->add_option("--family", fit_args->family,
                  "or a family shape: car, bus, motorcycle, "
                  "pedestrian");
  fit->add_option("--seed", fit_args->seed, "family shape parameter seed (held out: >= 1000000)")
      ->capture_default_str();
  fit->add_option("--mesh-out", fit_args->mesh_out,
                  "write the fitted mesh (truth's object frame, metres; .ply or .obj)")
      ->type_name("FILE");
  fit->footer(
      "Metrics: Chamfer = two-sided mean point-to-nearest distance (not squared) between meshes\n"
      "sampled by area, in metres and in % of the truth's box diagonal; F-score at 1 % of the\n"
      "largest box side. Single view: the shape stands on the ground 8-14 m in front of a level\n"
      "camera (640x480, f 500) with a 32-beam LiDAR; the optimiser starts from the true box\n"
      "moved by --perturb-m, turned by --perturb-yaw-deg and scaled by --perturb-scale.\n"
      "Examples:\n"
      "  dspslam shape fit --decoder models/car.dsdf --family car --seed 1000000\n"
      "  dspslam shape fit --decoder models/car.dsdf --mesh mycar.obj --view single --json r.json\n"
      "Details: docs/shape_optimizer.md.\n");
  fit->callback([fit_args] { RunShapeFit(*fit_args); });

  auto eval_args = std::make_shared<ShapeArgs>();
  eval_args->view = "single";
  CLI::App* eval = shape_cmd->add_subcommand(
      "eval", "Fit a decoder to many held-out family shapes and print the medians");
  AddCommonOptions(eval, eval_args.get());
  eval->add_option("--family", eval_args->family, "family (default: the decoder's class)");
  eval->add_option("--shapes", eval_args->shapes, "number of shapes")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  eval->add_option("--first-seed", eval_args->seed, "parameter seed of the first shape")
      ->capture_default_str();
  eval->footer(
      "Example:\n"
      "  dspslam shape eval --decoder models/car.dsdf --shapes 20 --view single --json car.json\n");
  eval->callback([eval_args] { RunShapeEval(*eval_args); });
}

}  // namespace dspslam::cli
