// The sweep's parts without the SLAM binary: the spec reader and its messages, the plan's cells
// and fingerprints, the report's statistics against numbers worked out by hand, resumption's
// choice of cells, and the child processes' outcomes.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "core/error.h"
#include "core/files.h"
#include "sweep/cell.h"
#include "sweep/plan.h"
#include "sweep/process.h"
#include "sweep/report.h"
#include "sweep/runners.h"
#include "sweep/spec.h"
#include "testing/test_support.h"

namespace dspslam::sweep {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

const char* kSpec = R"(
name: small
inputs:
  - name: city
    sim: tiny
    seeds: [3, 1, 2]
    duration: 4
    sim_set: {city.streets_x: 5}
  - name: town
    sim: demo
    seeds: {first: 10, count: 2}
run: [--sync]
variants:
  - name: slam
    evaluations: [traj]
  - name: objects
    run: [--objects, --detections-3d, "{sequence}/detections/3d"]
    settings: {ORBextractor.nFeatures: 1500, Objects.matching: "per_box_best"}
evaluations: [traj, {name: objects, args: [--radius, "3"]}]
metrics: [traj.ate.translation_m.rmse, {key: run.fps, label: fps, better: higher}]
timeout: 600
slurm: {cpus_per_task: 1, mem: 2G, time: "00:20:00"}
)";

std::string ErrorOf(const std::string& text) {
  try {
    ParseSweepSpec(text, "/specs/s.yaml");
  } catch (const core::InputError& e) {
    return e.what();
  }
  return "no error";
}

TEST(SweepSpec, ReadsEveryPart) {
  const SweepSpec s = ParseSweepSpec(kSpec, "/specs/s.yaml");
  EXPECT_EQ(s.name, "small");
  ASSERT_EQ(s.inputs.size(), 2u);
  EXPECT_EQ(s.inputs[0].preset, "tiny");
  EXPECT_EQ(s.inputs[0].seeds, (std::vector<uint64_t>{3, 1, 2}));
  EXPECT_EQ(s.inputs[0].sim_args,
            (std::vector<std::string>{"--duration", "4", "--set", "city.streets_x=5"}));
  EXPECT_EQ(s.inputs[1].seeds, (std::vector<uint64_t>{10, 11}));
  EXPECT_EQ(s.run_args, (std::vector<std::string>{"--sync"}));
  ASSERT_EQ(s.variants.size(), 2u);
  EXPECT_TRUE(s.variants[0].has_evaluations);
  EXPECT_FALSE(s.variants[1].has_evaluations);
  // A quoted value stays a string for the settings reader; a plain one stays a number.
  EXPECT_EQ(s.variants[1].settings,
            (std::vector<std::pair<std::string, std::string>>{
                {"ORBextractor.nFeatures", "1500"}, {"Objects.matching", "\"per_box_best\""}}));
  ASSERT_EQ(s.evaluations.size(), 2u);
  EXPECT_EQ(s.evaluations[1].args, (std::vector<std::string>{"--radius", "3"}));
  ASSERT_EQ(s.metrics.size(), 2u);
  EXPECT_EQ(s.metrics[0].label, "ATE (m)");  // the default metric's label and direction
  EXPECT_EQ(s.metrics[0].better, Better::kLower);
  EXPECT_EQ(s.metrics[1].better, Better::kHigher);
  EXPECT_EQ(s.timeout_s, 600);
  EXPECT_EQ(s.slurm.cpus_per_task, 1);
  EXPECT_EQ(s.slurm.mem, "2G");
}

TEST(SweepSpec, DefaultsWithoutVariantsEvaluationsOrMetrics) {
  const SweepSpec s = ParseSweepSpec("inputs: [{name: a, sim: tiny}]", "/specs/quick.yaml");
  EXPECT_EQ(s.name, "quick");
  ASSERT_EQ(s.variants.size(), 1u);
  EXPECT_EQ(s.variants[0].name, "default");
  EXPECT_EQ(s.inputs[0].seeds, (std::vector<uint64_t>{1}));
  ASSERT_EQ(s.evaluations.size(), 1u);
  EXPECT_EQ(s.evaluations[0].name, "traj");
  EXPECT_EQ(s.metrics.size(), DefaultMetrics().size());
}

