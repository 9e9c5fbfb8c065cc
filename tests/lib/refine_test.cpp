#include "dbp/refine.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

namespace dbp {
namespace {

constexpr double kFx = 600.0;

// A region at 0.6 m so that 1 px = 1 mm exactly (fx / depth = 1000 px/m).
Region RegionAt(int id, double median_m = 0.6) {
  Region r;
  r.id = id;
  r.median_depth_m = median_m;
  r.min_depth_m = median_m - 0.01;
  r.max_depth_m = median_m + 0.02;
  r.bbox = cv::Rect(0, 0, 30, 30);
  return r;
}

cv::Mat Labels(int w, int h) { return cv::Mat(h, w, CV_32SC1, cv::Scalar(-1)); }

TEST(ModifyGrasp, ShrinksToClusterExtentPlusMarginAndRecentres) {
  cv::Mat labels = Labels(200, 100);
  labels(cv::Rect(80, 40, 30, 20)).setTo(7);  // u in [80, 109], v in [40, 59]
  const Region region = RegionAt(7);
  ModifierOptions opt;  // margin 10 mm = 10 px here
  const ModifiedGrasp m = ModifyGrasp(labels, region, {90.0, 50.0}, 0.0, kFx, opt);
  EXPECT_DOUBLE_EQ(m.extent_px, 30.0);
  EXPECT_NEAR(m.width_px, 40.0, 1e-9);
  EXPECT_NEAR(m.width_m, 0.040, 1e-12);
  EXPECT_NEAR(m.center_px.x, 94.5, 1e-9);  // middle of pixels 80..109
  EXPECT_NEAR(m.center_px.y, 50.0, 1e-9);
  EXPECT_FALSE(m.clamped);
}

TEST(ModifyGrasp, VerticalLineMeasuresTheOtherSide) {
  cv::Mat labels = Labels(200, 100);
  labels(cv::Rect(80, 40, 30, 20)).setTo(7);
  const ModifiedGrasp m = ModifyGrasp(labels, RegionAt(7), {95.0, 45.0}, 90.0, kFx, {});
  EXPECT_DOUBLE_EQ(m.extent_px, 20.0);
  EXPECT_NEAR(m.center_px.y, 49.5, 1e-9);
  EXPECT_NEAR(m.center_px.x, 95.0, 1e-9);
}

TEST(ModifyGrasp, IgnoresOtherClustersOnTheLine) {
  cv::Mat labels = Labels(200, 100);
  labels(cv::Rect(80, 40, 30, 20)).setTo(7);
  labels(cv::Rect(110, 40, 20, 20)).setTo(8);  // touching neighbour
  const ModifiedGrasp m = ModifyGrasp(labels, RegionAt(7), {95.0, 50.0}, 0.0, kFx, {});
  EXPECT_DOUBLE_EQ(m.extent_px, 30.0);
}

TEST(ModifyGrasp, ClampsToMaximumOpening) {
  cv::Mat labels = Labels(300, 60);
  labels(cv::Rect(10, 20, 280, 20)).setTo(1);  // 280 mm long along u
  const ModifiedGrasp m = ModifyGrasp(labels, RegionAt(1), {150.0, 30.0}, 0.0, kFx, {});
  EXPECT_TRUE(m.clamped);
  EXPECT_NEAR(m.width_m, 0.085, 1e-12);
  EXPECT_NEAR(m.width_px, 85.0, 1e-9);
}

TEST(ModifyGrasp, FixedWidthKeepsTheWidthButMovesTheCentre) {
  cv::Mat labels = Labels(200, 100);
  labels(cv::Rect(80, 40, 30, 20)).setTo(7);
  ModifierOptions opt;
  opt.fixed_width_m = 0.06;
  const ModifiedGrasp m = ModifyGrasp(labels, RegionAt(7), {90.0, 50.0}, 0.0, kFx, opt);
  EXPECT_NEAR(m.width_m, 0.06, 1e-12);
  EXPECT_NEAR(m.center_px.x, 94.5, 1e-9);
}

TEST(ModifyGrasp, NoClusterPixelOnTheLineKeepsCentreAndCandidateWidth) {
  cv::Mat labels = Labels(200, 100);
  Region region = RegionAt(3);
  region.bbox = cv::Rect(0, 0, 25, 40);
  const ModifiedGrasp m = ModifyGrasp(labels, region, {50.0, 50.0}, 30.0, kFx, {});
  EXPECT_DOUBLE_EQ(m.extent_px, 25.0);
  EXPECT_NEAR(m.width_px, 35.0, 1e-9);
  EXPECT_DOUBLE_EQ(m.center_px.x, 50.0);
}

TEST(ModifyGrasp, DiagonalLine) {
  cv::Mat labels = Labels(200, 200);
  labels(cv::Rect(90, 90, 21, 21)).setTo(2);  // square centred at (100, 100)
  const ModifiedGrasp m = ModifyGrasp(labels, RegionAt(2), {100.0, 100.0}, 45.0, kFx, {});
  // The diagonal of a 21 px square is about 21 * sqrt(2) = 29.7 px.
  EXPECT_NEAR(m.extent_px, 29.7, 1.5);
  EXPECT_NEAR(m.center_px.x, 100.0, 0.5);
  EXPECT_NEAR(m.center_px.y, 100.0, 0.5);
}

TEST(ModifyGrasp, RejectsBadInput) {
  const Region region = RegionAt(0);
  EXPECT_THROW(ModifyGrasp(cv::Mat(), region, {0, 0}, 0.0, kFx, {}), std::invalid_argument);
  EXPECT_THROW(ModifyGrasp(cv::Mat(10, 10, CV_8UC1), region, {0, 0}, 0.0, kFx, {}),
               std::invalid_argument);
  EXPECT_THROW(ModifyGrasp(Labels(10, 10), region, {0, 0}, 0.0, -1.0, {}), std::invalid_argument);
  Region bad = region;
  bad.median_depth_m = std::nan("");
  EXPECT_THROW(ModifyGrasp(Labels(10, 10), bad, {0, 0}, 0.0, kFx, {}), std::invalid_argument);
}

TEST(ModifierOptions, DefaultsAreValidAndBadValuesNameTheField) {
  EXPECT_NO_THROW(ModifierOptions().Validate());
  ModifierOptions o;
  o.margin_m = -0.001;
  try {
    o.Validate();
    FAIL() << "negative margin accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("modifier.margin_m"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("-0.001"), std::string::npos) << e.what();
  }
  o = ModifierOptions();
  o.fixed_width_m = 0.2;
  EXPECT_THROW(o.Validate(), std::invalid_argument);
  o = ModifierOptions();
  o.max_opening_m = std::nan("");
  EXPECT_THROW(o.Validate(), std::invalid_argument);
}

TEST(ReachDepth, FollowsEquationSix) {
  Region r = RegionAt(0);
  r.min_depth_m = 0.50;
  r.max_depth_m = 0.56;
  EXPECT_NEAR(ReachDepth(r, {}), 0.56 + 0.5 * 0.06, 1e-12);
  ReachOptions k1;
  k1.k = 1.0;
  EXPECT_NEAR(ReachDepth(r, k1), 0.62, 1e-12);
  ReachOptions k0;
  k0.k = 0.0;
  EXPECT_NEAR(ReachDepth(r, k0), 0.56, 1e-12);
}

TEST(ReachDepth, MinimumGripDepthFloorsAFlatTop) {
  Region r = RegionAt(0);
  r.min_depth_m = r.max_depth_m = 0.60;  // a flat lid kept whole: eq. 6 gives the lid itself
  EXPECT_NEAR(ReachDepth(r, {}), 0.60, 1e-12);
  ReachOptions o;
  o.min_grip_depth_m = 0.02;
  EXPECT_NEAR(ReachDepth(r, o), 0.62, 1e-12);
  r.max_depth_m = 0.66;  // eq. 6 already deeper than the floor: the floor does nothing
  EXPECT_NEAR(ReachDepth(r, o), 0.66 + 0.5 * 0.06, 1e-12);
}

TEST(ReachDepth, MaximumGripDepthCapsEq6BelowTheTop) {
  Region r = RegionAt(0);
  r.min_depth_m = 0.40;  // a tall object's top ...
  r.max_depth_m = 0.60;  // ... and its side wall down to 0.6 m in the same cluster
  ReachOptions o;
  EXPECT_NEAR(ReachDepth(r, o), 0.60 + 0.5 * 0.20, 1e-12);  // eq. 6: 30 cm below the top
  o.max_grip_depth_m = 0.045;
  EXPECT_NEAR(ReachDepth(r, o), 0.445, 1e-12);
  r.max_depth_m = 0.41;  // eq. 6 gives 0.415, above the cap: the cap does nothing
  EXPECT_NEAR(ReachDepth(r, o), 0.415, 1e-12);
  o.min_grip_depth_m = 0.03;  // the floor applies first, the cap still holds
  EXPECT_NEAR(ReachDepth(r, o), 0.43, 1e-12);
}

TEST(ReachDepth, MaximumGripDepthMustNotBeBelowTheMinimum) {
  ReachOptions o;
  o.min_grip_depth_m = 0.03;
  o.max_grip_depth_m = 0.02;
  try {
    o.Validate();
    FAIL() << "accepted a cap above the floor";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("reach.max_grip_depth_m"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("0.02"), std::string::npos) << e.what();
  }
  for (double bad : {-0.01, 1.5, std::nan("")}) {
    ReachOptions b;
    b.max_grip_depth_m = bad;
    EXPECT_THROW(b.Validate(), std::invalid_argument) << bad;
  }
  o.max_grip_depth_m = 0.0;  // off
  EXPECT_NO_THROW(o.Validate());
}

TEST(ReachDepth, RejectsBadRegionAndOptions) {
  Region r = RegionAt(0);
  r.min_depth_m = 0.6;
  r.max_depth_m = 0.5;
  EXPECT_THROW(ReachDepth(r, {}), std::invalid_argument);
  ReachOptions o;
  o.k = -1;
  try {
    o.Validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("reach.k"), std::string::npos);
  }
  EXPECT_NO_THROW(ReachOptions().Validate());
}

}  // namespace
}  // namespace dbp
