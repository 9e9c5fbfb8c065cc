// Grasp trials on small scenes built here (floor + a few objects): the outcomes of the issue's
// validation scenes, the camera-to-world conversion, determinism and option validation.
#include <cmath>
#include <cstring>
#include <functional>

#include <gtest/gtest.h>

#include <BulletCollision/BroadphaseCollision/btBroadphaseProxy.h>
#include <BulletDynamics/Dynamics/btRigidBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>

#include "dbp/sim/trial.h"
#include "fixture.h"

namespace dbp::sim {
namespace {

const GripperModel& Model() {
  static const GripperModel m = LoadGripperUrdf(DefaultGripperUrdfPath());
  return m;
}

Eigen::Isometry3d At(double x, double y, double z) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(x, y, z);
  return X;
}

Eigen::Isometry3d AtRotated(double x, double y, double z, const Eigen::Vector3d& axis, double angle) {
  Eigen::Isometry3d X = At(x, y, z);
  X.linear() = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
  return X;
}

WorldGrasp Grasp(double x, double y, double z, double yaw, double width) {
  WorldGrasp g;
  g.p_WG = Eigen::Vector3d(x, y, z);
  g.yaw_rad = yaw;
  g.width_m = width;
  return g;
}

// A single object on the floor and the grasp to try on it.
struct SingleObject {
  std::string name;
  std::function<int(GraspBench&)> add;  // adds the object, returns its id
  WorldGrasp grasp;
};

class SingleObjectTest : public ::testing::TestWithParam<SingleObject> {};

// The set that held 20/20 in seeded trials (SIM-NOTES).
TEST_P(SingleObjectTest, IsLiftedAndHeld) {
  const SingleObject& p = GetParam();
  GraspBench bench;
  const int id = p.add(bench);
  bench.Settle();
  const double z0 = bench.ObjectPose(id).translation().z();
  const TrialResult r = RunTrial(bench.world(), Model(), p.grasp);
  EXPECT_EQ(r.outcome, TrialOutcome::kSuccess) << r.reason;
  EXPECT_EQ(r.held_ids, std::vector<int>{id});
  EXPECT_FALSE(r.descent_blocked);
  EXPECT_NEAR(r.stop_z_m, p.grasp.p_WG.z(), 1e-9);
  EXPECT_GT(r.gap_at_end_m, 0.003);
  // Independently of the trial's judgement: the object hangs about 20 cm higher.
  EXPECT_GT(bench.ObjectPose(id).translation().z() - z0, 0.18);
}

INSTANTIATE_TEST_SUITE_P(
    Trial, SingleObjectTest,
    ::testing::Values(
        // Box 40 (x) x 60 x 100 mm standing, closed across its 40 mm side.
        SingleObject{"CentredBox",
                     [](GraspBench& b) { return b.AddBox({0.04, 0.06, 0.1}, At(0, 0, 0.05), 0.2); },
                     Grasp(0, 0, 0.07, 0.0, 0.06)},
        // The same box grasped 15 mm off centre along its 60 mm side.
        SingleObject{"OffCentreBox",
                     [](GraspBench& b) { return b.AddBox({0.04, 0.06, 0.1}, At(0, 0, 0.05), 0.2); },
                     Grasp(0, 0.015, 0.07, 0.0, 0.06)},
        // Thin box 20 mm wide, closed along y (yaw 90 deg).
        SingleObject{"ThinBox",
                     [](GraspBench& b) { return b.AddBox({0.1, 0.02, 0.06}, At(0, 0, 0.03), 0.1); },
                     Grasp(0, 0, 0.035, M_PI / 2, 0.04)},
        // Soup can (YCB 005: 66 mm x 101 mm, 0.35 kg) standing.
        SingleObject{"StandingCan",
                     [](GraspBench& b) {
                       return b.AddCylinder(0.066, 0.101, At(0, 0, 0.0505), 0.35);
                     },
                     Grasp(0, 0, 0.07, 0.3, 0.08)},
        // The can lying along y, closed across it along x.
        SingleObject{"LyingCan",
                     [](GraspBench& b) {
                       return b.AddCylinder(0.066, 0.101,
                                            AtRotated(0, 0, 0.033, Eigen::Vector3d::UnitX(), M_PI / 2),
                                            0.35);
                     },
                     Grasp(0, 0, 0.015, 0.0, 0.08)},
        // Sphere 70 mm (YCB 013 apple-like, 0.15 kg).
        SingleObject{"Sphere",
                     [](GraspBench& b) { return b.AddSphere(0.07, At(0, 0, 0.035), 0.15); },
                     Grasp(0, 0, 0.035, 0.0, 0.08)}),
    [](const ::testing::TestParamInfo<SingleObject>& info) { return info.param.name; });

TEST(TrialTest, GraspOnEmptyFloorIsEmpty) {
  GraspBench bench;
  const int id = bench.AddBox({0.04, 0.06, 0.1}, At(0, 0, 0.05), 0.2);
  bench.Settle();
  const TrialResult r = RunTrial(bench.world(), Model(), Grasp(0.25, 0.2, 0.01, 0.0, 0.06));
  EXPECT_EQ(r.outcome, TrialOutcome::kEmptyGrasp) << r.reason;
  EXPECT_TRUE(r.held_ids.empty());
  EXPECT_LT(r.gap_after_close_m, 0.003);
  EXPECT_NEAR(bench.ObjectPose(id).translation().z(), 0.05, 0.002);  // untouched
}

// The neighbour (x in [-65, -35] mm, 120 mm tall) stands under the left finger
// (x in [-45, -35] mm at a 70 mm opening); the target (x in [-20, 20] mm) is only 60 mm tall.
class NeighbourTopTest : public ::testing::TestWithParam<DescentContactPolicy> {};

TEST_P(NeighbourTopTest, IsCollisionOnDescent) {
  GraspBench bench;
  bench.AddBox({0.04, 0.06, 0.06}, At(0, 0, 0.03), 0.2);
  const int neighbour = bench.AddBox({0.03, 0.06, 0.12}, At(-0.05, 0, 0.06), 0.3);
  bench.Settle();
  TrialOptions options;
  options.on_descent_contact = GetParam();
  const TrialResult r = RunTrial(bench.world(), Model(), Grasp(0, 0, 0.03, 0.0, 0.07), options);
  EXPECT_EQ(r.outcome, TrialOutcome::kCollisionOnDescent) << r.reason;
  EXPECT_TRUE(r.descent_blocked);
  ASSERT_FALSE(r.contacts.empty());
  EXPECT_EQ(r.contacts.front().part, kLeftFingerUserIndex);
  EXPECT_EQ(r.contacts.front().other, neighbour);
  // Caught within one 2 mm step of the neighbour's top (z = 0.12 m), plus the 1 mm margins.
  // (The push presses up to 1 mm on before its force guard trips.)
  EXPECT_GE(r.stop_z_m, GetParam() == DescentContactPolicy::kPush ? 0.119 : 0.12);
  EXPECT_LE(r.stop_z_m, 0.12 + 0.002 + 0.002 + 1e-9);
  EXPECT_TRUE(r.held_ids.empty());
  if (GetParam() == DescentContactPolicy::kAbort) {
    EXPECT_EQ(r.steps, 0);
  }
  if (GetParam() == DescentContactPolicy::kPush) {
    // Pressing on a box that stands on the floor: the force guard stops the push at once.
    EXPECT_NE(r.reason.find("force guard"), std::string::npos) << r.reason;
  }
}

INSTANTIATE_TEST_SUITE_P(Trial, NeighbourTopTest,
                         ::testing::Values(DescentContactPolicy::kStop, DescentContactPolicy::kAbort,
                                           DescentContactPolicy::kPush),
                         [](const ::testing::TestParamInfo<DescentContactPolicy>& info) {
                           switch (info.param) {
                             case DescentContactPolicy::kStop: return std::string("Stop");
                             case DescentContactPolicy::kAbort: return std::string("Abort");
                             default: return std::string("Push");
                           }
                         });

// A golf ball (42.7 mm, 46 g) whose right shoulder (13 mm from its centre, 38 mm up) lies under
// the left finger (x in [-45, -35]
// mm at a 70 mm opening): the stopping descent closes where the finger meets the ball, the
// pushing one moves the ball and goes on down to the reach.
TEST(TrialPushTest, PushesALightObjectAsideAndReachesTheTarget) {
  auto run = [](DescentContactPolicy policy, double* ball_dx) {
    GraspBench bench;
    bench.AddBox({0.04, 0.06, 0.06}, At(0, 0, 0.03), 0.2);
    const int ball = bench.AddSphere(0.0427, At(-0.058, 0, 0.02135), 0.046);
    bench.Settle();
    const double x0 = bench.ObjectPose(ball).translation().x();
    TrialOptions options;
    options.on_descent_contact = policy;
    const TrialResult r = RunTrial(bench.world(), Model(), Grasp(0, 0, 0.03, 0.0, 0.07), options);
    *ball_dx = bench.ObjectPose(ball).translation().x() - x0;
    return r;
  };
  double stop_dx = 0.0, push_dx = 0.0;
  const TrialResult stop = run(DescentContactPolicy::kStop, &stop_dx);
  const TrialResult push = run(DescentContactPolicy::kPush, &push_dx);
  EXPECT_TRUE(stop.descent_blocked) << stop.reason;
  EXPECT_GT(stop.stop_z_m, 0.035);
  EXPECT_EQ(push.outcome, TrialOutcome::kSuccess) << push.reason;
  EXPECT_FALSE(push.descent_blocked);
  EXPECT_NEAR(push.stop_z_m, 0.03, 1e-9);
  EXPECT_GT(std::abs(push_dx), 0.003) << "the ball is pushed";
  EXPECT_LT(std::abs(stop_dx), 0.001) << "the stopping descent leaves the ball where it was";
}

TEST(TrialPushTest, RejectsBadPushOptions) {
  for (double bad : {0.0, -0.1, 2.0}) {
    TrialOptions o;
    o.descent_speed_mps = bad;
    EXPECT_THROW(o.Validate(), std::invalid_argument) << bad;
  }
  for (double bad : {0.0, -1.0, 1e5}) {
    TrialOptions o;
    o.push_force_limit_n = bad;
    try {
      o.Validate();
      ADD_FAILURE() << "accepted " << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("push_force_limit_n"), std::string::npos) << e.what();
    }
  }
}

