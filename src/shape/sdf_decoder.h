#pragma once
// The class-specific learned shape prior G_c (paper, "Class-Specific Shape Reconstruction";
// REFERENCE §6): an MLP of DeepSDF form mapping (code z, point x) to a signed distance.
//
// Frames and units. The decoder is evaluated in its *normalised object frame*: the axes of the
// object frame of DESIGN §5 (x forward, y left, z up, origin at the box centre) and a length unit
// in which the class's training shapes fit the unit sphere (half box diagonal ≈ 1 for our
// families; DeepSDF's own normalisation for imported checkpoints). A Sim(3) with scale s maps
// this frame to metres (s ≈ half the box diagonal). Internally the decoder applies its file's
// canonical frame (rotation R and scale k from the network's canonical frame to the normalised
// object frame: p_norm = k R p_canon, sdf_norm = k sdf_canon), so DeepSDF networks (y up, length
// along z) load unchanged and callers never see the canonical frame.
//
// Network (canonical frame, input [z, x_canon]): hidden layers l = 0 … L−1, each
// a_l = ReLU(W_l in_l + b_l) with in_0 = [z, x] and, for a re-injection layer l,
// in_l = [a_{l−1}, z, x] (DeepSDF's torch.cat([x, input], 1)); the output is
// sdf_canon = tanh(w_L a_{L−1} + b_L). Weight norm is folded into plain weights.
//
// Speed: the code's contribution W_z z + b is computed once per call, points are processed in
// column blocks with Eigen GEMM, and the gradients come from one backward pass (each point's
// output depends only on its own column, so a seed of ones gives every d sdf_i / d x_i and
// d sdf_i / d z at once).
//
// Thread-safety: all methods are const; concurrent calls are safe when each thread passes its
// own Workspace (or none, at the cost of allocations).
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "geometry/types.h"

namespace dspslam::shape {

struct DecoderArchitecture {
  int code_size = 64;     ///< length of the shape code z
  int hidden_layers = 8;  ///< fully connected hidden layers with ReLU (DeepSDF: 8)
  int width = 512;        ///< units per hidden layer (DeepSDF: 512)
  /// Hidden layers whose input is concatenated with [z, x] again (DeepSDF: {4}); the layer
  /// before each outputs width − (code_size + 3) units so every hidden input stays `width` wide.
  std::vector<int> reinject_layers = {4};

  /// Throws std::invalid_argument naming the field when a value is out of range: code_size in
  /// [1, 4096], hidden_layers in [1, 64], width in [1, 8192] and > code_size + 3 when there is a
  /// re-injection, reinject_layers strictly increasing within [1, hidden_layers − 1].
  void Check() const;
  /// Number of float parameters (weights and biases) of the network.
  long NumParameters() const;

  /// Linear layers: hidden_layers + 1 (the last one is the output layer, 1 unit).
  int NumLinearLayers() const { return hidden_layers + 1; }
  /// True when linear layer `layer` takes [z, x] (layer 0 and every re-injection layer).
  bool TakesInput(int layer) const;
  /// Rows (outputs) and columns (inputs) of linear layer `layer`'s weight matrix.
  int LayerOutputs(int layer) const;
  int LayerInputs(int layer) const;
  /// Columns of linear layer `layer` fed by the previous layer's activations (the rest, when
  /// TakesInput, are code_size code columns then 3 point columns, in that order).
  int LayerHiddenInputs(int layer) const;

  /// The DeepSDF / DSP-SLAM architecture: code 64, 8 × 512, re-injection before layer 4.
  static DecoderArchitecture DeepSdf();
  /// "code 16, 4x128, reinject {2}" style one-line description (for logs and provenance).
  std::string Describe() const;

