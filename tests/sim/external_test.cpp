// External planners (sim/src/external.cpp) and what a sweep makes of them (experiment.cpp,
// sweep_files.cpp): the answer's schema (docs/plan-answer.schema.json) against the reader, the
// consistency checks, a fake planner (tests/sim/fake_planner.py) writing each kind of malformed
// answer, the output cap, the working directory, cell names, frame names that cannot break a
// sweep, frames that cannot be written, and merging named external cells.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "dbp/io.h"
#include "dbp/json.h"
#include "dbp/sim/experiment.h"
#include "dbp/sim/external.h"
#include "dbp/sim/plots.h"
#include "fixture.h"
#include "sweep_fixture.h"

namespace dbp::sim {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

using test_sweep::ReadLines;
using test_sweep::ReadText;
using test_sweep::ThrownMessage;

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

std::string Joined(const std::vector<std::string>& lines) {
  std::string out;
  for (const std::string& l : lines) out += l + "\n";
  return out;
}

// The sim's camera size; the principal point of the test intrinsics is the image centre.
const Intrinsics kCamera = test::TestIntrinsics(640, 480);

// A grasp built here from first principles: R_CG a rotation about the optical axis by
// `angle_deg` (its first column the closing axis), p_CG the pinhole back-projection of the centre.
json GraspJson(double u, double v, double angle_deg, double z) {
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(angle_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  json rows = json::array();
  for (int i = 0; i < 3; ++i) rows.push_back({R(i, 0), R(i, 1), R(i, 2)});
  return {{"center_px", {u, v}},
          {"angle_deg", angle_deg},
          {"width_px", 40.0},
          {"width_m", 0.05},
          {"reach_depth_m", z},
          {"position_m", {(u - kCamera.cx) * z / kCamera.fx, (v - kCamera.cy) * z / kCamera.fy, z}},
          {"rotation", rows}};
}

json Answer(const json& grasp) { return {{"status", "ok"}, {"grasps", json::array({grasp})}}; }

std::vector<std::string> Problems(const json& document) {
  std::vector<std::string> problems;
  CheckPlannerAnswer(document, kCamera, &problems);
  return problems;
}

json Schema() {
  return json::parse(ReadText(test::SourceDir() / "docs" / "plan-answer.schema.json"));
}

// ---- the schema ----

TEST(AnswerSchemaTest, TheSchemasExamplesAreValidAnswers) {
  const json schema = Schema();
  ASSERT_TRUE(schema.contains("examples"));
  for (const json& example : schema["examples"]) {
    EXPECT_EQ(Problems(example), std::vector<std::string>{}) << example.dump();
  }
}

TEST(AnswerSchemaTest, EveryRequiredFieldIsRequiredAndEveryOtherOneOptional) {
  const json schema = Schema();
  const json& grasp_schema = schema["$defs"]["grasp"];
  const std::set<std::string> required = grasp_schema["required"].get<std::set<std::string>>();
  std::set<std::string> properties;
  for (const auto& item : grasp_schema["properties"].items()) properties.insert(item.key());
  // A complete answer: every property the schema lists, consistent.
  json grasp = GraspJson(330.0, 250.0, 30.0, 0.6);
  grasp["score"] = 0.5;
  grasp["cluster_id"] = 2;
  grasp["angle_index"] = 3;
  grasp["terms"] = json::object();
  for (const auto& item : grasp.items()) {
    EXPECT_TRUE(properties.count(item.key())) << item.key() << " is not in the schema";
  }
  ASSERT_EQ(Problems(Answer(grasp)), std::vector<std::string>{});
  for (const std::string& field : properties) {
    json g = grasp;
    g.erase(field);
    const std::vector<std::string> problems = Problems(Answer(g));
    if (required.count(field)) {
      ASSERT_EQ(problems.size(), 1u) << field << ":\n" << Joined(problems);
      EXPECT_EQ(problems[0].rfind("grasps[0]." + field + ": missing (expected ", 0), 0u)
          << problems[0];
    } else {
      EXPECT_EQ(problems, std::vector<std::string>{}) << field << " should be optional";
    }
  }
  for (const std::string& field : schema["required"].get<std::vector<std::string>>()) {
    json doc = Answer(grasp);
    doc.erase(field);
    const std::vector<std::string> problems = Problems(doc);
    ASSERT_EQ(problems.size(), 1u) << field;
    EXPECT_EQ(problems[0].rfind(field + ": missing (expected ", 0), 0u) << problems[0];
  }
}

TEST(AnswerSchemaTest, DefaultsOfTheOptionalFields) {
  std::vector<std::string> problems;
  const PlanResult r = CheckPlannerAnswer(Answer(GraspJson(320, 240, 0, 0.6)), kCamera, &problems);
  ASSERT_TRUE(problems.empty()) << Joined(problems);
  ASSERT_EQ(r.grasps.size(), 1u);
  EXPECT_EQ(r.grasps[0].cluster_id, -1);
  EXPECT_EQ(r.grasps[0].angle_index, -1);
  EXPECT_TRUE(std::isinf(r.grasps[0].score));
  EXPECT_EQ(r.message, "");
}

TEST(AnswerSchemaTest, EveryProblemIsListedAtOnce) {
  json g = GraspJson(320, 240, 0, 0.6);
  g["center_px"] = "middle";
  g.erase("width_m");
  g["rotation"] = {{1, 0, 0}, {0, 1, 0}};
  json doc = Answer(g);
  doc["status"] = "maybe";
  const std::vector<std::string> problems = Problems(doc);
  const std::string all = Joined(problems);
  EXPECT_EQ(problems.size(), 4u) << all;
  EXPECT_TRUE(Contains(all, "status: expected \"ok\" or \"no_grasp\", got \"maybe\"")) << all;
  EXPECT_TRUE(Contains(all, "grasps[0].center_px: expected an array of 2 numbers")) << all;
  EXPECT_TRUE(Contains(all, "grasps[0].width_m: missing (expected a number of metres)")) << all;
  EXPECT_TRUE(Contains(all, "grasps[0].rotation: expected 3 rows of 3 numbers")) << all;
}

// ---- consistency ----

TEST(AnswerConsistencyTest, AConsistentGraspPassesAtAnyAngle) {
  for (double angle = -170.0; angle < 360.0; angle += 12.5) {
    EXPECT_EQ(Problems(Answer(GraspJson(400, 100, angle, 0.7))), std::vector<std::string>{})
        << angle;
  }
  // The closing axis is a line: the rotation of angle + 180 fits angle as well.
  json g = GraspJson(400, 100, 200.0, 0.7);
  g["angle_deg"] = 20.0;
  EXPECT_EQ(Problems(Answer(g)), std::vector<std::string>{});
}

TEST(AnswerConsistencyTest, ATransposedRotationIsCaught) {
  json g = GraspJson(300, 200, 157.5, 0.6);
  json t = g["rotation"];
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) t[i][k] = g["rotation"][k][i];
  }
  g["rotation"] = t;
  const std::vector<std::string> problems = Problems(Answer(g));
  ASSERT_EQ(problems.size(), 1u) << Joined(problems);
  EXPECT_EQ(problems[0].rfind("grasps[0].angle_deg: 157.5 ", 0), 0u) << problems[0];
  EXPECT_TRUE(Contains(problems[0], "22.50 degrees")) << problems[0];  // the mirrored line
  EXPECT_TRUE(Contains(problems[0], "45.00 degrees apart")) << problems[0];
  EXPECT_TRUE(Contains(problems[0], "transposed")) << problems[0];
}

