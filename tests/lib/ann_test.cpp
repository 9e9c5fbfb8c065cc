// The ANN baseline (ann.h): the model file's checks, input preparation, and Plan with
// Method::kAnn. The tests that run the network skip in a build without DBP_BUILD_ANN; the file
// checks and the "no ANN" errors run in both.
#include "dbp/ann.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "dbp/io.h"
#include "dbp/planner.h"
#include "fixture.h"

namespace dbp {
namespace {

namespace fs = std::filesystem;

std::string Bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}
void Write(const fs::path& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// Expects `f` to throw AnnModelError whose message holds every one of `parts`.
template <class F>
void ExpectModelError(F f, std::initializer_list<std::string> parts) {
  try {
    f();
    ADD_FAILURE() << "no AnnModelError";
  } catch (const AnnModelError& e) {
    for (const std::string& p : parts) EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
  }
}

// A model file written by SaveAnnModel (needs the network) or, in a build without it, none.
fs::path GoodModelFile(const std::string& name) {
  const fs::path path = test::TestTempDir("ann_test") / name;
  AnnModel model(7);
  SaveAnnModel(path.string(), model, R"({"note": "test"})");
  return path;
}

TEST(AnnLayout, HasTheDocumentedParameterCountWithinTheIssuesBudget) {
  int64_t n = 0;
  for (const AnnTensorInfo& t : AnnTensorLayout()) {
    int64_t k = 1;
    for (int64_t d : t.shape) k *= d;
    n += k;
  }
  // docs/ann.md: e1 528 + e2 4640 + e3-e5 3 x 9248 + d1 9232 + d2 528 + head 68.
  EXPECT_EQ(n, 42740);
  EXPECT_LE(n, 100000);
  EXPECT_EQ(AnnTensorLayout().front().name, "e1.weight");
}

TEST(AnnOptions, DefaultsAreValidAndBadFieldsAreNamed) {
  EXPECT_NO_THROW(AnnOptions().Validate());
  AnnOptions o;
  o.min_quality = 1.0;
  EXPECT_THROW(o.Validate(), std::invalid_argument);
  try {
    o.Validate();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ann.min_quality"), std::string::npos);
  }
  o = AnnOptions();
  o.min_opening_m = 0.1;  // above max_opening_m
  EXPECT_THROW(o.Validate(), std::invalid_argument);
}

TEST(AnnInput, HeightIsAboveTheMedianAndZeroOutsideTheWorkspace) {
  cv::Mat depth = test::FlatDepth(40, 24, 0.8f);
  test::AddBoxTop(depth, 0, 0, 10, 10, 0.75f);  // 5 cm above the floor
  depth.at<float>(20, 30) = 0.0f;               // no reading
  Workspace ws;
  ws.roi = cv::Rect(0, 0, 36, 24);
  const AnnInput in = PrepareAnnInput(depth, ws);
  EXPECT_EQ(in.height.rows, 32);  // padded to 16
  EXPECT_EQ(in.height.cols, 48);
  EXPECT_FLOAT_EQ(in.reference_depth_m, 0.8f);
  EXPECT_NEAR(in.height.at<float>(5, 5), 0.5f, 1e-5);  // 0.05 m / 0.1 m
  EXPECT_EQ(in.valid.at<float>(5, 5), 1.0f);
  EXPECT_EQ(in.valid.at<float>(20, 30), 0.0f);
  EXPECT_EQ(in.valid.at<float>(5, 38), 0.0f);  // outside the ROI
  EXPECT_EQ(in.height.at<float>(5, 38), 0.0f);
  EXPECT_EQ(in.valid.at<float>(28, 5), 0.0f);  // padding
  EXPECT_EQ(in.num_valid, 36 * 24 - 1);
}

TEST(AnnModelFile, MissingFileIsNamed) {
  const std::string path = (test::TestTempDir("ann_test") / "no_such_model.dbpann").string();
  ExpectModelError([&] { ReadAnnModelInfo(path); }, {path, "dbp-ann-v1"});
  if (AnnAvailable()) ExpectModelError([&] { LoadAnnModel(path); }, {path});
}

TEST(AnnModelFile, ForeignFileIsRefusedByName) {
  const fs::path path = test::TestTempDir("ann_test") / "foreign.pt";
  Write(path, std::string("PK\x03\x04", 4) + "archive/data.pkl not a dbp model");
  ExpectModelError([&] { ReadAnnModelInfo(path.string()); }, {path.string(), "not a DBP ANN model"});
  const fs::path tiny = test::TestTempDir("ann_test") / "tiny.dbpann";
  Write(tiny, "DBPA");  // a prefix of the magic: truncated, not foreign
  ExpectModelError([&] { ReadAnnModelInfo(tiny.string()); }, {tiny.string(), "truncated"});
}

fs::path ShippedModel() { return test::FixturesDir() / "models" / "ann-v1.dbpann"; }

TEST(ShippedModel, HeaderAndRecordAreReadableInEveryBuild) {
  const nlohmann::json info = nlohmann::json::parse(ReadAnnModelInfo(ShippedModel().string()));
  // fixtures/models/README.md: how it was made.
  EXPECT_EQ(info.at("seed"), 1);
  EXPECT_EQ(info.at("frames"), 800);
  EXPECT_EQ(info.at("threads"), 2);
  EXPECT_NE(info.at("command").get<std::string>().find("dbp-train"), std::string::npos);
  EXPECT_GT(info.at("final_losses").at("total").get<double>(), 0.0);
}

class AnnNetwork : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!AnnAvailable()) GTEST_SKIP() << "built without DBP_BUILD_ANN";
  }
};

