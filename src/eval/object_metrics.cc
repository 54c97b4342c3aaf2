#include "eval/object_metrics.h"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <stdexcept>
#include <tuple>
#include <unordered_map>

#include "core/error.h"
#include "core/files.h"
#include "eval/alignment.h"
#include "eval/trajectory_metrics.h"
#include "geometry/so3.h"
#include "io/trajectory_io.h"
#include "shape/mesh.h"
#include "shape/shape_metrics.h"

namespace dspslam::eval {
namespace {

namespace fs = std::filesystem;
using geometry::Mat3;
using geometry::Mat4;
using geometry::SE3;
using geometry::Vec3;
using Json = nlohmann::json;
using OrderedJson = nlohmann::ordered_json;

constexpr double kRadToDeg = 180.0 / std::numbers::pi;
constexpr const char* kWhere = "object evaluation";

// ---- reading JSON with messages that name the file and the field ------------------------------

class JsonFile {
 public:
  explicit JsonFile(fs::path path) : path_(std::move(path)) {
    const std::string text = core::ReadFileToString(path_);
    try {
      root_ = Json::parse(text);
    } catch (const Json::parse_error& e) {
      core::ThrowInputError(path_.string(), std::string("not valid JSON: ") + e.what());
    }
  }
  const Json& root() const { return root_; }
  const fs::path& path() const { return path_; }

  [[noreturn]] void Fail(const std::string& field, const std::string& what) const {
    core::ThrowInputError(path_.string(), "field '" + field + "': " + what);
  }

  /// obj[key]; nullptr when absent (or null) and optional, an error when required.
  const Json* Get(const Json& obj, const std::string& prefix, const char* key,
                  bool required) const {
    if (!obj.is_object()) Fail(prefix.empty() ? "(top level)" : prefix, "expected an object");
    const auto it = obj.find(key);
    if (it == obj.end() || it->is_null()) {
      if (required) Fail(Name(prefix, key), "missing");
      return nullptr;
    }
    return &*it;
  }

  std::string String(const Json& obj, const std::string& prefix, const char* key) const {
    const Json& v = *Get(obj, prefix, key, true);
    if (!v.is_string()) Fail(Name(prefix, key), "expected a string, got " + Short(v));
    return v.get<std::string>();
  }

  double Number(const Json& v, const std::string& field) const {
    if (!v.is_number()) Fail(field, "expected a number, got " + Short(v));
    const double x = v.get<double>();
    if (!std::isfinite(x)) Fail(field, "expected a finite number");
    return x;
  }

  int64_t Integer(const Json& v, const std::string& field) const {
    if (!v.is_number_integer()) Fail(field, "expected an integer, got " + Short(v));
    return v.get<int64_t>();
  }

  bool Bool(const Json& obj, const std::string& prefix, const char* key, bool fallback) const {
    const Json* v = Get(obj, prefix, key, false);
    if (v == nullptr) return fallback;
    if (!v->is_boolean()) Fail(Name(prefix, key), "expected true or false, got " + Short(*v));
    return v->get<bool>();
  }

  const Json& Array(const Json& obj, const std::string& prefix, const char* key) const {
    const Json& v = *Get(obj, prefix, key, true);
    if (!v.is_array()) Fail(Name(prefix, key), "expected an array, got " + Short(v));
    return v;
  }

  Vec3 Dimensions(const Json& v, const std::string& field) const {
    if (!v.is_array() || v.size() != 3) Fail(field, "expected 3 numbers [length, width, height]");
    Vec3 d;
    for (int k = 0; k < 3; ++k) d[k] = Number(v[static_cast<std::size_t>(k)], field);
    if ((d.array() < 0).any()) Fail(field, "dimensions must not be negative");
    return d;
  }

