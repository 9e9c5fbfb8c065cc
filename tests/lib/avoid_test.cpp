// Failure memory in the library: PlanInput::avoid. Every built-in planner skips the grasps whose
// point lies in a place to avoid and proposes its next best; when all are avoided it says so.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "dbp/io.h"
#include "dbp/planner.h"
#include "fixture.h"

namespace dbp {
namespace {

using test::AddBoxTop;
using test::FlatDepth;
using test::TestIntrinsics;

constexpr int kW = 640, kH = 480;

// Two box lids on a floor 15 cm below: A (left, 40 mm higher) and B (right), 150 px apart.
PlanInput TwoBoxes() {
  cv::Mat depth = FlatDepth(kW, kH, 0.55f);
  AddBoxTop(depth, 150, 180, 224, 300, 0.36f);  // A: 74 x 120 px
  AddBoxTop(depth, 380, 180, 454, 300, 0.40f);  // B
  PlanInput in;
  in.depth_m = depth;
  in.intrinsics = TestIntrinsics(kW, kH);
  return in;
}

PlannerOptions Options(Method method) {
  PlannerOptions o;
  o.method = method;
  o.filter.keep_fraction = 2.0 * 74 * 120 / (kW * kH);  // both lids, nothing of the floor
  o.seed = 7;
  return o;
}

double Lateral(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::hypot(a.x() - b.x(), a.y() - b.y());
}

class AvoidPlaces : public ::testing::TestWithParam<Method> {};

INSTANTIATE_TEST_SUITE_P(Methods, AvoidPlaces,
                         ::testing::Values(Method::kDbp, Method::kPca, Method::kRandom),
                         [](const auto& info) { return std::string(ToString(info.param)); });

TEST_P(AvoidPlaces, TheNextPlanGraspsElsewhere) {
  PlanInput in = TwoBoxes();
  const PlanResult first = Plan(in, Options(GetParam()));
  ASSERT_EQ(first.status, PlanStatus::kOk) << first.message;
  const Grasp& g0 = first.grasps.front();
  ASSERT_EQ(first.grasps.size(), 2u);  // one per lid

  in.avoid.push_back({g0.p_CG, 0.02});
  const PlanResult second = Plan(in, Options(GetParam()));
  ASSERT_EQ(second.status, PlanStatus::kOk) << second.message;
  ASSERT_EQ(second.grasps.size(), 1u);
  const Grasp& g1 = second.grasps.front();
  EXPECT_NE(g1.cluster_id, g0.cluster_id);
  // The lids' centres are 150 px apart, about 0.1 m at 0.4 m: far outside the 2 cm place.
  EXPECT_GT(Lateral(g1.p_CG, g0.p_CG), 0.05);
  // The grasp it proposes now is the one it ranked second before.
  EXPECT_EQ(g1.cluster_id, first.grasps[1].cluster_id);
  EXPECT_NEAR(g1.center_px.x, first.grasps[1].center_px.x, 1e-9);
}

TEST_P(AvoidPlaces, EveryGraspAvoidedIsNoGraspWithTheReason) {
  PlanInput in = TwoBoxes();
  const PlanResult first = Plan(in, Options(GetParam()));
  ASSERT_EQ(first.status, PlanStatus::kOk) << first.message;
  for (const Grasp& g : first.grasps) in.avoid.push_back({g.p_CG, 0.03});
  const PlanResult r = Plan(in, Options(GetParam()));
  EXPECT_EQ(r.status, PlanStatus::kNoGrasp);
  EXPECT_TRUE(r.grasps.empty());
  EXPECT_NE(r.message.find("places to avoid"), std::string::npos) << r.message;
}

TEST_P(AvoidPlaces, AFarPlaceChangesNothing) {
  PlanInput in = TwoBoxes();
  const PlanResult first = Plan(in, Options(GetParam()));
  ASSERT_EQ(first.status, PlanStatus::kOk);
  in.avoid.push_back({Eigen::Vector3d(5.0, 5.0, 0.4), 0.05});
  const PlanResult again = Plan(in, Options(GetParam()));
  ASSERT_EQ(again.status, PlanStatus::kOk);
  ASSERT_EQ(again.grasps.size(), first.grasps.size());
  for (std::size_t i = 0; i < first.grasps.size(); ++i) {
    EXPECT_EQ(again.grasps[i].cluster_id, first.grasps[i].cluster_id);
    EXPECT_EQ(again.grasps[i].angle_deg, first.grasps[i].angle_deg);
  }
}

TEST(AvoidPlace, InsideMeansLaterallyCloserThanTheRadius) {
  const std::vector<AvoidPlace> avoid = {{Eigen::Vector3d(0.1, 0.0, 0.5), 0.02}};
  EXPECT_TRUE(InAvoidPlace(avoid, Eigen::Vector3d(0.11, 0.0, 0.9)));  // depth is ignored
  EXPECT_TRUE(InAvoidPlace(avoid, Eigen::Vector3d(0.1, 0.0199, 0.5)));
  EXPECT_FALSE(InAvoidPlace(avoid, Eigen::Vector3d(0.1, 0.0201, 0.5)));
  EXPECT_FALSE(InAvoidPlace({}, Eigen::Vector3d(0.1, 0.0, 0.5)));
}

TEST(AvoidPlace, BadPlacesAreRefusedByName) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  PlanInput in = TwoBoxes();
  const auto message = [&](const AvoidPlace& a) {
    in.avoid = {{Eigen::Vector3d(0.0, 0.0, 0.5), 0.02}, a};
    try {
      Plan(in, Options(Method::kDbp));
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message({Eigen::Vector3d(nan, 0.0, 0.5), 0.02}).find("avoid[1].p_C"),
            std::string::npos);
  EXPECT_NE(message({Eigen::Vector3d(0.0, 0.0, 0.5), 0.0}).find("avoid[1].radius_m"),
            std::string::npos);
  EXPECT_NE(message({Eigen::Vector3d(0.0, 0.0, 0.5), nan}).find("avoid[1].radius_m"),
            std::string::npos);
  EXPECT_NE(message({Eigen::Vector3d(0.0, 0.0, 0.5), 2.0}).find("got 2"), std::string::npos);
}

// The {avoid} file of external planners: written and read back exactly; bad files named.
class AvoidFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("dbp_avoid_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Write(const std::string& text) {
    const std::string path = (dir_ / "avoid.json").string();
    std::ofstream(path) << text;
    return path;
  }
  std::string Error(const std::string& text) {
    try {
      LoadAvoidPlaces(Write(text));
    } catch (const IoError& e) {
      return e.what();
    }
    return "no error";
  }
  std::filesystem::path dir_;
};

TEST_F(AvoidFile, RoundTripsExactly) {
  const std::vector<AvoidPlace> places = {{Eigen::Vector3d(0.1 / 3, -0.2, 0.7680000495910645), 0.02},
                                          {Eigen::Vector3d(-1e-3, 0.0, 0.5), 0.5}};
  const std::string path = (dir_ / "out.json").string();
  SaveAvoidPlaces(path, places);
  const std::vector<AvoidPlace> back = LoadAvoidPlaces(path);
  ASSERT_EQ(back.size(), places.size());
  for (std::size_t i = 0; i < places.size(); ++i) {
    EXPECT_EQ(back[i].p_C, places[i].p_C);
    EXPECT_EQ(back[i].radius_m, places[i].radius_m);
  }
  SaveAvoidPlaces(path, {});
  EXPECT_TRUE(LoadAvoidPlaces(path).empty());
}

TEST_F(AvoidFile, BadFilesAreRefusedNamingTheFileAndField) {
  const std::string path = (dir_ / "avoid.json").string();
  const std::string bad_json = Error("{\"places\": [");
  EXPECT_NE(bad_json.find(path), std::string::npos) << bad_json;
  EXPECT_NE(bad_json.find("invalid JSON"), std::string::npos) << bad_json;
  EXPECT_NE(Error("[]").find("expected a JSON object"), std::string::npos);
  EXPECT_NE(Error("{}").find("missing key 'places'"), std::string::npos);
  EXPECT_NE(Error("{\"frame\": \"world\", \"places\": []}").find("frame"), std::string::npos);
  EXPECT_NE(Error("{\"places\": [{\"p_C_m\": [0, 0], \"radius_m\": 0.02}]}")
                .find("places[0].p_C_m"),
            std::string::npos);
  EXPECT_NE(Error("{\"places\": [{\"p_C_m\": [0, 0, 1]}]}").find("places[0].radius_m"),
            std::string::npos);
  const std::string zero = Error(
      "{\"places\": [{\"p_C_m\": [0, 0, 1], \"radius_m\": 0.1}, {\"p_C_m\": [0, 0, 1], "
      "\"radius_m\": 0}]}");
  EXPECT_NE(zero.find("places[1].radius_m"), std::string::npos) << zero;
  EXPECT_NE(Error("").find(path), std::string::npos);
}

}  // namespace
}  // namespace dbp
