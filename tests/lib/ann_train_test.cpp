// Training of the ANN baseline (ann_train.h): determinism and that it learns a trivial task.
// Built only with DBP_BUILD_ANN.
#include "dbp/ann_train.h"

#include <cstring>
#include <random>

#include <gtest/gtest.h>

#include "fixture.h"

namespace dbp {
namespace {

// Frames of 64 x 64 px with one oblong box top 5 cm above the floor, lying along u or v, and the
// grasp across it (closing along its short side), at positions from a seeded generator.
AnnDataset TinyDataset(int n) {
  AnnDataset d;
  d.width = d.height = 64;
  std::mt19937_64 rng(11);
  for (int i = 0; i < n; ++i) {
    AnnSample s;
    s.name = "f" + std::to_string(i);
    s.depth_m = test::FlatDepth(64, 64, 0.8f);
    const int u = 16 + static_cast<int>(rng() % 24), v = 16 + static_cast<int>(rng() % 24);
    const bool along_u = i % 2 == 0;
    const int hu = along_u ? 10 : 4, hv = along_u ? 4 : 10;
    test::AddBoxTop(s.depth_m, u - hu, v - hv, u + hu, v + hv, 0.75f);
    s.labels = DrawAnnLabels(64, 64, {{{u - 0.5, v - 0.5}, along_u ? 90.0 : 0.0, 24.0, 0.03}});
    d.samples.push_back(s);
  }
  return d;
}

AnnTrainOptions Quick(uint64_t seed, int steps) {
  AnnTrainOptions o;
  o.seed = seed;
  o.steps = steps;
  o.batch = 4;
  o.crop_px = 32;
  o.log_every = 5;
  o.threads = 2;
  return o;
}

bool SameBits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

TEST(AnnTrain, TheSameSeedGivesTheSameWeightsBitForBit) {
  const AnnDataset data = TinyDataset(6);
  for (int threads : {1, 2}) {
    AnnTrainOptions o = Quick(5, 20);
    o.threads = threads;
    const AnnTrainResult a = TrainAnn(data, o), b = TrainAnn(data, o);
    EXPECT_TRUE(SameBits(a.model.Weights(), b.model.Weights())) << threads << " threads";
    ASSERT_EQ(a.curve.size(), 4u);
    EXPECT_EQ(a.curve.back().total, b.curve.back().total);
    // Training moved the weights away from the initial ones of the seed.
    EXPECT_FALSE(SameBits(a.model.Weights(), AnnModel(5).Weights()));
  }
  const AnnTrainResult other = TrainAnn(data, Quick(6, 20));
  EXPECT_FALSE(SameBits(other.model.Weights(), TrainAnn(data, Quick(5, 20)).model.Weights()));
}

TEST(AnnTrain, LearnsWhereTheBoxIs) {
  const AnnDataset data = TinyDataset(8);
  AnnTrainOptions o = Quick(3, 300);
  o.crop_px = 64;
  o.log_every = 50;
  const AnnTrainResult r = TrainAnn(data, o);
  ASSERT_GE(r.curve.size(), 2u);
  // Measured (seed 3): quality 0.44 -> 0.12, angle 1.05 -> 0.73, total 1.50 -> 0.85.
  EXPECT_LT(r.curve.back().quality, 0.5 * r.curve.front().quality);
  EXPECT_LT(r.curve.back().angle, r.curve.front().angle);
  EXPECT_LT(r.curve.back().total, r.curve.front().total);
  // The network rates the labelled box above the empty floor on a frame it trained on.
  const AnnSample& s = data.samples[0];
  const AnnMaps maps = r.model.Predict(PrepareAnnInput(s.depth_m, Workspace()));
  cv::Point best;
  cv::minMaxLoc(maps.quality, nullptr, nullptr, nullptr, &best);
  EXPECT_GT(s.labels.quality.at<float>(best), 0.0f) << "best cell " << best;
}

TEST(AnnTrain, BadOptionsAndDataAreNamed) {
  AnnTrainOptions o = Quick(1, 1);
  o.crop_px = 40;
  EXPECT_THROW(o.Validate(), std::invalid_argument);
  o = Quick(1, 1);
  EXPECT_THROW(TrainAnn(AnnDataset(), o), std::invalid_argument);
  o.crop_px = 128;  // larger than the 64 px frames
  try {
    TrainAnn(TinyDataset(1), o);
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("crop_px"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace dbp
