#pragma once
// Training of class decoders (DeepSDF's auto-decoder, REFERENCE §6) and the code-only fit of a
// trained decoder to the dense SDF samples of one shape.
//
// Training. Every training shape s has its own code z_s; codes and network weights are
// optimised jointly with Adam (own implementation) on mini-batches of `shapes_per_batch` shapes ×
// `points_per_shape` samples:
//     L = mean_i |clamp(f(z_s(i), x_i), ±δ) − clamp(sdf_i, ±δ)|  +  λ · mean_s |z_s|²,
// with f the decoder (tanh output) in the normalised object frame (sdf_samples.h). The clamp's
// gradient is passed straight through whenever the two clamped values differ (so a prediction
// stuck beyond δ on the wrong side of the surface still gets pulled back; the loss value is
// DeepSDF's). Learning rates are multiplied by lr_drop_factor at the fractions lr_drops of the
// epochs. An epoch presents every sample of every shape once.
//
// Determinism: everything is single-threaded float arithmetic in a fixed order except the
// per-step gradient, which is computed in fixed chunks of shapes (`chunk_shapes`, independent of
// the thread count) and reduced in chunk order, so the same data, options and seed give
// byte-identical decoders whatever `threads` is.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "shape/marching_cubes.h"
#include "shape/mesh.h"
#include "shape/sdf_decoder.h"
#include "shape/sdf_samples.h"
#include "shape/shape_family.h"

