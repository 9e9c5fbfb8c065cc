// FailureMemory (failure_memory.h): which places are remembered, and when they are forgotten.
#include "dbp/sim/failure_memory.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace dbp::sim {
namespace {

// A 160 x 120 camera with fx = fy = 200 px: at 0.8 m, 1 px = 4 mm, so the default 5 cm disc is
// 12.5 px in radius (about 490 pixels).
Intrinsics Camera() {
  Intrinsics k;
  k.fx = k.fy = 200.0;
  k.cx = 80.0;
  k.cy = 60.0;
  k.width = 160;
  k.height = 120;
  return k;
}

constexpr double kZ = 0.8;

cv::Mat Floor(float depth = 0.8f) { return cv::Mat(120, 160, CV_32FC1, cv::Scalar(depth)); }

// The camera-frame point seen at pixel (u, v) at depth kZ.
Eigen::Vector3d At(double u, double v) {
  const Intrinsics k = Camera();
  return {(u - k.cx) * kZ / k.fx, (v - k.cy) * kZ / k.fy, kZ};
}

// Raises a square of side `side` px centred on (u, v) by `rise` m (an object put there).
cv::Mat WithBlock(cv::Mat depth, int u, int v, int side, float rise) {
  cv::Mat roi = depth(cv::Rect(u - side / 2, v - side / 2, side, side));
  roi -= rise;
  return depth;
}

// A failure at (u, v) planned on `frame`.
void Fail(FailureMemory& memory, double u, double v, const cv::Mat& frame) {
  memory.Record(false, At(u, v), frame, Camera());
}

// A success somewhere, then the next plan's frame.
void SucceedThenSee(FailureMemory& memory, const cv::Mat& next) {
  memory.Record(true, At(10, 10), next, Camera());
  memory.See(next);
}

TEST(FailureMemory, AFailureIsRememberedAndAnUnchangedSceneKeepsIt) {
  FailureMemory memory(true, 0.02, ForgetOptions());
  memory.See(Floor());
  EXPECT_TRUE(memory.places().empty());
  Fail(memory, 80, 60, Floor());
  ASSERT_EQ(memory.places().size(), 1u);
  EXPECT_EQ(memory.places()[0].p_C, At(80, 60));
  EXPECT_EQ(memory.places()[0].radius_m, 0.02);
  for (int frame = 0; frame < 3; ++frame) {
    memory.See(Floor());
    SucceedThenSee(memory, Floor());
  }
  EXPECT_EQ(memory.places().size(), 1u);
  EXPECT_EQ(memory.forgotten(), 0);
}

TEST(FailureMemory, ASuccessElsewhereForgetsOnlyOnSuccess) {
  for (ForgetRule rule : {ForgetRule::kOnChange, ForgetRule::kOnSuccess}) {
    ForgetOptions forget;
    forget.rule = rule;
    FailureMemory memory(true, 0.02, forget);
    Fail(memory, 40, 60, Floor());
    memory.See(Floor());
    Fail(memory, 120, 60, Floor());
    memory.See(Floor());
    ASSERT_EQ(memory.places().size(), 2u) << ToString(rule);
    SucceedThenSee(memory, Floor());
    EXPECT_EQ(memory.places().size(), rule == ForgetRule::kOnChange ? 2u : 0u) << ToString(rule);
    EXPECT_EQ(memory.forgotten(), rule == ForgetRule::kOnChange ? 0 : 2) << ToString(rule);
  }
}

TEST(FailureMemory, ANeighbourTakenOutForgetsThePlaceAndOnlyIt) {
  FailureMemory memory(true, 0.02, ForgetOptions());
  // Two objects on the floor; a grasp failed on each.
  const cv::Mat scene = WithBlock(WithBlock(Floor(), 40, 60, 10, 0.05f), 120, 60, 10, 0.05f);
  Fail(memory, 40, 60, scene);
  Fail(memory, 120, 60, scene);
  // The left object is taken out: 100 of the left disc's ~490 pixels drop by 5 cm.
  SucceedThenSee(memory, WithBlock(Floor(), 120, 60, 10, 0.05f));
  ASSERT_EQ(memory.places().size(), 1u);
  EXPECT_EQ(memory.places()[0].p_C, At(120, 60));
  EXPECT_EQ(memory.forgotten(), 1);
}

TEST(FailureMemory, AChangeCountsAtTheNextSuccessAndFromTheFailedPlansFrame) {
  FailureMemory memory(true, 0.02, ForgetOptions());
  const cv::Mat before = WithBlock(Floor(), 80, 60, 10, 0.05f);
  // The failed grasp pushed the object 6 px (24 mm) aside.
  const cv::Mat pushed = WithBlock(Floor(), 86, 60, 10, 0.05f);
  Fail(memory, 80, 60, before);
  memory.See(pushed);  // no success yet: still remembered
  memory.See(pushed);
  ASSERT_EQ(memory.places().size(), 1u);
  SucceedThenSee(memory, pushed);  // changed since the failed plan's frame
  EXPECT_TRUE(memory.places().empty());
}

TEST(FailureMemory, ChangesBeyondTheDiscOrWithinTheDepthToleranceAreNotChanges) {
  FailureMemory memory(true, 0.02, ForgetOptions());
  Fail(memory, 80, 60, Floor());
  // 14 px = 5.6 cm from the place: outside the 5 cm disc.
  SucceedThenSee(memory, WithBlock(Floor(), 80 + 14 + 5, 60, 10, 0.1f));
  EXPECT_EQ(memory.places().size(), 1u);
  // A patch 9 mm nearer: within the 1 cm tolerance.
  SucceedThenSee(memory, WithBlock(Floor(), 80, 60, 20, 0.009f));
  EXPECT_EQ(memory.places().size(), 1u);
  // A sensor's per-frame offset moves every pixel alike: taken off with the median.
  SucceedThenSee(memory, Floor(0.83f));
  EXPECT_EQ(memory.places().size(), 1u);
  // A 12 x 12 px object (144 of about 490 pixels, 29 %) put next to the place: forgotten.
  SucceedThenSee(memory, WithBlock(Floor(), 84, 60, 12, 0.03f));
  EXPECT_TRUE(memory.places().empty());
}

TEST(FailureMemory, TheShareDecides) {
  // A 6 x 6 px object (36 pixels, about 7 % of the disc) at the place.
  const cv::Mat small = WithBlock(Floor(), 80, 60, 6, 0.03f);
  for (double share : {0.05, 0.1}) {
    ForgetOptions forget;
    forget.share = share;
    FailureMemory memory(true, 0.02, forget);
    Fail(memory, 80, 60, Floor());
    SucceedThenSee(memory, small);
    EXPECT_EQ(memory.places().size(), share < 0.07 ? 0u : 1u) << share;
  }
}

TEST(FailureMemory, PixelsWithoutAReadingAreLeftOutAndADiscWithNoneIsAChange) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  FailureMemory memory(true, 0.02, ForgetOptions());
  Fail(memory, 80, 60, Floor());
  // Dropout: a third of the disc without a reading, the rest unchanged.
  cv::Mat dropout = Floor();
  dropout(cv::Rect(68, 48, 25, 8)).setTo(0.0f);
  dropout(cv::Rect(68, 56, 25, 2)).setTo(nan);
  SucceedThenSee(memory, dropout);
  EXPECT_EQ(memory.places().size(), 1u);
  // Nothing read in the disc: the memory cannot tell, and forgets.
  SucceedThenSee(memory, Floor(0.0f));
  EXPECT_TRUE(memory.places().empty());
}

