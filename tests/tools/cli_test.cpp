// Tests of tools/dbp_main.cpp: runs the `dbp` binary and checks its exit codes and outputs.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "dbp/ann.h"
#include "dbp/config.h"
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

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = test::TempDir(std::string("cli_test/") + info->name());
    const fs::path example = test::FixturesDir() / "examples" / "arc-bin";
    depth_ = (example / "depth.png").string();
    background_ = (example / "background.png").string();
    intrinsics_ = (example / "intrinsics.txt").string();
  }

  // Runs `dbp` with the arguments (each quoted) and captures stdout, stderr and the exit code.
  Outcome Dbp(const std::vector<std::string>& args) const {
    std::string command = Quote(DBP_CLI_PATH);
    for (const std::string& a : args) command += " " + Quote(a);
    const fs::path out = dir_ / "stdout.txt", err = dir_ / "stderr.txt";
    command += " > " + Quote(out.string()) + " 2> " + Quote(err.string()) + " < /dev/null";
    const int status = std::system(command.c_str());
    Outcome run;
    run.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    run.out = ReadText(out);
    run.err = ReadText(err);
    return run;
  }

  // The example frame with its background and the workspace of the quick-start script.
  std::vector<std::string> Example(std::initializer_list<std::string> more = {}) const {
    std::vector<std::string> args = {"plan",      "--depth",      depth_,          "--depth-scale",
                                     "0.0001",    "--intrinsics", intrinsics_,     "--background",
                                     background_, "--roi",        "150,80,500,470"};
    args.insert(args.end(), more.begin(), more.end());
    return args;
  }

  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

  std::string Write(const std::string& name, const std::string& text) const {
    std::ofstream(dir_ / name, std::ios::binary) << text;
    return Path(name);
  }

  // Expects exit code 2 and every part in stderr.
  void ExpectBadInput(const std::vector<std::string>& args,
                      std::initializer_list<std::string> parts) const {
    std::string shown;
    for (const std::string& a : args) shown += " " + a;
    SCOPED_TRACE("dbp" + shown);
    const Outcome run = Dbp(args);
    EXPECT_EQ(run.code, 2) << run.out << run.err;
    for (const std::string& part : parts) {
      EXPECT_NE(run.err.find(part), std::string::npos) << "stderr lacks \"" << part << "\":\n"
                                                       << run.err;
    }
  }

  fs::path dir_;
  std::string depth_, background_, intrinsics_;
};

// The JSON text without its "timing_ms" object (the only part that changes between runs).
std::string WithoutTiming(const std::string& text) {
  const std::size_t start = text.find("\"timing_ms\"");
  if (start == std::string::npos) return text;
  const std::size_t end = text.find('}', start);
  return text.substr(0, start) + text.substr(end + 1);
}

TEST_F(CliTest, VersionAndHelp) {
  const Outcome version = Dbp({"--version"});
  EXPECT_EQ(version.code, 0);
  EXPECT_EQ(version.out.rfind("dbp ", 0), 0u) << version.out;
  EXPECT_NE(version.out.find_first_of("0123456789"), std::string::npos) << version.out;
  const Outcome help = Dbp({"plan", "--help"});
  EXPECT_EQ(help.code, 0);
  for (const char* flag :
       {"--depth", "--intrinsics", "--depth-scale", "--roi", "--mask", "--background", "--method",
        "--config", "--seed", "--top", "--json", "--overlay", "--debug-dir"}) {
    EXPECT_NE(help.out.find(flag), std::string::npos) << flag;
  }
}

TEST_F(CliTest, UsageErrorsExitWith2) {
  ExpectBadInput({}, {"subcommand"});
  ExpectBadInput({"fly"}, {"fly"});
  ExpectBadInput({"plan", "--intrinsics", intrinsics_}, {"--depth"});
  ExpectBadInput(Example({"--bogus"}), {"--bogus"});
  ExpectBadInput({"config"}, {"--print-defaults"});
}

