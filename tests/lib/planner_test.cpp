// Cross-stage tests of the whole planner on synthetic depth images built here.
#include "dbp/planner.h"

#include <cmath>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "fixture.h"

namespace dbp {
namespace {

using test::AddBoxTop;
using test::AddLyingCylinder;
using test::FlatDepth;
using test::TestIntrinsics;

constexpr int kW = 640, kH = 480;

// Smallest distance between two closing directions (they are lines: 0 and 180 are the same).
double AngleDistanceDeg(double a, double b) {
  const double d = std::fmod(std::abs(a - b), 180.0);
  return std::min(d, 180.0 - d);
}

// Options keeping exactly `kept` of the image's pixels (the object tops the scene puts closest).
PlannerOptions KeepPixels(int kept, Method method = Method::kDbp) {
  PlannerOptions o;
  o.method = method;
  o.filter.keep_fraction = static_cast<double>(kept) / (kW * kH);
  return o;
}

PlanInput Input(const cv::Mat& depth) {
  PlanInput in;
  in.depth_m = depth;
  in.intrinsics = TestIntrinsics(kW, kH);
  return in;
}

// Length of the chord through the centre of a w x l rectangle (w along the narrow axis) at
// `off_deg` from its narrow axis, and whether it leaves through the two long faces.
double ChordPx(double w, double l, double off_deg, bool* through_long_faces) {
  const double t = std::abs(std::tan(off_deg * M_PI / 180.0));
  *through_long_faces = t * w < l;
  return *through_long_faces ? w / std::cos(off_deg * M_PI / 180.0)
                             : l / std::sin(off_deg * M_PI / 180.0);
}

// The scenes put objects about 0.4 m from the camera, the working distance of an eye-in-hand
// D435 over a bin for which the paper's c = 80 px is about 60 % of the 85 mm stroke (x_l = 131 px
// at 0.4 m). Each runs with both mixture modes.
class PlannerScene : public ::testing::TestWithParam<GmmMode> {
 protected:
  PlannerOptions Options(int kept) const {
    PlannerOptions o = KeepPixels(kept);
    o.evaluator.gmm_mode = GetParam();
    return o;
  }
};

INSTANTIATE_TEST_SUITE_P(Modes, PlannerScene,
                         ::testing::Values(GmmMode::kPoints2d, GmmMode::kWeighted1d),
                         [](const auto& info) { return std::string(ToString(info.param)); });

// A 48 x 107 mm box lid (74 x 164 px at 0.4 m) on a floor 15 cm below.
TEST_P(PlannerScene, BoxOnFloorClosesAcrossTheNarrowSide) {
  cv::Mat depth = FlatDepth(kW, kH, 0.55f);
  AddBoxTop(depth, 283, 158, 357, 322, 0.40f);
  const PlanResult r = Plan(Input(depth), Options(74 * 164));
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.message;
  ASSERT_EQ(r.diagnostics.regions.size(), 1u);
  const Grasp& g = r.grasps.at(0);
  bool long_faces = false;
  const double chord_px = ChordPx(74, 164, AngleDistanceDeg(g.angle_deg, 0.0), &long_faces);
  EXPECT_TRUE(long_faces) << "the fingers must meet the box's long faces, angle " << g.angle_deg;
  EXPECT_NEAR(g.center_px.x, 319.5, 1.0);
  EXPECT_NEAR(g.center_px.y, 239.5, 1.0);
  // The opening is the chord plus the 10 mm margin, at 0.4 m, and the stroke is not exceeded.
  EXPECT_NEAR(g.width_m, chord_px * 0.40 / 615.0 + 0.01, 0.003);
  EXPECT_LT(g.width_m, 0.085);
  EXPECT_NEAR(g.reach_depth_m, 0.40, 1e-6);  // flat lid: eq. 6 gives the lid
  EXPECT_TRUE(std::isfinite(g.score));
  EXPECT_EQ(g.p_CG.z(), g.reach_depth_m);
}

TEST_P(PlannerScene, MinimumGripDepthSendsTheFingersBelowAFlatLid) {
  cv::Mat depth = FlatDepth(kW, kH, 0.55f);
  AddBoxTop(depth, 283, 158, 357, 322, 0.40f);
  PlannerOptions o = Options(74 * 164);
  o.reach.min_grip_depth_m = 0.03;
  const PlanResult r = Plan(Input(depth), o);
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.message;
  EXPECT_NEAR(r.grasps[0].reach_depth_m, 0.43, 1e-6);
}

// Two 120 mm long boxes side by side along u; the left one (40 mm wide) is 4 cm higher and is
// the only one kept.
TEST_P(PlannerScene, TwoTouchingBoxesGraspsTheUpperOneAcrossItsNarrowSide) {
  cv::Mat depth = FlatDepth(kW, kH, 0.55f);
  AddBoxTop(depth, 250, 150, 312, 335, 0.40f);  // upper: 62 x 185 px
  AddBoxTop(depth, 312, 150, 450, 335, 0.44f);  // lower neighbour, touching on the right
  const PlanResult r = Plan(Input(depth), Options(62 * 185));
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.message;
  ASSERT_EQ(r.diagnostics.regions.size(), 1u);
  const Grasp& g = r.grasps[0];
  bool long_faces = false;
  const double chord_px = ChordPx(62, 185, AngleDistanceDeg(g.angle_deg, 0.0), &long_faces);
  EXPECT_TRUE(long_faces) << "angle " << g.angle_deg;
  EXPECT_NEAR(g.center_px.x, 280.5, 1.0);
  EXPECT_NEAR(g.width_m, chord_px * 0.40 / 615.0 + 0.01, 0.003);
  EXPECT_LT(g.width_m, 0.085);
  EXPECT_LT(g.reach_depth_m, 0.44) << "the fingers must stop above the lower neighbour's top";
}

// A 60 mm can lying along u, its axis 0.47 m from the camera, on a floor at 0.50 m.
TEST_P(PlannerScene, LyingCylinderIsGraspedAcrossItsAxis) {
  const double fx = 615.0;
  cv::Mat depth = FlatDepth(kW, kH, 0.50f);
  AddLyingCylinder(depth, 220, 420, 240.0, 0.47, 0.03, fx);
  PlannerOptions o = Options(0);
  o.filter.keep_fraction = 0.03;  // about 9,200 px: the upper part of the can
  const PlanResult r = Plan(Input(depth), o);
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.message;
  ASSERT_EQ(r.diagnostics.regions.size(), 1u);
  const Grasp& g = r.grasps[0];
  EXPECT_GT(AngleDistanceDeg(g.angle_deg, 0.0), 45.0) << "closes across the axis, not along it";
  EXPECT_NEAR(g.center_px.y, 240.0, 1.0);
  EXPECT_NEAR(g.center_px.x, 319.5, 1.0);
  EXPECT_GT(g.width_m, 0.03);
  EXPECT_LT(g.width_m, 0.085);
  // Below the can's top (0.44 m), above its axis (0.47 m).
  EXPECT_GT(g.reach_depth_m, 0.44);
  EXPECT_LT(g.reach_depth_m, 0.47);
}

// The same can, but the filter keeps only a sliver of its top (a 3 % cut over a larger image
// would leave the ridge alone): the paper's modifier fits the opening to the sliver, narrower
// than the can, and the fingers would land on it. The top band grows the cluster over the can's
// upper 40 mm, so the opening spans the can's 60 mm diameter plus the margin.
TEST_P(PlannerScene, TopBandGrowsASliverToTheWholeCan) {
  const double fx = 615.0;
  cv::Mat depth = FlatDepth(kW, kH, 0.50f);
  AddLyingCylinder(depth, 220, 420, 240.0, 0.47, 0.03, fx);
  const cv::Mat background = FlatDepth(kW, kH, 0.50f);
  PlannerOptions o = Options(0);
  o.filter.keep_fraction = 0.15;  // of the can's pixels (background removed): its ridge only
  PlanInput in = Input(depth);
  in.background_m = background;
  const PlanResult paper = Plan(in, o);
  ASSERT_EQ(paper.status, PlanStatus::kOk) << paper.message;
  EXPECT_LT(paper.grasps[0].width_m, 0.045) << "the sliver is narrower than the can";
  o.regions.top_band_m = 0.04;
  const PlanResult banded = Plan(in, o);
  ASSERT_EQ(banded.status, PlanStatus::kOk) << banded.message;
  ASSERT_EQ(banded.diagnostics.regions.size(), 1u);
  const Grasp& g = banded.grasps[0];
  EXPECT_GT(AngleDistanceDeg(g.angle_deg, 0.0), 45.0) << "closes across the axis";
  // The 60 mm can seen at its 0.44-0.47 m silhouette plus the 10 mm margin.
  EXPECT_GT(g.width_m, 0.06);
  EXPECT_LT(g.width_m, 0.085);
  EXPECT_GT(banded.diagnostics.regions[0].num_pixels, 3 * paper.diagnostics.regions[0].num_pixels);
}

// An 80 x 80 mm lid (every chord plus the 10 mm margin exceeds the 85 mm stroke, and x_l = 141 px
// still reaches its edges) 3 cm above a 40 x 100 mm one. With
// modifier.skip_too_wide the wide lid gets no grasp and the narrow one is the only answer; with
// only the wide lid in view, the clamped grasp comes back rather than none.
TEST_P(PlannerScene, SkipTooWideLeavesOutClustersWiderThanTheStroke) {
  cv::Mat depth = FlatDepth(kW, kH, 0.55f);
  AddBoxTop(depth, 100, 150, 233, 283, 0.37f);  // 133 px = 80 mm at 0.37 m
  AddBoxTop(depth, 420, 160, 482, 314, 0.40f);  // 62 x 154 px = 40 x 100 mm at 0.4 m
  PlannerOptions o = Options(133 * 133 + 62 * 154);
  const PlanResult paper = Plan(Input(depth), o);
  ASSERT_EQ(paper.status, PlanStatus::kOk) << paper.message;
  ASSERT_EQ(paper.grasps.size(), 2u);
  EXPECT_DOUBLE_EQ(std::max(paper.grasps[0].width_m, paper.grasps[1].width_m), 0.085);
  o.modifier.skip_too_wide = true;
  const PlanResult skip = Plan(Input(depth), o);
  ASSERT_EQ(skip.status, PlanStatus::kOk) << skip.message;
  ASSERT_EQ(skip.grasps.size(), 1u);
  EXPECT_GT(skip.grasps[0].center_px.x, 400.0);
  EXPECT_LT(skip.grasps[0].width_m, 0.085);

  cv::Mat wide_only = FlatDepth(kW, kH, 0.55f);
  AddBoxTop(wide_only, 100, 150, 233, 283, 0.37f);
  const PlanResult fallback = Plan(Input(wide_only), Options(133 * 133));
  PlannerOptions os = Options(133 * 133);
  os.modifier.skip_too_wide = true;
  const PlanResult fallback_skip = Plan(Input(wide_only), os);
  ASSERT_EQ(fallback_skip.status, PlanStatus::kOk) << fallback_skip.message;
  ASSERT_EQ(fallback.status, PlanStatus::kOk) << fallback.message;
  EXPECT_EQ(fallback_skip.grasps[0].angle_index, fallback.grasps[0].angle_index);
  EXPECT_DOUBLE_EQ(fallback_skip.grasps[0].width_m, 0.085);
}

TEST_P(PlannerScene, GraspFrameIsARightHandedTopDownFrame) {
  cv::Mat depth = FlatDepth(kW, kH, 0.55f);
  test::AddRotatedBoxTop(depth, 320, 240, 164, 70, 30.0, 0.4f);  // long axis at 30 degrees
  const PlanResult r = Plan(Input(depth), Options(164 * 70));
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.message;
  const Grasp& g = r.grasps[0];
  bool long_faces = false;
  ChordPx(70, 164, AngleDistanceDeg(g.angle_deg, 120.0), &long_faces);
  EXPECT_TRUE(long_faces) << "angle " << g.angle_deg;
  EXPECT_NEAR((g.R_CG.transpose() * g.R_CG - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(g.R_CG.determinant(), 1.0, 1e-12);
  EXPECT_NEAR(g.R_CG(2, 2), 1.0, 1e-12);  // approach along +z_C
  const double a = g.angle_deg * M_PI / 180.0;
  EXPECT_NEAR(g.R_CG(0, 0), std::cos(a), 1e-12);
  EXPECT_NEAR(g.R_CG(1, 0), std::sin(a), 1e-12);
  const Intrinsics k = TestIntrinsics(kW, kH);
  EXPECT_NEAR(g.p_CG.x(), (g.center_px.x - k.cx) / k.fx * g.reach_depth_m, 1e-12);
  EXPECT_NEAR(g.p_CG.y(), (g.center_px.y - k.cy) / k.fy * g.reach_depth_m, 1e-12);
}

// At 0.6 m the stroke is only 87 px, so the paper's c = 80 px asks for a chord as wide as the
// gripper: DBP then picks a diagonal the fingers barely clear. Scaling c with the distance, as
// the paper says it should be, brings the grasp back across the narrow side.
TEST(PlannerDistance, FixedCInPixelsPrefersWideChordsFarFromTheCamera) {
  cv::Mat depth = FlatDepth(kW, kH, 0.75f);
  AddBoxTop(depth, 300, 200, 348, 310, 0.60f);  // 47 x 107 mm at 0.6 m
  PlannerOptions o = KeepPixels(48 * 110);
  const PlanResult paper = Plan(Input(depth), o);
  ASSERT_EQ(paper.status, PlanStatus::kOk) << paper.message;
  EXPECT_GT(paper.grasps[0].terms.x_d, 70.0);
  o.evaluator.c_px = 80.0 * 0.40 / 0.60;
  const PlanResult scaled = Plan(Input(depth), o);
  ASSERT_EQ(scaled.status, PlanStatus::kOk) << scaled.message;
  EXPECT_LT(scaled.grasps[0].width_m, paper.grasps[0].width_m);
  EXPECT_LT(scaled.grasps[0].width_m, 0.085);
  // evaluator.c_fraction does the scaling per cluster: 0.6 x_l is 51 px here (x_l = 87 px).
  PlannerOptions f = KeepPixels(48 * 110);
  f.evaluator.c_fraction = 0.6;
  const PlanResult fraction = Plan(Input(depth), f);
  ASSERT_EQ(fraction.status, PlanStatus::kOk) << fraction.message;
  EXPECT_LT(fraction.grasps[0].width_m, paper.grasps[0].width_m);
  EXPECT_LT(fraction.grasps[0].width_m, 0.085);
}

TEST(PlannerBaselines, UseTheSameCentroidAsDbp) {
  cv::Mat depth = FlatDepth(kW, kH, 0.75f);
  AddBoxTop(depth, 300, 200, 348, 310, 0.60f);
  const PlanResult dbp = Plan(Input(depth), KeepPixels(48 * 110, Method::kDbp));
  const PlanResult pca = Plan(Input(depth), KeepPixels(48 * 110, Method::kPca));
  PlannerOptions ro = KeepPixels(48 * 110, Method::kRandom);
  ro.seed = 3;
  const PlanResult rnd1 = Plan(Input(depth), ro);
  const PlanResult rnd2 = Plan(Input(depth), ro);
  ro.seed = 4;
  const PlanResult rnd3 = Plan(Input(depth), ro);
  for (const PlanResult* r : {&dbp, &pca, &rnd1, &rnd3}) ASSERT_EQ(r->status, PlanStatus::kOk);
  EXPECT_EQ(pca.grasps[0].cluster_id, dbp.grasps[0].cluster_id);
  EXPECT_LT(AngleDistanceDeg(pca.grasps[0].angle_deg, 0.0), 1.0);  // minor axis of a 48 x 110 box
  EXPECT_EQ(rnd1.grasps[0].angle_deg, rnd2.grasps[0].angle_deg);
  EXPECT_NE(rnd1.grasps[0].angle_deg, rnd3.grasps[0].angle_deg);
  EXPECT_EQ(pca.grasps[0].angle_index, -1);
  EXPECT_TRUE(pca.diagnostics.candidates.empty());
}

TEST(PlannerBaselines, PickTheClusterClosestToTheCamera) {
  cv::Mat depth = FlatDepth(kW, kH, 0.75f);
  AddBoxTop(depth, 100, 100, 150, 200, 0.62f);
  AddBoxTop(depth, 400, 250, 450, 350, 0.58f);  // closest
  const PlanResult r = Plan(Input(depth), KeepPixels(2 * 50 * 100, Method::kPca));
  ASSERT_EQ(r.status, PlanStatus::kOk);
  ASSERT_EQ(r.grasps.size(), 2u);
  EXPECT_NEAR(r.grasps[0].center_px.x, 424.5, 2.0);
  EXPECT_NEAR(r.grasps[1].center_px.x, 124.5, 2.0);
}

TEST(Planner, AllInvalidImageIsNoGraspWithAReason) {
  cv::Mat depth(120, 160, CV_32FC1, cv::Scalar(std::nan("")));
  PlanInput in = Input(depth);
  in.intrinsics = TestIntrinsics(160, 120);
  const PlanResult r = Plan(in, PlannerOptions());
  EXPECT_EQ(r.status, PlanStatus::kNoGrasp);
  EXPECT_NE(r.message.find("no valid depth"), std::string::npos) << r.message;
  EXPECT_TRUE(r.grasps.empty());
}

TEST(Planner, ReadingsBeyondTenKilometresCountAsNoReading) {
  // FLT_MAX in a float image once overflowed the evaluator's mixture fit (found by fuzzing).
  cv::Mat depth = FlatDepth(kW, kH, 0.55f);
  AddBoxTop(depth, 283, 158, 357, 322, 0.40f);
  const PlanResult clean = Plan(Input(depth), KeepPixels(74 * 164));
  depth.at<float>(10, 10) = std::numeric_limits<float>::max();
  depth.at<float>(300, 200) = 1e30f;
  const PlanResult r = Plan(Input(depth), KeepPixels(74 * 164));
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.message;
  ASSERT_EQ(clean.status, PlanStatus::kOk);
  EXPECT_EQ(r.grasps[0].angle_deg, clean.grasps[0].angle_deg);
  EXPECT_EQ(r.grasps[0].center_px, clean.grasps[0].center_px);
  EXPECT_EQ(r.diagnostics.ddi_m.at<float>(10, 10), 0.0f);
  EXPECT_EQ(depth.at<float>(10, 10), std::numeric_limits<float>::max()) << "input untouched";
}

TEST(Planner, FlatFloorHasNothingToGrasp) {
  PlanInput in = Input(FlatDepth(kW, kH, 0.7f));
  const PlanResult r = Plan(in, PlannerOptions());
  EXPECT_EQ(r.status, PlanStatus::kNoGrasp);
  EXPECT_FALSE(r.message.empty());
}

TEST(Planner, WorkspaceExcludesEverythingOutsideIt) {
  cv::Mat depth = FlatDepth(kW, kH, 0.75f);
  AddBoxTop(depth, 100, 100, 150, 200, 0.55f);  // highest, but outside the ROI
  AddBoxTop(depth, 400, 250, 450, 350, 0.60f);
  PlanInput in = Input(depth);
  in.workspace.roi = cv::Rect(300, 200, 300, 250);
  const PlanResult r = Plan(in, KeepPixels(50 * 100));
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.message;
  for (const Grasp& g : r.grasps) EXPECT_TRUE(in.workspace.roi->contains(g.center_px));
  for (const cv::Point& p : r.diagnostics.kept.pixels) {
    ASSERT_TRUE(in.workspace.roi->contains(p));
  }
}

TEST(Planner, ReportsEveryStageTiming) {
  cv::Mat depth = FlatDepth(kW, kH, 0.75f);
  AddBoxTop(depth, 300, 200, 348, 310, 0.60f);
  const PlanResult r = Plan(Input(depth), KeepPixels(48 * 110));
  for (const char* stage : {"filter", "dbscan", "regions", "candidates", "ddi", "evaluate", "refine",
                            "total"}) {
    ASSERT_EQ(r.timing_ms.count(stage), 1u) << stage;
    EXPECT_GE(r.timing_ms.at(stage), 0.0) << stage;
  }
  EXPECT_EQ(r.diagnostics.candidates.size(), 20u);
}

TEST(Planner, RejectsBadInputNamingTheField) {
  cv::Mat depth = FlatDepth(kW, kH, 0.75f);
  PlanInput in = Input(depth);
  in.intrinsics.width = 320;
  try {
    Plan(in, PlannerOptions());
    FAIL() << "size mismatch accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("640x480"), std::string::npos) << e.what();
  }
  in = Input(depth);
  in.intrinsics.fx = 0.0;
  EXPECT_THROW(Plan(in, PlannerOptions()), std::invalid_argument);
  in = Input(cv::Mat(10, 10, CV_8UC1));
  EXPECT_THROW(Plan(in, PlannerOptions()), std::invalid_argument);
  in = Input(depth);
  PlannerOptions o;
  o.grasps_per_cluster = 0;
  try {
    Plan(in, o);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("grasps_per_cluster"), std::string::npos) << e.what();
  }
}

TEST(PlannerOptions, DefaultsAreValid) { EXPECT_NO_THROW(PlannerOptions().Validate()); }

TEST(Method, ParsesAndPrints) {
  for (Method m : {Method::kDbp, Method::kPca, Method::kRandom, Method::kAnn}) {
    EXPECT_EQ(ParseMethod(ToString(m)), m);
  }
  try {
    ParseMethod("cnn", "--method");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("--method"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("'cnn'"), std::string::npos);
  }
}

}  // namespace
}  // namespace dbp