  bool operator==(const DecoderArchitecture&) const = default;
};

/// One fully connected layer: out = weight · in + bias.
struct DecoderLayer {
  Eigen::MatrixXf weight;  ///< outputs × inputs
  Eigen::VectorXf bias;    ///< outputs
};

/// Everything a decoder file stores besides the architecture and the weights.
struct DecoderInfo {
  std::string class_name;  ///< "car", "bus", ... (what the class registry matches)
  /// Canonical → normalised object frame: p_norm = canonical_scale · canonical_rotation · p_canon.
  Eigen::Matrix3f canonical_rotation = Eigen::Matrix3f::Identity();
  float canonical_scale = 1.0f;
  /// Metres per normalised unit of the mean training shape (its half box diagonal), so an
  /// optimiser can initialise the Sim(3) scale; 0 when unknown (imported checkpoints).
  float metres_per_unit = 0.0f;
  /// Mean box dimensions (length, width, height) of the training shapes in normalised units;
  /// zero when unknown.
  Eigen::Vector3f mean_box = Eigen::Vector3f::Zero();
  /// δ of the clamped L1 training loss in normalised units: |sdf| beyond it is not trained.
  float clamp_distance = 0.1f;
  /// λ of the code regularisation λ|z|² used in training (the code prior's strength).
  float code_regularisation = 1e-4f;
  /// Free text: command, seed, samples, epochs, loss, ... (how the file was made).
  std::string provenance;
  /// The code of the mean shape (mean of the training codes; zeros for imported checkpoints).
  Eigen::VectorXf mean_code;
  /// Optional: one training code per column (code_size × n, n may be 0).
  Eigen::MatrixXf training_codes;
};

/// Scratch memory of one evaluation; reuse across calls to avoid allocations.
struct DecoderWorkspace {
  std::vector<Eigen::MatrixXf> activations;      ///< post-ReLU activations of one block
  std::vector<Eigen::MatrixXf> pre_activations;  ///< (unused by the float path; kept for API)
  Eigen::MatrixXf backward;                      ///< backward pass buffer
  Eigen::MatrixXf backward2;                     ///< second backward buffer
  std::vector<Eigen::VectorXf> code_bias;        ///< W_z z + b per layer taking the input
  Eigen::Matrix3Xf points;                       ///< points of one block
  Eigen::RowVectorXf output;                     ///< output-layer values of one block
  Eigen::MatrixXf gradient_rows;                 ///< code and point gradient rows of a block
};

/// Arithmetic kernels of the evaluation. kAuto picks kAvx2 (runtime-dispatched AVX2 + FMA GEMM
/// micro-kernels, compiled with function-level target attributes, so the binary still runs on
/// any x86-64) when the CPU has AVX2 and FMA, else kGeneric (Eigen GEMM, SSE2). The environment
/// variable DSPSLAM_DECODER_KERNEL=generic forces kGeneric for every decoder. Results agree to
/// float rounding (≈1e-6 relative), not bit for bit.
enum class DecoderKernel { kAuto, kGeneric, kAvx2 };

class SdfDecoder {
 public:
  /// Points per column block of the batched evaluation.
  static constexpr int kBlockSize = 512;

  /// From an architecture and weights (layer order, DecoderArchitecture's shapes). Throws
  /// std::invalid_argument when a size disagrees with the architecture, a value is not finite,
  /// the rotation is not a rotation (|RᵀR − I| > 1e-4 or det < 0) or the scale is not positive.
  /// An empty info.mean_code becomes zeros.
  SdfDecoder(DecoderArchitecture architecture, std::vector<DecoderLayer> layers, DecoderInfo info);

  /// Random weights (for tests, benchmarks and the start of training): PyTorch's nn.Linear
  /// default (uniform ±1/√fan_in) when geometric_init is false; otherwise the geometric
  /// initialisation of SAL (Atzmon & Lipman 2020) for which the output starts as the SDF of a
  /// sphere of radius `sphere_radius` (code columns start at zero). A pure function of the seed.
  static SdfDecoder Random(const DecoderArchitecture& architecture, std::uint64_t seed,
                           bool geometric_init = false, float sphere_radius = 0.6f);

  /// Loads a decoder file (docs/decoder_format.md). Throws core::InputError naming the file and
  /// what was wrong (bad magic, unsupported version, truncated data, sizes that disagree with
  /// the architecture, non-finite weights, wrong checksum).
  static SdfDecoder Load(const std::filesystem::path& path);
  /// Writes the decoder file atomically.
  void Save(const std::filesystem::path& path) const;
  /// The file's bytes (what Save writes) and their parser; `where` names the source in errors.
  std::string ToBytes() const;
  static SdfDecoder FromBytes(std::string_view bytes, const std::string& where);

  const std::string& class_name() const;
  const DecoderArchitecture& architecture() const;
  int code_size() const;
  const DecoderInfo& info() const { return info_; }
  const std::vector<DecoderLayer>& layers() const { return layers_; }
  /// info().mean_code: the natural initial code.
  const Eigen::VectorXf& mean_code() const { return info_.mean_code; }

  /// Chooses the kernel (kAuto by default; kAvx2 falls back to kGeneric on CPUs without it).
  /// Not while other threads evaluate this decoder.
  void set_kernel(DecoderKernel kernel);
  /// The kernel in use: kGeneric or kAvx2.
  DecoderKernel kernel() const { return kernel_; }
  /// True when this CPU can run the AVX2 + FMA kernel.
  static bool CpuHasAvx2();

  /// SDF (normalised units, negative inside) at points given in the normalised object frame,
  /// all with the same code. sdf is resized to points.cols().
  void Evaluate(const Eigen::Matrix3Xf& points, const Eigen::VectorXf& code, Eigen::VectorXf* sdf,
                DecoderWorkspace* workspace = nullptr) const;