TEST_F(CliTest, PrintDefaultsGivesTheDefaultYaml) {
  const Outcome run = Dbp({"config", "--print-defaults"});
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find("\n  eps_px: 10"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("method: dbp"), std::string::npos) << run.out;
  const PlannerOptions o = ParsePlannerConfig(run.out, "stdout");
  EXPECT_EQ(o.dbscan.eps_px, 10.0);
  EXPECT_EQ(o.filter.keep_fraction, 0.1);
  EXPECT_EQ(o.candidates.num_angles, 20);

  const std::string config = Write("c.yaml", "dbscan: {eps_px: 6}\n");
  const Outcome merged = Dbp({"config", "--config", config});
  ASSERT_EQ(merged.code, 0) << merged.err;
  EXPECT_NE(merged.out.find("\n  eps_px: 6"), std::string::npos) << merged.out;
  ExpectBadInput({"config", "--config", Write("bad.yaml", "dbscan: {eps_px: abc}\n")},
                 {"bad.yaml", "dbscan.eps_px", "'abc'"});
}

TEST_F(CliTest, ExamplePrintsATable) {
  const Outcome run = Dbp(Example({"--top", "3"}));
  ASSERT_EQ(run.code, 0) << run.err;
  for (const char* part : {"rank", "angle_deg", "width_mm", "reach_m", "d_p", "d_h", "w_c", "x_d",
                           "timing [ms]", "filter", "evaluate", "total"}) {
    EXPECT_NE(run.out.find(part), std::string::npos) << part << "\n" << run.out;
  }
  // Header, three rows, then the timing line.
  std::istringstream lines(run.out);
  std::string line;
  int rows = 0;
  while (std::getline(lines, line)) {
    if (line.rfind("   ", 0) == 0) ++rows;
  }
  EXPECT_EQ(rows, 3) << run.out;
}

TEST_F(CliTest, ExampleJsonIsValidAndDeterministic) {
  const std::string a = Path("a.json"), b = Path("b.json");
  const Outcome run_a = Dbp(Example({"--top", "4", "--json", a}));
  ASSERT_EQ(run_a.code, 0) << run_a.err;
  EXPECT_TRUE(run_a.out.empty()) << "no table with --json: " << run_a.out;
  const Outcome run_b = Dbp(Example({"--top", "4", "--json", b}));
  ASSERT_EQ(run_b.code, 0) << run_b.err;
  const std::string text_a = ReadText(a), text_b = ReadText(b);
  ASSERT_NE(WithoutTiming(text_a), text_a) << "timing_ms not found";
  EXPECT_EQ(WithoutTiming(text_a), WithoutTiming(text_b));

  const json doc = json::parse(text_a);
  EXPECT_EQ(doc.at("status"), "ok");
  EXPECT_EQ(doc.at("method"), "dbp");
  EXPECT_EQ(doc.at("image").at("width"), 640);
  EXPECT_EQ(doc.at("image").at("height"), 480);
  EXPECT_GT(doc.at("timing_ms").at("total").get<double>(), 0.0);
  ASSERT_EQ(doc.at("grasps").size(), 4u);
  for (const json& g : doc.at("grasps")) {
    const double u = g.at("center_px")[0], v = g.at("center_px")[1];
    EXPECT_GE(u, 150 - 1e-9);  // inside the ROI
    EXPECT_LT(u, 500);
    EXPECT_GE(v, 80 - 1e-9);
    EXPECT_LT(v, 470);
    const double z = g.at("position_m")[2];
    EXPECT_GT(z, 0.1);  // metres at scale 1e-4
    EXPECT_LT(z, 1.5);
    EXPECT_GT(g.at("width_m").get<double>(), 0.0);
  }
}

TEST_F(CliTest, JsonToStdout) {
  const Outcome run = Dbp(Example({"--json", "-", "--top", "2"}));
  ASSERT_EQ(run.code, 0) << run.err;
  const json doc = json::parse(run.out);  // nothing but the document on stdout
  EXPECT_EQ(doc.at("status"), "ok");
  EXPECT_EQ(doc.at("grasps").size(), 2u);
}

TEST_F(CliTest, OverlayHasTheDepthImagesSize) {
  const std::string overlay = Path("overlay.png");
  const Outcome run = Dbp(Example({"--overlay", overlay}));
  ASSERT_EQ(run.code, 0) << run.err;
  const cv::Mat image = cv::imread(overlay, cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.size(), cv::Size(640, 480));
  EXPECT_EQ(image.type(), CV_8UC3);
  ExpectBadInput(Example({"--overlay", dir_.string()}), {dir_.string(), "directory"});
}

