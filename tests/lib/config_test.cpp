// Tests of lib/src/config.cpp: planner options from YAML, their errors and the YAML round trip.
#include "dbp/config.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <random>
#include <string>

#include "dbp/io.h"
#include "fixture.h"

namespace dbp {
namespace {

// Every field, compared exactly.
void ExpectSameOptions(const PlannerOptions& a, const PlannerOptions& b) {
  EXPECT_EQ(a.method, b.method);
  EXPECT_EQ(a.seed, b.seed);
  EXPECT_EQ(a.grasps_per_cluster, b.grasps_per_cluster);
  EXPECT_EQ(a.filter.keep_fraction, b.filter.keep_fraction);
  EXPECT_EQ(a.filter.background_tolerance_m, b.filter.background_tolerance_m);
  EXPECT_EQ(a.dbscan.eps_px, b.dbscan.eps_px);
  EXPECT_EQ(a.dbscan.min_samples, b.dbscan.min_samples);
  EXPECT_EQ(a.candidates.num_angles, b.candidates.num_angles);
  EXPECT_EQ(a.ddi.window, b.ddi.window);
  EXPECT_EQ(a.evaluator.max_opening_m, b.evaluator.max_opening_m);
  EXPECT_EQ(a.evaluator.c_px, b.evaluator.c_px);
  EXPECT_EQ(a.evaluator.sample_step_px, b.evaluator.sample_step_px);
  EXPECT_EQ(a.evaluator.gmm_mode, b.evaluator.gmm_mode);
  EXPECT_EQ(a.evaluator.gmm.max_iterations, b.evaluator.gmm.max_iterations);
  EXPECT_EQ(a.evaluator.gmm.tolerance, b.evaluator.gmm.tolerance);
  EXPECT_EQ(a.evaluator.gmm.variance_floor, b.evaluator.gmm.variance_floor);
  EXPECT_EQ(a.modifier.margin_m, b.modifier.margin_m);
  EXPECT_EQ(a.modifier.max_opening_m, b.modifier.max_opening_m);
  EXPECT_EQ(a.modifier.fixed_width_m, b.modifier.fixed_width_m);
  EXPECT_EQ(a.reach.k, b.reach.k);
  EXPECT_EQ(a.reach.min_grip_depth_m, b.reach.min_grip_depth_m);
  EXPECT_EQ(a.reach.max_grip_depth_m, b.reach.max_grip_depth_m);
  EXPECT_EQ(a.regions.top_band_m, b.regions.top_band_m);
  EXPECT_EQ(a.evaluator.c_fraction, b.evaluator.c_fraction);
  EXPECT_EQ(a.modifier.skip_too_wide, b.modifier.skip_too_wide);
}

// Expects ParsePlannerConfig to throw std::invalid_argument whose message has every part.
void ExpectConfigError(const std::string& yaml, std::initializer_list<std::string> parts) {
  SCOPED_TRACE(yaml);
  try {
    ParsePlannerConfig(yaml, "test.yaml");
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("test.yaml", 0), 0u) << what;
    for (const std::string& part : parts) {
      EXPECT_NE(what.find(part), std::string::npos)
          << "\"" << what << "\" lacks \"" << part << "\"";
    }
  }
}

TEST(ConfigTest, DefaultsAreValid) { EXPECT_NO_THROW(PlannerOptions().Validate()); }

TEST(ConfigTest, EmptyDocumentKeepsTheBase) {
  ExpectSameOptions(ParsePlannerConfig("", "empty"), PlannerOptions());
  ExpectSameOptions(ParsePlannerConfig("# only a comment\n", "comment"), PlannerOptions());
  PlannerOptions base;
  base.dbscan.eps_px = 7.5;
  base.method = Method::kPca;
  ExpectSameOptions(ParsePlannerConfig("\n", "blank", base), base);
}

TEST(ConfigTest, ReadsEveryKey) {
  const std::string yaml = R"(
method: random
seed: 18446744073709551615
grasps_per_cluster: 3
filter: {keep_fraction: 0.05, background_tolerance_m: 0.02}
dbscan:
  eps_px: 12.5
  min_samples: 7
regions: {top_band_m: 0.05}
candidates: {num_angles: 36}
ddi: {window: 5}
evaluator:
  max_opening_m: 0.1
  c_px: 60
  c_fraction: 0.7
  sample_step_px: 0.5
  gmm_mode: weighted1d
  gmm: {max_iterations: 50, tolerance: 1e-8, variance_floor: 0.01}
modifier: {margin_m: 0.005, max_opening_m: 0.08, fixed_width_m: 0.04, skip_too_wide: true}
reach: {k: 1, min_grip_depth_m: 0.02, max_grip_depth_m: 0.05}
)";
  const PlannerOptions o = ParsePlannerConfig(yaml, "all.yaml");
  EXPECT_EQ(o.method, Method::kRandom);
  EXPECT_EQ(o.seed, 18446744073709551615ull);
  EXPECT_EQ(o.grasps_per_cluster, 3);
  EXPECT_EQ(o.filter.keep_fraction, 0.05);
  EXPECT_EQ(o.filter.background_tolerance_m, 0.02);
  EXPECT_EQ(o.dbscan.eps_px, 12.5);
  EXPECT_EQ(o.dbscan.min_samples, 7);
  EXPECT_EQ(o.candidates.num_angles, 36);
  EXPECT_EQ(o.ddi.window, 5);
  EXPECT_EQ(o.evaluator.max_opening_m, 0.1);
  EXPECT_EQ(o.evaluator.c_px, 60.0);
  EXPECT_EQ(o.evaluator.sample_step_px, 0.5);
  EXPECT_EQ(o.evaluator.gmm_mode, GmmMode::kWeighted1d);
  EXPECT_EQ(o.evaluator.gmm.max_iterations, 50);
  EXPECT_EQ(o.evaluator.gmm.tolerance, 1e-8);
  EXPECT_EQ(o.evaluator.gmm.variance_floor, 0.01);
  EXPECT_EQ(o.modifier.margin_m, 0.005);
  EXPECT_EQ(o.modifier.max_opening_m, 0.08);
  EXPECT_EQ(o.modifier.fixed_width_m, 0.04);
  EXPECT_EQ(o.reach.k, 1.0);
  EXPECT_EQ(o.reach.min_grip_depth_m, 0.02);
  EXPECT_EQ(o.reach.max_grip_depth_m, 0.05);
  EXPECT_EQ(o.regions.top_band_m, 0.05);
  EXPECT_EQ(o.evaluator.c_fraction, 0.7);
  EXPECT_TRUE(o.modifier.skip_too_wide);
}

