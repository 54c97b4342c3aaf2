#include "shape/sdf_decoder.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "shape/sdf_samples.h"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace dspslam::shape {
namespace {

[[noreturn]] void Invalid(const std::string& what) {
  throw std::invalid_argument("SdfDecoder: " + what);
}

bool AllFinite(const Eigen::Ref<const Eigen::MatrixXf>& m) { return m.allFinite(); }

// ---------------------------------------------------------------------------------------------
// AVX2 + FMA GEMM micro-kernels (runtime-dispatched; everything here has internal linkage and
// uses only intrinsics, so no AVX code can leak into shared inline functions).

#if defined(__x86_64__) || defined(__i386__)
#define DSPSLAM_DECODER_AVX2 1
#endif

enum class Epilogue { kStore, kBiasRelu, kMask };

#ifdef DSPSLAM_DECODER_AVX2
// C[i0:i0+R, j0:j0+NC] = A[i0:i0+R, :] · B[:, j0:j0+NC] (+ epilogue); column-major, R ∈ {8, 16}.
template <int R, int NC, Epilogue E>
__attribute__((target("avx2,fma"))) inline void Tile(int k, const float* A, int lda, const float* B,
                                                     int ldb, float* C, int ldc, const float* bias,
                                                     const float* mask, int ldm) {
  constexpr int V = R / 8;
  __m256 acc[NC][V];
  for (int c = 0; c < NC; ++c) {
    for (int v = 0; v < V; ++v) acc[c][v] = _mm256_setzero_ps();
  }
  for (int kk = 0; kk < k; ++kk) {
    __m256 a[V];
    for (int v = 0; v < V; ++v) a[v] = _mm256_loadu_ps(A + static_cast<long>(kk) * lda + 8 * v);
    for (int c = 0; c < NC; ++c) {
      const __m256 b = _mm256_broadcast_ss(B + static_cast<long>(c) * ldb + kk);
      for (int v = 0; v < V; ++v) acc[c][v] = _mm256_fmadd_ps(a[v], b, acc[c][v]);
    }
  }
  const __m256 zero = _mm256_setzero_ps();
  for (int c = 0; c < NC; ++c) {
    for (int v = 0; v < V; ++v) {
      __m256 x = acc[c][v];
      if constexpr (E == Epilogue::kBiasRelu) {
        x = _mm256_max_ps(_mm256_add_ps(x, _mm256_loadu_ps(bias + 8 * v)), zero);
      } else if constexpr (E == Epilogue::kMask) {
        const __m256 m = _mm256_loadu_ps(mask + static_cast<long>(c) * ldm + 8 * v);
        x = _mm256_and_ps(x, _mm256_cmp_ps(m, zero, _CMP_GT_OQ));
      }
      _mm256_storeu_ps(C + static_cast<long>(c) * ldc + 8 * v, x);
    }
  }
}

template <Epilogue E>
__attribute__((target("avx2,fma"))) void GemmAvx2(int m, int n, int k, const float* A, int lda,
                                                  const float* B, int ldb, float* C, int ldc,
                                                  const float* bias, const float* mask, int ldm) {
  constexpr int NC = 6;
  int j = 0;
  for (; j + NC <= n; j += NC) {
    const float* b = B + static_cast<long>(j) * ldb;
    float* c = C + static_cast<long>(j) * ldc;
    const float* mk = mask ? mask + static_cast<long>(j) * ldm : nullptr;
    int i = 0;
    for (; i + 16 <= m; i += 16) {
      Tile<16, NC, E>(k, A + i, lda, b, ldb, c + i, ldc, bias ? bias + i : nullptr,
                      mk ? mk + i : nullptr, ldm);
    }
    for (; i < m; i += 8) {
      Tile<8, NC, E>(k, A + i, lda, b, ldb, c + i, ldc, bias ? bias + i : nullptr,
                     mk ? mk + i : nullptr, ldm);
    }
  }
  for (; j < n; ++j) {
    const float* b = B + static_cast<long>(j) * ldb;
    float* c = C + static_cast<long>(j) * ldc;
    const float* mk = mask ? mask + static_cast<long>(j) * ldm : nullptr;
    int i = 0;
    for (; i + 16 <= m; i += 16) {
      Tile<16, 1, E>(k, A + i, lda, b, ldb, c + i, ldc, bias ? bias + i : nullptr,
                     mk ? mk + i : nullptr, ldm);
    }
    for (; i < m; i += 8) {
      Tile<8, 1, E>(k, A + i, lda, b, ldb, c + i, ldc, bias ? bias + i : nullptr,
                    mk ? mk + i : nullptr, ldm);
    }
  }
}
#endif

template <Epilogue E>
void Gemm(int m, int n, int k, const float* A, int lda, const float* B, int ldb, float* C, int ldc,
          const float* bias = nullptr, const float* mask = nullptr, int ldm = 0) {
#ifdef DSPSLAM_DECODER_AVX2
  GemmAvx2<E>(m, n, k, A, lda, B, ldb, C, ldc, bias, mask, ldm);
#else
  (void)m, (void)n, (void)k, (void)A, (void)lda, (void)B, (void)ldb, (void)C, (void)ldc;
  (void)bias, (void)mask, (void)ldm;
  throw std::logic_error("SdfDecoder: AVX2 kernel not compiled in");
#endif
}

int RoundUp8(int v) { return (v + 7) / 8 * 8; }

}  // namespace