  /// A 4×4 rigid transform: 16 numbers row-major, or 4 rows of 4.
  SE3 Pose(const Json& v, const std::string& field) const {
    Mat4 M;
    if (v.is_array() && v.size() == 16) {
      for (int k = 0; k < 16; ++k) M(k / 4, k % 4) = Number(v[static_cast<std::size_t>(k)], field);
    } else if (v.is_array() && v.size() == 4) {
      for (int r = 0; r < 4; ++r) {
        const Json& row = v[static_cast<std::size_t>(r)];
        if (!row.is_array() || row.size() != 4) Fail(field, "expected 4 rows of 4 numbers");
        for (int c = 0; c < 4; ++c) M(r, c) = Number(row[static_cast<std::size_t>(c)], field);
      }
    } else {
      Fail(field, "expected a 4x4 matrix (4 rows of 4 numbers, or 16 numbers row-major)");
    }
    if ((M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-6)
      Fail(field, "the last row of the matrix must be [0, 0, 0, 1]");
    const Mat3 R = M.topLeftCorner<3, 3>();
    if ((R.transpose() * R - Mat3::Identity()).norm() > 1e-2 || R.determinant() < 0)
      Fail(field, "the top-left 3x3 block is not a rotation");
    return SE3::FromMatrix(M);
  }

  static std::string Name(const std::string& prefix, const char* key) {
    return prefix.empty() ? std::string(key) : prefix + "." + key;
  }

 private:
  static std::string Short(const Json& v) {
    std::string text = v.dump();
    if (text.size() > 40) text = text.substr(0, 37) + "...";
    return text;
  }

  fs::path path_;
  Json root_;
};

fs::path Resolve(const fs::path& root, const std::string& file) {
  const fs::path p(file);
  return p.is_absolute() ? p : root / p;
}

/// camera0/timestamps.txt: `t_ns filename` per line; only the times are needed here.
std::vector<int64_t> ReadFrameTimes(const fs::path& path) {
  std::ifstream in(path);
  if (!in) core::ThrowInputError(path.string(), "cannot open the frame timestamps");
  std::vector<int64_t> times;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    const auto end = line.find_first_of(" \t\r", first);
    const std::string field = line.substr(first, end == std::string::npos ? end : end - first);
    int64_t t = 0;
    const auto [ptr, ec] = std::from_chars(field.data(), field.data() + field.size(), t);
    const std::string where = path.string() + ":" + std::to_string(number);
    if (ec != std::errc() || ptr != field.data() + field.size())
      core::ThrowInputError(where, "expected 't_ns filename' (integer nanoseconds), got '" +
                                       line.substr(0, 80) + "'");
    if (!times.empty() && t <= times.back())
      core::ThrowInputError(where, "times must increase strictly");
    times.push_back(t);
  }
  if (times.empty()) core::ThrowInputError(path.string(), "holds no frames");
  return times;
}

/// Index of the time nearest to t (ties to the earlier) when within max_dt.
std::optional<std::size_t> Nearest(const std::vector<int64_t>& sorted, int64_t t, int64_t max_dt) {
  if (sorted.empty()) return std::nullopt;
  const auto it = std::lower_bound(sorted.begin(), sorted.end(), t);
  std::size_t best = static_cast<std::size_t>(it - sorted.begin());
  if (best == sorted.size() || (best > 0 && t - sorted[best - 1] <= sorted[best] - t)) --best;
  const int64_t dt = sorted[best] > t ? sorted[best] - t : t - sorted[best];
  if (dt > max_dt) return std::nullopt;
  return best;
}

std::vector<int64_t> Times(const io::Trajectory& trajectory) {
  std::vector<int64_t> t;
  t.reserve(trajectory.size());
  for (const io::StampedPose& p : trajectory) t.push_back(p.t_ns);
  return t;
}

/// Pixel counts per object id of one instance mask (index = id).
std::vector<int64_t> CountMaskPixels(const fs::path& path, int max_id) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    core::ThrowInputError(path.string(), "instance mask not found");
  const cv::Mat mask = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  if (mask.empty())
    core::ThrowInputError(path.string(), "cannot read the instance mask (16-bit PNG)");
  if (mask.channels() != 1 || (mask.depth() != CV_16U && mask.depth() != CV_8U))
    core::ThrowInputError(path.string(), "expected a one-channel 16-bit instance mask");
  cv::Mat ids;
  mask.convertTo(ids, CV_16U);
  std::vector<int64_t> counts(static_cast<std::size_t>(max_id) + 1, 0);
  for (int r = 0; r < ids.rows; ++r) {
    const auto* row = ids.ptr<uint16_t>(r);
    for (int c = 0; c < ids.cols; ++c) {
      if (row[c] != 0 && row[c] <= max_id) ++counts[row[c]];
    }
  }
  return counts;
}

/// Angle between the forward axes on the ground plane, degrees in [0, 180]; nullopt when an
/// axis is (nearly) vertical and has no heading.
std::optional<double> YawError(const Mat3& R_a, const Mat3& R_b) {
  const Eigen::Vector2d a = R_a.col(0).head<2>();
  const Eigen::Vector2d b = R_b.col(0).head<2>();
  if (a.norm() < 1e-6 || b.norm() < 1e-6) return std::nullopt;
  const double cross = a.x() * b.y() - a.y() * b.x();
  return std::atan2(std::fabs(cross), a.dot(b)) * kRadToDeg;
}

std::optional<double> Ratio(int num, int den) {
  if (den == 0) return std::nullopt;
  return static_cast<double>(num) / den;
}

/// The trajectory fit: camera positions, plus (optionally) one point 1 m along each camera axis,
/// associated by index so AlignTrajectories fits all of them at once.
std::optional<geometry::Sim3> FitWorlds(const io::Trajectory& gt, const io::Trajectory& est,
                                        const Association& association, bool orientations) {
  if (!orientations) return AlignTrajectories(gt, est, association, AlignmentMode::kSE3);
  io::Trajectory gt_points, est_points;
  Association by_index;
  by_index.mode = AssociationMode::kIndex;
  for (const PosePair& pair : association.pairs) {
    const SE3& g = gt[pair.gt].T_world_body;
    const SE3& e = est[pair.est].T_world_body;
    for (int axis = -1; axis < 3; ++axis) {
      const Vec3 offset = axis < 0 ? Vec3::Zero() : Vec3(Vec3::Unit(axis));
      by_index.pairs.push_back({gt_points.size(), est_points.size()});
      gt_points.push_back({0, SE3(Mat3::Identity(), g * offset)});
      est_points.push_back({0, SE3(Mat3::Identity(), e * offset)});
    }
  }
  return AlignTrajectories(gt_points, est_points, by_index, AlignmentMode::kSE3);
}

OrderedJson OptionalJson(const std::optional<double>& v) {
  return v ? OrderedJson(*v) : OrderedJson(nullptr);
}

OrderedJson StatsJson(const core::Summary& s) {
  OrderedJson j;
  j["count"] = s.count;
  for (const auto& [key, value] :
       {std::pair{"median", s.median}, std::pair{"mean", s.mean}, std::pair{"std", s.stddev},
        std::pair{"min", s.min}, std::pair{"max", s.max}}) {
    j[key] = s.count == 0 ? OrderedJson(nullptr) : OrderedJson(value);
  }
  return j;
}

OrderedJson MetricsJson(const ObjectMetrics& m) {
  OrderedJson j;
  j["gt_counted"] = m.gt_counted;
  j["matched"] = m.matched;
  j["class_correct"] = m.class_correct;
  j["estimated"] = m.estimated;
  j["ignored"] = m.ignored;
  j["duplicates"] = m.duplicates;
  j["false_positives"] = m.false_positives;
  j["recall"] = OptionalJson(m.recall);
  j["duplicate_rate"] = OptionalJson(m.duplicate_rate);
  j["duplicates_moved"] = m.duplicates_moved;
  j["same_place_duplicate_rate"] = OptionalJson(m.same_place_duplicate_rate);
  j["false_positive_rate"] = OptionalJson(m.false_positive_rate);
  j["class_accuracy"] = OptionalJson(m.class_accuracy);
  j["position_error_m"] = StatsJson(m.position_error_m);
  j["yaw_error_deg"] = StatsJson(m.yaw_error_deg);
  j["yaw_error_mod180_deg"] = StatsJson(m.yaw_error_mod180_deg);
  j["chamfer_m"] = StatsJson(m.chamfer_m);
  j["chamfer_percent"] = StatsJson(m.chamfer_percent);
  return j;
}

OrderedJson MatrixJson(const Eigen::MatrixXd& M) {
  OrderedJson rows = OrderedJson::array();
  for (Eigen::Index r = 0; r < M.rows(); ++r) {
    OrderedJson row = OrderedJson::array();
    for (Eigen::Index c = 0; c < M.cols(); ++c) row.push_back(M(r, c));
    rows.push_back(row);
  }
  return rows;
}

std::string Percent(const std::optional<double>& v) {
  return v ? fmt::format("{:.1f}", *v * 100.0) : std::string("n/a");
}

std::string Median(const core::Summary& s, const char* format) {
  return s.count == 0 ? std::string("n/a") : fmt::format(fmt::runtime(format), s.median);
}

std::string Optional(const std::optional<double>& v, const char* format) {
  return v ? fmt::format(fmt::runtime(format), *v) : std::string("n/a");
}

}  // namespace

