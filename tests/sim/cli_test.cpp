// Tests of the dbp-sim binary (sim/tools): render, trial, run and merge end to end, and bad input
// giving exit code 2 with a message that names the option or file.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "dbp/ann.h"
#include "dbp/io.h"
#include "fixture.h"

namespace dbp {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

struct Outcome {
  int code = -1;
  std::string out;
  std::string err;
};

class SimCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = test::TempDir(std::string("sim_cli_test/") + info->name());
  }

  // Runs dbp-sim with the arguments (each quoted), in `cwd` if given; captures stdout, stderr and
  // the exit code.
  Outcome Sim(const std::vector<std::string>& args, const std::string& cwd = "") const {
    std::string command = (cwd.empty() ? "" : "cd " + Quote(cwd) + " && ") + Quote(DBP_SIM_CLI_PATH);
    for (const std::string& a : args) command += " " + Quote(a);
    const fs::path out = dir_ / "stdout.txt", err = dir_ / "stderr.txt";
    command += " > " + Quote(out.string()) + " 2> " + Quote(err.string()) + " < /dev/null";
    const int status = std::system(command.c_str());
    Outcome o;
    o.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    o.out = ReadText(out);
    o.err = ReadText(err);
    return o;
  }

  // Expects exit code 2 and every `parts` in stderr.
  void ExpectBadInput(const std::vector<std::string>& args,
                      const std::vector<std::string>& parts) const {
    const Outcome o = Sim(args);
    std::string joined;
    for (const std::string& a : args) joined += a + " ";
    EXPECT_EQ(o.code, 2) << joined << "\n" << o.err;
    for (const std::string& p : parts) {
      EXPECT_NE(o.err.find(p), std::string::npos) << joined << ": '" << p << "' not in\n" << o.err;
    }
  }

  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

  fs::path dir_;
};

TEST_F(SimCliTest, RenderWritesTheFramesFiles) {
  const Outcome o = Sim({"render", "--scenario", "table-20", "--seed", "3", "--depth",
                         Path("depth.png"), "--labels", Path("labels.png"), "--mask",
                         Path("mask.png"), "--intrinsics", Path("k.json")});
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.out.find("table-20"), std::string::npos) << o.out;
  const cv::Mat depth = cv::imread(Path("depth.png"), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(depth.type(), CV_16UC1);
  EXPECT_EQ(depth.cols, 640);
  EXPECT_EQ(cv::imread(Path("mask.png"), cv::IMREAD_UNCHANGED).type(), CV_8UC1);
  EXPECT_EQ(LoadIntrinsics(Path("k.json")).width, 640);
}

TEST_F(SimCliTest, TrialWritesTheRound) {
  const Outcome o = Sim({"trial", "--scenario", "table-20", "--seed", "1", "--method", "pca",
                         "--max-attempts", "2", "--json", Path("round.json")});
  ASSERT_EQ(o.code, 0) << o.err;
  const json j = json::parse(ReadText(Path("round.json")));
  EXPECT_EQ(j["scenario"], "table-20");
  EXPECT_EQ(j["method"], "pca");
  EXPECT_LE(j["attempts"].size(), 2u);
}