// ---------------------------------------------------------------------------------------------
// DecoderArchitecture

void DecoderArchitecture::Check() const {
  auto fail = [](const std::string& field, const std::string& what) {
    throw std::invalid_argument("DecoderArchitecture." + field + ": " + what);
  };
  if (code_size < 1 || code_size > 4096) fail("code_size", "must be in [1, 4096]");
  if (hidden_layers < 1 || hidden_layers > 64) fail("hidden_layers", "must be in [1, 64]");
  if (width < 1 || width > 8192) fail("width", "must be in [1, 8192]");
  int previous = 0;
  for (int layer : reinject_layers) {
    if (layer < 1 || layer > hidden_layers - 1) {
      fail("reinject_layers",
           "layer " + std::to_string(layer) + " is outside [1, hidden_layers − 1]");
    }
    if (layer <= previous) fail("reinject_layers", "must be strictly increasing");
    previous = layer;
  }
  if (!reinject_layers.empty() && width <= code_size + 3) {
    fail("width", "must exceed code_size + 3 when inputs are re-injected");
  }
}

bool DecoderArchitecture::TakesInput(int layer) const {
  if (layer == 0) return true;
  return std::find(reinject_layers.begin(), reinject_layers.end(), layer) != reinject_layers.end();
}

int DecoderArchitecture::LayerOutputs(int layer) const {
  if (layer >= hidden_layers) return 1;
  if (layer + 1 < hidden_layers && TakesInput(layer + 1)) return width - (code_size + 3);
  return width;
}

int DecoderArchitecture::LayerHiddenInputs(int layer) const {
  return layer == 0 ? 0 : LayerOutputs(layer - 1);
}

int DecoderArchitecture::LayerInputs(int layer) const {
  return LayerHiddenInputs(layer) + (TakesInput(layer) ? code_size + 3 : 0);
}

long DecoderArchitecture::NumParameters() const {
  long total = 0;
  for (int l = 0; l < NumLinearLayers(); ++l) {
    total += static_cast<long>(LayerOutputs(l)) * (LayerInputs(l) + 1);
  }
  return total;
}

DecoderArchitecture DecoderArchitecture::DeepSdf() {
  DecoderArchitecture a;
  a.code_size = 64;
  a.hidden_layers = 8;
  a.width = 512;
  a.reinject_layers = {4};
  return a;
}

std::string DecoderArchitecture::Describe() const {
  std::ostringstream out;
  out << "code " << code_size << ", " << hidden_layers << "x" << width << ", reinject {";
  for (size_t i = 0; i < reinject_layers.size(); ++i) out << (i ? "," : "") << reinject_layers[i];
  out << "}";
  return out.str();
}

// ---------------------------------------------------------------------------------------------
// Construction