TEST_F(AnnNetwork, SaveThenLoadGivesTheSameWeightsBitForBit) {
  const fs::path path = GoodModelFile("good.dbpann");
  const AnnModel original(7);
  const std::shared_ptr<const AnnModel> loaded = LoadAnnModel(path.string());
  EXPECT_EQ(loaded->ParameterCount(), 42740);
  const std::vector<float> a = original.Weights(), b = loaded->Weights();
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(0, std::memcmp(a.data(), b.data(), a.size() * sizeof(float)));
  EXPECT_NE(ReadAnnModelInfo(path.string()).find("\"note\""), std::string::npos);
  // A different seed gives different weights (the seed is used).
  EXPECT_NE(AnnModel(8).Weights(), a);
}

TEST_F(AnnNetwork, TruncatedFileIsRefusedByName) {
  const std::string good = Bytes(GoodModelFile("to_truncate.dbpann"));
  const fs::path path = test::TestTempDir("ann_test") / "truncated.dbpann";
  for (std::size_t keep : {std::size_t{10}, std::size_t{100}, good.size() / 2, good.size() - 1}) {
    Write(path, good.substr(0, keep));
    ExpectModelError([&] { LoadAnnModel(path.string()); }, {path.string(), "truncated"});
  }
  Write(path, good + "x");
  ExpectModelError([&] { LoadAnnModel(path.string()); }, {path.string(), "unexpected bytes"});
}

TEST_F(AnnNetwork, DamagedWeightsFailTheChecksum) {
  std::string bytes = Bytes(GoodModelFile("to_damage.dbpann"));
  bytes[bytes.size() - 100] ^= 0x01;
  const fs::path path = test::TestTempDir("ann_test") / "damaged.dbpann";
  Write(path, bytes);
  ExpectModelError([&] { LoadAnnModel(path.string()); }, {path.string(), "checksum"});
}

TEST_F(AnnNetwork, WrongShapesAndArchitectureAreNamed) {
  const std::string good = Bytes(GoodModelFile("to_reshape.dbpann"));
  const auto replaced = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const std::size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    s.replace(at, from.size(), to);
    return s;
  };
  const fs::path path = test::TestTempDir("ann_test") / "reshaped.dbpann";
  // e2's weight as [16, 32, 3, 3]: same header length, a shape of another network.
  const std::string e2 = R"("name":"e2.weight","shape":[32,16,3,3])";
  Write(path, replaced(e2, R"("name":"e2.weight","shape":[16,32,3,3])"));
  ExpectModelError([&] { LoadAnnModel(path.string()); },
                   {path.string(), "e2.weight", "[16, 32, 3, 3]", "expects [32, 16, 3, 3]"});
  Write(path, replaced("dbp-ann-v1", "dbp-ann-v9"));
  ExpectModelError([&] { LoadAnnModel(path.string()); }, {path.string(), "dbp-ann-v9"});
}

// A network whose output ignores the image: only the head's biases are set.
std::shared_ptr<const AnnModel> ConstantModel(float quality_logit, float cos2, float sin2,
                                              float width) {
  AnnModel model(1);
  std::vector<float> w(static_cast<std::size_t>(model.ParameterCount()), 0.0f);
  // The head's bias is the last tensor: quality, cos 2θ, sin 2θ, width.
  const float bias[4] = {quality_logit, cos2, sin2, width};
  for (int i = 0; i < 4; ++i) w[w.size() - 4 + i] = bias[i];
  model.SetWeights(w);
  return std::make_shared<const AnnModel>(std::move(model));
}