TEST(ConfigTest, MissingKeysKeepTheBase) {
  PlannerOptions base;
  base.dbscan.min_samples = 9;
  base.reach.k = 0.75;
  const PlannerOptions o = ParsePlannerConfig("dbscan: {eps_px: 4}\nmethod: pca\n", "p", base);
  EXPECT_EQ(o.dbscan.eps_px, 4.0);
  EXPECT_EQ(o.dbscan.min_samples, 9);
  EXPECT_EQ(o.reach.k, 0.75);
  EXPECT_EQ(o.method, Method::kPca);
}

TEST(ConfigTest, UnknownKeysNameTheirPath) {
  ExpectConfigError("methods: dbp\n", {"methods", "unknown key"});
  ExpectConfigError("dbscan: {eps: 10}\n", {"dbscan.eps", "unknown key", "eps_px, min_samples"});
  ExpectConfigError("evaluator:\n  gmm:\n    tol: 1e-3\n", {"evaluator.gmm.tol", "unknown key"});
  ExpectConfigError("filter: {keep_fraction: 0.1, p: 0.2}\n", {"filter.p", "unknown key"});
}

TEST(ConfigTest, WrongTypesNameTheKeyAndTheValue) {
  ExpectConfigError("dbscan: {eps_px: abc}\n", {"dbscan.eps_px: expected a number, got 'abc'"});
  ExpectConfigError("dbscan: {min_samples: 5.5}\n",
                    {"dbscan.min_samples: expected an integer, got '5.5'"});
  ExpectConfigError("seed: -1\n", {"seed: expected a non-negative integer, got '-1'"});
  ExpectConfigError("grasps_per_cluster: 99999999999\n", {"grasps_per_cluster", "99999999999"});
  ExpectConfigError("reach: {k: [1, 2]}\n", {"reach.k: expected a number, got a list"});
  ExpectConfigError("reach: {k: }\n", {"reach.k: expected a number, got null"});
  ExpectConfigError("reach: {k: true}\n", {"reach.k: expected a number, got 'true'"});
  ExpectConfigError("filter: 0.1\n", {"filter: expected a map", "'0.1'"});
  ExpectConfigError("evaluator: {gmm: 3}\n", {"evaluator.gmm: expected a map"});
  ExpectConfigError("method: foo\n", {"method", "dbp, dbp+, pca or random", "'foo'"});
  ExpectConfigError("evaluator: {gmm_mode: points3d}\n",
                    {"evaluator.gmm_mode", "points2d or weighted1d", "'points3d'"});
  ExpectConfigError("- 1\n- 2\n", {"(top level): expected a map", "a list"});
  ExpectConfigError("just text\n", {"(top level): expected a map"});
}