SdfDecoder::SdfDecoder(DecoderArchitecture architecture, std::vector<DecoderLayer> layers,
                       DecoderInfo info)
    : architecture_(std::move(architecture)), layers_(std::move(layers)), info_(std::move(info)) {
  architecture_.Check();
  const DecoderArchitecture& a = architecture_;
  if (static_cast<int>(layers_.size()) != a.NumLinearLayers()) {
    Invalid("expected " + std::to_string(a.NumLinearLayers()) + " layers, got " +
            std::to_string(layers_.size()));
  }
  for (int l = 0; l < a.NumLinearLayers(); ++l) {
    const DecoderLayer& layer = layers_[l];
    const std::string name = "layer " + std::to_string(l);
    if (layer.weight.rows() != a.LayerOutputs(l) || layer.weight.cols() != a.LayerInputs(l)) {
      Invalid(name + " weight is " + std::to_string(layer.weight.rows()) + "x" +
              std::to_string(layer.weight.cols()) + ", the architecture needs " +
              std::to_string(a.LayerOutputs(l)) + "x" + std::to_string(a.LayerInputs(l)));
    }
    if (layer.bias.size() != a.LayerOutputs(l)) {
      Invalid(name + " bias has " + std::to_string(layer.bias.size()) + " values, expected " +
              std::to_string(a.LayerOutputs(l)));
    }
    if (!AllFinite(layer.weight) || !AllFinite(layer.bias))
      Invalid(name + " has non-finite values");
  }
  const Eigen::Matrix3f& R = info_.canonical_rotation;
  if (!R.allFinite() ||
      (R.transpose() * R - Eigen::Matrix3f::Identity()).cwiseAbs().maxCoeff() > 1e-4f ||
      R.determinant() < 0.0f) {
    Invalid("canonical_rotation is not a rotation matrix");
  }
  if (!(info_.canonical_scale > 0.0f) || !std::isfinite(info_.canonical_scale)) {
    Invalid("canonical_scale must be positive and finite");
  }
  if (!std::isfinite(info_.metres_per_unit) || info_.metres_per_unit < 0.0f) {
    Invalid("metres_per_unit must be finite and ≥ 0");
  }
  if (!info_.mean_box.allFinite()) Invalid("mean_box has non-finite values");
  if (!std::isfinite(info_.clamp_distance) || !std::isfinite(info_.code_regularisation)) {
    Invalid("clamp_distance / code_regularisation must be finite");
  }
  if (info_.mean_code.size() == 0) info_.mean_code = Eigen::VectorXf::Zero(a.code_size);
  if (info_.mean_code.size() != a.code_size) {
    Invalid("mean_code has " + std::to_string(info_.mean_code.size()) + " values, expected " +
            std::to_string(a.code_size));
  }
  if (!info_.mean_code.allFinite()) Invalid("mean_code has non-finite values");
  if (info_.training_codes.size() > 0 && info_.training_codes.rows() != a.code_size) {
    Invalid("training_codes must have code_size rows");
  }
  if (info_.training_codes.size() == 0) info_.training_codes.resize(a.code_size, 0);
  if (!info_.training_codes.allFinite()) Invalid("training_codes has non-finite values");
  Compile();
  set_kernel(DecoderKernel::kAuto);
}

bool SdfDecoder::CpuHasAvx2() {
#ifdef DSPSLAM_DECODER_AVX2
  static const bool has = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  }();
  return has;
#else
  return false;
#endif
}

void SdfDecoder::set_kernel(DecoderKernel kernel) {
  if (kernel == DecoderKernel::kAuto) {
    const char* env = std::getenv("DSPSLAM_DECODER_KERNEL");
    const bool force_generic = env != nullptr && std::string(env) == "generic";
    kernel = !force_generic && CpuHasAvx2() ? DecoderKernel::kAvx2 : DecoderKernel::kGeneric;
  }
  if (kernel == DecoderKernel::kAvx2 && !CpuHasAvx2()) kernel = DecoderKernel::kGeneric;
  kernel_ = kernel;
  if (kernel_ == DecoderKernel::kAvx2 && fast_.empty()) CompileFast();
}