TEST(SweepSpec, MistakesNameFileLineAndKey) {
  EXPECT_THAT(ErrorOf("inputs:\n  - name: a\n    sim: tiny\n    seedz: [1]\n"),
              HasSubstr("/specs/s.yaml:4: inputs.seedz: unknown key, expected one of"));
  EXPECT_THAT(ErrorOf("inputs:\n  - name: a\n    sim: nowhere\n"),
              HasSubstr("/specs/s.yaml:3: inputs[a].sim: unknown preset 'nowhere', expected"));
  EXPECT_THAT(ErrorOf("inputs: [{name: a, sim: tiny}, {name: a, sim: demo}]"),
              HasSubstr("the name 'a' appears twice"));
  EXPECT_THAT(ErrorOf("inputs: [{name: a, sim: tiny, seeds: [1, x]}]"),
              HasSubstr("inputs[a].seeds: got 'x', expected an integer"));
  EXPECT_THAT(ErrorOf("inputs: [{name: a, sim: tiny, seeds: [1, 1]}]"),
              HasSubstr("a seed repeats"));
  EXPECT_THAT(ErrorOf("inputs: [{name: a}]"), HasSubstr("give exactly one of sim"));
  EXPECT_THAT(ErrorOf("inputs: [{name: a/b, sim: tiny}]"), HasSubstr("not a folder-safe name"));
  EXPECT_THAT(ErrorOf("inputs: [{name: a, sequence: /no/such/folder}]"),
              HasSubstr("/no/such/folder is not a folder"));
  EXPECT_THAT(ErrorOf("variants: [{name: v}]"), HasSubstr("inputs: required"));
  EXPECT_THAT(ErrorOf("inputs: [{name: a, sim: tiny}]\nrun: --sync\n"),
              HasSubstr("/specs/s.yaml:2: run: expected a list"));
  EXPECT_THAT(ErrorOf("inputs: [{name: a, sim: tiny}\n"), HasSubstr("not valid YAML"));
  EXPECT_THAT(ErrorOf("inputs: [{name: a, sim: tiny}]\nmetrics: [{key: x, better: up}]"),
              HasSubstr("expected higher, lower or one"));
  // Settings keys are checked when the spec is read, not in every cell.
  EXPECT_THAT(ErrorOf("inputs: [{name: a, sim: tiny}]\n"
                      "variants:\n  - name: v\n    settings: {ORBextractor.nFeaturez: 10}\n"),
              HasSubstr("/specs/s.yaml:4: variants[v].settings: --set ORBextractor.nFeaturez: "
                        "not a settings key"));
  EXPECT_THAT(ErrorOf("inputs: [{name: a, sim: tiny}]\n"
                      "variants: [{name: v, settings: {ORBextractor.nLevels: 0}}]\n"),
              HasSubstr("variants[v].settings: --set ORBextractor.nLevels"));
}

