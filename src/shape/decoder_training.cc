#include "shape/decoder_training.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "core/error.h"
#include "core/timing.h"
#include "shape/shape_metrics.h"

namespace dspslam::shape {
namespace {

constexpr float kBeta1 = 0.9f;
constexpr float kBeta2 = 0.999f;
constexpr float kEpsilon = 1e-8f;

// Adam moments of one parameter block.
struct AdamMoments {
  Eigen::ArrayXXf m, v;
  void Init(Eigen::Index rows, Eigen::Index cols) {
    m.setZero(rows, cols);
    v.setZero(rows, cols);
  }
};

// One Adam step on `param` (any dense float block) with gradient `grad`; t is the 1-based step.
template <typename Param, typename Grad>
void AdamStep(Param&& param, const Grad& grad, AdamMoments* s, int t, float lr) {
  s->m = kBeta1 * s->m + (1.0f - kBeta1) * grad.array();
  s->v = kBeta2 * s->v + (1.0f - kBeta2) * grad.array().square();
  const float c1 = 1.0f - std::pow(kBeta1, static_cast<float>(t));
  const float c2 = 1.0f - std::pow(kBeta2, static_cast<float>(t));
  param.array() -= (lr / c1) * s->m / ((s->v / c2).sqrt() + kEpsilon);
}

// The clamped L1 loss of one sample and its straight-through derivative w.r.t. the prediction.
inline float ClampedL1(float predicted, float target, float delta, float* derivative) {
  const float p = std::clamp(predicted, -delta, delta);
  const float t = std::clamp(target, -delta, delta);
  const float r = p - t;
  *derivative = r > 0.0f ? 1.0f : (r < 0.0f ? -1.0f : 0.0f);
  return std::abs(r);
}

// Gradient of one chunk of a mini-batch (consecutive shapes, `points` samples each).
struct ChunkWork {
  std::vector<int> shapes;  // training shape indices
  Eigen::Matrix3Xf x;       // 3 × n samples, shape by shape
  Eigen::VectorXf target;   // n
  // Outputs.
  std::vector<Eigen::MatrixXf> d_weight;
  std::vector<Eigen::VectorXf> d_bias;
  Eigen::MatrixXf d_code;  // code_size × shapes.size()
  double loss_sum = 0.0;
  // Scratch.
  std::vector<Eigen::MatrixXf> act;
  Eigen::MatrixXf delta, next;
  Eigen::RowVectorXf seed;
};

void ChunkGradient(const DecoderArchitecture& a, const std::vector<DecoderLayer>& params,
                   const Eigen::MatrixXf& codes, int points, float delta_clamp, float inv_total,
                   ChunkWork* w) {
  const int hidden = a.hidden_layers;
  const int c = a.code_size;
  const Eigen::Index n = w->x.cols();
  const int num_shapes = static_cast<int>(w->shapes.size());
  w->act.resize(hidden);
  w->d_weight.resize(a.NumLinearLayers());
  w->d_bias.resize(a.NumLinearLayers());
  for (int l = 0; l < a.NumLinearLayers(); ++l) {
    w->d_weight[l].setZero(params[l].weight.rows(), params[l].weight.cols());
    w->d_bias[l].setZero(params[l].bias.size());
  }
  w->d_code.setZero(c, num_shapes);
  // Forward.
  for (int l = 0; l < hidden; ++l) {
    const Eigen::MatrixXf& W = params[l].weight;
    const int h = a.LayerHiddenInputs(l);
    Eigen::MatrixXf& A = w->act[l];
    if (l > 0) {
      A.noalias() = W.leftCols(h) * w->act[l - 1];
    } else {
      A.setZero(W.rows(), n);
    }
    if (a.TakesInput(l)) {
      A.noalias() += W.rightCols(3) * w->x;
      for (int j = 0; j < num_shapes; ++j) {
        const Eigen::VectorXf cb = W.middleCols(h, c) * codes.col(w->shapes[j]) + params[l].bias;
        A.middleCols(static_cast<Eigen::Index>(j) * points, points).colwise() += cb;
      }
    } else {
      A.colwise() += params[l].bias;
    }
    A = A.cwiseMax(0.0f);
  }
  const DecoderLayer& out = params[hidden];
  w->seed.noalias() = out.weight * w->act[hidden - 1];
  double loss = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const float f = std::tanh(w->seed(i) + out.bias(0));
    float d = 0.0f;
    loss += ClampedL1(f, w->target(i), delta_clamp, &d);
    w->seed(i) = d * (1.0f - f * f) * inv_total;
  }
  w->loss_sum = loss;
  // Backward.
  w->d_weight[hidden].noalias() += w->seed * w->act[hidden - 1].transpose();
  w->d_bias[hidden](0) += w->seed.sum();
  w->delta.noalias() = out.weight.transpose() * w->seed;
  w->delta = (w->act[hidden - 1].array() > 0.0f).select(w->delta, 0.0f);
  for (int l = hidden - 1; l >= 0; --l) {
    const Eigen::MatrixXf& W = params[l].weight;
    const int h = a.LayerHiddenInputs(l);
    if (l > 0) w->d_weight[l].leftCols(h).noalias() += w->delta * w->act[l - 1].transpose();
    if (a.TakesInput(l)) {
      w->d_weight[l].rightCols(3).noalias() += w->delta * w->x.transpose();
      for (int j = 0; j < num_shapes; ++j) {
        const Eigen::VectorXf r =
            w->delta.middleCols(static_cast<Eigen::Index>(j) * points, points).rowwise().sum();
        w->d_bias[l] += r;
        w->d_weight[l].middleCols(h, c).noalias() += r * codes.col(w->shapes[j]).transpose();
        w->d_code.col(j).noalias() += W.middleCols(h, c).transpose() * r;
      }
    } else {
      w->d_bias[l] += w->delta.rowwise().sum();
    }
    if (l == 0) break;
    w->next.noalias() = W.leftCols(h).transpose() * w->delta;
    w->delta = (w->act[l - 1].array() > 0.0f).select(w->next, 0.0f);
  }
}

// Runs work(i) for i in [0, n) on up to `threads` threads (i = t, t + T, ...), rethrowing the
// first exception.
template <typename Work>
void ParallelFor(int n, int threads, const Work& work) {
  threads = std::max(1, std::min(threads, n));
  if (threads == 1) {
    for (int i = 0; i < n; ++i) work(i);
    return;
  }
  std::vector<std::exception_ptr> errors(threads);
  std::vector<std::thread> pool;
  pool.reserve(threads - 1);
  auto run = [&](int t) {
    try {
      for (int i = t; i < n; i += threads) work(i);
    } catch (...) {
      errors[t] = std::current_exception();
    }
  };
  for (int t = 1; t < threads; ++t) pool.emplace_back(run, t);
  run(0);
  for (std::thread& th : pool) th.join();
  for (const std::exception_ptr& e : errors) {
    if (e) std::rethrow_exception(e);
  }
}

std::string FormatDouble(double v) {
  std::ostringstream out;
  out.precision(6);
  out << v;
  return out.str();
}

}  // namespace

