// Holding rigid bodies fixed for a while (the trial's distant objects, the settle's far ones) and
// giving them back exactly as they were.
#pragma once

#include <cstddef>
#include <vector>

#include <BulletDynamics/Dynamics/btRigidBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>

namespace dbp::sim::internal {

// Holds bodies fixed (static, in the static broadphase group) and gives them back exactly as they
// were (mass, inertia, flags, filter, activation) when destroyed, in reverse order.
class Freezer {
 public:
  explicit Freezer(btMultiBodyDynamicsWorld& world) : world_(world) {}
  ~Freezer() {
    for (auto it = saved_.rbegin(); it != saved_.rend(); ++it) {
      btRigidBody* b = it->body;
      world_.removeRigidBody(b);
      b->setCollisionFlags(it->flags);
      b->setMassProps(it->mass, it->inertia);
      b->updateInertiaTensor();
      b->setLinearVelocity(it->v);
      b->setAngularVelocity(it->w);
      world_.addRigidBody(b, it->group, it->mask);
      b->forceActivationState(it->activation);
      b->activate(true);
    }
  }
  Freezer(const Freezer&) = delete;
  Freezer& operator=(const Freezer&) = delete;

  void Freeze(btRigidBody* b) {
    Saved s;
    s.body = b;
    s.flags = b->getCollisionFlags();
    s.mass = b->getMass();
    s.inertia = b->getLocalInertia();
    s.v = b->getLinearVelocity();
    s.w = b->getAngularVelocity();
    s.group = b->getBroadphaseHandle()->m_collisionFilterGroup;
    s.mask = b->getBroadphaseHandle()->m_collisionFilterMask;
    s.activation = b->getActivationState();
    world_.removeRigidBody(b);
    b->setMassProps(0.0, btVector3(0, 0, 0));
    b->setCollisionFlags(s.flags | btCollisionObject::CF_STATIC_OBJECT);
    b->setLinearVelocity(btVector3(0, 0, 0));
    b->setAngularVelocity(btVector3(0, 0, 0));
    world_.addRigidBody(b, btBroadphaseProxy::StaticFilter,
                        btBroadphaseProxy::AllFilter ^ btBroadphaseProxy::StaticFilter);
    saved_.push_back(s);
  }
  size_t count() const { return saved_.size(); }

 private:
  struct Saved {
    btRigidBody* body = nullptr;
    int flags = 0;
    double mass = 0.0;
    btVector3 inertia, v, w;
    int group = 0;
    int mask = 0;
    int activation = 0;
  };
  btMultiBodyDynamicsWorld& world_;
  std::vector<Saved> saved_;
};

}  // namespace dbp::sim::internal