TEST(AnswerConsistencyTest, AnAngleOffByMoreThanTheToleranceIsCaught) {
  json g = GraspJson(300, 200, 40.0, 0.6);
  g["angle_deg"] = 40.0 + 0.5 * kAnswerAngleToleranceDeg;
  EXPECT_EQ(Problems(Answer(g)), std::vector<std::string>{});
  g["angle_deg"] = 40.0 + 2.0 * kAnswerAngleToleranceDeg;
  const std::vector<std::string> problems = Problems(Answer(g));
  ASSERT_EQ(problems.size(), 1u) << Joined(problems);
  EXPECT_TRUE(Contains(problems[0], "2.00 degrees apart")) << problems[0];
}

TEST(AnswerConsistencyTest, PositionAgainstCentreAndReachDepth) {
  json g = GraspJson(500, 100, 10.0, 0.55);
  g["position_m"][1] = g["position_m"][1].get<double>() + 0.005;  // 5 mm across
  std::vector<std::string> problems = Problems(Answer(g));
  ASSERT_EQ(problems.size(), 1u) << Joined(problems);
  EXPECT_EQ(problems[0].rfind("grasps[0].position_m: ", 0), 0u) << problems[0];
  EXPECT_TRUE(Contains(problems[0], "5.0 mm across the optical axis")) << problems[0];
  EXPECT_TRUE(Contains(problems[0], "tolerance 2 mm")) << problems[0];

  g = GraspJson(500, 100, 10.0, 0.55);
  g["position_m"][2] = 0.553;  // 3 mm deeper than reach_depth_m (the centre moves with it)
  problems = Problems(Answer(g));
  ASSERT_FALSE(problems.empty());
  EXPECT_TRUE(Contains(Joined(problems), "z = 0.553 m but reach_depth_m = 0.55 m: 3.0 mm apart"))
      << Joined(problems);

  g = GraspJson(500, 100, 10.0, 0.55);
  g["reach_depth_m"] = -0.55;
  EXPECT_TRUE(Contains(Joined(Problems(Answer(g))), "grasps[0].reach_depth_m: expected > 0 m"));
}

