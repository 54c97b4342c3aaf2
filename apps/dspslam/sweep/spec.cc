#include "sweep/spec.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "core/error.h"
#include "core/files.h"
#include "io/settings.h"
#include "sim/presets.h"

namespace dspslam::sweep {
namespace {

namespace fs = std::filesystem;

// Reads one YAML document with messages "<file>:<line>: <key>: <what>" (lines from 1).
class SpecReader {
 public:
  explicit SpecReader(fs::path file) : file_(std::move(file)) {}

  [[noreturn]] void Fail(const YAML::Node& at, const std::string& key,
                         const std::string& what) const {
    std::string where = file_.string();
    if (at.IsDefined() && at.Mark().line >= 0) where += ":" + std::to_string(at.Mark().line + 1);
    core::ThrowInputError(where, (key.empty() ? "" : key + ": ") + what);
  }

  // Rejects keys outside `allowed`, naming the allowed ones.
  void CheckKeys(const YAML::Node& map, const std::string& where,
                 const std::vector<std::string>& allowed) const {
    if (!map.IsMap()) Fail(map, where, "expected a map of keys");
    for (const auto& kv : map) {
      const std::string key = kv.first.as<std::string>();
      if (std::find(allowed.begin(), allowed.end(), key) == allowed.end()) {
        std::string list;
        for (const std::string& a : allowed) list += (list.empty() ? "" : ", ") + a;
        Fail(kv.first, Join(where, key), "unknown key, expected one of " + list);
      }
    }
  }

  std::string String(const YAML::Node& node, const std::string& key) const {
    if (!node.IsScalar()) Fail(node, key, "expected a text value");
    return node.as<std::string>();
  }

  double Number(const YAML::Node& node, const std::string& key) const {
    double v = 0;
    if (!node.IsScalar() || !YAML::convert<double>::decode(node, v) || !std::isfinite(v)) {
      Fail(node, key, "got '" + Describe(node) + "', expected a number");
    }
    return v;
  }

  int64_t Integer(const YAML::Node& node, const std::string& key, int64_t min_value) const {
    int64_t v = 0;
    if (!node.IsScalar() || !YAML::convert<int64_t>::decode(node, v)) {
      Fail(node, key, "got '" + Describe(node) + "', expected an integer");
    }
    if (v < min_value) {
      Fail(node, key, "got " + std::to_string(v) + ", expected >= " + std::to_string(min_value));
    }
    return v;
  }

  std::vector<std::string> StringList(const YAML::Node& node, const std::string& key) const {
    if (!node.IsSequence()) Fail(node, key, "expected a list, e.g. [--sync, --objects]");
    std::vector<std::string> out;
    for (const YAML::Node& item : node) out.push_back(String(item, key));
    return out;
  }

  // A map of scalars, kept in file order: `{ORBextractor.nFeatures: 1500}`.
  std::vector<std::pair<std::string, std::string>> ScalarMap(const YAML::Node& node,
                                                             const std::string& key) const {
    if (!node.IsMap()) Fail(node, key, "expected a map of KEY: VALUE");
    std::vector<std::pair<std::string, std::string>> out;
    for (const auto& kv : node) {
      const std::string k = kv.first.as<std::string>();
      if (!kv.second.IsScalar()) Fail(kv.second, Join(key, k), "expected a single value");
      // A quoted value stays a YAML string for the settings reader (`"global"`).
      const std::string v = kv.second.as<std::string>();
      out.emplace_back(k, kv.second.Tag() == "!" ? "\"" + v + "\"" : v);
    }
    return out;
  }

  fs::path Path(const YAML::Node& node, const std::string& key) const {
    const fs::path p = String(node, key);
    return fs::weakly_canonical(p.is_absolute() ? p : file_.parent_path() / p);
  }

  static std::string Join(const std::string& a, const std::string& b) {
    return a.empty() ? b : a + "." + b;
  }

  static std::string Describe(const YAML::Node& node) {
    if (node.IsScalar()) return node.as<std::string>();
    if (node.IsSequence()) return "a list";
    if (node.IsMap()) return "a map";
    return "nothing";
  }

