// GraspBench: a minimal dynamics world for grasp experiments without a scenario (trial.h).
#include <cmath>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <BulletCollision/BroadphaseCollision/btDbvtBroadphase.h>
#include <BulletCollision/CollisionDispatch/btCollisionDispatcher.h>
#include <BulletCollision/CollisionDispatch/btDefaultCollisionConfiguration.h>
#include <BulletCollision/CollisionShapes/btBoxShape.h>
#include <BulletCollision/CollisionShapes/btCylinderShape.h>
#include <BulletCollision/CollisionShapes/btSphereShape.h>
#include <BulletDynamics/Dynamics/btRigidBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <LinearMath/btDefaultMotionState.h>

#include "bullet_convert.h"
#include "dbp/sim/trial.h"

namespace dbp::sim {
namespace {

using internal::Bt;
using internal::Eig;

std::string Num(double v) {
  std::ostringstream s;
  s.precision(9);
  s << v;
  return s.str();
}

void StepWorld(btMultiBodyDynamicsWorld& world, double dt) { world.stepSimulation(dt, 0, dt); }

}  // namespace

struct GraspBench::Impl {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btMultiBodyConstraintSolver solver;
  std::unique_ptr<btMultiBodyDynamicsWorld> world;
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  std::vector<std::unique_ptr<btDefaultMotionState>> states;
  std::vector<std::unique_ptr<btRigidBody>> bodies;  // [0] = floor
  double dt = 1.0 / 240.0;