TEST(AnswerConsistencyTest, AFloodOfInconsistentGraspsIsListedOnlyInPart) {
  json g = GraspJson(320, 240, 30.0, 0.6);
  g["angle_deg"] = 80.0;
  json doc = {{"status", "ok"}, {"grasps", json::array()}};
  for (int i = 0; i < 500; ++i) doc["grasps"].push_back(g);
  const std::vector<std::string> problems = Problems(doc);
  EXPECT_EQ(problems.size(), kMaxPlanJsonProblems + 1);
  EXPECT_EQ(problems.back(), "(further problems not listed)");
}

TEST(AnswerConsistencyTest, AClosingAxisAlongTheOpticalAxisIsNamed) {
  json g = GraspJson(320, 240, 0.0, 0.6);
  g["rotation"] = {{0, 0, 1}, {0, 1, 0}, {-1, 0, 0}};  // x_G = +z_C
  const std::string all = Joined(Problems(Answer(g)));
  EXPECT_TRUE(Contains(all, "grasps[0].rotation: the closing axis x_G")) << all;
}

// ---- the fake planner ----

std::string FakePlanner(const std::string& mode) {
  return "python3 " + ShellQuote((test::SourceDir() / "tests" / "sim" / "fake_planner.py").string()) +
         " " + mode + " {intrinsics} {out} # {depth}";
}

ExternalPlanInput CameraInput() {
  ExternalPlanInput in;
  in.depth_m = cv::Mat(480, 640, CV_32FC1, cv::Scalar(0.8f));
  in.intrinsics = kCamera;
  return in;
}

ExternalOptions Options(double timeout_s = 30.0) { return test_sweep::QuickOptions(timeout_s); }

TEST(FakePlannerTest, EachMalformedAnswerIsABadOutputNamingTheField) {
  struct Case {
    std::string mode;
    PlannerFailure failure;
    std::vector<std::string> parts;
  };
  for (const Case& c : {
           Case{"good", PlannerFailure::kNone, {}},
           Case{"no-grasp", PlannerFailure::kNone, {}},
           Case{"transposed", PlannerFailure::kBadOutput,
                {"not consistent", "grasps[0].angle_deg: 157.5", "transposed"}},
           Case{"off-position", PlannerFailure::kBadOutput,
                {"grasps[0].position_m", "10.0 mm across"}},
           Case{"off-depth", PlannerFailure::kBadOutput, {"grasps[0].position_m: z = 0.605"}},
           Case{"missing-center", PlannerFailure::kBadOutput,
                {"grasps[0].center_px: missing (expected [u, v] in pixels)"}},
           Case{"many-problems", PlannerFailure::kBadOutput,
                {"grasps[0].center_px", "grasps[0].width_m", "grasps[0].rotation"}},
           Case{"not-json", PlannerFailure::kBadOutput, {"{out} is not JSON"}},
       }) {
    const ExternalPlanResult r = RunExternalPlanner(FakePlanner(c.mode), CameraInput(), Options());
    EXPECT_EQ(ToString(r.failure), std::string(ToString(c.failure))) << c.mode << ": " << r.reason;
    for (const std::string& p : c.parts) {
      EXPECT_TRUE(Contains(r.reason, p)) << c.mode << ": '" << p << "' not in " << r.reason;
    }
    if (c.mode == "many-problems") {
      EXPECT_EQ(r.problems.size(), 3u) << Joined(r.problems);
    }
  }
}