TEST_F(SimCliTest, RunWritesEveryOutputAndPrintsTheTable) {
  const Outcome o = Sim({"run", "--scenario", "table-20", "--method", "pca", "--method", "random",
                         "--seeds", "4-5", "--max-attempts", "2", "--jobs", "2", "--progress",
                         "lines", "--out", Path("sweep")});
  ASSERT_EQ(o.code, 0) << o.err;
  for (const char* f : {"attempts.jsonl", "rounds.jsonl", "summary.json", "summary.md", "run.json",
                        "gsr-table-20.png", "failures-table-20.png"}) {
    EXPECT_TRUE(fs::is_regular_file(dir_ / "sweep" / f)) << f;
  }
  EXPECT_NE(o.out.find("| table-20 | pca | - | 2 |"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("| table-20 | random | - | 2 |"), std::string::npos) << o.out;
  EXPECT_NE(o.err.find("4/4 rounds"), std::string::npos) << o.err;  // the last progress line
  const json run = json::parse(ReadText(dir_ / "sweep" / "run.json"));
  EXPECT_NE(run["command"].get<std::string>().find("--seeds 4-5"), std::string::npos);
  EXPECT_EQ(run["jobs"], 2);
  EXPECT_EQ(run["version"].get<std::string>().empty(), false);
}

TEST_F(SimCliTest, RunFramesSavesOnePicturePerAttempt) {
  const Outcome o = Sim({"run", "--scenario", "table-20", "--method", "random", "--seeds", "2",
                         "--max-attempts", "3", "--progress", "none", "--frames", Path("frames"),
                         "--out", Path("framed")});
  ASSERT_EQ(o.code, 0) << o.err;
  std::ifstream attempts(Path("framed/attempts.jsonl"));
  int n = 0;
  for (std::string line; std::getline(attempts, line);) {
    const json a = json::parse(line);
    const std::string name = "table-20_random_-_s2_a" + std::to_string(a["attempt"].get<int>()) +
                             "_" + a["outcome"].get<std::string>() + ".png";
    const cv::Mat image = cv::imread(Path("frames/" + name), cv::IMREAD_COLOR);
    EXPECT_EQ(image.cols, 640) << name;
    EXPECT_EQ(image.rows, 480) << name;
    ++n;
  }
  EXPECT_EQ(n, 3);
  int files = 0;
  for (const auto& e : fs::directory_iterator(Path("frames"))) files += e.is_regular_file();
  EXPECT_EQ(files, n);
}

TEST_F(SimCliTest, RunRecordsTheDescentPolicy) {
  const Outcome o = Sim({"run", "--scenario", "table-20", "--method", "pca", "--seeds", "3",
                         "--max-attempts", "2", "--descent", "stop", "--push-force-limit", "35",
                         "--progress", "none", "--out", Path("stop")});
  ASSERT_EQ(o.code, 0) << o.err;
  const json run = json::parse(ReadText(Path("stop/run.json")));
  EXPECT_EQ(run["trial"]["descent"], "stop");
  EXPECT_EQ(run["trial"]["push_force_limit_n"], 35.0);
}

TEST_F(SimCliTest, MergeCombinesShards) {
  for (const char* shard : {"0/2", "1/2"}) {
    const Outcome o = Sim({"run", "--scenario", "table-20", "--method", "random", "--seeds", "1-3",
                           "--max-attempts", "2", "--shard", shard, "--progress", "none", "--out",
                           Path(std::string("part") + shard[0])});
    ASSERT_EQ(o.code, 0) << o.err;
  }
  // Seeds 1 and 3 in part 0, seed 2 in part 1.
  EXPECT_EQ(json::parse(ReadText(Path("part0/run.json")))["seed_list"], json::array({1, 3}));
  const Outcome o = Sim({"merge", Path("part0"), Path("part1"), "--out", Path("all")});
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.out.find("| table-20 | random | - | 3 |"), std::string::npos) << o.out;
  std::ifstream rounds(Path("all/rounds.jsonl"));
  int lines = 0;
  for (std::string line; std::getline(rounds, line);) ++lines;
  EXPECT_EQ(lines, 3);

  ExpectBadInput({"merge", Path("part0"), Path("part0"), "--out", Path("twice")}, {"in both"});
  ExpectBadInput({"merge", Path("missing"), "--out", Path("x")}, {Path("missing")});
  ExpectBadInput({"merge", Path("part0")}, {"--out"});
}

