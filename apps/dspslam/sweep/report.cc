#include "sweep/report.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>

#include "core/error.h"
#include "core/files.h"
#include "sweep/cell.h"

namespace dspslam::sweep {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

struct Sample {
  double value;
  uint64_t seed;
};

MetricSummary Summarise(const MetricSpec& spec, std::vector<Sample> samples) {
  MetricSummary m;
  m.spec = spec;
  m.n = static_cast<int>(samples.size());
  if (samples.empty()) return m;
  double sum = 0;
  for (const Sample& s : samples) sum += s.value;
  m.mean = sum / m.n;
  double ss = 0;
  for (const Sample& s : samples) ss += (s.value - m.mean) * (s.value - m.mean);
  m.std = m.n > 1 ? std::sqrt(ss / (m.n - 1)) : 0.0;  // sample standard deviation
  std::sort(samples.begin(), samples.end(),
            [](const Sample& a, const Sample& b) { return a.value < b.value; });
  m.median = m.n % 2 ? samples[m.n / 2].value
                     : 0.5 * (samples[m.n / 2 - 1].value + samples[m.n / 2].value);
  const Sample* worst = spec.better == Better::kHigher ? &samples.front() : &samples.back();
  if (spec.better == Better::kOne) {
    for (const Sample& s : samples)
      if (std::fabs(s.value - 1.0) > std::fabs(worst->value - 1.0)) worst = &s;
  }
  m.worst = worst->value;
  m.worst_seed = worst->seed;
  return m;
}

// Up to 4 significant digits, without an exponent for the usual ranges.
std::string Num(double v) {
  char buf[32];
  const double a = std::fabs(v);
  if (a != 0 && (a < 1e-3 || a >= 1e6)) {
    std::snprintf(buf, sizeof(buf), "%.3g", v);
  } else if (a >= 100) {
    std::snprintf(buf, sizeof(buf), "%.1f", v);
  } else {
    std::snprintf(buf, sizeof(buf), "%.4g", v);
  }
  return buf;
}

std::string Label(const MetricSpec& m) { return m.label.empty() ? m.key : m.label; }

Json SummaryJson(const MetricSummary& m) {
  if (m.n == 0) return {{"n", 0}};
  return {{"n", m.n},
          {"mean", m.mean},
          {"std", m.std},
          {"median", m.median},
          {"worst", m.worst},
          {"worst_seed", m.worst_seed},
          {"better", ToString(m.spec.better)}};
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

}  // namespace

SweepReport MakeReport(const Plan& plan) {
  SweepReport report;
  report.name = plan.name;
  report.columns = plan.metrics;
  std::map<std::pair<std::string, std::string>, std::size_t> group_of;
  std::vector<std::map<std::string, std::vector<Sample>>> samples;
  std::vector<std::vector<double>> run_s, cell_s;
  for (const Cell& cell : plan.cells) {
    const auto key = std::make_pair(cell.input, cell.variant);
    if (!group_of.count(key)) {
      group_of[key] = report.groups.size();
      GroupSummary& group = report.groups.emplace_back();
      group.input = cell.input;
      group.variant = cell.variant;
      samples.emplace_back();
      run_s.emplace_back();
      cell_s.emplace_back();
    }
    const std::size_t g = group_of[key];
    GroupSummary& group = report.groups[g];
    ++group.cells;
    std::optional<CellResult> r;
    try {
      r = ReadCellResult(cell);
    } catch (const core::InputError& e) {
      r = MissingResult(cell, e.what());
    }
    if (!r || r->fingerprint != cell.fingerprint) {
      ++group.missing;
      continue;
    }
    if (!r->ok) {
      ++group.failed;
      group.errors.push_back(cell.Id() + ": " + r->error);
      continue;
    }
    ++group.ok;
    for (const auto& [k, v] : r->metrics) samples[g][k].push_back({v, cell.seed});
    cell_s[g].push_back(r->seconds);
    if (r->metrics.count("run.seconds")) run_s[g].push_back(r->metrics.at("run.seconds"));
  }
  auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? 0.0 : s / v.size();
  };
  for (std::size_t g = 0; g < report.groups.size(); ++g) {
    GroupSummary& group = report.groups[g];
    group.run_s_mean = mean(run_s[g]);
    group.cell_s_mean = mean(cell_s[g]);
    for (const MetricSpec& m : plan.metrics) {
      const auto it = samples[g].find(m.key);
      group.metrics.push_back(
          Summarise(m, it == samples[g].end() ? std::vector<Sample>{} : it->second));
    }
    for (const auto& [k, v] : samples[g]) {
      MetricSpec spec{k, ""};
      for (const MetricSpec& m : plan.metrics) {
        if (m.key == k) spec = m;
      }
      group.all.push_back(Summarise(spec, v));
    }
  }
  return report;
}