TEST(FakePlannerTest, APlannerThatWritesTooMuchIsStopped) {
  ExternalOptions o = Options(20.0);
  o.max_output_bytes = 64 * 1024;
  // stdout without end: killed as soon as the file passes the cap, long before the time-out.
  ExternalPlanResult r = RunExternalPlanner(FakePlanner("flood"), CameraInput(), o);
  EXPECT_EQ(r.failure, PlannerFailure::kBadOutput) << r.reason;
  EXPECT_TRUE(Contains(r.reason, "more than 65536 bytes to stdout")) << r.reason;
  EXPECT_LT(r.wall_ms, 15000.0);
  // An oversized answer.
  r = RunExternalPlanner(FakePlanner("big-out"), CameraInput(), o);
  EXPECT_EQ(r.failure, PlannerFailure::kBadOutput) << r.reason;
  EXPECT_TRUE(Contains(r.reason, "{out}")) << r.reason;
  EXPECT_TRUE(Contains(r.reason, "65536")) << r.reason;
  o.max_output_bytes = 10;
  EXPECT_TRUE(Contains(ThrownMessage([&] { o.Validate(); }), "external.max_output_bytes"));
}

TEST(FakePlannerTest, TheDefaultTimeOutFitsASlowPlanner) {
  // A planner of about 20 s per call with a 95th percentile of 31 s must not time out by default.
  EXPECT_GE(ExternalOptions().timeout_s, 2.0 * 31.0);
  EXPECT_NO_THROW(ExternalOptions().Validate());
}

TEST(ExternalWorkingDirectoryTest, RelativePathsInTheCommandAreRelativeToTheCallersDirectory) {
  const fs::path here = fs::current_path();
  const fs::path dir = test::TempDir("external_test/cwd");
  const fs::path marker = dir / "marker.txt";
  ExternalOptions o = Options();
  o.keep_files = true;
  o.work_dir = dir.string();
  // `pwd` beside the answer, then a relative path that exists only in the caller's directory.
  const std::string rel = fs::relative(marker, here).string();
  WriteFileBytes(marker.string(), "x");
  const std::string command = "pwd > {out}.pwd; test -f " + ShellQuote(rel) +
                              " && echo '{\"status\": \"no_grasp\", \"grasps\": []}' > {out}"
                              " # {depth}";
  const ExternalPlanResult r = RunExternalPlanner(command, CameraInput(), o);
  ASSERT_EQ(r.failure, PlannerFailure::kNone) << r.reason;
  std::string pwd;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_directory() && fs::exists(e.path() / "plan.json.pwd")) {
      pwd = ReadText(e.path() / "plan.json.pwd");
    }
  }
  EXPECT_EQ(pwd, here.string() + "\n");
}

// ---- names ----

TEST(MethodNamesTest, NamedAndNumberedExternalCells) {
  const std::vector<MethodSpec> specs = ResolveMethodSpecs(
      {"dbp", "external:plan {depth} {out}", "external:classic=plan2 {depth} {out}",
       "external:OMP_NUM_THREADS=1 plan3 {depth} {out}"});
  ASSERT_EQ(specs.size(), 4u);
  EXPECT_EQ(specs[0].name, "dbp");
  EXPECT_EQ(specs[1].name, "external-1");
  EXPECT_EQ(specs[1].command, "plan {depth} {out}");
  EXPECT_EQ(specs[2].name, "classic");
  EXPECT_EQ(specs[2].command, "plan2 {depth} {out}");
  EXPECT_EQ(specs[2].text, "external:classic=plan2 {depth} {out}");
  // An environment assignment is part of the command, not a name.
  EXPECT_EQ(specs[3].name, "external-2");
  EXPECT_EQ(specs[3].command, "OMP_NUM_THREADS=1 plan3 {depth} {out}");
}

