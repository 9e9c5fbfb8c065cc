// The clutter-removal round on small scenes built here (a bin with a few catalogue objects):
// bookkeeping invariants, stop conditions, determinism, and an end-to-end pick of a lone box.
#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>

#include <sys/wait.h>

#include <gtest/gtest.h>

#include "dbp/sim/round.h"
#include "fixture.h"

namespace dbp::sim {
namespace {

const GripperModel& Model() {
  static const GripperModel m = LoadGripperUrdf(DefaultGripperUrdfPath());
  return m;
}

Scene SmallBin(const std::vector<std::string>& types) {
  Scene s;
  s.name = "small-bin";
  for (const std::string& t : types) s.objects.push_back(FindCatalogueType(t));
  return s;
}

// Planner set-up of the tests: the paper's parameters plus a 2 cm grip-depth floor (flat box lids
// otherwise give a reach at the lid itself).
RoundOptions TestOptions(Method method) {
  RoundOptions o;
  o.planner.method = method;
  o.planner.reach.min_grip_depth_m = 0.02;
  o.max_attempts = 8;
  return o;
}

// The invariants every round must keep.
void ExpectConsistent(const RoundResult& r, int objects_at_start) {
  EXPECT_EQ(r.objects_at_start, objects_at_start);
  int successes = 0;
  int removed = 0;
  std::set<int> gone;
  for (size_t i = 0; i < r.attempts.size(); ++i) {
    const Attempt& a = r.attempts[i];
    EXPECT_EQ(a.index, static_cast<int>(i));
    EXPECT_EQ(a.objects_before, objects_at_start - removed) << "attempt " << i;
    EXPECT_FALSE(a.trial.reason.empty());
    const bool success = a.trial.outcome == TrialOutcome::kSuccess;
    successes += success;
    EXPECT_EQ(success, !a.trial.held_ids.empty()) << "attempt " << i;
    for (int id : a.trial.held_ids) {
      EXPECT_NE(std::find(a.removed_ids.begin(), a.removed_ids.end(), id), a.removed_ids.end());
    }
    for (int id : a.removed_ids) {
      EXPECT_TRUE(gone.insert(id).second) << "object " << id << " removed twice";
    }
    removed += static_cast<int>(a.removed_ids.size());
  }
  EXPECT_EQ(r.successes, successes);
  EXPECT_EQ(r.objects_left, objects_at_start - removed);
  EXPECT_LE(static_cast<int>(r.attempts.size()), 8);
  EXPECT_FALSE(r.message.empty());
}

TEST(RoundTest, LoneBoxIsPickedAndTheBinEmptied) {
  World world(SmallBin({"pudding_box"}));
  // Standing off centre: 35 (x) x 110 (y) x 89 (z) mm.
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(0.02, -0.03, 0.0445);
  world.PlaceObject(1, X);
  world.Settle();
  // PCA closes across the box's narrow side; this checks the round, not the planner's choice.
  const RoundResult r = RunRound(world, Model(), TestOptions(Method::kPca), 7);
  ExpectConsistent(r, 1);
  ASSERT_EQ(r.attempts.size(), 1u) << Summary(r);
  EXPECT_EQ(r.attempts[0].trial.outcome, TrialOutcome::kSuccess) << Summary(r);
  EXPECT_EQ(r.attempts[0].target_id, 1);
  EXPECT_EQ(r.stop, RoundStop::kEmpty);
  EXPECT_EQ(r.objects_left, 0);
  EXPECT_FALSE(world.IsPresent(1));
  // The grasp was planned over the box: within 2 cm of its centre.
  EXPECT_LT((r.attempts[0].world_grasp.p_WG.head<2>() - Eigen::Vector2d(0.02, -0.03)).norm(), 0.02);
}

TEST(RoundTest, EmptyBinStopsAtOnce) {
  World world(SmallBin({}));
  const RoundResult r = RunRound(world, Model(), TestOptions(Method::kDbp), 1);
  EXPECT_EQ(r.stop, RoundStop::kEmpty);
  EXPECT_TRUE(r.attempts.empty());
  EXPECT_EQ(r.SuccessRate(), 0.0);
}

class RoundMethodTest : public ::testing::TestWithParam<Method> {};

// A few objects dropped into the bin; the round keeps its books whatever the method.
TEST_P(RoundMethodTest, KeepsItsBooksAndIsDeterministic) {
  const std::vector<std::string> types = {"tomato_soup_can", "pudding_box", "gelatin_box",
                                          "apple", "foam_brick"};
  auto run = [&] {
    World world(SmallBin(types));
    world.Populate(11);
    const int present = static_cast<int>(world.PresentIds().size());
    RoundResult r = RunRound(world, Model(), TestOptions(GetParam()), 5);
    ExpectConsistent(r, present);
    return r;
  };
  const RoundResult a = run();
  const RoundResult b = run();
  ASSERT_EQ(a.attempts.size(), b.attempts.size()) << Summary(a) << Summary(b);
  for (size_t i = 0; i < a.attempts.size(); ++i) {
    EXPECT_EQ(a.attempts[i].trial.outcome, b.attempts[i].trial.outcome);
    EXPECT_EQ(a.attempts[i].trial.reason, b.attempts[i].trial.reason);
    EXPECT_EQ(a.attempts[i].removed_ids, b.attempts[i].removed_ids);
    EXPECT_EQ(a.attempts[i].world_grasp.p_WG, b.attempts[i].world_grasp.p_WG);
  }
  EXPECT_EQ(a.stop, b.stop);
  EXPECT_EQ(a.successes, b.successes);
  // PCA closes across the narrow side of these small objects: it must clear some of them.
  if (GetParam() == Method::kPca) {
    EXPECT_GT(a.successes, 0) << Summary(a);
  }
}

INSTANTIATE_TEST_SUITE_P(Round, RoundMethodTest,
                         ::testing::Values(Method::kDbp, Method::kPca, Method::kRandom),
                         [](const ::testing::TestParamInfo<Method>& info) {
                           return std::string(ToString(info.param));
                         });

TEST(RoundTest, MaxAttemptsStopsTheRound) {
  World world(SmallBin({"pudding_box", "gelatin_box", "foam_brick"}));
  world.Populate(3);
  RoundOptions o = TestOptions(Method::kDbp);
  o.max_attempts = 1;
  const RoundResult r = RunRound(world, Model(), o, 1);
  ASSERT_EQ(r.attempts.size(), 1u) << Summary(r);
  if (r.objects_left > 0) {
    EXPECT_EQ(r.stop, RoundStop::kMaxAttempts);
  }
}

// Fingers too weak to lift anything (0.05 N) fail every grasp: the round ends after 3 failures.
TEST(RoundTest, ConsecutiveFailuresStopTheRound) {
  World world(SmallBin({"pudding_box", "gelatin_box"}));
  world.Populate(4);
  RoundOptions o = TestOptions(Method::kPca);
  o.trial.grip_force_n = 0.05;
  const RoundResult r = RunRound(world, Model(), o, 2);
  EXPECT_EQ(r.stop, RoundStop::kConsecutiveFailures) << Summary(r);
  EXPECT_EQ(r.attempts.size(), 3u);
  EXPECT_EQ(r.successes, 0);
  EXPECT_EQ(r.objects_left, r.objects_at_start);
}

// A 50 mm grasp centred on pixel `center`, its tips at 0.84 m: the bin's floor.
PlanResult FloorGrasp(const PlanInput& in, const cv::Point2d& center) {
  PlanResult r;
  Grasp g;
  g.center_px = center;
  g.width_m = 0.05;
  g.reach_depth_m = 0.84;
  g.p_CG = BackProject(in.intrinsics, g.center_px, g.reach_depth_m);
  r.grasps.push_back(g);
  r.status = PlanStatus::kOk;
  return r;
}

// Failure memory: a planner that always grasps the empty floor beside the lone box fails every
// time; with the memory on, each plan is handed every failed grasp point so far.
TEST(RoundTest, FailureMemoryHandsTheFailedGraspPointsToTheNextPlans) {
  for (bool memory : {false, true}) {
    World world(SmallBin({"pudding_box"}));
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = Eigen::Vector3d(0.1, 0.1, 0.0445);
    world.PlaceObject(1, X);
    world.Settle();
    std::vector<std::vector<AvoidPlace>> seen;
    RoundOptions o = TestOptions(Method::kDbp);
    o.failure_memory = memory;
    o.avoid_radius_m = 0.03;
    o.plan_function = [&](const PlanInput& in, const PlannerOptions&) {
      seen.push_back(in.avoid);
      return FloorGrasp(in, cv::Point2d(in.intrinsics.cx - 40.0 * seen.size(), in.intrinsics.cy));
    };
    const RoundResult r = RunRound(world, Model(), o, 3);
    ASSERT_EQ(r.attempts.size(), 3u) << Summary(r);
    ASSERT_EQ(seen.size(), 3u);
    for (std::size_t k = 0; k < seen.size(); ++k) {
      EXPECT_NE(r.attempts[k].trial.outcome, TrialOutcome::kSuccess);
      ASSERT_EQ(seen[k].size(), memory ? k : 0u) << "attempt " << k;
      for (std::size_t j = 0; j < seen[k].size(); ++j) {
        EXPECT_EQ(seen[k][j].p_C, r.attempts[j].grasp.p_CG);
        EXPECT_EQ(seen[k][j].radius_m, 0.03);
      }
    }
  }
}

// The memory of a failure on the floor outlives a success 10 cm or more away (the default,
// ForgetRule::kOnChange), and is forgotten at it with kOnSuccess: the third plan of the round
// (floor, a pick with PCA, floor again) is handed the first plan's place, or nothing.
TEST(RoundTest, FailureMemoryOutlivesASuccessElsewhereUnlessToldOtherwise) {
  for (ForgetRule rule : {ForgetRule::kOnChange, ForgetRule::kOnSuccess}) {
    World world(SmallBin({"pudding_box", "pudding_box"}));
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = Eigen::Vector3d(0.1, 0.1, 0.0445);
    world.PlaceObject(1, X);
    X.translation() = Eigen::Vector3d(-0.1, 0.1, 0.0445);
    world.PlaceObject(2, X);
    world.Settle();
    std::vector<std::vector<AvoidPlace>> seen;
    RoundOptions o = TestOptions(Method::kPca);
    o.failure_memory = true;
    o.forget.rule = rule;
    o.plan_function = [&](const PlanInput& in, const PlannerOptions& options) {
      seen.push_back(in.avoid);
      if (seen.size() == 2) return Plan(in, options);  // a pick
      // The floor 10 cm from the bin's centre, along the image's rows: 10 cm or more from both
      // boxes, whichever way the image lies in the world.
      return FloorGrasp(
          in, cv::Point2d(in.intrinsics.cx, in.intrinsics.cy + in.intrinsics.fy * 0.1 / 0.84));
    };
    o.max_attempts = 3;
    const RoundResult r = RunRound(world, Model(), o, 3);
    ASSERT_EQ(r.attempts.size(), 3u) << Summary(r);
    EXPECT_NE(r.attempts[0].trial.outcome, TrialOutcome::kSuccess) << Summary(r);
    ASSERT_EQ(r.attempts[1].trial.outcome, TrialOutcome::kSuccess) << Summary(r);
    ASSERT_EQ(seen.size(), 3u);
    ASSERT_EQ(seen[1].size(), 1u) << ToString(rule);
    EXPECT_EQ(seen[1][0].p_C, r.attempts[0].grasp.p_CG);
    if (rule == ForgetRule::kOnChange) {
      ASSERT_EQ(seen[2].size(), 1u);
      EXPECT_EQ(seen[2][0].p_C, r.attempts[0].grasp.p_CG);
    } else {
      EXPECT_TRUE(seen[2].empty());
    }
  }
}

TEST(RoundTest, JsonHasTheDocumentedKeys) {
  World world(SmallBin({"pudding_box"}));
  world.Populate(9);
  const RoundResult r = RunRound(world, Model(), TestOptions(Method::kPca), 3);
  const nlohmann::json j = ToJson(r);
  for (const char* key : {"method", "seed", "stop", "message", "objects_at_start", "objects_left",
                          "successes", "attempt_count", "success_rate", "attempts"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["method"], "pca");
  EXPECT_EQ(j["attempt_count"], r.attempts.size());
  ASSERT_FALSE(j["attempts"].empty());
  const nlohmann::json& a = j["attempts"][0];
  for (const char* key : {"index", "objects_before", "target_id", "removed_ids", "grasp",
                          "world_grasp", "trial", "timing_ms", "settle_steps"}) {
    EXPECT_TRUE(a.contains(key)) << key;
  }
  EXPECT_EQ(a["trial"]["outcome"], ToString(r.attempts[0].trial.outcome));
  EXPECT_EQ(a["world_grasp"]["p_WG"].size(), 3u);
}

TEST(RoundTest, BadOptionsNameTheField) {
  World world(SmallBin({}));
  RoundOptions o;
  o.max_attempts = 0;
  try {
    RunRound(world, Model(), o, 0);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("round.max_attempts"), std::string::npos) << e.what();
  }
  o = RoundOptions();
  o.max_consecutive_failures = 0;
  EXPECT_THROW(o.Validate(), std::invalid_argument);
  o = RoundOptions();
  o.planner.dbscan.eps_px = -1;
  EXPECT_THROW(o.Validate(), std::invalid_argument);
  EXPECT_NO_THROW(RoundOptions().Validate());
}

TEST(RoundTest, SceneGripperDefaultsToTheBundledUrdf) {
  Scene s;
  EXPECT_NEAR(SceneGripper(s).MaxOpening(), 0.085, 1e-12);
  s.gripper_urdf = "/nonexistent.urdf";
  EXPECT_THROW(SceneGripper(s), std::invalid_argument);
}

#ifdef DBP_SIM_CLI_PATH
// Runs dbp-sim with `args`; returns the exit code, stdout+stderr in *output.
int RunCli(const std::string& args, const std::filesystem::path& dir, std::string* output) {
  const std::filesystem::path log = dir / "cli.log";
  const std::string cmd = std::string(DBP_SIM_CLI_PATH) + " " + args + " > " + log.string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  std::ifstream in(log);
  std::ostringstream s;
  s << in.rdbuf();
  *output = s.str();
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(TrialCommandTest, RunsARoundFromAScenarioFileAndWritesJson) {
  const std::filesystem::path dir = test::TempDir("trial_command");
  {
    std::ofstream yaml(dir / "tiny.yaml");
    yaml << "name: tiny\n"
            "objects:\n"
            "  - {type: pudding_box}\n"
            "  - {type: gelatin_box}\n"
            "planner:\n"
            "  reach: {min_grip_depth_m: 0.02}\n";
  }
  std::string out;
  const std::string json = (dir / "round.json").string();
  ASSERT_EQ(RunCli("trial --scenario " + (dir / "tiny.yaml").string() +
                       " --seed 3 --method pca --max-attempts 2 --json " + json,
                   dir, &out),
            0)
      << out;
  EXPECT_NE(out.find("pca: "), std::string::npos) << out;
  std::ifstream in(json);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["scenario"], "tiny");
  EXPECT_EQ(j["method"], "pca");
  EXPECT_EQ(j["seed"], 3);
  EXPECT_GE(j["attempt_count"].get<int>(), 1);
  EXPECT_LE(j["attempt_count"].get<int>(), 2);
  EXPECT_EQ(j["populate"]["dropped"], 2);
  // Each attempt's outcome is printed.
  for (const auto& a : j["attempts"]) {
    const std::string line = "#" + std::to_string(a["index"].get<int>()) + " " +
                             a["trial"]["outcome"].get<std::string>();
    EXPECT_NE(out.find(line), std::string::npos) << line << "\n" << out;
  }
}

TEST(TrialCommandTest, BadInputIsExitCode2NamingIt) {
  const std::filesystem::path dir = test::TempDir("trial_command_bad");
  std::string out;
  EXPECT_EQ(RunCli("trial --scenario no-such-scenario --seed 1", dir, &out), 2);
  EXPECT_NE(out.find("no-such-scenario"), std::string::npos) << out;
  EXPECT_EQ(RunCli("trial --scenario bin-45 --noise fog", dir, &out), 2);
  EXPECT_NE(out.find("fog"), std::string::npos) << out;
  EXPECT_NE(RunCli("trial --scenario bin-45 --method best", dir, &out), 0);
  EXPECT_NE(out.find("best"), std::string::npos) << out;
}
#endif

}  // namespace
}  // namespace dbp::sim
