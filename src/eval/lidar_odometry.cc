#include "eval/lidar_odometry.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <utility>

#include <Eigen/Eigenvalues>

#include "shape/shape_metrics.h"

namespace dspslam::eval {
namespace {

using geometry::Mat6;
using geometry::SE3;
using geometry::Vec3;
using geometry::Vec6;
using Points = std::vector<Vec3>;

// 21 bits per axis: +-2^20 voxels, i.e. +-400 km at 0.4 m, far beyond any scan.
std::uint64_t VoxelKey(const Vec3& p, double inv_voxel) {
  constexpr std::int64_t kOffset = std::int64_t{1} << 20;
  constexpr std::uint64_t kMask = (std::uint64_t{1} << 21) - 1;
  const auto axis = [&](double v) {
    return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(v * inv_voxel)) +
                                      kOffset) &
           kMask;
  };
  return axis(p.x()) | (axis(p.y()) << 21) | (axis(p.z()) << 42);
}

Points CropRange(const Points& points, double min_range, double max_range) {
  Points out;
  out.reserve(points.size());
  const double lo2 = min_range * min_range, hi2 = max_range * max_range;
  for (const Vec3& p : points) {
    const double r2 = p.squaredNorm();
    if (r2 >= lo2 && r2 <= hi2 && p.allFinite()) out.push_back(p);
  }
  return out;
}

Eigen::Matrix3Xd ToMatrix(const Points& points) {
  Eigen::Matrix3Xd m(3, static_cast<Eigen::Index>(points.size()));
  for (std::size_t i = 0; i < points.size(); ++i) m.col(static_cast<Eigen::Index>(i)) = points[i];
  return m;
}

// A target ready for registration: the points that have a reliable normal, and a tree on them.
struct Target {
  Points points;
  Points normals;
  std::unique_ptr<shape::KdTree> tree;
};

Target PrepareTarget(const Points& downsampled, const IcpOptions& options) {
  Target target;
  if (downsampled.empty()) return target;
  const shape::KdTree all(ToMatrix(downsampled));
  for (const Vec3& q : downsampled) {
    const std::vector<int> near = all.WithinRadius(q, options.normal_radius);
    if (static_cast<int>(near.size()) < options.min_normal_neighbors) continue;
    Vec3 mean = Vec3::Zero();
    for (int j : near) mean += downsampled[static_cast<std::size_t>(j)];
    mean /= static_cast<double>(near.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (int j : near) {
      const Vec3 d = downsampled[static_cast<std::size_t>(j)] - mean;
      cov += d * d.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    const double trace = eig.eigenvalues().sum();
    if (!(trace > 0.0) || eig.eigenvalues()(0) > options.max_surface_variation * trace) continue;
    target.points.push_back(q);
    target.normals.push_back(eig.eigenvectors().col(0));
  }
  if (!target.points.empty()) {
    target.tree = std::make_unique<shape::KdTree>(ToMatrix(target.points));
  }
  return target;
}

double KernelWeight(double r, double c, IcpKernel kernel) {
  const double a = std::abs(r);
  switch (kernel) {
    case IcpKernel::kNone:
      return 1.0;
    case IcpKernel::kHuber:
      return a <= c ? 1.0 : c / a;
    case IcpKernel::kTukey: {
      if (a >= c) return 0.0;
      const double u = 1.0 - (a / c) * (a / c);
      return u * u;
    }
  }
  return 1.0;
}

// Products of many SE3s drift off SO(3) by rounding, and the constant-velocity extrapolation
// T_k-1 * T_k-2^-1 * T_k-1 (whose inverse is a transpose) amplifies that drift scan after scan;
// projecting every stored pose back onto SO(3) keeps it at rounding level.
SE3 Orthonormalized(const SE3& T) { return SE3(T.quaternion(), T.translation()); }

// Gauss-Newton with iteratively re-weighted point-to-plane residuals over all stages.
std::optional<SE3> Align(const Points& source, const Target& target, const SE3& initial,
                         const IcpOptions& options) {
  if (!target.tree || static_cast<int>(source.size()) < options.min_correspondences) {
    return std::nullopt;
  }
  SE3 T = initial;
  for (std::size_t stage = 0; stage < options.max_correspondence_distances.size(); ++stage) {
    const double gate = options.max_correspondence_distances[stage];
    const bool last_stage = stage + 1 == options.max_correspondence_distances.size();
    const double scale = std::max(options.kernel_scale, options.kernel_scale_per_gate * gate);
    bool converged = false;
    for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
      Mat6 H = Mat6::Zero();
      Vec6 g = Vec6::Zero();
      int inliers = 0;
      for (const Vec3& p : source) {
        const Vec3 x = T * p;
        const shape::KdTree::Neighbor nn = target.tree->Nearest(x);
        if (nn.index < 0 || nn.distance > gate) continue;
        const std::size_t j = static_cast<std::size_t>(nn.index);
        const Vec3& n = target.normals[j];
        const double r = n.dot(x - target.points[j]);
        const double w = KernelWeight(r, scale, options.kernel);
        if (w <= 0.0) continue;
        // d(n . (Exp(delta) x))/d(delta) at 0 = n^T [I | -Hat(x)] = [n, x cross n].
        Vec6 J;
        J << n, x.cross(n);
        H.noalias() += w * J * J.transpose();
        g.noalias() += w * r * J;
        ++inliers;
      }
      if (inliers < options.min_correspondences) return std::nullopt;
      const Eigen::SelfAdjointEigenSolver<Mat6> eig(H);
      const double max_eig = eig.eigenvalues()(5);
      if (!(max_eig > 0.0) || eig.eigenvalues()(0) < options.min_eigenvalue_ratio * max_eig) {
        return std::nullopt;
      }
      const Vec6 delta = -H.ldlt().solve(g);
      if (!delta.allFinite()) return std::nullopt;
      T = SE3::Exp(delta) * T;
      if (delta.head<3>().norm() < options.convergence_translation &&
          delta.tail<3>().norm() < options.convergence_rotation) {
        converged = true;
        break;
      }
    }
    if (last_stage && !converged) return std::nullopt;
  }
  // Nearest-neighbour pairing only sees as far as the coarsest gate: a correction beyond it is
  // a slide along a weakly constrained direction, not a measurement.
  if ((T * initial.Inverse()).translation().norm() > options.max_correspondence_distances[0]) {
    return std::nullopt;
  }
  return Orthonormalized(T);
}

Points Preprocess(const Points& scan, const IcpOptions& options) {
  return VoxelDownsample(CropRange(scan, options.min_range, options.max_range), options.voxel_size);
}

}  // namespace

