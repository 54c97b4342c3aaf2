// SdfDecoder benchmarks: evaluation throughput (points/s) and evaluation with analytic gradients
// (point and code) for the shipped small architecture (models/car.dsdf; random weights of
// ShippedArchitecture() when the file is absent) and for DeepSDF's 8 × 512 (random weights),
// single thread; plus the decoder's share of one reconstruction (10 iterations of 250 surface
// points + 200 rays × 50 samples, all with gradients) and a mesh extraction of the mean shape.
//
// Run: ./build/bench/bench_decoder [google benchmark flags]
// After the table it prints points/s per case and the DeepSDF / shipped time ratios measured in
// the same run (CPU time of the benchmark thread, stable while other jobs share the cores).
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>

#include "shape/decoder_training.h"
#include "shape/sdf_decoder.h"
#include "shape/sdf_samples.h"

namespace {

using dspslam::shape::DecoderArchitecture;
using dspslam::shape::DecoderWorkspace;
using dspslam::shape::SdfDecoder;

constexpr int kPoints = 10000;                // one optimiser iteration: 200 rays × 50 samples
constexpr int kReconstructionPoints = 10250;  // + 250 surface points
constexpr int kIterations = 10;

std::string g_shipped_source = "random weights";

const SdfDecoder& Shipped() {
  static const SdfDecoder decoder = [] {
    std::filesystem::path path = "models/car.dsdf";
    if (const char* dir = std::getenv("DSPSLAM_SOURCE_DIR"))
      path = std::filesystem::path(dir) / path;
    if (std::filesystem::exists(path)) {
      g_shipped_source = path.string();
      return SdfDecoder::Load(path);
    }
    return SdfDecoder::Random(dspslam::shape::ShippedArchitecture(), 1, true);
  }();
  return decoder;
}

const SdfDecoder& DeepSdf() {
  static const SdfDecoder decoder = SdfDecoder::Random(DecoderArchitecture::DeepSdf(), 1, true);
  return decoder;
}

const SdfDecoder& ByIndex(int index) { return index == 0 ? Shipped() : DeepSdf(); }

Eigen::Matrix3Xf Points(int n) {
  dspslam::shape::DeterministicRng rng(3);
  Eigen::Matrix3Xf p(3, n);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) p(k, i) = static_cast<float>(rng.Uniform(-1.0, 1.0));
  }
  return p;
}

void BM_Evaluate(benchmark::State& state) {
  const SdfDecoder& decoder = ByIndex(static_cast<int>(state.range(0)));
  const Eigen::Matrix3Xf points = Points(kPoints);
  const Eigen::VectorXf code = decoder.mean_code();
  Eigen::VectorXf sdf;
  DecoderWorkspace ws;
  for (auto _ : state) {
    decoder.Evaluate(points, code, &sdf, &ws);
    benchmark::DoNotOptimize(sdf.data());
  }
  state.SetItemsProcessed(state.iterations() * kPoints);
}
BENCHMARK(BM_Evaluate)->Arg(0)->Arg(1)->ArgName("deepsdf")->Unit(benchmark::kMillisecond);

void BM_EvaluateWithGradients(benchmark::State& state) {
  const SdfDecoder& decoder = ByIndex(static_cast<int>(state.range(0)));
  const Eigen::Matrix3Xf points = Points(kPoints);
  const Eigen::VectorXf code = decoder.mean_code();
  Eigen::VectorXf sdf;
  Eigen::Matrix3Xf grad_point;
  Eigen::MatrixXf grad_code;
  DecoderWorkspace ws;
  for (auto _ : state) {
    decoder.EvaluateWithGradients(points, code, &sdf, &grad_point, &grad_code, &ws);
    benchmark::DoNotOptimize(grad_code.data());
  }
  state.SetItemsProcessed(state.iterations() * kPoints);
}
BENCHMARK(BM_EvaluateWithGradients)
    ->Arg(0)
    ->Arg(1)
    ->ArgName("deepsdf")
    ->Unit(benchmark::kMillisecond);