TEST(ConfigTest, MessagesGiveTheLine) {
  ExpectConfigError("method: dbp\ndbscan:\n  eps_px: abc\n", {"test.yaml:3: dbscan.eps_px"});
}

TEST(ConfigTest, OutOfRangeValuesAreRefusedByValidate) {
  ExpectConfigError("dbscan: {eps_px: 200}\n", {"dbscan.eps_px", "200"});
  ExpectConfigError("filter: {keep_fraction: 0}\n", {"filter.keep_fraction", "0"});
  ExpectConfigError("filter: {keep_fraction: .nan}\n", {"filter.keep_fraction", "nan"});
  ExpectConfigError("dbscan: {min_samples: 0}\n", {"dbscan.min_samples", "0"});
  ExpectConfigError("grasps_per_cluster: 0\n", {"grasps_per_cluster", "0"});
  ExpectConfigError("ddi: {window: 4}\n", {"ddi.window", "4"});
  ExpectConfigError("candidates: {num_angles: 0}\n", {"candidates.num_angles", "0"});
  ExpectConfigError("reach: {k: -1}\n", {"reach.k", "-1"});
  ExpectConfigError("reach: {min_grip_depth_m: -0.5}\n", {"reach.min_grip_depth_m", "-0.5"});
  ExpectConfigError("modifier: {skip_too_wide: maybe}\n", {"modifier.skip_too_wide", "maybe"});
  ExpectConfigError("regions: {top_band_m: 2}\n", {"regions.top_band_m", "2"});
  ExpectConfigError("regions: {band: 2}\n", {"regions.band", "unknown key"});
  ExpectConfigError("evaluator: {c_px: .inf}\n", {"evaluator.c_px", "inf"});
  ExpectConfigError("footprint: {hole_reach_px: 17}\n", {"footprint.hole_reach_px", "17"});
  ExpectConfigError("footprint: {hole_reach_px: -1}\n", {"footprint.hole_reach_px", "-1"});
}

TEST(ConfigTest, ReadsTheHoleReach) {
  EXPECT_EQ(ParsePlannerConfig("footprint: {hole_reach_px: 4}\n", "t").footprint.hole_reach_px, 4);
  EXPECT_EQ(ParsePlannerConfig("footprint: {hole_reach_px: 0}\n", "t").footprint.hole_reach_px, 0);
  ExpectConfigError("footprint: {hole_reach_px: 1.5}\n",
                    {"footprint.hole_reach_px: expected an integer, got '1.5'"});
}

TEST(ConfigTest, SyntaxErrorsAndDuplicateKeys) {
  ExpectConfigError("dbscan: {eps_px: [1, 2}\n", {"test.yaml:", "invalid YAML"});
  ExpectConfigError("method: dbp\n  seed: 3\n", {"invalid YAML"});
  ExpectConfigError("dbscan: {eps_px: 5, eps_px: 6}\n", {"dbscan.eps_px", "duplicate key"});
  ExpectConfigError("seed: 1\nseed: 2\n", {"seed", "duplicate key"});
}