DecoderArchitecture ShippedArchitecture() {
  DecoderArchitecture a;
  a.code_size = 16;
  a.hidden_layers = 4;
  a.width = 64;
  a.reinject_layers = {2};
  return a;
}

void DecoderTrainingOptions::Check() const {
  auto fail = [](const std::string& field, const std::string& what) {
    throw std::invalid_argument("DecoderTrainingOptions." + field + ": " + what);
  };
  architecture.Check();
  if (epochs < 1) fail("epochs", "must be ≥ 1");
  if (shapes_per_batch < 1) fail("shapes_per_batch", "must be ≥ 1");
  if (points_per_shape < 1) fail("points_per_shape", "must be ≥ 1");
  if (chunk_shapes < 1) fail("chunk_shapes", "must be ≥ 1");
  if (!(decoder_learning_rate > 0.0)) fail("decoder_learning_rate", "must be positive");
  if (!(code_learning_rate >= 0.0)) fail("code_learning_rate", "must be ≥ 0");
  for (double f : lr_drops) {
    if (!(f > 0.0 && f < 1.0)) fail("lr_drops", "fractions must be in (0, 1)");
  }
  if (!(lr_drop_factor > 0.0 && lr_drop_factor <= 1.0)) fail("lr_drop_factor", "must be in (0, 1]");
  if (!(clamp_distance > 0.0)) fail("clamp_distance", "must be positive");
  if (!(code_regularisation >= 0.0)) fail("code_regularisation", "must be ≥ 0");
  if (!(code_init_stddev >= 0.0)) fail("code_init_stddev", "must be ≥ 0");
  if (!(init_sphere_radius > 0.0f)) fail("init_sphere_radius", "must be positive");
  if (threads < 1) fail("threads", "must be ≥ 1");
}

