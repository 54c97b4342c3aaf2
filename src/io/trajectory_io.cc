#include "io/trajectory_io.h"

#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <system_error>

#include "core/error.h"
#include "core/files.h"
#include "geometry/so3.h"

namespace dspslam::io {
namespace {

namespace fs = std::filesystem;

constexpr double kQuaternionNormTolerance = 1e-2;
constexpr double kRotationTolerance = 1e-2;

/// One pose line of a file: its 1-based line number and its whitespace-separated fields.
struct DataLine {
  int number = 0;
  std::vector<std::string_view> fields;
};

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

/// Splits `text` into lines, skipping blank lines and lines whose first non-space is '#'.
/// The views point into `text`.
std::vector<DataLine> SplitDataLines(const std::string& text) {
  std::vector<DataLine> lines;
  std::size_t begin = 0;
  int number = 0;
  while (begin <= text.size()) {
    std::size_t end = text.find('\n', begin);
    if (end == std::string::npos) end = text.size();
    ++number;
    const std::string_view line(text.data() + begin, end - begin);
    DataLine data{number, {}};
    std::size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && IsSpace(line[i])) ++i;
      if (i >= line.size()) break;
      std::size_t j = i;
      while (j < line.size() && !IsSpace(line[j])) ++j;
      data.fields.push_back(line.substr(i, j - i));
      i = j;
    }
    if (!data.fields.empty() && data.fields.front().front() != '#') lines.push_back(data);
    if (end == text.size()) break;
    begin = end + 1;
  }
  return lines;
}

std::string Where(const fs::path& path, int line) {
  return path.string() + ":" + std::to_string(line);
}

std::string Quoted(std::string_view field) {
  constexpr std::size_t kMax = 40;
  std::string s(field.substr(0, kMax));
  if (field.size() > kMax) s += "...";
  return "'" + s + "'";
}

/// Parses field `index` (0-based) of `line` as a finite double or throws naming it.
double ParseNumber(const fs::path& path, const DataLine& line, std::size_t index,
                   const char* name) {
  std::string_view text = line.fields[index];
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);
  double value = 0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  const std::string label = "field " + std::to_string(index + 1) + " (" + name + ")";
  if (ec == std::errc::result_out_of_range) {
    core::ThrowInputError(Where(path, line.number),
                          label + " " + Quoted(line.fields[index]) + " is out of range");
  }
  if (ec != std::errc() || ptr != text.data() + text.size()) {
    core::ThrowInputError(Where(path, line.number),
                          label + " " + Quoted(line.fields[index]) + " is not a number");
  }
  if (!std::isfinite(value)) {
    core::ThrowInputError(
        Where(path, line.number),
        label + " is " + std::string(line.fields[index]) + "; poses must be finite numbers");
  }
  return value;
}

void CheckIncreasing(const fs::path& path, int line, const Trajectory& trajectory, int64_t t_ns) {
  if (!trajectory.empty() && t_ns <= trajectory.back().t_ns) {
    core::ThrowInputError(Where(path, line), "time " + FormatNsAsSeconds(t_ns) +
                                                 " s is not after the previous pose's " +
                                                 FormatNsAsSeconds(trajectory.back().t_ns) +
                                                 " s; times must increase strictly");
  }
}

/// Shortest decimal text that reads back to exactly `value`.
void AppendDouble(std::string& out, double value) {
  std::array<char, 32> buffer{};
  const auto [ptr, ec] = std::to_chars(buffer.data(), buffer.data() + buffer.size(), value);
  core::Require(ec == std::errc(), "to_chars of a double fits in 32 characters");
  if (value == 0.0) {  // also turns -0 into 0
    out += '0';
    return;
  }
  out.append(buffer.data(), ptr);
}

void RequireFinite(const Trajectory& trajectory, const fs::path& path) {
  for (std::size_t i = 0; i < trajectory.size(); ++i) {
    const auto& T = trajectory[i].T_world_body;
    if (!T.rotation().allFinite() || !T.translation().allFinite()) {
      core::ThrowInputError(path.string(),
                            "pose " + std::to_string(i) + " is not finite; nothing written");
    }
  }
}

}  // namespace

std::string ToString(TrajectoryFormat format) {
  return format == TrajectoryFormat::kTum ? "tum" : "kitti";
}

std::optional<TrajectoryFormat> ParseTrajectoryFormat(std::string_view name) {
  if (name == "tum") return TrajectoryFormat::kTum;
  if (name == "kitti") return TrajectoryFormat::kKitti;
  return std::nullopt;
}