void SdfDecoder::CompileFast() {
  const DecoderArchitecture& a = architecture_;
  const int hidden = a.hidden_layers;
  gradient_rows_ = RoundUp8(a.code_size + 3);
  fast_.assign(hidden, FastLayer{});
  for (int l = 0; l < hidden; ++l) {
    FastLayer& f = fast_[l];
    const CompiledLayer& c = compiled_[l];
    const int out = static_cast<int>(c.bias.size());
    f.rows = RoundUp8(out);
    const bool next_takes_point = l + 1 < hidden && compiled_[l + 1].takes_input;
    f.ld = f.rows + (next_takes_point ? 3 : 0);
    const int prev_rows = l == 0 ? 0 : fast_[l - 1].rows;
    f.inputs = l == 0 ? 3 : fast_[l - 1].ld;
    f.forward.setZero(f.rows, f.inputs);
    if (l > 0) f.forward.topLeftCorner(out, c.w_hidden.cols()) = c.w_hidden;
    if (c.takes_input) f.forward.block(0, prev_rows, out, 3) = c.w_point;
    if (l > 0) {
      f.backward.setZero(prev_rows, f.rows);
      f.backward.topLeftCorner(c.w_hidden.cols(), out) = c.w_hidden.transpose();
    }
    if (c.takes_input) {
      f.gradient.setZero(gradient_rows_, f.rows);
      f.gradient.topLeftCorner(a.code_size, out) = c.w_code.transpose();
      f.gradient.block(a.code_size, 0, 3, out) = c.w_point.transpose();
    }
  }
  const CompiledLayer& last = compiled_[hidden];
  fast_output_.setZero(fast_[hidden - 1].rows);
  fast_output_.head(last.w_hidden.cols()) = last.w_hidden.row(0);
}

void SdfDecoder::Compile() {
  const DecoderArchitecture& a = architecture_;
  const int c = a.code_size;
  // W_x p_canon with p_canon = Rᵀ p_norm / k.
  const Eigen::Matrix3f frame = info_.canonical_rotation.transpose() / info_.canonical_scale;
  compiled_.clear();
  compiled_.resize(a.NumLinearLayers());
  for (int l = 0; l < a.NumLinearLayers(); ++l) {
    const Eigen::MatrixXf& w = layers_[l].weight;
    CompiledLayer& out = compiled_[l];
    const int h = a.LayerHiddenInputs(l);
    out.takes_input = l < a.hidden_layers && a.TakesInput(l);
    out.w_hidden = w.leftCols(h);
    if (out.takes_input) {
      out.w_code = w.middleCols(h, c);
      out.w_point = w.middleCols(h + c, 3) * frame;
    }
    out.bias = layers_[l].bias;
  }
}

SdfDecoder SdfDecoder::Random(const DecoderArchitecture& architecture, std::uint64_t seed,
                              bool geometric_init, float sphere_radius) {
  architecture.Check();
  const DecoderArchitecture& a = architecture;
  DeterministicRng rng(seed);
  std::vector<DecoderLayer> layers(a.NumLinearLayers());
  for (int l = 0; l < a.NumLinearLayers(); ++l) {
    const int rows = a.LayerOutputs(l), cols = a.LayerInputs(l);
    DecoderLayer& layer = layers[l];
    layer.weight.resize(rows, cols);
    layer.bias.resize(rows);
    const bool last = l == a.hidden_layers;
    if (!geometric_init) {
      const double bound = 1.0 / std::sqrt(static_cast<double>(cols));
      for (int j = 0; j < cols; ++j) {
        for (int i = 0; i < rows; ++i) {
          layer.weight(i, j) = static_cast<float>(rng.Uniform(-bound, bound));
        }
      }
      for (int i = 0; i < rows; ++i) layer.bias(i) = static_cast<float>(rng.Uniform(-bound, bound));
      continue;
    }
    // Geometric initialisation: the hidden part computes random ReLU features of x whose
    // average the output layer turns into ≈ |x| − r.
    if (last) {
      const double mean = std::sqrt(std::numbers::pi) / std::sqrt(static_cast<double>(cols));
      for (int j = 0; j < cols; ++j) {
        layer.weight(0, j) = static_cast<float>(mean + 1e-5 * rng.Normal());
      }
      layer.bias(0) = -sphere_radius;
      continue;
    }
    const double stddev = std::sqrt(2.0) / std::sqrt(static_cast<double>(rows));
    const int h = a.LayerHiddenInputs(l);
    for (int j = 0; j < cols; ++j) {
      for (int i = 0; i < rows; ++i) {
        const bool hidden_column = j < h;
        const bool point_column = j >= h + a.code_size;
        float value = 0.0f;
        // Layer 0: point columns random, code columns zero; re-injection layers: only the
        // hidden columns random, so the initial function equals the plain ReLU stack's.
        if ((l == 0 && point_column) || (l > 0 && hidden_column)) {
          value = static_cast<float>(stddev * rng.Normal());
        }
        layer.weight(i, j) = value;
      }
    }
    layer.bias.setZero();
  }
  DecoderInfo info;
  info.class_name = "random";
  info.provenance = "random weights, seed " + std::to_string(seed) +
                    (geometric_init ? ", geometric init" : ", uniform init");
  return SdfDecoder(a, std::move(layers), std::move(info));
}