void IcpOptions::Check() const {
  const auto fail = [](const std::string& what) {
    throw std::invalid_argument("IcpOptions: " + what);
  };
  if (!(voxel_size > 0)) fail("voxel_size must be > 0");
  if (!(min_range >= 0)) fail("min_range must be >= 0");
  if (!(max_range > min_range)) fail("max_range must be > min_range");
  if (!(normal_radius > 0)) fail("normal_radius must be > 0");
  if (min_normal_neighbors < 3) fail("min_normal_neighbors must be >= 3");
  if (!(max_surface_variation > 0 && max_surface_variation <= 1.0 / 3.0)) {
    fail("max_surface_variation must be in (0, 1/3]");
  }
  if (max_correspondence_distances.empty()) fail("max_correspondence_distances must not be empty");
  for (double d : max_correspondence_distances) {
    if (!(d > 0)) fail("max_correspondence_distances must all be > 0");
  }
  if (max_iterations < 1) fail("max_iterations must be >= 1");
  if (kernel != IcpKernel::kNone && kernel != IcpKernel::kHuber && kernel != IcpKernel::kTukey) {
    fail("kernel is not a known kernel");
  }
  if (!(kernel_scale > 0)) fail("kernel_scale must be > 0");
  if (!(kernel_scale_per_gate >= 0)) fail("kernel_scale_per_gate must be >= 0");
  if (min_correspondences < 6) fail("min_correspondences must be >= 6");
  if (!(min_eigenvalue_ratio >= 0 && min_eigenvalue_ratio < 1)) {
    fail("min_eigenvalue_ratio must be in [0, 1)");
  }
  if (!(convergence_translation > 0)) fail("convergence_translation must be > 0");
  if (!(convergence_rotation > 0)) fail("convergence_rotation must be > 0");
  if (!(keyframe_distance >= 0)) fail("keyframe_distance must be >= 0");
  if (!(keyframe_angle >= 0)) fail("keyframe_angle must be >= 0");
  if (keyframe_max_gap < 1) fail("keyframe_max_gap must be >= 1");
  if (submap_keyframes < 1) fail("submap_keyframes must be >= 1");
}