TEST(SweepPlan, OneCellPerInputVariantSeedWithConcreteCommands) {
  const SweepSpec spec = ParseSweepSpec(kSpec, "/specs/s.yaml");
  const Plan plan = MakePlan(spec, "/sweeps/x", "/opt/bin/dspslam");
  ASSERT_EQ(plan.cells.size(), 10u);  // tiny: 3 seeds x 2 variants, demo: 2 x 2
  // Input, then variant, then seed: the first cells are on different sequences.
  EXPECT_EQ(plan.cells[0].Id(), "city/slam/s3");
  EXPECT_EQ(plan.cells[1].Id(), "city/slam/s1");
  EXPECT_EQ(plan.cells[3].Id(), "city/objects/s3");
  EXPECT_EQ(plan.cells[9].Id(), "town/objects/s11");
  const Cell& c = plan.cells[3];
  EXPECT_EQ(c.dir, fs::path("/sweeps/x/cells/city/objects/s3"));
  EXPECT_EQ(c.sequence.dir, fs::path("/sweeps/x/sequences/city-s3"));
  EXPECT_EQ(ShellJoin(c.sequence.argv),
            "/opt/bin/dspslam sim --preset tiny --seed 3 --out /sweeps/x/sequences/city-s3 "
            "--overwrite --quiet --duration 4 --set city.streets_x=5");
  ASSERT_EQ(c.steps.size(), 3u);
  EXPECT_EQ(ShellJoin(c.steps[0].argv),
            "/opt/bin/dspslam run --sequence /sweeps/x/sequences/city-s3 --out "
            "/sweeps/x/cells/city/objects/s3/run --quiet --sync --objects --detections-3d "
            "/sweeps/x/sequences/city-s3/detections/3d --set ORBextractor.nFeatures=1500 --set "
            "'Objects.matching=\"per_box_best\"'");
  EXPECT_EQ(ShellJoin(c.steps[1].argv),
            "/opt/bin/dspslam eval traj --gt /sweeps/x/sequences/city-s3/groundtruth/poses_tum.txt "
            "--est /sweeps/x/cells/city/objects/s3/run/trajectory.tum --align se3 --json "
            "/sweeps/x/cells/city/objects/s3/eval_traj.json");
  EXPECT_EQ(c.steps[2].name, "eval objects");
  EXPECT_EQ(c.steps[2].argv.back(), "3");
  EXPECT_EQ(plan.cells[0].steps.size(), 2u);  // the slam variant evaluates only the trajectory

  // The plan file gives back the same plan.
  testing::TempDir tmp;
  const Plan p2 = MakePlan(spec, tmp.path(), "/opt/bin/dspslam");
  WritePlan(p2);
  const Plan back = ReadPlan(tmp.path());
  ASSERT_EQ(back.cells.size(), p2.cells.size());
  for (std::size_t i = 0; i < back.cells.size(); ++i) {
    EXPECT_EQ(back.cells[i].fingerprint, p2.cells[i].fingerprint);
    EXPECT_EQ(back.cells[i].steps.size(), p2.cells[i].steps.size());
    EXPECT_EQ(back.cells[i].sequence.argv, p2.cells[i].sequence.argv);
  }
  ASSERT_EQ(back.metrics.size(), 2u);
  EXPECT_EQ(back.metrics[1].better, Better::kHigher);
  EXPECT_EQ(back.slurm.time, "00:20:00");
}

TEST(SweepPlan, FingerprintFollowsTheCommandsOnly) {
  SweepSpec spec = ParseSweepSpec(kSpec, "/specs/s.yaml");
  const Plan a = MakePlan(spec, "/sweeps/x", "/opt/bin/dspslam");
  const Plan moved_binary = MakePlan(spec, "/sweeps/x", "/elsewhere/dspslam");
  spec.variants[1].settings[0].second = "1000";
  const Plan b = MakePlan(spec, "/sweeps/x", "/opt/bin/dspslam");
  for (std::size_t i = 0; i < a.cells.size(); ++i) {
    EXPECT_EQ(a.cells[i].fingerprint, moved_binary.cells[i].fingerprint);
    const bool changed = a.cells[i].variant == "objects";
    EXPECT_EQ(a.cells[i].fingerprint != b.cells[i].fingerprint, changed) << a.cells[i].Id();
  }
}

TEST(SweepPlan, UnknownPlaceholderAndMissingGroundTruthAreErrors) {
  SweepSpec spec = ParseSweepSpec(kSpec, "/specs/s.yaml");
  spec.variants[1].run_args.push_back("{sequnce}/x");
  EXPECT_THROW(
      {
        try {
          MakePlan(spec, "/sweeps/x", "/bin/dspslam");
        } catch (const core::InputError& e) {
          EXPECT_THAT(e.what(), HasSubstr("'{sequnce}/x': unknown placeholder"));
          throw;
        }
      },
      core::InputError);
  testing::TempDir tmp;
  fs::create_directories(tmp / "drive");
  const SweepSpec kitti = ParseSweepSpec(
      "inputs: [{name: k, kitti_raw: " + (tmp / "drive").string() + "}]", "/specs/k.yaml");
  EXPECT_THROW(MakePlan(kitti, "/sweeps/k", "/bin/dspslam"), core::InputError);
}