const std::string& SdfDecoder::class_name() const { return info_.class_name; }
const DecoderArchitecture& SdfDecoder::architecture() const { return architecture_; }
int SdfDecoder::code_size() const { return architecture_.code_size; }

// ---------------------------------------------------------------------------------------------
// Evaluation

void SdfDecoder::PrepareWorkspace(const Eigen::VectorXf& code, DecoderWorkspace* ws) const {
  if (code.size() != architecture_.code_size) {
    throw std::invalid_argument("SdfDecoder: code has " + std::to_string(code.size()) +
                                " values, the decoder needs " +
                                std::to_string(architecture_.code_size));
  }
  const int hidden = architecture_.hidden_layers;
  ws->activations.resize(hidden);
  ws->code_bias.resize(hidden + 1);
  int max_rows = 1;
  for (int l = 0; l < hidden; ++l) {
    const CompiledLayer& layer = compiled_[l];
    const Eigen::Index rows = layer.bias.size();
    max_rows = std::max<int>(max_rows, static_cast<int>(rows));
    if (ws->activations[l].rows() != rows || ws->activations[l].cols() != kBlockSize) {
      ws->activations[l].resize(rows, kBlockSize);
    }
    if (layer.takes_input) {
      ws->code_bias[l].noalias() = layer.w_code * code;
      ws->code_bias[l] += layer.bias;
    } else {
      ws->code_bias[l] = layer.bias;
    }
  }
  if (ws->backward.rows() < max_rows || ws->backward.cols() != kBlockSize) {
    ws->backward.resize(max_rows, kBlockSize);
    ws->backward2.resize(max_rows, kBlockSize);
  }
  if (ws->points.cols() != kBlockSize) ws->points.resize(3, kBlockSize);
  if (ws->output.cols() != kBlockSize) ws->output.resize(kBlockSize);
}

void SdfDecoder::ForwardBlock(Eigen::Index n, DecoderWorkspace* ws) const {
  const int hidden = architecture_.hidden_layers;
  const auto x = ws->points.leftCols(n);
  for (int l = 0; l < hidden; ++l) {
    const CompiledLayer& layer = compiled_[l];
    auto a = ws->activations[l].leftCols(n);
    const Eigen::VectorXf& b = ws->code_bias[l];
    if (l > 0) {
      a.noalias() = layer.w_hidden * ws->activations[l - 1].leftCols(n);
      a.colwise() += b;
    }
    if (layer.takes_input) {
      const auto w0 = layer.w_point.col(0), w1 = layer.w_point.col(1), w2 = layer.w_point.col(2);
      if (l == 0) {
        for (Eigen::Index j = 0; j < n; ++j) {
          a.col(j) = b + w0 * x(0, j) + w1 * x(1, j) + w2 * x(2, j);
        }
      } else {
        for (Eigen::Index j = 0; j < n; ++j) {
          a.col(j) += w0 * x(0, j) + w1 * x(1, j) + w2 * x(2, j);
        }
      }
    }
    a = a.cwiseMax(0.0f);
  }
  const CompiledLayer& last = compiled_[hidden];
  auto u = ws->output.head(n);
  u.noalias() = last.w_hidden * ws->activations[hidden - 1].leftCols(n);
  u.array() += last.bias(0);
}