std::optional<int64_t> ParseSecondsToNs(std::string_view text) {
  if (text.empty()) return std::nullopt;
  std::string_view s = text;
  bool negative = false;
  if (s.front() == '+' || s.front() == '-') {
    negative = s.front() == '-';
    s.remove_prefix(1);
  }
  const std::size_t dot = s.find('.');
  const std::string_view int_part = s.substr(0, dot);
  const std::string_view frac_part = dot == std::string_view::npos ? "" : s.substr(dot + 1);
  const auto all_digits = [](std::string_view d) {
    for (char c : d) {
      if (c < '0' || c > '9') return false;
    }
    return true;
  };
  if (all_digits(int_part) && all_digits(frac_part) && !(int_part.empty() && frac_part.empty())) {
    // Exact decimal conversion: seconds * 1e9 + the first 9 decimals, rounded on the 10th.
    constexpr int64_t kMaxSeconds = std::numeric_limits<int64_t>::max() / 1'000'000'000 - 1;
    int64_t seconds = 0;
    for (char c : int_part) {
      seconds = seconds * 10 + (c - '0');
      if (seconds > kMaxSeconds) return std::nullopt;
    }
    int64_t nanos = 0;
    for (std::size_t i = 0; i < 9; ++i) {
      nanos = nanos * 10 + (i < frac_part.size() ? frac_part[i] - '0' : 0);
    }
    if (frac_part.size() > 9 && frac_part[9] >= '5') ++nanos;
    const int64_t total = seconds * 1'000'000'000 + nanos;
    return negative ? -total : total;
  }
  // Exponent notation or anything else from_chars accepts.
  double value = 0;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
  if (ec != std::errc() || ptr != s.data() + s.size() || !std::isfinite(value)) return std::nullopt;
  const double ns = value * 1e9;
  if (!(std::fabs(ns) < 9.2e18)) return std::nullopt;
  const auto total = static_cast<int64_t>(std::llround(ns));
  return negative ? -total : total;
}