std::vector<Eigen::Vector3d> VoxelDownsample(const std::vector<Eigen::Vector3d>& points,
                                             double voxel_size) {
  if (!(voxel_size > 0)) throw std::invalid_argument("VoxelDownsample: voxel_size must be > 0");
  const double inv = 1.0 / voxel_size;
  std::unordered_map<std::uint64_t, std::size_t> slot;
  slot.reserve(points.size());
  std::vector<std::pair<Vec3, int>> sums;
  for (const Vec3& p : points) {
    const auto [it, inserted] = slot.try_emplace(VoxelKey(p, inv), sums.size());
    if (inserted) sums.emplace_back(Vec3::Zero(), 0);
    sums[it->second].first += p;
    ++sums[it->second].second;
  }
  Points out;
  out.reserve(sums.size());
  for (const auto& [sum, count] : sums) out.push_back(sum / static_cast<double>(count));
  return out;
}

std::optional<geometry::SE3> AlignScans(const std::vector<Eigen::Vector3d>& source,
                                        const std::vector<Eigen::Vector3d>& target,
                                        const geometry::SE3& initial_T_target_source,
                                        const IcpOptions& options) {
  options.Check();
  const Target prepared = PrepareTarget(Preprocess(target, options), options);
  return Align(Preprocess(source, options), prepared, initial_T_target_source, options);
}

std::vector<geometry::SE3> LidarOdometry(const std::vector<std::vector<Eigen::Vector3d>>& scans,
                                         const IcpOptions& options, LidarOdometryStats* stats) {
  options.Check();
  LidarOdometryStats local;
  std::vector<SE3> poses;  // T_lidar0_lidarK
  poses.reserve(scans.size());
  struct Keyframe {
    int scan = 0;
    SE3 pose;       // T_lidar0_keyframe
    Points points;  // preprocessed, keyframe frame
  };
  std::vector<Keyframe> keyframes;
  Target target;  // the submap in the frame of keyframes.back()

  const auto add_keyframe = [&](int index, const SE3& pose, Points points) {
    keyframes.push_back(Keyframe{index, pose, std::move(points)});
    if (static_cast<int>(keyframes.size()) > options.submap_keyframes) {
      keyframes.erase(keyframes.begin());
    }
    // Merged into the newest keyframe's frame and downsampled again, so overlapping keyframes
    // do not weight the static scene more than once per voxel.
    const SE3 T_new_lidar0 = pose.Inverse();
    Points merged;
    for (const Keyframe& kf : keyframes) {
      const SE3 T_new_kf = T_new_lidar0 * kf.pose;
      for (const Vec3& p : kf.points) merged.push_back(T_new_kf * p);
    }
    target = PrepareTarget(VoxelDownsample(merged, options.voxel_size), options);
    ++local.keyframes;
  };

  for (std::size_t k = 0; k < scans.size(); ++k) {
    Points points = Preprocess(scans[k], options);
    if (k == 0) {
      poses.push_back(SE3());
      add_keyframe(0, poses[0], std::move(points));
      continue;
    }
    // Constant velocity: the last step repeated (zero motion for the second scan).
    const SE3 step = k >= 2 ? poses[k - 2].Inverse() * poses[k - 1] : SE3();
    const SE3 predicted = Orthonormalized(poses[k - 1] * step);
    const Keyframe& kf = keyframes.back();
    const SE3 T_kf_lidar0 = kf.pose.Inverse();
    const std::optional<SE3> T_kf_scan = Align(points, target, T_kf_lidar0 * predicted, options);
    SE3 pose = predicted;
    if (T_kf_scan) {
      pose = Orthonormalized(kf.pose * *T_kf_scan);
    } else {
      ++local.failed_alignments;
    }
    poses.push_back(pose);
    // A scan whose pose is only predicted never becomes a keyframe: its error would be frozen
    // into the target of every later scan.
    const SE3 from_kf = T_kf_lidar0 * pose;
    if (T_kf_scan && (from_kf.translation().norm() >= options.keyframe_distance ||
                      geometry::RotationAngle(from_kf.rotation()) >= options.keyframe_angle ||
                      static_cast<int>(k) - kf.scan >= options.keyframe_max_gap)) {
      add_keyframe(static_cast<int>(k), pose, std::move(points));
    }
  }
  if (stats) *stats = local;
  return poses;
}

}  // namespace dspslam::eval