TEST_F(SimCliTest, BadRunInputNamesTheField) {
  const std::vector<std::string> base = {"run", "--scenario", "table-20", "--method", "pca"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = base;
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  };
  const std::string out = Path("out");
  ExpectBadInput(with({"--seeds", "5-3", "--out", out}), {"--seeds", "5-3"});
  ExpectBadInput(with({"--seeds", "1-2", "--shard", "3/2", "--out", out}), {"--shard", "3/2"});
  ExpectBadInput(with({"--seeds", "1-2", "--method", "magic", "--out", out}),
                 {"--method", "magic"});
  ExpectBadInput(with({"--seeds", "1-2"}), {"--out"});
  ExpectBadInput(with({"--seeds", "1-2", "--jobs", "0", "--out", out}), {"--jobs"});
  ExpectBadInput(with({"--seeds", "1-2", "--gmm", "points3d", "--out", out}),
                 {"--gmm", "points3d"});
  ExpectBadInput(with({"--seeds", "1-2", "--noise", "fog", "--out", out}), {"--noise", "fog"});
  ExpectBadInput(with({"--seeds", "1-2", "--descent", "jump", "--out", out}),
                 {"--descent", "jump"});
  ExpectBadInput(with({"--seeds", "1-2", "--push-force-limit", "-3", "--out", out}),
                 {"--push-force-limit", "-3"});
  ExpectBadInput(with({"--seeds", "1-2", "--config", Path("none.yaml"), "--out", out}),
                 {Path("none.yaml")});
  ExpectBadInput(with({"--seeds", "1-2", "--method", "external:plan {depth}", "--out", out}),
                 {"{out}"});
  ExpectBadInput({"run", "--scenario", "nowhere", "--method", "pca", "--seeds", "1", "--out", out},
                 {"nowhere"});
  ExpectBadInput({"run", "--method", "pca", "--seeds", "1", "--out", out}, {"--scenario"});
  EXPECT_FALSE(fs::exists(out));  // nothing was written
}

TEST_F(SimCliTest, BadRenderAndTrialInputExitTwo) {
  ExpectBadInput({"render", "--scenario", "table-20", "--seed", "x", "--depth", Path("d.png")},
                 {"--seed"});
  ExpectBadInput({"render", "--scenario", "table-20", "--seed", "1"}, {"at least one output"});
  ExpectBadInput({"trial", "--scenario", "table-20", "--method", "magic"}, {"--method"});
  ExpectBadInput({"fly"}, {"fly"});
}

// ---- external planners ----

std::string FakePlannerPath() {
  return (test::SourceDir() / "tests" / "sim" / "fake_planner.py").string();
}

std::string FakePlanner(const std::string& mode) {
  return "python3 " + Quote(FakePlannerPath()) + " " + mode + " {intrinsics} {out} # {depth}";
}

TEST_F(SimCliTest, RenderWritesExactlyWhatAnExternalPlannerGets) {
  // The planner keeps copies of its first attempt's inputs and answers "no grasp".
  const std::string keep = Path("seen");
  fs::create_directories(keep);
  const std::string command =
      "external:cp {depth_npy} {depth} {background_npy} {background} {intrinsics} {mask} "
      "{config} " + Quote(keep) + " && echo {seed} > " + Quote(keep + "/seed.txt") +
      " && echo '{\"status\": \"no_grasp\", \"grasps\": []}' > {out}";
  Outcome o = Sim({"run", "--scenario", "table-20", "--method", command, "--seeds", "3",
                   "--noise", "gaussian", "--progress", "none", "--out", Path("sweep")});
  ASSERT_EQ(o.code, 0) << o.err;
  o = Sim({"render", "--scenario", "table-20", "--seed", "3", "--noise", "gaussian",
           "--depth-npy", Path("depth.npy"), "--depth", Path("depth.png"), "--background-npy",
           Path("background.npy"), "--background", Path("background.png"), "--intrinsics",
           Path("intrinsics.json"), "--mask", Path("mask.png"), "--planner-config",
           Path("config.yaml")});
  ASSERT_EQ(o.code, 0) << o.err;
  for (const char* f : {"depth.npy", "depth.png", "background.npy", "background.png",
                        "intrinsics.json", "mask.png", "config.yaml"}) {
    const std::string rendered = ReadText(Path(f)), given = ReadText(keep + "/" + f);
    EXPECT_FALSE(rendered.empty()) << f;
    EXPECT_TRUE(rendered == given) << f << " differs from what the planner got";
  }
  std::string seed = ReadText(keep + "/seed.txt");
  seed.pop_back();
  EXPECT_NE(o.out.find("planner seed {seed} = " + seed + "\n"), std::string::npos) << o.out;
}

