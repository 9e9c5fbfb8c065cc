// Tests of lib/src/json.cpp: the JSON form of a plan result, and reading it back.
#include "dbp/json.h"

#include <gtest/gtest.h>

#include <cmath>
#include <initializer_list>
#include <limits>
#include <random>
#include <string>

#include <Eigen/Geometry>

#include "fixture.h"

namespace dbp {
namespace {

using nlohmann::json;
constexpr double kInf = std::numeric_limits<double>::infinity();

Grasp MakeGrasp(int cluster_id, double angle_deg) {
  Grasp g;
  g.cluster_id = cluster_id;
  g.angle_index = 7;
  g.center_px = {312.25, 201.5};
  g.angle_deg = angle_deg;
  g.width_px = 51.2;
  g.width_m = 0.042;
  g.reach_depth_m = 0.61;
  g.p_CG = Eigen::Vector3d(0.0123, -0.0456, 0.61);
  g.R_CG = Eigen::AngleAxisd(angle_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  g.score = 0.125;
  g.terms.p[0] = 0.25;
  g.terms.p[1] = 0.5;
  g.terms.p[2] = 0.25;
  g.terms.h[0] = 0.01;
  g.terms.h[1] = 0.002;
  g.terms.h[2] = 0.03;
  g.terms.x[0] = -30;
  g.terms.x[1] = 0.5;
  g.terms.x[2] = 31;
  g.terms.d_p = 0.0;
  g.terms.d_h = 0.9333;
  g.terms.x_d = 61;
  g.terms.w_c = 1.2712;
  g.terms.e = 0.125;
  g.terms.num_samples = 90;
  g.terms.gmm_iterations = 12;
  g.terms.gmm_converged = true;
  return g;
}

PlanResult MakeResult() {
  PlanResult r;
  r.status = PlanStatus::kOk;
  r.message = "";
  r.grasps.push_back(MakeGrasp(3, 63.0));
  Grasp second = MakeGrasp(5, 171.0);
  second.score = kInf;
  second.terms.e = kInf;
  second.terms.w_c = kInf;
  second.terms.d_h = std::numeric_limits<double>::quiet_NaN();
  r.grasps.push_back(second);
  r.timing_ms = {{"filter", 0.5}, {"dbscan", 1.25}, {"total", 2.0}};
  r.diagnostics.kept.width = 640;
  r.diagnostics.kept.height = 480;
  r.diagnostics.kept.num_valid = 1000;
  r.diagnostics.kept.pixels.assign(101, cv::Point(1, 2));
  r.diagnostics.clusters.num_clusters = 4;
  r.diagnostics.clusters.num_noise = 9;
  r.diagnostics.candidates.resize(80);
  return r;
}

TEST(JsonTest, WritesTheDocumentedSchema) {
  const json j = ToJson(MakeResult(), Method::kDbp);
  EXPECT_EQ(j.at("status"), "ok");
  EXPECT_EQ(j.at("message"), "");
  EXPECT_EQ(j.at("method"), "dbp");
  EXPECT_EQ(j.at("timing_ms").at("dbscan"), 1.25);
  EXPECT_EQ(j.at("timing_ms").at("total"), 2.0);
  EXPECT_EQ(j.at("image"), json({{"width", 640}, {"height", 480}}));
  EXPECT_EQ(
      j.at("counts"),
      json({{"valid", 1000}, {"kept", 101}, {"clusters", 4}, {"noise", 9}, {"candidates", 80}}));
  ASSERT_EQ(j.at("grasps").size(), 2u);
  const json& g = j.at("grasps")[0];
  EXPECT_EQ(g.at("rank"), 0);
  EXPECT_EQ(j.at("grasps")[1].at("rank"), 1);
  EXPECT_EQ(g.at("cluster_id"), 3);
  EXPECT_EQ(g.at("angle_index"), 7);
  EXPECT_EQ(g.at("center_px"), json({312.25, 201.5}));
  EXPECT_EQ(g.at("angle_deg"), 63.0);
  EXPECT_EQ(g.at("width_px"), 51.2);
  EXPECT_EQ(g.at("width_m"), 0.042);
  EXPECT_EQ(g.at("reach_depth_m"), 0.61);
  EXPECT_EQ(g.at("position_m"), json({0.0123, -0.0456, 0.61}));
  const double c = std::cos(63.0 * M_PI / 180.0), s = std::sin(63.0 * M_PI / 180.0);
  ASSERT_EQ(g.at("rotation").size(), 3u);
  EXPECT_NEAR(g.at("rotation")[0][0].get<double>(), c, 1e-15);
  EXPECT_NEAR(g.at("rotation")[0][1].get<double>(), -s, 1e-15);  // rows of R_CG
  EXPECT_NEAR(g.at("rotation")[1][0].get<double>(), s, 1e-15);
  EXPECT_EQ(g.at("rotation")[2], json({0.0, 0.0, 1.0}));
  EXPECT_EQ(g.at("score"), 0.125);
  const json& t = g.at("terms");
  EXPECT_EQ(t.at("p"), json({0.25, 0.5, 0.25}));
  EXPECT_EQ(t.at("h_m"), json({0.01, 0.002, 0.03}));
  EXPECT_EQ(t.at("x_px"), json({-30.0, 0.5, 31.0}));
  EXPECT_EQ(t.at("d_p"), 0.0);
  EXPECT_EQ(t.at("d_h"), 0.9333);
  EXPECT_EQ(t.at("x_d"), 61.0);
  EXPECT_EQ(t.at("w_c"), 1.2712);
  EXPECT_EQ(t.at("e"), 0.125);
  EXPECT_EQ(t.at("num_samples"), 90);
  EXPECT_EQ(t.at("gmm_iterations"), 12);
  EXPECT_EQ(t.at("gmm_converged"), true);
}

TEST(JsonTest, NonFiniteNumbersBecomeNull) {
  const json j = ToJson(MakeResult(), Method::kPca);
  EXPECT_EQ(j.at("method"), "pca");
  const json& g = j.at("grasps")[1];
  EXPECT_TRUE(g.at("score").is_null());
  EXPECT_TRUE(g.at("terms").at("e").is_null());
  EXPECT_TRUE(g.at("terms").at("w_c").is_null());
  EXPECT_TRUE(g.at("terms").at("d_h").is_null());
  const std::string text = j.dump();
  EXPECT_EQ(text.find("inf"), std::string::npos);
  EXPECT_EQ(text.find("nan"), std::string::npos);
  EXPECT_NO_THROW(json::parse(text));
}

void ExpectSameGrasp(const Grasp& a, const Grasp& b) {
  EXPECT_EQ(a.cluster_id, b.cluster_id);
  EXPECT_EQ(a.angle_index, b.angle_index);
  EXPECT_EQ(a.center_px, b.center_px);
  EXPECT_EQ(a.angle_deg, b.angle_deg);
  EXPECT_EQ(a.width_px, b.width_px);
  EXPECT_EQ(a.width_m, b.width_m);
  EXPECT_EQ(a.reach_depth_m, b.reach_depth_m);
  EXPECT_EQ(a.p_CG, b.p_CG);
  EXPECT_EQ(a.R_CG, b.R_CG);
  EXPECT_EQ(a.score, b.score);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(a.terms.p[i], b.terms.p[i]);
    EXPECT_EQ(a.terms.h[i], b.terms.h[i]);
    EXPECT_EQ(a.terms.x[i], b.terms.x[i]);
  }
  EXPECT_EQ(a.terms.d_p, b.terms.d_p);
  if (std::isnan(a.terms.d_h)) {
    EXPECT_TRUE(std::isnan(b.terms.d_h));
  } else {
    EXPECT_EQ(a.terms.d_h, b.terms.d_h);
  }
  EXPECT_EQ(a.terms.x_d, b.terms.x_d);
  EXPECT_EQ(a.terms.w_c, b.terms.w_c);
  EXPECT_EQ(a.terms.e, b.terms.e);
  EXPECT_EQ(a.terms.num_samples, b.terms.num_samples);
  EXPECT_EQ(a.terms.gmm_iterations, b.terms.gmm_iterations);
  EXPECT_EQ(a.terms.gmm_converged, b.terms.gmm_converged);
}

TEST(JsonTest, RoundTripsThroughText) {
  const PlanResult r = MakeResult();
  const PlanResult back = PlanResultFromJson(json::parse(ToJson(r, Method::kDbp).dump(2)));
  EXPECT_EQ(back.status, PlanStatus::kOk);
  EXPECT_EQ(back.message, "");
  EXPECT_EQ(back.timing_ms, r.timing_ms);
  ASSERT_EQ(back.grasps.size(), 2u);
  ExpectSameGrasp(back.grasps[0], r.grasps[0]);
  ExpectSameGrasp(back.grasps[1], r.grasps[1]);  // null score, e and w_c read as +inf
  EXPECT_EQ(back.grasps[1].score, kInf);
}

TEST(JsonTest, PosesRoundTripExactlyForRandomRotations) {
  std::mt19937_64 rng(test::TestSeed(7));
  const int iterations = test::TestIterations(200);
  PlanResult r;
  r.status = PlanStatus::kOk;
  for (int i = 0; i < iterations; ++i) {
    Grasp g = MakeGrasp(i, 180.0 * test::Uniform01(rng));
    const Eigen::Vector3d axis(test::Uniform01(rng) - 0.5, test::Uniform01(rng) - 0.5,
                               test::Uniform01(rng) - 0.5);
    g.R_CG =
        Eigen::AngleAxisd(2 * M_PI * test::Uniform01(rng), axis.normalized()).toRotationMatrix();
    g.p_CG =
        Eigen::Vector3d(test::Uniform01(rng), -test::Uniform01(rng), 1e-7 * test::Uniform01(rng));
    r.grasps.push_back(g);
  }
  const PlanResult back = PlanResultFromJson(json::parse(ToJson(r, Method::kRandom).dump()));
  ASSERT_EQ(back.grasps.size(), r.grasps.size());
  for (int i = 0; i < iterations; ++i) {
    EXPECT_EQ(back.grasps[i].R_CG, r.grasps[i].R_CG) << i;
    EXPECT_EQ(back.grasps[i].p_CG, r.grasps[i].p_CG) << i;
  }
}

TEST(JsonTest, NoGraspResult) {
  PlanResult r;
  r.status = PlanStatus::kNoGrasp;
  r.message = "no valid depth reading inside the workspace";
  const json j = ToJson(r, Method::kDbp);
  EXPECT_EQ(j.at("status"), "no_grasp");
  EXPECT_EQ(j.at("message"), r.message);
  EXPECT_TRUE(j.at("grasps").is_array());
  EXPECT_TRUE(j.at("grasps").empty());
  const PlanResult back = PlanResultFromJson(j);
  EXPECT_EQ(back.status, PlanStatus::kNoGrasp);
  EXPECT_EQ(back.message, r.message);
  EXPECT_TRUE(back.grasps.empty());
}

TEST(JsonTest, MinimalExternalDocumentReads) {
  const json doc = json::parse(R"({"status": "ok", "grasps": [{"cluster_id": 0,
      "center_px": [10, 20], "angle_deg": 90, "width_px": 30, "width_m": 0.03,
      "reach_depth_m": 0.5, "position_m": [0, 0, 0.5],
      "rotation": [[0, -1, 0], [1, 0, 0], [0, 0, 1]], "score": null}]})");
  const PlanResult r = PlanResultFromJson(doc);
  ASSERT_EQ(r.grasps.size(), 1u);
  EXPECT_EQ(r.grasps[0].angle_index, -1);
  EXPECT_EQ(r.grasps[0].center_px, cv::Point2d(10, 20));
  EXPECT_EQ(r.grasps[0].score, kInf);
  EXPECT_EQ(r.grasps[0].R_CG(0, 1), -1.0);
  EXPECT_EQ(r.grasps[0].terms.e, kInf);  // default CostTerms
}