DecoderTrainingResult TrainDecoder(const std::vector<SdfSamples>& shapes,
                                   const DecoderTrainingOptions& options,
                                   const std::string& class_name, const std::string& provenance) {
  options.Check();
  if (shapes.empty()) throw std::invalid_argument("TrainDecoder: no training shapes");
  for (const SdfSamples& s : shapes) {
    if (s.size() < 1 || s.sdf.size() != s.size()) {
      throw std::invalid_argument("TrainDecoder: shape '" + s.name + "' has no samples");
    }
  }
  const core::Timer timer;
  const DecoderArchitecture& a = options.architecture;
  const int num_shapes = static_cast<int>(shapes.size());
  const int c = a.code_size;
  const int points = options.points_per_shape;
  const float delta_clamp = static_cast<float>(options.clamp_distance);
  const float lambda = static_cast<float>(options.code_regularisation);

  // Parameters and their Adam state.
  std::vector<DecoderLayer> params =
      SdfDecoder::Random(a, DeriveSeed(options.seed, 1), options.geometric_init,
                         options.init_sphere_radius)
          .layers();
  std::vector<AdamMoments> adam_w(params.size()), adam_b(params.size());
  for (size_t l = 0; l < params.size(); ++l) {
    adam_w[l].Init(params[l].weight.rows(), params[l].weight.cols());
    adam_b[l].Init(params[l].bias.size(), 1);
  }
  Eigen::MatrixXf codes(c, num_shapes);
  {
    DeterministicRng rng(DeriveSeed(options.seed, 2));
    const double sigma =
        options.code_init_stddev > 0.0 ? options.code_init_stddev : 1.0 / std::sqrt(double(c));
    for (int s = 0; s < num_shapes; ++s) {
      for (int k = 0; k < c; ++k) codes(k, s) = static_cast<float>(sigma * rng.Normal());
    }
  }
  std::vector<AdamMoments> adam_code(num_shapes);
  std::vector<int> code_steps(num_shapes, 0);
  for (AdamMoments& m : adam_code) m.Init(c, 1);

  DeterministicRng rng(DeriveSeed(options.seed, 3));
  Eigen::Index max_samples = 0;
  for (const SdfSamples& s : shapes) max_samples = std::max(max_samples, s.size());
  const int rounds = static_cast<int>((max_samples + points - 1) / points);
  std::vector<std::vector<int>> permutation(num_shapes);
  std::vector<int> shape_order(num_shapes);

  DecoderTrainingResult result{SdfDecoder::Random(a, 0), {}, {}, 0.0, 0.0};
  int step = 0;
  const int chunks_max =
      (options.shapes_per_batch + options.chunk_shapes - 1) / options.chunk_shapes;
  std::vector<ChunkWork> work(chunks_max);
  for (int epoch = 0; epoch < options.epochs; ++epoch) {
    double factor = 1.0;
    for (double f : options.lr_drops) {
      if (epoch >= static_cast<int>(std::lround(f * options.epochs)))
        factor *= options.lr_drop_factor;
    }
    const float lr_w = static_cast<float>(options.decoder_learning_rate * factor);
    const float lr_z = static_cast<float>(options.code_learning_rate * factor);
    // Fresh sample permutations per shape.
    for (int s = 0; s < num_shapes; ++s) {
      std::vector<int>& p = permutation[s];
      p.resize(shapes[s].size());
      std::iota(p.begin(), p.end(), 0);
      for (int i = static_cast<int>(p.size()) - 1; i > 0; --i) std::swap(p[i], p[rng.Index(i + 1)]);
    }
    double epoch_loss = 0.0;
    double epoch_count = 0.0;
    for (int round = 0; round < rounds; ++round) {
      std::iota(shape_order.begin(), shape_order.end(), 0);
      for (int i = num_shapes - 1; i > 0; --i)
        std::swap(shape_order[i], shape_order[rng.Index(i + 1)]);
      for (int first = 0; first < num_shapes; first += options.shapes_per_batch) {
        const int batch = std::min(options.shapes_per_batch, num_shapes - first);
        const int num_chunks = (batch + options.chunk_shapes - 1) / options.chunk_shapes;
        const float inv_total = 1.0f / static_cast<float>(batch * points);
        for (int k = 0; k < num_chunks; ++k) {
          ChunkWork& w = work[k];
          const int begin = first + k * options.chunk_shapes;
          const int end = std::min(first + batch, begin + options.chunk_shapes);
          w.shapes.assign(shape_order.begin() + begin, shape_order.begin() + end);
          const Eigen::Index n = static_cast<Eigen::Index>(w.shapes.size()) * points;
          w.x.resize(3, n);
          w.target.resize(n);
          for (size_t j = 0; j < w.shapes.size(); ++j) {
            const int s = w.shapes[j];
            const std::vector<int>& p = permutation[s];
            const Eigen::Index size = static_cast<Eigen::Index>(p.size());
            for (int q = 0; q < points; ++q) {
              const int index = p[(static_cast<Eigen::Index>(round) * points + q) % size];
              const Eigen::Index col = static_cast<Eigen::Index>(j) * points + q;
              w.x.col(col) = shapes[s].points.col(index);
              w.target(col) = shapes[s].sdf(index);
            }
          }
        }
        ParallelFor(num_chunks, options.threads, [&](int k) {
          ChunkGradient(a, params, codes, points, delta_clamp, inv_total, &work[k]);
        });
        // Reduce in chunk order, then step.
        ++step;
        for (size_t l = 0; l < params.size(); ++l) {
          Eigen::MatrixXf gw = work[0].d_weight[l];
          Eigen::VectorXf gb = work[0].d_bias[l];
          for (int k = 1; k < num_chunks; ++k) {
            gw += work[k].d_weight[l];
            gb += work[k].d_bias[l];
          }
          AdamStep(params[l].weight, gw, &adam_w[l], step, lr_w);
          AdamStep(params[l].bias, gb, &adam_b[l], step, lr_w);
        }
        for (int k = 0; k < num_chunks; ++k) {
          const ChunkWork& w = work[k];
          epoch_loss += w.loss_sum;
          epoch_count += static_cast<double>(w.x.cols());
          for (size_t j = 0; j < w.shapes.size(); ++j) {
            const int s = w.shapes[j];
            const Eigen::VectorXf g = w.d_code.col(j) + (2.0f * lambda / batch) * codes.col(s);
            AdamStep(codes.col(s), g, &adam_code[s], ++code_steps[s], lr_z);
          }
        }
      }
    }
    const double loss = epoch_loss / std::max(1.0, epoch_count);
    result.epoch_losses.push_back(loss);
    TrainingProgress progress;
    progress.epoch = epoch + 1;
    progress.epochs = options.epochs;
    progress.loss = loss;
    progress.mean_code_norm = codes.colwise().norm().mean();
    progress.decoder_learning_rate = lr_w;
    progress.elapsed_s = timer.ElapsedMs() / 1000.0;
    const int log_every = std::max(1, options.epochs / 10);
    spdlog::log(progress.epoch % log_every == 0 || progress.epoch == options.epochs
                    ? spdlog::level::info
                    : spdlog::level::debug,
                "train-decoder {}: epoch {}/{} loss {:.6f} mean |z| {:.3f} lr {:.2g} ({:.1f} s)",
                class_name, progress.epoch, progress.epochs, loss, progress.mean_code_norm,
                progress.decoder_learning_rate, progress.elapsed_s);
    if (options.on_epoch) options.on_epoch(progress);
  }
  result.final_loss = result.epoch_losses.back();

  DecoderInfo info;
  info.class_name = class_name;
  double metres = 0.0;
  Eigen::Vector3d box = Eigen::Vector3d::Zero();
  for (const SdfSamples& s : shapes) {
    metres += s.normalisation.scale;
    box += s.normalisation.box / s.normalisation.scale;
  }
  info.metres_per_unit = static_cast<float>(metres / num_shapes);
  info.mean_box = (box / num_shapes).cast<float>();
  info.clamp_distance = delta_clamp;
  info.code_regularisation = lambda;
  info.mean_code = codes.rowwise().mean();
  info.training_codes = codes;
  Eigen::Index total_samples = 0;
  for (const SdfSamples& s : shapes) total_samples += s.size();
  std::ostringstream text;
  text << provenance << (provenance.empty() ? "" : "\n")
       << "trainer: dspslam TrainDecoder (auto-decoder, clamped L1, Adam)"
       << "\narchitecture: " << a.Describe() << "\nshapes: " << num_shapes
       << ", samples: " << total_samples << "\nepochs: " << options.epochs
       << ", batch: " << options.shapes_per_batch << " shapes x " << points << " points"
       << "\nlearning rates: decoder " << FormatDouble(options.decoder_learning_rate) << ", codes "
       << FormatDouble(options.code_learning_rate) << ", x" << FormatDouble(options.lr_drop_factor)
       << " at";
  for (double f : options.lr_drops) text << " " << FormatDouble(f);
  text << " of the epochs\nclamp: " << FormatDouble(options.clamp_distance)
       << ", code regularisation: " << FormatDouble(options.code_regularisation)
       << "\nseed: " << options.seed
       << "\nfinal loss (mean clamped L1, normalised): " << FormatDouble(result.final_loss);
  info.provenance = text.str();
  result.decoder = SdfDecoder(a, std::move(params), std::move(info));
  result.codes = codes;
  result.time_s = timer.ElapsedMs() / 1000.0;
  return result;
}

