// Reliability tests that cut across the planner's stages (docs/reliability.md):
//  - every seed and regression input of the fuzz targets (fixtures/fuzz/) replayed through the
//    same property checks as the fuzzers (tests/fuzz/fuzz_checks.h), with any compiler;
//  - a seeded property sweep of the whole planner over random scenes with holes, noise and
//    extreme values: no_grasp with a reason, or grasps that are finite, inside the image and the
//    ROI, no wider than the maximum opening and reaching at least the grasped region's top;
//  - hostile inputs that name the file or field in the message;
//  - one named test per bug the fuzzers found.
// DBP_TEST_SEED and DBP_TEST_ITERATIONS change the sweep's seed and length for soak runs.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "dbp/config.h"
#include "dbp/io.h"
#include "dbp/json.h"
#include "dbp/overlay.h"
#include "dbp/planner.h"
#include "dbp/refine.h"
#include "fixture.h"
#include "fuzz/fuzz_checks.h"

namespace dbp {
namespace {

namespace fs = std::filesystem;
using test::Uniform01;

constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();
constexpr float kInff = std::numeric_limits<float>::infinity();

std::string ReadAll(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void WriteAll(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(out.good()) << path;
}

// Runs `f` and expects an exception of type E whose message contains every one of `parts`.
template <typename E>
void ExpectThrowsNaming(const std::function<void()>& f, std::initializer_list<std::string> parts,
                        const std::string& context) {
  try {
    f();
  } catch (const E& e) {
    const std::string what = e.what();
    for (const std::string& part : parts) {
      EXPECT_NE(what.find(part), std::string::npos)
          << context << ": message \"" << what << "\" does not name \"" << part << "\"";
    }
    return;
  } catch (const std::exception& e) {
    ADD_FAILURE() << context << ": wrong exception type, message: " << e.what();
    return;
  }
  ADD_FAILURE() << context << ": nothing thrown";
}

// ------------------------------------------------------------------------- fuzz input replay

// Files of one fuzz target: its seeds and the inputs that once failed.
std::vector<fs::path> FuzzInputs(const std::string& target, int* num_seeds) {
  std::vector<fs::path> files;
  for (const fs::path& dir : {test::FixturesDir() / "fuzz" / target,
                              test::FixturesDir() / "fuzz" / "regressions" / target}) {
    if (!fs::is_directory(dir)) continue;
    for (const auto& entry : fs::directory_iterator(dir)) {
      if (entry.is_regular_file()) files.push_back(entry.path());
    }
    if (num_seeds != nullptr && dir.parent_path().filename() == "fuzz") {
      *num_seeds = static_cast<int>(files.size());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

class FuzzReplay : public ::testing::TestWithParam<std::string> {};

TEST_P(FuzzReplay, EverySeedAndRegressionInputKeepsItsProperties) {
  const std::string target = GetParam();
  int num_seeds = 0;
  const std::vector<fs::path> files = FuzzInputs(target, &num_seeds);
  EXPECT_GE(num_seeds, 5) << "fixtures/fuzz/" << target << " lost its seeds";
  const fuzz::ScratchFile scratch("replay-" + target);
  const fuzz::ScratchFile copy("replay-" + target + "-copy");
  for (const fs::path& file : files) {
    const std::string bytes = ReadAll(file);
    try {
      if (target == "depth_png") {
        fuzz::CheckPngBytes(bytes, scratch);
      } else if (target == "depth_npy") {
        fuzz::CheckNpyBytes(bytes, scratch);
      } else if (target == "intrinsics") {
        fuzz::CheckIntrinsicsBytes(bytes, scratch, copy);
      } else if (target == "config") {
        fuzz::CheckConfigBytes(bytes);
      } else if (target == "plan_json") {
        fuzz::CheckPlanJsonBytes(bytes);
      } else {
        ASSERT_EQ(target, "plan");
        fuzz::CheckPlanBytes(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
      }
    } catch (const std::exception& e) {
      ADD_FAILURE() << file << ": " << e.what();
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Targets, FuzzReplay,
                         ::testing::Values("depth_png", "depth_npy", "intrinsics", "config",
                                           "plan_json", "plan"),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           return info.param;
                         });

// The checks themselves must be able to fail: a loader result that breaks a postcondition, a
// message without the path and a plan with a grasp outside the image are all reported.
TEST(FuzzChecks, ReportViolatedProperties) {
  EXPECT_THROW(fuzz::RequireDepthImage(cv::Mat(2, 2, CV_32FC1, cv::Scalar(-1.0)), true, "x"),
               fuzz::Finding);
  EXPECT_THROW(fuzz::RequireDepthImage(cv::Mat(2, 2, CV_16UC1), false, "x"), fuzz::Finding);
  EXPECT_THROW(fuzz::AcceptedByLoader("a.png", [] { throw IoError("b.png: bad"); }), fuzz::Finding);
  EXPECT_FALSE(fuzz::AcceptedByLoader("a.png", [] { throw IoError("a.png: bad"); }));

  PlanInput input;
  input.depth_m = test::FlatDepth(10, 10, 0.5f);
  input.intrinsics = test::TestIntrinsics(10, 10);
  PlanResult result;
  result.status = PlanStatus::kOk;
  result.timing_ms["total"] = 1.0;
  Region region;
  region.min_depth_m = region.max_depth_m = region.median_depth_m = 0.5;
  result.diagnostics.regions.push_back(region);
  Grasp g;
  g.center_px = {4.0, 4.0};
  g.angle_index = 0;
  g.terms.e = g.score = 0.5;
  g.width_m = 0.04;
  g.width_px = 10.0;
  g.reach_depth_m = 0.5;
  g.p_CG = BackProject(input.intrinsics, g.center_px, g.reach_depth_m);
  result.grasps.push_back(g);
  EXPECT_NO_THROW(fuzz::CheckPlanResult(input, PlannerOptions(), result));
  result.grasps[0].center_px.x = 9.75;  // more than sqrt(1/2) px beyond the last pixel centre
  EXPECT_THROW(fuzz::CheckPlanResult(input, PlannerOptions(), result), fuzz::Finding);
  result.grasps[0] = g;
  result.grasps[0].reach_depth_m = 0.4;  // above the region's top
  EXPECT_THROW(fuzz::CheckPlanResult(input, PlannerOptions(), result), fuzz::Finding);
  result.grasps[0] = g;
  result.grasps[0].width_m = 0.2;  // wider than the 85 mm opening
  EXPECT_THROW(fuzz::CheckPlanResult(input, PlannerOptions(), result), fuzz::Finding);
  result.grasps.clear();  // ok without grasps
  EXPECT_THROW(fuzz::CheckPlanResult(input, PlannerOptions(), result), fuzz::Finding);
}

// ------------------------------------------------------------------ planner property sweep

// A random scene: a floor, box tops and lying cylinders, noise, holes of every "no reading"
// kind, sometimes extreme values, and random valid options, ROI, mask and background.
fuzz::PlanCase RandomScene(std::mt19937_64& rng) {
  auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * Uniform01(rng); };
  auto integer = [&](int lo, int hi) {  // [lo, hi]
    return lo + static_cast<int>(Uniform01(rng) * (hi - lo + 1));
  };
  auto chance = [&](double p) { return Uniform01(rng) < p; };

  const bool tiny = chance(0.1);
  const int width = tiny ? integer(1, 4) : integer(16, 96);
  const int height = tiny ? integer(1, 4) : integer(16, 96);
  const float floor_m = static_cast<float>(uniform(0.4, 0.9));
  cv::Mat depth = test::FlatDepth(width, height, floor_m);
  const int boxes = integer(0, 5);
  for (int i = 0; i < boxes; ++i) {
    test::AddRotatedBoxTop(depth, uniform(0, width), uniform(0, height),
                           uniform(3, width / 2.0 + 3), uniform(2, height / 3.0 + 2),
                           uniform(0, 180), floor_m - static_cast<float>(uniform(0.01, 0.3)));
  }
  if (chance(0.3)) {
    const int u0 = integer(0, width - 1);
    test::AddLyingCylinder(depth, u0, integer(u0, width), uniform(0, height), floor_m - 0.05,
                           uniform(0.01, 0.04), 615.0);
  }
  const double noise_m = chance(0.5) ? uniform(0.0, 0.003) : 0.0;
  const double hole_fraction = chance(0.5) ? uniform(0.0, 0.6) : 0.0;
  const float kHoles[5] = {0.0f, kNaNf, kInff, -kInff, -1.0f};
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      float& d = depth.at<float>(v, u);
      d += static_cast<float>(uniform(-noise_m, noise_m));
      if (chance(hole_fraction)) d = kHoles[integer(0, 4)];
    }
  }
  if (chance(0.1)) {  // a few extreme readings (FLT_MAX: see fixtures/fuzz/regressions/open/)
    const float kExtreme[4] = {std::numeric_limits<float>::denorm_min(), 1e-30f, 1e-6f, 1e6f};
    for (int i = integer(1, 6); i > 0; --i) {
      depth.at<float>(integer(0, height - 1), integer(0, width - 1)) = kExtreme[integer(0, 3)];
    }
  }
  if (chance(0.04)) depth.setTo(kNaNf);                        // all pixels invalid
  if (chance(0.04)) depth.setTo(static_cast<float>(floor_m));  // all pixels equal

  fuzz::PlanCase c;
  c.input.depth_m = depth;
  c.input.intrinsics = test::TestIntrinsics(width, height);
  c.input.intrinsics.fx = c.input.intrinsics.fy = uniform(0.2, 2.0) * 615.0;
  if (chance(0.5)) c.input.intrinsics.width = c.input.intrinsics.height = 0;
  if (chance(0.4)) {
    const int x = integer(0, width - 1), y = integer(0, height - 1);
    c.input.workspace.roi = cv::Rect(x, y, integer(1, width - x), integer(1, height - y));
  }
  if (chance(0.2)) {
    cv::Mat mask(height, width, CV_8UC1, cv::Scalar(0));
    cv::circle(mask, cv::Point(integer(0, width), integer(0, height)), integer(1, 60),
               cv::Scalar(255), cv::FILLED);
    c.input.workspace.mask = mask;
  }
  if (chance(0.3)) {
    c.input.background_m = test::FlatDepth(width, height, floor_m);
    if (chance(0.5)) c.input.background_m(cv::Rect(0, 0, width, (height + 1) / 2)).setTo(kNaNf);
  }

  PlannerOptions& o = c.options;
  const int method = integer(0, 2);
  o.method = method == 0 ? Method::kDbp : method == 1 ? Method::kPca : Method::kRandom;
  o.seed = rng();
  o.grasps_per_cluster = integer(1, 3);
  o.filter.keep_fraction = chance(0.1) ? 1.0 : uniform(0.02, 0.5);
  o.dbscan.eps_px = uniform(1.0, 12.0);
  o.dbscan.min_samples = integer(1, 8);
  o.candidates.num_angles = integer(1, 24);
  o.ddi.window = 3 + 2 * integer(0, 3);
  o.evaluator.gmm_mode = chance(0.5) ? GmmMode::kPoints2d : GmmMode::kWeighted1d;
  o.evaluator.c_px = uniform(5.0, 150.0);
  o.evaluator.gmm.max_iterations = integer(5, 60);
  o.modifier.max_opening_m = uniform(0.03, 0.15);
  o.modifier.margin_m = uniform(0.0, 0.02);
  if (chance(0.2)) o.modifier.fixed_width_m = uniform(0.01, o.modifier.max_opening_m);
  o.reach.k = uniform(0.0, 1.5);
  if (chance(0.3)) o.reach.min_grip_depth_m = uniform(0.0, 0.03);
  // The options the simulation's sweeps add.
  if (chance(0.3)) o.regions.top_band_m = uniform(0.005, 0.1);
  if (chance(0.3)) o.evaluator.c_fraction = uniform(0.1, 1.0);
  if (chance(0.3)) o.reach.max_grip_depth_m = o.reach.min_grip_depth_m + uniform(0.0, 0.06);
  o.modifier.skip_too_wide = chance(0.3);
  return c;
}

TEST(PlannerProperty, RandomScenesGiveNoGraspWithAReasonOrValidGrasps) {
  const uint64_t seed = test::TestSeed(20260101);
  const int iterations = test::TestIterations(250);
  std::mt19937_64 rng(seed);
  int ok = 0, no_grasp = 0;
  for (int i = 0; i < iterations; ++i) {
    const fuzz::PlanCase c = RandomScene(rng);
    SCOPED_TRACE("case " + std::to_string(i) + " of seed " + std::to_string(seed) + ", " +
                 std::to_string(c.input.depth_m.cols) + "x" + std::to_string(c.input.depth_m.rows) +
                 ", method " + ToString(c.options.method));
    try {
      const PlanResult r = fuzz::CheckPlanCase(c);
      (r.status == PlanStatus::kOk ? ok : no_grasp) += 1;
    } catch (const std::exception& e) {
      ADD_FAILURE() << e.what();
    }
  }
  // Both outcomes must be exercised, or the sweep proves little.
  EXPECT_GE(ok, iterations / 4) << ok << " of " << iterations << " scenes gave grasps";
  EXPECT_GE(no_grasp, iterations / 20) << no_grasp << " of " << iterations << " gave none";
}

TEST(PlannerProperty, SameInputAndSeedGiveIdenticalJsonAndSeedsChangeTheRandomBaseline) {
  std::mt19937_64 rng(7);
  cv::Mat depth = test::FlatDepth(160, 120, 0.8f);
  for (int i = 0; i < 6; ++i) {
    test::AddBoxTop(depth, 10 + 25 * i, 20 + 10 * (i % 3), 28 + 25 * i, 60 + 10 * (i % 3),
                    0.6f + 0.01f * static_cast<float>(i));
  }
  PlanInput input;
  input.depth_m = depth;
  input.intrinsics = test::TestIntrinsics(160, 120);
  for (const Method method : {Method::kDbp, Method::kPca, Method::kRandom}) {
    PlannerOptions o;
    o.method = method;
    o.filter.keep_fraction = 0.3;
    o.seed = 42;
    const PlanResult a = Plan(input, o);
    ASSERT_EQ(a.status, PlanStatus::kOk) << ToString(method) << ": " << a.message;
    EXPECT_EQ(fuzz::JsonWithoutTiming(a, method), fuzz::JsonWithoutTiming(Plan(input, o), method))
        << ToString(method);
    if (method == Method::kRandom) {
      o.seed = 43;
      const PlanResult b = Plan(input, o);
      ASSERT_EQ(b.grasps.size(), a.grasps.size());
      int differ = 0;
      for (std::size_t i = 0; i < a.grasps.size(); ++i) {
        differ += a.grasps[i].angle_deg != b.grasps[i].angle_deg;
      }
      EXPECT_GT(differ, 0) << "seeds 42 and 43 gave the same random angles";
    }
  }
}

// ------------------------------------------------------------------------- hostile inputs

class HostileFiles : public ::testing::Test {
 protected:
  // One directory per test: ctest runs the tests of this suite in parallel processes, and a
  // shared one would be emptied by one test's SetUp while another writes into it.
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = test::TempDir(std::string("robustness-hostile/") + info->name());
  }
  std::string Write(const std::string& name, const std::string& bytes) {
    const fs::path path = dir_ / name;
    WriteAll(path, bytes);
    return path.string();
  }
  fs::path dir_;
};

// Every loader refuses an empty file and a file of the wrong kind with an IoError that starts
// with the path.
TEST_F(HostileFiles, EveryLoaderRefusesEmptyAndWrongMagicNamingTheFile) {
  struct Loader {
    const char* name;
    std::function<void(const std::string&)> load;
  };
  const std::vector<Loader> loaders = {
      {"LoadDepthPng", [](const std::string& p) { LoadDepthPng(p); }},
      {"LoadDepthNpy", [](const std::string& p) { LoadDepthNpy(p); }},
      {"LoadDepth", [](const std::string& p) { LoadDepth(p); }},
      {"LoadMask", [](const std::string& p) { LoadMask(p); }},
  };
  const std::string empty = Write("empty.bin", "");
  const std::string gif = Write("image.png", "GIF89a\x01\x00\x01\x00\x00\x00\x00;");
  for (const Loader& l : loaders) {
    ExpectThrowsNaming<IoError>([&] { l.load(empty); }, {empty + ": ", "empty file"}, l.name);
    ExpectThrowsNaming<IoError>([&] { l.load(gif); }, {gif + ": "}, l.name);
  }
  ExpectThrowsNaming<IoError>([&] { LoadIntrinsics(empty); }, {empty + ": ", "empty"},
                              "LoadIntrinsics");
  ExpectThrowsNaming<IoError>([&] { LoadIntrinsics(gif); }, {gif + ": ", "not a number"},
                              "LoadIntrinsics");
  // An empty config file is an empty YAML document: every default (config.h).
  EXPECT_NO_THROW(LoadPlannerConfig(empty));
}

// Every prefix of the bundled real frame (at a stride) and of an NPY is refused with the path.
TEST_F(HostileFiles, EveryTruncationOfARealPngAndAnNpyIsRefused) {
  const std::string png = ReadAll(test::FixturesDir() / "examples" / "arc-bin" / "depth.png");
  ASSERT_GT(png.size(), 100000u);
  int refused = 0;
  for (std::size_t n = 1; n < png.size(); n += 1531) {
    const std::string cut = Write("cut.png", png.substr(0, n));
    ExpectThrowsNaming<IoError>([&] { LoadDepth(cut, 0.0001); }, {cut + ": "},
                                "prefix " + std::to_string(n));
    ++refused;
  }
  EXPECT_GT(refused, 60);
  const std::string npy_path = (dir_ / "full.npy").string();
  SaveNpy(npy_path, test::FlatDepth(7, 5, 0.5f));
  const std::string npy = ReadAll(npy_path);
  for (std::size_t n = 1; n < npy.size(); ++n) {
    const std::string cut = Write("cut.npy", npy.substr(0, n));
    ExpectThrowsNaming<IoError>([&] { LoadDepth(cut); }, {cut + ": "},
                                "NPY prefix " + std::to_string(n));
  }
}

TEST(HostileImages, ZeroAndOnePixelImages) {
  PlanInput input;
  input.intrinsics = test::TestIntrinsics(1, 1);
  ExpectThrowsNaming<std::invalid_argument>([&] { Plan(input, PlannerOptions()); }, {"depth"},
                                            "0x0 image");
  input.depth_m = cv::Mat(0, 5, CV_32FC1);
  ExpectThrowsNaming<std::invalid_argument>([&] { Plan(input, PlannerOptions()); }, {"depth"},
                                            "0x5 image");

  input.depth_m = test::FlatDepth(1, 1, 0.5f);
  const PlanResult r = Plan(input, PlannerOptions());  // one pixel is DBSCAN noise at 5 samples
  EXPECT_EQ(r.status, PlanStatus::kNoGrasp);
  EXPECT_NE(r.message.find("DBSCAN found no cluster"), std::string::npos) << r.message;

  for (const Method method : {Method::kDbp, Method::kPca, Method::kRandom}) {
    fuzz::PlanCase c;
    c.input = input;
    c.options.method = method;
    c.options.dbscan.min_samples = 1;  // the pixel is a cluster of its own
    const PlanResult one = fuzz::CheckPlanCase(c);
    if (method == Method::kDbp) {
      EXPECT_EQ(one.status, PlanStatus::kNoGrasp) << "no depth step around a single pixel";
      EXPECT_NE(one.message.find("infinite cost"), std::string::npos) << one.message;
    } else {
      ASSERT_EQ(one.status, PlanStatus::kOk) << one.message;
      EXPECT_EQ(one.grasps[0].center_px, cv::Point2d(0, 0));
    }
  }
}

TEST(HostileImages, AllInvalidAndAllEqualImagesGiveNoGraspWithAReason) {
  const float kInvalid[5] = {0.0f, kNaNf, kInff, -kInff, -0.25f};
  for (const Method method : {Method::kDbp, Method::kPca, Method::kRandom}) {
    PlannerOptions o;
    o.method = method;
    for (const float invalid : kInvalid) {
      PlanInput input;
      input.depth_m = test::FlatDepth(40, 30, invalid);
      input.intrinsics = test::TestIntrinsics(40, 30);
      const PlanResult r = Plan(input, o);
      EXPECT_EQ(r.status, PlanStatus::kNoGrasp);
      EXPECT_NE(r.message.find("no valid depth reading"), std::string::npos)
          << ToString(method) << " " << invalid << ": " << r.message;
    }
    PlanInput flat;
    flat.depth_m = test::FlatDepth(40, 30, 0.6f);
    flat.intrinsics = test::TestIntrinsics(40, 30);
    const PlanResult r = Plan(flat, o);
    if (method == Method::kDbp) {
      // Ties at the threshold are all kept: the whole floor is one cluster with no depth step.
      EXPECT_EQ(r.status, PlanStatus::kNoGrasp);
      EXPECT_NE(r.message.find("infinite cost"), std::string::npos) << r.message;
    } else {
      // The baselines grasp any cluster, even a flat floor; the grasp still keeps its properties.
      fuzz::PlanCase c;
      c.input = flat;
      c.options = o;
      EXPECT_NO_THROW(fuzz::CheckPlanCase(c));
    }
  }
}

TEST(HostileOptions, OutOfRangeOptionsNameTheKeyInYamlAndInPlan) {
  struct Case {
    const char* yaml;
    const char* key;
    std::function<void(PlannerOptions&)> set;
  };
  const std::vector<Case> cases = {
      {"filter: {keep_fraction: 0}", "filter.keep_fraction",
       [](PlannerOptions& o) { o.filter.keep_fraction = 0.0; }},
      {"filter: {keep_fraction: 1.01}", "filter.keep_fraction",
       [](PlannerOptions& o) { o.filter.keep_fraction = 1.01; }},
      {"filter: {keep_fraction: .nan}", "filter.keep_fraction",
       [](PlannerOptions& o) { o.filter.keep_fraction = std::nan(""); }},
      {"candidates: {num_angles: 0}", "candidates.num_angles",
       [](PlannerOptions& o) { o.candidates.num_angles = 0; }},
      {"dbscan: {eps_px: 0}", "dbscan.eps_px", [](PlannerOptions& o) { o.dbscan.eps_px = 0.0; }},
      {"dbscan: {eps_px: -3}", "dbscan.eps_px", [](PlannerOptions& o) { o.dbscan.eps_px = -3.0; }},
      {"ddi: {window: 4}", "ddi.window", [](PlannerOptions& o) { o.ddi.window = 4; }},
      {"ddi: {window: 1}", "ddi.window", [](PlannerOptions& o) { o.ddi.window = 1; }},
  };
  PlanInput input;
  input.depth_m = test::FlatDepth(20, 20, 0.5f);
  input.intrinsics = test::TestIntrinsics(20, 20);
  for (const Case& c : cases) {
    ExpectThrowsNaming<std::invalid_argument>([&] { ParsePlannerConfig(c.yaml, "cell.yaml"); },
                                              {"cell.yaml", c.key}, c.yaml);
    PlannerOptions o;
    c.set(o);
    ExpectThrowsNaming<std::invalid_argument>([&] { Plan(input, o); }, {c.key}, c.yaml);
  }
}

TEST(HostileIntrinsicsAndWorkspace, PlanNamesTheField) {
  const double kNaN = std::nan("");
  const double kInf = std::numeric_limits<double>::infinity();
  struct Case {
    const char* field;
    std::function<void(PlanInput&)> set;
  };
  const std::vector<Case> cases = {
      {"intrinsics.fx", [&](PlanInput& in) { in.intrinsics.fx = kNaN; }},
      {"intrinsics.fx", [&](PlanInput& in) { in.intrinsics.fx = kInf; }},
      {"intrinsics.fx", [&](PlanInput& in) { in.intrinsics.fx = 0.0; }},
      {"intrinsics.fx", [&](PlanInput& in) { in.intrinsics.fx = -600.0; }},
      {"intrinsics.fy", [&](PlanInput& in) { in.intrinsics.fy = -kInf; }},
      {"intrinsics.cx", [&](PlanInput& in) { in.intrinsics.cx = kNaN; }},
      {"intrinsics.cy", [&](PlanInput& in) { in.intrinsics.cy = kInf; }},
      {"roi", [&](PlanInput& in) { in.workspace.roi = cv::Rect(30, 0, 5, 5); }},
      {"roi", [&](PlanInput& in) { in.workspace.roi = cv::Rect(-1, 0, 5, 5); }},
      {"roi", [&](PlanInput& in) { in.workspace.roi = cv::Rect(2, 2, 0, 5); }},
      {"roi", [&](PlanInput& in) { in.workspace.roi = cv::Rect(2, 2, 5, -5); }},
      {"mask", [&](PlanInput& in) { in.workspace.mask = cv::Mat(5, 5, CV_8UC1); }},
      {"background", [&](PlanInput& in) { in.background_m = cv::Mat(20, 20, CV_16UC1); }},
  };
  for (const Case& c : cases) {
    PlanInput input;
    input.depth_m = test::FlatDepth(32, 24, 0.5f);
    input.intrinsics = test::TestIntrinsics(32, 24);
    c.set(input);
    ExpectThrowsNaming<std::invalid_argument>([&] { Plan(input, PlannerOptions()); }, {c.field},
                                              c.field);
  }
}

// ------------------------------------------------------------- regressions found by fuzzing

// fixtures/fuzz/plan/raw-floats.bin: a cluster of denormal depth readings (1.4e-45 m) made the
// opening span 3.7e46 px. DBP threw "length_px / step_px must give at most 1e12 samples" on valid
// input, and the baselines' grasp modifier converted the step count to int (undefined).
TEST(FuzzRegression, ClustersMicrometresFromTheLensAreOutOfReachNotAnError) {
  cv::Mat depth = test::FlatDepth(60, 40, 0.8f);
  test::AddBoxTop(depth, 5, 5, 15, 15, std::numeric_limits<float>::denorm_min());
  for (const Method method : {Method::kDbp, Method::kPca, Method::kRandom}) {
    PlanInput input;
    input.depth_m = depth;
    input.intrinsics = test::TestIntrinsics(60, 40);
    PlannerOptions o;
    o.method = method;
    o.filter.keep_fraction = 100.0 / (60 * 40);  // exactly the 100 px of the denormal box
    PlanResult r;
    ASSERT_NO_THROW(r = Plan(input, o)) << ToString(method);
    EXPECT_EQ(r.status, PlanStatus::kNoGrasp) << ToString(method);
    EXPECT_NE(r.message.find("out of reach"), std::string::npos) << r.message;
    EXPECT_NE(r.message.find("depth scale"), std::string::npos) << r.message;

    // With a real box beside it, the real box is still grasped and the other one is skipped.
    test::AddBoxTop(input.depth_m, 30, 10, 50, 22, 0.6f);
    o.filter.keep_fraction = 0.3;
    fuzz::PlanCase c;
    c.input = input;
    c.options = o;
    const PlanResult both = fuzz::CheckPlanCase(c);
    ASSERT_EQ(both.status, PlanStatus::kOk) << ToString(method) << ": " << both.message;
    for (const Grasp& g : both.grasps) EXPECT_GT(g.center_px.x, 25.0) << ToString(method);
  }
}

// The same crash reached ModifyGrasp directly: an opening of ~1e300 px. The walk along the
// closing line is bounded by the image, so the extent is the cluster's, found in bounded time.
TEST(FuzzRegression, ModifyGraspWithAHugeOpeningMeasuresTheCluster) {
  cv::Mat labels(20, 30, CV_32SC1, cv::Scalar(-1));
  labels(cv::Rect(10, 8, 6, 4)).setTo(cv::Scalar(0));  // u 10..15
  Region region;
  region.bbox = cv::Rect(10, 8, 6, 4);
  region.median_depth_m = 0.5;
  ModifierOptions options;
  options.max_opening_m = 1.0;
  options.margin_m = 0.0;
  const ModifiedGrasp m = ModifyGrasp(labels, region, {12.5, 9.5}, 0.0, 1e300, options);
  EXPECT_DOUBLE_EQ(m.extent_px, 6.0);
  EXPECT_DOUBLE_EQ(m.center_px.x, 12.5);
  EXPECT_DOUBLE_EQ(m.width_px, 6.0);
  ExpectThrowsNaming<std::invalid_argument>(
      [&] {
        ModifyGrasp(labels, region, {std::nan(""), 0.0}, 0.0, 615.0, options);
      },
      {"center_px"}, "NaN centre");
  region.median_depth_m = 1e-320;  // fx / depth overflows to inf
  ExpectThrowsNaming<std::invalid_argument>(
      [&] {
        ModifyGrasp(labels, region, {12.5, 9.5}, 0.0, 615.0, options);
      },
      {"fx / region.median_depth_m"}, "infinite opening");
}

// The same input then reached DrawOverlay: a reading of FLT_MAX made 200 * (hi - d) overflow
// float, and +inf was converted to uchar (undefined). The far reading is the darkest grey (40),
// the nearest the brightest (240).
TEST(FuzzRegression, OverlayOfReadingsNearFltMax) {
  cv::Mat depth = test::FlatDepth(4, 2, 0.5f);
  depth.at<float>(0, 0) = std::numeric_limits<float>::max();
  depth.at<float>(1, 3) = std::numeric_limits<float>::denorm_min();
  PlanResult empty;
  const cv::Mat overlay = DrawOverlay(depth, test::TestIntrinsics(4, 2), empty);
  ASSERT_EQ(overlay.type(), CV_8UC3);
  EXPECT_EQ(overlay.at<cv::Vec3b>(0, 0), cv::Vec3b(40, 40, 40));
  EXPECT_EQ(overlay.at<cv::Vec3b>(1, 3), cv::Vec3b(240, 240, 240));
  EXPECT_EQ(overlay.at<cv::Vec3b>(0, 1), cv::Vec3b(240, 240, 240));  // 0.5 m of a 3.4e38 m span
}

// Found by review of the fuzz targets' limits (the fuzzers' 4 KiB inputs cannot nest this deep):
// an intrinsics JSON nested 10^5 levels deep (200 KB, within the 1 MiB limit) crashed `dbp plan`
// with a stack overflow in nlohmann::json's recursive dump() of the bad "fx" value; a plan
// document nested as deep did the same in PlanResultFromJson's message.
TEST(FuzzRegression, DeeplyNestedJsonIsRefusedWithoutAStackOverflow) {
  const fs::path dir = test::TempDir("robustness-deep-json");
  const int depth = 100000;
  const std::string nested = std::string(depth, '[') + std::string(depth, ']');
  const std::string path = (dir / "deep.json").string();
  WriteAll(path, "{\"fx\": " + nested + ", \"fy\": 600, \"cx\": 0, \"cy\": 0}");
  ExpectThrowsNaming<IoError>([&] { LoadIntrinsics(path); }, {path + ": ", "nests deeper than"},
                              "deep intrinsics");
  WriteAll(path, "{\"fx\": [[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]], \"fy\": 1, \"cx\": 0, \"cy\": 0}");
  ExpectThrowsNaming<IoError>([&] { LoadIntrinsics(path); }, {path + ": ", "16 levels"},
                              "17 levels");
  WriteAll(path, "{\"fx\": [[[[[[[[[[[[[[[1]]]]]]]]]]]]]]], \"fy\": 1, \"cx\": 0, \"cy\": 0}");
  ExpectThrowsNaming<IoError>([&] { LoadIntrinsics(path); }, {path + ": ", "fx: expected a number"},
                              "16 levels");

  const nlohmann::json doc = nlohmann::json::parse("{\"status\": " + nested + ", \"grasps\": []}");
  ExpectThrowsNaming<std::invalid_argument>([&] { PlanResultFromJson(doc); },
                                            {"status", "a deeply nested array"}, "deep status");
  const nlohmann::json shallow = nlohmann::json::parse(R"({"status": [[1]], "grasps": []})");
  ExpectThrowsNaming<std::invalid_argument>([&] { PlanResultFromJson(shallow); },
                                            {"status", "[[1]]"}, "shallow status");
}

}  // namespace
}  // namespace dbp