// ---- options and files -----------------------------------------------------------------------

void ObjectEvalOptions::Check() const {
  const auto fail = [](const std::string& field, const std::string& what) {
    throw std::invalid_argument("ObjectEvalOptions." + field + " " + what);
  };
  if (!(match_radius_m > 0)) fail("match_radius_m", "must be > 0");
  if (!(max_range_m > 0)) fail("max_range_m", "must be > 0");
  if (min_keyframes < 1) fail("min_keyframes", "must be >= 1");
  if (min_pixels < 1) fail("min_pixels", "must be >= 1");
  if (max_dt_ns < 0) fail("max_dt_ns", "must be >= 0");
  if (chamfer_samples < 100) fail("chamfer_samples", "must be >= 100");
}

SE3 GtObject::PoseAt(int64_t t_ns) const {
  if (!moving || trajectory.empty()) return T_world_obj;
  const auto it = std::lower_bound(trajectory.begin(), trajectory.end(), t_ns,
                                   [](const auto& sample, int64_t t) { return sample.first < t; });
  if (it == trajectory.begin()) return trajectory.front().second;
  if (it == trajectory.end()) return trajectory.back().second;
  const auto& [t1, T1] = *it;
  const auto& [t0, T0] = *(it - 1);
  const double a = static_cast<double>(t_ns - t0) / static_cast<double>(t1 - t0);
  const geometry::Quat q = T0.quaternion().slerp(a, T1.quaternion());
  return SE3(q.normalized(), (1 - a) * T0.translation() + a * T1.translation());
}

fs::path ObjectGroundTruth::MaskPath(int frame) const {
  return root / "groundtruth" / "masks" / fmt::format("{:06d}.png", frame);
}

