// Shape module benchmarks (issue 5, DESIGN §7: "one object reconstruction (pose + shape, mesh)
// in tens of milliseconds on one core"):
//   BM_Reconstruct/<arch>   one joint pose + shape optimisation, 10 iterations, 250 LiDAR points,
//                           200 render rays (100 mask + 100 background) × 50 samples, from a
//                           3D box perturbed by 0.3 m, 10° and 10 % (no flip check);
//   BM_ReconstructFlip/<arch> the same with the 180° flip check (3 more iterations);
//   BM_Mesh32/<arch>, BM_Mesh64/<arch>  decoder mesh extraction, coarse-to-fine marching
//                           cubes at 32³ (DSP-SLAM online) and 64³ cells over [−1.05, 1.05]³;
//   BM_DecoderForward/<arch>, BM_DecoderGradients/<arch>  10 000 points, for reference.
// <arch> is the shipped small architecture (models/car.dsdf when it loads, else random weights
// of ShippedArchitecture()) and DeepSDF's 8×512 (code 64, random weights with the geometric
// initialisation, built in code). Targets: reconstruction ≤ 20 ms, mesh ≤ 15 ms (median, one
// core). After the table it prints the medians and the 8×512 / shipped ratios.
//
// Run: ./build/bench/bench_shape --benchmark_repetitions=5 [google benchmark flags]
// Single-threaded; times are the CPU time of the benchmark thread (stable while other jobs
// share the two cores).
#include <benchmark/benchmark.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "shape/box_init.h"
#include "shape/decoder_training.h"
#include "shape/lidar_view.h"
#include "shape/sdf_decoder.h"
#include "shape/shape_family.h"
#include "shape/shape_model.h"
#include "shape/shape_optimizer.h"

namespace {

namespace sh = dspslam::shape;
using dspslam::geometry::Vec3;

constexpr double kDeg = std::numbers::pi / 180.0;

struct Arch {
  std::string name;
  std::string source;
  std::unique_ptr<sh::SdfDecoder> decoder;
};

Arch& Shipped() {
  static Arch arch = [] {
    Arch a;
    a.name = "shipped";
    const std::filesystem::path file =
        std::filesystem::path(DSPSLAM_SOURCE_DIR) / "models/car.dsdf";
    try {
      a.decoder = std::make_unique<sh::SdfDecoder>(sh::SdfDecoder::Load(file));
      a.source = file.string();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "note: %s (%s); using random weights\n", file.c_str(), e.what());
      a.decoder = std::make_unique<sh::SdfDecoder>(
          sh::SdfDecoder::Random(sh::ShippedArchitecture(), 1, /*geometric_init=*/true, 0.6f));
      a.source = "random weights";
    }
    a.source += ", " + a.decoder->architecture().Describe();
    return a;
  }();
  return arch;
}

Arch& DeepSdf() {
  static Arch arch = [] {
    Arch a;
    a.name = "deepsdf";
    a.decoder = std::make_unique<sh::SdfDecoder>(sh::SdfDecoder::Random(
        sh::DecoderArchitecture::DeepSdf(), 1, /*geometric_init=*/true, 0.6f));
    a.source = "random weights, " + a.decoder->architecture().Describe();
    return a;
  }();
  return arch;
}

Arch& ArchOf(int index) { return index == 0 ? Shipped() : DeepSdf(); }

// One view of a held-out car: 250 points, 100 mask rays, 100 background rays.
struct Scene {
  sh::ShapeProblem problem;
  sh::ObjectBox box;
};

const Scene& CarScene() {
  static const Scene scene = [] {
    Scene s;
    const sh::ShapeFamily& car = sh::FamilyByName("car");
    const sh::ParametricShape shape = car.Build(car.Sample(1'000'000));
    const Vec3 up(0, -1, 0), forward(0, 0, 1);
    const Vec3 center(1.5, 1.65 - 0.5 * shape.BoxDimensions().z(), 10.0);
    const auto T_cam_obj = sh::BoxPoseFromYaw(center, 35 * kDeg, up, forward);
    sh::LidarViewOptions options;
    options.mask_stride = 2;
    const sh::SimulatedView view = sh::SimulateView(shape, T_cam_obj, options);
    s.problem.observations.push_back(view.observation);
    s.problem.up_ref = up;
    s.box.T_ref_box = sh::BoxPoseFromYaw(center + Vec3(0.3, 0, 0), 45 * kDeg, up, forward);
    s.box.dimensions = 1.1 * shape.BoxDimensions();
    return s;
  }();
  return scene;
}