TEST(ConfigTest, ToYamlShowsTheDocumentedLayout) {
  const std::string yaml = ToYaml(PlannerOptions());
  for (const char* line : {"method: dbp",
                           "seed: 0",
                           "grasps_per_cluster: 1",
                           "filter:",
                           "  keep_fraction: 0.1",
                           "  background_tolerance_m: 0.01",
                           "dbscan:",
                           "  eps_px: 10",
                           "  min_samples: 5",
                           "  num_angles: 20",
                           "  window: 3",
                           "  max_opening_m: 0.085",
                           "  c_px: 80",
                           "  sample_step_px: 1",
                           "  gmm_mode: points2d",
                           "    max_iterations: 100",
                           "    tolerance: 0.001",
                           "    variance_floor: 0.001",
                           "  margin_m: 0.01",
                           "  fixed_width_m: 0",
                           "reach:",
                           "  k: 0.5"}) {
    EXPECT_NE(yaml.find(std::string("\n") + line), std::string::npos) << line << "\n" << yaml;
  }
  ExpectSameOptions(ParsePlannerConfig(yaml, "defaults"), PlannerOptions());
}

TEST(ConfigTest, ToYamlRoundTripsRandomValidOptions) {
  std::mt19937_64 rng(test::TestSeed(20200315));
  const int iterations = test::TestIterations(50);
  for (int i = 0; i < iterations; ++i) {
    auto u = [&] { return test::Uniform01(rng); };
    PlannerOptions o;
    o.method = static_cast<Method>(rng() % 3);
    o.seed = rng();
    o.grasps_per_cluster = 1 + static_cast<int>(rng() % 5);
    o.filter.keep_fraction = 1e-3 + u() * (1 - 1e-3);
    o.filter.background_tolerance_m = 1e-4 + u() * 0.05;
    o.dbscan.eps_px = 0.5 + u() * 50;
    o.dbscan.min_samples = 1 + static_cast<int>(rng() % 20);
    o.candidates.num_angles = 1 + static_cast<int>(rng() % 90);
    o.ddi.window = 3 + 2 * static_cast<int>(rng() % 5);
    o.evaluator.max_opening_m = 0.02 + u() * 0.1;
    o.evaluator.c_px = 1 + u() * 150;
    o.evaluator.sample_step_px = 0.1 + u() * 2;
    o.evaluator.gmm_mode = rng() % 2 ? GmmMode::kPoints2d : GmmMode::kWeighted1d;
    o.evaluator.gmm.max_iterations = 1 + static_cast<int>(rng() % 300);
    o.evaluator.gmm.tolerance = u() * 1e-3;
    o.evaluator.gmm.variance_floor = 1e-9 + u() * 1e-2;
    o.modifier.margin_m = u() * 0.02;
    o.modifier.max_opening_m = 0.05 + u() * 0.05;
    o.modifier.fixed_width_m = rng() % 2 ? 0.0 : u() * 0.05;
    o.reach.k = u() * 2;
    SCOPED_TRACE(i);
    ASSERT_NO_THROW(o.Validate());
    ExpectSameOptions(ParsePlannerConfig(ToYaml(o), "round-trip"), o);
  }
}

TEST(ConfigTest, LoadPlannerConfigReadsFilesAndNamesThem) {
  const std::filesystem::path dir = test::TempDir("config_test");
  const std::string good = (dir / "good.yaml").string();
  std::ofstream(good) << "dbscan: {eps_px: 6}\n";
  EXPECT_EQ(LoadPlannerConfig(good).dbscan.eps_px, 6.0);

  const std::string bad = (dir / "bad.yaml").string();
  std::ofstream(bad) << "dbscan: {eps_px: abc}\n";
  try {
    LoadPlannerConfig(bad);
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(bad + ":1: dbscan.eps_px"), std::string::npos) << e.what();
  }

  const std::string missing = (dir / "missing.yaml").string();
  try {
    LoadPlannerConfig(missing);
    ADD_FAILURE() << "no exception";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find(missing + ": no such file"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(LoadPlannerConfig(dir.string()), IoError);
  const std::string empty = (dir / "empty.yaml").string();
  std::ofstream(empty).flush();
  PlannerOptions base;
  base.reach.k = 0.9;
  ExpectSameOptions(LoadPlannerConfig(empty, base), base);
}

}  // namespace
}  // namespace dbp