TEST_F(CliTest, DebugDirHoldsEveryIntermediate) {
  const std::string debug = Path("debug");
  const std::string json_path = Path("plan.json");
  const Outcome run = Dbp(Example({"--debug-dir", debug, "--json", json_path}));
  ASSERT_EQ(run.code, 0) << run.err;
  const json doc = json::parse(ReadText(json_path));

  const cv::Mat kept = cv::imread(debug + "/kept.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(kept.type(), CV_8UC1);
  ASSERT_EQ(kept.size(), cv::Size(640, 480));
  EXPECT_EQ(cv::countNonZero(kept), doc.at("counts").at("kept").get<int>());
  EXPECT_EQ(cv::countNonZero(kept(cv::Rect(0, 0, 150, 480))), 0);  // outside the ROI

  const cv::Mat labels = cv::imread(debug + "/labels.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(labels.type(), CV_16UC1);
  ASSERT_EQ(labels.size(), cv::Size(640, 480));
  double max_label = 0;
  cv::minMaxLoc(labels, nullptr, &max_label);
  EXPECT_EQ(static_cast<int>(max_label), doc.at("counts").at("clusters").get<int>());
  // Labelled pixels are the kept ones that are not noise.
  EXPECT_EQ(cv::countNonZero(labels),
            doc.at("counts").at("kept").get<int>() - doc.at("counts").at("noise").get<int>());

  const std::size_t npy_bytes = 128 + 640 * 480 * 4;  // v1 header padded to 128 bytes
  EXPECT_EQ(fs::file_size(debug + "/ddi.npy"), npy_bytes);
  EXPECT_EQ(fs::file_size(debug + "/depth.npy"), npy_bytes);
  const cv::Mat depth_npy = LoadDepthNpy(debug + "/depth.npy");
  const cv::Mat depth_png = LoadDepthPng(depth_, 1e-4);
  EXPECT_EQ(cv::norm(depth_npy, depth_png, cv::NORM_INF), 0.0);
  const cv::Mat ddi = LoadDepthNpy(debug + "/ddi.npy");
  double ddi_min = 0, ddi_max = 0;
  cv::minMaxLoc(ddi, &ddi_min, &ddi_max);
  EXPECT_GE(ddi_min, 0.0);
  EXPECT_GT(ddi_max, 0.0);

  std::istringstream csv(ReadText(debug + "/candidates.csv"));
  std::string line;
  ASSERT_TRUE(std::getline(csv, line));
  EXPECT_EQ(line,
            "cluster_id,angle_index,u,v,angle_deg,x_l_px,p1,p2,p3,h1,h2,h3,x1,x2,x3,d_p,d_h,x_d,"
            "w_c,e");
  // Every field a plain number, or inf / nan for the non-finite costs.
  const std::regex field("-?inf|nan|-?[0-9]+(\\.[0-9]+)?(e[-+][0-9]+)?");
  int rows = 0;
  while (std::getline(csv, line)) {
    ++rows;
    EXPECT_EQ(std::count(line.begin(), line.end(), ','), 19) << line;
    std::istringstream fields(line);
    std::string value;
    while (std::getline(fields, value, ',')) {
      EXPECT_TRUE(std::regex_match(value, field)) << value << " in " << line;
    }
  }
  EXPECT_EQ(rows, doc.at("counts").at("candidates").get<int>());
  EXPECT_EQ(rows, 20 * doc.at("counts").at("clusters").get<int>());  // n = 20 angles per cluster
}

TEST_F(CliTest, BaselinesRunAndTheSeedMakesRandomRepeatable) {
  const Outcome pca = Dbp(Example({"--method", "pca", "--json", "-"}));
  ASSERT_EQ(pca.code, 0) << pca.err;
  EXPECT_EQ(json::parse(pca.out).at("method"), "pca");
  const Outcome r1 = Dbp(Example({"--method", "random", "--seed", "42", "--json", "-"}));
  const Outcome r2 = Dbp(Example({"--method", "random", "--seed", "42", "--json", "-"}));
  ASSERT_EQ(r1.code, 0) << r1.err;
  ASSERT_EQ(r2.code, 0) << r2.err;
  EXPECT_EQ(WithoutTiming(r1.out), WithoutTiming(r2.out));
  const Outcome debug = Dbp(Example({"--method", "pca", "--debug-dir", Path("d")}));
  ASSERT_EQ(debug.code, 0) << debug.err;
  EXPECT_TRUE(fs::exists(Path("d/kept.png")));
  EXPECT_TRUE(fs::exists(Path("d/depth.npy")));
  EXPECT_FALSE(fs::exists(Path("d/candidates.csv")));  // DBP only
}

TEST_F(CliTest, FlagsOverrideTheConfigFile) {
  const std::string config = Write("c.yaml", "method: pca\nseed: 1\n");
  const Outcome from_config = Dbp(Example({"--config", config, "--json", "-"}));
  ASSERT_EQ(from_config.code, 0) << from_config.err;
  EXPECT_EQ(json::parse(from_config.out).at("method"), "pca");
  const Outcome overridden = Dbp(Example({"--config", config, "--method", "dbp", "--json", "-"}));
  ASSERT_EQ(overridden.code, 0) << overridden.err;
  EXPECT_EQ(json::parse(overridden.out).at("method"), "dbp");
  ExpectBadInput(Example({"--config", Write("bad.yaml", "dbscan: {eps_px: abc}\n")}),
                 {"bad.yaml", "dbscan.eps_px: expected a number, got 'abc'"});
  ExpectBadInput(Example({"--config", Write("range.yaml", "dbscan: {eps_px: 500}\n")}),
                 {"range.yaml", "dbscan.eps_px", "500"});
  ExpectBadInput(Example({"--config", Path("none.yaml")}), {"none.yaml", "no such file"});
}

TEST_F(CliTest, SyntheticNpyWithJsonIntrinsics) {
  cv::Mat depth = test::FlatDepth(160, 120, 0.8f);
  test::AddBoxTop(depth, 40, 30, 70, 90, 0.7f);
  test::AddBoxTop(depth, 100, 40, 130, 80, 0.72f);
  depth.at<float>(5, 5) = std::numeric_limits<float>::quiet_NaN();
  const std::string npy = Path("scene.npy");
  SaveNpy(npy, depth);
  const std::string k = Path("k.json");
  SaveIntrinsicsJson(k, test::TestIntrinsics(160, 120));
  // The filter keeps the 10 % closest pixels: both box tops (15 % of the image, ties kept).
  const std::string config = Write("c.yaml", "candidates: {num_angles: 12}\n");
  const Outcome run =
      Dbp({"plan", "--depth", npy, "--intrinsics", k, "--config", config, "--json", "-"});
  ASSERT_EQ(run.code, 0) << run.err;
  const json doc = json::parse(run.out);
  ASSERT_FALSE(doc.at("grasps").empty());
  const double u = doc.at("grasps")[0].at("center_px")[0];
  EXPECT_TRUE((u > 40 && u < 70) || (u > 100 && u < 130)) << u;  // on one of the boxes
  EXPECT_EQ(doc.at("counts").at("kept"), 30 * 60 + 30 * 40);
  EXPECT_EQ(doc.at("counts").at("candidates"), 2 * 12);
  const double z = doc.at("grasps")[0].at("position_m")[2];
  EXPECT_TRUE(z == 0.7f || z == 0.72f) << z;  // flat tops: reach = top depth

  // The intrinsics say 160x120: a 64x48 image is refused, naming both files.
  const std::string small = Path("small.npy");
  SaveNpy(small, test::FlatDepth(64, 48, 0.5f));
  ExpectBadInput({"plan", "--depth", small, "--intrinsics", k}, {small, "64x48", k, "160x120"});
}

TEST_F(CliTest, RealNpyFrame) {
  const fs::path dir = test::RealdataDir() / "rgbd-6dof-graspnet";
  if (!fs::is_directory(dir)) {
    GTEST_SKIP() << "real-sensor frames not found at " << dir
                 << " (the repository's ../shared/realdata)";
  }
  const Outcome run = Dbp({"plan", "--depth", (dir / "cheezit_depth.npy").string(), "--intrinsics",
                           (dir / "camera-intrinsics.txt").string(), "--json", "-"});
  ASSERT_TRUE(run.code == 0 || run.code == 3) << run.code << run.err;
  const json doc = json::parse(run.out);
  EXPECT_EQ(doc.at("image").at("width"), 640);
  EXPECT_EQ(doc.at("image").at("height"), 480);
  // NaN marks 35-38 % of the pixels as invalid; the rest are readings.
  const double valid = doc.at("counts").at("valid").get<double>() / (640 * 480);
  EXPECT_GT(valid, 0.55);
  EXPECT_LT(valid, 0.7);
  // Seen from the side, the box's front face has no edges that face DBP+'s pads: the table says
  // that its grasp is a best-effort one.
  const Outcome plus = Dbp({"plan", "--depth", (dir / "cheezit_depth.npy").string(), "--intrinsics",
                            (dir / "camera-intrinsics.txt").string(), "--method", "dbp+", "--roi",
                            "160,100,480,400"});
  ASSERT_EQ(plus.code, 0) << plus.err;
  EXPECT_NE(plus.out.find("note: best effort"), std::string::npos) << plus.out;
}

TEST_F(CliTest, NoGraspExitsWith3AndSaysWhy) {
  const std::string zero = Path("zero.png");
  ASSERT_TRUE(cv::imwrite(zero, cv::Mat(48, 64, CV_16UC1, cv::Scalar(0))));
  const Outcome table = Dbp({"plan", "--depth", zero, "--intrinsics", intrinsics_});
  EXPECT_EQ(table.code, 3) << table.err;
  EXPECT_NE(table.err.find("no grasp"), std::string::npos) << table.err;
  EXPECT_NE(table.err.find("no valid depth"), std::string::npos) << table.err;
  const Outcome with_json = Dbp({"plan", "--depth", zero, "--intrinsics", intrinsics_, "--json",
                                 "-", "--overlay", Path("o.png"), "--debug-dir", Path("d")});
  EXPECT_EQ(with_json.code, 3) << with_json.err;
  const json doc = json::parse(with_json.out);
  EXPECT_EQ(doc.at("status"), "no_grasp");
  EXPECT_TRUE(doc.at("grasps").empty());
  EXPECT_FALSE(doc.at("message").get<std::string>().empty());
  EXPECT_EQ(cv::imread(Path("o.png")).size(), cv::Size(64, 48));
  EXPECT_EQ(cv::countNonZero(cv::imread(Path("d/kept.png"), cv::IMREAD_UNCHANGED)), 0);
}

TEST_F(CliTest, BadWorkspaceArgumentsNameTheOption) {
  ExpectBadInput(Example({"--roi", "1,2,3"}), {"--roi", "1,2,3"});
  ExpectBadInput(Example({"--roi", "a,b,c,d"}), {"--roi", "a,b,c,d"});
  ExpectBadInput(Example({"--roi", "0,0,700,480"}), {"--roi", "0,0,700,480", "640"});
  ExpectBadInput(Example({"--roi", "10,10,10,20"}), {"--roi", "10,10,10,20"});
  ExpectBadInput(Example({"--roi=-1,0,10,10"}), {"--roi", "-1,0,10,10"});
  const std::string small_mask = Path("mask.png");
  ASSERT_TRUE(cv::imwrite(small_mask, cv::Mat(10, 10, CV_8UC1, cv::Scalar(255))));
  ExpectBadInput(Example({"--mask", small_mask}), {small_mask, "10x10", depth_, "640x480"});
  const std::string colour_mask = Path("colour.png");
  ASSERT_TRUE(cv::imwrite(colour_mask, cv::Mat(480, 640, CV_8UC3, cv::Scalar(255, 0, 0))));
  ExpectBadInput(Example({"--mask", colour_mask}), {colour_mask, "RGB"});
  const std::string small_background = Path("bg.png");
  ASSERT_TRUE(cv::imwrite(small_background, cv::Mat(10, 10, CV_16UC1, cv::Scalar(5000))));
  ExpectBadInput({"plan", "--depth", depth_, "--depth-scale", "0.0001", "--intrinsics", intrinsics_,
                  "--background", small_background},
                 {small_background, "10x10", "640x480"});
}

TEST_F(CliTest, BadOptionValuesNameTheOption) {
  ExpectBadInput(Example({"--depth-scale", "0"}), {"--depth-scale", "0"});
  ExpectBadInput(Example({"--depth-scale", "abc"}), {"--depth-scale", "abc"});
  ExpectBadInput(Example({"--top", "0"}), {"--top", "0"});
  ExpectBadInput(Example({"--method", "cnn"}), {"--method", "'cnn'"});
  ExpectBadInput(Example({"--seed", "-1"}), {"--seed", "-1"});
  ExpectBadInput(Example({"--seed", "x"}), {"--seed", "x"});
  ExpectBadInput(Example({"--json", Path("no/such/dir/plan.json")}), {"no/such/dir/plan.json"});
  ExpectBadInput(Example({"--debug-dir", depth_}), {depth_, "debug directory"});
}

TEST_F(CliTest, BadFilesNeverCrash) {
  const std::string empty = Write("empty.png", "");
  ExpectBadInput({"plan", "--depth", empty, "--intrinsics", intrinsics_}, {empty, "empty file"});
  ExpectBadInput({"plan", "--depth", Path("missing.png"), "--intrinsics", intrinsics_},
                 {"missing.png", "no such file"});
  ExpectBadInput({"plan", "--depth", dir_.string(), "--intrinsics", intrinsics_},
                 {dir_.string(), "directory"});
  ExpectBadInput({"plan", "--depth", depth_, "--intrinsics", dir_.string()},
                 {dir_.string(), "directory"});
  ExpectBadInput({"plan", "--depth", "/dev/zero", "--intrinsics", intrinsics_},
                 {"/dev/zero", "not a regular file"});
  const std::string png = ReadText(depth_);
  const std::string cut = Write("cut.png", png.substr(0, png.size() / 2));
  ExpectBadInput({"plan", "--depth", cut, "--intrinsics", intrinsics_}, {cut, "truncated PNG"});
  const std::string grey8 = Path("grey8.png");
  ASSERT_TRUE(cv::imwrite(grey8, cv::Mat(48, 64, CV_8UC1, cv::Scalar(100))));
  ExpectBadInput({"plan", "--depth", grey8, "--intrinsics", intrinsics_},
                 {grey8, "8-bit", "expected 16-bit single-channel"});
  ExpectBadInput({"plan", "--depth", intrinsics_, "--intrinsics", intrinsics_},
                 {intrinsics_, "not a PNG or NPY"});
  const std::string nan_k = Write("nan.txt", "nan 0 320 0 600 240 0 0 1\n");
  ExpectBadInput({"plan", "--depth", depth_, "--intrinsics", nan_k}, {nan_k, "fx", "nan"});
  const std::string neg_k = Write("neg.json", R"({"fx": -600, "fy": 600, "cx": 320, "cy": 240})");
  ExpectBadInput({"plan", "--depth", depth_, "--intrinsics", neg_k}, {neg_k, "fx", "-600"});
  ExpectBadInput({"plan", "--depth", depth_, "--intrinsics", depth_}, {depth_, "not a number"});
  const std::string npy =
      Write("bad.npy", std::string("\x93NUMPY\x01\x00\x10\x00{'descr': '<i8'", 24));
  ExpectBadInput({"plan", "--depth", npy, "--intrinsics", intrinsics_}, {npy});
}

}  // namespace
}  // namespace dbp