// ---------------------------------------------------------------------------------------------
// Training data

std::vector<SdfSamples> SampleFamilyShapes(const ShapeFamily& family, int num_shapes,
                                           std::uint64_t first_seed,
                                           const SdfSampleOptions& options, std::uint64_t seed,
                                           int threads) {
  options.Check();
  if (num_shapes < 1) throw std::invalid_argument("SampleFamilyShapes: num_shapes must be ≥ 1");
  std::vector<SdfSamples> result(num_shapes);
  ParallelFor(num_shapes, threads, [&](int i) {
    const std::uint64_t shape_seed = first_seed + static_cast<std::uint64_t>(i);
    const ParametricShape shape = family.Build(family.Sample(shape_seed));
    result[i] = SampleShapeSdf(shape, options, DeriveSeed(seed, static_cast<std::uint64_t>(i)));
    result[i].name = family.name() + " seed " + std::to_string(shape_seed);
  });
  return result;
}

std::vector<SdfSamples> SampleMeshFolder(const std::filesystem::path& dir,
                                         const SdfSampleOptions& options, std::uint64_t seed,
                                         int max_shapes, int threads) {
  namespace fs = std::filesystem;
  options.Check();
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) core::ThrowInputError(dir.string(), "not a folder");
  std::vector<fs::path> files;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir, ec)) {
    if (!entry.is_regular_file()) continue;
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
    if (ext == ".ply" || ext == ".obj") files.push_back(entry.path());
  }
  if (ec) core::ThrowInputError(dir.string(), "cannot list the folder: " + ec.message());
  std::sort(files.begin(), files.end());
  if (max_shapes > 0 && static_cast<int>(files.size()) > max_shapes) files.resize(max_shapes);
  if (files.empty()) core::ThrowInputError(dir.string(), "no .ply or .obj meshes in the folder");
  std::vector<SdfSamples> result(files.size());
  ParallelFor(static_cast<int>(files.size()), threads, [&](int i) {
    const Mesh mesh = ReadMesh(files[i]);
    try {
      result[i] = SampleMeshSdf(mesh, options, DeriveSeed(seed, static_cast<std::uint64_t>(i)));
    } catch (const std::invalid_argument& e) {
      core::ThrowInputError(files[i].string(), std::string("unusable mesh: ") + e.what());
    }
    result[i].name = files[i].filename().string();
  });
  return result;
}