std::vector<GtObject> ReadGtObjectsJson(const fs::path& path, const fs::path& root) {
  const JsonFile file(path);
  const Json& list = file.Array(file.root(), "", "objects");
  std::vector<GtObject> objects;
  std::set<int> ids;
  for (std::size_t k = 0; k < list.size(); ++k) {
    const Json& o = list[k];
    const std::string at = fmt::format("objects[{}]", k);
    GtObject g;
    const int64_t id = file.Integer(*file.Get(o, at, "id", true), at + ".id");
    if (id < 1 || id > 65535) file.Fail(at + ".id", "expected an instance id in [1, 65535]");
    g.id = static_cast<int>(id);
    if (!ids.insert(g.id).second) file.Fail(at + ".id", fmt::format("id {} repeats", g.id));
    g.cls = file.String(o, at, "class");
    g.dimensions = file.Dimensions(*file.Get(o, at, "dimensions", true), at + ".dimensions");
    g.T_world_obj = file.Pose(*file.Get(o, at, "T_world_obj", true), at + ".T_world_obj");
    g.moving = file.Bool(o, at, "moving", false);
    if (g.moving) {
      const Json& samples = file.Array(o, at, "trajectory");
      for (std::size_t s = 0; s < samples.size(); ++s) {
        const std::string sat = fmt::format("{}.trajectory[{}]", at, s);
        const int64_t t = file.Integer(*file.Get(samples[s], sat, "t_ns", true), sat + ".t_ns");
        if (!g.trajectory.empty() && t <= g.trajectory.back().first)
          file.Fail(sat + ".t_ns", "times must increase strictly");
        g.trajectory.emplace_back(
            t, file.Pose(*file.Get(samples[s], sat, "T_world_obj", true), sat + ".T_world_obj"));
      }
    }
    if (file.Get(o, at, "mesh", false) != nullptr)
      g.mesh = Resolve(root, file.String(o, at, "mesh"));
    objects.push_back(std::move(g));
  }
  return objects;
}

std::vector<EstObject> ReadEstObjectsJson(const fs::path& path, const fs::path& root) {
  const JsonFile file(path);
  const Json* version = file.Get(file.root(), "", "format_version", true);
  if (file.Integer(*version, "format_version") != 1)
    file.Fail("format_version", "expected 1, got " + version->dump());
  const Json& list = file.Array(file.root(), "", "objects");
  std::vector<EstObject> objects;
  for (std::size_t k = 0; k < list.size(); ++k) {
    const Json& o = list[k];
    const std::string at = fmt::format("objects[{}]", k);
    EstObject e;
    e.id = static_cast<int>(file.Integer(*file.Get(o, at, "id", true), at + ".id"));
    e.cls = file.String(o, at, "class");
    e.state = file.Get(o, at, "state", false) ? file.String(o, at, "state") : "reconstructed";
    e.T_world_obj = file.Pose(*file.Get(o, at, "T_world_obj", true), at + ".T_world_obj");
    if (const Json* s = file.Get(o, at, "scale", false)) e.scale = file.Number(*s, at + ".scale");
    if (const Json* d = file.Get(o, at, "dimensions", false))
      e.dimensions = file.Dimensions(*d, at + ".dimensions");
    e.moving = file.Bool(o, at, "moving", false);
    if (file.Get(o, at, "observations", false) != nullptr) {
      const Json& obs = file.Array(o, at, "observations");
      for (std::size_t s = 0; s < obs.size(); ++s) {
        const std::string sat = fmt::format("{}.observations[{}]", at, s);
        if (const Json* frame = file.Get(obs[s], sat, "frame", false)) {
          const int64_t f = file.Integer(*frame, sat + ".frame");
          if (f < 0) file.Fail(sat + ".frame", "must be >= 0");
          e.observed_frames.push_back(static_cast<int>(f));
        }
      }
    }
    if (file.Get(o, at, "mesh", false) != nullptr)
      e.mesh = Resolve(root, file.String(o, at, "mesh"));
    objects.push_back(std::move(e));
  }
  return objects;
}

ObjectGroundTruth ReadObjectGroundTruth(const fs::path& sequence_dir) {
  ObjectGroundTruth gt;
  gt.root = sequence_dir;
  const fs::path gt_dir = sequence_dir / "groundtruth";
  gt.objects = ReadGtObjectsJson(gt_dir / "objects.json", gt_dir);
  gt.poses = io::ReadTrajectoryTum(gt_dir / "poses_tum.txt");
  if (gt.poses.empty())
    core::ThrowInputError((gt_dir / "poses_tum.txt").string(), "holds no poses");
  gt.frame_times_ns = ReadFrameTimes(sequence_dir / "camera0" / "timestamps.txt");
  return gt;
}

ObjectEstimate ReadObjectEstimate(const fs::path& out_dir) {
  ObjectEstimate est;
  est.root = out_dir;
  est.objects = ReadEstObjectsJson(out_dir / "objects.json", out_dir);
  est.trajectory = io::ReadTrajectoryTum(out_dir / "trajectory.tum");
  if (est.trajectory.empty())
    core::ThrowInputError((out_dir / "trajectory.tum").string(), "holds no poses");
  est.keyframes = io::ReadTrajectoryTum(out_dir / "keyframes.tum");
  return est;
}

std::string ToString(EstOutcome outcome) {
  switch (outcome) {
    case EstOutcome::kMatched:
      return "matched";
    case EstOutcome::kIgnored:
      return "ignored";
    case EstOutcome::kDuplicate:
      return "duplicate";
    case EstOutcome::kFalsePositive:
      return "false_positive";
  }
  return "?";
}

// ---- evaluation ------------------------------------------------------------------------------