std::string FormatMarkdown(const SweepReport& r) {
  std::ostringstream o;
  o << "| input | variant | ok | run (s) |";
  for (const MetricSpec& m : r.columns) {
    o << " " << Label(m) << " "
      << (m.better == Better::kHigher ? "↑" : (m.better == Better::kOne ? "→1" : "↓")) << " |";
  }
  o << "\n|---|---|---|---|";
  for (std::size_t i = 0; i < r.columns.size(); ++i) o << "---|";
  o << "\n";
  for (const GroupSummary& g : r.groups) {
    o << "| " << g.input << " | " << g.variant << " | " << g.ok << "/" << g.cells << " | "
      << (g.ok ? Num(g.run_s_mean) : "–") << " |";
    for (const MetricSummary& m : g.metrics) {
      if (m.n == 0) {
        o << " – |";
        continue;
      }
      o << " " << Num(m.mean) << " ± " << Num(m.std) << " (" << Num(m.median) << "; "
        << Num(m.worst) << " @" << m.worst_seed << ") |";
    }
    o << "\n";
  }
  o << "\nEach metric: mean ± std (median; worst @seed) over the cells that succeeded; "
       "↑ higher is better, ↓ lower is better, →1 closest to 1 is better.\n";
  bool any_error = false;
  for (const GroupSummary& g : r.groups) {
    for (const std::string& e : g.errors) {
      if (!any_error) o << "\nFailed cells:\n";
      any_error = true;
      o << "- " << e << "\n";
    }
  }
  return o.str();
}

std::string FormatCsv(const SweepReport& r) {
  std::ostringstream o;
  o << "input,variant,cells,ok,failed,missing,success_rate,run_s_mean,cell_s_mean";
  for (const MetricSpec& m : r.columns) {
    for (const char* stat : {"mean", "std", "median", "worst", "worst_seed"}) {
      o << "," << CsvField(m.key + "." + stat);
    }
  }
  o << "\n";
  for (const GroupSummary& g : r.groups) {
    o << CsvField(g.input) << "," << CsvField(g.variant) << "," << g.cells << "," << g.ok << ","
      << g.failed << "," << g.missing << "," << (g.cells ? double(g.ok) / g.cells : 0.0) << ","
      << g.run_s_mean << "," << g.cell_s_mean;
    for (const MetricSummary& m : g.metrics) {
      if (m.n == 0) {
        o << ",,,,,";
      } else {
        char buf[160];
        std::snprintf(buf, sizeof(buf), ",%.10g,%.10g,%.10g,%.10g,%llu", m.mean, m.std, m.median,
                      m.worst, static_cast<unsigned long long>(m.worst_seed));
        o << buf;
      }
    }
    o << "\n";
  }
  return o.str();
}

void WriteReport(const SweepReport& r, const fs::path& dir) {
  Json groups = Json::array();
  for (const GroupSummary& g : r.groups) {
    Json headline = Json::object(), all = Json::object();
    for (const MetricSummary& m : g.metrics) headline[m.spec.key] = SummaryJson(m);
    for (const MetricSummary& m : g.all) all[m.spec.key] = SummaryJson(m);
    groups.push_back({{"input", g.input},
                      {"variant", g.variant},
                      {"cells", g.cells},
                      {"ok", g.ok},
                      {"failed", g.failed},
                      {"missing", g.missing},
                      {"success_rate", g.cells ? double(g.ok) / g.cells : 0.0},
                      {"run_s_mean", g.run_s_mean},
                      {"cell_s_mean", g.cell_s_mean},
                      {"metrics", headline},
                      {"all_metrics", all},
                      {"errors", g.errors}});
  }
  const Json j = {{"schema", "dspslam.sweep.report/1"}, {"name", r.name}, {"groups", groups}};
  core::WriteFileAtomically(dir / "report.json", [&](std::ostream& o) { o << j.dump(1) << "\n"; });
  core::WriteFileAtomically(dir / "report.csv", [&](std::ostream& o) { o << FormatCsv(r); });
  core::WriteFileAtomically(dir / "report.md", [&](std::ostream& o) {
    o << "# Sweep " << r.name << "\n\n" << FormatMarkdown(r);
  });
}

}  // namespace dspslam::sweep
