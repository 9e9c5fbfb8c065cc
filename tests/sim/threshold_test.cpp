// Grasp success as a gate: each planner, on each scenario, must reach a grasp success rate (GSR)
// and a declutter rate (DR) on a small fixed set of seeds. The thresholds come from the full
// sweep of docs/results.md, and a planner that always grasps at the image centre must fail them.
//
// Derivation (rerun with the command in docs/results.md, seeds 1-40, and update the table below
// with the lower ends of its 95 % Wilson intervals):
//   threshold = lower end of the full sweep's 95 % interval (GSR), or its point value (DR),
//               minus a margin, rounded down to a whole per cent.
// The margin covers the spread of a rate measured on a few seeds (40-70 attempts): two
// standard deviations of a proportion near 0.6 over 40 attempts, 2 * sqrt(0.6 * 0.4 / 40) = 0.15,
// for the GSR, and half the point value for the DR (a round ends after three failures in a row,
// so a DR over three rounds swings more). The seeds are not among the full sweep's 1-40, so the
// gate checks the planners on scenes the thresholds were not measured on.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <string>
#include <vector>

#include "dbp/sim/experiment.h"

namespace dbp::sim {
namespace {

// Seeds of every case: 101 onwards, not in the full sweep (1-40); as many per scenario as give
// about 40 attempts or more for every method (a round of the bin or the cosmetics lasts 5-7
// attempts in the full sweep, one of table-20 13-19).
constexpr uint64_t kFirstSeed = 101;
uint64_t SeedCount(const std::string& scenario, const std::string& method) {
  if (scenario == "table-20") return 3;
  // With failure memory the oracle's pile rounds last 20-22 attempts (full sweep), and its
  // attempts cost about a second: two seeds give the 40 attempts of the margin.
  return method == "oracle" ? 2 : 8;
}

struct Case {
  std::string scenario;
  std::string method;
  double full_gsr_low;  ///< lower end of the full sweep's 95 % GSR interval (docs/results.md)
  double full_dr;       ///< the full sweep's DR
  bool failure_memory = false;  ///< the full sweep's --failure-memory
  double MinGsr() const { return std::floor(100.0 * (full_gsr_low - 0.15)) / 100.0; }
  double MinDr() const { return std::floor(100.0 * (0.5 * full_dr)) / 100.0; }
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.scenario << "/" << c.method; }

std::string Name(const ::testing::TestParamInfo<Case>& info) {
  std::string s = info.param.scenario + "_" + info.param.method;
  for (char& c : s) {
    if (c == '-') c = '_';
  }
  return s;
}

// The full sweep's numbers, from docs/results.md (DBP: the points2d variant, the default).
const std::vector<Case>& Cases() {
  static const std::vector<Case> cases = {
      // scenario, method, full sweep: GSR 95 % interval's lower end, DR
      {"table-20", "dbp", 0.683, 0.682},   // 546 / 763 = 71.6 % (68.3-74.6 %)
      {"table-20", "pca", 0.651, 0.451},   // 361 / 522 = 69.2 % (65.1-73.0 %)
      {"table-20", "random", 0.545, 0.380},  // 304 / 517 = 58.8 % (54.5-63.0 %)
      {"bin-45", "dbp", 0.309, 0.056},     // 101 / 278 = 36.3 % (30.9-42.1 %)
      {"bin-45", "pca", 0.368, 0.072},     // 128 / 303 = 42.2 % (36.8-47.9 %)
      {"bin-45", "random", 0.203, 0.031},  // 56 / 218 = 25.7 % (20.3-31.9 %)
      {"cosmetics", "dbp", 0.276, 0.039},  // 94 / 287 = 32.8 % (27.6-38.4 %)
      {"cosmetics", "pca", 0.261, 0.030},  // 70 / 219 = 32.0 % (26.1-38.4 %)
      {"cosmetics", "random", 0.274, 0.036},  // 86 / 262 = 32.8 % (27.4-38.7 %)
      // The world's ceiling (oracle.h), with failure memory: a change of the world that drops
      // the oracle below its floor fails here.
      {"table-20", "oracle", 0.821, 0.920, true},   // 736 / 869 = 84.7 % (82.1-86.9 %)
      {"bin-45", "oracle", 0.507, 0.238, true},     // 427 / 788 = 54.2 % (50.7-57.6 %)
      {"cosmetics", "oracle", 0.682, 0.266, true},  // 639 / 897 = 71.2 % (68.2-74.1 %)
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
};

Rates Measure(const std::string& scenario, const std::string& method, bool image_centre,
              bool failure_memory = false) {
  SweepOptions o;
  o.scenario = scenario;
  o.methods = {method};
  o.failure_memory = failure_memory;
  o.seeds = {kFirstSeed, kFirstSeed + SeedCount(scenario, method) - 1};
  SweepPlan plan = PrepareSweep(o);
  if (image_centre) {
    for (SweepPlan::Cell& cell : plan.cells) cell.round.plan_function = ImageCentre;
  }
  const SweepResult result = RunSweep(plan);
  const SweepSummary summary = Summarize(result.attempts, result.rounds);
  EXPECT_EQ(summary.cells.size(), 1u);
  if (summary.cells.empty()) return {};
  const CellSummary& c = summary.cells.front();
  return {c.gsr, c.dr, c.attempts};
}

class SuccessThreshold : public ::testing::TestWithParam<Case> {};

TEST_P(SuccessThreshold, MeetsTheGsrAndDrOfTheFullSweep) {
  const Case& c = GetParam();
  ASSERT_GT(c.full_gsr_low, 0.0) << "no full-sweep numbers for " << c.scenario << "/" << c.method;
  const Rates r = Measure(c.scenario, c.method, false, c.failure_memory);
  ASSERT_GT(r.attempts, 0);
  std::cout << c.scenario << "/" << c.method << ": GSR " << r.gsr << " (threshold " << c.MinGsr()
            << "), DR " << r.dr << " (threshold " << c.MinDr() << ") over " << r.attempts
            << " attempts\n";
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
  for (const Case& c : Cases()) {
    if (c.scenario != scenario || c.method != "dbp") continue;
    min_gsr = c.MinGsr();
    min_dr = c.MinDr();
  }
  ASSERT_GT(min_gsr, 0.0);
  const Rates r = Measure(scenario, "dbp", true);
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