TEST_F(AnnNetwork, PlanTurnsTheBestCellIntoAGrasp) {
  PlanInput in;
  in.depth_m = test::FlatDepth(640, 480, 0.8f);
  test::AddBoxTop(in.depth_m, 200, 160, 280, 240, 0.75f);
  in.intrinsics = test::TestIntrinsics(640, 480);
  in.workspace.roi = cv::Rect(220, 180, 40, 40);  // on the box top
  PlannerOptions options;
  options.method = Method::kAnn;
  // cos 2θ = 0, sin 2θ = 1: θ = 45 degrees; width 0.5 x 85 mm.
  options.ann.model = ConstantModel(3.0f, 0.0f, 1.0f, 0.5f);
  options.ann.max_grasps = 3;
  const PlanResult r = Plan(in, options);
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.message;
  ASSERT_EQ(r.grasps.size(), 3u);
  const Grasp& g = r.grasps.front();
  // Every cell scores the same: the first cell of the ROI in row-major order, (220..223, 180..183).
  EXPECT_DOUBLE_EQ(g.center_px.x, 221.5);
  EXPECT_DOUBLE_EQ(g.center_px.y, 181.5);
  EXPECT_NEAR(g.angle_deg, 45.0, 1e-4);
  EXPECT_NEAR(g.width_m, 0.0425, 1e-6);
  EXPECT_NEAR(g.reach_depth_m, 0.77, 1e-6);  // the box top + ann.grip_depth_m
  EXPECT_NEAR(g.width_px, in.intrinsics.fx * 0.0425 / 0.75, 1e-3);
  EXPECT_NEAR(g.score, 1.0 - 1.0 / (1.0 + std::exp(-3.0)), 1e-6);
  EXPECT_NEAR(g.p_CG.z(), 0.77, 1e-6);
  for (const Grasp& other : r.grasps) EXPECT_TRUE(in.workspace.roi->contains(other.center_px));
  for (std::size_t i = 1; i < r.grasps.size(); ++i) {
    EXPECT_GE(cv::norm(r.grasps[i].center_px - r.grasps[0].center_px), options.ann.separation_px);
  }
  EXPECT_GT(r.timing_ms.at("ann_network"), 0.0);
}

// A 64 x 48 frame of an empty floor 0.8 m away.
PlanInput FlatFloor() {
  PlanInput in;
  in.depth_m = test::FlatDepth(64, 48, 0.8f);
  in.intrinsics = test::TestIntrinsics(64, 48);
  return in;
}

TEST_F(AnnNetwork, LowQualityEverywhereIsNoGraspWithTheReason) {
  const PlanInput in = FlatFloor();
  PlannerOptions options;
  options.method = Method::kAnn;
  options.ann.model = ConstantModel(-6.0f, 1.0f, 0.0f, 0.5f);
  const PlanResult r = Plan(in, options);
  EXPECT_EQ(r.status, PlanStatus::kNoGrasp);
  EXPECT_NE(r.message.find("ann.min_quality"), std::string::npos) << r.message;
}

TEST_F(AnnNetwork, ShippedModelLoadsAndGraspsAnObjectOfASimFrame) {
  const std::shared_ptr<const AnnModel> model = LoadAnnModel(ShippedModel().string());
  EXPECT_EQ(model->ParameterCount(), 42740);
  // A flat table 0.85 m away with a 40 x 60 mm box top 30 mm above it: the best cell lies on it.
  PlanInput in;
  in.depth_m = test::FlatDepth(640, 480, 0.85f);
  test::AddBoxTop(in.depth_m, 300, 220, 330, 262, 0.82f);
  in.intrinsics = test::TestIntrinsics(640, 480);
  PlannerOptions options;
  options.method = Method::kAnn;
  options.ann.model = model;
  const PlanResult r = Plan(in, options);
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.message;
  const Grasp& g = r.grasps.front();
  EXPECT_TRUE(cv::Rect(300, 220, 30, 42).contains(g.center_px)) << g.center_px;
  EXPECT_NEAR(g.reach_depth_m, 0.84, 1e-6);
}

TEST(AnnPlan, WithoutAModelOrWithoutTheBuildOptionTheErrorSaysSo) {
  const PlanInput in = FlatFloor();
  PlannerOptions options;
  options.method = Method::kAnn;
  EXPECT_EQ(ParseMethod("ann"), Method::kAnn);
  EXPECT_STREQ(ToString(Method::kAnn), "ann");
  try {
    Plan(in, options);
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    const std::string expected = AnnAvailable() ? "ann.model" : "this build has no ANN";
    EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
  }
  if (!AnnAvailable()) {
    EXPECT_THROW(AnnModel(1), std::invalid_argument);
    EXPECT_THROW(LoadAnnModel("any.dbpann"), std::invalid_argument);
  }
}

}  // namespace
}  // namespace dbp