TEST_F(SimCliTest, NamedExternalCellsInTheSummaryAndRunJson) {
  const std::string command = FakePlanner("no-grasp");
  const Outcome o = Sim({"run", "--scenario", "table-20", "--method", "pca", "--method",
                         "external:fake=" + command, "--method", "external:" + command + " ",
                         "--seeds", "1", "--max-attempts", "1", "--progress", "none", "--out",
                         Path("named")});
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.out.find("| table-20 | fake | - | 1 |"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("| table-20 | external-1 | - | 1 |"), std::string::npos) << o.out;
  EXPECT_NE(o.err.find("fake = external:" + command), std::string::npos) << o.err;
  const json run = json::parse(ReadText(Path("named/run.json")));
  EXPECT_EQ(run["external"]["commands"]["fake"], command);
  EXPECT_EQ(run["external"]["commands"]["external-1"], command + " ");
  // Shards of it merge under the same names.
  for (const char* shard : {"0/2", "1/2"}) {
    const Outcome part = Sim({"run", "--scenario", "table-20", "--method", "external:fake=" + command,
                              "--seeds", "1-2", "--max-attempts", "1", "--shard", shard,
                              "--progress", "none", "--out", Path(std::string("part") + shard[0])});
    ASSERT_EQ(part.code, 0) << part.err;
  }
  const Outcome merged = Sim({"merge", Path("part0"), Path("part1"), "--out", Path("all")});
  ASSERT_EQ(merged.code, 0) << merged.err;
  EXPECT_NE(merged.out.find("| table-20 | fake | - | 2 |"), std::string::npos) << merged.out;
}

TEST_F(SimCliTest, ALongExternalCommandWithFramesDoesNotBreakTheSweep) {
  const std::string command = "external:" + FakePlanner("good") + " " + std::string(400, 'x');
  const Outcome o = Sim({"run", "--scenario", "table-20", "--method", command, "--seeds", "2",
                         "--max-attempts", "2", "--progress", "none", "--frames", Path("frames"),
                         "--out", Path("long")});
  ASSERT_EQ(o.code, 0) << o.err;
  const std::vector<json> attempts = [&] {
    std::vector<json> out;
    std::ifstream in(Path("long/attempts.jsonl"));
    for (std::string line; std::getline(in, line);) out.push_back(json::parse(line));
    return out;
  }();
  ASSERT_FALSE(attempts.empty());
  for (const json& a : attempts) {
    EXPECT_EQ(a["method"], "external-1");
    const std::string name = "table-20_external-1_-_s2_a" +
                             std::to_string(a["attempt"].get<int>()) + "_" +
                             a["outcome"].get<std::string>() + ".png";
    EXPECT_TRUE(fs::is_regular_file(Path("frames/" + name))) << name;
  }
}

TEST_F(SimCliTest, AFrameThatCannotBeWrittenIsReportedAndTheRecordsAreKept) {
  // Directories where the pictures of attempt 0 would go, whatever the outcome.
  for (const char* outcome : {"success", "collision_on_descent", "empty_grasp", "slipped",
                              "out_of_reach", "initial_collision"}) {
    fs::create_directories(Path(std::string("frames/table-20_random_-_s2_a0_") + outcome + ".png"));
  }
  const Outcome o = Sim({"run", "--scenario", "table-20", "--method", "random", "--seeds", "2",
                         "--max-attempts", "2", "--progress", "none", "--frames", Path("frames"),
                         "--out", Path("out")});
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.err.find("1 of 2 frames could not be written"), std::string::npos) << o.err;
  std::ifstream in(Path("out/attempts.jsonl"));
  int lines = 0;
  for (std::string line; std::getline(in, line);) ++lines;
  EXPECT_EQ(lines, 2);
  EXPECT_EQ(json::parse(ReadText(Path("out/run.json")))["frames"]["failed"], 1);
}

TEST_F(SimCliTest, RunWarnsWhenCallsComeCloseToTheTimeOut) {
  const Outcome o = Sim({"run", "--scenario", "table-20", "--method",
                         "external:" + FakePlanner("sleep-0.5"), "--seeds", "1",
                         "--max-attempts", "1", "--external-timeout", "0.8", "--progress",
                         "none", "--out", Path("slow")});
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.err.find("warning: 1 of the first 1 external planner calls took more than 50 % of "
                       "--external-timeout 0.8 s"),
            std::string::npos)
      << o.err;
}