// ---------------------------------------------------------------------------------------------
// Code-only fit

void SdfFitOptions::Check() const {
  auto fail = [](const std::string& field, const std::string& what) {
    throw std::invalid_argument("SdfFitOptions." + field + ": " + what);
  };
  if (iterations < 0) fail("iterations", "must be ≥ 0");
  if (batch_size < 1) fail("batch_size", "must be ≥ 1");
  if (!(learning_rate > 0.0)) fail("learning_rate", "must be positive");
  if (!(final_learning_rate > 0.0)) fail("final_learning_rate", "must be positive");
  if (!(clamp_distance >= 0.0)) fail("clamp_distance", "must be ≥ 0");
}

namespace {

double MeanClampedL1(const SdfDecoder& decoder, const SdfSamples& samples,
                     const Eigen::VectorXf& code, float delta, DecoderWorkspace* ws) {
  Eigen::VectorXf sdf;
  decoder.Evaluate(samples.points, code, &sdf, ws);
  double sum = 0.0;
  for (Eigen::Index i = 0; i < sdf.size(); ++i) {
    float d = 0.0f;
    sum += ClampedL1(sdf(i), samples.sdf(i), delta, &d);
  }
  return sum / std::max<Eigen::Index>(1, sdf.size());
}

}  // namespace