void SdfDecoder::BackwardBlock(Eigen::Index n, DecoderWorkspace* ws,
                               const DeltaVisitor& visit) const {
  const int hidden = architecture_.hidden_layers;
  // d / d a_{L−1} = w_Lᵀ · seed, masked by ReLU'.
  Eigen::MatrixXf* delta = &ws->backward;
  Eigen::MatrixXf* other = &ws->backward2;
  {
    const Eigen::Index rows = ws->activations[hidden - 1].rows();
    auto d = delta->topLeftCorner(rows, n);
    d.noalias() = compiled_[hidden].w_hidden.transpose() * ws->output.head(n);
    d = (ws->activations[hidden - 1].leftCols(n).array() > 0.0f).select(d, 0.0f);
  }
  for (int l = hidden - 1; l >= 0; --l) {
    const CompiledLayer& layer = compiled_[l];
    const Eigen::Index rows = layer.bias.size();
    auto d = delta->topLeftCorner(rows, n);
    if (layer.takes_input) visit(layer, d);
    if (l == 0) break;
    const Eigen::Index prev_rows = layer.w_hidden.cols();
    auto g = other->topLeftCorner(prev_rows, n);
    g.noalias() = layer.w_hidden.transpose() * d;
    g = (ws->activations[l - 1].leftCols(n).array() > 0.0f).select(g, 0.0f);
    std::swap(delta, other);
  }
}

// ---------------------------------------------------------------------------------------------
// AVX2 path

void SdfDecoder::PrepareFastWorkspace(const Eigen::VectorXf& code, DecoderWorkspace* ws) const {
  if (code.size() != architecture_.code_size) {
    throw std::invalid_argument("SdfDecoder: code has " + std::to_string(code.size()) +
                                " values, the decoder needs " +
                                std::to_string(architecture_.code_size));
  }
  const int hidden = architecture_.hidden_layers;
  ws->activations.resize(hidden);
  ws->code_bias.resize(hidden);
  int max_rows = 8;
  for (int l = 0; l < hidden; ++l) {
    const FastLayer& f = fast_[l];
    const CompiledLayer& c = compiled_[l];
    max_rows = std::max(max_rows, f.rows);
    if (ws->activations[l].rows() != f.ld || ws->activations[l].cols() != kBlockSize) {
      ws->activations[l].resize(f.ld, kBlockSize);
    }
    Eigen::VectorXf& cb = ws->code_bias[l];
    cb.setZero(f.rows);
    cb.head(c.bias.size()) = c.bias;
    if (c.takes_input) cb.head(c.bias.size()).noalias() += c.w_code * code;
  }
  if (ws->backward.rows() != max_rows || ws->backward.cols() != kBlockSize) {
    ws->backward.resize(max_rows, kBlockSize);
    ws->backward2.resize(max_rows, kBlockSize);
  }
  if (ws->gradient_rows.rows() != gradient_rows_ || ws->gradient_rows.cols() != kBlockSize) {
    ws->gradient_rows.resize(gradient_rows_, kBlockSize);
  }
  if (ws->points.cols() != kBlockSize) ws->points.resize(3, kBlockSize);
  if (ws->output.cols() != kBlockSize) ws->output.resize(kBlockSize);
}

