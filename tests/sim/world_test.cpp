// The physics world: option validation, settling, escapes, removal, determinism, rebuilds.
#include "dbp/sim/world.h"

#include <cmath>
#include <cstring>
#include <set>

#include <btBulletDynamicsCommon.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <gtest/gtest.h>

#include "fixture.h"
#include "poses.h"

namespace dbp::sim {
namespace {

#define EXPECT_THROWS_NAMING(stmt, text)                                         \
  do {                                                                           \
    try {                                                                        \
      stmt;                                                                      \
      ADD_FAILURE() << "no exception from " #stmt;                               \
    } catch (const std::invalid_argument& e) {                                   \
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what(); \
    }                                                                            \
  } while (0)

// A small bin scene with the given catalogue types.
Scene SmallBin(const std::vector<std::string>& types) {
  Scene scene;
  scene.name = "small-bin";
  scene.container.inner_size_m = {0.30, 0.24, 0.15};
  for (const auto& t : types) scene.objects.push_back(FindCatalogueType(t));
  return scene;
}

Eigen::Isometry3d At(double x, double y, double z) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(x, y, z);
  return X;
}

TEST(WorldOptionsTest, DefaultsAreValid) {
  EXPECT_NO_THROW(ContainerSpec().Validate());
  EXPECT_NO_THROW(PhysicsOptions().Validate());
  EXPECT_NO_THROW(SettleOptions().Validate());
  EXPECT_NO_THROW(DropOptions().Validate());
  EXPECT_NO_THROW(Scene().Validate());
  // The conventions the grasp trials rely on.
  EXPECT_DOUBLE_EQ(PhysicsOptions().time_step_s, 1.0 / 240.0);
  EXPECT_EQ(PhysicsOptions().solver_iterations, 50);
  EXPECT_DOUBLE_EQ(PhysicsOptions().margin_m, 0.001);
  EXPECT_TRUE(ContainerSpec().inner_size_m.isApprox(Eigen::Vector3d(0.48, 0.39, 0.25)));
}

TEST(WorldOptionsTest, BadValuesNameTheField) {
  SettleOptions s;
  s.quiet_steps = 0;
  EXPECT_THROWS_NAMING(s.Validate(), "settle.quiet_steps = 0");
  PhysicsOptions p;
  p.margin_m = 0.04;
  EXPECT_THROWS_NAMING(p.Validate(), "physics.margin_m = 0.04");
  ContainerSpec c;
  c.inner_size_m.y() = -0.1;
  EXPECT_THROWS_NAMING(c.Validate(), "container.inner_size_m[1] = -0.1");
  c = ContainerSpec();
  c.ground_size_m = {0.3, 1.0};
  EXPECT_THROWS_NAMING(c.Validate(), "container.ground_size_m[0] = 0.3");
  DropOptions d;
  d.batch_size = 0;
  EXPECT_THROWS_NAMING(d.Validate(), "drop.batch_size = 0");
  Scene scene;
  scene.objects.push_back(FindCatalogueType("apple"));
  scene.objects.back().mass_kg = std::nan("");
  EXPECT_THROWS_NAMING(World{scene}, "scene.objects[0]");
  EXPECT_THROWS_NAMING(World{scene}, "mass_kg");
}

TEST(WorldTest, PartsThinnerThanTwoMarginsAreRefusedByName) {
  Scene scene;
  scene.objects.push_back(FindCatalogueType("sponge"));  // 14 mm thick: fine at 1 mm
  EXPECT_NO_THROW(scene.Validate());
  scene.objects.back().parts[0].size_m.z() = 0.0015;
  EXPECT_THROWS_NAMING(scene.Validate(), "scene.objects[0] 'sponge': parts[0] is 1.5 mm thin");
  EXPECT_THROWS_NAMING(World{scene}, "under twice physics.margin_m (1 mm)");
  scene.physics.margin_m = 0.0005;  // a finer margin holds it
  EXPECT_NO_THROW(scene.Validate());
}

TEST(WorldTest, ASettleThatTimesOutNamesTheObjectsStillMoving) {
  World world(SmallBin({"tennis_ball", "rubiks_cube"}));
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(0.03, 0.0, 0.1);
  world.PlaceObject(1, X);  // the ball falls from 10 cm
  X.translation() = Eigen::Vector3d(-0.05, 0.0, 0.0285);
  world.PlaceObject(2, X);  // the cube rests on the floor
  SettleOptions quick;
  quick.timeout_s = 0.05;  // 12 steps: the ball is still falling
  const SettleReport r = world.Settle(quick);
  EXPECT_FALSE(r.settled);
  EXPECT_EQ(r.moving_ids, std::vector<int>{1});
  const SettleReport done = world.Settle();
  EXPECT_TRUE(done.settled);
  EXPECT_TRUE(done.moving_ids.empty());
}

// Sets object `body`'s velocity along x before every step: +speed and -speed on alternate steps
// (a jitter in place, like a pile's resting contacts in Bullet) or +speed on every step (a creep).
struct Pusher {
  btRigidBody* body = nullptr;
  double speed = 0.0;
  bool alternate = false;
  int ticks = 0;
  static void PreTick(btDynamicsWorld* world, btScalar) {
    auto* p = static_cast<Pusher*>(world->getWorldUserInfo());
    const double v = (p->alternate && p->ticks % 2 == 1) ? -p->speed : p->speed;
    ++p->ticks;
    p->body->setLinearVelocity(btVector3(v, 0, p->body->getLinearVelocity().z()));
    p->body->activate(true);
  }
};

// The motion criterion (the default) settles a scene whose one object jitters in place at 5 cm/s,
// which the speed criterion never does; a creep at the same speed settles under neither, and the
// time-out names the creeping object.
TEST(WorldTest, AJitterInPlaceIsStillAndACreepIsNot) {
  for (const bool alternate : {true, false}) {
    for (const auto criterion :
         {SettleOptions::Criterion::kMotion, SettleOptions::Criterion::kSpeed}) {
      World world(SmallBin({"rubiks_cube", "tennis_ball"}));
      world.PlaceObject(1, At(-0.05, 0.0, 0.0285));  // resting on the floor
      world.PlaceObject(2, At(0.08, 0.05, 0.03235));
      ASSERT_TRUE(world.Settle().settled);
      Pusher pusher{world.object_body(1), 0.05, alternate};
      world.dynamics_world().setInternalTickCallback(&Pusher::PreTick, &pusher, true);
      SettleOptions options;
      options.criterion = criterion;
      options.timeout_s = 1.0;
      const SettleReport r = world.Settle(options);
      world.dynamics_world().setInternalTickCallback(nullptr, nullptr, true);
      const std::string what =
          std::string(alternate ? "jitter" : "creep") + ", criterion " + ToString(criterion);
      // The pushed cube is moving faster than the limit after every step.
      EXPECT_GT(r.max_linear_speed_mps, options.max_linear_speed_mps) << what;
      if (alternate && criterion == SettleOptions::Criterion::kMotion) {
        EXPECT_TRUE(r.settled) << what;
        EXPECT_EQ(r.steps, options.quiet_steps) << what;
        EXPECT_TRUE(r.moving_ids.empty()) << what;
      } else {
        EXPECT_FALSE(r.settled) << what;
        EXPECT_EQ(r.moving_ids, std::vector<int>{1}) << what;
      }
    }
  }
  EXPECT_STREQ(ToString(SettleOptions::Criterion::kMotion), "motion");
  EXPECT_STREQ(ToString(SettleOptions::Criterion::kSpeed), "speed");
  EXPECT_EQ(SettleOptions().criterion, SettleOptions::Criterion::kMotion);
}

TEST(WorldTest, ContainerPartsEncloseTheInterior) {
  const ContainerSpec c;
  const auto parts = ContainerParts(c);
  ASSERT_EQ(parts.size(), 6u);  // floor, 4 walls, ground
  // Floor top at z = 0, walls' inner faces on the interior's sides.
  EXPECT_NEAR(parts[0].X_OP.translation().z() + parts[0].size_m.z() / 2, 0.0, 1e-12);
  EXPECT_NEAR(parts[1].X_OP.translation().y() - parts[1].size_m.y() / 2, 0.195, 1e-12);
  EXPECT_NEAR(parts[3].X_OP.translation().x() - parts[3].size_m.x() / 2, 0.24, 1e-12);
  EXPECT_NEAR(parts[3].X_OP.translation().z() + parts[3].size_m.z() / 2, 0.25, 1e-12);
  ContainerSpec table;
  table.kind = ContainerSpec::Kind::kTable;
  table.inner_size_m = {0.6, 0.45, 0.0};
  EXPECT_EQ(ContainerParts(table).size(), 1u);
  EXPECT_TRUE(table.Interior().max().isApprox(Eigen::Vector3d(0.3, 0.225, 0.0)));
}

TEST(WorldTest, BoxSettlesAtItsHalfHeight) {
  World world(SmallBin({"cracker_box", "tomato_soup_can", "tennis_ball"}));
  // Standing cracker box (210 mm tall), a lying soup can (66 mm), a ball (64.7 mm): released 2 cm
  // above the floor, apart from each other.
  world.PlaceObject(1, At(-0.08, 0.0, 0.105 + 0.02));
  Eigen::Isometry3d lying = At(0.06, 0.06, 0.033 + 0.02);
  lying.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  world.PlaceObject(2, lying);
  world.PlaceObject(3, At(0.08, -0.06, 0.03235 + 0.02));
  const SettleReport r = world.Settle();
  EXPECT_TRUE(r.settled);
  EXPECT_TRUE(r.removed_ids.empty());
  EXPECT_GT(r.steps, 12);
  EXPECT_NEAR(world.ObjectPose(1).translation().z(), 0.105, 1e-3);
  EXPECT_NEAR(world.ObjectPose(2).translation().z(), 0.033, 1e-3);
  EXPECT_NEAR(world.ObjectPose(3).translation().z(), 0.03235, 1e-3);
  // Still upright: the box's z axis points up.
  EXPECT_GT(world.ObjectPose(1).linear()(2, 2), 0.999);
  EXPECT_LT(r.max_linear_speed_mps, SettleOptions().max_linear_speed_mps);
}

TEST(WorldTest, CompoundObjectRestsOnItsLowestPart) {
  // The mustard bottle's body box is offset from its frame; its centre of mass is not the frame
  // origin, and the pose must still come back in the object frame.
  World world(SmallBin({"mustard_bottle"}));
  world.PlaceObject(1, At(0.0, 0.0, 0.0875 + 0.01));
  world.Settle();
  EXPECT_NEAR(world.ObjectPose(1).translation().z(), 0.0875, 1e-3);
  EXPECT_NEAR(world.ObjectPose(1).translation().x(), 0.0, 1e-3);
}

TEST(WorldTest, UserIndicesIdentifyContainerAndObjects) {
  World world(SmallBin({"apple", "plum"}));
  world.PlaceObject(1, At(-0.05, 0, 0.05));
  world.PlaceObject(2, At(0.05, 0, 0.05));
  std::set<int> seen;
  const auto& objects = world.dynamics_world().getCollisionObjectArray();
  for (int i = 0; i < objects.size(); ++i) seen.insert(objects[i]->getUserIndex());
  EXPECT_EQ(seen, (std::set<int>{0, 1, 2}));
  EXPECT_EQ(world.object_body(1)->getUserIndex(), 1);
  EXPECT_EQ(world.object_body(2)->getUserIndex(), 2);
  EXPECT_DOUBLE_EQ(world.dynamics_world().getGravity().z(), -9.81);
  EXPECT_EQ(world.dynamics_world().getSolverInfo().m_numIterations, 50);
}

TEST(WorldTest, RemovedObjectsLeaveTheDynamicsWorld) {
  World world(SmallBin({"apple", "plum", "lemon"}));
  for (int id = 1; id <= 3; ++id) world.PlaceObject(id, At(-0.1 + 0.1 * (id - 1), 0, 0.04));
  EXPECT_EQ(world.PresentIds(), (std::vector<int>{1, 2, 3}));
  const int before = world.dynamics_world().getNumCollisionObjects();
  const uint64_t generation = world.generation();
  world.RemoveObject(2);
  EXPECT_FALSE(world.IsPresent(2));
  EXPECT_EQ(world.object_body(2), nullptr);
  EXPECT_EQ(world.PresentIds(), (std::vector<int>{1, 3}));
  EXPECT_EQ(world.dynamics_world().getNumCollisionObjects(), before - 1);
  EXPECT_NE(world.generation(), generation);
  world.RemoveObject(2);  // again: nothing happens
  EXPECT_NEAR(world.ObjectPose(2).translation().x(), 0.0, 1e-12);  // last pose is kept
  EXPECT_THROWS_NAMING(world.RemoveObject(4), "object id 4");
  EXPECT_THROWS_NAMING(world.IsPresent(0), "object id 0");
  Eigen::Isometry3d bad = At(0, 0, 0.1);
  bad.translation().x() = std::nan("");
  EXPECT_THROWS_NAMING(world.PlaceObject(1, bad), "not finite");
}

TEST(WorldTest, ObjectsThatLeaveTheContainerAreRemovedAndCounted) {
  World world(SmallBin({"apple", "sugar_box", "plum"}));
  world.PlaceObject(1, At(0.0, 0.0, 0.04));
  // Balanced on top of the +x wall (inner face at x = 0.15, 10 mm thick): out.
  world.PlaceObject(2, At(0.155, 0.0, 0.15 + 0.0875 + 0.005));
  // Outside the box, above the ground.
  world.PlaceObject(3, At(0.3, 0.3, 0.1));
  const SettleReport r = world.Settle();
  EXPECT_EQ(r.removed_ids, (std::vector<int>{2, 3}));
  EXPECT_TRUE(world.IsPresent(1));
  EXPECT_FALSE(world.IsPresent(2));
  EXPECT_FALSE(world.IsPresent(3));
}

TEST(WorldTest, PopulatedObjectsStayInsideOrAreCounted) {
  Scene scene = SmallBin({"tomato_soup_can", "sugar_box", "apple", "gelatin_box", "large_marker",
                          "tuna_fish_can", "foam_brick", "banana", "pear", "golf_ball"});
  scene.drop.batch_size = 5;
  World world(scene);
  const PopulateReport r = world.Populate(7);
  EXPECT_EQ(r.dropped, 10);
  EXPECT_GT(r.drop_steps, 0);
  EXPECT_TRUE(r.settle.settled);
  const Eigen::AlignedBox3d interior = world.ContainerInterior();
  std::set<int> removed(r.settle.removed_ids.begin(), r.settle.removed_ids.end());
  for (int id = 1; id <= world.object_count(); ++id) {
    if (removed.count(id)) {
      EXPECT_FALSE(world.IsPresent(id)) << id;
      continue;
    }
    ASSERT_TRUE(world.IsPresent(id)) << "object " << id << " vanished without being counted";
    const Eigen::Vector3d p = world.ObjectPose(id).translation();
    EXPECT_LE(std::abs(p.x()), interior.max().x()) << id;
    EXPECT_LE(std::abs(p.y()), interior.max().y()) << id;
    EXPECT_GT(p.z(), 0.0) << id;
    EXPECT_LT(p.z(), interior.max().z()) << id;  // ten objects do not pile above the rim
  }
  EXPECT_EQ(static_cast<int>(world.PresentIds().size() + removed.size()), 10);
}

TEST(WorldTest, LayerModeSpreadsObjectsOnATable) {
  Scene scene;
  scene.container.kind = ContainerSpec::Kind::kTable;
  scene.container.inner_size_m = {0.6, 0.45, 0.0};
  scene.drop.mode = DropOptions::Mode::kLayer;
  for (const char* t : {"cracker_box", "sugar_box", "mug", "rubiks_cube", "sponge", "wood_block"}) {
    scene.objects.push_back(FindCatalogueType(t));
  }
  World world(scene);
  const PopulateReport r = world.Populate(3);
  EXPECT_TRUE(r.settle.settled);
  EXPECT_EQ(r.drop_steps, 0);
  for (int id : world.PresentIds()) {
    btVector3 lo, hi;
    world.object_body(id)->getAabb(lo, hi);
    // One layer: nothing rests on anything else, so every object's bottom is at the table.
    EXPECT_LT(lo.z(), 0.004) << "object " << id << " does not touch the table";
  }
}

using dbp::test::Poses;
using dbp::test::SameBits;

TEST(WorldTest, SameSeedGivesBitIdenticalPosesAndDifferentSeedsDiffer) {
  const Scene scene = SmallBin({"tomato_soup_can", "sugar_box", "apple", "gelatin_box", "plum",
                                "tuna_fish_can"});
  World a(scene), b(scene), c(scene);
  const PopulateReport ra = a.Populate(11);
  const PopulateReport rb = b.Populate(11);
  c.Populate(12);
  EXPECT_EQ(ra.settle.steps, rb.settle.steps);
  EXPECT_TRUE(SameBits(Poses(a), Poses(b)));
  EXPECT_FALSE(SameBits(Poses(a), Poses(c)));
  double moved = 0.0;
  for (int id = 1; id <= 6; ++id) {
    moved = std::max(moved, (a.ObjectPose(id).translation() - c.ObjectPose(id).translation()).norm());
  }
  EXPECT_GT(moved, 0.01);
}

TEST(WorldTest, RestoreRebuildsTheSameStateAndRunsReproducibly) {
  World world(SmallBin({"tomato_soup_can", "sugar_box", "apple", "plum"}));
  world.Populate(5);
  world.RemoveObject(3);
  const WorldSnapshot snap = world.Snapshot();
  ASSERT_EQ(snap.objects.size(), 4u);
  EXPECT_FALSE(snap.objects[2].present);

  // Disturb, then run the same thing twice from the snapshot in fresh dynamics worlds.
  auto run = [&world, &snap]() {
    world.Restore(snap);
    world.object_body(1)->activate(true);
    world.object_body(1)->applyCentralImpulse(btVector3(0.05, 0.0, 0.1));
    world.Step(120);
    return Poses(world);
  };
  const auto first = run();
  const auto second = run();
  EXPECT_TRUE(SameBits(first, second));
  EXPECT_FALSE(world.IsPresent(3));
  world.Restore(snap);
  for (int id : {1, 2, 4}) {
    EXPECT_TRUE(world.ObjectPose(id).isApprox(snap.objects[id - 1].X_WO, 1e-12)) << id;
  }
  WorldSnapshot wrong = snap;
  wrong.objects.pop_back();
  EXPECT_THROWS_NAMING(world.Restore(wrong), "snapshot.objects has 3 entries");
}

TEST(WorldTest, EmptySceneSettlesAtOnce) {
  World world(SmallBin({}));
  const PopulateReport r = world.Populate(1);
  EXPECT_EQ(r.dropped, 0);
  EXPECT_TRUE(r.settle.settled);
  EXPECT_EQ(r.settle.steps, 0);
  EXPECT_THROWS_NAMING(world.Step(-1), "steps = -1");
}

}  // namespace
}  // namespace dbp::sim