namespace dbp {
namespace {

TEST_F(CliTest, AnnModelErrorsExitWith2NamingTheFile) {
  const std::string missing = Path("missing.dbpann");
  if (!AnnAvailable()) {
    ExpectBadInput(Example({"--method", "ann"}), {"this build has no ANN", "DBP_BUILD_ANN"});
    ExpectBadInput(Example({"--method", "ann", "--model", missing}), {"this build has no ANN"});
    return;
  }
  ExpectBadInput(Example({"--method", "ann", "--model", missing}), {missing});
  const std::string foreign = Write("foreign.dbpann", "not a model at all");
  ExpectBadInput(Example({"--method", "ann", "--model", foreign}), {foreign, "not a DBP ANN model"});
  const std::string truncated = Write("truncated.dbpann", std::string("DBPANN1\n\x10\x00\x00\x00{\"archi", 19));
  ExpectBadInput(Example({"--method", "ann", "--model", truncated}), {truncated, "truncated"});
  ExpectBadInput(Example({"--method", "dbp", "--model", foreign}), {"--model", "only method ann"});
}

TEST_F(CliTest, AnnPlansWithAGivenModel) {
  if (!AnnAvailable()) GTEST_SKIP() << "built without DBP_BUILD_ANN";
  const std::string model = Path("seeded.dbpann");
  SaveAnnModel(model, AnnModel(3));
  const std::string json = Path("plan.json");
  const Outcome run = Dbp(Example({"--method", "ann", "--model", model, "--json", json}));
  ASSERT_TRUE(run.code == 0 || run.code == 3) << run.err;
  const std::string text = ReadText(json);
  EXPECT_NE(text.find("\"method\": \"ann\""), std::string::npos) << text;
  EXPECT_NE(text.find("\"ann_network\""), std::string::npos) << text;
}

}  // namespace
}  // namespace dbp