std::string FormatNsAsSeconds(int64_t t_ns) {
  std::string out;
  // Work in unsigned so that INT64_MIN does not overflow on negation.
  uint64_t magnitude = t_ns < 0 ? 0 - static_cast<uint64_t>(t_ns) : static_cast<uint64_t>(t_ns);
  if (t_ns < 0) out += '-';
  out += std::to_string(magnitude / 1'000'000'000ULL);
  uint64_t frac = magnitude % 1'000'000'000ULL;
  if (frac != 0) {
    std::string digits = std::to_string(frac);
    digits.insert(0, 9 - digits.size(), '0');
    while (!digits.empty() && digits.back() == '0') digits.pop_back();
    out += '.';
    out += digits;
  }
  return out;
}

Trajectory ReadTrajectoryTum(const fs::path& path) {
  const std::string text = core::ReadFileToString(path);
  Trajectory trajectory;
  for (const DataLine& line : SplitDataLines(text)) {
    if (line.fields.size() != 8) {
      core::ThrowInputError(Where(path, line.number),
                            "expected 8 numbers `t tx ty tz qx qy qz qw` (TUM format), found " +
                                std::to_string(line.fields.size()) + " fields");
    }
    // Validate the time as a number first, for a uniform message, then convert exactly.
    ParseNumber(path, line, 0, "t");
    const std::optional<int64_t> t_ns = ParseSecondsToNs(line.fields[0]);
    if (!t_ns) {
      core::ThrowInputError(Where(path, line.number),
                            "time " + Quoted(line.fields[0]) + " is out of range for nanoseconds");
    }
    static constexpr std::array<const char*, 8> kNames = {"t",  "tx", "ty", "tz",
                                                          "qx", "qy", "qz", "qw"};
    std::array<double, 8> v{};
    for (std::size_t i = 1; i < 8; ++i) v[i] = ParseNumber(path, line, i, kNames[i]);
    const geometry::Quat q(v[7], v[4], v[5], v[6]);  // Eigen: (w, x, y, z)
    const double norm = q.norm();
    if (!(std::fabs(norm - 1.0) <= kQuaternionNormTolerance)) {
      std::ostringstream what;
      what << "quaternion (qx qy qz qw) has norm " << norm
           << "; expected a unit quaternion (norm within 1 % of 1)";
      core::ThrowInputError(Where(path, line.number), what.str());
    }
    CheckIncreasing(path, line.number, trajectory, *t_ns);
    trajectory.push_back({*t_ns, geometry::SE3(q.normalized(), geometry::Vec3(v[1], v[2], v[3]))});
  }
  return trajectory;
}

Trajectory ReadTrajectoryKitti(const fs::path& path, const std::vector<int64_t>* times_ns) {
  const std::string text = core::ReadFileToString(path);
  const std::vector<DataLine> lines = SplitDataLines(text);
  if (times_ns != nullptr && times_ns->size() != lines.size()) {
    core::ThrowInputError(path.string(), "has " + std::to_string(lines.size()) + " poses but " +
                                             std::to_string(times_ns->size()) +
                                             " timestamps were given; expected one per pose");
  }
  Trajectory trajectory;
  trajectory.reserve(lines.size());
  for (std::size_t k = 0; k < lines.size(); ++k) {
    const DataLine& line = lines[k];
    if (line.fields.size() != 12) {
      core::ThrowInputError(Where(path, line.number),
                            "expected 12 numbers (row-major 3x4 matrix [R | t], KITTI format), "
                            "found " +
                                std::to_string(line.fields.size()) + " fields");
    }
    geometry::Mat4 M = geometry::Mat4::Identity();
    static constexpr std::array<const char*, 12> kNames = {"r11", "r12", "r13", "tx",  "r21", "r22",
                                                           "r23", "ty",  "r31", "r32", "r33", "tz"};
    for (std::size_t i = 0; i < 12; ++i) M(i / 4, i % 4) = ParseNumber(path, line, i, kNames[i]);
    const geometry::Mat3 R = M.topLeftCorner<3, 3>();
    const double off = (R.transpose() * R - geometry::Mat3::Identity()).norm();
    if (!(off <= kRotationTolerance) || R.determinant() < 0) {
      std::ostringstream what;
      what << "the 3x3 part is not a rotation (|R^T R - I| = " << off
           << ", det = " << R.determinant() << "); expected an orthonormal matrix with det +1";
      core::ThrowInputError(Where(path, line.number), what.str());
    }
    const int64_t t_ns =
        times_ns != nullptr ? (*times_ns)[k] : static_cast<int64_t>(k) * kKittiDefaultFramePeriodNs;
    CheckIncreasing(path, line.number, trajectory, t_ns);
    trajectory.push_back({t_ns, geometry::SE3::FromMatrix(M)});
  }
  return trajectory;
}

void WriteTrajectoryTum(const Trajectory& trajectory, const fs::path& path) {
  RequireFinite(trajectory, path);
  core::WriteFileAtomically(path, [&](std::ostream& out) {
    out << "# t tx ty tz qx qy qz qw  (TUM: seconds, metres, unit quaternion body-to-world)\n";
    std::string line;
    for (const StampedPose& pose : trajectory) {
      geometry::Quat q = pose.T_world_body.quaternion();
      if (q.w() < 0) q.coeffs() = -q.coeffs();  // one of the two equal quaternions, qw >= 0
      const geometry::Vec3& t = pose.T_world_body.translation();
      line = FormatNsAsSeconds(pose.t_ns);
      for (double v : {t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()}) {
        line += ' ';
        AppendDouble(line, v);
      }
      line += '\n';
      out << line;
    }
  });
}

void WriteTrajectoryKitti(const Trajectory& trajectory, const fs::path& path) {
  RequireFinite(trajectory, path);
  core::WriteFileAtomically(path, [&](std::ostream& out) {
    std::string line;
    for (const StampedPose& pose : trajectory) {
      const geometry::Mat4 M = pose.T_world_body.Matrix();
      line.clear();
      for (int i = 0; i < 12; ++i) {
        if (i > 0) line += ' ';
        AppendDouble(line, M(i / 4, i % 4));
      }
      line += '\n';
      out << line;
    }
  });
}

TrajectoryFormat GuessTrajectoryFormat(const fs::path& path) {
  const std::string text = core::ReadFileToString(path);
  const std::vector<DataLine> lines = SplitDataLines(text);
  if (!lines.empty()) {
    const std::size_t n = lines.front().fields.size();
    if (n == 8) return TrajectoryFormat::kTum;
    if (n == 12) return TrajectoryFormat::kKitti;
    core::ThrowInputError(Where(path, lines.front().number),
                          "cannot tell the trajectory format: expected 8 numbers per line (TUM "
                          "`t tx ty tz qx qy qz qw`) or 12 (KITTI 3x4 matrix), found " +
                              std::to_string(n) + " fields");
  }
  const std::string ext = path.extension().string();
  if (ext == ".tum") return TrajectoryFormat::kTum;
  if (ext == ".kitti") return TrajectoryFormat::kKitti;
  core::ThrowInputError(path.string(),
                        "holds no poses, so its format (TUM or KITTI) cannot be told");
}

Trajectory ReadTrajectory(const fs::path& path, TrajectoryFormat format) {
  return format == TrajectoryFormat::kTum ? ReadTrajectoryTum(path) : ReadTrajectoryKitti(path);
}

}  // namespace dspslam::io