// The decoder's share of one reconstruction: 10 × (SDF + gradients at 10 250 points).
void BM_ReconstructionDecoderShare(benchmark::State& state) {
  const SdfDecoder& decoder = ByIndex(static_cast<int>(state.range(0)));
  const Eigen::Matrix3Xf points = Points(kReconstructionPoints);
  const Eigen::VectorXf code = decoder.mean_code();
  Eigen::VectorXf sdf;
  Eigen::Matrix3Xf grad_point;
  Eigen::MatrixXf grad_code;
  DecoderWorkspace ws;
  for (auto _ : state) {
    for (int it = 0; it < kIterations; ++it) {
      decoder.EvaluateWithGradients(points, code, &sdf, &grad_point, &grad_code, &ws);
    }
    benchmark::DoNotOptimize(grad_code.data());
  }
}
BENCHMARK(BM_ReconstructionDecoderShare)
    ->Arg(0)
    ->Arg(1)
    ->ArgName("deepsdf")
    ->Unit(benchmark::kMillisecond);

// Mean-shape mesh, 32³ (the online resolution of DSP-SLAM) over [−1.05, 1.05]³.
void BM_DecoderMesh32(benchmark::State& state) {
  const SdfDecoder& decoder = ByIndex(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    const dspslam::shape::Mesh mesh = dspslam::shape::DecoderMesh(decoder, decoder.mean_code(), 32);
    benchmark::DoNotOptimize(mesh.vertices.data());
  }
}
BENCHMARK(BM_DecoderMesh32)->Arg(0)->Arg(1)->ArgName("deepsdf")->Unit(benchmark::kMillisecond);

class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& run : runs) {
      if (run.error_occurred) continue;
      const bool median = run.run_type == Run::RT_Aggregate && run.aggregate_name == "median";
      if (run.run_type != Run::RT_Iteration && !median) continue;
      const std::string name = run.run_name.function_name + "/" + run.run_name.args;
      seconds_[name] = run.GetAdjustedCPUTime() / benchmark::GetTimeUnitMultiplier(run.time_unit);
    }
  }
  const std::map<std::string, double>& seconds() const { return seconds_; }

 private:
  std::map<std::string, double> seconds_;
};

void PrintSummary(const std::map<std::string, double>& s) {
  const DecoderArchitecture& a = Shipped().architecture();
  std::printf("\nShipped decoder: %s, %ld parameters (%s)\n", a.Describe().c_str(),
              a.NumParameters(), g_shipped_source.c_str());
  std::printf("DeepSDF decoder: %s, %ld parameters (random weights)\n",
              DeepSdf().architecture().Describe().c_str(),
              DeepSdf().architecture().NumParameters());
  std::printf("CPU time, one thread:\n");
  for (const char* bench : {"BM_Evaluate", "BM_EvaluateWithGradients"}) {
    const std::string small = std::string(bench) + "/deepsdf:0";
    const std::string big = std::string(bench) + "/deepsdf:1";
    if (!s.count(small) || !s.count(big)) continue;
    std::printf(
        "  %-26s shipped %9.3f ms /10k = %6.2f Mpoints/s | DeepSDF %9.1f ms = %6.3f "
        "Mpoints/s | ratio %.0fx\n",
        bench, 1e3 * s.at(small), kPoints / s.at(small) / 1e6, 1e3 * s.at(big),
        kPoints / s.at(big) / 1e6, s.at(big) / s.at(small));
  }
  for (const char* bench : {"BM_ReconstructionDecoderShare", "BM_DecoderMesh32"}) {
    const std::string small = std::string(bench) + "/deepsdf:0";
    const std::string big = std::string(bench) + "/deepsdf:1";
    if (!s.count(small) || !s.count(big)) continue;
    std::printf("  %-30s shipped %9.2f ms | DeepSDF %9.1f ms | ratio %.0fx\n", bench,
                1e3 * s.at(small), 1e3 * s.at(big), s.at(big) / s.at(small));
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