TEST(TrialTest, WiderThanTheStrokeIsOutOfReach) {
  GraspBench bench;
  bench.AddBox({0.04, 0.06, 0.1}, At(0, 0, 0.05), 0.2);
  const int objects = bench.world().getNumCollisionObjects();
  const TrialResult r = RunTrial(bench.world(), Model(), Grasp(0, 0, 0.07, 0.0, 0.086));
  EXPECT_EQ(r.outcome, TrialOutcome::kOutOfReach);
  EXPECT_NE(r.reason.find("stroke"), std::string::npos) << r.reason;
  EXPECT_EQ(bench.world().getNumCollisionObjects(), objects);  // no gripper was placed
  EXPECT_EQ(r.steps, 0);
}

TEST(TrialTest, OutsideTheContainerIsOutOfReach) {
  GraspBench bench;
  TrialOptions options;
  options.reach_xy_m = Eigen::AlignedBox2d(Eigen::Vector2d(-0.24, -0.195), Eigen::Vector2d(0.24, 0.195));
  const TrialResult r = RunTrial(bench.world(), Model(), Grasp(0.3, 0, 0.05, 0.0, 0.05), options);
  EXPECT_EQ(r.outcome, TrialOutcome::kOutOfReach);
  EXPECT_NE(r.reason.find("outside"), std::string::npos) << r.reason;
  // Inside it is a normal (here empty) grasp.
  EXPECT_EQ(RunTrial(bench.world(), Model(), Grasp(0.2, 0, 0.05, 0.0, 0.05), options).outcome,
            TrialOutcome::kEmptyGrasp);
}