// A plan of one input with seeds 1..5 and two variants, results written by hand.
struct HandMadeSweep {
  testing::TempDir tmp;
  Plan plan;
  HandMadeSweep() {
    const SweepSpec spec = ParseSweepSpec(
        "inputs: [{name: a, sim: tiny, seeds: {first: 1, count: 5}}]\n"
        "variants: [{name: v1}, {name: v2}]\n"
        "metrics: [{key: err, better: lower}, {key: recall, better: higher}, {key: absent},\n"
        "          {key: ratio, better: one}]\n",
        "/specs/h.yaml");
    plan = MakePlan(spec, tmp.path(), "/bin/dspslam");
  }
  void Write(int index, bool ok, std::map<std::string, double> metrics) {
    const Cell& c = plan.cells[static_cast<std::size_t>(index)];
    CellResult r = MissingResult(c, ok ? "" : "run exited with 2: error: boom");
    r.ok = ok;
    r.seconds = 10;
    r.metrics = std::move(metrics);
    r.metrics["run.seconds"] = 4 + index;
    WriteCellResult(c, r);
  }
};

TEST(SweepReport, StatisticsAgainstHandWorkedNumbers) {
  HandMadeSweep h;
  // v1 (cells 0-4, seeds 1-5): err 1, 2, 3, 4, 10; recall 0.9, 0.8, 1, 0.5, 0.7.
  // ratio 0.95, 1.2, 1.0, 0.7, 1.1.
  const double err[] = {1, 2, 3, 4, 10}, recall[] = {0.9, 0.8, 1.0, 0.5, 0.7};
  const double ratio[] = {0.95, 1.2, 1.0, 0.7, 1.1};
  for (int i = 0; i < 5; ++i)
    h.Write(i, true, {{"err", err[i]}, {"recall", recall[i]}, {"ratio", ratio[i]}});
  // v2: seed 1 ok, seed 2 failed, seed 3 from an older spec (another fingerprint), 4-5 not run.
  h.Write(5, true, {{"err", 7}});
  h.Write(6, false, {});
  {
    CellResult stale = MissingResult(h.plan.cells[7], "");
    stale.ok = true;
    stale.fingerprint = "0000";
    WriteCellResult(h.plan.cells[7], stale);
  }
  const SweepReport r = MakeReport(h.plan);
  ASSERT_EQ(r.groups.size(), 2u);
  const GroupSummary& g1 = r.groups[0];
  EXPECT_EQ(g1.cells, 5);
  EXPECT_EQ(g1.ok, 5);
  EXPECT_DOUBLE_EQ(g1.run_s_mean, 6.0);  // 4..8
  const MetricSummary& e = g1.metrics[0];
  EXPECT_EQ(e.n, 5);
  EXPECT_DOUBLE_EQ(e.mean, 4.0);
  EXPECT_NEAR(e.std, std::sqrt(50.0 / 4.0), 1e-12);  // squares 9+4+1+0+36, n-1 = 4
  EXPECT_DOUBLE_EQ(e.median, 3.0);
  EXPECT_DOUBLE_EQ(e.worst, 10.0);
  EXPECT_EQ(e.worst_seed, 5u);
  const MetricSummary& rec = g1.metrics[1];
  EXPECT_DOUBLE_EQ(rec.median, 0.8);
  EXPECT_DOUBLE_EQ(rec.worst, 0.5);  // higher is better: the worst is the smallest
  EXPECT_EQ(rec.worst_seed, 4u);
  EXPECT_EQ(g1.metrics[2].n, 0);
  EXPECT_DOUBLE_EQ(g1.metrics[3].worst, 0.7);  // closest to 1 is better: the furthest from 1
  EXPECT_EQ(g1.metrics[3].worst_seed, 4u);

  const GroupSummary& g2 = r.groups[1];
  EXPECT_EQ(g2.ok, 1);
  EXPECT_EQ(g2.failed, 1);
  EXPECT_EQ(g2.missing, 3);
  ASSERT_EQ(g2.errors.size(), 1u);
  EXPECT_EQ(g2.errors[0], "a/v2/s2: run exited with 2: error: boom");
  EXPECT_DOUBLE_EQ(g2.metrics[0].mean, 7.0);
  EXPECT_DOUBLE_EQ(g2.metrics[0].std, 0.0);

  const std::string md = FormatMarkdown(r);
  EXPECT_THAT(
      md,
      HasSubstr("| a | v1 | 5/5 | 6 | 4 ± 3.536 (3; 10 @5) | 0.78 ± 0.1924 (0.8; 0.5 @4) | – |"));
  EXPECT_THAT(md, HasSubstr("| a | v2 | 1/5 |"));
  EXPECT_THAT(md, HasSubstr("- a/v2/s2: run exited with 2: error: boom"));
  const std::string csv = FormatCsv(r);
  EXPECT_THAT(csv, HasSubstr("input,variant,cells,ok,failed,missing,success_rate,run_s_mean,"
                             "cell_s_mean,err.mean,err.std,err.median,err.worst,err.worst_seed"));
  EXPECT_THAT(csv, HasSubstr("\na,v2,5,1,1,3,0.2,"));
  WriteReport(r, h.plan.dir);
  EXPECT_TRUE(fs::exists(h.plan.dir / "report.json"));
  EXPECT_TRUE(fs::exists(h.plan.dir / "report.md"));
}