TEST(FailureMemory, APlaceAtTheImageBorderComparesWhatItSees) {
  FailureMemory memory(true, 0.02, ForgetOptions());
  Fail(memory, 0, 0, Floor());
  SucceedThenSee(memory, Floor());
  EXPECT_EQ(memory.places().size(), 1u);
  SucceedThenSee(memory, WithBlock(Floor(), 4, 4, 8, 0.05f));
  EXPECT_TRUE(memory.places().empty());
}

TEST(FailureMemory, APlaceBehindTheCameraOrNotFiniteIsForgottenAtTheNextSuccess) {
  FailureMemory memory(true, 0.02, ForgetOptions());
  memory.Record(false, Eigen::Vector3d(0.0, 0.0, -0.5), Floor(), Camera());
  memory.Record(false, Eigen::Vector3d(0.0, std::nan(""), 0.8), Floor(), Camera());
  Fail(memory, 80, 60, Floor());
  memory.See(Floor());
  ASSERT_EQ(memory.places().size(), 3u);
  SucceedThenSee(memory, Floor());
  ASSERT_EQ(memory.places().size(), 1u);
  EXPECT_EQ(memory.places()[0].p_C, At(80, 60));
}

TEST(FailureMemory, DisabledRemembersNothing) {
  FailureMemory memory(false, 0.02, ForgetOptions());
  Fail(memory, 80, 60, Floor());
  memory.See(Floor());
  EXPECT_TRUE(memory.places().empty());
}

TEST(FailureMemory, BadOptionsAndFramesAreRefusedByName) {
  const auto refused = [](ForgetOptions forget, double avoid, const std::string& field,
                          const std::string& value) {
    try {
      FailureMemory memory(true, avoid, forget);
      ADD_FAILURE() << field << " accepted";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(field), std::string::npos) << what;
      EXPECT_NE(what.find(value), std::string::npos) << what;
    }
  };
  ForgetOptions o;
  o.radius_m = 0.0;
  refused(o, 0.02, "round.forget.radius_m", "0");
  o = ForgetOptions();
  o.radius_m = std::nan("");
  refused(o, 0.02, "round.forget.radius_m", "nan");
  o = ForgetOptions();
  o.depth_m = -0.01;
  refused(o, 0.02, "round.forget.depth_m", "-0.01");
  o = ForgetOptions();
  o.share = 1.0;
  refused(o, 0.02, "round.forget.share", "1");
  refused(ForgetOptions(), 0.0, "round.avoid_radius_m", "0");

  EXPECT_EQ(ParseForgetRule("on-change", "--forget"), ForgetRule::kOnChange);
  EXPECT_EQ(ParseForgetRule("on-success", "--forget"), ForgetRule::kOnSuccess);
  try {
    ParseForgetRule("never", "--forget");
    ADD_FAILURE() << "never accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("--forget"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("never"), std::string::npos) << e.what();
  }

  FailureMemory memory(true, 0.02, ForgetOptions());
  EXPECT_THROW(Fail(memory, 80, 60, cv::Mat(120, 160, CV_64FC1, cv::Scalar(0.8))),
               std::invalid_argument);
  EXPECT_THROW(Fail(memory, 80, 60, cv::Mat()), std::invalid_argument);
  Fail(memory, 80, 60, Floor());
  EXPECT_THROW(SucceedThenSee(memory, cv::Mat(60, 80, CV_32FC1, cv::Scalar(0.8f))),
               std::invalid_argument);
}

}  // namespace
}  // namespace dbp::sim