ObjectReport EvaluateObjects(const ObjectGroundTruth& gt, const ObjectEstimate& est,
                             const ObjectEvalOptions& options) {
  options.Check();
  ObjectReport report;
  report.options = options;
  report.gt_objects = gt.objects.size();
  report.est_objects = est.objects.size();
  report.keyframes = est.keyframes.size();

  // 1. The SLAM world in the ground-truth world.
  const Association association = AssociateByTimestamp(gt.poses, est.trajectory, options.max_dt_ns);
  report.trajectory_pairs = association.pairs.size();
  for (const std::string& w : association.warnings) report.warnings.push_back(w);
  if (report.trajectory_pairs < 3) {
    core::ThrowInputError(kWhere, fmt::format("only {} estimated camera poses have a ground-truth "
                                              "pose within {:g} s (need at least 3)",
                                              report.trajectory_pairs,
                                              static_cast<double>(options.max_dt_ns) * 1e-9));
  }
  const std::optional<geometry::Sim3> T_gt_est =
      FitWorlds(gt.poses, est.trajectory, association, options.align_with_orientations);
  if (!T_gt_est)
    core::ThrowInputError(kWhere,
                          "cannot align the trajectories: the camera positions are "
                          "degenerate (one point or one line)");
  report.T_gt_est = *T_gt_est;
  report.alignment_rmse_m =
      ComputeAte(MakeAlignedPairs(gt.poses, est.trajectory, association, report.T_gt_est))
          .translation_m.rmse;

  // 2. Which ground-truth objects the keyframes saw.
  int max_id = 0;
  for (const GtObject& g : gt.objects) max_id = std::max(max_id, g.id);
  const std::vector<int64_t> gt_times = Times(gt.poses);
  std::set<int> keyframe_frames;
  int unmapped = 0;
  for (const io::StampedPose& kf : est.keyframes) {
    const auto frame = Nearest(gt.frame_times_ns, kf.t_ns, options.max_dt_ns);
    if (!frame || !Nearest(gt_times, gt.frame_times_ns[*frame], options.max_dt_ns)) {
      ++unmapped;
      continue;
    }
    keyframe_frames.insert(static_cast<int>(*frame));
  }
  if (unmapped > 0) {
    report.warnings.push_back(fmt::format(
        "{} of {} keyframes have no camera frame with a ground-truth pose within {:g} s", unmapped,
        est.keyframes.size(), static_cast<double>(options.max_dt_ns) * 1e-9));
  }
  report.keyframes_used = keyframe_frames.size();
  std::vector<int> last_seen_frame(gt.objects.size(), -1);
  report.gt.resize(gt.objects.size());
  for (std::size_t i = 0; i < gt.objects.size(); ++i) {
    report.gt[i].id = gt.objects[i].id;
    report.gt[i].cls = gt.objects[i].cls;
  }
  for (const int frame : keyframe_frames) {
    const int64_t t = gt.frame_times_ns[static_cast<std::size_t>(frame)];
    const Vec3 camera =
        gt.poses[*Nearest(gt_times, t, options.max_dt_ns)].T_world_body.translation();
    const std::vector<int64_t> pixels = CountMaskPixels(gt.MaskPath(frame), max_id);
    for (std::size_t i = 0; i < gt.objects.size(); ++i) {
      const GtObject& g = gt.objects[i];
      if (pixels[static_cast<std::size_t>(g.id)] < options.min_pixels) continue;
      if ((g.PoseAt(t).translation() - camera).norm() > options.max_range_m) continue;
      ++report.gt[i].keyframes_seen;
      last_seen_frame[i] = frame;
    }
  }
  for (GtObjectResult& r : report.gt) r.counted = r.keyframes_seen >= options.min_keyframes;

  // 3. Matching. A moving object is compared where it was when the estimate last saw it (or,
  // without observations, when a keyframe last saw it), since the two change over time.
  const std::size_t n_gt = gt.objects.size();
  const std::size_t n_est = est.objects.size();
  const auto frame_time = [&](int frame) -> std::optional<int64_t> {
    if (frame < 0 || static_cast<std::size_t>(frame) >= gt.frame_times_ns.size()) return {};
    return gt.frame_times_ns[static_cast<std::size_t>(frame)];
  };
  const auto gt_pose = [&](std::size_t i, std::size_t j) {
    const GtObject& g = gt.objects[i];
    if (!g.moving) return g.T_world_obj;
    const std::vector<int>& seen = est.objects[j].observed_frames;
    std::optional<int64_t> t;
    if (!seen.empty()) t = frame_time(*std::max_element(seen.begin(), seen.end()));
    if (!t) t = frame_time(last_seen_frame[i]);
    return t ? g.PoseAt(*t) : g.T_world_obj;
  };
  std::vector<SE3> est_pose(n_est);
  report.est.resize(n_est);
  for (std::size_t j = 0; j < n_est; ++j) {
    est_pose[j] = ApplyAlignment(report.T_gt_est, est.objects[j].T_world_obj);
    EstObjectResult& r = report.est[j];
    r.id = est.objects[j].id;
    r.cls = est.objects[j].cls;
    r.state = est.objects[j].state;
    r.center = est_pose[j].translation();
  }
  const auto ground_distance = [&](std::size_t i, std::size_t j) {
    return (gt_pose(i, j).translation() - est_pose[j].translation()).head<2>().norm();
  };
  struct Candidate {
    double distance;
    std::size_t est, gt;
  };
  std::vector<Candidate> candidates;
  for (std::size_t j = 0; j < n_est; ++j) {
    for (std::size_t i = 0; i < n_gt; ++i) {
      const double d = ground_distance(i, j);
      if (d <= options.match_radius_m) candidates.push_back({d, j, i});
    }
  }
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
    return std::tie(a.distance, a.est, a.gt) < std::tie(b.distance, b.est, b.gt);
  });
  std::vector<int> gt_match(n_gt, -1), est_match(n_est, -1);
  for (const Candidate& c : candidates) {
    if (gt_match[c.gt] >= 0 || est_match[c.est] >= 0) continue;
    gt_match[c.gt] = static_cast<int>(c.est);
    est_match[c.est] = static_cast<int>(c.gt);
  }

  // 4. Outcomes and errors.
  std::unordered_map<std::size_t, shape::Mesh> gt_meshes;
  shape::ShapeMetricsOptions shape_options;
  shape_options.num_samples = options.chamfer_samples;
  for (std::size_t j = 0; j < n_est; ++j) {
    EstObjectResult& r = report.est[j];
    if (est_match[j] < 0) {
      // The nearest taken object within the radius makes this a duplicate.
      double best = std::numeric_limits<double>::infinity();
      for (const Candidate& c : candidates) {
        if (c.est == j && gt_match[c.gt] >= 0 && c.distance < best) {
          best = c.distance;
          r.gt_id = gt.objects[c.gt].id;
          r.gt_cls = gt.objects[c.gt].cls;
          r.ground_distance_m = c.distance;
        }
      }
      r.outcome = std::isfinite(best) ? EstOutcome::kDuplicate : EstOutcome::kFalsePositive;
      if (r.outcome == EstOutcome::kDuplicate) {
        const auto it = std::find_if(gt.objects.begin(), gt.objects.end(),
                                     [&](const GtObject& g) { return g.id == r.gt_id; });
        const auto i = static_cast<std::size_t>(it - gt.objects.begin());
        const auto taken = static_cast<std::size_t>(gt_match[i]);
        r.moved = (gt_pose(i, j).translation() - gt_pose(i, taken).translation()).head<2>().norm() >
                  options.match_radius_m;
      }
      continue;
    }
    const auto i = static_cast<std::size_t>(est_match[j]);
    const GtObject& g = gt.objects[i];
    report.gt[i].matched_est = static_cast<int>(j);
    r.outcome = report.gt[i].counted ? EstOutcome::kMatched : EstOutcome::kIgnored;
    r.gt_id = g.id;
    r.gt_cls = g.cls;
    const SE3 T_world_gtobj = gt_pose(i, j);
    r.ground_distance_m = ground_distance(i, j);
    r.position_error_m = (T_world_gtobj.translation() - est_pose[j].translation()).norm();
    r.yaw_error_deg = YawError(est_pose[j].rotation(), T_world_gtobj.rotation());
    if (r.yaw_error_deg)
      r.yaw_error_mod180_deg = std::min(*r.yaw_error_deg, 180 - *r.yaw_error_deg);
    if (est.objects[j].mesh.empty()) continue;
    if (g.mesh.empty()) {
      report.warnings.push_back(fmt::format("ground-truth object {} has no mesh", g.id));
      continue;
    }
    const shape::Mesh est_mesh = shape::ReadMesh(est.objects[j].mesh);
    if (est_mesh.empty() || shape::MeshArea(est_mesh) <= 0) {
      report.warnings.push_back(fmt::format("{}: the mesh has no area; no Chamfer distance",
                                            est.objects[j].mesh.string()));
      continue;
    }
    auto it = gt_meshes.find(i);
    if (it == gt_meshes.end()) it = gt_meshes.emplace(i, shape::ReadMesh(g.mesh)).first;
    if (it->second.empty() || shape::MeshArea(it->second) <= 0)
      core::ThrowInputError(g.mesh.string(), "the ground-truth mesh has no area");
    // The Chamfer distance is rigid-invariant: compare in the ground-truth object frame.
    const geometry::Sim3 T_gtobj_estobj((T_world_gtobj.Inverse() * est_pose[j]));
    const shape::Mesh in_gt_frame = shape::TransformMesh(est_mesh, T_gtobj_estobj);
    r.chamfer_m = shape::CompareMeshes(in_gt_frame, it->second, shape_options).chamfer.chamfer;
    const double diagonal = g.dimensions.norm();
    if (diagonal > 0) r.chamfer_percent = *r.chamfer_m / diagonal * 100.0;
  }

  // 5. Aggregates: overall and per class.
  std::set<std::string> classes;
  for (const GtObject& g : gt.objects) classes.insert(g.cls);
  for (const EstObject& e : est.objects) classes.insert(e.cls);
  const auto aggregate = [&](const std::string* cls) {
    ObjectMetrics m;
    std::vector<double> position, yaw, yaw180, chamfer, chamfer_pct;
    for (const GtObjectResult& g : report.gt) {
      if (!g.counted || (cls && g.cls != *cls)) continue;
      ++m.gt_counted;
      if (g.matched_est < 0) continue;
      const EstObjectResult& r = report.est[static_cast<std::size_t>(g.matched_est)];
      ++m.matched;
      if (r.cls == g.cls) ++m.class_correct;
      position.push_back(r.position_error_m);
      if (r.yaw_error_deg) yaw.push_back(*r.yaw_error_deg);
      if (r.yaw_error_mod180_deg) yaw180.push_back(*r.yaw_error_mod180_deg);
      if (r.chamfer_m) chamfer.push_back(*r.chamfer_m);
      if (r.chamfer_percent) chamfer_pct.push_back(*r.chamfer_percent);
    }
    for (const EstObjectResult& r : report.est) {
      if (cls && r.cls != *cls) continue;
      ++m.estimated;
      if (r.outcome == EstOutcome::kIgnored) ++m.ignored;
      if (r.outcome == EstOutcome::kDuplicate) ++m.duplicates;
      if (r.outcome == EstOutcome::kDuplicate && r.moved) ++m.duplicates_moved;
      if (r.outcome == EstOutcome::kFalsePositive) ++m.false_positives;
    }
    m.recall = Ratio(m.matched, m.gt_counted);
    m.duplicate_rate = Ratio(m.duplicates, m.estimated);
    m.same_place_duplicate_rate = Ratio(m.duplicates - m.duplicates_moved, m.estimated);
    m.false_positive_rate = Ratio(m.false_positives, m.estimated);
    m.class_accuracy = Ratio(m.class_correct, m.matched);
    m.position_error_m = core::Summarize(position);
    m.yaw_error_deg = core::Summarize(yaw);
    m.yaw_error_mod180_deg = core::Summarize(yaw180);
    m.chamfer_m = core::Summarize(chamfer);
    m.chamfer_percent = core::Summarize(chamfer_pct);
    return m;
  };
  report.overall = aggregate(nullptr);
  for (const std::string& cls : classes) report.per_class[cls] = aggregate(&cls);
  return report;
}

