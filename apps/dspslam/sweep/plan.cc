#include "sweep/plan.h"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <map>

#include "core/error.h"
#include "core/files.h"

namespace dspslam::sweep {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

// FNV-1a: a hash that is the same on every machine and build, unlike std::hash.
std::string Fingerprint(const std::vector<std::vector<std::string>>& commands) {
  uint64_t h = 1469598103934665603ull;
  auto add = [&](const std::string& s) {
    for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
    h = (h ^ 0xffu) * 1099511628211ull;  // separator, so ["ab"] != ["a", "b"]
  };
  // argv[0] (the binary's path) is left out: a rebuilt or moved binary keeps finished cells.
  for (const auto& argv : commands) {
    for (std::size_t i = 1; i < argv.size(); ++i) add(argv[i]);
    add("\n");
  }
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

// Replaces {name} in `arg` by its value; an unknown name is an error naming the spec.
std::string Substitute(const std::string& arg, const std::map<std::string, std::string>& values,
                       const SweepSpec& spec) {
  std::string out;
  for (std::size_t i = 0; i < arg.size(); ++i) {
    if (arg[i] != '{') {
      out += arg[i];
      continue;
    }
    const auto end = arg.find('}', i);
    const std::string name = end == std::string::npos ? "" : arg.substr(i + 1, end - i - 1);
    const auto it = values.find(name);
    if (it == values.end()) {
      std::string known;
      for (const auto& [k, v] : values) known += (known.empty() ? "{" : ", {") + k + "}";
      core::ThrowInputError(spec.file.string(),
                            "'" + arg + "': unknown placeholder, expected one of " + known);
    }
    out += it->second;
    i = end;
  }
  return out;
}

std::string SourceFlag(InputKind kind) {
  switch (kind) {
    case InputKind::kKittiRaw:
      return "--kitti-raw";
    case InputKind::kKittiOdometry:
      return "--kitti-odometry";
    default:
      return "--sequence";
  }
}

}  // namespace

Plan MakePlan(const SweepSpec& spec, const fs::path& dir, const fs::path& binary) {
  Plan plan;
  plan.name = spec.name;
  plan.dir = fs::absolute(dir).lexically_normal();
  plan.binary = fs::absolute(binary).lexically_normal();
  plan.spec_file = spec.file;
  plan.timeout_s = spec.timeout_s;
  plan.metrics = spec.metrics;
  plan.slurm = spec.slurm;
  const std::string bin = plan.binary.string();
  for (const InputSpec& in : spec.inputs) {
    for (const VariantSpec& var : spec.variants) {
      for (uint64_t seed : in.seeds) {
        Cell c;
        c.index = static_cast<int>(plan.cells.size());
        c.input = in.name;
        c.variant = var.name;
        c.seed = seed;
        c.dir = plan.dir / "cells" / in.name / var.name / ("s" + std::to_string(seed));
        const fs::path run_dir = c.dir / "run";
        if (in.kind == InputKind::kSim) {
          c.sequence.dir = plan.dir / "sequences" / (in.name + "-s" + std::to_string(seed));
          c.sequence.argv = {bin,           "sim",
                             "--preset",    in.preset,
                             "--seed",      std::to_string(seed),
                             "--out",       c.sequence.dir.string(),
                             "--overwrite", "--quiet"};
          c.sequence.argv.insert(c.sequence.argv.end(), in.sim_args.begin(), in.sim_args.end());
        } else {
          c.sequence.dir = in.path;
        }
        const std::map<std::string, std::string> values = {{"sequence", c.sequence.dir.string()},
                                                           {"run", run_dir.string()},
                                                           {"cell", c.dir.string()},
                                                           {"seed", std::to_string(seed)},
                                                           {"input", in.name},
                                                           {"variant", var.name}};
        Step run{"run",
                 {bin, "run", SourceFlag(in.kind), c.sequence.dir.string(), "--out",
                  run_dir.string(), "--quiet"},
                 "run",
                 run_dir / "stats.json"};
        for (const auto* args : {&spec.run_args, &var.run_args}) {
          for (const std::string& a : *args) run.argv.push_back(Substitute(a, values, spec));
        }
        for (const auto& [key, value] : var.settings) {
          run.argv.insert(run.argv.end(), {"--set", key + "=" + value});
        }
        c.steps.push_back(std::move(run));
        for (const EvalSpec& e : var.has_evaluations ? var.evaluations : spec.evaluations) {
          Step s{"eval " + e.name,
                 {bin, "eval", e.name},
                 e.name,
                 c.dir / ("eval_" + e.name + ".json")};
          if (e.name == "traj") {
            fs::path gt = in.gt_trajectory;
            if (gt.empty()) {
              if (in.kind == InputKind::kKittiRaw || in.kind == InputKind::kKittiOdometry) {
                core::ThrowInputError(spec.file.string() + ": inputs[" + in.name + "]",
                                      "eval traj needs gt_trajectory: FILE (TUM or KITTI) for a "
                                      "KITTI folder");
              }
              gt = c.sequence.dir / "groundtruth" / "poses_tum.txt";
            }
            s.argv.insert(s.argv.end(), {"--gt", gt.string(), "--est",
                                         (run_dir / "trajectory.tum").string(), "--align", "se3"});
          } else if (e.name == "objects") {
            s.argv.insert(s.argv.end(),
                          {"--gt", c.sequence.dir.string(), "--est", run_dir.string()});
          }
          s.argv.insert(s.argv.end(), {"--json", s.json_file.string()});
          for (const std::string& a : e.args) s.argv.push_back(Substitute(a, values, spec));
          c.steps.push_back(std::move(s));
        }
        std::vector<std::vector<std::string>> commands = {c.sequence.argv};
        for (const Step& s : c.steps) commands.push_back(s.argv);
        c.fingerprint = Fingerprint(commands);
        plan.cells.push_back(std::move(c));
      }
    }
  }
  return plan;
}

void WritePlan(const Plan& plan) {
  Json j;
  j["schema"] = "dspslam.sweep.plan/1";
  j["name"] = plan.name;
  j["dir"] = plan.dir.string();
  j["binary"] = plan.binary.string();
  j["spec"] = plan.spec_file.string();
  j["timeout_s"] = plan.timeout_s;
  Json metrics = Json::array();
  for (const MetricSpec& m : plan.metrics) {
    metrics.push_back({{"key", m.key}, {"label", m.label}, {"better", ToString(m.better)}});
  }
  j["metrics"] = metrics;
  const SlurmSpec& s = plan.slurm;
  j["slurm"] = {{"cpus_per_task", s.cpus_per_task},
                {"mem", s.mem},
                {"time", s.time},
                {"partition", s.partition},
                {"sbatch_args", Json(s.sbatch_args)}};
  Json cells = Json::array();
  for (const Cell& c : plan.cells) {
    Json steps = Json::array();
    for (const Step& st : c.steps) {
      steps.push_back({{"name", st.name},
                       {"argv", Json(st.argv)},
                       {"metrics_prefix", st.metrics_prefix},
                       {"json", st.json_file.string()}});
    }
    cells.push_back(
        {{"index", c.index},
         {"input", c.input},
         {"variant", c.variant},
         {"seed", c.seed},
         {"dir", c.dir.string()},
         {"sequence", {{"dir", c.sequence.dir.string()}, {"argv", Json(c.sequence.argv)}}},
         {"steps", steps},
         {"fingerprint", c.fingerprint}});
  }
  j["cells"] = cells;
  core::WriteFileAtomically(plan.dir / "plan.json",
                            [&](std::ostream& out) { out << j.dump(1) << "\n"; });
}

Plan ReadPlan(const fs::path& dir) {
  const fs::path file = dir / "plan.json";
  if (!fs::exists(file)) {
    core::ThrowInputError(file.string(),
                          "no sweep plan here (is this a sweep folder? `dspslam "
                          "sweep SPEC --out DIR` writes it)");
  }
  try {
    const Json j = Json::parse(core::ReadFileToString(file));
    if (j.at("schema") != "dspslam.sweep.plan/1") {
      core::ThrowInputError(file.string(), "unknown schema " + j.at("schema").dump());
    }
    Plan p;
    p.name = j.at("name");
    p.dir = j.at("dir").get<std::string>();
    p.binary = j.at("binary").get<std::string>();
    p.spec_file = j.at("spec").get<std::string>();
    p.timeout_s = j.at("timeout_s");
    for (const Json& m : j.at("metrics")) {
      MetricSpec metric{m.at("key"), m.at("label")};
      if (m.contains("better")) {
        ParseBetter(m.at("better").get<std::string>(), &metric.better);
      } else if (m.value("higher_is_better", false)) {  // plans written before "one" existed
        metric.better = Better::kHigher;
      }
      p.metrics.push_back(metric);
    }
    const Json& s = j.at("slurm");
    p.slurm = {s.at("cpus_per_task"), s.at("mem"), s.at("time"), s.at("partition"),
               s.at("sbatch_args")};
    for (const Json& cj : j.at("cells")) {
      Cell c;
      c.index = cj.at("index");
      c.input = cj.at("input");
      c.variant = cj.at("variant");
      c.seed = cj.at("seed");
      c.dir = cj.at("dir").get<std::string>();
      c.sequence.dir = cj.at("sequence").at("dir").get<std::string>();
      c.sequence.argv = cj.at("sequence").at("argv");
      for (const Json& st : cj.at("steps")) {
        c.steps.push_back({st.at("name"), st.at("argv"), st.at("metrics_prefix"),
                           st.at("json").get<std::string>()});
      }
      c.fingerprint = cj.at("fingerprint");
      if (c.index != static_cast<int>(p.cells.size())) {
        core::ThrowInputError(file.string(),
                              "cells out of order at index " + std::to_string(c.index));
      }
      p.cells.push_back(std::move(c));
    }
    return p;
  } catch (const nlohmann::json::exception& e) {
    core::ThrowInputError(file.string(), std::string("malformed plan: ") + e.what());
  }
}

}  // namespace dspslam::sweep