void Reconstruct(benchmark::State& state, bool flip) {
  const Arch& arch = ArchOf(static_cast<int>(state.range(0)));
  const Scene& scene = CarScene();
  const sh::DecoderShapeModel model(*arch.decoder);
  sh::ShapeOptimizerOptions options = sh::DefaultShapeOptimizerOptions(*arch.decoder);
  options.flip_check = flip;
  const sh::ShapeOptimizer optimizer(options);
  sh::ShapeResult r;
  for (auto _ : state) {
    r = optimizer.OptimizeFromBox(model, scene.problem, scene.box, arch.decoder->mean_code());
    benchmark::DoNotOptimize(r.energy);
  }
  state.counters["iterations"] = r.iterations;
  state.counters["points"] = r.num_points;
  state.counters["rays"] = r.num_rays;
  state.counters["sdf_evals"] = static_cast<double>(r.sdf_evaluations);
  state.SetLabel(arch.name);
}
void BM_Reconstruct(benchmark::State& state) { Reconstruct(state, false); }
void BM_ReconstructFlip(benchmark::State& state) { Reconstruct(state, true); }
BENCHMARK(BM_Reconstruct)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReconstructFlip)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// A fitted code for the shipped decoder (the mean code for random weights).
Eigen::VectorXf FittedCode(const Arch& arch) {
  const sh::DecoderShapeModel model(*arch.decoder);
  return sh::ShapeOptimizer()
      .OptimizeFromBox(model, CarScene().problem, CarScene().box, arch.decoder->mean_code())
      .code;
}

void Mesh(benchmark::State& state, int resolution) {
  const Arch& arch = ArchOf(static_cast<int>(state.range(0)));
  const Eigen::VectorXf code = FittedCode(arch);
  sh::Mesh mesh;
  for (auto _ : state) {
    mesh = sh::DecoderMesh(*arch.decoder, code, resolution);
    benchmark::DoNotOptimize(mesh.vertices.data());
  }
  state.counters["triangles"] = mesh.num_triangles();
  state.SetLabel(arch.name);
}
void BM_Mesh32(benchmark::State& state) { Mesh(state, 32); }
void BM_Mesh64(benchmark::State& state) { Mesh(state, 64); }
BENCHMARK(BM_Mesh32)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Mesh64)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

constexpr int kPoints = 10000;
Eigen::Matrix3Xf RandomPoints() { return Eigen::Matrix3Xf::Random(3, kPoints); }

void BM_DecoderForward(benchmark::State& state) {
  const Arch& arch = ArchOf(static_cast<int>(state.range(0)));
  const Eigen::Matrix3Xf p = RandomPoints();
  Eigen::VectorXf sdf;
  sh::DecoderWorkspace ws;
  for (auto _ : state) {
    arch.decoder->Evaluate(p, arch.decoder->mean_code(), &sdf, &ws);
    benchmark::DoNotOptimize(sdf.data());
  }
  state.SetItemsProcessed(state.iterations() * kPoints);
  state.SetLabel(arch.name);
}
void BM_DecoderGradients(benchmark::State& state) {
  const Arch& arch = ArchOf(static_cast<int>(state.range(0)));
  const Eigen::Matrix3Xf p = RandomPoints();
  Eigen::VectorXf sdf;
  Eigen::Matrix3Xf gp;
  Eigen::MatrixXf gc;
  sh::DecoderWorkspace ws;
  for (auto _ : state) {
    arch.decoder->EvaluateWithGradients(p, arch.decoder->mean_code(), &sdf, &gp, &gc, &ws);
    benchmark::DoNotOptimize(gc.data());
  }
  state.SetItemsProcessed(state.iterations() * kPoints);
  state.SetLabel(arch.name);
}
BENCHMARK(BM_DecoderForward)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DecoderGradients)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// Console output as usual; remembers each benchmark's CPU time per iteration (the median when
// repetitions are run).
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& run : runs) {
      if (run.error_occurred) continue;
      const bool median = run.run_type == Run::RT_Aggregate && run.aggregate_name == "median";
      if (run.run_type != Run::RT_Iteration && !median) continue;
      seconds_[run.run_name.function_name + "/" + run.run_name.args] =
          run.GetAdjustedCPUTime() / benchmark::GetTimeUnitMultiplier(run.time_unit);
    }
  }
  const std::map<std::string, double>& seconds() const { return seconds_; }

 private:
  std::map<std::string, double> seconds_;
};

void PrintSummary(const std::map<std::string, double>& s) {
  std::printf("\nshipped: %s\ndeepsdf: %s\n", Shipped().source.c_str(), DeepSdf().source.c_str());
  std::printf("%-22s %12s %12s %8s %s\n", "CPU time (median)", "shipped ms", "8x512 ms", "ratio",
              "target");
  const struct {
    const char* name;
    const char* target;
  } rows[] = {{"BM_Reconstruct", "<= 20 ms"},   {"BM_ReconstructFlip", "<= 20 ms"},
              {"BM_Mesh32", "<= 15 ms"},        {"BM_Mesh64", ""},
              {"BM_DecoderForward", "10k pts"}, {"BM_DecoderGradients", "10k pts"}};
  for (const auto& row : rows) {
    const std::string a = std::string(row.name) + "/0", b = std::string(row.name) + "/1";
    if (!s.count(a) || !s.count(b)) continue;
    std::printf("%-22s %12.2f %12.2f %7.1fx %s\n", row.name, 1e3 * s.at(a), 1e3 * s.at(b),
                s.at(b) / s.at(a), row.target);
  }
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  PrintSummary(reporter.seconds());
  benchmark::Shutdown();
  return 0;
}