namespace dspslam::shape {

/// The small architecture of the shipped decoders (models/README.md).
DecoderArchitecture ShippedArchitecture();

/// Progress report after each epoch.
struct TrainingProgress {
  int epoch = 0;  ///< 1-based
  int epochs = 0;
  double loss = 0.0;            ///< mean clamped L1 of the epoch (normalised units)
  double mean_code_norm = 0.0;  ///< mean |z_s|
  double decoder_learning_rate = 0.0;
  double elapsed_s = 0.0;
};

struct DecoderTrainingOptions {
  DecoderArchitecture architecture = ShippedArchitecture();  ///< network to train
  int epochs = 30;                                           ///< passes over all samples
  int shapes_per_batch = 8;                                  ///< shapes in one mini-batch
  int points_per_shape = 1024;          ///< samples per shape in one mini-batch
  int chunk_shapes = 4;                 ///< shapes per gradient chunk (fixes the arithmetic)
  double decoder_learning_rate = 1e-3;  ///< Adam step of the network weights
  double code_learning_rate = 3e-3;     ///< Adam step of the codes
  std::vector<double> lr_drops = {0.5, 0.75, 0.9};  ///< epoch fractions where rates drop
  double lr_drop_factor = 0.4;                      ///< factor applied at each drop
  double clamp_distance = 0.1;                      ///< δ (normalised units)
  double code_regularisation = 1e-4;                ///< λ
  double code_init_stddev = 0.0;    ///< initial codes N(0, σ²); 0 = 1/√code_size
  bool geometric_init = true;       ///< start from a sphere SDF (SdfDecoder::Random)
  float init_sphere_radius = 0.5f;  ///< its radius (normalised units)
  int threads = 2;                  ///< worker threads for the gradient chunks
  std::uint64_t seed = 0;           ///< weights, codes and batch order
  /// Called after every epoch (also logged with spdlog at info level).
  std::function<void(const TrainingProgress&)> on_epoch;
  /// Throws std::invalid_argument naming the field.
  void Check() const;
};

struct DecoderTrainingResult {
  SdfDecoder decoder;
  Eigen::MatrixXf codes;             ///< code_size × shapes, in the order of the input
  std::vector<double> epoch_losses;  ///< mean clamped L1 per epoch
  double final_loss = 0.0;           ///< the last epoch's
  double time_s = 0.0;
};

/// Trains a decoder on the shapes' samples. The decoder's info gets the class name, the
/// provenance text (with the training summary appended: architecture, shapes, samples, epochs,
/// rates, seed, final loss; no time or host, so files stay byte-identical), metres_per_unit =
/// mean half box diagonal, mean_box = mean normalised box, the clamp and λ, mean code and all
/// training codes. Throws std::invalid_argument for no shapes or bad options.
DecoderTrainingResult TrainDecoder(const std::vector<SdfSamples>& shapes,
                                   const DecoderTrainingOptions& options,
                                   const std::string& class_name, const std::string& provenance);

/// Samples of `num_shapes` family shapes with parameter seeds first_seed … first_seed + n − 1
/// (sample seed DeriveSeed(seed, i)), computed on `threads` threads; deterministic.
std::vector<SdfSamples> SampleFamilyShapes(const ShapeFamily& family, int num_shapes,
                                           std::uint64_t first_seed,
                                           const SdfSampleOptions& options, std::uint64_t seed,
                                           int threads = 2);

/// Samples of every .ply / .obj file directly in `dir` (sorted by name; at most max_shapes
/// when > 0). Throws core::InputError naming the folder when there are none, or a mesh file
/// when it cannot be read or has no area.
std::vector<SdfSamples> SampleMeshFolder(const std::filesystem::path& dir,
                                         const SdfSampleOptions& options, std::uint64_t seed,
                                         int max_shapes = 0, int threads = 2);

// ---------------------------------------------------------------------------------------------
// Code-only fit (full-view reconstruction of a shape at its known pose)

struct SdfFitOptions {
  int iterations = 300;               ///< Adam steps
  int batch_size = 8192;              ///< samples per step (all when ≥ the number of samples)
  double learning_rate = 1e-2;        ///< Adam step of the code
  double final_learning_rate = 1e-3;  ///< reached by exponential decay at the last step
  double clamp_distance = 0.0;        ///< δ; 0 = the decoder's info().clamp_distance
  double code_regularisation = -1;    ///< λ of λ|z|²; negative = the decoder's
  std::uint64_t seed = 0;             ///< mini-batch selection
  /// Throws std::invalid_argument naming the field.
  void Check() const;
};

struct SdfFitResult {
  Eigen::VectorXf code;
  double initial_loss = 0.0;  ///< mean clamped L1 over all samples at the initial code
  double loss = 0.0;          ///< the same at the result
  int iterations = 0;
  double time_ms = 0.0;
};

/// Fits the code to SDF samples (normalised object frame, sdf_samples.h) by Adam on the
/// clamped L1 loss plus λ|z|², from `initial_code` (the decoder's mean code when null).
SdfFitResult FitCodeToSdfSamples(const SdfDecoder& decoder, const SdfSamples& samples,
                                 const SdfFitOptions& options = {},
                                 const Eigen::VectorXf* initial_code = nullptr);

/// Zero level of the decoder for one code, by marching cubes over the cube [−extent, extent]³
/// of the normalised object frame (coarse to fine, refine margin 2 for the learned SDF).
Mesh DecoderMesh(const SdfDecoder& decoder, const Eigen::VectorXf& code, int resolution = 64,
                 double extent = 1.05);

/// A mesh from the normalised object frame back to the object frame (metres).
Mesh DenormaliseMesh(const Mesh& mesh, const SdfNormalisation& normalisation);

/// Full-view reconstruction quality of a decoder on held-out family shapes (issue 5's "must
/// show"): each shape (parameter seed first_seed + i) is sampled like the training data, its
/// code fitted with FitCodeToSdfSamples at the known pose and scale, the decoder meshed
/// (DecoderMesh) and compared with the family mesh (CompareMeshes, two-sided mean Chamfer).
struct HeldOutOptions {
  int shapes = 10;                       ///< held-out shapes
  std::uint64_t first_seed = 1'000'000;  ///< their parameter seeds (training uses 0 … N−1)
  SdfSampleOptions samples;              ///< dense samples of each shape
  SdfFitOptions fit;                     ///< the code fit
  int mesh_resolution = 64;              ///< decoder marching-cubes cells per axis
  int reference_resolution = 128;        ///< family mesh resolution
  int threads = 2;                       ///< shapes evaluated in parallel
};

struct HeldOutShape {
  std::uint64_t seed = 0;
  double chamfer_m = 0.0;        ///< two-sided mean Chamfer distance (metres)
  double diagonal_m = 0.0;       ///< box diagonal of the reference shape (metres)
  double chamfer_percent = 0.0;  ///< 100 · chamfer / diagonal
  double fscore = 0.0;           ///< F-score at 1 % of the largest box dimension
  double fit_loss = 0.0;         ///< final mean clamped L1 of the fit
  double fit_ms = 0.0;
};

struct HeldOutReport {
  std::vector<HeldOutShape> shapes;
  double median_chamfer_percent = 0.0;
  double max_chamfer_percent = 0.0;
  double median_fscore = 0.0;
};

HeldOutReport EvaluateHeldOut(const SdfDecoder& decoder, const ShapeFamily& family,
                              const HeldOutOptions& options = {});

}  // namespace dspslam::shape