SdfFitResult FitCodeToSdfSamples(const SdfDecoder& decoder, const SdfSamples& samples,
                                 const SdfFitOptions& options,
                                 const Eigen::VectorXf* initial_code) {
  options.Check();
  const core::Timer timer;
  const Eigen::Index n = samples.size();
  if (n < 1 || samples.sdf.size() != n) {
    throw std::invalid_argument("FitCodeToSdfSamples: need one SDF value per sample (and > 0)");
  }
  const int c = decoder.code_size();
  Eigen::VectorXf code = initial_code ? *initial_code : decoder.mean_code();
  if (code.size() != c) throw std::invalid_argument("FitCodeToSdfSamples: wrong initial code size");
  const float delta = static_cast<float>(
      options.clamp_distance > 0.0 ? options.clamp_distance : decoder.info().clamp_distance);
  const float lambda =
      static_cast<float>(options.code_regularisation >= 0.0 ? options.code_regularisation
                                                            : decoder.info().code_regularisation);
  DecoderWorkspace ws;
  SdfFitResult result;
  result.initial_loss = MeanClampedL1(decoder, samples, code, delta, &ws);

  const Eigen::Index batch = std::min<Eigen::Index>(options.batch_size, n);
  std::vector<Eigen::Index> order(n);
  std::iota(order.begin(), order.end(), 0);
  DeterministicRng rng(options.seed);
  for (Eigen::Index i = n - 1; i > 0; --i) {
    std::swap(order[i], order[rng.Index(static_cast<int>(i + 1))]);
  }
  Eigen::Matrix3Xf points(3, batch);
  Eigen::VectorXf target(batch), sdf, grad;
  AdamMoments adam;
  adam.Init(c, 1);
  Eigen::Index cursor = 0;
  const double decay = options.iterations > 1
                           ? std::pow(options.final_learning_rate / options.learning_rate,
                                      1.0 / (options.iterations - 1))
                           : 1.0;
  for (int it = 0; it < options.iterations; ++it) {
    for (Eigen::Index j = 0; j < batch; ++j) {
      const Eigen::Index i = order[(cursor + j) % n];
      points.col(j) = samples.points.col(i);
      target(j) = samples.sdf(i);
    }
    cursor = (cursor + batch) % n;
    const float inv = 1.0f / static_cast<float>(batch);
    decoder.EvaluateWeightedCodeGradient(
        points, code,
        [&](Eigen::Index j, float value) {
          float d = 0.0f;
          ClampedL1(value, target(j), delta, &d);
          return d * inv;
        },
        &sdf, &grad, &ws);
    grad += (2.0f * lambda) * code;
    const float lr = static_cast<float>(options.learning_rate * std::pow(decay, it));
    AdamStep(code, grad, &adam, it + 1, lr);
  }
  result.code = code;
  result.iterations = options.iterations;
  result.loss = MeanClampedL1(decoder, samples, code, delta, &ws);
  result.time_ms = timer.ElapsedMs();
  return result;
}