TEST_F(SimCliTest, CheckExternalListsEveryProblemOfTheAnswer) {
  Outcome o = Sim({"check-external", FakePlanner("good"), "--scenario", "table-20", "--seed", "1"});
  EXPECT_EQ(o.code, 0) << o.out << o.err;
  EXPECT_NE(o.out.find("valid answer: 1 grasp"), std::string::npos) << o.out;
  // The whole --method value is accepted too, NAME= and all.
  o = Sim({"check-external", "external:fake=" + FakePlanner("good"), "--scenario", "table-20"});
  EXPECT_EQ(o.code, 0) << o.out << o.err;
  o = Sim({"check-external", FakePlanner("transposed"), "--scenario", "table-20"});
  EXPECT_EQ(o.code, 3) << o.out << o.err;
  EXPECT_NE(o.out.find("planner_bad_output: 1 problem\n"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("transposed"), std::string::npos) << o.out;
  o = Sim({"check-external", FakePlanner("many-problems"), "--scenario", "table-20"});
  EXPECT_EQ(o.code, 3) << o.out << o.err;
  EXPECT_NE(o.out.find("3 problems"), std::string::npos) << o.out;
  for (const char* field : {"grasps[0].center_px", "grasps[0].width_m", "grasps[0].rotation"}) {
    EXPECT_NE(o.out.find(std::string("  - ") + field), std::string::npos) << field << o.out;
  }
  o = Sim({"check-external", FakePlanner("no-grasp"), "--scenario", "table-20"});
  EXPECT_EQ(o.code, 0) << o.out << o.err;
  EXPECT_NE(o.out.find("valid answer: no grasp: nothing here"), std::string::npos) << o.out;
  ExpectBadInput({"check-external", "plan {depth}", "--scenario", "table-20"}, {"COMMAND", "{out}"});
  ExpectBadInput({"check-external", FakePlanner("good"), "--scenario", "nowhere"}, {"nowhere"});
}

TEST_F(SimCliTest, RelativePathsInACommandAreRelativeToTheWorkingDirectory) {
  // The planner script exists only as ./planner.py in the directory dbp-sim is started in.
  const fs::path work = dir_ / "work";
  fs::create_directories(work);
  fs::copy_file(FakePlannerPath(), work / "planner.py");
  const std::string command = "python3 ./planner.py good {intrinsics} {out} # {depth}";
  Outcome o = Sim({"check-external", command, "--scenario", "table-20"}, work.string());
  EXPECT_EQ(o.code, 0) << o.out << o.err;
  o = Sim({"check-external", command, "--scenario", "table-20"}, dir_.string());
  EXPECT_EQ(o.code, 3) << o.out << o.err;  // no ./planner.py there: the planner fails
  EXPECT_NE(o.out.find("planner_error"), std::string::npos) << o.out;
}

TEST_F(SimCliTest, AnnMethodWithABadModelOrWithoutTheBuildIsBadInput) {
  const std::vector<std::string> base = {"run", "--scenario", "table-20", "--seeds", "1",
                                         "--method", "ann", "--out", Path("ann")};
  std::vector<std::string> with_model = base;
  const std::string foreign = Path("foreign.dbpann");
  std::ofstream(foreign) << "not a model";
  with_model.insert(with_model.end(), {"--ann-model", foreign});
  if (!AnnAvailable()) {
    ExpectBadInput(base, {"this build has no ANN"});
    ExpectBadInput({"trial", "--scenario", "table-20", "--seed", "1", "--method", "ann"},
                   {"this build has no ANN"});
    return;
  }
  ExpectBadInput(with_model, {foreign, "not a DBP ANN model"});
  ExpectBadInput({"trial", "--scenario", "table-20", "--seed", "1", "--method", "ann",
                  "--ann-model", Path("missing.dbpann")},
                 {Path("missing.dbpann")});
}

}  // namespace
}  // namespace dbp
