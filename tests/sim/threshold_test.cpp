// Grasp success as a gate: each planner, on each scenario, must reach a grasp success rate (GSR)
// and a declutter rate (DR) on a small fixed set of seeds. The thresholds come from the full
// sweep of docs/results.md, and a planner that always grasps at the image centre must fail them.
//
// Derivation (rerun with the command in docs/results.md, seeds 1-40, failure memory on, and update
// the table below with the lower ends of its 95 % Wilson intervals):
//   GSR threshold = the lower end L of the full sweep's 95 % interval minus two standard deviations
//                   of a proportion L measured over 40 attempts, 2 * sqrt(L (1 - L) / 40), rounded
//                   down to a whole per cent, and at least 1 % (so that no success at all fails);
//   DR threshold  = the full sweep's DR minus two standard errors of a mean over the case's
//                   seeds, 2 * S / sqrt(seeds), with S the standard deviation of the 40 rounds' DRs
//                   in the full sweep, and minus half a step of the measured DR (a continuity
//                   correction: over the seeds it moves in steps of one object, 1 / (seeds *
//                   objects per round)), rounded down to 0.1 %, and at least 0.1 % (so that no
//                   object removed at all fails). Without the correction a scenario whose rounds
//                   nearly all clear the same share (the table's, S about 0.03) would fail on a
//                   single object fewer.
// Every case runs as many seeds as give about 40 attempts at the full sweep's attempts per round,
// then more, one at a time, until it has 40 attempts (at most 16 seeds).
// The seeds are not among the full sweep's 1-40, so the gate checks the planners on scenes the
// thresholds were not measured on.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <string>
#include <vector>

#include "dbp/sim/experiment.h"
#include "dbp/sim/scenario.h"

