#pragma once
// Trajectory files in the two formats users expect (REFERENCE §7):
//
//  TUM    one pose per line: `t tx ty tz qx qy qz qw` — time in seconds, position in metres,
//         unit quaternion (Hamilton, x y z w) of the body-to-world rotation. Lines starting with
//         `#` and blank lines are skipped. Times must increase strictly.
//  KITTI  one pose per line: the 12 numbers of the 3×4 matrix [R | t] (body-to-world), row-major.
//         The file holds no times: they come from a separate list, or are line index × 0.1 s
//         (KITTI's 10 Hz) when none is given. Blank lines and `#` lines are skipped as well.
//
// Readers throw core::InputError("<file>:<line>: <what was wrong>") on bad content; writers
// write atomically (core::WriteFileAtomically) with the shortest text that reads back to the
// same double, so a write/read round trip is exact.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "io/trajectory.h"

namespace dspslam::io {

enum class TrajectoryFormat { kTum, kKitti };

/// "tum" or "kitti".
std::string ToString(TrajectoryFormat format);
/// Parses "tum" / "kitti" (case-sensitive); nullopt otherwise.
std::optional<TrajectoryFormat> ParseTrajectoryFormat(std::string_view name);

/// KITTI files carry no times; without a list, pose i gets i × kKittiDefaultFramePeriodNs.
inline constexpr int64_t kKittiDefaultFramePeriodNs = 100'000'000;  // 0.1 s (10 Hz)

/// Reads a TUM file. Quaternions are normalised; a quaternion whose norm is off 1 by more than
/// 1 % (or not finite) is an error, as are a field count other than 8, text that is not a
/// number, NaN / inf, and times that do not increase strictly. Times are converted to
/// nanoseconds exactly from their decimal text (no double rounding for 9 decimals).
Trajectory ReadTrajectoryTum(const std::filesystem::path& path);

/// Reads a KITTI pose file. The rotation part is replaced by the nearest rotation; a matrix
/// further than 1e-2 (Frobenius norm of RᵀR − I) from a rotation, or with det < 0, is an error.
/// times_ns, when given, must hold one strictly increasing time per pose; otherwise pose i
/// (0-based, counting pose lines only) gets time i × 0.1 s.
Trajectory ReadTrajectoryKitti(const std::filesystem::path& path,
                               const std::vector<int64_t>* times_ns = nullptr);

/// Writes `t tx ty tz qx qy qz qw` lines (time as exact decimal seconds) after a `#` header.
void WriteTrajectoryTum(const Trajectory& trajectory, const std::filesystem::path& path);
/// Writes 12 numbers per line, row-major [R | t]; the times are not written.
void WriteTrajectoryKitti(const Trajectory& trajectory, const std::filesystem::path& path);

/// Tells the format of a file: by the number of fields on its first pose line (8 → TUM,
/// 12 → KITTI); for a file without pose lines by its extension (".tum" → TUM, ".kitti" →
/// KITTI). Throws InputError naming the file (and line) when neither decides.
TrajectoryFormat GuessTrajectoryFormat(const std::filesystem::path& path);

/// Reads a file in the given format (KITTI with the default 0.1 s times).
Trajectory ReadTrajectory(const std::filesystem::path& path, TrajectoryFormat format);

/// Parses a decimal time in seconds ("1403636579.763555584", "12", "1.5e3") to nanoseconds.
/// Plain decimals are converted exactly (digits past the 9th decimal are rounded half up);
/// exponent notation goes through double. nullopt for text that is not a finite number or
/// does not fit in int64 nanoseconds.
std::optional<int64_t> ParseSecondsToNs(std::string_view text);

/// Formats nanoseconds as decimal seconds with up to 9 decimals and no trailing zeros
/// ("12.5", "-0.000000001", "3"); ParseSecondsToNs reads it back exactly.
std::string FormatNsAsSeconds(int64_t t_ns);

}  // namespace dspslam::io
