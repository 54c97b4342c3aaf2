#pragma once
// Deterministic randomness for the simulator: the same seed gives the same numbers on every
// run, thread count and standard library. Sequential draws come from std::mt19937_64 (whose
// output the C++ standard fixes) with our own mappings to doubles (never std::*_distribution,
// whose algorithms differ between libraries); per-pixel and per-point noise comes from stateless
// hashes of (seed, frame, pixel, ...) so that it does not depend on the order of evaluation.
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>

namespace dspslam::sim {

/// SplitMix64 finaliser: a bijective 64-bit mix with good avalanche.
constexpr uint64_t Mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

/// Hash of several 64-bit words (order matters).
constexpr uint64_t Hash(uint64_t a) { return Mix64(a); }
constexpr uint64_t Hash(uint64_t a, uint64_t b) {
  return Mix64(Mix64(a) ^ (b * 0xd6e8feb86659fd93ULL));
}
constexpr uint64_t Hash(uint64_t a, uint64_t b, uint64_t c) { return Hash(Hash(a, b), c); }
constexpr uint64_t Hash(uint64_t a, uint64_t b, uint64_t c, uint64_t d) {
  return Hash(Hash(a, b, c), d);
}

/// Uniform double in [0, 1) from the top 53 bits of a 64-bit word.
constexpr double ToUnit(uint64_t bits) { return static_cast<double>(bits >> 11) * 0x1.0p-53; }
/// Uniform float in [0, 1) from the top 24 bits.
constexpr float ToUnitF(uint64_t bits) { return static_cast<float>(bits >> 40) * 0x1.0p-24f; }

/// Standard normal from two hash words (Box-Muller).
inline double HashNormal(uint64_t h) {
  const double u1 = ToUnit(h);
  const double u2 = ToUnit(Mix64(h ^ 0x5851f42d4c957f2dULL));
  return std::sqrt(-2.0 * std::log(1.0 - u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

/// Approximately standard normal from one hash word (Irwin–Hall sum of four 16-bit uniforms,
/// scaled to unit variance): cheap enough for per-pixel noise.
inline float HashNormalFast(uint64_t h) {
  const float s = static_cast<float>(h & 0xffff) + static_cast<float>((h >> 16) & 0xffff) +
                  static_cast<float>((h >> 32) & 0xffff) + static_cast<float>(h >> 48);
  return (s * (1.0f / 65536.0f) - 2.0f) * 1.7320508f;
}

/// A sequential generator: std::mt19937_64 plus explicit mappings.
class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(seed) {}

  uint64_t Bits() { return engine_(); }
  /// [0, 1)
  double Uniform() { return ToUnit(engine_()); }
  /// [lo, hi)
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  /// Integer in [lo, hi] (inclusive); lo <= hi.
  int UniformInt(int lo, int hi) {
    const double span = static_cast<double>(hi) - lo + 1.0;
    const int v = lo + static_cast<int>(std::floor(Uniform() * span));
    return v > hi ? hi : v;
  }
  bool Bernoulli(double p) { return Uniform() < p; }
  /// Standard normal (Box-Muller, one value per call).
  double Normal() {
    const double u1 = Uniform();
    const double u2 = Uniform();
    return std::sqrt(-2.0 * std::log(1.0 - u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }
  double Normal(double mean, double sigma) { return mean + sigma * Normal(); }
  /// An independent generator for sub-stream `stream` of `seed` (so adding draws to one part of
  /// the world does not shift the numbers of another).
  static Rng Stream(uint64_t seed, uint64_t stream, uint64_t sub = 0) {
    return Rng(Hash(seed, stream, sub));
  }

 private:
  std::mt19937_64 engine_;
};

}  // namespace dspslam::sim