TEST(SweepResume, PendingCellsAreTheOnesWithoutACurrentSuccess) {
  HandMadeSweep h;
  h.Write(0, true, {});
  h.Write(1, false, {});
  {
    CellResult stale = MissingResult(h.plan.cells[2], "");
    stale.ok = true;
    stale.fingerprint = "0000";
    WriteCellResult(h.plan.cells[2], stale);
  }
  core::WriteFileAtomically(h.plan.cells[3].dir / "result.json",
                            [](std::ostream& o) { o << "{ half a file"; });
  EXPECT_EQ(PendingCells(h.plan, false), (std::vector<int>{1, 2, 3, 4, 5, 6, 7, 8, 9}));
  EXPECT_EQ(PendingCells(h.plan, true), (std::vector<int>{2, 3, 4, 5, 6, 7, 8, 9}));
  EXPECT_TRUE(CellDone(h.plan.cells[0]));
  EXPECT_FALSE(CellDone(h.plan.cells[3]));
}

TEST(SweepReport, FlattenMetricsKeepsNumbersAndBooleans) {
  const nlohmann::json j = nlohmann::json::parse(
      R"({"ate": {"translation_m": {"rmse": 0.5, "count": 3}}, "ok": true, "name": "x",
          "list": [1, 2], "none": null})");
  std::map<std::string, double> m;
  FlattenMetrics(j, "traj", &m);
  EXPECT_EQ(m, (std::map<std::string, double>{{"traj.ate.translation_m.count", 3},
                                              {"traj.ate.translation_m.rmse", 0.5},
                                              {"traj.ok", 1}}));
}

TEST(SweepProcess, ExitCodesSignalsTimeLimitsAndLogs) {
  testing::TempDir tmp;
  const fs::path log = tmp / "log.txt";
  ProcessResult r = RunProcess({"/bin/sh", "-c", "echo out; echo err >&2; exit 3"}, log);
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.Describe(), "exited with 3");
  EXPECT_EQ(core::ReadFileToString(log), "out\nerr\n");
  r = RunProcess({"/bin/sh", "-c", "kill -9 $$"}, log);
  EXPECT_EQ(r.signal, 9);
  EXPECT_THAT(r.Describe(), HasSubstr("killed by signal 9"));
  r = RunProcess({"/bin/sleep", "20"}, log, 0.3);
  EXPECT_TRUE(r.timed_out);
  EXPECT_LT(r.seconds, 10.0);
  EXPECT_TRUE(RunProcess({"true"}, "").ok());  // PATH look-up without a '/'
  EXPECT_THROW(RunProcess({"/no/such/program"}, log), std::runtime_error);
  EXPECT_EQ(ShellJoin({"a b", "it's", "x=1"}), "'a b' 'it'\\''s' x=1");
}

}  // namespace
}  // namespace dspslam::sweep
