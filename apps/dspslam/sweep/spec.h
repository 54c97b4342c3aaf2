#pragma once
// The sweep spec: a YAML file naming the inputs (simulator presets with seeds, or recorded
// sequences), the variants (run flags and settings keys) and the evaluations. Every
// input × seed × variant is one cell. The format is documented in docs/sweep.md.
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace dspslam::sweep {

/// One evaluation of a cell: `dspslam eval NAME ...` with its JSON read into the metrics.
struct EvalSpec {
  std::string name;               ///< traj, objects, or any other `dspslam eval` subcommand
  std::vector<std::string> args;  ///< extra arguments after the defaults of that evaluation
};

/// Where a cell's sequence comes from.
enum class InputKind { kSim, kSequence, kKittiRaw, kKittiOdometry };

struct InputSpec {
  std::string name;  ///< unique among the inputs; letters, digits, '_', '-', '.'
  InputKind kind = InputKind::kSim;
  std::string preset;                 ///< kSim: the simulator preset
  std::vector<std::string> sim_args;  ///< kSim: extra `dspslam sim` arguments (--set, --duration)
  std::filesystem::path path;         ///< datasets: the folder (absolute)
  std::vector<uint64_t> seeds;        ///< kSim: simulator seeds; datasets: repeat numbers 1..N
  std::filesystem::path
      gt_trajectory;  ///< absolute; empty: the sequence's groundtruth/poses_tum.txt
};

struct VariantSpec {
  std::string name;                                           ///< unique among the variants
  std::vector<std::string> run_args;                          ///< extra `dspslam run` arguments
  std::vector<std::pair<std::string, std::string>> settings;  ///< settings keys (`run --set`)
  bool has_evaluations = false;  ///< evaluations below replace the spec's
  std::vector<EvalSpec> evaluations;
};

/// A column of the report: a metric key of the cells' results and which way is better.
enum class Better { kLower, kHigher, kOne };  ///< kOne: closest to 1 (ratios)

struct MetricSpec {
  std::string key;    ///< e.g. traj.ate_trans.rmse (docs/sweep.md lists the keys)
  std::string label;  ///< column title; the key when empty
  Better better = Better::kLower;
};

/// "lower", "higher", "one"; ParseBetter returns false for other text.
std::string ToString(Better b);
bool ParseBetter(const std::string& text, Better* b);

/// Resources of one Slurm array task.
struct SlurmSpec {
  int cpus_per_task = 2;                 ///< --cpus-per-task
  std::string mem = "8G";                ///< --mem
  std::string time = "02:00:00";         ///< --time (a task's limit)
  std::string partition;                 ///< --partition; empty: the cluster's default
  std::vector<std::string> sbatch_args;  ///< more sbatch options, e.g. --account=X
};

struct SweepSpec {
  std::string name;            ///< the sweep's name (job name, report title)
  std::filesystem::path file;  ///< the spec file
  std::vector<InputSpec> inputs;
  std::vector<VariantSpec> variants;  ///< at least one; a spec without any has one named "default"
  std::vector<std::string> run_args;  ///< `dspslam run` arguments of every variant
  std::vector<EvalSpec> evaluations;  ///< default: traj
  std::vector<MetricSpec> metrics;    ///< report columns; default: DefaultMetrics()
  double timeout_s = 0;               ///< limit of each step of a cell (0: none)
  SlurmSpec slurm;
};

/// Reads and checks a spec. Relative paths resolve against the spec file's folder. Throws
/// core::InputError "<file>:<line>: <key>: <what>, expected <...>" for every mistake.
SweepSpec ReadSweepSpec(const std::filesystem::path& file);

/// The same from text (`file` names it in messages and anchors relative paths).
SweepSpec ParseSweepSpec(const std::string& text, const std::filesystem::path& file);

/// The report's columns when the spec names none: ATE, drift, tracked share, objects.
std::vector<MetricSpec> DefaultMetrics();

}  // namespace dspslam::sweep
