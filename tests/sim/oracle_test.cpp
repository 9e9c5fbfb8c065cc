// The world's-ceiling oracle on scenes built here: the cross-section it grasps, a descent it
// refuses because the palm would meet a tall neighbour, the places to avoid, bad options; and the
// gripper's posed boxes it sweeps.
#include "dbp/sim/oracle.h"

#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "dbp/sim/catalogue.h"
#include "dbp/sim/round.h"
#include "dbp/sim/scenario.h"
#include "dbp/sim/trial.h"

namespace dbp::sim {
namespace {

const GripperModel& Model() {
  static const GripperModel m = LoadGripperUrdf(DefaultGripperUrdfPath());
  return m;
}

ObjectType Box(const std::string& name, const Eigen::Vector3d& size, double mass) {
  ObjectType t;
  t.name = name;
  ShapePart p;
  p.kind = PartKind::kBox;
  p.size_m = size;
  t.parts.push_back(p);
  t.mass_kg = mass;
  return t;
}

// A table with the given boxes standing on it, axis-aligned, centres at (x, y).
struct Placed {
  ObjectType type;
  Eigen::Vector2d xy;
  bool lying = false;  // turned 90 degrees about x: a cylinder's axis along y
};
std::unique_ptr<World> Table(const std::vector<Placed>& objects) {
  Scene s;
  s.name = "oracle-table";
  s.container.kind = ContainerSpec::Kind::kTable;
  s.container.inner_size_m = Eigen::Vector3d(0.48, 0.39, 0.0);
  for (const Placed& p : objects) s.objects.push_back(p.type);
  auto world = std::make_unique<World>(s);
  for (std::size_t i = 0; i < objects.size(); ++i) {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    const Eigen::Vector3d size = objects[i].type.parts[0].size_m;
    if (objects[i].lying) X.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
    X.translation() = Eigen::Vector3d(objects[i].xy.x(), objects[i].xy.y(),
                                      0.5 * (objects[i].lying ? size.y() : size.z()) + 1e-4);
    world->PlaceObject(static_cast<int>(i) + 1, X);
  }
  world->Settle();
  return world;
}

PlanInput Input(const World& world) {
  PlanInput in;
  in.intrinsics = world.scene().camera.intrinsics;
  return in;
}

// Smallest angle between two closing lines [rad] (yaw and yaw + pi are the same grasp).
double LineAngle(double a, double b) {
  const double d = std::fmod(std::abs(a - b), M_PI);
  return std::min(d, M_PI - d);
}

TEST(Oracle, ClosesAcrossTheNarrowSideOfALoneBoxAndLiftsIt) {
  auto world = Table({{Box("brick", {0.06, 0.03, 0.04}, 0.1), {0.0, 0.0}}});
  Oracle oracle(world->scene(), Model());
  const std::vector<OracleCandidate> candidates = oracle.Candidates(*world, 1);
  ASSERT_FALSE(candidates.empty());
  const OracleCandidate& best = candidates.front();
  EXPECT_TRUE(best.antipodal);
  EXPECT_NEAR(LineAngle(best.yaw_rad, M_PI / 2), 0.0, 1e-3);  // along y: the 30 mm side
  EXPECT_NEAR(best.extent_m, 0.03, 2e-4);
  EXPECT_NEAR(best.width_m, 0.03 + 2 * OracleOptions().opening_margin_m, 2e-4);

  const PlanResult plan = oracle.Plan(*world, Input(*world));
  ASSERT_EQ(plan.status, PlanStatus::kOk) << plan.message;
  ASSERT_EQ(plan.grasps.size(), 1u);
  EXPECT_EQ(plan.grasps[0].cluster_id, 1);
  const WorldGrasp g = ToWorldGrasp(plan.grasps[0], world->scene().camera.X_WC);
  EXPECT_NEAR(LineAngle(g.yaw_rad, M_PI / 2), 0.0, 1e-6);
  EXPECT_NEAR(g.p_WG.head<2>().norm(), 0.0, 2e-3);
  // As deep as the fingers go: the tips stop just above the table.
  EXPECT_LT(g.p_WG.z(), 0.01);
  // The image-side numbers agree with the world-side ones.
  const Eigen::Vector3d p_W = world->scene().camera.X_WC * plan.grasps[0].p_CG;
  EXPECT_NEAR((p_W - g.p_WG).norm(), 0.0, 1e-9);
  EXPECT_NEAR(plan.grasps[0].reach_depth_m, plan.grasps[0].p_CG.z(), 1e-12);

  const TrialResult t = RunTrial(world->dynamics_world(), Model(), g);
  EXPECT_EQ(t.outcome, TrialOutcome::kSuccess) << t.reason;
  EXPECT_FALSE(t.descent_blocked);
}

// A 40 mm cube 45 mm from a 250 mm tall block: closing along x puts the 115 mm palm on the block;
// only directions close to y leave the palm room.
TEST(Oracle, RefusesADescentThatPutsThePalmOnATallNeighbour) {
  auto world = Table({{Box("cube", {0.04, 0.04, 0.04}, 0.1), {0.0, 0.0}},
                      {Box("tower", {0.10, 0.10, 0.25}, 2.0), {0.095, 0.0}}});
  Oracle oracle(world->scene(), Model());
  // The cube's best cross-section on its own merits (no sweep) closes along x: a square box ties
  // x and y, and x comes first. That descent meets the tower.
  const std::vector<OracleCandidate> candidates = oracle.Candidates(*world, 1);
  ASSERT_FALSE(candidates.empty());
  ASSERT_NEAR(LineAngle(candidates.front().yaw_rad, 0.0), 0.0, 1e-9);
  WorldGrasp naive;
  naive.p_WG = Eigen::Vector3d(candidates.front().centre_xy.x(), candidates.front().centre_xy.y(),
                               0.01);
  naive.yaw_rad = candidates.front().yaw_rad;
  naive.width_m = candidates.front().width_m;
  world->Rebuild();
  TrialOptions abort;
  abort.on_descent_contact = DescentContactPolicy::kAbort;
  const TrialResult blocked = RunTrial(world->dynamics_world(), Model(), naive, abort);
  EXPECT_EQ(blocked.outcome, TrialOutcome::kCollisionOnDescent) << blocked.reason;

  world->Rebuild();
  const PlanResult plan = oracle.Plan(*world, Input(*world));
  ASSERT_EQ(plan.status, PlanStatus::kOk) << plan.message;
  EXPECT_EQ(plan.grasps[0].cluster_id, 1);  // the tower is too wide for the stroke
  EXPECT_GT(oracle.counts().blocked, 0);
  EXPECT_GT(oracle.counts().too_wide, 0);
  const WorldGrasp g = ToWorldGrasp(plan.grasps[0], world->scene().camera.X_WC);
  EXPECT_GT(LineAngle(g.yaw_rad, 0.0), M_PI / 4);
  world->Rebuild();
  const TrialResult t = RunTrial(world->dynamics_world(), Model(), g, abort);
  EXPECT_FALSE(t.descent_blocked) << t.reason;
  EXPECT_EQ(t.outcome, TrialOutcome::kSuccess) << t.reason;
}

// A soup can lying in a trough between two bricks whose tops are 17 mm above its axis: across the can
// the fingers stop on the bricks, above the can's widest part, where its surface faces up and
// would squeeze out of the pads (along the can is wider than the stroke). The can is the highest
// object, but the oracle grasps a brick, whose sides the pads meet square.
TEST(Oracle, DoesNotGripARoundObjectAboveItsWidestPart) {
  ObjectType can = FindCatalogueType("tomato_soup_can");  // 66 x 101 mm
  const double r = 0.5 * can.parts[0].size_m.x();
  const ObjectType brick = Box("brick", {0.04, 0.06, 0.05}, 0.2);
  auto world = Table({{can, {0.0, 0.0}, true},
                      {brick, {-(r + 0.021), 0.0}},
                      {brick, {r + 0.021, 0.0}}});
  ASSERT_GT(world->ObjectPose(1).translation().z(), 0.03);  // still lying in the trough
  // Pads 10 mm below the can's top suffice, so that the fingers stopped on the bricks (tips near
  // 52 mm, the can's axis at 33 mm) are not simply too shallow.
  OracleOptions options;
  options.min_grip_depth_m = 0.01;
  Oracle oracle(world->scene(), Model(), options);
  const PlanResult plan = oracle.Plan(*world, Input(*world));
  ASSERT_EQ(plan.status, PlanStatus::kOk) << plan.message;
  EXPECT_NE(plan.grasps[0].cluster_id, 1);
  EXPECT_GT(oracle.counts().shallow, 0);
  world->Rebuild();
  const TrialResult t =
      RunTrial(world->dynamics_world(), Model(), ToWorldGrasp(plan.grasps[0], world->scene().camera.X_WC));
  EXPECT_EQ(t.outcome, TrialOutcome::kSuccess) << t.reason;
}

// The catalogue's lightest objects alone on the table under the full 60 N squeeze: lifted, with
// the pads on their surface (within 1 mm of their width). At the World's 1/240 s step in the
// trial the pads sank 3 mm into the cube and the cup and the sponge were squeezed out.
TEST(Oracle, TheLightestObjectsAreHeldWithThePadsOnTheirSurface) {
  for (const char* name : {"cup", "colored_wood_block", "sponge"}) {
    SCOPED_TRACE(name);
    const ObjectType type = FindCatalogueType(name);
    ASSERT_LT(type.mass_kg, 0.015);
    auto world = Table({{type, {0.0, 0.0}}});
    Oracle oracle(world->scene(), Model());
    const PlanResult plan = oracle.Plan(*world, Input(*world));
    ASSERT_EQ(plan.status, PlanStatus::kOk) << plan.message;
    const WorldGrasp g = ToWorldGrasp(plan.grasps[0], world->scene().camera.X_WC);
    world->Rebuild();
    const TrialResult t = RunTrial(world->dynamics_world(), Model(), g);
    EXPECT_EQ(t.outcome, TrialOutcome::kSuccess) << t.reason;
    const double across = std::min(type.parts[0].size_m.x(), type.parts[0].size_m.y());
    EXPECT_NEAR(t.gap_at_end_m, across, 1e-3);
  }
}

// A stepped block: a 60 x 40 x 30 mm base with a 30 x 40 x 30 mm step on its +x half. Closing
// along x, the whole finger length meets the base (60 mm across, centred on the base); with the
// finger tips stopped at 40 mm the pads meet only the step (30 mm, centred 15 mm to +x), and with
// them at 29 mm they meet the base's sides over 1 mm only: its top edge.
TEST(Oracle, JudgesAndCentresACandidateOnWhatThePadsMeetAtTheReach) {
  ObjectType block = Box("stepped", {0.06, 0.04, 0.03}, 0.2);
  ShapePart step = block.parts[0];
  step.size_m = Eigen::Vector3d(0.03, 0.04, 0.03);
  step.X_OP.translation() = Eigen::Vector3d(0.015, 0.0, 0.03);
  block.parts.push_back(step);
  auto world = Table({{block, {0.0, 0.0}}});
  const Eigen::Vector2d base_xy = world->ObjectPose(1).translation().head<2>();
  Oracle oracle(world->scene(), Model());
  OracleCandidate along_x;
  bool found = false;
  for (const OracleCandidate& c : oracle.Candidates(*world, 1)) {
    if (LineAngle(c.yaw_rad, 0.0) < 1e-9 && std::abs(c.centre_xy.y() - base_xy.y()) < 1e-3) {
      along_x = c;
      found = true;
      break;
    }
  }
  ASSERT_TRUE(found);
  ASSERT_GT(Model().FingerLengthBelowPalm(), 0.031);  // the full band reaches the base
  EXPECT_NEAR(along_x.extent_m, 0.06, 1e-3);
  EXPECT_NEAR(along_x.centre_xy.x(), base_xy.x(), 1e-3);
  EXPECT_TRUE(along_x.antipodal);

  const OracleCandidate step_only = oracle.AtReach(*world, along_x, 0.04);
  EXPECT_NEAR(step_only.extent_m, 0.03, 1e-3);
  EXPECT_NEAR(step_only.centre_xy.x() - base_xy.x(), 0.015, 1e-3);
  EXPECT_NEAR(step_only.centre_xy.y(), along_x.centre_xy.y(), 1e-9);  // on the same line
  EXPECT_NEAR(step_only.width_m, 0.03 + 2 * OracleOptions().opening_margin_m, 1e-3);
  EXPECT_NEAR(step_only.contact_height_m, 0.02, 1e-3);
  EXPECT_TRUE(step_only.antipodal);

  const OracleCandidate rim = oracle.AtReach(*world, along_x, 0.029);
  EXPECT_NEAR(rim.extent_m, 0.06, 1e-3);
  EXPECT_NEAR(rim.contact_height_m, 0.001, 2e-4);
  EXPECT_FALSE(rim.antipodal);
  OracleOptions lax;
  lax.min_contact_height_m = 0.0005;
  EXPECT_TRUE(Oracle(world->scene(), Model(), lax).AtReach(*world, along_x, 0.029).antipodal);

  const OracleCandidate deep = oracle.AtReach(*world, along_x, 0.005);
  EXPECT_NEAR(deep.centre_xy.x(), base_xy.x(), 1e-3);
  EXPECT_NEAR(deep.contact_height_m, 0.025, 1e-3);
  EXPECT_TRUE(deep.antipodal);
}

// A flat pyramid (60 x 60 mm base, 20 mm high): its faces slope 34 degrees, so no closing line
// meets them within the friction cone. The oracle still grasps it, says so in the counts, and
// scores the grasp above 1; a brick's square sides score near 0.
TEST(Oracle, ScoresABestEffortGraspAboveOne) {
  ObjectType pyramid;
  pyramid.name = "pyramid";
  ShapePart hull;
  hull.kind = PartKind::kConvexHull;
  hull.points_m = {{-0.03, -0.03, -0.005},
                   {0.03, -0.03, -0.005},
                   {0.03, 0.03, -0.005},
                   {-0.03, 0.03, -0.005},
                   {0.0, 0.0, 0.015}};
  pyramid.parts.push_back(hull);
  pyramid.mass_kg = 0.05;
  Scene s;
  s.name = "oracle-pyramid";
  s.container.kind = ContainerSpec::Kind::kTable;
  s.container.inner_size_m = Eigen::Vector3d(0.48, 0.39, 0.0);
  s.objects.push_back(pyramid);
  World world(s);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation().z() = 0.0051;
  world.PlaceObject(1, X);
  world.Settle();
  Oracle oracle(world.scene(), Model());
  const PlanResult plan = oracle.Plan(world, Input(world));
  ASSERT_EQ(plan.status, PlanStatus::kOk) << plan.message;
  EXPECT_EQ(oracle.counts().best_effort, 1);
  EXPECT_GT(plan.grasps[0].score, 1.0);

  auto table = Table({{Box("brick", {0.06, 0.03, 0.04}, 0.1), {0.0, 0.0}}});
  Oracle brick_oracle(table->scene(), Model());
  const PlanResult brick = brick_oracle.Plan(*table, Input(*table));
  ASSERT_EQ(brick.status, PlanStatus::kOk) << brick.message;
  EXPECT_EQ(brick_oracle.counts().best_effort, 0);
  EXPECT_LT(brick.grasps[0].score, 0.1);
}

// The top view only skips sweeps that would have found the descent blocked: on the piles, with
// and without it, every plan is the same grasp after the same counts, while it skips sweeps.
TEST(Oracle, TheTopViewChangesNoPlan) {
  for (const char* name : {"bin-45", "cosmetics"}) {
    SCOPED_TRACE(name);
    const Scene scene = BuildScene(LoadScenario(name), 2);
    World world(scene);
    world.Populate(2);
    OracleOptions sweep_all;
    sweep_all.top_view = false;
    Oracle fast(scene, SceneGripper(scene));
    Oracle slow(scene, SceneGripper(scene), sweep_all);
    PlanInput in = Input(world);
    int in_view = 0;
    for (int k = 0; k < 3; ++k) {
      const PlanResult a = fast.Plan(world, in);
      const PlanResult b = slow.Plan(world, in);
      ASSERT_EQ(a.status, PlanStatus::kOk) << a.message;
      ASSERT_EQ(b.status, PlanStatus::kOk) << b.message;
      EXPECT_EQ(a.grasps[0].cluster_id, b.grasps[0].cluster_id);
      EXPECT_EQ(a.grasps[0].p_CG, b.grasps[0].p_CG);
      EXPECT_EQ(a.grasps[0].angle_deg, b.grasps[0].angle_deg);
      EXPECT_EQ(a.grasps[0].width_m, b.grasps[0].width_m);
      EXPECT_EQ(fast.counts().blocked, slow.counts().blocked);
      EXPECT_EQ(fast.counts().swept, slow.counts().swept);
      EXPECT_EQ(slow.counts().blocked_in_view, 0);
      in_view += fast.counts().blocked_in_view;
      // The next plan avoids this grasp, so the three plans look at different candidates.
      in.avoid.push_back({a.grasps[0].p_CG, 0.03});
    }
    EXPECT_GT(in_view, 0);
  }
}

TEST(Oracle, HonoursThePlacesToAvoid) {
  auto world = Table({{Box("brick", {0.06, 0.03, 0.04}, 0.1), {-0.1, 0.0}},
                      {Box("brick", {0.06, 0.03, 0.06}, 0.1), {0.1, 0.05}}});
  Oracle oracle(world->scene(), Model());
  PlanInput in = Input(*world);
  const PlanResult first = oracle.Plan(*world, in);
  ASSERT_EQ(first.status, PlanStatus::kOk) << first.message;
  EXPECT_EQ(first.grasps[0].cluster_id, 2);  // the higher one first

  in.avoid.push_back({first.grasps[0].p_CG, 0.05});
  const PlanResult second = oracle.Plan(*world, in);
  ASSERT_EQ(second.status, PlanStatus::kOk) << second.message;
  EXPECT_EQ(second.grasps[0].cluster_id, 1);
  EXPECT_GT(oracle.counts().avoided, 0);

  in.avoid.push_back({second.grasps[0].p_CG, 0.05});
  const PlanResult none = oracle.Plan(*world, in);
  EXPECT_EQ(none.status, PlanStatus::kNoGrasp);
  EXPECT_NE(none.message.find("in places to avoid"), std::string::npos) << none.message;
}

TEST(Oracle, AnEmptyTableHasNoGrasp) {
  auto world = Table({{Box("brick", {0.06, 0.03, 0.04}, 0.1), {0.0, 0.0}}});
  world->RemoveObject(1);
  Oracle oracle(world->scene(), Model());
  const PlanResult r = oracle.Plan(*world, Input(*world));
  EXPECT_EQ(r.status, PlanStatus::kNoGrasp);
  EXPECT_NE(r.message.find("0 visible objects"), std::string::npos) << r.message;
}

TEST(Oracle, BadOptionsAreRefusedByName) {
  const auto message = [](const auto& set) {
    OracleOptions o;
    set(o);
    try {
      o.Validate();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const double nan = std::nan("");
  EXPECT_NE(message([](OracleOptions& o) { o.angle_step_deg = 12; }).find("oracle.angle_step_deg"),
            std::string::npos);
  EXPECT_NE(message([&](OracleOptions& o) { o.offset_step_m = nan; }).find("oracle.offset_step_m"),
            std::string::npos);
  EXPECT_NE(message([](OracleOptions& o) { o.offset_count = -1; }).find("oracle.offset_count"),
            std::string::npos);
  EXPECT_NE(message([](OracleOptions& o) { o.min_opening_margin_m = 0.01; })
                .find("oracle.min_opening_margin_m"),
            std::string::npos);
  EXPECT_NE(message([](OracleOptions& o) { o.clearance_m = 0.004; }).find("oracle.clearance_m"),
            std::string::npos);
  EXPECT_NE(message([](OracleOptions& o) {
              o.min_contact_height_m = -0.001;
            }).find("oracle.min_contact_height_m"),
            std::string::npos);
  EXPECT_NE(message([](OracleOptions& o) { o.min_visible_px = 0; }).find("oracle.min_visible_px"),
            std::string::npos);
  EXPECT_NE(message([](OracleOptions& o) { o.pad_friction = 0; }).find("oracle.pad_friction"),
            std::string::npos);
  EXPECT_EQ(message([](OracleOptions&) {}), "no error");
}

// The posed boxes follow the URDF: the pads `opening` apart along x_T, the palm's underside the
// finger length above the TCP, whatever the pose.
TEST(GripperBoxes, PadsAreTheOpeningApartAndThePalmSitsAboveTheFingers) {
  const GripperModel& m = Model();
  const Eigen::Isometry3d X_WT = TopDownPose(Eigen::Vector3d(0.1, -0.2, 0.3), 0.7);
  const Eigen::Vector3d x_T = X_WT.linear().col(0);
  for (double opening : {m.MinOpening() + 1e-3, 0.04, m.MaxOpening()}) {
    const std::vector<PosedGripperBox> boxes = GripperBoxesAt(m, X_WT, opening);
    ASSERT_EQ(boxes.size(), 3u);
    ASSERT_EQ(boxes[0].part, kPalmUserIndex);
    ASSERT_EQ(boxes[1].part, kLeftFingerUserIndex);
    ASSERT_EQ(boxes[2].part, kRightFingerUserIndex);
    // Inner faces: the left finger's largest and the right finger's smallest coordinate on x_T.
    const auto along = [&](const PosedGripperBox& b, double sign) {
      const Eigen::Vector3d c = b.X_WB.translation() - X_WT.translation();
      const double half = 0.5 * (b.X_WB.linear().transpose() * x_T).cwiseAbs().dot(b.size_m);
      return c.dot(x_T) + sign * half;
    };
    EXPECT_NEAR(along(boxes[2], -1) - along(boxes[1], +1), opening, 1e-9);
    // The palm's underside (world z: the approach is -z_W) is the finger length above the tips.
    const double palm_bottom = boxes[0].X_WB.translation().z() - 0.5 * boxes[0].size_m.z();
    EXPECT_NEAR(palm_bottom - X_WT.translation().z(), m.FingerLengthBelowPalm(), 1e-9);
  }
  EXPECT_THROW(GripperBoxesAt(m, X_WT, m.MaxOpening() + 0.01), std::invalid_argument);
}

}  // namespace
}  // namespace dbp::sim
