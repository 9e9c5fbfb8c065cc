// ANN training data from the world (sim/dataset.h) and the oracle's grasp list it labels with.
#include "dbp/sim/dataset.h"

#include <filesystem>

#include <gtest/gtest.h>

#include "dbp/sim/oracle.h"
#include "dbp/sim/round.h"
#include "dbp/sim/scenario.h"
#include "dbp/sim/world.h"
#include "fixture.h"

namespace dbp::sim {
namespace {

namespace fs = std::filesystem;

std::string TrainTable() {
  return (test::FixturesDir() / "scenarios" / "ann" / "train-table.yaml").string();
}

TEST(OracleAntipodalGrasps, StartWithThePlannedGraspOfTheSameObject) {
  const Scene scene = BuildScene(LoadScenario(TrainTable()), 3);
  World world(scene);
  world.Populate(3);
  Oracle oracle(scene, SceneGripper(scene), OracleOptionsFor(TrialOptions()));
  const PlanResult plan = oracle.Plan(world, PlanInput());
  ASSERT_EQ(plan.status, PlanStatus::kOk) << plan.message;
  const std::vector<Grasp> all = oracle.AntipodalGrasps(world, 5);
  ASSERT_FALSE(all.empty());
  const Grasp& chosen = plan.grasps.front();
  const auto first = std::find_if(all.begin(), all.end(),
                                  [&](const Grasp& g) { return g.cluster_id == chosen.cluster_id; });
  ASSERT_NE(first, all.end());
  EXPECT_NEAR(first->center_px.x, chosen.center_px.x, 1e-9);
  EXPECT_NEAR(first->center_px.y, chosen.center_px.y, 1e-9);
  EXPECT_NEAR(first->angle_deg, chosen.angle_deg, 1e-9);
  EXPECT_NEAR(first->reach_depth_m, chosen.reach_depth_m, 1e-9);
  std::map<int, int> per_object;
  for (const Grasp& g : all) {
    EXPECT_LE(++per_object[g.cluster_id], 5);
    EXPECT_TRUE(world.IsPresent(g.cluster_id));
  }
  EXPECT_GT(per_object.size(), 3u);  // most of the 20 objects on a table have one
  EXPECT_THROW(oracle.AntipodalGrasps(world, 0), std::invalid_argument);
}

TEST(AnnDatasetFromTheWorld, WritesCleanAndNoisyFramesWithLabelsOnTheObjects) {
  DatasetOptions o;
  o.scenario = TrainTable();
  o.seeds = {1, 1};
  o.frames_per_seed = 2;
  o.noise = "gaussian";
  o.max_grasps_per_object = 3;
  o.out_dir = (test::TempDir("sim_dataset_test_write") / "train").string();
  fs::remove_all(o.out_dir);
  int calls = 0;
  const DatasetReport r = MakeAnnDataset(o, [&](uint64_t done, uint64_t total, const DatasetReport&) {
    ++calls;
    EXPECT_EQ(total, 1u);
    EXPECT_EQ(done, 1u);
  });
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(r.samples, 4);
  EXPECT_GT(r.grasps, 10);
  const AnnDataset d = LoadAnnDataset(o.out_dir);
  ASSERT_EQ(d.samples.size(), 4u);
  EXPECT_EQ(d.samples[0].name, "ann-train-table_s1_f0_clean");
  EXPECT_EQ(d.samples[1].meta.at("noise"), "gaussian");
  // The noisy copy differs from the clean frame; the labels are the same.
  EXPECT_GT(cv::norm(d.samples[0].depth_m, d.samples[1].depth_m, cv::NORM_INF), 1e-4);
  EXPECT_EQ(cv::norm(d.samples[0].labels.quality, d.samples[1].labels.quality, cv::NORM_INF), 0.0);
  // Grasp cells lie on objects, above the table (0.85 m from the camera), but for the edges of
  // the rectangles across thin objects (a 18 mm marker is narrower than the 3 cells drawn).
  const AnnSample& s = d.samples[0];
  int marked = 0, on_objects = 0;
  for (int r0 = 0; r0 < s.labels.quality.rows; ++r0) {
    for (int c0 = 0; c0 < s.labels.quality.cols; ++c0) {
      if (s.labels.quality.at<float>(r0, c0) == 0.0f) continue;
      ++marked;
      const float z = s.depth_m.at<float>(std::min(r0 * 4 + 2, s.depth_m.rows - 1),
                                          std::min(c0 * 4 + 2, s.depth_m.cols - 1));
      on_objects += z < 0.85f - 0.005f;
    }
  }
  EXPECT_GT(marked, 20);
  EXPECT_GT(on_objects, 0.9 * marked) << on_objects << " of " << marked;
}

TEST(AnnDatasetFromTheWorld, RefusesHeldOutObjectsByName) {
  DatasetOptions o;
  o.scenario = "cosmetics";
  o.out_dir = (test::TempDir("sim_dataset_test_refused") / "refused").string();
  try {
    MakeAnnDataset(o);
    ADD_FAILURE() << "accepted held-out objects";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'cosmetic'"), std::string::npos) << e.what();
  }
  o.frames_per_seed = 0;
  EXPECT_THROW(MakeAnnDataset(o), std::invalid_argument);
}

}  // namespace
}  // namespace dbp::sim