void SdfDecoder::FastForwardBlock(Eigen::Index n, DecoderWorkspace* ws) const {
  const int hidden = architecture_.hidden_layers;
  const int cols = static_cast<int>(n);
  for (int l = 0; l < hidden; ++l) {
    const FastLayer& f = fast_[l];
    const float* input = ws->points.data();
    int ld_input = 3;
    if (l > 0) {
      Eigen::MatrixXf& prev = ws->activations[l - 1];
      if (compiled_[l].takes_input) {
        prev.block(fast_[l - 1].rows, 0, 3, n) = ws->points.leftCols(n);
      }
      input = prev.data();
      ld_input = fast_[l - 1].ld;
    }
    Gemm<Epilogue::kBiasRelu>(f.rows, cols, f.inputs, f.forward.data(), f.rows, input, ld_input,
                              ws->activations[l].data(), f.ld, ws->code_bias[l].data());
  }
  const FastLayer& last = fast_[hidden - 1];
  const Eigen::Map<const Eigen::MatrixXf, 0, Eigen::OuterStride<>> a(
      ws->activations[hidden - 1].data(), last.rows, n, Eigen::OuterStride<>(last.ld));
  ws->output.head(n).noalias() = fast_output_ * a;
  ws->output.head(n).array() += compiled_[hidden].bias(0);
}

void SdfDecoder::FastBackwardBlock(Eigen::Index n, DecoderWorkspace* ws,
                                   const FastVisitor& visit) const {
  const int hidden = architecture_.hidden_layers;
  const int cols = static_cast<int>(n);
  float* delta = ws->backward.data();
  float* other = ws->backward2.data();
  {
    const FastLayer& last = fast_[hidden - 1];
    const float* act = ws->activations[hidden - 1].data();
    for (Eigen::Index j = 0; j < n; ++j) {
      const float s = ws->output(j);
      float* d = delta + j * last.rows;
      const float* aj = act + j * last.ld;
      for (int i = 0; i < last.rows; ++i) d[i] = aj[i] > 0.0f ? fast_output_(i) * s : 0.0f;
    }
  }
  for (int l = hidden - 1; l >= 0; --l) {
    const FastLayer& f = fast_[l];
    if (compiled_[l].takes_input) visit(l, delta, f.rows);
    if (l == 0) break;
    const FastLayer& prev = fast_[l - 1];
    Gemm<Epilogue::kMask>(prev.rows, cols, f.rows, f.backward.data(), prev.rows, delta, f.rows,
                          other, prev.rows, nullptr, ws->activations[l - 1].data(), prev.ld);
    std::swap(delta, other);
  }
}

// ---------------------------------------------------------------------------------------------
// Public evaluation

void SdfDecoder::Evaluate(const Eigen::Matrix3Xf& points, const Eigen::VectorXf& code,
                          Eigen::VectorXf* sdf, DecoderWorkspace* workspace) const {
  DecoderWorkspace local;
  DecoderWorkspace* ws = workspace ? workspace : &local;
  const bool fast = UseFast();
  fast ? PrepareFastWorkspace(code, ws) : PrepareWorkspace(code, ws);
  const Eigen::Index total = points.cols();
  sdf->resize(total);
  const float k = info_.canonical_scale;
  for (Eigen::Index start = 0; start < total; start += kBlockSize) {
    const Eigen::Index n = std::min<Eigen::Index>(kBlockSize, total - start);
    ws->points.leftCols(n) = points.middleCols(start, n);
    fast ? FastForwardBlock(n, ws) : ForwardBlock(n, ws);
    for (Eigen::Index j = 0; j < n; ++j) (*sdf)(start + j) = k * std::tanh(ws->output(j));
  }
}