 private:
  fs::path file_;
};

bool ValidName(const std::string& name) {
  return !name.empty() &&
         name.find_first_not_of(
             "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUV"
             "WXYZ0123456789_-.") == std::string::npos &&
         name != "." && name != "..";
}

std::string Name(const SpecReader& r, const YAML::Node& map, const std::string& where) {
  if (!map["name"]) r.Fail(map, where + ".name", "required");
  const std::string name = r.String(map["name"], where + ".name");
  if (!ValidName(name)) {
    r.Fail(map["name"], where + ".name",
           "'" + name + "' is not a folder-safe name (letters, digits, '_', '-', '.')");
  }
  return name;
}

std::vector<EvalSpec> Evaluations(const SpecReader& r, const YAML::Node& node,
                                  const std::string& key) {
  if (!node.IsSequence()) r.Fail(node, key, "expected a list of evaluations, e.g. [traj, objects]");
  std::vector<EvalSpec> out;
  for (const YAML::Node& item : node) {
    EvalSpec e;
    if (item.IsScalar()) {
      e.name = item.as<std::string>();
    } else {
      r.CheckKeys(item, key, {"name", "args"});
      if (!item["name"]) r.Fail(item, key + ".name", "required");
      e.name = r.String(item["name"], key + ".name");
      if (item["args"]) e.args = r.StringList(item["args"], key + ".args");
    }
    if (!ValidName(e.name)) r.Fail(item, key, "'" + e.name + "' is not an evaluation name");
    for (const EvalSpec& other : out) {
      if (other.name == e.name) r.Fail(item, key, "'" + e.name + "' appears twice");
    }
    out.push_back(std::move(e));
  }
  return out;
}

InputSpec Input(const SpecReader& r, const YAML::Node& node, const std::string& where) {
  r.CheckKeys(node, where,
              {"name", "sim", "sequence", "kitti_raw", "kitti_odometry", "seeds", "repeats",
               "duration", "sim_set", "sim_args", "gt_trajectory"});
  InputSpec in;
  in.name = Name(r, node, where);
  const std::string w = where + "[" + in.name + "]";
  int sources = 0;
  for (const char* k : {"sim", "sequence", "kitti_raw", "kitti_odometry"}) sources += !!node[k];
  if (sources != 1) {
    r.Fail(node, w, "give exactly one of sim (a preset), sequence, kitti_raw, kitti_odometry");
  }
  if (node["sim"]) {
    in.kind = InputKind::kSim;
    in.preset = r.String(node["sim"], w + ".sim");
    const std::vector<std::string> presets = sim::PresetNames();
    if (std::find(presets.begin(), presets.end(), in.preset) == presets.end()) {
      std::string list;
      for (const std::string& p : presets) list += (list.empty() ? "" : ", ") + p;
      r.Fail(node["sim"], w + ".sim", "unknown preset '" + in.preset + "', expected " + list);
    }
  } else {
    const char* key = node["sequence"]    ? "sequence"
                      : node["kitti_raw"] ? "kitti_raw"
                                          : "kitti_odometry";
    in.kind = node["sequence"]    ? InputKind::kSequence
              : node["kitti_raw"] ? InputKind::kKittiRaw
                                  : InputKind::kKittiOdometry;
    in.path = r.Path(node[key], w + "." + key);
    if (!fs::is_directory(in.path)) {
      r.Fail(node[key], w + "." + key, in.path.string() + " is not a folder");
    }
    for (const char* k : {"seeds", "duration", "sim_set", "sim_args"}) {
      if (node[k]) r.Fail(node[k], w + "." + k, "only for simulated inputs (sim: PRESET)");
    }
  }
  if (in.kind == InputKind::kSim) {
    if (node["repeats"]) {
      r.Fail(node["repeats"], w + ".repeats", "a simulated input repeats with seeds: [...]");
    }
    if (!node["seeds"]) {
      in.seeds = {1};
    } else if (node["seeds"].IsSequence()) {
      for (const YAML::Node& s : node["seeds"]) {
        in.seeds.push_back(static_cast<uint64_t>(r.Integer(s, w + ".seeds", 0)));
      }
    } else if (node["seeds"].IsMap()) {
      r.CheckKeys(node["seeds"], w + ".seeds", {"first", "count"});
      const YAML::Node s = node["seeds"];
      if (!s["first"] || !s["count"]) r.Fail(s, w + ".seeds", "expected {first: N, count: M}");
      const int64_t first = r.Integer(s["first"], w + ".seeds.first", 0);
      const int64_t count = r.Integer(s["count"], w + ".seeds.count", 1);
      for (int64_t i = 0; i < count; ++i) in.seeds.push_back(static_cast<uint64_t>(first + i));
    } else {
      r.Fail(node["seeds"], w + ".seeds", "expected a list [1, 2, 3] or {first: 1, count: 3}");
    }
    if (in.seeds.empty()) r.Fail(node["seeds"], w + ".seeds", "the list is empty");
    std::set<uint64_t> unique(in.seeds.begin(), in.seeds.end());
    if (unique.size() != in.seeds.size()) r.Fail(node["seeds"], w + ".seeds", "a seed repeats");
    if (node["duration"]) {
      const double d = r.Number(node["duration"], w + ".duration");
      if (d <= 0) r.Fail(node["duration"], w + ".duration", "expected seconds > 0");
      in.sim_args.insert(in.sim_args.end(), {"--duration", r.String(node["duration"], "")});
    }
    if (node["sim_set"]) {
      for (const auto& [k, v] : r.ScalarMap(node["sim_set"], w + ".sim_set")) {
        in.sim_args.insert(in.sim_args.end(), {"--set", k + "=" + v});
      }
    }
    if (node["sim_args"]) {
      const auto extra = r.StringList(node["sim_args"], w + ".sim_args");
      in.sim_args.insert(in.sim_args.end(), extra.begin(), extra.end());
    }
  } else {
    const int64_t repeats = node["repeats"] ? r.Integer(node["repeats"], w + ".repeats", 1) : 1;
    for (int64_t i = 1; i <= repeats; ++i) in.seeds.push_back(static_cast<uint64_t>(i));
  }
  if (node["gt_trajectory"]) {
    in.gt_trajectory = r.Path(node["gt_trajectory"], w + ".gt_trajectory");
    if (!fs::is_regular_file(in.gt_trajectory)) {
      r.Fail(node["gt_trajectory"], w + ".gt_trajectory",
             in.gt_trajectory.string() + " is not a file");
    }
  }
  return in;
}

VariantSpec Variant(const SpecReader& r, const YAML::Node& node, const std::string& where) {
  r.CheckKeys(node, where, {"name", "run", "settings", "evaluations"});
  VariantSpec v;
  v.name = Name(r, node, where);
  const std::string w = where + "[" + v.name + "]";
  if (node["run"]) v.run_args = r.StringList(node["run"], w + ".run");
  if (node["settings"]) {
    v.settings = r.ScalarMap(node["settings"], w + ".settings");
    // Checked now, against a small camera, so that a misspelt key fails here and not in every
    // cell after its sequence was made (the values' relations to the sequence's own calibration
    // are checked again by each run).
    io::Settings probe;
    probe.camera.width = 640;
    probe.camera.height = 480;
    probe.camera.fx = probe.camera.fy = 500;
    probe.camera.cx = 319.5;
    probe.camera.cy = 239.5;
    try {
      io::OverrideSettings(probe, v.settings);
    } catch (const core::InputError& e) {
      r.Fail(node["settings"], w + ".settings", e.what());
    }
  }
  if (node["evaluations"]) {
    v.has_evaluations = true;
    v.evaluations = Evaluations(r, node["evaluations"], w + ".evaluations");
  }
  return v;
}

MetricSpec Metric(const SpecReader& r, const YAML::Node& node) {
  MetricSpec m;
  if (node.IsScalar()) {
    m.key = node.as<std::string>();
  } else {
    r.CheckKeys(node, "metrics", {"key", "label", "better"});
    if (!node["key"]) r.Fail(node, "metrics.key", "required");
    m.key = r.String(node["key"], "metrics.key");
    if (node["label"]) m.label = r.String(node["label"], "metrics.label");
    if (node["better"]) {
      const std::string b = r.String(node["better"], "metrics.better");
      if (!ParseBetter(b, &m.better)) {
        r.Fail(node["better"], "metrics.better",
               "got '" + b + "', expected higher, lower or one (closest to 1)");
      }
      return m;
    }
  }
  // Without `better`, the default metrics' direction, else lower (errors, times).
  for (const MetricSpec& d : DefaultMetrics()) {
    if (d.key == m.key) {
      if (m.label.empty()) m.label = d.label;
      m.better = d.better;
    }
  }
  return m;
}

template <class T, class F>
std::vector<T> List(const SpecReader& r, const YAML::Node& node, const std::string& key, F item) {
  if (!node.IsSequence() || node.size() == 0) r.Fail(node, key, "expected a non-empty list");
  std::vector<T> out;
  for (std::size_t i = 0; i < node.size(); ++i) {
    out.push_back(item(node[i], key));
    for (std::size_t j = 0; j + 1 < out.size(); ++j) {
      if (out[j].name == out.back().name) {
        r.Fail(node[i], key, "the name '" + out.back().name + "' appears twice");
      }
    }
  }
  return out;
}

}  // namespace

std::string ToString(Better b) {
  return b == Better::kHigher ? "higher" : (b == Better::kOne ? "one" : "lower");
}

bool ParseBetter(const std::string& text, Better* b) {
  for (Better c : {Better::kLower, Better::kHigher, Better::kOne}) {
    if (text == ToString(c)) {
      *b = c;
      return true;
    }
  }
  return false;
}

std::vector<MetricSpec> DefaultMetrics() {
  return {{"traj.ate.translation_m.rmse", "ATE (m)", Better::kLower},
          {"traj.kitti_drift.t_rel_percent", "t_rel (%)", Better::kLower},
          {"run.tracked_fraction", "tracked", Better::kHigher},
          {"objects.overall.recall", "recall", Better::kHigher},
          {"objects.overall.duplicates", "duplicates", Better::kLower},
          {"objects.overall.position_error_m.median", "pos. median (m)", Better::kLower},
          {"objects.overall.chamfer_percent.median", "Chamfer median (%)", Better::kLower},
          {"run.fps", "frames/s", Better::kHigher}};
}

SweepSpec ParseSweepSpec(const std::string& text, const fs::path& file) {
  const SpecReader r(file);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    core::ThrowInputError(file.string() + ":" + std::to_string(e.mark.line + 1),
                          "not valid YAML: " + e.msg);
  }
  r.CheckKeys(root, "",
              {"name", "inputs", "variants", "run", "evaluations", "metrics", "timeout", "slurm"});
  SweepSpec spec;
  spec.file = file;
  spec.name = root["name"] ? r.String(root["name"], "name") : file.stem().string();
  if (!ValidName(spec.name)) r.Fail(root["name"], "name", "expected a folder-safe name");
  if (!root["inputs"]) r.Fail(root, "inputs", "required: the sequences to run on");
  spec.inputs =
      List<InputSpec>(r, root["inputs"], "inputs",
                      [&](const YAML::Node& n, const std::string& k) { return Input(r, n, k); });
  if (root["variants"]) {
    spec.variants = List<VariantSpec>(
        r, root["variants"], "variants",
        [&](const YAML::Node& n, const std::string& k) { return Variant(r, n, k); });
  } else {
    spec.variants.emplace_back().name = "default";
  }
  if (root["run"]) spec.run_args = r.StringList(root["run"], "run");
  spec.evaluations = root["evaluations"] ? Evaluations(r, root["evaluations"], "evaluations")
                                         : std::vector<EvalSpec>{{"traj", {}}};
  if (root["metrics"]) {
    if (!root["metrics"].IsSequence()) r.Fail(root["metrics"], "metrics", "expected a list");
    for (const YAML::Node& m : root["metrics"]) spec.metrics.push_back(Metric(r, m));
  } else {
    spec.metrics = DefaultMetrics();
  }
  if (root["timeout"]) {
    spec.timeout_s = r.Number(root["timeout"], "timeout");
    if (spec.timeout_s < 0) r.Fail(root["timeout"], "timeout", "expected seconds >= 0");
  }
  if (root["slurm"]) {
    const YAML::Node s = root["slurm"];
    r.CheckKeys(s, "slurm", {"cpus_per_task", "mem", "time", "partition", "sbatch_args"});
    if (s["cpus_per_task"]) {
      spec.slurm.cpus_per_task =
          static_cast<int>(r.Integer(s["cpus_per_task"], "slurm.cpus_per_task", 1));
    }
    if (s["mem"]) spec.slurm.mem = r.String(s["mem"], "slurm.mem");
    if (s["time"]) spec.slurm.time = r.String(s["time"], "slurm.time");
    if (s["partition"]) spec.slurm.partition = r.String(s["partition"], "slurm.partition");
    if (s["sbatch_args"])
      spec.slurm.sbatch_args = r.StringList(s["sbatch_args"], "slurm.sbatch_args");
  }
  return spec;
}

SweepSpec ReadSweepSpec(const fs::path& file) {
  return ParseSweepSpec(core::ReadFileToString(file), fs::absolute(file));
}

}  // namespace dspslam::sweep
