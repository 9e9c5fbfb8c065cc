// The separation cache (sim/src/separation_cache.h): Bullet's contacts to the bit, with the GJK of
// pairs that are apart skipped.
#include "separation_cache.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <memory>
#include <vector>

#include <btBulletCollisionCommon.h>
#include <gtest/gtest.h>

#include "dbp/sim/scenario.h"
#include "dbp/sim/world.h"
#include "fixture.h"
#include "poses.h"

namespace dbp::sim {
namespace {

// Every contact point of every manifold, in the dispatcher's order, as raw numbers.
std::vector<double> Contacts(btCollisionDispatcher& dispatcher) {
  std::vector<double> out;
  for (int i = 0; i < dispatcher.getNumManifolds(); ++i) {
    const btPersistentManifold* m = dispatcher.getManifoldByIndexInternal(i);
    out.push_back(m->getNumContacts());
    for (int k = 0; k < m->getNumContacts(); ++k) {
      const btManifoldPoint& p = m->getContactPoint(k);
      for (int c = 0; c < 3; ++c) {
        out.push_back(p.m_positionWorldOnA[c]);
        out.push_back(p.m_positionWorldOnB[c]);
        out.push_back(p.m_normalWorldOnB[c]);
      }
      out.push_back(p.getDistance());
    }
  }
  return out;
}

bool SameBits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

btConvexHullShape* Hull(std::vector<std::unique_ptr<btCollisionShape>>* keep, double r) {
  auto s = std::make_unique<btConvexHullShape>();
  for (int k = 0; k < 12; ++k) {  // an irregular twelve-point hull about r across
    const double a = 0.9 * k, z = (k % 3 - 1) * r * 0.4;
    s->addPoint(btVector3(r * std::cos(a) * (1 + 0.1 * (k % 2)), r * std::sin(a), z), false);
  }
  s->recalcLocalAabb();
  s->setMargin(0.001);
  auto* raw = s.get();
  keep->push_back(std::move(s));
  return raw;
}

// A collision-only world of pairs of shapes, one of each kind the world uses, with B moved in and
// out of contact along a path that also turns it.
struct PairWorld {
  explicit PairWorld(bool cached) {
    dispatcher = std::make_unique<btCollisionDispatcher>(&config);
    if (cached) cache.Register(config, *dispatcher);
    world = std::make_unique<btCollisionWorld>(dispatcher.get(), &broadphase, &config);
    auto box = [&](double h) {
      auto s = std::make_unique<btBoxShape>(btVector3(h, 0.7 * h, 0.5 * h));
      s->setMargin(0.001);
      shapes.push_back(std::move(s));
      return shapes.back().get();
    };
    auto cylinder = [&](double r) {
      auto s = std::make_unique<btCylinderShapeZ>(btVector3(r, r, 1.5 * r));
      s->setMargin(0.001);
      shapes.push_back(std::move(s));
      return shapes.back().get();
    };
    auto sphere = [&](double r) {
      shapes.push_back(std::make_unique<btSphereShape>(r));
      return shapes.back().get();
    };
    auto compound = [&](double r) {
      auto s = std::make_unique<btCompoundShape>();
      for (int k = 0; k < 4; ++k) {  // four hulls in a ring, like the segments of a bowl
        btTransform X(btQuaternion(btVector3(0, 0, 1), 1.57 * k), btVector3(0, 0, 0));
        X.setOrigin(X.getBasis() * btVector3(r, 0, 0));
        s->addChildShape(X, Hull(&shapes, 0.6 * r));
      }
      shapes.push_back(std::move(s));
      return shapes.back().get();
    };
    const std::vector<std::pair<btCollisionShape*, btCollisionShape*>> pairs = {
        {Hull(&shapes, 0.03), Hull(&shapes, 0.025)},
        {cylinder(0.02), box(0.03)},
        {cylinder(0.02), cylinder(0.025)},
        {Hull(&shapes, 0.03), sphere(0.02)},
        {box(0.02), sphere(0.02)},
        {compound(0.04), compound(0.03)},
        {box(0.03), box(0.025)}};
    for (size_t i = 0; i < pairs.size(); ++i) {
      for (int side = 0; side < 2; ++side) {
        auto o = std::make_unique<btCollisionObject>();
        o->setCollisionShape(side == 0 ? pairs[i].first : pairs[i].second);
        o->setWorldTransform(btTransform::getIdentity());
        world->addCollisionObject(o.get());
        objects.push_back(std::move(o));
      }
    }
  }
  // Pair i's B at phase t: from 12 cm apart in to overlapping and back out, turning.
  void Place(double t) {
    for (size_t i = 0; i < objects.size() / 2; ++i) {
      const double x0 = 1.0 * static_cast<double>(i);  // pairs 1 m apart
      btTransform A(btQuaternion(btVector3(0.3, 1, 0.2).normalized(), 0.2 * i),
                    btVector3(x0, 0, 0));
      const double gap = 0.12 * std::abs(std::cos(t));  // centre distance, 0 to 12 cm
      btTransform B(btQuaternion(btVector3(1, 0.4, 0.1).normalized(), 0.7 * t),
                    btVector3(x0 + gap, 0.01 * std::sin(3 * t), 0.005));
      objects[2 * i]->setWorldTransform(A);
      objects[2 * i + 1]->setWorldTransform(B);
    }
  }
  btDefaultCollisionConfiguration config;
  internal::SeparationCache cache;
  std::unique_ptr<btCollisionDispatcher> dispatcher;
  btDbvtBroadphase broadphase;
  std::unique_ptr<btCollisionWorld> world;
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  std::vector<std::unique_ptr<btCollisionObject>> objects;
};

TEST(SeparationCache, ContactsAreBulletsOwnToTheBitAcrossTheBreakingDistance) {
  PairWorld plain(false), cached(true);
  int frames_with_contacts = 0;
  for (int f = 0; f < 400; ++f) {
    const double t = 0.0157 * f;  // two full passes in and out
    plain.Place(t);
    cached.Place(t);
    plain.world->performDiscreteCollisionDetection();
    cached.world->performDiscreteCollisionDetection();
    const std::vector<double> a = Contacts(*plain.dispatcher), b = Contacts(*cached.dispatcher);
    ASSERT_TRUE(SameBits(a, b)) << "frame " << f << ": " << a.size() << " against " << b.size();
    bool any = false;
    for (int i = 0; i < plain.dispatcher->getNumManifolds(); ++i) {
      any = any || plain.dispatcher->getManifoldByIndexInternal(i)->getNumContacts() > 0;
    }
    frames_with_contacts += any;
  }
  EXPECT_GT(frames_with_contacts, 50);
  EXPECT_LT(frames_with_contacts, 400);
  // Every way through the algorithm was taken.
  const internal::SeparationCounts& n = cached.cache.counts();
  EXPECT_GT(n.cached_apart, 100);
  EXPECT_GT(n.moved_little, 50);                   // by the bound on the moves alone
  EXPECT_GT(n.cached_apart - n.moved_little, 50);  // by the support points
  EXPECT_GT(n.found_apart, 10);
  EXPECT_GT(n.bullet, 100);
  EXPECT_EQ(n.calls, n.cached_apart + n.found_apart + n.bullet);
  // A dispatcher it was not registered on never calls it.
  EXPECT_EQ(plain.cache.counts().calls, 0);
}

// Continuous dispatch asks each pair for its time of impact: the answer is Bullet's.
TEST(SeparationCache, TimesOfImpactAreBulletsOwn) {
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  btCollisionObject a, b;
  a.setCollisionShape(Hull(&shapes, 0.03));
  b.setCollisionShape(Hull(&shapes, 0.025));
  a.setWorldTransform(btTransform::getIdentity());
  a.setInterpolationWorldTransform(btTransform::getIdentity());
  // B passes through A between its two poses.
  b.setWorldTransform(btTransform(btQuaternion::getIdentity(), btVector3(0.2, 0.0, 0.0)));
  b.setInterpolationWorldTransform(
      btTransform(btQuaternion::getIdentity(), btVector3(-0.2, 0.0, 0.0)));
  const auto toi = [&](bool cached) {
    btDefaultCollisionConfiguration config;
    btCollisionDispatcher dispatcher(&config);
    internal::SeparationCache cache;
    if (cached) cache.Register(config, dispatcher);
    btCollisionObjectWrapper wa(nullptr, a.getCollisionShape(), &a, a.getWorldTransform(), -1, -1);
    btCollisionObjectWrapper wb(nullptr, b.getCollisionShape(), &b, b.getWorldTransform(), -1, -1);
    btCollisionAlgorithm* algorithm =
        dispatcher.findAlgorithm(&wa, &wb, nullptr, BT_CONTACT_POINT_ALGORITHMS);
    btManifoldResult result(&wa, &wb);
    btDispatcherInfo info;
    const btScalar t = algorithm->calculateTimeOfImpact(&a, &b, info, &result);
    algorithm->~btCollisionAlgorithm();
    dispatcher.freeCollisionAlgorithm(algorithm);
    return t;
  };
  const btScalar plain = toi(false);
  EXPECT_GT(plain, 0.0);
  EXPECT_LT(plain, 0.5);  // B meets A before it has gone halfway
  EXPECT_EQ(toi(true), plain);
}

// A pile dropped and settled (thousands of steps of contact) comes to rest the same to the bit.
void ExpectSameSettledPile(Scene scene, int seed) {
  scene.physics.separation_cache = false;
  World off(scene);
  const PopulateReport r_off = off.Populate(seed);
  scene.physics.separation_cache = true;
  World on(scene);
  const PopulateReport r_on = on.Populate(seed);
  EXPECT_EQ(r_on.settle.steps, r_off.settle.steps);
  EXPECT_GT(r_on.settle.steps, 0);
  EXPECT_TRUE(dbp::test::SameBits(dbp::test::Poses(on), dbp::test::Poses(off)));
}

TEST(SeparationCache, APileOfPrimitivesSettlesTheSameToTheBit) {
  ExpectSameSettledPile(BuildScene(LoadScenario("bin-45"), 2), 2);
}

TEST(SeparationCache, APileOfMultiHullMeshesSettlesTheSameToTheBit) {
  Scene scene = BuildScene(
      LoadScenario((dbp::test::FixturesDir() / "scenarios" / "mesh-bin.yaml").string()), 1);
  scene.objects.resize(8);  // a mug, two bowls, bananas, scissors: 1 to 25 hulls
  ExpectSameSettledPile(scene, 1);
}

TEST(SeparationCache, TheScenarioKeyIsReadAndABadValueNamed) {
  const auto dir = dbp::test::TempDir("separation_cache");
  const auto write = [&](const std::string& value) {
    const auto path = dir / ("s-" + value + ".yaml");
    std::ofstream(path) << "name: s\ncontainer: {kind: box, inner_size_m: [0.3, 0.3, 0.1]}\n"
                        << "objects: [{type: apple}]\nphysics: {separation_cache: " << value
                        << "}\n";
    return path.string();
  };
  EXPECT_FALSE(LoadScenario(write("false")).physics.separation_cache);
  EXPECT_TRUE(LoadScenario(write("true")).physics.separation_cache);
  try {
    LoadScenario(write("sometimes"));
    FAIL() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("physics.separation_cache"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("sometimes"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace dbp::sim
