// Sweeps (sim/src/experiment.cpp, external.cpp, plots.cpp): the Wilson interval against published
// values, the command-line values, the summary on hand-made records, tiny table-20 sweeps whose
// files are checked against each other (summary vs attempts, --jobs 1 vs 2, shards + merge vs one
// run), and external planners (dbp plan as one, and ones that time out, fail or write garbage).
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "dbp/io.h"
#include "dbp/sim/experiment.h"
#include "dbp/sim/external.h"
#include "dbp/sim/plots.h"
#include "fixture.h"
#include "sweep_fixture.h"

namespace dbp::sim {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// ---- helpers ----

using test_sweep::ReadLines;
using test_sweep::ReadText;
using test_sweep::ThrownMessage;

// A .jsonl file without its wall-clock fields (*_ms), one compact line per record.
std::string WithoutTimes(const fs::path& path) {
  std::string out;
  for (json j : ReadLines(path)) {
    for (auto it = j.begin(); it != j.end();) {
      const std::string& key = it.key();
      if (key.size() > 3 && key.compare(key.size() - 3, 3, "_ms") == 0) {
        it = j.erase(it);
      } else {
        ++it;
      }
    }
    out += j.dump() + "\n";
  }
  return out;
}

std::string SummaryJsonWithoutTiming(const fs::path& dir) {
  json j = json::parse(ReadText(dir / "summary.json"));
  EXPECT_TRUE(j.contains("timing"));
  j.erase("timing");
  return j.dump(2);
}

std::string SummaryMdWithoutTiming(const fs::path& dir) {
  const std::string md = ReadText(dir / "summary.md");
  const std::size_t cut = md.find(kTimingHeading);
  EXPECT_NE(cut, std::string::npos);
  return md.substr(0, cut);
}

// The deterministic content of a sweep directory.
void ExpectSameSweep(const fs::path& a, const fs::path& b) {
  EXPECT_EQ(WithoutTimes(a / "attempts.jsonl"), WithoutTimes(b / "attempts.jsonl"));
  EXPECT_EQ(WithoutTimes(a / "rounds.jsonl"), WithoutTimes(b / "rounds.jsonl"));
  EXPECT_EQ(SummaryJsonWithoutTiming(a), SummaryJsonWithoutTiming(b));
  EXPECT_EQ(SummaryMdWithoutTiming(a), SummaryMdWithoutTiming(b));
  for (const char* plot : {"gsr-table-20.png", "failures-table-20.png"}) {
    EXPECT_EQ(ReadText(a / plot), ReadText(b / plot)) << plot;
  }
}

// The tiny sweep of these tests: table-20, 2 seeds, all three built-in methods, at most 4
// attempts per round.
SweepOptions TinySweep() {
  SweepOptions o;
  o.scenario = "table-20";
  o.methods = {"dbp", "pca", "random"};
  o.seeds = {1, 2};
  o.max_attempts = 4;
  return o;
}

fs::path RunInto(const SweepOptions& options, const std::string& name) {
  return test_sweep::RunInto(options, "experiment_test/" + name);
}

// ---- Wilson interval and quantiles ----

TEST(WilsonIntervalTest, MatchesNewcombesPublishedValues) {
  // R. G. Newcombe, "Two-sided confidence intervals for the single proportion: comparison of
  // seven methods", Statistics in Medicine 17 (1998), Table II, method 3 (score interval).
  struct Case {
    int successes, trials;
    double low, high;
  };
  for (const Case& c : {Case{81, 263, 0.2553, 0.3662}, Case{15, 148, 0.0624, 0.1605},
                        Case{0, 20, 0.0, 0.1611}, Case{1, 29, 0.0061, 0.1718}}) {
    const Interval ci = WilsonInterval(c.successes, c.trials);
    EXPECT_NEAR(ci.low, c.low, 5e-5) << c.successes << "/" << c.trials;
    EXPECT_NEAR(ci.high, c.high, 5e-5) << c.successes << "/" << c.trials;
  }
}

TEST(WilsonIntervalTest, MatchesAHandComputedInterval) {
  // 8 of 10 at z = 1.96: p = 0.8, z^2/n = 0.38416, centre = (0.8 + 0.19208) / 1.38416 = 0.716738,
  // half-width = 1.96 sqrt(0.016 + 0.009604) / 1.38416 = 0.226581.
  const Interval ci = WilsonInterval(8, 10, 1.96);
  EXPECT_NEAR(ci.low, 0.716738 - 0.226581, 2e-6);
  EXPECT_NEAR(ci.high, 0.716738 + 0.226581, 2e-6);
  // All successes: the upper end is exactly 1; no trials: no information.
  EXPECT_EQ(WilsonInterval(10, 10).high, 1.0);
  EXPECT_NEAR(WilsonInterval(10, 10).low, 0.7225, 5e-5);
  EXPECT_EQ(WilsonInterval(0, 0).low, 0.0);
  EXPECT_EQ(WilsonInterval(0, 0).high, 1.0);
}

TEST(WilsonIntervalTest, RejectsImpossibleCounts) {
  EXPECT_NE(ThrownMessage([] { WilsonInterval(3, 2); }).find("3 of 2"), std::string::npos);
  EXPECT_THROW(WilsonInterval(-1, 2), std::invalid_argument);
  EXPECT_THROW(WilsonInterval(1, 2, 0.0), std::invalid_argument);
}

TEST(QuantileTest, NearestRank) {
  std::vector<double> v;
  for (int i = 20; i >= 1; --i) v.push_back(i);   // 20 .. 1, unsorted on purpose
  EXPECT_EQ(NearestRankQuantile(v, 0.95), 19.0);  // ceil(0.95 * 20) = 19th smallest
  EXPECT_EQ(NearestRankQuantile(v, 1.0), 20.0);
  EXPECT_EQ(NearestRankQuantile(v, 0.0), 1.0);
  EXPECT_EQ(NearestRankQuantile({7.0}, 0.95), 7.0);
  EXPECT_TRUE(std::isnan(NearestRankQuantile({}, 0.95)));
}

// ---- command-line values ----

TEST(SweepArgumentsTest, SeedRanges) {
  EXPECT_EQ(ParseSeedRange("3-7").first, 3u);
  EXPECT_EQ(ParseSeedRange("3-7").last, 7u);
  EXPECT_EQ(ParseSeedRange("3-7").size(), 5u);
  EXPECT_EQ(ParseSeedRange("9").last, 9u);
  const std::string m = ThrownMessage([] { ParseSeedRange("5-3"); });
  EXPECT_NE(m.find("--seeds"), std::string::npos) << m;
  EXPECT_NE(m.find("5-3"), std::string::npos) << m;
  for (const char* bad : {"", "a-b", "1-", "-3", "1-2-3", "1..4"}) {
    EXPECT_THROW(ParseSeedRange(bad), std::invalid_argument) << bad;
  }
}

TEST(SweepArgumentsTest, Shards) {
  EXPECT_EQ(ParseShard("1/4").index, 1);
  EXPECT_EQ(ParseShard("1/4").count, 4);
  const std::string m = ThrownMessage([] { ParseShard("3/2"); });
  EXPECT_NE(m.find("--shard"), std::string::npos) << m;
  EXPECT_NE(m.find("3/2"), std::string::npos) << m;
  for (const char* bad : {"2/2", "0/0", "-1/2", "1", "a/b", "1/2/3"}) {
    EXPECT_THROW(ParseShard(bad), std::invalid_argument) << bad;
  }
}

TEST(SweepArgumentsTest, ShardsPartitionTheSeeds) {
  const SeedRange range{11, 20};
  EXPECT_EQ(ShardSeeds(range, {0, 3}), (std::vector<uint64_t>{11, 14, 17, 20}));
  EXPECT_EQ(ShardSeeds(range, {1, 3}), (std::vector<uint64_t>{12, 15, 18}));
  EXPECT_EQ(ShardSeeds(range, {2, 3}), (std::vector<uint64_t>{13, 16, 19}));
  EXPECT_EQ(ShardSeeds(range, {0, 1}).size(), 10u);
  EXPECT_TRUE(ShardSeeds({5, 5}, {1, 2}).empty());
  // The top of the 64-bit range does not wrap around.
  const uint64_t top = UINT64_MAX;
  EXPECT_EQ(ShardSeeds({top - 2, top}, {0, 2}), (std::vector<uint64_t>{top - 2, top}));
}

TEST(SweepArgumentsTest, Methods) {
  EXPECT_EQ(ParseMethodSpec("pca").method, Method::kPca);
  EXPECT_FALSE(ParseMethodSpec("random").external);
  const MethodSpec e = ParseMethodSpec("external:plan --in {depth} --out {out}");
  EXPECT_TRUE(e.external);
  EXPECT_EQ(e.command, "plan --in {depth} --out {out}");
  const std::string m = ThrownMessage([] { ParseMethodSpec("dbq"); });
  EXPECT_NE(m.find("--method"), std::string::npos) << m;
  EXPECT_NE(m.find("dbq"), std::string::npos) << m;
  EXPECT_NE(ThrownMessage([] { ParseMethodSpec("external:plan {depth}"); }).find("{out}"),
            std::string::npos);
  EXPECT_NE(ThrownMessage([] { ParseMethodSpec("external:plan {out}"); }).find("{depth}"),
            std::string::npos);
  EXPECT_THROW(ParseMethodSpec("external:"), std::invalid_argument);
}

TEST(SweepArgumentsTest, OptionsNameTheBadField) {
  auto message = [](void (*edit)(SweepOptions&)) {
    SweepOptions o = TinySweep();
    edit(o);
    return ThrownMessage([&] { PrepareSweep(o); });
  };
  EXPECT_NE(message([](SweepOptions& o) {
              o.methods = {"dbp", "nope"};
            }).find("nope"),
            std::string::npos);
  EXPECT_NE(message([](SweepOptions& o) {
              o.methods = {"pca", "pca"};
            }).find("twice"),
            std::string::npos);
  EXPECT_NE(message([](SweepOptions& o) { o.methods.clear(); }).find("--method"),
            std::string::npos);
  EXPECT_NE(message([](SweepOptions& o) { o.gmm_modes = {"points3d"}; }).find("--gmm"),
            std::string::npos);
  EXPECT_NE(message([](SweepOptions& o) { o.jobs = 0; }).find("--jobs"), std::string::npos);
  EXPECT_NE(message([](SweepOptions& o) { o.seeds = {5, 3}; }).find("--seeds"), std::string::npos);
  EXPECT_NE(message([](SweepOptions& o) { o.shard = {3, 2}; }).find("--shard"), std::string::npos);
  EXPECT_NE(message([](SweepOptions& o) { o.noise = "fog"; }).find("fog"), std::string::npos);
  EXPECT_NE(message([](SweepOptions& o) { o.max_attempts = 0; }).find("--max-attempts"),
            std::string::npos);
  EXPECT_NE(
      message([](SweepOptions& o) { o.scenario = "no-such-scenario"; }).find("no-such-scenario"),
      std::string::npos);
  EXPECT_NE(message([](SweepOptions& o) { o.external.timeout_s = -1; }).find("timeout_s"),
            std::string::npos);
  SweepOptions o = TinySweep();
  o.config_path = "/nonexistent/planner.yaml";
  EXPECT_NE(ThrownMessage([&] { PrepareSweep(o); }).find("/nonexistent/planner.yaml"),
            std::string::npos);
}

TEST(SweepPlanTest, UsesTheScenariosPlannerFileAndSweepsTheGmmVariants) {
  SweepOptions o = TinySweep();
  o.scenario = "cosmetics";
  o.gmm_modes = {"weighted1d", "points2d"};
  const SweepPlan plan = PrepareSweep(o);
  EXPECT_EQ(fs::path(plan.config_source).filename(), "cosmetics.yaml");
  EXPECT_EQ(fs::path(plan.config_source).parent_path().filename(), "planners");
  // fixtures/planners/cosmetics.yaml: p = 0.05, n = 20, c = 80, fixed width 60 mm.
  EXPECT_DOUBLE_EQ(plan.planner.filter.keep_fraction, 0.05);
  EXPECT_EQ(plan.planner.candidates.num_angles, 20);
  EXPECT_DOUBLE_EQ(plan.planner.evaluator.c_px, 80.0);
  EXPECT_DOUBLE_EQ(plan.planner.modifier.fixed_width_m, 0.06);
  // dbp twice (both variants), pca and random once each, sorted by method then variant.
  std::vector<std::string> cells;
  for (const SweepPlan::Cell& c : plan.cells) cells.push_back(c.method.name + "/" + c.variant);
  EXPECT_EQ(cells,
            (std::vector<std::string>{"dbp/points2d", "dbp/weighted1d", "pca/-", "random/-"}));
  EXPECT_EQ(plan.cells[1].round.planner.evaluator.gmm_mode, GmmMode::kWeighted1d);
  EXPECT_EQ(plan.cells[2].round.planner.method, Method::kPca);
}

TEST(SweepPlanTest, PaperParametersOfTheBinAndTable) {
  for (const char* scenario : {"bin-45", "table-20"}) {
    SweepOptions o = TinySweep();
    o.scenario = scenario;
    const SweepPlan plan = PrepareSweep(o);
    EXPECT_EQ(fs::path(plan.config_source).filename(), std::string(scenario) + ".yaml");
    EXPECT_DOUBLE_EQ(plan.planner.filter.keep_fraction, 0.1) << scenario;
    EXPECT_EQ(plan.planner.candidates.num_angles, 20) << scenario;
    EXPECT_DOUBLE_EQ(plan.planner.evaluator.c_px, 80.0) << scenario;
    EXPECT_DOUBLE_EQ(plan.planner.reach.k, 0.5) << scenario;
    EXPECT_DOUBLE_EQ(plan.planner.modifier.fixed_width_m, 0.0) << scenario;
  }
}

// ---- records and summary on hand-made data ----

AttemptRecord MakeAttempt(const std::string& method, uint64_t seed, int index,
                          const std::string& outcome, std::vector<int> held = {}) {
  AttemptRecord a;
  a.scenario = "s";
  a.method = method;
  a.variant = "-";
  a.seed = seed;
  a.attempt = index;
  a.outcome = outcome;
  a.reason = "because";
  a.held_ids = held;
  for (std::size_t i = 0; i < held.size(); ++i) a.held_types.push_back("box");
  a.plan_ms = 10.0 * (index + 1);
  return a;
}

RoundRecord MakeRound(const std::string& method, uint64_t seed, int placed, int attempts,
                      int successes, int removed, int fell_out) {
  RoundRecord r;
  r.scenario = "s";
  r.method = method;
  r.variant = "-";
  r.seed = seed;
  r.stop = "consecutive_failures";
  r.placed = placed;
  r.dropped = placed;
  r.attempts = attempts;
  r.successes = successes;
  r.removed = removed;
  r.fell_out = fell_out;
  r.left = placed - removed - fell_out;
  return r;
}

TEST(SummaryTest, CountsByHand) {
  // pca: seed 1 = success, success (two objects at once), slipped; seed 2 = empty_grasp.
  // 2 of 4 attempts succeed; 3 of 10 placed objects were removed by grasps.
  const std::vector<AttemptRecord> attempts = {
      MakeAttempt("pca", 1, 0, "success", {3}), MakeAttempt("pca", 1, 1, "success", {1, 2}),
      MakeAttempt("pca", 1, 2, "slipped"), MakeAttempt("pca", 2, 0, "empty_grasp"),
      MakeAttempt("dbp", 1, 0, "empty_grasp")};
  const std::vector<RoundRecord> rounds = {MakeRound("pca", 1, 5, 3, 2, 3, 1),
                                           MakeRound("pca", 2, 5, 1, 0, 0, 0),
                                           MakeRound("dbp", 1, 5, 1, 0, 0, 0)};
  const SweepSummary s = Summarize(attempts, rounds);
  ASSERT_EQ(s.cells.size(), 2u);
  EXPECT_EQ(s.cells[0].method, "dbp");  // sorted
  const CellSummary& pca = s.cells[1];
  EXPECT_EQ(pca.rounds, 2);
  EXPECT_EQ(pca.attempts, 4);
  EXPECT_EQ(pca.successes, 2);
  EXPECT_DOUBLE_EQ(pca.gsr, 0.5);
  // Wilson 2/4 at z = 1.959964 by hand: z^2/n = 0.960365, centre = (0.5 + 0.480182) / 1.960365
  // = 0.5, half-width = 1.959964 sqrt(0.0625 + 0.060023) / 1.960365 = 0.349962.
  EXPECT_NEAR(pca.gsr_ci95.low, 0.5 - 0.349962, 2e-6);
  EXPECT_NEAR(pca.gsr_ci95.high, 0.5 + 0.349962, 2e-6);
  EXPECT_EQ(pca.placed, 10);
  EXPECT_EQ(pca.removed, 3);
  EXPECT_EQ(pca.fell_out, 1);
  EXPECT_EQ(pca.left, 6);
  EXPECT_DOUBLE_EQ(pca.dr, 0.3);
  EXPECT_EQ(pca.outcomes,
            (std::map<std::string, int64_t>{{"success", 2}, {"slipped", 1}, {"empty_grasp", 1}}));
  EXPECT_EQ(pca.stops.at("consecutive_failures"), 2);
  EXPECT_DOUBLE_EQ(pca.plan_ms_mean, (10 + 20 + 30 + 10) / 4.0);
  EXPECT_DOUBLE_EQ(pca.plan_ms_p95, 30.0);

  const json j = SummaryToJson(s);
  EXPECT_EQ(j["cells"][1]["successes"], 2);
  EXPECT_EQ(j["cells"][1]["outcomes"]["slipped"], 1);
  EXPECT_TRUE(j.contains("timing"));
  const std::string md = SummaryToMarkdown(s);
  EXPECT_NE(md.find("| s | pca | - | 2 | 4 | 2 | 50.0 % | 15.0–85.0 % | 10 | 3 | 1 | 6 | 30.0 % |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find(kTimingHeading), std::string::npos);
}

TEST(SummaryTest, RejectsInconsistentRecords) {
  const std::vector<RoundRecord> rounds = {MakeRound("pca", 1, 5, 1, 0, 0, 0)};
  // An attempt without a round.
  EXPECT_NE(ThrownMessage([&] {
              Summarize({MakeAttempt("pca", 9, 0, "slipped")}, rounds);
            }).find("seed 9"),
            std::string::npos);
  // A round whose attempt count does not match its records.
  EXPECT_NE(ThrownMessage([&] { Summarize({}, rounds); }).find("1 attempts"), std::string::npos);
  // The same round twice.
  EXPECT_NE(ThrownMessage([&] {
              Summarize({MakeAttempt("pca", 1, 0, "slipped")}, {rounds[0], rounds[0]});
            }).find("twice"),
            std::string::npos);
}

TEST(RecordsTest, JsonRoundTripAndFieldErrors) {
  AttemptRecord a = MakeAttempt("dbp", 7, 2, "success", {4});
  a.has_grasp = true;
  a.grasp.center_px = {100.25, 200.5};
  a.grasp.angle_deg = 27.0;
  a.grasp.width_m = 0.05;
  a.grasp.p_CG = {0.1, -0.2, 0.7};
  a.grasp.score = std::numeric_limits<double>::infinity();
  a.world_grasp.p_WG = {0.1, 0.2, 0.15};
  a.world_grasp.yaw_rad = -1.0;
  a.fell_out_ids = {9};
  const json j = ToJson(a);
  EXPECT_TRUE(j["grasp"]["score"].is_null());  // JSON has no infinity
  const AttemptRecord b = AttemptRecordFromJson(j, "x");
  EXPECT_EQ(ToJson(b), j);
  EXPECT_EQ(b.grasp.center_px.y, 200.5);
  EXPECT_EQ(b.world_grasp.p_WG.z(), 0.15);
  EXPECT_TRUE(std::isinf(b.grasp.score));
  EXPECT_EQ(b.fell_out_ids, std::vector<int>{9});

  json missing = j;
  missing.erase("outcome");
  const std::string m = ThrownMessage([&] { AttemptRecordFromJson(missing, "attempts.jsonl:3"); });
  EXPECT_NE(m.find("attempts.jsonl:3"), std::string::npos) << m;
  EXPECT_NE(m.find("outcome"), std::string::npos) << m;
  json typed = j;
  typed["seed"] = "seven";
  EXPECT_NE(ThrownMessage([&] { AttemptRecordFromJson(typed, "f"); }).find("seed"),
            std::string::npos);

  RoundRecord r = MakeRound("dbp", 7, 5, 1, 1, 1, 0);
  EXPECT_EQ(ToJson(RoundRecordFromJson(ToJson(r), "r")), ToJson(r));
  json broken = ToJson(r);
  broken["left"] = 0;  // 5 placed, 1 removed, 0 fell out, 0 left: 4 objects unaccounted for
  EXPECT_NE(ThrownMessage([&] { RoundRecordFromJson(broken, "rounds.jsonl:1"); }).find("placed"),
            std::string::npos);
}

TEST(PlotsTest, DrawsEveryCellAndRejectsAnUnknownScenario) {
  const SweepSummary s =
      Summarize({MakeAttempt("pca", 1, 0, "success", {3})}, {MakeRound("pca", 1, 5, 1, 1, 1, 0)});
  const cv::Mat gsr = PlotGsr(s, "s");
  EXPECT_EQ(gsr.type(), CV_8UC3);
  EXPECT_EQ(gsr.cols, PlotOptions().width_px);
  // Something was drawn besides the white background.
  cv::Mat grey;
  cv::extractChannel(gsr, grey, 0);
  EXPECT_LT(cv::countNonZero(grey == 255), gsr.rows * gsr.cols);
  EXPECT_EQ(PlotFailures(s, "s").rows, PlotOptions().height_px);
  EXPECT_THROW(PlotGsr(s, "other"), std::invalid_argument);
  PlotOptions tiny;
  tiny.width_px = 10;
  EXPECT_NE(ThrownMessage([&] { PlotGsr(s, "s", tiny); }).find("plot.width_px"), std::string::npos);
  EXPECT_EQ(PlotFileStem("my scene/1"), "my_scene_1");
}

// ---- tiny sweeps ----

TEST(SweepTest, FilesParseAndTheSummaryMatchesTheAttempts) {
  const fs::path dir = RunInto(TinySweep(), "smoke");
  for (const char* f : {"attempts.jsonl", "rounds.jsonl", "summary.json", "summary.md", "run.json",
                        "gsr-table-20.png", "failures-table-20.png"}) {
    EXPECT_TRUE(fs::is_regular_file(dir / f)) << f;
  }
  const std::vector<json> attempts = ReadLines(dir / "attempts.jsonl");
  const std::vector<json> rounds = ReadLines(dir / "rounds.jsonl");
  ASSERT_EQ(rounds.size(), 6u);  // 2 seeds x 3 methods
  ASSERT_FALSE(attempts.empty());

  // Recount every cell from the attempt lines.
  struct Count {
    int64_t attempts = 0, successes = 0, removed = 0, placed = 0, rounds = 0;
    std::map<std::string, int64_t> outcomes;
  };
  std::map<std::string, Count> counts;
  std::map<std::string, int> per_round;
  for (const json& a : attempts) {
    for (const char* key : {"scenario", "seed", "method", "variant", "attempt", "outcome", "reason",
                            "target_id", "target_type", "held_ids", "held_types", "grasp",
                            "world_grasp", "plan_ms", "trial_ms", "render_ms"}) {
      EXPECT_TRUE(a.contains(key)) << key;
    }
    Count& c = counts[a["method"].get<std::string>()];
    ++c.attempts;
    ++c.outcomes[a["outcome"].get<std::string>()];
    const bool success = a["outcome"] == "success";
    c.successes += success;
    EXPECT_EQ(success, !a["held_ids"].empty());
    EXPECT_EQ(a["held_ids"].size(), a["held_types"].size());
    c.removed += static_cast<int64_t>(a["held_ids"].size());
    EXPECT_LT(a["attempt"].get<int>(), 4);  // max_attempts
    EXPECT_EQ(a["variant"], a["method"] == "dbp" ? "points2d" : "-");
    EXPECT_EQ(a["grasp"]["center_px"].size(), 2u);
    EXPECT_EQ(a["world_grasp"]["p_WG_m"].size(), 3u);
    ++per_round[a["method"].get<std::string>() + "/" + std::to_string(a["seed"].get<int>())];
  }
  for (const json& r : rounds) {
    Count& c = counts[r["method"].get<std::string>()];
    ++c.rounds;
    c.placed += r["placed"].get<int64_t>();
    EXPECT_EQ(r["placed"].get<int>(),
              r["removed"].get<int>() + r["fell_out"].get<int>() + r["left"].get<int>());
    EXPECT_EQ(
        r["attempts"].get<int>(),
        per_round[r["method"].get<std::string>() + "/" + std::to_string(r["seed"].get<int>())]);
    EXPECT_EQ(r["dropped"], 20);
  }
  const json summary = json::parse(ReadText(dir / "summary.json"));
  ASSERT_EQ(summary["cells"].size(), 3u);
  for (const json& cell : summary["cells"]) {
    const Count& c = counts.at(cell["method"].get<std::string>());
    EXPECT_EQ(cell["scenario"], "table-20");
    EXPECT_EQ(cell["rounds"], c.rounds);
    EXPECT_EQ(cell["attempts"], c.attempts);
    EXPECT_EQ(cell["successes"], c.successes);
    EXPECT_DOUBLE_EQ(cell["gsr"].get<double>(), double(c.successes) / c.attempts);
    EXPECT_DOUBLE_EQ(cell["dr"].get<double>(), double(c.removed) / c.placed);
    using Counts = std::map<std::string, int64_t>;
    EXPECT_EQ(cell["outcomes"].get<Counts>(), c.outcomes);
    const double low = cell["gsr_ci95"][0], high = cell["gsr_ci95"][1];
    EXPECT_LE(low, cell["gsr"].get<double>());
    EXPECT_GE(high, cell["gsr"].get<double>());
    EXPECT_LT(high - low, 1.0);
  }
  const json run = json::parse(ReadText(dir / "run.json"));
  EXPECT_EQ(run["seed_list"], json::array({1, 2}));
  EXPECT_EQ(run["scenario"], "table-20");
  EXPECT_EQ(run["attempts"], attempts.size());
  EXPECT_EQ(cv::imread((dir / "gsr-table-20.png").string()).cols, PlotOptions().width_px);

  // Merge recomputes the same summary from the records alone.
  const fs::path again = test::TempDir("experiment_test/smoke-merged");
  MergeSweeps({dir.string()}, again.string(), "merge", "test");
  EXPECT_EQ(ReadText(again / "attempts.jsonl"), ReadText(dir / "attempts.jsonl"));
  EXPECT_EQ(ReadText(again / "summary.json"), ReadText(dir / "summary.json"));
}

TEST(SweepTest, TwoJobsGiveTheSameFilesAsOne) {
  const fs::path one = RunInto(TinySweep(), "jobs1");
  SweepOptions o = TinySweep();
  o.jobs = 2;
  const fs::path two = RunInto(o, "jobs2");
  ExpectSameSweep(one, two);
  EXPECT_EQ(json::parse(ReadText(two / "run.json"))["jobs"], 2);
  // More workers than seeds: each (seed, planner) round populates its own copy of the scene.
  o.jobs = 3;
  ExpectSameSweep(one, RunInto(o, "jobs3"));
}

TEST(SweepTest, ARecordIsTheRoundOfAFreshlyPopulatedWorld) {
  // What `dbp-sim trial` does: populate the seed's scene and run the round in that world.
  SweepOptions o = TinySweep();
  o.methods = {"pca"};
  o.seeds = {2, 2};
  const SweepPlan plan = PrepareSweep(o);
  const SweepResult sweep = RunSweep(plan);
  World world(BuildScene(plan.scenario, 2));
  world.Populate(2);
  const RoundResult round = RunRound(world, SceneGripper(world.scene()), plan.cells.at(0).round, 2);
  ASSERT_EQ(sweep.attempts.size(), round.attempts.size());
  for (std::size_t i = 0; i < round.attempts.size(); ++i) {
    const Attempt& a = round.attempts[i];
    const AttemptRecord& r = sweep.attempts[i];
    EXPECT_EQ(r.outcome, ToString(a.trial.outcome)) << i;
    EXPECT_EQ(r.reason, a.trial.reason) << i;
    EXPECT_EQ(r.grasp.center_px, a.grasp.center_px) << i;
    EXPECT_EQ(r.world_grasp.p_WG, a.world_grasp.p_WG) << i;
    EXPECT_EQ(r.target_id, a.target_id) << i;
  }
  ASSERT_EQ(sweep.rounds.size(), 1u);
  EXPECT_EQ(sweep.rounds[0].stop, ToString(round.stop));
  EXPECT_EQ(sweep.rounds[0].left, round.objects_left);
}

TEST(SweepTest, ShardsMergedGiveTheSameSummaryAsOneRun) {
  const fs::path whole = RunInto(TinySweep(), "whole");
  std::vector<std::string> parts;
  for (int i = 0; i < 2; ++i) {
    SweepOptions o = TinySweep();
    o.shard = {i, 2};
    const fs::path part = RunInto(o, "shard" + std::to_string(i));
    EXPECT_EQ(json::parse(ReadText(part / "run.json"))["seed_list"], json::array({1 + i}));
    parts.push_back(part.string());
  }
  const fs::path merged = test::TempDir("experiment_test/merged");
  const SweepResult r = MergeSweeps(parts, merged.string(), "merge", "test");
  EXPECT_EQ(r.rounds.size(), 6u);
  ExpectSameSweep(whole, merged);
  EXPECT_EQ(json::parse(ReadText(merged / "run.json"))["merged_from"].size(), 2u);

  // The same shard twice overlaps: an error naming both directories.
  const std::string overlap = ThrownMessage([&] {
    MergeSweeps({parts[0], parts[0]}, test::TempDir("experiment_test/overlap").string(), "m", "t");
  });
  EXPECT_NE(overlap.find("in both"), std::string::npos) << overlap;
  // A shard run with other settings does not merge.
  SweepOptions other = TinySweep();
  other.shard = {1, 2};
  other.max_attempts = 3;
  const fs::path odd = RunInto(other, "shard1-other");
  const std::string incompatible = ThrownMessage([&] {
    MergeSweeps({parts[0], odd.string()}, test::TempDir("experiment_test/incompatible").string(),
                "m", "t");
  });
  EXPECT_NE(incompatible.find("round"), std::string::npos) << incompatible;
  EXPECT_NE(incompatible.find("different settings"), std::string::npos) << incompatible;
  // A directory that is not a sweep.
  EXPECT_THROW(ReadSweepDir("/nonexistent-sweep"), IoError);
}

// ---- external planners ----

#ifdef DBP_CLI_PATH
TEST(ExternalTest, DbpPlanAsAnExternalCommandGivesTheAttemptsOfTheBuiltInDbp) {
  SweepOptions o = TinySweep();
  const std::string external =
      std::string("external:") + ShellQuote(DBP_CLI_PATH) +
      " plan --depth {depth_npy} --intrinsics {intrinsics} --mask {mask}"
      " --background {background_npy} --config {config} --seed {seed} --top 1 --json {out}";
  o.methods = {"dbp", external};
  const fs::path dir = RunInto(o, "external-dbp");
  std::map<std::string, std::vector<json>> by_method;
  for (json a : ReadLines(dir / "attempts.jsonl")) {
    const std::string method = a["method"];
    for (const char* key : {"method", "render_ms", "plan_ms", "trial_ms", "settle_ms"}) {
      a.erase(key);
    }
    by_method[method == "dbp" ? "dbp" : "external"].push_back(a);
  }
  ASSERT_FALSE(by_method["dbp"].empty());
  EXPECT_EQ(by_method["external"], by_method["dbp"]);
  const json summary = json::parse(ReadText(dir / "summary.json"));
  ASSERT_EQ(summary["cells"].size(), 2u);
  EXPECT_EQ(summary["cells"][0]["outcomes"], summary["cells"][1]["outcomes"]);
  EXPECT_EQ(summary["cells"][0]["stops"], summary["cells"][1]["stops"]);
}
#endif

ExternalPlanInput SmallInput() {
  ExternalPlanInput in;
  in.depth_m = cv::Mat(6, 8, CV_32FC1, cv::Scalar(0.8f));
  in.depth_m.at<float>(2, 3) = 0.6123f;
  in.depth_m.at<float>(0, 0) = 0.0f;
  in.intrinsics = test::TestIntrinsics(8, 6);
  in.mask = cv::Mat(6, 8, CV_8UC1, cv::Scalar(255));
  in.seed = 12345;
  return in;
}

ExternalOptions QuickOptions(double timeout_s = 5.0) { return test_sweep::QuickOptions(timeout_s); }

TEST(ExternalTest, WritesTheDocumentedInputsAndReadsTheAnswer) {
  const fs::path dir = test::TempDir("experiment_test/external-inputs");
  // A consistent answer for SmallInput's camera: position_m is center_px back-projected.
  const Intrinsics k = SmallInput().intrinsics;
  const double z = 0.61, u = 4.0, v = 3.0;
  const json doc = {{"status", "ok"},
                    {"grasps",
                     {{{"center_px", {u, v}},
                       {"angle_deg", 0.0},
                       {"width_px", 30.0},
                       {"width_m", 0.04},
                       {"reach_depth_m", z},
                       {"position_m", {(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z}},
                       {"rotation", {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}}}}};
  const std::string answer = (dir / "answer.json").string();
  WriteFileBytes(answer, doc.dump());
  const std::string command = "cp {depth} {intrinsics} {mask} " + ShellQuote(dir.string()) +
                              " && echo {seed} > " + ShellQuote((dir / "seed.txt").string()) +
                              " && cp " + ShellQuote(answer) + " {out}";
  const ExternalPlanResult r = RunExternalPlanner(command, SmallInput(), QuickOptions());
  ASSERT_EQ(r.failure, PlannerFailure::kNone) << r.reason;
  ASSERT_EQ(r.plan.grasps.size(), 1u);
  EXPECT_EQ(r.plan.grasps[0].center_px.x, u);
  EXPECT_EQ(r.plan.grasps[0].cluster_id, -1);  // not given
  EXPECT_GT(r.wall_ms, 0.0);
  // {depth}: 16-bit PNG in millimetres.
  const cv::Mat depth = cv::imread((dir / "depth.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(depth.type(), CV_16UC1);
  EXPECT_EQ(depth.at<uint16_t>(2, 3), 612);
  EXPECT_EQ(depth.at<uint16_t>(1, 1), 800);
  EXPECT_EQ(depth.at<uint16_t>(0, 0), 0);
  EXPECT_EQ(LoadIntrinsics((dir / "intrinsics.json").string()).width, 8);
  EXPECT_EQ(cv::imread((dir / "mask.png").string(), cv::IMREAD_UNCHANGED).type(), CV_8UC1);
  EXPECT_EQ(ReadText(dir / "seed.txt"), "12345\n");
  // The answer file itself was not among the copied inputs.
  EXPECT_FALSE(fs::exists(dir / "plan.json"));
}

TEST(ExternalTest, NoGraspAnswerWithExitStatusThree) {
  const std::string no_grasp =
      (test::FixturesDir() / "fuzz" / "plan_json" / "no-grasp.json").string();
  const ExternalPlanResult r = RunExternalPlanner(
      "cp " + ShellQuote(no_grasp) + " {out}; exit 3 # {depth}", SmallInput(), QuickOptions());
  EXPECT_EQ(r.failure, PlannerFailure::kNone) << r.reason;
  EXPECT_EQ(r.plan.status, PlanStatus::kNoGrasp);
}

TEST(ExternalTest, FailuresBecomeReasons) {
  struct Case {
    std::string command;
    PlannerFailure failure;
    std::string reason_part;
  };
  for (const Case& c : {
           Case{"echo oops >&2; exit 7 # {depth} {out}", PlannerFailure::kExit, "status 7"},
           Case{"echo oops >&2; exit 7 # {depth} {out}", PlannerFailure::kExit, "oops"},
           Case{"kill -9 $$ # {depth} {out}", PlannerFailure::kExit, "signal 9"},
           Case{"echo 'not json' > {out} # {depth}", PlannerFailure::kBadOutput, "not JSON"},
           Case{"echo '{\"status\": \"ok\"}' > {out} # {depth}", PlannerFailure::kBadOutput,
                "grasps"},
           Case{"true # {depth} {out}", PlannerFailure::kBadOutput, "no {out}"},
       }) {
    const ExternalPlanResult r = RunExternalPlanner(c.command, SmallInput(), QuickOptions());
    EXPECT_EQ(r.failure, c.failure) << c.command << ": " << r.reason;
    EXPECT_NE(r.reason.find(c.reason_part), std::string::npos) << c.command << ": " << r.reason;
  }
  EXPECT_THROW(RunExternalPlanner("plan {depth}", SmallInput(), QuickOptions()),
               std::invalid_argument);
}

TEST(ExternalTest, ATimeOutKillsTheWholeProcessGroup) {
  const fs::path dir = test::TempDir("experiment_test/external-timeout");
  const fs::path marker = dir / "still-running";
  // A background child would touch the marker after 1 s; the command itself sleeps 30 s.
  const std::string command =
      "(sleep 1; touch " + ShellQuote(marker.string()) + ") & sleep 30 # {depth} {out}";
  const auto t0 = std::chrono::steady_clock::now();
  const ExternalPlanResult r = RunExternalPlanner(command, SmallInput(), QuickOptions(0.3));
  const double waited_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.failure, PlannerFailure::kTimeout);
  EXPECT_NE(r.reason.find("0.3 s"), std::string::npos) << r.reason;
  EXPECT_LT(waited_s, 5.0);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  EXPECT_FALSE(fs::exists(marker)) << "the background child survived the time-out";
}

TEST(ExternalTest, AFailedCallIsThatAttemptsFailureInASweep) {
  SweepOptions o = TinySweep();
  o.seeds = {1, 1};
  o.max_consecutive_failures = 2;
  o.external.timeout_s = 0.3;
  o.methods = {"external:exit 7 # {depth} {out}", "external:sleep 20 # {depth} {out}",
               "external:echo garbage > {out} # {depth}"};
  const fs::path dir = RunInto(o, "external-failures");
  std::map<std::string, std::set<std::string>> outcomes;
  for (const json& a : ReadLines(dir / "attempts.jsonl")) {
    outcomes[a["method"]].insert(a["outcome"].get<std::string>());
    EXPECT_TRUE(a["grasp"].is_null());
    EXPECT_FALSE(a["reason"].get<std::string>().empty());
  }
  // Unnamed external planners are numbered in the order given.
  EXPECT_EQ(outcomes["external-1"], std::set<std::string>{"planner_error"});
  EXPECT_EQ(outcomes["external-2"], std::set<std::string>{"planner_timeout"});
  EXPECT_EQ(outcomes["external-3"], std::set<std::string>{"planner_bad_output"});
  // The summary counts the time-outs apart from the other planner failures.
  const json summary = json::parse(ReadText(dir / "summary.json"));
  for (const json& cell : summary["cells"]) {
    const std::string method = cell["method"];
    const json& counts = cell["outcomes"];
    EXPECT_EQ(counts.contains("planner_timeout"), method == "external-2") << method;
    EXPECT_EQ(counts.contains("planner_error"), method == "external-1") << method;
  }
  const std::string md = ReadText(dir / "summary.md");
  EXPECT_NE(md.find("| planner_timeout |"), std::string::npos) << md;
  EXPECT_NE(md.find("Planner time-outs: table-20 / external-2 / -: 2 of 2 attempts"),
            std::string::npos)
      << md;
  for (const json& r : ReadLines(dir / "rounds.jsonl")) {
    EXPECT_EQ(r["attempts"], 2);  // two failures in a row end the round
    EXPECT_EQ(r["stop"], "consecutive_failures");
    EXPECT_EQ(r["left"], r["placed"]);
  }
}

TEST(ExternalTest, PlaceholdersAndQuoting) {
  EXPECT_EQ(SubstitutePlaceholders("a {depth} {x} {out}{out} {", {{"depth", "D"}, {"out", "O"}}),
            "a D {x} OO {");
  EXPECT_EQ(ShellQuote("it's"), "'it'\\''s'");
  EXPECT_NE(ThrownMessage([] { ValidateExternalCommand("  ", "--method"); }).find("--method"),
            std::string::npos);
  ExternalOptions bad;
  bad.timeout_s = 0;
  EXPECT_NE(ThrownMessage([&] { bad.Validate(); }).find("external.timeout_s"), std::string::npos);
}

}  // namespace
}  // namespace dbp::sim
