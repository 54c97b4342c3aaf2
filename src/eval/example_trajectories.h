#pragma once
// Deterministic trajectories for the tests and for tests/data/example_{gt,est}.tum (header only;
// not part of the library). The random numbers come from std::mt19937, whose sequence the C++
// standard fixes, turned into normal samples with Box–Muller here (std::normal_distribution
// differs between standard libraries), so every platform generates the same data.
#include <fmt/format.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <numbers>
#include <random>
#include <string>

#include "core/files.h"
#include "geometry/sim3.h"
#include "geometry/so3.h"
#include "io/trajectory.h"
#include "io/trajectory_io.h"

namespace dspslam::eval::testdata {

class DeterministicRng {
 public:
  explicit DeterministicRng(uint32_t seed) : engine_(seed) {}
  /// Uniform in (0, 1).
  double Uniform() { return (static_cast<double>(engine_()) + 0.5) / 4294967296.0; }
  /// Standard normal (Box–Muller).
  double Normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double r = std::sqrt(-2.0 * std::log(Uniform()));
    const double a = 2.0 * std::numbers::pi * Uniform();
    spare_ = r * std::sin(a);
    has_spare_ = true;
    return r * std::cos(a);
  }
  geometry::Vec3 Normal3() {
    const double x = Normal();
    const double y = Normal();
    const double z = Normal();
    return {x, y, z};
  }

 private:
  std::mt19937 engine_;
  bool has_spare_ = false;
  double spare_ = 0;
};

/// Body pose at time s (seconds) on a smooth winding 3D road, about 5–6 m/s: heading along the
/// velocity, small pitch and roll oscillations.
inline geometry::SE3 SmoothPathPose(double s) {
  const geometry::Vec3 p(5.0 * s + 8.0 * std::sin(0.15 * s),
                         25.0 * std::sin(0.08 * s) + 5.0 * std::sin(0.31 * s),
                         1.5 * std::sin(0.21 * s));
  const double dx = 5.0 + 1.2 * std::cos(0.15 * s);
  const double dy = 2.0 * std::cos(0.08 * s) + 1.55 * std::cos(0.31 * s);
  const double yaw = std::atan2(dy, dx);
  const double pitch = 0.05 * std::sin(0.4 * s);
  const double roll = 0.04 * std::sin(0.27 * s);
  const geometry::Mat3 R = (Eigen::AngleAxisd(yaw, geometry::Vec3::UnitZ()) *
                            Eigen::AngleAxisd(pitch, geometry::Vec3::UnitY()) *
                            Eigen::AngleAxisd(roll, geometry::Vec3::UnitX()))
                               .toRotationMatrix();
  return geometry::SE3(R, p);
}

/// n poses of SmoothPathPose every period_ns, the first at t0_ns (400 poses at 10 Hz ≈ 220 m).
inline io::Trajectory MakeSmoothPath(std::size_t n, int64_t t0_ns = 0,
                                     int64_t period_ns = 100'000'000) {
  io::Trajectory trajectory;
  trajectory.reserve(n);
  for (std::size_t k = 0; k < n; ++k) {
    const int64_t offset_ns = static_cast<int64_t>(k) * period_ns;
    trajectory.push_back(
        {t0_ns + offset_ns, SmoothPathPose(static_cast<double>(offset_ns) * 1e-9)});
  }
  return trajectory;
}

/// The data behind tests/data/example_gt.tum and example_est.tum.
///  gt:  kExampleGtPoses poses at 10 Hz from t = 1 700 000 000 s on SmoothPathPose (≈ 245 m).
///  est: the same poses seen in another frame with another scale, p_est = T_gt_est⁻¹ p_gt, with
///       Gaussian noise (kExamplePositionSigmaM per axis on the position, in ground-truth
///       metres; kExampleRotationSigmaDeg per axis on the rotation, on the right), stamps
///       jittered uniformly within ±kExampleJitterMs (rounded to µs), and poses dropped: every
///       index k with k % 17 == 5 and the gap 300 ≤ k < 320 (tracking lost).
inline constexpr std::size_t kExampleGtPoses = 450;
inline constexpr int64_t kExampleT0Ns = 1'700'000'000'000'000'000;
inline constexpr double kExampleScale = 2.5;  ///< s of T_gt_est: the estimate is 2.5× too small
inline constexpr double kExampleAngleDeg = 40.0;
inline constexpr double kExamplePositionSigmaM = 0.05;
inline constexpr double kExampleRotationSigmaDeg = 0.2;
inline constexpr double kExampleJitterMs = 3.0;
inline constexpr uint32_t kExampleSeed = 20240611;

inline geometry::Sim3 ExampleTrueGtFromEst() {
  const geometry::Vec3 axis = geometry::Vec3(0.2, -0.3, 0.93).normalized();
  return geometry::Sim3(geometry::ExpSO3(axis * kExampleAngleDeg * std::numbers::pi / 180.0),
                        geometry::Vec3(12.0, -5.0, 1.5), kExampleScale);
}

inline bool ExampleKeepsPose(std::size_t k) { return k % 17 != 5 && (k < 300 || k >= 320); }

struct ExampleData {
  io::Trajectory gt;
  io::Trajectory est;
};

inline ExampleData MakeExampleData() {
  ExampleData data;
  data.gt = MakeSmoothPath(kExampleGtPoses, kExampleT0Ns);
  const geometry::Sim3 S_est_gt = ExampleTrueGtFromEst().Inverse();
  DeterministicRng rng(kExampleSeed);
  const double rot_sigma = kExampleRotationSigmaDeg * std::numbers::pi / 180.0;
  for (std::size_t k = 0; k < data.gt.size(); ++k) {
    if (!ExampleKeepsPose(k)) continue;
    const double jitter_ms = (2.0 * rng.Uniform() - 1.0) * kExampleJitterMs;
    const auto jitter_ns = static_cast<int64_t>(std::llround(jitter_ms * 1e3)) * 1000;
    const geometry::Vec3 dp = kExamplePositionSigmaM * rng.Normal3();
    const geometry::Vec3 dr = rot_sigma * rng.Normal3();
    const geometry::SE3& T = data.gt[k].T_world_body;
    const geometry::Mat3 R_noisy = T.rotation() * geometry::ExpSO3(dr);
    const geometry::Vec3 p_noisy = T.translation() + dp;
    data.est.push_back({data.gt[k].t_ns + jitter_ns,
                        geometry::SE3(S_est_gt.rotation() * R_noisy, S_est_gt * p_noisy)});
  }
  return data;
}

/// TUM text with a fixed number of decimals (4 for positions, 6 for quaternions), to keep the
/// example files small; times are exact.
inline void WriteCompactTum(const io::Trajectory& trajectory, const std::filesystem::path& path,
                            const std::string& header) {
  core::WriteFileAtomically(path, [&](std::ostream& out) {
    out << header;
    for (const io::StampedPose& pose : trajectory) {
      geometry::Quat q = pose.T_world_body.quaternion();
      if (q.w() < 0) q.coeffs() = -q.coeffs();
      const geometry::Vec3& t = pose.T_world_body.translation();
      out << fmt::format("{} {:.4f} {:.4f} {:.4f} {:.6f} {:.6f} {:.6f} {:.6f}\n",
                         io::FormatNsAsSeconds(pose.t_ns), t.x(), t.y(), t.z(), q.x(), q.y(), q.z(),
                         q.w());
    }
  });
}

}  // namespace dspslam::eval::testdata