TEST(TrialTest, FixedStartHeightInsideAPileIsInitialCollision) {
  GraspBench bench;
  const int tall = bench.AddBox({0.06, 0.06, 0.3}, At(0.04, 0, 0.15), 0.5);
  TrialOptions options;
  options.start_height_m = 0.25;  // the palm would start inside the 30 cm box
  const TrialResult r = RunTrial(bench.world(), Model(), Grasp(0, 0, 0.05, 0.0, 0.05), options);
  EXPECT_EQ(r.outcome, TrialOutcome::kInitialCollision) << r.reason;
  ASSERT_FALSE(r.contacts.empty());
  EXPECT_EQ(r.contacts.front().other, tall);
  // By default the start is above everything, so the same grasp starts clear.
  const TrialResult clear = RunTrial(bench.world(), Model(), Grasp(-0.2, 0, 0.05, 0.0, 0.05));
  EXPECT_NE(clear.outcome, TrialOutcome::kInitialCollision) << clear.reason;
  EXPECT_GE(clear.start_z_m, 0.3 + 0.03);
}

TEST(TrialTest, ReachBelowTheFloorStopsOnTheFloorWithoutCollision) {
  GraspBench bench;
  const TrialResult r = RunTrial(bench.world(), Model(), Grasp(0, 0, -0.02, 0.0, 0.05));
  EXPECT_EQ(r.outcome, TrialOutcome::kEmptyGrasp) << r.reason;
  EXPECT_FALSE(r.descent_blocked);
  EXPECT_GE(r.stop_z_m, 0.0);
  EXPECT_LE(r.stop_z_m, 0.004);
}