namespace dbp::sim {
namespace {

// Seeds of every case: 101 onwards, not in the full sweep (1-40); as many per case as give about
// 40 attempts at the full sweep's attempts per round (at least 2, at most 12).
constexpr uint64_t kFirstSeed = 101;

struct Case {
  std::string scenario;
  std::string method;
  double full_gsr_low;  ///< lower end of the full sweep's 95 % GSR interval (docs/results.md)
  double full_dr;       ///< the full sweep's DR
  double full_dr_sd;    ///< standard deviation of the full sweep's per-round DRs
  double full_attempts_per_round;  ///< the full sweep's attempts / rounds
  std::string noise = "none";      ///< the sensor (SweepOptions::noise)
  double MinGsr() const {
    const double margin = 2.0 * std::sqrt(full_gsr_low * (1.0 - full_gsr_low) / 40.0);
    return std::max(0.01, std::floor(100.0 * (full_gsr_low - margin)) / 100.0);
  }
  double MinDr() const {
    const double seeds = static_cast<double>(Seeds());
    const double margin = 2.0 * full_dr_sd / std::sqrt(seeds) + 0.5 / (seeds * ObjectsPerRound());
    return std::max(0.001, std::floor(1000.0 * (full_dr - margin)) / 1000.0);
  }
  int ObjectsPerRound() const {
    int n = 0;
    for (const auto& entry : LoadScenario(scenario).objects) n += entry.count;
    return std::max(n, 1);
  }
  uint64_t Seeds() const {
    return static_cast<uint64_t>(std::clamp(std::ceil(40.0 / full_attempts_per_round), 2.0, 12.0));
  }
};

void PrintTo(const Case& c, std::ostream* os) {
  *os << c.scenario << "/" << c.method << (c.noise == "none" ? "" : ", noise " + c.noise);
}

std::string Name(const ::testing::TestParamInfo<Case>& info) {
  std::string s = info.param.scenario + "_" + info.param.method;
  if (info.param.noise != "none") s += "_d435";
  std::string out;
  for (char c : s) {
    if (c == '-') {
      out += '_';
    } else if (c == '+') {
      out += "_plus";
    } else {
      out += c;
    }
  }
  return out;
}

constexpr const char* kD435 = "gaussian+dropout+quantise";

// The full sweep's numbers, from docs/results.md: seeds 1-40, failure memory on, noise-free unless
// a case names the sensor (DBP: the points2d variant, the default). The oracle's floor guards the
// world: a change of the world that makes good grasps fail more often drops it below and fails
// here.
const std::vector<Case>& Cases() {
  static const std::vector<Case> cases = {
      // scenario, method, full sweep: GSR 95 % interval's lower end, DR, its per-round SD,
      // attempts per round
      {"table-20", "dbp", 0.851, 0.714, 0.188, 16.2},      // 571 / 650 = 87.8 % (85.1-90.1 %)
      {"table-20", "dbp+", 0.979, 0.905, 0.015, 18.3},     // 724 / 732 = 98.9 % (97.9-99.4 %)
      {"table-20", "pca", 0.935, 0.929, 0.177, 19.5},      // 743 / 780 = 95.3 % (93.5-96.5 %)
      {"table-20", "random", 0.690, 0.287, 0.171, 7.8},    // 230 / 310 = 74.2 % (69.0-78.7 %)
      {"table-20", "oracle", 0.956, 0.998, 0.011, 20.6},   // 798 / 823 = 97.0 % (95.6-97.9 %)
      {"bin-45", "dbp", 0.365, 0.064, 0.062, 6.8},         // 114 / 270 = 42.2 % (36.5-48.2 %)
      {"bin-45", "dbp+", 0.841, 0.394, 0.160, 20.2},       // 701 / 809 = 86.7 % (84.1-88.8 %)
      {"bin-45", "pca", 0.405, 0.069, 0.061, 6.6},         // 123 / 265 = 46.4 % (40.5-52.4 %)
      {"bin-45", "random", 0.238, 0.029, 0.034, 4.2},      // 51 / 169 = 30.2 % (23.8-37.5 %)
      {"bin-45", "oracle", 0.910, 0.570, 0.154, 27.6},     // 1022 / 1103 = 92.7 % (91.0-94.1 %)
      {"cosmetics", "dbp", 0.276, 0.037, 0.042, 6.7},      // 88 / 267 = 33.0 % (27.6-38.8 %)
      {"cosmetics", "dbp+", 0.767, 0.172, 0.063, 12.8},    // 412 / 513 = 80.3 % (76.7-83.5 %)
      {"cosmetics", "pca", 0.361, 0.063, 0.051, 9.1},      // 149 / 363 = 41.0 % (36.1-46.2 %)
      {"cosmetics", "random", 0.329, 0.045, 0.041, 7.0},   // 108 / 281 = 38.4 % (32.9-44.2 %)
      {"cosmetics", "oracle", 0.861, 0.359, 0.086, 24.4},  // 860 / 974 = 88.3 % (86.1-90.2 %)
      // DBP+ with the D435-like sensor ("With a noisy sensor"): guards its reading of pixels
      // without a reading, on which its pile rounds used to end after 4-5 attempts.
      {"table-20", "dbp+", 0.965, 0.902, 0.023, 18.4, kD435},   // 722 / 738 = 97.8 % (96.5-98.7 %)
      {"bin-45", "dbp+", 0.777, 0.326, 0.146, 18.1, kD435},     // 584 / 723 = 80.8 % (77.7-83.5 %)
      {"cosmetics", "dbp+", 0.778, 0.162, 0.055, 11.9, kD435},  // 389 / 477 = 81.6 % (77.8-84.8 %)
  };
  return cases;
}

// The planner that ignores the image: a grasp at the image centre, closing along u, as wide as
// the stroke, the finger tips 2 cm below the reading there.
PlanResult ImageCentre(const PlanInput& input, const PlannerOptions& options) {
  PlanResult r;
  const int u = input.depth_m.cols / 2, v = input.depth_m.rows / 2;
  const float d = input.depth_m.at<float>(v, u);
  if (!(d > 0.0f) || !std::isfinite(d)) {
    r.message = "no reading at the image centre";
    return r;
  }
  Grasp g;
  g.center_px = cv::Point2d(u, v);
  g.angle_deg = 0.0;
  g.width_m = options.modifier.max_opening_m;
  g.width_px = input.intrinsics.fx * g.width_m / d;
  g.reach_depth_m = d + 0.02;
  g.p_CG = BackProject(input.intrinsics, g.center_px, g.reach_depth_m);
  g.R_CG = Eigen::Matrix3d::Identity();
  r.status = PlanStatus::kOk;
  r.grasps.push_back(g);
  return r;
}

struct Rates {
  double gsr = 0.0;
  double dr = 0.0;
  int64_t attempts = 0;
  uint64_t seeds = 0;
};

// Runs `seeds` seeds from kFirstSeed on, then one more at a time until the case has at least
// kMinAttempts attempts (at most kMaxSeeds seeds): the margin assumes about 40 attempts, and a
// few short rounds would otherwise leave a case with half of them.
constexpr int64_t kMinAttempts = 40;
constexpr uint64_t kMaxSeeds = 16;

Rates Measure(const std::string& scenario, const std::string& method, bool image_centre,
              uint64_t seeds, const std::string& noise = "none") {
  std::vector<AttemptRecord> attempts;
  std::vector<RoundRecord> rounds;
  uint64_t next = kFirstSeed;
  const auto run = [&](uint64_t count) {
    SweepOptions o;
    o.scenario = scenario;
    o.methods = {method};
    o.failure_memory = true;
    o.noise = noise;
    o.seeds = {next, next + count - 1};
    next += count;
    SweepPlan plan = PrepareSweep(o);
    if (image_centre) {
      for (SweepPlan::Cell& cell : plan.cells) cell.round.plan_function = ImageCentre;
    }
    SweepResult result = RunSweep(plan);
    attempts.insert(attempts.end(), result.attempts.begin(), result.attempts.end());
    rounds.insert(rounds.end(), result.rounds.begin(), result.rounds.end());
  };
  run(seeds);
  // The image-centre planner runs on the same seeds as DBP's case and no more: it is meant to
  // fail, not to be measured precisely.
  while (!image_centre && static_cast<int64_t>(attempts.size()) < kMinAttempts &&
         next - kFirstSeed < kMaxSeeds) {
    run(1);
  }
  const SweepSummary summary = Summarize(attempts, rounds);
  EXPECT_EQ(summary.cells.size(), 1u);
  if (summary.cells.empty()) return {};
  const CellSummary& c = summary.cells.front();
  return {c.gsr, c.dr, c.attempts, next - kFirstSeed};
}

class SuccessThreshold : public ::testing::TestWithParam<Case> {};

TEST_P(SuccessThreshold, MeetsTheGsrAndDrOfTheFullSweep) {
  const Case& c = GetParam();
  ASSERT_GT(c.full_gsr_low, 0.0) << "no full-sweep numbers for " << c.scenario << "/" << c.method;
  const Rates r = Measure(c.scenario, c.method, false, c.Seeds(), c.noise);
  ASSERT_GT(r.attempts, 0);
  PrintTo(c, &std::cout);
  std::cout << ": GSR " << r.gsr << " (threshold " << c.MinGsr() << "), DR " << r.dr
            << " (threshold " << c.MinDr() << ") over " << r.attempts << " attempts, " << r.seeds
            << " seeds\n";
  EXPECT_GE(r.gsr, c.MinGsr()) << r.attempts << " attempts";
  EXPECT_GE(r.dr, c.MinDr()) << r.attempts << " attempts";
}

INSTANTIATE_TEST_SUITE_P(Sweep, SuccessThreshold, ::testing::ValuesIn(Cases()), Name);

// The thresholds must be able to fail: the image-centre planner, run in DBP's place, fails DBP's
// GSR or DR threshold on every scenario.
class ImageCentrePlanner : public ::testing::TestWithParam<std::string> {};

TEST_P(ImageCentrePlanner, FailsTheThresholds) {
  const std::string& scenario = GetParam();
  double min_gsr = 0.0, min_dr = 0.0;
  uint64_t seeds = 0;
  for (const Case& c : Cases()) {
    if (c.scenario != scenario || c.method != "dbp") continue;
    min_gsr = c.MinGsr();
    min_dr = c.MinDr();
    seeds = c.Seeds();
  }
  ASSERT_GT(min_gsr, 0.0);
  const Rates r = Measure(scenario, "dbp", true, seeds);
  ASSERT_GT(r.attempts, 0);
  EXPECT_TRUE(r.gsr < min_gsr || r.dr < min_dr)
      << "GSR " << r.gsr << " (DBP's threshold " << min_gsr << "), DR " << r.dr
      << " (DBP's threshold " << min_dr << ") over " << r.attempts << " attempts";
  // Its numbers, for the record (docs/results.md).
  std::cout << scenario << " image centre: GSR " << r.gsr << ", DR " << r.dr << " over "
            << r.attempts << " attempts\n";
}

INSTANTIATE_TEST_SUITE_P(Sweep, ImageCentrePlanner,
                         ::testing::Values("table-20", "bin-45", "cosmetics"),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           std::string s = info.param;
                           for (char& ch : s) {
                             if (ch == '-') ch = '_';
                           }
                           return s;
                         });

}  // namespace
}  // namespace dbp::sim