// ---- presentation ----------------------------------------------------------------------------

nlohmann::ordered_json ToJson(const ObjectReport& report) {
  OrderedJson j;
  j["schema"] = "dspslam.eval.objects/1";
  int counted = 0;
  for (const GtObjectResult& g : report.gt) counted += g.counted ? 1 : 0;
  int placeholders = 0;
  for (const EstObjectResult& e : report.est) placeholders += e.state == "placeholder" ? 1 : 0;
  j["ground_truth"] = {
      {"name", report.gt_name}, {"objects", report.gt_objects}, {"counted", counted}};
  j["estimate"] = {{"name", report.est_name},
                   {"objects", report.est_objects},
                   {"placeholders", placeholders},
                   {"keyframes", report.keyframes},
                   {"keyframes_used", report.keyframes_used}};
  const ObjectEvalOptions& o = report.options;
  j["options"] = {{"match_radius_m", o.match_radius_m},
                  {"max_range_m", o.max_range_m},
                  {"min_keyframes", o.min_keyframes},
                  {"min_pixels", o.min_pixels},
                  {"max_dt_s", static_cast<double>(o.max_dt_ns) * 1e-9},
                  {"align_with_orientations", o.align_with_orientations},
                  {"chamfer_samples", o.chamfer_samples}};
  const geometry::Sim3& S = report.T_gt_est;
  j["alignment"] = {
      {"mode", "se3"},
      {"trajectory_pairs", report.trajectory_pairs},
      {"rmse_m", report.alignment_rmse_m},
      {"rotation_angle_deg", geometry::RotationAngle(S.rotation()) * kRadToDeg},
      {"translation", {S.translation().x(), S.translation().y(), S.translation().z()}},
      {"matrix", MatrixJson(S.Matrix())}};
  j["overall"] = MetricsJson(report.overall);
  OrderedJson per_class = OrderedJson::object();
  for (const auto& [cls, m] : report.per_class) per_class[cls] = MetricsJson(m);
  j["per_class"] = per_class;
  OrderedJson gt_list = OrderedJson::array();
  for (const GtObjectResult& g : report.gt) {
    gt_list.push_back(
        {{"id", g.id},
         {"class", g.cls},
         {"keyframes_seen", g.keyframes_seen},
         {"counted", g.counted},
         {"matched_est_id",
          g.matched_est < 0
              ? OrderedJson(nullptr)
              : OrderedJson(report.est[static_cast<std::size_t>(g.matched_est)].id)}});
  }
  j["gt_objects"] = gt_list;
  OrderedJson est_list = OrderedJson::array();
  for (const EstObjectResult& e : report.est) {
    const bool has_errors = e.outcome == EstOutcome::kMatched || e.outcome == EstOutcome::kIgnored;
    const auto if_matched = [&](double v) {
      return has_errors ? OrderedJson(v) : OrderedJson(nullptr);
    };
    est_list.push_back({{"id", e.id},
                        {"class", e.cls},
                        {"state", e.state},
                        {"outcome", ToString(e.outcome)},
                        {"gt_id", e.gt_id == 0 ? OrderedJson(nullptr) : OrderedJson(e.gt_id)},
                        {"gt_class", e.gt_id == 0 ? OrderedJson(nullptr) : OrderedJson(e.gt_cls)},
                        {"center", {e.center.x(), e.center.y(), e.center.z()}},
                        {"ground_distance_m",
                         e.gt_id == 0 ? OrderedJson(nullptr) : OrderedJson(e.ground_distance_m)},
                        {"moved", e.moved},
                        {"position_error_m", if_matched(e.position_error_m)},
                        {"yaw_error_deg", OptionalJson(e.yaw_error_deg)},
                        {"yaw_error_mod180_deg", OptionalJson(e.yaw_error_mod180_deg)},
                        {"chamfer_m", OptionalJson(e.chamfer_m)},
                        {"chamfer_percent", OptionalJson(e.chamfer_percent)}});
  }
  j["est_objects"] = est_list;
  j["warnings"] = report.warnings;
  return j;
}