TEST(MethodNamesTest, BadNamesAreRefusedWithTheReason) {
  auto message = [](std::vector<std::string> methods) {
    return ThrownMessage([&] { ResolveMethodSpecs(methods, "--method"); });
  };
  EXPECT_TRUE(Contains(message({"external:dbp=p {depth} {out}"}), "the name 'dbp' is taken"));
  EXPECT_TRUE(Contains(message({"external:oracle=p {depth} {out}"}), "taken"));
  EXPECT_TRUE(Contains(message({"external:external-7=p {depth} {out}"}), "taken"));
  EXPECT_TRUE(Contains(message({"external:a=p {depth} {out}", "external:a=q {depth} {out}"}),
                       "two planners are named 'a'"));
  EXPECT_TRUE(Contains(message({"external:" + std::string(40, 'n') + "=p {depth} {out}"}),
                       "at most 32"));
  EXPECT_TRUE(Contains(message({"pca", "pca"}), "given twice"));
  EXPECT_TRUE(Contains(message({"external:a=p {depth}"}), "{out}"));
}

TEST(MethodNamesTest, ExternalCellsHaveVariantDashUnlessTheyReadTheConfig) {
  SweepOptions o;
  o.methods = {"dbp", "external:plain=p {depth} {out}", "external:configured=p {depth} {config} {out}"};
  o.gmm_modes = {"points2d", "weighted1d"};
  std::map<std::string, std::set<std::string>> variants;
  for (const SweepPlan::Cell& c : PrepareSweep(o).cells) variants[c.method.name].insert(c.variant);
  EXPECT_EQ(variants["plain"], std::set<std::string>{"-"});
  EXPECT_EQ(variants["configured"], (std::set<std::string>{"points2d", "weighted1d"}));
  EXPECT_EQ(variants["dbp"], (std::set<std::string>{"points2d", "weighted1d"}));
}

// ---- frame names and frames that cannot be written ----

TEST(FrameNamesTest, BoundedSafeAndDistinct) {
  const std::string long_a = "python3 " + std::string(600, 'a') + " --depth {depth} --out {out}";
  const std::string long_b = long_a + " --x";
  const std::string a = FrameFileName("table-20", long_a, "points2d", 18446744073709551615ull,
                                      2147483647, std::string(300, 'o'));
  const std::string b = FrameFileName("table-20", long_b, "points2d", 1, 0, "success");
  EXPECT_LT(a.size(), 255u) << a;
  EXPECT_LT(b.size(), 255u) << b;
  EXPECT_EQ(a.find('/'), std::string::npos);
  EXPECT_EQ(a.find(' '), std::string::npos);
  EXPECT_NE(FileNamePart(long_a, 48), FileNamePart(long_b, 48));
  EXPECT_EQ(FileNamePart(long_a, 48).size(), 48u);
  EXPECT_EQ(FileNamePart("a/b c", 48), "a_b_c");
  EXPECT_EQ(FileNamePart("..", 48), "_.");
  EXPECT_EQ(FileNamePart("", 48), "_");
  EXPECT_EQ(FrameFileName("table-20", "random", "-", 2, 1, "success"),
            "table-20_random_-_s2_a1_success.png");
}

SweepOptions OneSeed(std::vector<std::string> methods) {
  SweepOptions o;
  o.scenario = "table-20";
  o.methods = std::move(methods);
  o.seeds = {1, 1};
  o.max_attempts = 2;
  return o;
}

TEST(FramesTest, AFrameThatCannotBeWrittenIsCountedAndTheSweepGoesOn) {
  const fs::path frames = test::TempDir("external_test/frames-blocked");
  SweepOptions o = OneSeed({"random"});
  o.frames_dir = frames.string();
  // A directory where attempt 0's picture would go, whatever its outcome.
  for (const char* outcome : {"success", "collision_on_descent", "empty_grasp", "slipped",
                              "out_of_reach", "initial_collision"}) {
    fs::create_directories(frames / FrameFileName("table-20", "random", "-", 1, 0, outcome));
  }
  const SweepPlan plan = PrepareSweep(o);
  SweepResult result;
  ASSERT_NO_THROW(result = RunSweep(plan));
  ASSERT_FALSE(result.attempts.empty());
  EXPECT_EQ(result.frames_failed, 1);
  EXPECT_EQ(result.frames_written + result.frames_failed,
            static_cast<int64_t>(result.attempts.size()));
  ASSERT_EQ(result.frame_errors.size(), 1u);
  EXPECT_TRUE(Contains(result.frame_errors[0], "_s1_a0_")) << result.frame_errors[0];
  const json run = RunInfo(plan, result, "test", "test");
  EXPECT_EQ(run["frames"]["failed"], 1);
}