  int Add(std::unique_ptr<btCollisionShape> shape, const Eigen::Isometry3d& X_WO, double mass,
          double friction, bool round) {
    if (!(mass > 0.0) || !std::isfinite(mass)) {
      throw std::invalid_argument("GraspBench object mass_kg must be > 0, got " + Num(mass));
    }
    if (!(friction >= 0.0 && friction <= 10.0)) {
      throw std::invalid_argument("GraspBench object friction must be in [0, 10], got " +
                                  Num(friction));
    }
    if (!X_WO.matrix().allFinite()) {
      throw std::invalid_argument("GraspBench object pose X_WO must be finite");
    }
    btVector3 inertia(0, 0, 0);
    shape->calculateLocalInertia(mass, inertia);
    auto state = std::make_unique<btDefaultMotionState>(Bt(X_WO));
    btRigidBody::btRigidBodyConstructionInfo info(mass, state.get(), shape.get(), inertia);
    info.m_friction = friction;
    info.m_restitution = 0.0;
    if (round) {
      // Round objects roll for seconds without a little rolling friction (SIM-NOTES).
      info.m_rollingFriction = 0.001;
      info.m_spinningFriction = 0.001;
    }
    auto body = std::make_unique<btRigidBody>(info);
    const int id = static_cast<int>(bodies.size());  // floor is [0], so the new id is 1 + index
    body->setUserIndex(id);
    world->addRigidBody(body.get());
    shapes.push_back(std::move(shape));
    states.push_back(std::move(state));
    bodies.push_back(std::move(body));
    return id;
  }
};

GraspBench::GraspBench(double floor_half_size_m) : impl_(std::make_unique<Impl>()) {
  if (!(floor_half_size_m > 0.0 && floor_half_size_m <= 100.0)) {
    throw std::invalid_argument("GraspBench floor_half_size_m must be in (0, 100], got " +
                                Num(floor_half_size_m));
  }
  Impl& s = *impl_;
  s.world = std::make_unique<btMultiBodyDynamicsWorld>(&s.dispatcher, &s.broadphase, &s.solver,
                                                       &s.config);
  s.world->setGravity(btVector3(0, 0, -9.81));
  s.world->getSolverInfo().m_numIterations = 50;
  auto floor = std::make_unique<btBoxShape>(btVector3(floor_half_size_m, floor_half_size_m, 0.05));
  floor->setMargin(0.001);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(0, 0, -0.05);
  auto state = std::make_unique<btDefaultMotionState>(Bt(X));
  btRigidBody::btRigidBodyConstructionInfo info(0.0, state.get(), floor.get());
  info.m_friction = 0.5;
  auto body = std::make_unique<btRigidBody>(info);
  body->setUserIndex(0);
  s.world->addRigidBody(body.get());
  s.shapes.push_back(std::move(floor));
  s.states.push_back(std::move(state));
  s.bodies.push_back(std::move(body));
}

GraspBench::~GraspBench() {
  for (auto it = impl_->bodies.rbegin(); it != impl_->bodies.rend(); ++it) {
    impl_->world->removeRigidBody(it->get());
  }
}

int GraspBench::AddBox(const Eigen::Vector3d& size_m, const Eigen::Isometry3d& X_WO, double mass_kg,
                       double friction) {
  if (!(size_m.minCoeff() > 0.0) || !size_m.allFinite()) {
    throw std::invalid_argument("GraspBench box size_m must be > 0 on every side");
  }
  auto shape = std::make_unique<btBoxShape>(Bt(Eigen::Vector3d(0.5 * size_m)));
  shape->setMargin(0.001);
  return impl_->Add(std::move(shape), X_WO, mass_kg, friction, false);
}

int GraspBench::AddCylinder(double diameter_m, double length_m, const Eigen::Isometry3d& X_WO,
                            double mass_kg, double friction) {
  if (!(diameter_m > 0.0 && length_m > 0.0) || !std::isfinite(diameter_m) ||
      !std::isfinite(length_m)) {
    throw std::invalid_argument("GraspBench cylinder diameter_m and length_m must be > 0, got " +
                                Num(diameter_m) + ", " + Num(length_m));
  }
  auto shape = std::make_unique<btCylinderShapeZ>(
      btVector3(0.5 * diameter_m, 0.5 * diameter_m, 0.5 * length_m));
  shape->setMargin(0.001);
  return impl_->Add(std::move(shape), X_WO, mass_kg, friction, true);
}

int GraspBench::AddSphere(double diameter_m, const Eigen::Isometry3d& X_WO, double mass_kg,
                          double friction) {
  if (!(diameter_m > 0.0) || !std::isfinite(diameter_m)) {
    throw std::invalid_argument("GraspBench sphere diameter_m must be > 0, got " + Num(diameter_m));
  }
  return impl_->Add(std::make_unique<btSphereShape>(0.5 * diameter_m), X_WO, mass_kg, friction,
                    true);
}

int GraspBench::Settle(int max_steps) {
  int quiet = 0;
  int k = 0;
  for (; k < max_steps && quiet < 12; ++k) {
    StepWorld(*impl_->world, impl_->dt);
    bool still = true;
    for (size_t i = 1; i < impl_->bodies.size(); ++i) {
      const btRigidBody& b = *impl_->bodies[i];
      if (b.getLinearVelocity().length() > 0.005 || b.getAngularVelocity().length() > 0.05) {
        still = false;
      }
    }
    quiet = still ? quiet + 1 : 0;
  }
  return k;
}

void GraspBench::Step(int steps) {
  for (int k = 0; k < steps; ++k) StepWorld(*impl_->world, impl_->dt);
}

btMultiBodyDynamicsWorld& GraspBench::world() { return *impl_->world; }

int GraspBench::object_count() const { return static_cast<int>(impl_->bodies.size()) - 1; }

btRigidBody& GraspBench::object_body(int id) {
  if (id < 1 || id > object_count()) {
    throw std::invalid_argument("GraspBench object id must be in [1, " +
                                std::to_string(object_count()) + "], got " + std::to_string(id));
  }
  return *impl_->bodies[id];
}

Eigen::Isometry3d GraspBench::ObjectPose(int id) const {
  if (id < 1 || id > object_count()) {
    throw std::invalid_argument("GraspBench object id must be in [1, " +
                                std::to_string(object_count()) + "], got " + std::to_string(id));
  }
  return Eig(impl_->bodies[id]->getWorldTransform());
}

}  // namespace dbp::sim