void WriteReportJson(const ObjectReport& report, const fs::path& path) {
  const std::string text = ToJson(report).dump(2) + "\n";
  core::WriteFileAtomically(path, [&](std::ostream& out) { out << text; });
}

std::string FormatReportTable(const ObjectReport& r) {
  const ObjectEvalOptions& o = r.options;
  int counted = 0;
  for (const GtObjectResult& g : r.gt) counted += g.counted ? 1 : 0;
  std::string out = "Object evaluation\n";
  out += fmt::format(
      "  ground truth  {}: {} objects, {} counted (>= {} px in >= {} keyframes "
      "within {:g} m)\n",
      r.gt_name.empty() ? "(unnamed)" : r.gt_name, r.gt_objects, counted, o.min_pixels,
      o.min_keyframes, o.max_range_m);
  out += fmt::format(
      "  estimate      {}: {} objects, {} keyframes ({} with a ground-truth frame)\n",
      r.est_name.empty() ? "(unnamed)" : r.est_name, r.est_objects, r.keyframes, r.keyframes_used);
  const geometry::Vec3 w = geometry::LogSO3(r.T_gt_est.rotation());
  const double angle = w.norm();
  const Vec3 axis = angle > 1e-12 ? Vec3(w / angle) : Vec3::UnitZ();
  const Vec3& t = r.T_gt_est.translation();
  out += fmt::format(
      "  alignment     SE3 from {} camera poses{}: R = {:.3f} deg about [{:.3f} "
      "{:.3f} {:.3f}], t = [{:.3f} {:.3f} {:.3f}] m, camera rmse {:.4f} m\n",
      r.trajectory_pairs, o.align_with_orientations ? " (positions and axes)" : "",
      angle * kRadToDeg, axis.x(), axis.y(), axis.z(), t.x(), t.y(), t.z(), r.alignment_rmse_m);
  out +=
      fmt::format("  matching      one-to-one, greedy by ground-plane centre distance <= {:g} m\n",
                  o.match_radius_m);
  out += "\n";
  out += fmt::format("  {:<12}{:>4}{:>5}{:>7}{:>8}{:>5}{:>5}{:>5}{:>8}{:>9}{:>9}{:>9}{:>9}{:>10}\n",
                     "class", "GT", "est", "match", "recall", "ign", "dup", "FP", "class",
                     "pos med", "pos mean", "yaw med", "yaw%180", "chamfer");
  out += fmt::format("  {:<12}{:>4}{:>5}{:>7}{:>8}{:>5}{:>5}{:>5}{:>8}{:>9}{:>9}{:>9}{:>9}{:>10}\n",
                     "", "", "", "", "%", "", "", "", "acc %", "m", "m", "deg", "deg", "% diag");
  const auto row = [&](const std::string& name, const ObjectMetrics& m) {
    out += fmt::format(
        "  {:<12}{:>4}{:>5}{:>7}{:>8}{:>5}{:>5}{:>5}{:>8}{:>9}{:>9}{:>9}{:>9}{:>10}\n", name,
        m.gt_counted, m.estimated, m.matched, Percent(m.recall), m.ignored, m.duplicates,
        m.false_positives, Percent(m.class_accuracy), Median(m.position_error_m, "{:.3f}"),
        m.position_error_m.count ? fmt::format("{:.3f}", m.position_error_m.mean) : "n/a",
        Median(m.yaw_error_deg, "{:.1f}"), Median(m.yaw_error_mod180_deg, "{:.1f}"),
        Median(m.chamfer_percent, "{:.2f}"));
  };
  row("all", r.overall);
  for (const auto& [cls, m] : r.per_class) row(cls, m);
  out += "  (medians unless marked mean; dup and FP rates: of the estimated objects)\n";
  out += "\n";
  out += fmt::format("  {:<6}{:<12}{:<14}{:>6}{:<12}{:>8}{:>9}{:>8}{:>10}\n", "est", "class",
                     "outcome", "GT", "  class", "dist m", "pos m", "yaw", "chamfer%");
  for (const EstObjectResult& e : r.est) {
    const bool measured = e.outcome == EstOutcome::kMatched || e.outcome == EstOutcome::kIgnored;
    out += fmt::format("  {:<6}{:<12}{:<14}{:>6}{:<12}{:>8}{:>9}{:>8}{:>10}\n", e.id, e.cls,
                       ToString(e.outcome), e.gt_id == 0 ? "-" : std::to_string(e.gt_id),
                       e.gt_id == 0 ? "" : "  " + e.gt_cls,
                       e.gt_id == 0 ? "-" : fmt::format("{:.2f}", e.ground_distance_m),
                       measured ? fmt::format("{:.3f}", e.position_error_m) : "-",
                       Optional(e.yaw_error_deg, "{:.1f}"), Optional(e.chamfer_percent, "{:.2f}"));
  }
  std::string missed;
  for (const GtObjectResult& g : r.gt) {
    if (g.counted && g.matched_est < 0) missed += fmt::format(" {} ({})", g.id, g.cls);
  }
  if (!missed.empty()) out += "  missed counted ground-truth objects:" + missed + "\n";
  for (const std::string& warning : r.warnings) out += fmt::format("  warning: {}\n", warning);
  return out;
}

}  // namespace dspslam::eval