Mesh DecoderMesh(const SdfDecoder& decoder, const Eigen::VectorXf& code, int resolution,
                 double extent) {
  MarchingCubesOptions options;
  options.resolution = resolution;
  options.refine_margin = 2.0;
  const BatchSdf sdf = [&decoder, code, ws = DecoderWorkspace{}](const Eigen::Matrix3Xf& p,
                                                                 Eigen::VectorXf* out) mutable {
    decoder.Evaluate(p, code, out, &ws);
  };
  const Eigen::AlignedBox3d box(Eigen::Vector3d::Constant(-extent),
                                Eigen::Vector3d::Constant(extent));
  return MarchingCubes(sdf, box, options);
}

Mesh DenormaliseMesh(const Mesh& mesh, const SdfNormalisation& normalisation) {
  Mesh out = mesh;
  const Eigen::Vector3f center = normalisation.center.cast<float>();
  const float scale = static_cast<float>(normalisation.scale);
  for (Eigen::Vector3f& v : out.vertices) v = v * scale + center;
  return out;
}

HeldOutReport EvaluateHeldOut(const SdfDecoder& decoder, const ShapeFamily& family,
                              const HeldOutOptions& options) {
  HeldOutReport report;
  report.shapes.resize(std::max(0, options.shapes));
  ParallelFor(options.shapes, options.threads, [&](int i) {
    HeldOutShape& out = report.shapes[i];
    out.seed = options.first_seed + static_cast<std::uint64_t>(i);
    const ParametricShape shape = family.Build(family.Sample(out.seed));
    const SdfSamples samples = SampleShapeSdf(shape, options.samples, DeriveSeed(out.seed, 77));
    const SdfFitResult fit = FitCodeToSdfSamples(decoder, samples, options.fit);
    out.fit_loss = fit.loss;
    out.fit_ms = fit.time_ms;
    const Mesh predicted = DenormaliseMesh(DecoderMesh(decoder, fit.code, options.mesh_resolution),
                                           samples.normalisation);
    const Mesh reference = shape.ToMesh(options.reference_resolution);
    out.diagonal_m = shape.BoxDimensions().norm();
    if (predicted.empty()) {
      out.chamfer_m = out.diagonal_m;  // nothing reconstructed: count as a total failure
    } else {
      const ShapeComparison cmp = CompareMeshes(predicted, reference);
      out.chamfer_m = cmp.chamfer.chamfer;
      out.fscore = cmp.fscore.fscore;
    }
    out.chamfer_percent = 100.0 * out.chamfer_m / out.diagonal_m;
  });
  std::vector<double> chamfer, fscore;
  for (const HeldOutShape& s : report.shapes) {
    chamfer.push_back(s.chamfer_percent);
    fscore.push_back(s.fscore);
  }
  if (!chamfer.empty()) {
    report.median_chamfer_percent = core::Percentile(chamfer, 0.5);
    report.max_chamfer_percent = *std::max_element(chamfer.begin(), chamfer.end());
    report.median_fscore = core::Percentile(fscore, 0.5);
  }
  return report;
}

}  // namespace dspslam::shape
