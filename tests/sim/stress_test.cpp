// Seed sweeps that check invariants on every attempt (ctest label `stress`, not in the default
// run): `ctest -L stress`, with
//   DBP_STRESS_SEEDS       how many seeds per scenario and method (default 10),
//   DBP_STRESS_FIRST_SEED  the first of them (default 1000),
//   DBP_STRESS_SCENARIOS   comma-separated scenarios (default table-20,bin-45,cosmetics).
// Per attempt: the planner's grasp is finite, inside the workspace and the container, no wider
// than the stroke, with its reach at or below the top of its cluster; no object is below the
// floor. Per round: every object is accounted for (removed + fell out + left = placed), and a
// second run of the same seed gives the same attempts, bit for bit.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include "dbp/config.h"
#include "dbp/sim/experiment.h"
#include "dbp/sim/round.h"
#include "dbp/sim/scenario.h"

namespace dbp::sim {
namespace {

uint64_t EnvNumber(const char* name, uint64_t fallback) {
  const char* v = std::getenv(name);
  if (v == nullptr || *v == '\0') return fallback;
  char* end = nullptr;
  const unsigned long long n = std::strtoull(v, &end, 10);
  if (*end != '\0') {
    ADD_FAILURE() << name << " must be a non-negative integer, got '" << v << "'";
    return fallback;
  }
  return n;
}

std::vector<std::string> EnvScenarios() {
  const char* v = std::getenv("DBP_STRESS_SCENARIOS");
  std::string text = (v == nullptr || *v == '\0') ? "table-20,bin-45,cosmetics" : v;
  std::vector<std::string> out;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

// One round with the scenario's sweep planner (the planner file over its planner section), with
// every invariant checked per attempt. Returns the round.
RoundResult CheckedRound(const Scenario& scenario, Method method, uint64_t seed) {
  const Scene scene = BuildScene(scenario, seed);
  World world(scene);
  const PopulateReport populate = world.Populate(seed);
  RoundOptions options;
  if (!scenario.planner_yaml.empty()) {
    options.planner = ParsePlannerConfig(scenario.planner_yaml, scenario.name);
  }
  const std::string file = DefaultPlannerConfigPath(scenario);
  if (!file.empty()) options.planner = LoadPlannerConfig(file, options.planner);
  options.planner.method = method;
  const double stroke = options.planner.modifier.max_opening_m;
  const Eigen::AlignedBox3d interior = world.ContainerInterior();
  const std::string where = scenario.name + " " + ToString(method) + " seed " +
                            std::to_string(seed);
  options.on_attempt = [&](const Attempt& a, const Frame& frame, const PlanResult& plan) {
    SCOPED_TRACE(where + " attempt " + std::to_string(a.index));
    const Grasp& g = a.grasp;
    ASSERT_TRUE(g.p_CG.allFinite() && std::isfinite(g.width_m) && std::isfinite(g.angle_deg) &&
                std::isfinite(g.reach_depth_m) && g.R_CG.allFinite());
    EXPECT_GT(g.width_m, 0.0);
    EXPECT_LE(g.width_m, stroke + 1e-12);
    const int u = static_cast<int>(std::lround(g.center_px.x));
    const int v = static_cast<int>(std::lround(g.center_px.y));
    ASSERT_TRUE(u >= 0 && v >= 0 && u < frame.mask.cols && v < frame.mask.rows) << u << "," << v;
    EXPECT_NE(frame.mask.at<uint8_t>(v, u), 0) << "grasp centre outside the workspace";
    const Eigen::Vector2d xy = a.world_grasp.p_WG.head<2>();
    EXPECT_TRUE(xy.x() >= interior.min().x() && xy.x() <= interior.max().x() &&
                xy.y() >= interior.min().y() && xy.y() <= interior.max().y())
        << "grasp centre (" << xy.transpose() << ") outside the container";
    for (const Region& r : plan.diagnostics.regions) {
      if (r.id == g.cluster_id) {
        EXPECT_GE(g.reach_depth_m, r.min_depth_m);
      }
    }
    for (int id : world.PresentIds()) {
      EXPECT_GT(world.ObjectPose(id).translation().z(), -0.005) << "object " << id;
    }
  };
  RoundResult round = RunRound(world, SceneGripper(scene), options, seed);
  // Accounting: successes removed, settles removed, left; together what was placed.
  int removed = 0, fell = 0;
  for (const Attempt& a : round.attempts) {
    const int held = static_cast<int>(a.trial.held_ids.size());
    removed += held;
    fell += static_cast<int>(a.removed_ids.size()) - held;
  }
  EXPECT_EQ(round.objects_at_start,
            static_cast<int>(scene.objects.size() - populate.settle.removed_ids.size()))
      << where;
  EXPECT_EQ(removed + fell + round.objects_left, round.objects_at_start) << where;
  EXPECT_EQ(round.objects_left, static_cast<int>(world.PresentIds().size())) << where;
  return round;
}

bool SameAttempts(const RoundResult& a, const RoundResult& b) {
  if (a.attempts.size() != b.attempts.size() || a.stop != b.stop) return false;
  for (std::size_t i = 0; i < a.attempts.size(); ++i) {
    const Attempt& x = a.attempts[i];
    const Attempt& y = b.attempts[i];
    if (x.grasp.p_CG != y.grasp.p_CG || x.grasp.width_m != y.grasp.width_m ||
        x.grasp.angle_deg != y.grasp.angle_deg || x.trial.outcome != y.trial.outcome ||
        x.trial.held_ids != y.trial.held_ids || x.removed_ids != y.removed_ids ||
        x.trial.stop_z_m != y.trial.stop_z_m) {
      return false;
    }
  }
  return true;
}

class SeedSweep : public ::testing::TestWithParam<Method> {};

TEST_P(SeedSweep, EveryAttemptKeepsTheInvariants) {
  const uint64_t count = EnvNumber("DBP_STRESS_SEEDS", 10);
  const uint64_t first = EnvNumber("DBP_STRESS_FIRST_SEED", 1000);
  for (const std::string& name : EnvScenarios()) {
    const Scenario scenario = LoadScenario(name);
    for (uint64_t seed = first; seed < first + count; ++seed) {
      const RoundResult a = CheckedRound(scenario, GetParam(), seed);
      const RoundResult b = CheckedRound(scenario, GetParam(), seed);
      EXPECT_TRUE(SameAttempts(a, b)) << name << " seed " << seed << " is not deterministic";
      if (HasFatalFailure()) return;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Stress, SeedSweep,
                         ::testing::Values(Method::kDbp, Method::kPca, Method::kRandom),
                         [](const ::testing::TestParamInfo<Method>& info) {
                           return std::string(ToString(info.param));
                         });

}  // namespace
}  // namespace dbp::sim