// Two fresh benches with the same scene give bit-identical outcomes and object poses.
TEST(TrialTest, IsDeterministic) {
  auto run = [](Eigen::Isometry3d* pose) {
    GraspBench bench;
    const int id = bench.AddCylinder(0.066, 0.101, AtRotated(0.01, 0, 0.04, Eigen::Vector3d::UnitX(), 1.4), 0.35);
    bench.AddBox({0.05, 0.05, 0.05}, At(0.08, 0.02, 0.03), 0.2);
    bench.Settle();
    const TrialResult r = RunTrial(bench.world(), Model(), Grasp(0.01, 0, 0.03, 0.1, 0.08));
    *pose = bench.ObjectPose(id);
    return r;
  };
  Eigen::Isometry3d a, b;
  const TrialResult ra = run(&a);
  const TrialResult rb = run(&b);
  EXPECT_EQ(ra.outcome, rb.outcome);
  EXPECT_EQ(ra.reason, rb.reason);
  EXPECT_EQ(ra.held_ids, rb.held_ids);
  EXPECT_EQ(ra.steps, rb.steps);
  EXPECT_EQ(std::memcmp(&ra.gap_at_end_m, &rb.gap_at_end_m, sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(a.data(), b.data(), sizeof(double) * 16), 0);
}

// A camera 0.8 m above the origin looking down (x_C = x_W, y_C = -y_W, z_C = -z_W).
TEST(TrialTest, CameraGraspBecomesATopDownWorldGrasp) {
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  X_WC.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();
  X_WC.translation() = Eigen::Vector3d(0, 0, 0.8);
  dbp::Grasp g;
  g.p_CG = Eigen::Vector3d(0.1, 0.05, 0.7);
  g.R_CG = Eigen::AngleAxisd(M_PI / 6, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  g.width_m = 0.05;
  const WorldGrasp w = ToWorldGrasp(g, X_WC);
  EXPECT_TRUE(w.p_WG.isApprox(Eigen::Vector3d(0.1, -0.05, 0.1), 1e-12));
  EXPECT_NEAR(w.yaw_rad, -M_PI / 6, 1e-12);
  EXPECT_DOUBLE_EQ(w.width_m, 0.05);
  const Eigen::Isometry3d X_WT = TopDownPose(w.p_WG, w.yaw_rad);
  EXPECT_TRUE(X_WT.linear().col(2).isApprox(-Eigen::Vector3d::UnitZ(), 1e-12));
  EXPECT_TRUE(X_WT.linear().col(0).isApprox(
      Eigen::Vector3d(std::cos(M_PI / 6), -std::sin(M_PI / 6), 0), 1e-12));
}

TEST(TrialTest, VerticalClosingAxisIsRejected) {
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  X_WC.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();
  dbp::Grasp g;
  g.width_m = 0.05;
  g.R_CG = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();  // x_G = -z_C
  EXPECT_THROW(ToWorldGrasp(g, X_WC), std::invalid_argument);
  g.R_CG.setIdentity();
  g.width_m = 0.0;
  try {
    ToWorldGrasp(g, X_WC);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("width_m"), std::string::npos);
  }
}

TEST(TrialTest, OutcomeNamesRoundTrip) {
  for (TrialOutcome o : {TrialOutcome::kSuccess, TrialOutcome::kCollisionOnDescent,
                         TrialOutcome::kEmptyGrasp, TrialOutcome::kSlipped,
                         TrialOutcome::kOutOfReach, TrialOutcome::kInitialCollision}) {
    EXPECT_EQ(ParseTrialOutcome(ToString(o)), o);
  }
  EXPECT_STREQ(ToString(TrialOutcome::kCollisionOnDescent), "collision_on_descent");
  EXPECT_THROW(ParseTrialOutcome("won"), std::invalid_argument);
}

TEST(TrialTest, DefaultOptionsAreValid) { EXPECT_NO_THROW(TrialOptions().Validate()); }

TEST(TrialTest, BadOptionsNameTheField) {
  const std::vector<std::pair<std::string, std::function<void(TrialOptions&)>>> cases = {
      {"trial.time_step_s", [](TrialOptions& o) { o.time_step_s = 0.0; }},
      {"trial.descent_step_m", [](TrialOptions& o) { o.descent_step_m = 0.003; }},
      {"trial.descent_step_m", [](TrialOptions& o) { o.descent_step_m = std::nan(""); }},
      {"trial.start_clearance_m", [](TrialOptions& o) { o.start_clearance_m = -1.0; }},
      {"trial.start_height_m", [](TrialOptions& o) { o.start_height_m = INFINITY; }},
      {"trial.closing_speed_mps", [](TrialOptions& o) { o.closing_speed_mps = 0.0; }},
      {"trial.grip_force_n", [](TrialOptions& o) { o.grip_force_n = -1.0; }},
      {"trial.stall_steps", [](TrialOptions& o) { o.stall_steps = 0; }},
      {"trial.lift_height_m", [](TrialOptions& o) { o.lift_height_m = 0.0; }},
      {"trial.success_lift_m", [](TrialOptions& o) { o.success_lift_m = 0.3; }},
      {"trial.hold_time_s", [](TrialOptions& o) { o.hold_time_s = -0.5; }},
      {"trial.min_finger_gap_m", [](TrialOptions& o) { o.min_finger_gap_m = 0.1; }},
      {"trial.reach_xy_m", [](TrialOptions& o) { o.reach_xy_m = Eigen::AlignedBox2d(); }},
      {"trial.clear_margin_m", [](TrialOptions& o) { o.clear_margin_m = -0.01; }},
      {"trial.clear_margin_m", [](TrialOptions& o) { o.clear_margin_m = std::nan(""); }},
      {"trial.gripper physics margin_m", [](TrialOptions& o) { o.gripper.margin_m = 1.0; }},
  };
  for (const auto& [field, mutate] : cases) {
    TrialOptions o;
    mutate(o);
    try {
      o.Validate();
      ADD_FAILURE() << "no throw for " << field;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  }
}

TEST(TrialTest, LimitsBeyondTheUrdfAndBadGraspsThrow) {
  GraspBench bench;
  TrialOptions o;
  o.grip_force_n = 100.0;  // URDF effort is 60 N
  EXPECT_THROW(RunTrial(bench.world(), Model(), Grasp(0, 0, 0.05, 0, 0.05), o), std::invalid_argument);
  o = TrialOptions();
  o.closing_speed_mps = 0.2;  // URDF velocity is 0.15 m/s
  EXPECT_THROW(RunTrial(bench.world(), Model(), Grasp(0, 0, 0.05, 0, 0.05), o), std::invalid_argument);
  EXPECT_THROW(RunTrial(bench.world(), Model(), Grasp(0, 0, NAN, 0, 0.05)), std::invalid_argument);
  EXPECT_THROW(RunTrial(bench.world(), Model(), Grasp(0, 0, 0.05, 0, 0.0)), std::invalid_argument);
  EXPECT_EQ(bench.world().getNumMultibodies(), 0);
}

// A far object is held fixed during the trial and given back as it was: dynamic, same mass and
// broadphase group, at the same pose.
TEST(TrialTest, DistantObjectsAreFrozenAndGivenBack) {
  for (bool freeze : {true, false}) {
    GraspBench bench;
    bench.AddBox({0.04, 0.06, 0.1}, At(0, 0, 0.05), 0.2);
    const int far = bench.AddBox({0.05, 0.05, 0.05}, At(0.5, 0.5, 0.025), 0.3);
    bench.Settle();
    btRigidBody& body = bench.object_body(far);
    const int group = body.getBroadphaseHandle()->m_collisionFilterGroup;
    const Eigen::Isometry3d before = bench.ObjectPose(far);
    TrialOptions options;
    options.freeze_distant_objects = freeze;
    const TrialResult r = RunTrial(bench.world(), Model(), Grasp(0, 0, 0.07, 0.0, 0.06), options);
    EXPECT_EQ(r.outcome, TrialOutcome::kSuccess) << r.reason;
    EXPECT_EQ(r.frozen_objects, freeze ? 1 : 0);
    EXPECT_DOUBLE_EQ(body.getMass(), 0.3);
    EXPECT_FALSE(body.isStaticOrKinematicObject());
    EXPECT_EQ(body.getBroadphaseHandle()->m_collisionFilterGroup, group);
    if (freeze) {
      EXPECT_EQ(bench.ObjectPose(far).matrix(), before.matrix());  // it did not move at all
    } else {
      EXPECT_NEAR((bench.ObjectPose(far).translation() - before.translation()).norm(), 0.0, 1e-3);
    }
    // Still dynamic: lifted 10 cm, it falls back down.
    btTransform t = body.getWorldTransform();
    t.getOrigin().setZ(0.125);
    body.setWorldTransform(t);
    body.activate(true);
    bench.Step(120);
    EXPECT_NEAR(bench.ObjectPose(far).translation().z(), 0.025, 0.002);
  }
}

// freeze_when_clear: a neighbour near the path (awake at the start) is held fixed once the lifted
// box and the gripper are 2 cm clear of it, given back dynamic afterwards, and the lift ends as
// it does with every object free.
TEST(TrialFreezeWhenClearTest, ANeighbourIsHeldOnceTheLiftIsClearAndGivenBack) {
  TrialResult with[2];
  for (bool on : {true, false}) {
    GraspBench bench;
    const int id = bench.AddBox({0.04, 0.06, 0.1}, At(0, 0, 0.05), 0.2);
    // 37.5 mm beyond the palm's end along x, inside the 5 cm around the path this test sets.
    const int near = bench.AddBox({0.05, 0.05, 0.05}, At(0.12, 0, 0.025), 0.3);
    bench.Settle();
    btRigidBody& body = bench.object_body(near);
    const Eigen::Isometry3d before = bench.ObjectPose(near);
    TrialOptions options;
    options.freeze_when_clear = on;
    options.dynamic_margin_m = 0.05;  // the neighbour is 37.5 mm away: awake from the start
    const TrialResult r = RunTrial(bench.world(), Model(), Grasp(0, 0, 0.07, 0.0, 0.06), options);
    with[on ? 0 : 1] = r;
    EXPECT_EQ(r.outcome, TrialOutcome::kSuccess) << r.reason;
    EXPECT_EQ(r.held_ids, std::vector<int>{id});
    EXPECT_EQ(r.frozen_objects, 0);  // not by distance: it is near the path
    EXPECT_EQ(r.frozen_when_clear, on ? 1 : 0);
    if (on) {
      // Clear early: in the lift, within the first half of the trial's steps.
      EXPECT_GT(r.clear_at_step, 0);
      EXPECT_LT(r.clear_at_step, r.steps / 2);
    } else {
      EXPECT_EQ(r.clear_at_step, -1);
    }
    EXPECT_DOUBLE_EQ(body.getMass(), 0.3);
    EXPECT_FALSE(body.isStaticOrKinematicObject());
    EXPECT_NEAR((bench.ObjectPose(near).translation() - before.translation()).norm(), 0.0, 1e-4);
  }
  EXPECT_EQ(with[0].steps, with[1].steps);
  EXPECT_NEAR(with[0].gap_at_end_m, with[1].gap_at_end_m, 1e-4);
}

// A tall box 1 cm beside the lifted box (and 5 mm beside the palm) during the whole lift: never
// clear at 2 cm, so it stays in the physics; with a clearance of 4 mm it is held at once.
TEST(TrialFreezeWhenClearTest, ANeighbourBesideTheWholeLiftStaysInThePhysics) {
  for (double margin : {0.02, 0.004}) {
    GraspBench bench;
    const int id = bench.AddBox({0.04, 0.06, 0.1}, At(0, 0, 0.05), 0.2);
    bench.AddBox({0.04, 0.04, 0.4}, At(0, 0.06, 0.2), 0.3);
    bench.Settle();
    TrialOptions options;
    options.clear_margin_m = margin;
    const TrialResult r = RunTrial(bench.world(), Model(), Grasp(0, 0, 0.07, 0.0, 0.06), options);
    EXPECT_EQ(r.outcome, TrialOutcome::kSuccess) << r.reason;
    EXPECT_EQ(r.held_ids, std::vector<int>{id});
    if (margin > 0.01) {
      EXPECT_EQ(r.clear_at_step, -1) << "margin " << margin;
      EXPECT_EQ(r.frozen_when_clear, 0);
    } else {
      EXPECT_GT(r.clear_at_step, 0) << "margin " << margin;
      EXPECT_EQ(r.frozen_when_clear, 1);
    }
  }
}

TEST(GraspBenchTest, BoxSettlesAtItsHalfHeight) {
  GraspBench bench;
  const int id = bench.AddBox({0.05, 0.05, 0.08}, At(0, 0, 0.1), 0.2);
  EXPECT_LT(bench.Settle(), 2400);
  EXPECT_NEAR(bench.ObjectPose(id).translation().z(), 0.04, 0.001);
  EXPECT_THROW(bench.AddBox({0.0, 0.05, 0.05}, At(0, 0, 0.1), 0.2), std::invalid_argument);
  EXPECT_THROW(bench.AddSphere(0.05, At(0, 0, 0.1), -1.0), std::invalid_argument);
  EXPECT_THROW(bench.ObjectPose(2), std::invalid_argument);
}

}  // namespace
}  // namespace dbp::sim