  /// Same, plus analytic gradients: grad_point (3×N) = d sdf_i / d x_i in the normalised object
  /// frame, grad_code (code_size × N) = d sdf_i / d z. Either gradient pointer may be null.
  void EvaluateWithGradients(const Eigen::Matrix3Xf& points, const Eigen::VectorXf& code,
                             Eigen::VectorXf* sdf, Eigen::Matrix3Xf* grad_point,
                             Eigen::MatrixXf* grad_code,
                             DecoderWorkspace* workspace = nullptr) const;

  /// Weighted code gradient without the per-point matrix: evaluates the SDF, calls
  /// weight(i, sdf_i) for every point (in order) and returns Σ_i weight_i · d sdf_i / d z in
  /// *grad_code_sum (resized to code_size). Cheaper than EvaluateWithGradients for loss
  /// gradients (used by FitCodeToSdfSamples).
  void EvaluateWeightedCodeGradient(const Eigen::Matrix3Xf& points, const Eigen::VectorXf& code,
                                    const std::function<float(Eigen::Index, float)>& weight,
                                    Eigen::VectorXf* sdf, Eigen::VectorXf* grad_code_sum,
                                    DecoderWorkspace* workspace = nullptr) const;

 private:
  // Layer weights split by input part, with the canonical frame folded into the point columns
  // (w_x · Rᵀ / k) so evaluation runs directly on normalised-frame points.
  struct CompiledLayer {
    Eigen::MatrixXf w_hidden;  ///< outputs × hidden inputs (empty for layer 0)
    Eigen::MatrixXf w_code;    ///< outputs × code_size (empty unless TakesInput)
    Eigen::MatrixXf w_point;   ///< outputs × 3, frame folded in (empty unless TakesInput)
    Eigen::VectorXf bias;
    bool takes_input = false;
  };
  void Compile();
  void PrepareWorkspace(const Eigen::VectorXf& code, DecoderWorkspace* ws) const;
  // Forward pass of one block (points ws->points, n columns); fills activations and output.
  void ForwardBlock(Eigen::Index n, DecoderWorkspace* ws) const;
  // Backward pass of one block from the seed d sdf / d u (1 × n, in ws->output); calls
  // visit(layer, delta) with delta = d / d pre-activation of every layer taking the input.
  using DeltaVisitor =
      std::function<void(const CompiledLayer&, const Eigen::Ref<const Eigen::MatrixXf>&)>;
  void BackwardBlock(Eigen::Index n, DecoderWorkspace* ws, const DeltaVisitor& visit) const;

  // The AVX2 path's layout: rows padded to multiples of 8 (zero weights), the point columns
  // appended to the previous layer's activations, so each layer is one GEMM.
  struct FastLayer {
    int rows = 0;              ///< padded outputs (multiple of 8)
    int inputs = 0;            ///< columns of `forward` (= ld of the input buffer)
    int ld = 0;                ///< rows of this layer's activation buffer (rows, + 3 if the next
                               ///< layer takes the point)
    Eigen::MatrixXf forward;   ///< rows × inputs: [W_hidden (padded) | W_point (folded)]
    Eigen::MatrixXf backward;  ///< (previous rows) × rows: W_hiddenᵀ, padded
    Eigen::MatrixXf gradient;  ///< round8(code_size + 3) × rows: [W_code | W_point]ᵀ, padded
  };
  void CompileFast();
  bool UseFast() const { return kernel_ == DecoderKernel::kAvx2; }
  void FastForwardBlock(Eigen::Index n, DecoderWorkspace* ws) const;
  // visit(layer, delta, ld): delta = d / d pre-activation (rows × n, leading dimension ld).
  using FastVisitor = std::function<void(int, const float*, int)>;
  void FastBackwardBlock(Eigen::Index n, DecoderWorkspace* ws, const FastVisitor& visit) const;
  void PrepareFastWorkspace(const Eigen::VectorXf& code, DecoderWorkspace* ws) const;

  DecoderArchitecture architecture_;
  std::vector<DecoderLayer> layers_;
  DecoderInfo info_;
  std::vector<CompiledLayer> compiled_;
  std::vector<FastLayer> fast_;
  Eigen::RowVectorXf fast_output_;  ///< output weights, padded
  int gradient_rows_ = 0;           ///< round8(code_size + 3)
  DecoderKernel kernel_ = DecoderKernel::kGeneric;
};

/// A point of the canonical frame mapped to the normalised object frame (k R p).
inline Eigen::Vector3f CanonicalToNormalised(const DecoderInfo& info, const Eigen::Vector3f& p) {
  return info.canonical_scale * (info.canonical_rotation * p);
}

}  // namespace dspslam::shape