// Replaces one field of a valid document and expects the error to name its path.
void ExpectBadField(const std::string& pointer, const json& value, const std::string& field,
                    const std::string& detail = "") {
  json doc = ToJson(MakeResult(), Method::kDbp);
  if (value.is_discarded()) {
    doc.at(json::json_pointer(pointer).parent_pointer()).erase(json::json_pointer(pointer).back());
  } else {
    doc[json::json_pointer(pointer)] = value;
  }
  SCOPED_TRACE(pointer + " = " + value.dump());
  try {
    PlanResultFromJson(doc);
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind(field + ": ", 0), 0u) << what;
    EXPECT_NE(what.find(detail), std::string::npos) << what;
  }
}

TEST(JsonTest, MalformedDocumentsNameTheField) {
  const json erase = json(json::value_t::discarded);
  ExpectBadField("/status", erase, "status", "missing");
  ExpectBadField("/status", "maybe", "status", "\"maybe\"");
  ExpectBadField("/message", 3, "message", "string");
  ExpectBadField("/timing_ms", json::array(), "timing_ms", "object");
  ExpectBadField("/timing_ms/filter", "fast", "timing_ms.filter", "number");
  ExpectBadField("/grasps", erase, "grasps", "missing");
  ExpectBadField("/grasps", json::object(), "grasps", "array");
  ExpectBadField("/grasps/1", 5, "grasps[1]", "object");
  ExpectBadField("/grasps/0/center_px", json({1.0}), "grasps[0].center_px", "2 numbers");
  ExpectBadField("/grasps/0/center_px", json({1.0, "x"}), "grasps[0].center_px[1]", "number");
  ExpectBadField("/grasps/0/center_px", json({1.0, nullptr}), "grasps[0].center_px[1]");
  ExpectBadField("/grasps/0/cluster_id", 1.5, "grasps[0].cluster_id", "integer");
  ExpectBadField("/grasps/0/cluster_id", 1e12, "grasps[0].cluster_id", "integer");
  ExpectBadField("/grasps/0/cluster_id", 4000000000u, "grasps[0].cluster_id", "range");
  ExpectBadField("/grasps/1/angle_deg", erase, "grasps[1].angle_deg", "missing");
  ExpectBadField("/grasps/1/width_m", nullptr, "grasps[1].width_m", "number");
  ExpectBadField("/grasps/0/position_m", json({0, 0}), "grasps[0].position_m", "3 numbers");
  ExpectBadField("/grasps/0/rotation", json({{1, 0, 0}, {0, 1, 0}}), "grasps[0].rotation",
                 "3 rows");
  ExpectBadField("/grasps/0/rotation/2", json({0, 0}), "grasps[0].rotation[2]", "3 numbers");
  ExpectBadField("/grasps/1/rotation", json({{1, 0, 0}, {0, 1, 0}, {0, 0, 2}}),
                 "grasps[1].rotation", "not a rotation");
  ExpectBadField("/grasps/1/rotation", json({{1, 0, 0}, {0, 1, 0}, {0, 0, -1}}),
                 "grasps[1].rotation",
                 "not a rotation");  // a reflection
  ExpectBadField("/grasps/0/score", "low", "grasps[0].score", "number");
  ExpectBadField("/grasps/0/terms", 1, "grasps[0].terms", "object");
  ExpectBadField("/grasps/0/terms/p", json({1, 2}), "grasps[0].terms.p", "3 numbers");
  ExpectBadField("/grasps/0/terms/gmm_converged", 1, "grasps[0].terms.gmm_converged",
                 "true or false");
  try {
    PlanResultFromJson(json::array());
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("(document)"), std::string::npos) << e.what();
  }
}