void SdfDecoder::EvaluateWithGradients(const Eigen::Matrix3Xf& points, const Eigen::VectorXf& code,
                                       Eigen::VectorXf* sdf, Eigen::Matrix3Xf* grad_point,
                                       Eigen::MatrixXf* grad_code,
                                       DecoderWorkspace* workspace) const {
  if (grad_point == nullptr && grad_code == nullptr) {
    Evaluate(points, code, sdf, workspace);
    return;
  }
  DecoderWorkspace local;
  DecoderWorkspace* ws = workspace ? workspace : &local;
  const bool fast = UseFast();
  fast ? PrepareFastWorkspace(code, ws) : PrepareWorkspace(code, ws);
  const Eigen::Index total = points.cols();
  const int c = architecture_.code_size;
  sdf->resize(total);
  if (grad_point) grad_point->setZero(3, total);
  if (grad_code) grad_code->setZero(c, total);
  const float k = info_.canonical_scale;
  Eigen::Index start = 0;
  Eigen::Index n = 0;
  const DeltaVisitor visit = [&](const CompiledLayer& layer,
                                 const Eigen::Ref<const Eigen::MatrixXf>& d) {
    if (grad_point) grad_point->middleCols(start, n).noalias() += layer.w_point.transpose() * d;
    if (grad_code) grad_code->middleCols(start, n).noalias() += layer.w_code.transpose() * d;
  };
  const FastVisitor fast_visit = [&](int l, const float* d, int ld) {
    const FastLayer& f = fast_[l];
    Gemm<Epilogue::kStore>(gradient_rows_, static_cast<int>(n), f.rows, f.gradient.data(),
                           gradient_rows_, d, ld, ws->gradient_rows.data(), gradient_rows_);
    const auto g = ws->gradient_rows.leftCols(n);
    if (grad_code) grad_code->middleCols(start, n) += g.topRows(c);
    if (grad_point) grad_point->middleCols(start, n) += g.middleRows(c, 3);
  };
  for (start = 0; start < total; start += kBlockSize) {
    n = std::min<Eigen::Index>(kBlockSize, total - start);
    ws->points.leftCols(n) = points.middleCols(start, n);
    fast ? FastForwardBlock(n, ws) : ForwardBlock(n, ws);
    for (Eigen::Index j = 0; j < n; ++j) {
      const float t = std::tanh(ws->output(j));
      (*sdf)(start + j) = k * t;
      ws->output(j) = k * (1.0f - t * t);  // d sdf / d u
    }
    fast ? FastBackwardBlock(n, ws, fast_visit) : BackwardBlock(n, ws, visit);
  }
}

void SdfDecoder::EvaluateWeightedCodeGradient(
    const Eigen::Matrix3Xf& points, const Eigen::VectorXf& code,
    const std::function<float(Eigen::Index, float)>& weight, Eigen::VectorXf* sdf,
    Eigen::VectorXf* grad_code_sum, DecoderWorkspace* workspace) const {
  DecoderWorkspace local;
  DecoderWorkspace* ws = workspace ? workspace : &local;
  const bool fast = UseFast();
  fast ? PrepareFastWorkspace(code, ws) : PrepareWorkspace(code, ws);
  const Eigen::Index total = points.cols();
  sdf->resize(total);
  grad_code_sum->setZero(architecture_.code_size);
  const float k = info_.canonical_scale;
  const DeltaVisitor visit = [&](const CompiledLayer& layer,
                                 const Eigen::Ref<const Eigen::MatrixXf>& d) {
    const Eigen::VectorXf row_sum = d.rowwise().sum();
    grad_code_sum->noalias() += layer.w_code.transpose() * row_sum;
  };
  Eigen::Index n = 0;
  const FastVisitor fast_visit = [&](int l, const float* d, int ld) {
    const CompiledLayer& layer = compiled_[l];
    const Eigen::Map<const Eigen::MatrixXf, 0, Eigen::OuterStride<>> delta(
        d, layer.bias.size(), n, Eigen::OuterStride<>(ld));
    const Eigen::VectorXf row_sum = delta.rowwise().sum();
    grad_code_sum->noalias() += layer.w_code.transpose() * row_sum;
  };
  for (Eigen::Index start = 0; start < total; start += kBlockSize) {
    n = std::min<Eigen::Index>(kBlockSize, total - start);
    ws->points.leftCols(n) = points.middleCols(start, n);
    fast ? FastForwardBlock(n, ws) : ForwardBlock(n, ws);
    for (Eigen::Index j = 0; j < n; ++j) {
      const float t = std::tanh(ws->output(j));
      const float value = k * t;
      (*sdf)(start + j) = value;
      ws->output(j) = weight(start + j, value) * k * (1.0f - t * t);
    }
    fast ? FastBackwardBlock(n, ws, fast_visit) : BackwardBlock(n, ws, visit);
  }
}

}  // namespace dspslam::shape