TEST(FramesTest, ALongExternalCommandStillGivesFrames) {
  const fs::path frames = test::TempDir("external_test/frames-long");
  SweepOptions o = OneSeed({"external:" + FakePlanner("good") + " # " + std::string(300, 'p')});
  o.frames_dir = frames.string();
  const SweepResult result = RunSweep(PrepareSweep(o));
  ASSERT_FALSE(result.attempts.empty());
  EXPECT_EQ(result.frames_failed, 0);
  EXPECT_EQ(result.attempts[0].method, "external-1");
  int files = 0;
  for (const auto& e : fs::directory_iterator(frames)) {
    EXPECT_LT(e.path().filename().string().size(), 255u);
    EXPECT_EQ(e.path().filename().string().rfind("table-20_external-1_-_s1_a", 0), 0u)
        << e.path();
    ++files;
  }
  EXPECT_EQ(files, static_cast<int>(result.attempts.size()));
}

TEST(SweepOutputsTest, APlotThatCannotBeWrittenDoesNotLoseTheRecords) {
  const fs::path dir = test::TempDir("external_test/plot-blocked");
  fs::create_directories(dir / "gsr-table-20.png");  // in the way of the plot
  const SweepPlan plan = PrepareSweep(OneSeed({"pca"}));
  const SweepResult result = RunSweep(plan);
  const std::vector<std::string> problems =
      WriteSweepOutputs(dir.string(), result.attempts, result.rounds, RunInfo(plan, result, "t", "t"));
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_TRUE(Contains(problems[0], "gsr-table-20.png")) << problems[0];
  EXPECT_EQ(ReadLines(dir / "attempts.jsonl").size(), result.attempts.size());
  EXPECT_TRUE(fs::is_regular_file(dir / "run.json"));
}

// ---- progress and merge ----

TEST(SlowCallsTest, CallsCloseToTheTimeOutAreCounted) {
  SweepOptions o = OneSeed({"external:" + FakePlanner("sleep-0.4")});
  o.max_attempts = 1;
  o.external.timeout_s = 0.6;  // 0.4 s is more than half of it
  SweepProgress last;
  RunSweep(PrepareSweep(o), [&](const SweepProgress& p) { last = p; });
  EXPECT_EQ(last.external_calls, 1);
  EXPECT_EQ(last.external_slow_calls, 1);
  EXPECT_GT(last.external_longest_ms, 0.5 * 600.0);
  o.external.timeout_s = 30.0;
  RunSweep(PrepareSweep(o), [&](const SweepProgress& p) { last = p; });
  EXPECT_EQ(last.external_slow_calls, 0);
}

fs::path RunInto(const SweepOptions& options, const std::string& name) {
  return test_sweep::RunInto(options, "external_test/" + name);
}

TEST(MergeNamesTest, NamedExternalCellsMergeAndANameCannotChangeItsCommand) {
  const std::string no_grasp = "echo '{\"status\": \"no_grasp\", \"grasps\": []}' > {out} # {depth}";
  SweepOptions o = OneSeed({"pca", "external:quiet=" + no_grasp});
  o.seeds = {1, 2};
  o.shard = {0, 2};
  const fs::path a = RunInto(o, "merge-a");
  o.shard = {1, 2};
  const fs::path b = RunInto(o, "merge-b");
  const json run = json::parse(ReadText(a / "run.json"));
  EXPECT_EQ(run["external"]["commands"]["quiet"], no_grasp);
  const fs::path merged = test::TempDir("external_test/merged");
  const SweepResult m = MergeSweeps({a.string(), b.string()}, merged.string(), "m", "test");
  std::set<std::string> methods;
  for (const RoundRecord& r : m.rounds) methods.insert(r.method);
  EXPECT_EQ(methods, (std::set<std::string>{"pca", "quiet"}));
  EXPECT_EQ(json::parse(ReadText(merged / "run.json"))["settings"][0]["external_commands"]["quiet"],
            no_grasp);
  // The same name for another command in the other part.
  o.methods = {"pca", "external:quiet=true; " + no_grasp};
  const fs::path c = RunInto(o, "merge-c");
  const std::string message = ThrownMessage(
      [&] { MergeSweeps({a.string(), c.string()}, (merged / "x").string(), "m", "test"); });
  EXPECT_TRUE(Contains(message, "the external planner 'quiet'")) << message;
}

}  // namespace
}  // namespace dbp::sim