TEST(JsonTest, OptionalFieldsAndWhatAMissingFieldShouldHaveBeen) {
  json doc = ToJson(MakeResult(), Method::kDbp);
  for (json& g : doc["grasps"]) {
    g.erase("cluster_id");
    g.erase("score");
  }
  const PlanResult r = PlanResultFromJson(doc);
  ASSERT_FALSE(r.grasps.empty());
  EXPECT_EQ(r.grasps[0].cluster_id, -1);
  EXPECT_EQ(r.grasps[0].score, kInf);
  const json erase = json(json::value_t::discarded);
  ExpectBadField("/grasps/0/center_px", erase, "grasps[0].center_px",
                 "missing (expected [u, v] in pixels)");
  ExpectBadField("/grasps/0/rotation", erase, "grasps[0].rotation", "missing (expected R_CG");
}

TEST(JsonTest, TheCollectingReaderListsEveryProblemInOrder) {
  json doc = ToJson(MakeResult(), Method::kDbp);
  doc["message"] = 1;
  doc["grasps"][0]["angle_deg"] = "steep";
  doc["grasps"][1].erase("width_m");
  std::vector<std::string> problems;
  PlanResultFromJson(doc, &problems);
  ASSERT_EQ(problems.size(), 3u);
  EXPECT_EQ(problems[0].rfind("message: expected a string", 0), 0u) << problems[0];
  EXPECT_EQ(problems[1].rfind("grasps[0].angle_deg: expected a number", 0), 0u) << problems[1];
  EXPECT_EQ(problems[2].rfind("grasps[1].width_m: missing", 0), 0u) << problems[2];
  // The throwing reader reports the first of them.
  try {
    PlanResultFromJson(doc);
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), problems[0]);
  }
  // A flood of problems is cut short.
  json many = {{"status", "ok"}, {"grasps", json::array()}};
  for (int i = 0; i < 200; ++i) many["grasps"].push_back(json::object());
  problems.clear();
  PlanResultFromJson(many, &problems);
  EXPECT_EQ(problems.size(), kMaxPlanJsonProblems + 1);
}

TEST(JsonTest, RealPlanRoundTrips) {
  cv::Mat depth = test::FlatDepth(160, 120, 0.8f);
  test::AddBoxTop(depth, 40, 30, 70, 90, 0.7f);
  test::AddBoxTop(depth, 100, 40, 130, 80, 0.72f);
  PlanInput input;
  input.depth_m = depth;
  input.intrinsics = test::TestIntrinsics(160, 120);
  PlannerOptions options;
  options.filter.keep_fraction = 0.3;
  const PlanResult r = Plan(input, options);
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.message;
  ASSERT_FALSE(r.grasps.empty());
  const json j = ToJson(r, options.method);
  EXPECT_EQ(j.at("image").at("width"), 160);
  EXPECT_EQ(j.at("counts").at("kept"), r.diagnostics.kept.pixels.size());
  EXPECT_EQ(j.at("timing_ms").size(), r.timing_ms.size());
  const PlanResult back = PlanResultFromJson(json::parse(j.dump()));
  ASSERT_EQ(back.grasps.size(), r.grasps.size());
  for (std::size_t i = 0; i < r.grasps.size(); ++i) ExpectSameGrasp(back.grasps[i], r.grasps[i]);
}

}  // namespace
}  // namespace dbp
